"""The public Python API, re-exported by ``ujstab/__init__.py``: what ``import ujstab`` offers.

Plain keywords in; numpy arrays and result objects out. A user never builds a ``Config``,
``SweepSpec`` or ``Axis``: each function turns its keywords into the tables a config file holds
and validates them with the code that validates a file (:func:`ujstab.config.parse_config`), so a
value is accepted or refused alike from a file, the command line or a script. Bad arguments
raise :class:`~ujstab.errors.ArgumentError` (a :class:`~ujstab.errors.UjstabError` and a
``ValueError``) whose one-line message names the argument.

The command line (ujstab/cli.py) goes through these functions. Nothing here prints, exits or
imports click; matplotlib, joblib and scipy.integrate are imported only by the functions that
need them, so ``import ujstab`` stays fast.

Units: Ω is the dimensionless input speed Ω0 √(J1/k1), α the joint angle [rad], frequencies
are in units of √(k1/J1) (docs/theory.md §2). Physical models (:meth:`Model.from_physical`)
also take speeds in rpm and angles in degrees.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import config as _cfg
from . import floquet
from .chain_config import ChainSpec, PhysicalChainSpec
from .errors import ArgumentError, ConfigError
from .model import Model as _Dimensionless
from .physical import PhysicalSpec, Shaft
from .resonance import RESONANCE_TYPES, ResonanceLine

if TYPE_CHECKING:  # only for type hints: importing them at run time would be slow
    from matplotlib.axes import Axes

    from .exact import OrbitResult
    from .floquet import FloquetResult
    from .forced import ForcedResponse
    from .report import Zone
    from .sweep import SweepResult as _GridResult

Range = tuple[float, float, int]
"""An axis of a sweep: (start, stop, num), num points from start to stop inclusive."""


DEFAULT_NAME = "sweep"
"""The basename of the files :meth:`SweepResult.write` writes when no name was given."""
CHART_FORMATS = ("png", "svg", "pdf")
"""File formats of the charts (``format=``; ``--format`` offers the same)."""
CHART_DPI = 150
"""Default dots per inch of the charts (``dpi=``, ``--dpi``); sets the size of a PNG."""


# ---------------------------------------------------------------------------------------------
# Validation: keywords → config tables → the config validator; its errors name the argument.


def _plain(value: Any) -> Any:
    """numpy scalars, tuples and arrays as the plain ints, floats and lists a TOML file gives."""
    if value is None or isinstance(value, (str, bool)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    return value  # left as it is, for the validator's "must be a number, got …"


def _argument(key: str | None, names: Mapping[str, str]) -> str:
    """The API argument that a config key comes from: 'model.zeta' → 'zeta',
    'sweep.omega.start' → 'omega[0]', 'physical.shaft1.length' → "shaft1['length']"."""
    if key is None:
        return "config"
    if key in names:
        return names[key]
    parts = key.split(".")
    if len(parts) == 3 and parts[1].endswith("]"):  # 'model.shaft[2].gamma' → shafts[1]["gamma"]
        table, number = parts[1][:-1].split("[")
        return f'{table}s[{int(number) - 1}]["{parts[2]}"]'
    if parts[0] == "sweep" and len(parts) == 3:
        return f"{_argument('.'.join(parts[:2]), names)}[{('start', 'stop').index(parts[2])}]"
    if parts[0] == "physical" and len(parts) == 3:
        return f'{parts[1]}["{parts[2]}"]'
    return parts[-1]


_NAMES = {"model.lambda": "lam", "sweep.speed_rpm": "rpm", "physical.yoke_inertia": "yoke_inertia",
          "model.shaft": "shafts", "model.joint": "joints", "physical.shaft": "shafts",
          "physical.joint": "joints"}


def _parse(data: dict, names: Mapping[str, str] | None = None) -> _cfg.Config:
    """:func:`ujstab.config.parse_config` with errors re-raised naming the API argument."""
    try:
        return _cfg.parse_config(data)
    except ConfigError as exc:
        raise ArgumentError(_argument(exc.key, {**_NAMES, **(names or {})}), exc.message) \
            from None


def _check(parameter: str, value: Any, argument: str) -> float:
    """One operating-point value checked against its accepted range; returns it as a float."""
    try:
        from .ranges import check  # the one table of accepted ranges (issue 11)
    except ImportError:  # until it lands: the domain of the equations
        check = _domain_check
    try:
        return check(parameter, value, key=argument)
    except ConfigError as exc:
        raise ArgumentError(argument, exc.message) from None


_DOMAIN = {"omega": (0.0, math.inf, "> 0"), "speed_rpm": (0.0, math.inf, "> 0 rpm"),
           "alpha": (0.0, math.pi / 2, "in [0, π/2 (1.5708)) rad"),
           "alpha_deg": (0.0, 90.0, "in [0, 90)°")}


def _domain_check(parameter, value, key=None):
    low, high, text = _DOMAIN[parameter]
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArgumentError(key, f"must be a number {text}, got {value!r}")
    value = float(value)
    ok = (value > low) if parameter in ("omega", "speed_rpm") else (value >= low)
    if not (math.isfinite(value) and ok and value < high):
        raise ArgumentError(key, f"must be {text}, got {value:g}")
    return value


# ---------------------------------------------------------------------------------------------
# The model.


class Model:
    """A driveline: two elastic shafts linked by a U-joint, dimensionless (docs/theory.md §2).

    All arguments are keywords; the defaults are the seed's model (one element per shaft,
    equal shafts, massless yokes, no damping):

    elements : (p, q), quadratic finite elements of shaft 1 and shaft 2. [-]
    gamma2, mu2 : J2/J1 and k2/k1, inertia and stiffness of shaft 2 relative to shaft 1. [-]
    length_ratio : l2/l1 instead of gamma2, mu2: then γ2 = inertia_ratio · l2/l1 and
        μ2 = rigidity_ratio / (l2/l1); needed to sweep l2/l1. [-]
    inertia_ratio, rigidity_ratio : (ρ2 I2)/(ρ1 I1) and (G2 I2)/(G1 I1), with length_ratio. [-]
    lam : λ = J_d/J1, inertia of each yoke. [-]
    zeta, nu1, nu2, theta2 : damping ζ, ν1, ν2, ϑ2 of docs/theory.md §2. [-]
    modes : None (the nodal finite-element model), or (m1, m2) kept modes per shaft, or
        "auto" (chosen for the Ω range analysed): a reduced model (docs/theory.md §12).

    A driveline in SI units comes from :meth:`from_physical`. Models are immutable and compare
    equal when their parameters are equal.
    """

    __slots__ = ("_spec",)

    def __init__(self, *, elements: Sequence[int] = (1, 1), gamma2: float | None = None,
                 mu2: float | None = None, lam: float = 0.0, zeta: float = 0.0,
                 nu1: float = 0.0, nu2: float = 0.0, theta2: float = 1.0,
                 length_ratio: float | None = None, inertia_ratio: float | None = None,
                 rigidity_ratio: float | None = None,
                 modes: Sequence[int] | str | None = None) -> None:
        given = {"elements": elements, "gamma2": gamma2, "mu2": mu2, "lambda": lam,
                 "zeta": zeta, "nu1": nu1, "nu2": nu2, "theta2": theta2,
                 "length_ratio": length_ratio, "inertia_ratio": inertia_ratio,
                 "rigidity_ratio": rigidity_ratio, "modes": modes}
        table = {k: _plain(v) for k, v in given.items() if v is not None}
        spec = _parse({"model": table}).model
        if spec.modes != "auto":
            _built(spec)  # the assembled model checks what the table alone cannot
        object.__setattr__(self, "_spec", spec)

    @classmethod
    def from_physical(cls, shaft1: Mapping[str, float] | Shaft,
                      shaft2: Mapping[str, float] | Shaft, *, yoke_inertia: float = 0.0,
                      zeta: float | None = None, nu1: float | None = None,
                      nu2: float | None = None, theta2: float | None = None,
                      a1: float | None = None, a2: float | None = None, b1: float | None = None,
                      b2: float | None = None,
                      modes: Sequence[int] | str | None = None) -> Model:
        """A driveline in SI units (the [physical] table of a config file).

        shaft1, shaft2 : the driving and the driven shaft, each a mapping with ``length`` [m],
            ``outer_diameter`` [m], ``shear_modulus`` [Pa], ``density`` [kg/m³] and optionally
            ``inner_diameter`` [m] (0: solid) and ``elements`` (finite elements, default 1).
        yoke_inertia : J_d, inertia of each yoke. [kg·m²]
        zeta, nu1, nu2, theta2 : damping as the seed's dimensionless ratios [-], or
        a1, a2 [1/s], b1, b2 [s] : Rayleigh damping C_i = a_i M_i + b_i K_i (not both kinds).
        modes : a reduced model, as for :class:`Model`.

        Speeds of such a model may be given in rpm (``rpm=``) and angles in degrees
        (``alpha_deg=``) wherever Ω and α are taken.
        """
        shafts = {}
        for name, shaft in (("shaft1", shaft1), ("shaft2", shaft2)):
            if isinstance(shaft, Shaft):
                shaft = shaft.to_toml() | {"inner_diameter": shaft.inner_diameter}
            if not isinstance(shaft, Mapping):
                raise ArgumentError(name, "must be a mapping with length, outer_diameter, "
                                    f"shear_modulus and density, got {type(shaft).__name__}")
            shafts[name] = _plain(shaft)
        damping = {"zeta": zeta, "nu1": nu1, "nu2": nu2, "theta2": theta2, "a1": a1, "a2": a2,
                   "b1": b1, "b2": b2, "modes": modes}
        table = shafts | {"yoke_inertia": _plain(yoke_inertia)} | \
            {k: _plain(v) for k, v in damping.items() if v is not None}
        return cls._from_spec(_parse({"physical": table}).model)

    @classmethod
    def chain(cls, shafts: Sequence[Mapping[str, Any]], joints: Sequence[Mapping[str, Any]], *,
              zeta: float = 0.0, modes: Sequence[int] | str | None = None) -> Model:
        """A chain of S ≥ 2 shafts and S − 1 U-joints, dimensionless (docs/theory.md §13).

        shafts : S mappings, in order from the driven end. Shaft 1 sets the units and takes
            only ``elements`` and ``nu``; the others ``elements``, then ``gamma`` = J_s/J_1 and
            ``mu`` = k_s/k_1, or ``length_ratio`` = l_s/l_1 with ``inertia_ratio`` and
            ``rigidity_ratio``; damping ``nu`` (ν_s) and ``theta`` (ϑ_s). [-]
        joints : S − 1 mappings with ``alpha`` [rad] (or ``alpha_deg`` [°]), ``phase`` [rad]
            (or ``phase_deg`` [°]), the input yoke's angle relative to joint 1's, and ``lambda``
            (J_d/J_1 of each yoke). [-]
        zeta : ζ of shaft 1. [-]
        modes : None (the nodal chain), S counts of fixed-interface modes kept per shaft, or
            "auto": reduced shaft by shaft (docs/theory.md §13.6).

        An ``alpha`` given to :func:`analyze_point` or :func:`sweep` sets every joint's angle;
        without it the joints keep their own.
        """
        table = {"shaft": _tables(shafts, "shafts"), "joint": _tables(joints, "joints"),
                 "zeta": _plain(zeta)}
        if modes is not None:
            table["modes"] = _plain(modes)
        return cls._from_spec(_parse({"model": table}).model)

    @classmethod
    def chain_from_physical(cls, shafts: Sequence[Mapping[str, Any]],
                            joints: Sequence[Mapping[str, Any]], *,
                            modes: Sequence[int] | str | None = None) -> Model:
        """A chain of S ≥ 2 shafts and S − 1 U-joints in SI units (docs/theory.md §13).

        shafts : S mappings, from the driven end, each with the keys of a shaft of
            :meth:`from_physical` and Rayleigh damping ``a`` [1/s] and ``b`` [s]
            (C_s = a M_s + b K_s; b of shaft 1 must be > 0 when any coefficient is).
        joints : S − 1 mappings with ``alpha_deg`` [°] (or ``alpha`` [rad]), ``phase_deg`` [°]
            (or ``phase`` [rad]) and ``yoke_inertia`` [kg·m²].
        modes : a reduced chain, as for :meth:`chain`.
        """
        table = {"shaft": _tables(shafts, "shafts"), "joint": _tables(joints, "joints")}
        if modes is not None:
            table["modes"] = _plain(modes)
        return cls._from_spec(_parse({"physical": table}).model)

    @classmethod
    def _from_spec(cls, spec: _cfg.ModelSpec | PhysicalSpec) -> Model:
        model = cls.__new__(cls)
        object.__setattr__(model, "_spec", spec)
        return model

    def __setattr__(self, name, value):
        raise AttributeError("a ujstab.Model is immutable")

    def __eq__(self, other):
        return isinstance(other, Model) and self._spec == other._spec

    def __hash__(self):
        return hash(self._spec)

    def __repr__(self):
        table = self.to_dict()
        if self.is_chain:
            kind = "chain_from_physical" if self.is_physical else "chain"
            return f"Model.{kind}({table})"
        if self.is_physical:
            return f"Model.from_physical({table})"
        text = ", ".join(f"{'lam' if k == 'lambda' else k}={v!r}" for k, v in table.items())
        return f"Model({text})"

    def to_dict(self) -> dict:
        """The model as the [model] or [physical] table of a config file."""
        return self._spec.to_toml()

    @property
    def is_physical(self) -> bool:
        """True for a driveline given in SI units (:meth:`from_physical`)."""
        return self._spec.table == "physical"

    @property
    def is_chain(self) -> bool:
        """True for a chain of shafts and joints (:meth:`chain`, :meth:`chain_from_physical`)."""
        return getattr(self._spec, "joints", None) is not None

    def dimensionless(self, length_ratio: float | None = None) -> _Dimensionless:
        """The dimensionless :class:`ujstab.model.Model` the solvers use, optionally with
        shaft 2 at another l2/l1 (needs ``length_ratio`` or a physical model)."""
        if length_ratio is not None:
            length_ratio = _positive(length_ratio, "length_ratio")
            if self.is_chain:
                raise ArgumentError("length_ratio", "not for a chain: give each shaft's "
                                    "length_ratio in Model.chain (or sweep length_ratio=)")
            if not self.is_physical and self._spec.length_ratio is None:
                raise ArgumentError("length_ratio", "the model is given by gamma2/mu2; build "
                                    "it with length_ratio= to vary l2/l1")
        return _built(self._spec, length_ratio)

    @property
    def elements(self) -> tuple[int, ...]:
        """(p, q): finite elements of shaft 1 and shaft 2 (of every shaft of a chain)."""
        return tuple(self.dimensionless().elements)

    @property
    def parameters(self) -> dict[str, Any]:
        """The dimensionless groups γ2, μ2, λ, ζ, ν1, ν2, ϑ2 (keys gamma2, mu2, lam, zeta, nu1,
        nu2, theta2), derived from SI values for a physical model. [-]

        For a chain: tuples ``gamma``, ``mu`` (shafts 2..S), ``lam`` (per joint), ``nu`` (every
        shaft), ``theta`` (shafts 2..S), joint angles ``alpha`` and phases ``phase`` [rad], and
        ``zeta``.
        """
        m = self.dimensionless()
        if self.is_chain:
            return {"gamma": m.gamma, "mu": m.mu, "lam": m.lam, "zeta": m.zeta, "nu": m.nu,
                    "theta": m.theta, "alpha": m.alpha, "phase": m.phase}
        return {"gamma2": m.gamma2, "mu2": m.mu2, "lam": m.lam, "zeta": m.zeta, "nu1": m.nu1,
                "nu2": m.nu2, "theta2": m.theta2}

    @property
    def length_ratio(self) -> float | None:
        """l2/l1 where known (given, physical, or 1 for equal shafts), else None. [-]"""
        return self._spec.effective_length_ratio

    @property
    def torque_unit(self) -> float | None:
        """k1, the torsional stiffness of shaft 1, for a physical model (a torque in units of
        k1·rad times this is in N·m), else None. [N·m/rad]"""
        if not self.is_physical:
            return None
        if self.is_chain:
            return self._spec.shafts[0].shaft.stiffness
        return self._spec.derived().stiffness1

    @property
    def rpm_per_omega(self) -> float | None:
        """The input speed Ω0 at Ω = 1 for a physical model, else None. [rpm]"""
        return self._spec.rpm_from_omega(1.0) if self.is_physical else None

    def rpm_from_omega(self, omega: float | np.ndarray) -> float | np.ndarray:
        """Input speed [rpm] of the dimensionless speed Ω (physical models only)."""
        return self._physical("rpm_from_omega").rpm_from_omega(omega)

    def omega_from_rpm(self, rpm: float | np.ndarray) -> float | np.ndarray:
        """Dimensionless speed Ω of an input speed [rpm] (physical models only)."""
        return self._physical("omega_from_rpm").omega_from_rpm(rpm)

    def hz_from_omega(self, omega: float | np.ndarray) -> float | np.ndarray:
        """Frequency [Hz] of a dimensionless natural frequency ω (physical models only)."""
        return self._physical("hz_from_omega").hz_from_omega(omega)

    def _physical(self, what: str) -> PhysicalSpec:
        if not self.is_physical:
            raise ArgumentError("model", f"{what} needs a physical model (Model.from_physical "
                                "or a config with [physical]): the unit comes from the shafts")
        return self._spec


def _tables(rows: Any, argument: str) -> list[dict]:
    """A sequence of mappings (shafts or joints of a chain) as the list of tables of a file."""
    if isinstance(rows, (str, bytes, Mapping)) or not isinstance(rows, Sequence) or \
            not all(isinstance(row, Mapping) for row in rows):
        raise ArgumentError(argument, f"must be a list of mappings (one per {argument[:-1]}), "
                            f"got {type(rows).__name__}")
    return [_plain(row) for row in rows]


def _built(spec, length_ratio=None):
    """``spec.model(length_ratio)`` with its errors naming the API argument."""
    try:
        return spec.model(length_ratio)
    except ConfigError as exc:
        raise ArgumentError(_argument(exc.key, _NAMES), exc.message) from None


def _positive(value, argument):
    value = _plain(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not (math.isfinite(value) and value > 0):
        raise ArgumentError(argument, f"must be a finite number > 0, got {value!r}")
    return float(value)


def _model_spec(model: Any, argument: str = "model") -> _cfg.ModelSpec | PhysicalSpec:
    """The model spec of anything that describes a model: a :class:`Model`, a loaded config,
    or (for those who build them) a ModelSpec, PhysicalSpec or dimensionless model."""
    if isinstance(model, Model):
        return model._spec
    if isinstance(model, _cfg.Config):
        return model.model
    if isinstance(model, (_cfg.ModelSpec, PhysicalSpec, ChainSpec, PhysicalChainSpec)):
        return model
    if isinstance(model, _Dimensionless):
        return _cfg.ModelSpec(tuple(model.elements), model.gamma2, model.mu2, model.lam,
                              model.zeta, model.nu1, model.nu2, model.theta2)
    raise ArgumentError(argument, "must be a ujstab.Model or a config from ujstab.load_config, "
                        f"got {type(model).__name__}")


def _as_model(model: Any, argument: str = "model") -> Model:
    return model if isinstance(model, Model) else Model._from_spec(_model_spec(model, argument))


# ---------------------------------------------------------------------------------------------
# Configs, frequencies and resonance lines.


def load_config(path: str | os.PathLike) -> _cfg.Config:
    """Read and validate a TOML config file (as ``ujstab sweep CONFIG`` does).

    Pass the result to :func:`sweep` (its [sweep] grid), or anywhere a model is taken. Raises
    :class:`~ujstab.errors.ConfigError` (a ValueError) naming the file and key on any problem.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise ArgumentError("path", f"must be a file path, got {type(path).__name__}")
    return _cfg.load_config(path)


