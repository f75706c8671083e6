"""ujstab: Floquet stability of two elastic shafts linked by a U-joint (a Cardan joint).

The Python API in a few lines (a chart of a config file into your own matplotlib figure)::

    import matplotlib.pyplot as plt
    import ujstab

    result = ujstab.sweep(ujstab.load_config("configs/fig2.toml"), jobs=2)
    fig, ax = plt.subplots(layout="constrained")
    result.plot(ax=ax)

Also: :class:`Model` (plain keywords, or :meth:`Model.from_physical` in SI units),
:func:`natural_frequencies`, :func:`resonance_lines` (the seed's Eq. 26) and
:func:`analyze_point` (one operating point). Every function checks its arguments and raises
:class:`UjstabError` subclasses that are also ``ValueError``, naming the argument.
"""

# The submodule ujstab.sweep is imported first, so that the function ujstab.sweep bound below
# keeps the name (importing a submodule later would bind the module over it).
from . import sweep as _sweep_module  # noqa: F401
from .api import (
    Model,
    SweepResult,
    analyze_point,
    load_config,
    natural_frequencies,
    resonance_lines,
    sweep,
)
from .errors import ArgumentError, ConfigError, UjstabError
from .floquet import FloquetResult, SolverRangeError
from .resonance import ResonanceLine


def __getattr__(name):
    if name == "__version__":  # looked up on first use: importlib.metadata is slow to import
        from ._version import version

        return version()
    raise AttributeError(f"module 'ujstab' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | {"__version__"})


__all__ = [
    "__version__",
    "Model",
    "load_config",
    "natural_frequencies",
    "resonance_lines",
    "analyze_point",
    "sweep",
    "SweepResult",
    "FloquetResult",
    "ResonanceLine",
    "UjstabError",
    "ArgumentError",
    "ConfigError",
    "SolverRangeError",
]
