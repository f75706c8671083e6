"""ujstab: Floquet stability of two elastic shafts linked by a U-joint (a Cardan joint).

The Python API in a few lines (a chart of a config file into your own matplotlib figure)::

    import matplotlib.pyplot as plt
    import ujstab

    result = ujstab.sweep(ujstab.load_config("configs/fig2.toml"), jobs=2)
    fig, ax = plt.subplots(layout="constrained")
    result.plot(ax=ax)

Also: :class:`Model` (plain keywords, :meth:`Model.from_physical` in SI units,
:meth:`Model.chain` for several joints), :func:`natural_frequencies`, :func:`resonance_lines`
(the seed's Eq. 26), :func:`analyze_point` (one operating point) and :func:`forced_response`
(the periodic response the joint drives). Every function checks its
arguments and raises :class:`UjstabError` subclasses that are also ``ValueError``, naming the
argument. The functions live in :mod:`ujstab.api`.

The names below are loaded on first use, so that ``import ujstab`` and ``ujstab --help`` do not
wait for numpy and the numerical modules.
"""

# As the program (the console script), Ctrl-C and SIGTERM are taken over before anything else:
# this module runs first, before ujstab/__main__.py, when the script imports it. The
# interpreter's own _signal module is loaded already; importing signal.py first would take
# milliseconds (it builds enums), in which a Ctrl-C would still show a traceback.
import _signal  # noqa: I001
import sys

_SAY = {_signal.SIGINT: ("interrupted", 130), _signal.SIGTERM: ("terminated (SIGTERM)", 143)}


def _before_main(signum, frame):
    """A signal before ujstab/__main__.py's ``main`` runs: nothing has started, so say it and
    end now (130 for Ctrl-C, 143 for SIGTERM)."""
    what, code = _SAY[signum]
    _write(what)
    import os

    os._exit(code)


def _write(what):
    try:
        sys.stderr.write(f"ujstab: {what}\n")
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):  # no stderr left: the exit code says it
        pass


def _take_signals(program=None):
    """Install :func:`_before_main` for both signals, only as the program itself: the console
    script, or ``python -m ujstab`` (``program``: the path of ujstab/__main__.py, which calls
    this again, as argv[0] names it only then). Another importer (a test runner, a notebook)
    keeps its own signals, and signals that were ignored (nohup, &) stay so. Blocked ones are
    unblocked once handled (see below)."""
    script = getattr(sys, "argv", [""])[0] or ""
    name = script.replace("\\", "/").rsplit("/", 1)[-1]
    if name not in ("ujstab", "ujstab.exe", "ujstab-script.py") and (
            program is None or script != program):
        return
    taken = [signum for signum in _SAY if _signal.getsignal(signum) != _signal.SIG_IGN]
    for signum in taken:
        _signal.signal(signum, _before_main)
    # Started with them blocked (`env --block-signal=INT,TERM ujstab …`, which closes the
    # interpreter's own start-up window, docs/theory.md §14.3): a signal that came meanwhile
    # is pending and arrives here, to the handler; one that comes later arrives at once.
    if taken and hasattr(_signal, "pthread_sigmask"):
        _signal.pthread_sigmask(_signal.SIG_UNBLOCK, taken)


try:
    _take_signals()
except ValueError:  # pragma: no cover (imported outside the main thread: leave them)
    pass

import types  # noqa: E402

# name → the submodule that defines it
_PUBLIC = {
    "Model": "api", "load_config": "api", "natural_frequencies": "api",
    "resonance_lines": "api", "analyze_point": "api", "forced_response": "api", "sweep": "api",
    "SweepResult": "api", "ForcedResponse": "forced",
    "FloquetResult": "floquet", "SolverRangeError": "floquet", "ResonanceLine": "resonance",
    "UjstabError": "errors", "ArgumentError": "errors", "ConfigError": "errors",
}

__all__ = ["__version__", "Model", "load_config", "natural_frequencies", "resonance_lines",
           "analyze_point", "forced_response", "sweep", "SweepResult", "FloquetResult",
           "ForcedResponse", "ResonanceLine",
           "UjstabError", "ArgumentError", "ConfigError", "SolverRangeError"]


def __getattr__(name):
    if name == "__version__":  # importlib.metadata is slow to import
        from ._version import version

        return version()
    if name in _PUBLIC:
        from importlib import import_module

        value = getattr(import_module(f".{_PUBLIC[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ujstab' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """The package's module type: the import system binds every loaded submodule as an
    attribute of its package, and the submodule ujstab.sweep (the grid engine) must not hide
    the function ujstab.sweep. (Import the engine as ``from ujstab.sweep import …``.)"""

    def __setattr__(self, name, value):
        if name == "sweep" and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