def natural_frequencies(model: Model | _cfg.Config, alpha: float = 0.0) -> np.ndarray:
    """Natural frequencies ω_i in units of √(k1/J1), ascending, shape (n,). [-]

    alpha : joint angle [rad]; above 0 the frequencies of the time-averaged undamped system.
    For a physical model, ``model.hz_from_omega(ω)`` gives them in Hz.
    """
    from .resonance import natural_frequencies as frequencies

    spec = _model_spec(model)
    alpha = _check("alpha", alpha, "alpha")
    return frequencies(_built(spec), alpha)


def resonance_lines(model: Model | _cfg.Config, *, alpha: float = 0.0,
                    types: Iterable[str] = RESONANCE_TYPES,
                    orders: Iterable[int] = (1, 2)) -> list[ResonanceLine]:
    """The resonance speeds Ω of the seed's Eq. 26 (docs/theory.md §7), as ResonanceLine.

    types : among "harmonic" ω_i/2k, "subharmonic" ω_i/(2k−1), "sum" (ω_i+ω_j)/2k and
        "difference" (ω_j−ω_i)/2k.
    orders : the orders k ≥ 1.
    alpha : joint angle [rad] of the (time-averaged) frequencies; 0 gives the seed's Table II.
    Each line has ``type``, ``i``, ``j``, ``k``, ``omega`` and ``label`` (e.g. "S11", "C12+1").
    """
    from .resonance import natural_frequencies as frequencies
    from .resonance import resonance_lines as lines

    spec = _model_spec(model)
    if isinstance(types, str):
        types = [types]
    for argument, value in (("types", types), ("orders", orders)):
        if not isinstance(value, Iterable) or isinstance(value, (str, bytes)):
            raise ArgumentError(argument, f"must be a list, got {value!r}")
    plot = _parse({"plot": {"resonances": _plain(list(types)), "orders": _plain(list(orders))}},
                  {"plot.resonances": "types"}).plot
    alpha = _check("alpha", alpha, "alpha")
    found = lines(frequencies(_built(spec), alpha), plot.resonances, plot.orders)
    return [replace(line, omega=float(line.omega)) for line in found]


# ---------------------------------------------------------------------------------------------
# One operating point.


def solver_settings(model: Model | _cfg.Config, *, tolerance: float | None = None,
                    resolution: float | None = None, method: str | None = None,
                    about: str | None = None) -> _cfg.SolverSpec:
    """The checked solver settings: the given ones, else the config's [solver], else defaults."""
    _model_spec(model)
    source = model.solver if isinstance(model, _cfg.Config) else _cfg.SolverSpec()
    return _parse({"solver": _solver_table(source, tolerance=tolerance, resolution=resolution,
                                           method=method, about=about)}).solver


def _solver_table(source: _cfg.SolverSpec, **given) -> dict:
    table = {"tolerance": source.tolerance, "method": source.method,
             "resolution": source.resolution, "about": source.about}
    table.update({k: _plain(v) for k, v in given.items() if v is not None})
    return table


def operating_point(model: Model | _cfg.Config, omega: float | None = None,
                    alpha: float | None = None, *, rpm: float | None = None,
                    alpha_deg: float | None = None) -> tuple[float, float]:
    """(Ω [-], α [rad]) from exactly one of omega and rpm (physical models) and exactly one of
    alpha [rad] and alpha_deg [°], each checked against its accepted range."""
    return _point(_model_spec(model), omega, alpha, rpm, alpha_deg)


def _point(spec, omega, alpha, rpm, alpha_deg) -> tuple[float, float]:
    if omega is not None and rpm is not None:
        raise ArgumentError("rpm", "give either omega or rpm, not both")
    if rpm is not None:
        if not hasattr(spec, "omega_from_rpm"):  # a PhysicalSpec, or a chain in SI units
            raise ArgumentError("rpm", "needs a physical model (the rpm scale comes from the "
                                "shaft data); give the dimensionless omega instead")
        omega = float(spec.omega_from_rpm(_check("speed_rpm", rpm, "rpm")))
        omega = _check("omega", omega, "rpm")
    elif omega is None:
        raise ArgumentError("omega", "missing; give omega (dimensionless) or rpm (with a "
                            "physical model)")
    else:
        omega = _check("omega", omega, "omega")
    if alpha is not None and alpha_deg is not None:
        raise ArgumentError("alpha_deg", "give either alpha [rad] or alpha_deg [°], not both")
    if alpha_deg is not None:
        alpha = math.radians(_check("alpha_deg", alpha_deg, "alpha_deg"))
    elif alpha is None:
        raise ArgumentError("alpha", "missing; give alpha [rad] or alpha_deg [°]")
    else:
        alpha = _check("alpha", alpha, "alpha")
    return omega, alpha


def analyze_point(model: Model | _cfg.Config, omega: float | None = None,
                  alpha: float | None = None, *, rpm: float | None = None,
                  alpha_deg: float | None = None, tolerance: float | None = None,
                  resolution: float | None = None, method: str | None = None,
                  about: str | None = None) -> FloquetResult | OrbitResult:
    """Floquet multipliers, max|ρ|, verdict and zone type at one operating point.

    omega : dimensionless input speed Ω [-] (or ``rpm`` [rpm] for a physical model).
    alpha : joint angle α [rad] (or ``alpha_deg`` [°]).
    tolerance : unstable where max|ρ| > 1 + tolerance (default 1e-6, or the config's).
    resolution : multiplies the step count (error ∝ resolution⁻⁶); default 1.
    method : "magnus6" (|Δρ| ≤ 1e-8, fast) or "dop853" (scipy's DOP853 at rtol 1e-12, slow).
    about : "kinematic" (linearized about the rigid kinematic motion, the seed's method,
        docs/theory.md §5) or "orbit" (about the exact periodic orbit, found by shooting, §10).

    Returns a :class:`ujstab.floquet.FloquetResult` (``about="kinematic"``) or a
    :class:`ujstab.exact.OrbitResult` (``about="orbit"``; a
    :class:`ujstab.chain_exact.ChainOrbit` for a chain; ``success`` False and ``stable``
    None where no orbit is found). Both have ``multipliers`` (sorted by decreasing modulus),
    ``rho_max``, ``stable``, ``zone`` and ``steps``.
    """
    spec = _model_spec(model)
    solver = solver_settings(model, tolerance=tolerance, resolution=resolution, method=method,
                             about=about)
    if getattr(spec, "joints", None) is not None:
        return _chain_point(model, spec, solver, omega, alpha, rpm, alpha_deg)
    omega, alpha = _point(spec, omega, alpha, rpm, alpha_deg)
    if spec.modes is not None:  # a reduced model: "auto" chooses its modes for this Ω
        if solver.about == "orbit":
            from .reduction import EXACT_REFUSAL

            raise ArgumentError("about", EXACT_REFUSAL)
        spec = replace(spec, omega_range=(omega, omega))
    dimensionless = _built(spec)
    try:
        from .resources import check_point

        check_point(dimensionless, omega, alpha, solver)  # time and memory, before starting
        if solver.about == "orbit":
            from . import exact

            omega_max, damping = floquet.model_rates(dimensionless)
            exact.step_count(omega, alpha, omega_max, solver.resolution, damping)
            return exact.periodic_orbit(dimensionless, omega, alpha, tolerance=solver.tolerance,
                                        resolution=solver.resolution,
                                        method="dop853" if solver.method == "dop853" else "rk8")
        return floquet.analyze_point(dimensionless, omega, alpha, solver.tolerance,
                                     solver.resolution, solver.method)
    except floquet.SolverRangeError as exc:
        raise ArgumentError("omega", str(exc)) from None


def _bound_chain(model, spec, speeds, alpha, rpm, alpha_deg):
    """(chain, omegas, α) for points of a chain at ``speeds`` (Ω, or rpm with ``rpm`` set): α
    (if given) sets every joint's angle, or the joint a config's [sweep] varies; without α
    the joints keep their own angles and α is the angle of the joint a sweep would vary
    (default the last). A reduced chain's "auto" modes follow the points' Ω range."""
    keep = alpha is None and alpha_deg is None
    points = [_point(spec, None if rpm is not None else v, 0.0 if keep else alpha,
                     v if rpm is not None else None, alpha_deg) for v in speeds]
    omegas, alpha = [w for w, _ in points], points[0][1]
    joint = model.sweep.joint if isinstance(model, _cfg.Config) and model.sweep else None
    if spec.modes is not None:
        spec = replace(spec, omega_range=(min(omegas), max(omegas)))
    chain = _built(spec)
    if keep:
        chain, alpha = chain.with_axis("none"), float(chain.alpha[(joint or chain.joints) - 1])
    else:
        chain = chain.with_axis(joint or "all")
    return chain, omegas, alpha


def _chain_point(model, spec, solver, omega, alpha, rpm, alpha_deg):
    """:func:`analyze_point` of a chain: α (if given) sets every joint's angle, or the joint a
    config's [sweep] varies; without α the joints keep their own angles and the result's
    ``alpha`` is the angle of the joint a sweep would vary (default the last)."""
    if spec.modes is not None and solver.about == "orbit":
        from .reduction import EXACT_REFUSAL

        raise ArgumentError("about", EXACT_REFUSAL)
    chain, (omega,), alpha = _bound_chain(model, spec, [omega], alpha, rpm, alpha_deg)
    if solver.about == "orbit":  # the reference shooting of docs/theory.md §13.5
        from . import chain_exact

        return chain_exact.periodic_orbit(chain, omega, alpha, tolerance=solver.tolerance)
    try:
        from .resources import check_point

        check_point(chain, omega, alpha, solver)
        return floquet.analyze_point(chain, omega, alpha, solver.tolerance, solver.resolution,
                                     solver.method)
    except floquet.SolverRangeError as exc:
        raise ArgumentError("omega", str(exc)) from None


def forced_response(model: Model | _cfg.Config, omega: float | Sequence[float] | None = None,
                    alpha: float | None = None, *, rpm: float | Sequence[float] | None = None,
                    alpha_deg: float | None = None,
                    resolution: float | None = None) -> ForcedResponse:
    """The periodic forced response of the linearized equations (docs/theory.md §11) at one
    joint angle and one or several speeds: what the kinematic motion's non-uniform output
    speed drives where the driveline is stable or not.

    omega : dimensionless speed Ω [-], or a sequence of them (or ``rpm`` [rpm] for a
        physical model); alpha : joint angle [rad] (or ``alpha_deg`` [°]).
    resolution : multiplies the step count, as for :func:`analyze_point`.

    Returns a :class:`ujstab.forced.ForcedResponse` with (B,) arrays, one entry per speed:
    ``twist1``, ``twist2`` (peak twist of shaft 1 and 2 [rad]), ``torque1`` (peak torque of
    shaft 1 at the joint [k1·rad]; × ``model.torque_unit`` gives N·m for a physical model)
    and ``response`` ("finite", or "resonant" where there is none or it exceeds
    ujstab.forced.TWIST_BOUND, with NaN numbers).

    For a chain of shafts (docs/theory.md §13.7; nodal or reduced) it returns a
    :class:`ujstab.chain_forced.ChainForcedResponse`, which also has ``twist`` (B, S) and
    ``torque`` (B, J): every shaft's twist and the torque at every joint. ``alpha`` (if
    given) sets the angle of every joint, or of the joint a config's [sweep] varies; without
    it the joints keep their own angles. A reduced two-shaft model (``modes``) is analysed
    with the basis its [model] chooses; under ``modes = "auto"`` each speed with its own
    (docs/theory.md §12), as charts do, and then ``initial_state`` and ``monodromy`` are NaN
    beyond a speed's own basis (:func:`ujstab.forced.joined`).
    """
    from . import forced, reduction

    spec = _model_spec(model)
    chain = getattr(spec, "joints", None) is not None
    solver = solver_settings(model, resolution=resolution)
    speeds = rpm if rpm is not None else omega
    many = isinstance(speeds, (Sequence, np.ndarray)) and not isinstance(speeds, str)
    values = list(np.ravel(speeds)) if many else [speeds]
    if many and not values:
        raise ArgumentError("rpm" if rpm is not None else "omega", "must not be empty")
    if chain:
        from . import chain_forced

        system, omegas, angle = _bound_chain(model, spec, values, alpha, rpm, alpha_deg)
        try:
            return chain_forced.forced_responses(system, np.array(omegas), angle,
                                                 solver.resolution)
        except floquet.SolverRangeError as exc:
            raise ArgumentError("omega", str(exc)) from None
    points = [_point(spec, None if rpm is not None else v, alpha,
                     v if rpm is not None else None, alpha_deg) for v in values]
    omegas, alpha = np.array([w for w, _ in points]), points[0][1]
    if spec.modes is not None:  # a reduced model: "auto" chooses each speed's modes
        spec = replace(spec, omega_range=(omegas.min(), omegas.max()))
    try:  # (the step limit of ujstab.floquet.MAX_STEPS, as for analyze_point)
        parts = [(forced.forced_responses(part, omegas[where], alpha, solver.resolution), where)
                 for part, where in reduction.speed_groups(_built(spec), omegas)]
    except floquet.SolverRangeError as exc:
        raise ArgumentError("omega", str(exc)) from None
    return parts[0][0] if len(parts) == 1 else forced.joined(parts, len(omegas))


# ---------------------------------------------------------------------------------------------
# Stability charts.


def chart_format(fmt: str, dpi: float) -> tuple[str, float]:
    """Checked (format, dpi) of a chart file: one of :data:`CHART_FORMATS`, 10 ≤ dpi ≤ 1200."""
    if fmt not in CHART_FORMATS:
        raise ArgumentError("format", f"must be one of {', '.join(CHART_FORMATS)}, got {fmt!r}")
    dpi = _plain(dpi)
    if isinstance(dpi, bool) or not isinstance(dpi, (int, float)) or not 10 <= dpi <= 1200:
        raise ArgumentError("dpi", f"must be a number from 10 to 1200, got {dpi!r}")
    return fmt, float(dpi)



def jobs_count(jobs: int) -> int:
    """Workers for ``jobs``: a count ≥ 1, or as in joblib −1 for all cores, −2 for all but one;
    at most the number of cores."""
    if isinstance(jobs, bool) or not isinstance(jobs, numbers.Integral) or jobs == 0:
        raise ArgumentError("jobs", f"must be a whole number ≥ 1, or −1 for all cores, got "
                            f"{jobs!r}")
    jobs = int(jobs)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        (os.cpu_count() or 1)
    if jobs < 0:
        if cores + 1 + jobs < 1:
            raise ArgumentError("jobs", f"{jobs} leaves no worker on {cores} cores")
        jobs = cores + 1 + jobs
    return min(jobs, cores)  # more workers than cores only cost memory (issue 11)


_Y_TWINS = (("alpha", "alpha_deg"), ("phase", "phase_deg"), ("length_ratio",))


def _sweep_table(base: dict, chain: bool, **given) -> dict:
    """The [sweep] table: ``base`` (a config's) with the given axes put in place. Giving omega
    or rpm (key speed_rpm) replaces the x axis; giving alpha or alpha_deg (phase or phase_deg)
    replaces both twins, and a range given for any y key removes the config's other y range."""
    table = dict(base)
    given = {k: _plain(v) for k, v in given.items() if v is not None}
    if {"omega", "speed_rpm"} & set(given):
        for key in ("omega", "speed_rpm"):
            table.pop(key, None)
    for twins in _Y_TWINS:
        if set(twins) & set(given):
            for key in twins:
                table.pop(key, None)
    y_keys = [key for twins in _Y_TWINS for key in twins]
    if any(isinstance(v, list) for k, v in given.items() if k in y_keys):
        for key in y_keys:  # only one y axis: a new range replaces the config's
            if isinstance(table.get(key), list):
                del table[key]
    table.update(given)
    if "omega" not in table and "speed_rpm" not in table:
        raise ArgumentError("omega", "missing; give the speed axis as omega=(start, stop, num) "
                            "(or rpm=(start, stop, num) with a physical model)")
    if not chain and not {"alpha", "alpha_deg", "length_ratio"} & set(table):
        raise ArgumentError("alpha", "missing; give alpha=(start, stop, num) [rad] (or "
                            "alpha_deg=… [°]), or length_ratio=(start, stop, num) with alpha "
                            "as one angle")
    return table


def sweep(model_or_config: Model | _cfg.Config, omega: Range | None = None,
          alpha: Range | float | None = None, length_ratio: Range | float | None = None, *,
          rpm: Range | None = None, alpha_deg: Range | float | None = None,
          phase: Range | None = None, phase_deg: Range | None = None,
          joint: int | None = None, shaft: int | None = None,
          tolerance: float | None = None, resolution: float | None = None,
          method: str | None = None, about: str | None = None, jobs: int = 2,
          progress: Callable[[int, int], Any] | None = None, name: str | None = None,
          title: str | None = None) -> SweepResult:
    """A stability chart: Floquet analysis at every point of a grid over Ω and α (or l2/l1).

    model_or_config : a :class:`Model`, or a config from :func:`load_config` (its [sweep] grid,
        [solver] and [plot] are the defaults; the keywords below replace them).
    omega : the x axis (start, stop, num) of the dimensionless speed Ω [-]; or ``rpm`` [rpm]
        for a physical model.
    alpha : the y axis (start, stop, num) of joint angles [rad] (or ``alpha_deg`` [°]); or
    length_ratio : the y axis (start, stop, num) of l2/l1, with ``alpha`` one angle. Exactly
        one of the two is a range; a number for length_ratio with an α range fixes l2/l1.
    phase, phase_deg : for a chain (:meth:`Model.chain`), the y axis (start, stop, num) of
        the phase ψ of joint ``joint`` (default the last) [rad] or [°].
    joint : for a chain, the joint whose angle an ``alpha`` range varies (default: every
        joint) or whose phase ``phase`` varies. Without alpha a chain keeps its joint angles.
    shaft : for a chain, the shaft whose l_s/l_1 ``length_ratio`` varies (default the last).
    tolerance, resolution, method, about : the solver, as for :func:`analyze_point`.
    jobs : parallel worker processes; −1 means all cores. Results do not depend on it.
    progress : called as ``progress(points_done, points_total)`` while rows finish.
    name, title : the basename of the files :meth:`SweepResult.write` writes (default: the
        config's name, else "sweep") and the chart's title.

    Returns a :class:`SweepResult`. Example::

        result = ujstab.sweep(ujstab.Model(), omega=(0.1, 6, 200), alpha=(0, 1.2, 100))
    """
    spec = _model_spec(model_or_config, "model_or_config")
    base = model_or_config if isinstance(model_or_config, _cfg.Config) else _cfg.Config()
    data = base.to_toml()
    data[spec.table] = spec.to_toml()
    data.pop("model" if spec.table == "physical" else "physical", None)
    chain = getattr(spec, "joints", None) is not None
    if not chain:
        for argument, value in (("phase", phase), ("phase_deg", phase_deg), ("joint", joint),
                                ("shaft", shaft)):
            if value is not None:
                raise ArgumentError(argument, "only for a chain of shafts (Model.chain)")
    data["sweep"] = _sweep_table(data.get("sweep", {}), chain, omega=omega, speed_rpm=rpm,
                                 alpha=alpha, alpha_deg=alpha_deg, length_ratio=length_ratio,
                                 phase=phase, phase_deg=phase_deg, joint=joint, shaft=shaft)
    data["solver"] = _solver_table(base.solver, tolerance=tolerance, resolution=resolution,
                                   method=method, about=about)
    for key, value in (("name", name), ("title", title)):
        if value is not None:
            data[key] = _plain(value)
    data.setdefault("name", DEFAULT_NAME)
    conf = _parse(data)
    jobs = jobs_count(jobs)
    if progress is not None and not callable(progress):
        raise ArgumentError("progress", f"must be callable as progress(done, total), got "
                            f"{type(progress).__name__}")
    return run_config(conf, jobs=jobs, progress=progress)


def run_config(conf: _cfg.Config, jobs: int = 2,
        progress: Callable[[int, int], Any] | None = None) -> SweepResult:
    """The chart of a validated config with a [sweep] (what :func:`sweep` and the CLI call)."""
    from .sweep import check_grid, run_sweep

    if conf.sweep is None:
        raise ArgumentError("model_or_config", "has no [sweep] table; give omega= and alpha= "
                            "(or length_ratio=)")
    try:
        check_grid(conf)
    except floquet.SolverRangeError as exc:
        raise ArgumentError("omega", str(exc)) from None
    return SweepResult(conf, run_sweep(conf, jobs=jobs, progress=progress))


class SweepResult:
    """A computed stability chart: plain numpy arrays, a plot and the CLI's files.

    Rows are values of α (or l2/l1), columns values of Ω; every (ny, nx) array is indexed
    ``[row, column]``.

    omega : (nx,) dimensionless speeds Ω. [-]      speed_rpm : (nx,) or None. [rpm]
    alpha : (ny,) joint angle of each row. [rad]    alpha_deg : (ny,) or None. [°]
    length_ratio : (ny,) l2/l1 of each row (NaN where the model gives γ2, μ2 only). [-]
    phase : (ny,) for a phase sweep of a chain, ψ of the swept joint, else None. [rad]
    y_name : "alpha", "length_ratio" or "phase", what the rows vary; ``y`` is that array.
    rho_max : (ny, nx) largest Floquet multiplier modulus max|ρ|. [-]
    multipliers : (ny, nx, 2n) complex, sorted by decreasing modulus. [-]
    stable, unstable : (ny, nx) bool verdicts (both False where there is no verdict).
    zone : (ny, nx) "harmonic", "subharmonic", "combination", or "" where stable.
    failed : (ny, nx) True where no periodic orbit was found (``about="orbit"`` only).
    steps : (ny, nx) integration steps per period at each point.
    twist1, twist2 : (ny, nx) peak twist of shaft 1 and shaft 2 in the periodic forced
        response (docs/theory.md §11); NaN where there is no number. [rad]
    torque1 : (ny, nx) peak torque of shaft 1 at the joint; NaN where there is no number.
        [k1·rad] (``torque1_nm`` [N·m] for a physical model, else None).
    response : (ny, nx) "finite", "resonant" (no forced response, or one beyond
        ujstab.forced.TWIST_BOUND), or "" where no orbit was found.
    orbit : (ny, nx) "converged", "failed" or "resonant" with about="orbit", else None.
    The forced response is computed for two-shaft nodal models (not for chains or reduced
    models: there these arrays are None).
    tolerance, seconds, about, name, title, model, config : how it was computed.
    """

    def __init__(self, config: _cfg.Config, result: _GridResult) -> None:
        self.config = config
        """The resolved config (every default filled in), as written to NAME.toml."""
        self.grid = result
        """The :class:`ujstab.sweep.SweepResult` underneath, as the report module takes it."""

    def __repr__(self):
        ny, nx = self.shape
        return (f"<SweepResult {self.name!r}: {nx} × {ny} points over Ω and {self.y_name}, "
                f"{100 * self.unstable_fraction:.1f}% unstable, about {self.about}>")

    omega = property(lambda self: self.grid.omega, doc="(nx,) speeds Ω of the columns. [-]")
    alpha = property(lambda self: self.grid.alpha, doc="(ny,) joint angles of the rows. [rad]")
    length_ratio = property(lambda self: self.grid.length_ratio, doc="(ny,) l2/l1. [-]")
    phase = property(lambda self: self.grid.phase,
                     doc="(ny,) ψ of the swept joint for a phase sweep of a chain, else None. "
                         "[rad]")
    y_name = property(lambda self: self.grid.y_name,
                      doc='"alpha", "length_ratio" or (chains) "phase".')
    y = property(lambda self: self.grid.y, doc="(ny,) the row values (y_name's array).")
    rho_max = property(lambda self: self.grid.rho_max, doc="(ny, nx) max|ρ|. [-]")
    multipliers = property(lambda self: self.grid.multipliers, doc="(ny, nx, 2n) ρ. [-]")
    zone = property(lambda self: self.grid.zone, doc="(ny, nx) zone types, '' where stable.")
    steps = property(lambda self: self.grid.steps, doc="(ny, nx) steps per period.")
    stable = property(lambda self: self.grid.stable, doc="(ny, nx) max|ρ| ≤ 1 + tolerance.")
    unstable = property(lambda self: self.grid.unstable, doc="(ny, nx) max|ρ| > 1 + tolerance.")
    failed = property(lambda self: self.grid.failed, doc="(ny, nx) no periodic orbit found.")
    twist1 = property(lambda self: self.grid.twist1,
                      doc="(ny, nx) peak forced twist of shaft 1; NaN: no number. [rad]")
    twist2 = property(lambda self: self.grid.twist2,
                      doc="(ny, nx) peak forced twist of shaft 2; NaN: no number. [rad]")
    torque1 = property(lambda self: self.grid.torque1,
                       doc="(ny, nx) peak torque of shaft 1 at the joint; NaN: no number. "
                           "[k1·rad]")
    torque1_nm = property(lambda self: self.grid.torque1_nm,
                          doc="(ny, nx) torque1 in N·m for a physical model, else None. [N·m]")
    response = property(lambda self: self.grid.response,
                        doc='(ny, nx) "finite", "resonant", or "" where no orbit was found.')
    orbit = property(lambda self: self.grid.orbit,
                     doc='(ny, nx) "converged", "failed" or "resonant" (about="orbit"), '
                         'else None.')
    speed_rpm = property(lambda self: self.grid.speed_rpm, doc="(nx,) [rpm], or None.")
    alpha_deg = property(lambda self: self.grid.alpha_deg, doc="(ny,) [°], or None.")
    tolerance = property(lambda self: self.grid.tolerance, doc="The verdict's tolerance. [-]")
    seconds = property(lambda self: self.grid.seconds, doc="Wall time of the computation. [s]")
    about = property(lambda self: self.grid.about, doc='"kinematic" or "orbit".')
    shape = property(lambda self: self.grid.shape, doc="(ny, nx).")
    unstable_fraction = property(lambda self: self.grid.unstable_fraction,
                                 doc="Share of the grid points that are unstable.")
    name = property(lambda self: self.config.name, doc="Basename of the written files.")
    title = property(lambda self: self.config.title, doc="The chart's title, or None.")

    @property
    def model(self) -> Model:
        """The model the chart was computed for."""
        return Model._from_spec(self.config.model)

    def zones(self) -> list[Zone]:
        """The unstable Ω intervals of each row with their Eq. 26 label (NAME_zones.csv)."""
        from .report import resolved_modes, row_lines, zones

        return zones(self.grid, row_lines(self.config, self.grid),
                     resolved_modes(self.config, self.grid))

    def plot(self, ax: Axes | None = None, *, title: str | None = None,
             lines: str | None = None, shade: str | None = None,
             resonances: Iterable[str] | None = None,
             orders: Iterable[int] | None = None) -> Axes:
        """Draw the chart into ``ax`` and return it: unstable points shaded, the Eq. 26 lines
        and the zone labels, physical units where the sweep was given in them.

        ax : a matplotlib Axes of your figure; by default a new pyplot figure (as pandas does).
        title : the chart's title (default: the config's, if any).
        lines : "alpha0" (straight lines at α = 0) or "averaged" (time-averaged frequencies).
        shade : "binary" (one grey) or "growth" (by the Floquet exponent, with a colour bar).
        resonances, orders : which Eq. 26 lines to draw (types and orders k).
        Defaults are the config's [plot] table.
        """
        from .report import chart, row_lines

        conf = self.config
        given = {"lines": lines, "shade": shade,
                 "resonances": None if resonances is None else list(resonances),
                 "orders": None if orders is None else list(orders)}
        if any(v is not None for v in given.values()):
            data = conf.to_toml()
            data["plot"].update({k: _plain(v) for k, v in given.items() if v is not None})
            conf = _parse(data)
        if ax is None:
            import matplotlib.pyplot as plt

            ax = plt.figure(figsize=(11, 6.5), layout="constrained").add_subplot()
        elif not (hasattr(ax, "figure") and hasattr(ax, "pcolormesh")):
            raise ArgumentError("ax", f"must be a matplotlib Axes, got {type(ax).__name__}")
        if title is not None and not isinstance(title, str):
            raise ArgumentError("title", f"must be a string, got {title!r}")
        chart(conf, self.grid, row_lines(conf, self.grid), title or conf.title, ax=ax)
        return ax

    def write(self, out_dir: str | os.PathLike, *, format: str = "png",
              dpi: float = CHART_DPI) -> list[Path]:
        """Write the files ``ujstab sweep`` writes into ``out_dir``; returns their paths.

        NAME.png (or .svg, .pdf: ``format``, at ``dpi`` dots per inch), NAME_grid.csv,
        NAME_resonances.csv, NAME_zones.csv and NAME.toml (the resolved config). They appear
        only when all are complete.
        """
        from .report import write_sweep_outputs

        fmt, dpi = chart_format(format, dpi)
        if not isinstance(out_dir, (str, os.PathLike)) or not str(out_dir):
            raise ArgumentError("out_dir", f"must be a directory path, got {out_dir!r}")
        return [Path(p) for p in write_sweep_outputs(self.config, self.grid, out_dir, fmt, dpi)]
