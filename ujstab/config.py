"""TOML configuration → validated, frozen dataclasses.

Strict: unknown keys are errors (with a suggestion), every value is checked before any
computation starts, and every message is one line naming the file and the key, e.g.
``configs/x.toml: key 'sweep.omega': stop (0.1) must be greater than start (6.0)``.

The model comes either from a dimensionless [model] table (:class:`ModelSpec`) or from a
[physical] table in SI units (:class:`ujstab.physical.PhysicalSpec`, converted by
``ujstab/physical.py``); both offer ``.model(length_ratio)``. Sweep axes may be given in
physical units (``speed_rpm``, ``alpha_deg``); :class:`SweepSpec` always carries the
dimensionless axes too.

The one table of defaults is :data:`DEFAULTS`.
"""

import difflib
import math
import tomllib
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from . import ranges
from .backends import check_scheduler_address
from .chain_config import (
    ChainSpec,
    PhysicalChainSpec,
    is_chain_table,
    read_chain_model,
    read_chain_physical,
)
from .errors import ConfigError
from .floquet import DEFAULT_RESOLUTION, DEFAULT_TOLERANCE, METHODS
from .model import Model
from .physical import (
    RAYLEIGH_KEYS,
    SEED_DAMPING_KEYS,
    SHAFT_UNITS,
    PhysicalSpec,
    RayleighDamping,
    SeedDamping,
    Shaft,
)
from .reduction import parse_modes, reduced_model
from .resonance import RESONANCE_TYPES

DEFAULTS = {
    "model": {
        "elements": [1, 1], "gamma2": 1.0, "mu2": 1.0, "lambda": 0.0, "zeta": 0.0,
        "nu1": 0.0, "nu2": 0.0, "theta2": 1.0,
        "length_ratio": None, "inertia_ratio": 1.0, "rigidity_ratio": 1.0,
        "modes": None,  # None: the nodal model; [m1, m2] or "auto": reduced (theory §12)
    },
    "solver": {"tolerance": DEFAULT_TOLERANCE, "method": "magnus6",
               "resolution": DEFAULT_RESOLUTION, "about": "kinematic"},
    # [physical]: SI units; damping as the seed's ζ, ν1, ν2, ϑ2 or as Rayleigh a_i, b_i
    "physical": {
        "shaft1": None, "shaft2": None, "yoke_inertia": 0.0,
        "zeta": 0.0, "nu1": 0.0, "nu2": 0.0, "theta2": 1.0,
        "a1": 0.0, "a2": 0.0, "b1": 0.0, "b2": 0.0, "modes": None,
    },
    # [physical.shaft1], [physical.shaft2]; None = required
    "shaft": {"length": None, "outer_diameter": None, "inner_diameter": 0.0,
              "shear_modulus": None, "density": None, "elements": 1},
    "plot": {"resonances": list(RESONANCE_TYPES), "orders": "auto", "lines": "alpha0",
             "shade": "binary", "resolved_only": True},
    # [compute]: where the tasks run; None = on this machine (--jobs processes)
    "compute": {"scheduler": None},
}
"""Every default of a config file, by table. The seed's model is the default model."""

PLOT_LINES = ("alpha0", "averaged")
"""[plot] lines: straight Eq. 26 lines at α = 0, or curves of the time-averaged frequencies."""
PLOT_SHADES = ("binary", "growth", "torque")
"""[plot] shade: unstable points in one grey, by their Floquet exponent ln(max|ρ|)/π, or the
whole chart by the peak joint torque of the forced response (log scale; unstable hatched)."""

ABOUT = ("kinematic", "orbit")
"""[solver] about: linearize about the kinematic motion (docs/theory.md §5) or the exact orbit
(§10)."""
_TOP_KEYS = ("name", "title", "model", "physical", "sweep", "solver", "plot", "compute",
             "ujstab_version")
# ujstab_version: written into every resolved NAME.toml; read back as information only.
_SWEEP_KEYS = ("omega", "speed_rpm", "alpha", "alpha_deg", "length_ratio")
_CHAIN_SWEEP_KEYS = ("phase", "phase_deg", "joint", "shaft")  # chains only (issue 16)
HALF_PI = ranges.HALF_PI


@dataclass(frozen=True)
class ModelSpec:
    """The [model] table as given: either gamma2/mu2 or length_ratio (with the two ratios)."""

    elements: tuple = (1, 1)
    gamma2: float = 1.0
    mu2: float = 1.0
    lam: float = 0.0
    zeta: float = 0.0
    nu1: float = 0.0
    nu2: float = 0.0
    theta2: float = 1.0
    length_ratio: float | None = None
    inertia_ratio: float = 1.0
    rigidity_ratio: float = 1.0
    modes: tuple | str | None = None
    omega_range: tuple | None = None  # (Ω_min, Ω_max) for modes = "auto"; not in the file

    table = "model"  # the config table this spec is read from and written to

    def model(self, length_ratio=None):
        """The dimensionless :class:`Model`, optionally at another length ratio l2/l1."""
        r = self.length_ratio if length_ratio is None else length_ratio
        gamma2, mu2 = self.gamma2, self.mu2
        if r is not None:
            gamma2, mu2 = self.inertia_ratio * r, self.rigidity_ratio / r
        model = Model(tuple(self.elements), gamma2, mu2, self.lam, self.zeta, self.nu1,
                      self.nu2, self.theta2)
        return reduced_model(model, self.modes, self.omega_range)

    @property
    def effective_length_ratio(self):
        """l2/l1 of the model: as given, 1 for the default equal shafts, else None (unknown)."""
        if self.length_ratio is not None:
            return self.length_ratio
        return 1.0 if (self.gamma2, self.mu2) == (1.0, 1.0) else None

    def to_toml(self):
        out = {"elements": list(self.elements)}
        if self.length_ratio is None:
            out.update(gamma2=self.gamma2, mu2=self.mu2)
        else:
            out.update(length_ratio=self.length_ratio, inertia_ratio=self.inertia_ratio,
                       rigidity_ratio=self.rigidity_ratio)
        out.update({"lambda": self.lam, "zeta": self.zeta, "nu1": self.nu1, "nu2": self.nu2,
                    "theta2": self.theta2})
        if self.modes is not None:
            out["modes"] = self.modes if isinstance(self.modes, str) else list(self.modes)
        return out


@dataclass(frozen=True)
class Axis:
    """A sweep range: ``num`` points from ``start`` to ``stop`` inclusive."""

    start: float
    stop: float
    num: int

    def values(self):
        import numpy as np

        return np.linspace(self.start, self.stop, self.num)


@dataclass(frozen=True)
class SweepSpec:
    """[sweep]: Ω range on x; exactly one of alpha / length_ratio is an :class:`Axis`.

    ``omega`` [-] and ``alpha`` [rad] are always set (converted where the file gives physical
    axes); ``speed_rpm`` [rpm] and ``alpha_deg`` [°] keep the physical axes as given, or None.
    """

    omega: Axis
    alpha: Axis | float
    length_ratio: Axis | float | None
    speed_rpm: Axis | None = None
    alpha_deg: Axis | float | None = None
    # Chains of shafts (docs/theory.md §13): ψ of joint ``joint`` [rad] (and [°] as given),
    # the joint α sets (None: every joint), the shaft length_ratio varies (None: the last);
    # ``alpha_given`` False where a chain sweep takes the joint angles from the model.
    phase: Axis | None = None
    phase_deg: Axis | None = None
    joint: int | None = None
    shaft: int | None = None
    alpha_given: bool = True

    @property
    def y_name(self):
        if isinstance(self.alpha, Axis):
            return "alpha"
        return "phase" if self.phase is not None else "length_ratio"

    @property
    def y_axis(self):
        return {"alpha": self.alpha, "phase": self.phase}.get(self.y_name, self.length_ratio)


@dataclass(frozen=True)
class SolverSpec:
    """[solver]: verdict threshold, integrator, step multiplier, and what to linearize about
    ("kinematic": the rigid kinematic motion, the seed's method, docs/theory.md §5; "orbit": the
    exact periodic orbit, docs/theory.md §10)."""

    tolerance: float = DEFAULT_TOLERANCE
    method: str = "magnus6"
    resolution: float = DEFAULT_RESOLUTION
    about: str = "kinematic"


@dataclass(frozen=True)
class PlotSpec:
    resonances: tuple = tuple(RESONANCE_TYPES)
    orders: tuple | str = "auto"  # "auto": (1, 2), or (1,) beyond a handful of modes
    lines: str = "alpha0"
    shade: str = "binary"
    resolved_only: bool = True  # Eq. 26 lines only of modes the mesh resolves (ujstab/mesh.py)
    torque_joint: int = 1  # shade = "torque" of a chain: the joint whose torque is shown


@dataclass(frozen=True)
class ComputeSpec:
    """[compute]: ``scheduler`` is the address (tcp://host:port) of a Dask scheduler to run the
    tasks on, or None to run them on this machine. Where the tasks run never changes a result,
    so this table is not part of the resolved config written beside the outputs."""

    scheduler: str | None = None


@dataclass(frozen=True)
class Config:
    """A whole validated config file. ``sweep`` is None where the file has no [sweep]."""

    name: str | None = None
    title: str | None = None
    model: ModelSpec | PhysicalSpec = field(default_factory=ModelSpec)
    sweep: SweepSpec | None = None
    solver: SolverSpec = field(default_factory=SolverSpec)
    plot: PlotSpec = field(default_factory=PlotSpec)
    source: str | None = None
    compute: ComputeSpec = field(default_factory=ComputeSpec)

    def to_toml(self):
        """The fully resolved config as a TOML-ready dict (every default written out)."""
        out = {}
        if self.name is not None:
            out["name"] = self.name
        if self.title is not None:
            out["title"] = self.title
        out[self.model.table] = self.model.to_toml()
        if self.sweep is not None:
            sweep = {}
            given = dict(omega=self.sweep.speed_rpm is None, speed_rpm=self.sweep.speed_rpm
                         is not None, alpha=self.sweep.alpha_deg is None,
                         alpha_deg=self.sweep.alpha_deg is not None, length_ratio=True)
            given.update(phase=self.sweep.phase_deg is None, phase_deg=True, joint=True,
                         shaft=True)
            given["alpha"] = given["alpha"] and self.sweep.alpha_given
            given["alpha_deg"] = given["alpha_deg"] and self.sweep.alpha_given
            for key in _SWEEP_KEYS + _CHAIN_SWEEP_KEYS:
                value = getattr(self.sweep, key)
                if not given[key]:
                    continue  # the dimensionless twin of a physical axis
                if isinstance(value, Axis):
                    sweep[key] = [value.start, value.stop, value.num]
                elif value is not None:
                    sweep[key] = value
            out["sweep"] = sweep
        out["solver"] = asdict(self.solver)
        orders = self.plot.orders
        out["plot"] = {"resonances": list(self.plot.resonances),
                       "orders": orders if isinstance(orders, str) else list(orders),
                       "lines": self.plot.lines, "shade": self.plot.shade,
                       "resolved_only": self.plot.resolved_only}
        if getattr(self.model, "joints", None) is not None:  # chains only (theory §13.7)
            out["plot"]["torque_joint"] = self.plot.torque_joint
        return out


class _Reader:
    """Typed access to a TOML table that records the file and dotted key for errors."""

    def __init__(self, path):
        self.path = path

    def fail(self, key, message):
        raise ConfigError(message, path=self.path, key=key)

    def check_keys(self, table, allowed, prefix=""):
        for key in table:
            if key not in allowed:
                close = difflib.get_close_matches(key, allowed, n=1)
                hint = f"; did you mean '{close[0]}'?" if close else \
                    f"; allowed keys: {', '.join(allowed)}"
                self.fail(prefix + key, "unknown key" + hint)

    def table(self, data, key):
        value = data.get(key, {})
        if not isinstance(value, dict):
            self.fail(key, f"must be a table ([{key}]), got {type(value).__name__}")
        return value

    def number(self, table, key, prefix, default, parameter=None):
        """table[key] (or ``default``) checked against ``RANGES[parameter or key]``."""
        if key not in table and default is None:
            self.fail(prefix + key, "missing")
        return ranges.check(parameter or key, table.get(key, default), key=prefix + key,
                            path=self.path)

    def axis(self, value, name, parameter):
        """A [start, stop, num] range whose ends lie in ``RANGES[parameter]``."""
        if not (isinstance(value, list) and len(value) == 3):
            self.fail(name, f"must be [start, stop, num], got {value!r}")
        holder = {"start": value[0], "stop": value[1]}
        start = self.number(holder, "start", name + ".", None, parameter)
        stop = self.number(holder, "stop", name + ".", None, parameter)
        num = value[2]
        if isinstance(num, bool) or not isinstance(num, int):
            self.fail(name, f"num (the third entry) must be a whole number, got {num!r}")
        num = ranges.check("num", num, key=name, path=self.path)
        if not stop > start:
            self.fail(name, f"stop ({stop:g}) must be greater than start ({start:g})")
        return Axis(start, stop, num)


def _read_model(reader, data):
    table = reader.table(data, "model")
    if is_chain_table(table):
        return read_chain_model(reader, table)
    reader.check_keys(table, list(DEFAULTS["model"]), "model.")
    d = DEFAULTS["model"]
    elements = table.get("elements", d["elements"])
    if not (isinstance(elements, list) and len(elements) == 2
            and all(isinstance(e, int) and not isinstance(e, bool) for e in elements)):
        reader.fail("model.elements", f"must be [p, q], two whole numbers, got {elements!r}")
    for e in elements:
        ranges.check("elements", e, key="model.elements", path=reader.path)
    has_ratio = "length_ratio" in table
    for key in ("gamma2", "mu2"):
        if has_ratio and key in table:
            reader.fail(f"model.{key}", "give either gamma2/mu2 or length_ratio, not both")
    if not has_ratio:
        for key in ("inertia_ratio", "rigidity_ratio"):
            if key in table:
                reader.fail(f"model.{key}", "only used together with model.length_ratio")

    def num(key, **kw):
        return reader.number(table, key, "model.", d[key], **kw)

    return ModelSpec(
        modes=_read_modes(reader, table, "model.modes"),
        elements=tuple(elements),
        gamma2=num("gamma2"), mu2=num("mu2"), lam=num("lambda"), zeta=num("zeta"),
        nu1=num("nu1"), nu2=num("nu2"), theta2=num("theta2"),
        length_ratio=num("length_ratio") if has_ratio else None,
        inertia_ratio=num("inertia_ratio"), rigidity_ratio=num("rigidity_ratio"),
    )


def _read_modes(reader, table, key):
    try:
        return parse_modes(table.get("modes"))
    except ConfigError as exc:
        reader.fail(key, exc.message)


def with_omega_range(config, omega_min, omega_max):
    """A copy of ``config`` whose reduced model (modes = "auto") is chosen for this Ω range."""
    if config.model.modes is None:
        return config
    return replace(config, model=replace(config.model, omega_range=(omega_min, omega_max)))


def _read_shaft(reader, table, which):
    prefix = f"physical.{which}."
    shaft = table.get(which)
    if shaft is None:
        reader.fail(f"physical.{which}", "missing: give the table [physical." + which + "] with "
                    "length, outer_diameter, shear_modulus and density")
    if not isinstance(shaft, dict):
        reader.fail(f"physical.{which}", f"must be a table ([physical.{which}]), "
                    f"got {type(shaft).__name__}")
    d = DEFAULTS["shaft"]
    reader.check_keys(shaft, list(d), prefix)
    values = {}
    for key, default in d.items():
        if key not in shaft and default is None:
            reader.fail(prefix + key, f"missing: give the {key.replace('_', ' ')} "
                        f"[{SHAFT_UNITS[key]}] of {which}")
        if key == "elements":
            elements = shaft.get(key, default)
            values[key] = ranges.check("elements", elements, key=prefix + key,
                                       path=reader.path)
        else:
            values[key] = reader.number(shaft, key, prefix, default)
    return Shaft(**values)


def _read_physical(reader, data):
    """[physical] → :class:`PhysicalSpec`; the physical checks live in ujstab/physical.py."""
    if "model" in data:
        reader.fail("physical", "give either [model] (dimensionless) or [physical] (SI units), "
                    "not both")
    table = reader.table(data, "physical")
    if is_chain_table(table):
        return read_chain_physical(reader, table)
    d = DEFAULTS["physical"]
    reader.check_keys(table, list(d), "physical.")
    seed = [k for k in SEED_DAMPING_KEYS if k in table]
    rayleigh = [k for k in RAYLEIGH_KEYS if k in table]
    if seed and rayleigh:
        reader.fail(f"physical.{rayleigh[0]}", "give damping either as the seed's zeta, nu1, "
                    "nu2, theta2 or as Rayleigh a1, a2 [1/s], b1, b2 [s], not both")
    shaft1, shaft2 = _read_shaft(reader, table, "shaft1"), _read_shaft(reader, table, "shaft2")

    def num(key):
        return reader.number(table, key, "physical.", d[key])

    damping_type, keys = (RayleighDamping, RAYLEIGH_KEYS) if rayleigh else \
        (SeedDamping, SEED_DAMPING_KEYS)
    try:
        return PhysicalSpec(shaft1, shaft2, num("yoke_inertia"),
                            damping_type(**{k: num(k) for k in keys}),
                            modes=_read_modes(reader, table, "physical.modes"))
    except ConfigError as exc:
        reader.fail(exc.key, exc.message)


def _read_speed(reader, table, model_spec):
    """(omega Axis, speed_rpm Axis or None) from sweep.omega or sweep.speed_rpm."""
    if "omega" in table and "speed_rpm" in table:
        reader.fail("sweep.speed_rpm", "give either sweep.omega or sweep.speed_rpm, not both")
    if "speed_rpm" in table:
        if model_spec.table != "physical":
            reader.fail("sweep.speed_rpm", "needs a [physical] table (the rpm scale comes from "
                        "the shaft data); give the dimensionless sweep.omega instead")
        rpm = reader.axis(table["speed_rpm"], "sweep.speed_rpm", "speed_rpm")
        omega = Axis(model_spec.omega_from_rpm(rpm.start), model_spec.omega_from_rpm(rpm.stop),
                     rpm.num)
        return omega, rpm
    if "omega" not in table:
        reader.fail("sweep.omega", "missing: give the Ω range as [start, stop, num] (or "
                    "speed_rpm with a [physical] model)")
    return reader.axis(table["omega"], "sweep.omega", "omega"), None


def _read_sweep(reader, data, model_spec):
    if "sweep" not in data:
        return None
    table = reader.table(data, "sweep")
    if isinstance(model_spec, (ChainSpec, PhysicalChainSpec)):
        return _read_chain_sweep(reader, table, model_spec)
    reader.check_keys(table, list(_SWEEP_KEYS), "sweep.")
    for key in _CHAIN_SWEEP_KEYS:
        if key in table:
            reader.fail(f"sweep.{key}", "only for a chain of shafts ([[model.shaft]] and "
                        "[[model.joint]] tables, or [[physical.shaft]] and [[physical.joint]])")
    omega, speed_rpm = _read_speed(reader, table, model_spec)
    if "alpha" in table and "alpha_deg" in table:
        reader.fail("sweep.alpha_deg", "give either sweep.alpha [rad] or sweep.alpha_deg [°], "
                    "not both")
    angle = "alpha_deg" if "alpha_deg" in table else "alpha"
    key = f"sweep.{angle}"
    given_axes = [k for k in (angle, "length_ratio") if isinstance(table.get(k), list)]
    if len(given_axes) != 1:
        reader.fail(key, f"exactly one of {key} and sweep.length_ratio must be a "
                    f"range [start, stop, num]; got {len(given_axes)}")
    if given_axes == [angle]:
        given = reader.axis(table[angle], key, angle)
        ratio = None
        if "length_ratio" in table:
            ratio = reader.number(table, "length_ratio", "sweep.", None)
    else:
        ratio = reader.axis(table["length_ratio"], "sweep.length_ratio", "length_ratio")
        if angle not in table:
            reader.fail("sweep.alpha", "missing: give the joint angle [rad] (or alpha_deg [°]) "
                        "of an l2/l1 sweep")
        given = reader.number(table, angle, "sweep.", None)
    alpha, alpha_deg = given, None
    if angle == "alpha_deg":
        alpha_deg = given
        alpha = Axis(math.radians(given.start), math.radians(given.stop), given.num) \
            if isinstance(given, Axis) else math.radians(given)
    if ratio is not None and isinstance(model_spec, ModelSpec) and \
            model_spec.length_ratio is None and (model_spec.gamma2 != 1.0
                                                 or model_spec.mu2 != 1.0):
        reader.fail("sweep.length_ratio", "the model is given by gamma2/mu2; give "
                    "model.length_ratio (with inertia_ratio, rigidity_ratio) to vary l2/l1")
    rows = (alpha if isinstance(alpha, Axis) else ratio).num
    ranges.check("grid_points", omega.num * rows, key="sweep", path=reader.path)
    if speed_rpm is not None:  # the rpm axis must map into the accepted Ω range
        for end, rpm in (("start", speed_rpm.start), ("stop", speed_rpm.stop)):
            try:
                ranges.check("omega", model_spec.omega_from_rpm(rpm))
            except ConfigError as exc:
                reader.fail(f"sweep.speed_rpm.{end}", f"{rpm:g} rpm is Ω = "
                            f"{model_spec.omega_from_rpm(rpm):.4g}, which {exc.message}")
    return SweepSpec(omega, alpha, ratio, speed_rpm, alpha_deg)


def _check_models(reader, spec, sweep):
    """Build the model of every length ratio the config uses (the given one and the ends of
    an l2/l1 sweep; γ2 and μ2 are monotone in l2/l1 between them), so derived groups out of
    their range (ujstab/ranges.py) are refused now, naming what the user wrote."""
    ratios = [(None, None)]
    if sweep is not None and sweep.length_ratio is not None:
        r = sweep.length_ratio
        ratios += [(v, "sweep.length_ratio") for v in
                   ((r.start, r.stop) if isinstance(r, Axis) else (r,))]
    if isinstance(spec, (ChainSpec, PhysicalChainSpec)):
        _check_chain_models(reader, spec, sweep)
        return
    nodal = replace(spec, modes=None)  # the derived groups are those of the nodal model
    for ratio, key in ratios:
        try:
            nodal.model(ratio)
        except ConfigError as exc:
            if isinstance(spec, PhysicalSpec):
                reader.fail(exc.key, exc.message)
            given = key or ("model.length_ratio" if spec.length_ratio is not None else
                            f"model.{ {'lam': 'lambda'}.get(exc.key, exc.key) }")
            what = "" if ratio is None and spec.length_ratio is None else \
                f"l2/l1 = {ratio if ratio is not None else spec.length_ratio:g} gives "
            reader.fail(given, f"{what}{exc.key} {exc.message}" if what else exc.message)


def _check_chain_models(reader, spec, sweep):
    """A chain's version of :func:`_check_models`: its model at the given values and at both
    ends of a row axis (length ratio or phase) must have every group in range."""
    values = [None]
    if sweep is not None and spec.row is not None:
        axis = sweep.y_axis
        values += [axis.start, axis.stop]
    nodal = replace(spec, modes=None)  # the groups are those of the nodal chain (§13.6)
    for value in values:
        try:
            nodal.model(value)
        except ConfigError as exc:
            key = exc.key if exc.key.startswith(spec.table + ".") else f"{spec.table}.{exc.key}"
            group = key.rsplit(".", 1)[1]
            derived = spec.table == "physical" or group in ("gamma", "mu")
            if spec.table == "model" and group in ("gamma", "mu"):
                # γ_s, μ_s derived from the shaft's length_ratio: name what the user wrote
                shaft = spec.shafts[int(key.split("[")[1].split("]")[0]) - 1]
                if shaft.length_ratio is not None:
                    key = key.rsplit(".", 1)[0] + ".length_ratio"
            if value is not None:  # an end of the row axis: what the user wrote is the axis
                key = f"sweep.{sweep.y_name}"
            row = "" if value is None else f"sweep.{sweep.y_name} = {value:g} gives "
            what = f"{row}{group} " if derived or row else ""
            reader.fail(key, f"{what}{exc.message}")


def _read_chain_sweep(reader, table, spec):
    """[sweep] of a chain (docs/theory.md §13): Ω (or rpm) on x; on y exactly one range of
    alpha/alpha_deg (every joint, or joint ``joint``), phase/phase_deg (ψ of joint ``joint``,
    default the last) or length_ratio (l_k/l_1 of shaft ``shaft``, default the last).
    Returns the SweepSpec; the spec's row binding is set by :func:`parse_config`."""
    reader.check_keys(table, list(_SWEEP_KEYS + _CHAIN_SWEEP_KEYS), "sweep.")
    omega, speed_rpm = _read_speed(reader, table, spec)
    joints, shafts = len(spec.joints), len(spec.shafts)
    picks = {}
    for key, count in (("joint", joints), ("shaft", shafts)):
        value = table.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                  or not (1 + (key == "shaft") <= value <= count)):
            low = 2 if key == "shaft" else 1
            reader.fail(f"sweep.{key}", f"must be a {key} number {low}..{count}, got {value!r}")
        picks[key] = value
    given = {}
    for key, twin in (("alpha", "alpha_deg"), ("phase", "phase_deg")):
        if key in table and twin in table:
            reader.fail(f"sweep.{twin}", f"give either sweep.{key} [rad] or sweep.{twin} [°], "
                        "not both")
        given[key] = twin if twin in table else key
    axes = [k for k in (given["alpha"], given["phase"], "length_ratio")
            if isinstance(table.get(k), list)]
    if len(axes) != 1:
        reader.fail("sweep", "exactly one of alpha (or alpha_deg), phase (or phase_deg) and "
                    f"length_ratio must be a range [start, stop, num]; got {len(axes)}")
    y = axes[0]
    for key in (given["phase"], "length_ratio"):
        if key in table and key != y:
            reader.fail(f"sweep.{key}", "only as the y axis [start, stop, num]; set fixed "
                        "values in the [[model.joint]] / [[model.shaft]] tables")
    if picks["shaft"] is not None and y != "length_ratio":
        reader.fail("sweep.shaft", "only with a length_ratio axis")
    if y == "length_ratio":
        k = picks["shaft"] or shafts
        shaft = spec.shafts[k - 1]
        if getattr(shaft, "gamma", None) is not None or getattr(shaft, "mu", None) is not None:
            reader.fail("sweep.length_ratio", f"shaft {k} is given by gamma/mu; give its "
                        "length_ratio (with inertia_ratio, rigidity_ratio) to vary it")
    angle = given["alpha"]
    degrees = angle == "alpha_deg"
    alpha_deg = None
    if angle == y:
        alpha = reader.axis(table[angle], f"sweep.{angle}", angle)
        if degrees:
            alpha_deg = alpha
            alpha = Axis(math.radians(alpha.start), math.radians(alpha.stop), alpha.num)
    elif angle in table:
        alpha = reader.number(table, angle, "sweep.", None)
        if degrees:
            alpha_deg, alpha = alpha, math.radians(alpha)
    else:  # the joint angles of the model; α labels the rows with the swept joint's angle
        alpha = spec.joints[(picks["joint"] or joints) - 1].alpha
    phase = phase_deg = ratio = None
    if y == given["phase"]:
        phase = reader.axis(table[y], f"sweep.{y}", y)
        if y == "phase_deg":
            phase_deg = phase
            phase = Axis(math.radians(phase.start), math.radians(phase.stop), phase.num)
    elif y == "length_ratio":
        ratio = reader.axis(table["length_ratio"], "sweep.length_ratio", "length_ratio")
    return SweepSpec(omega, alpha, ratio, speed_rpm, alpha_deg, phase, phase_deg,
                     picks["joint"], picks["shaft"], angle in table)


def _bind_chain(spec, sweep):
    """The chain spec with its rows bound to the sweep: what ``model(value)`` sets, and which
    joint angles the engine's α sets (every joint, joint ``joint``, or none)."""
    if sweep is None:
        return spec
    row = {"phase": "phase", "length_ratio": "length_ratio"}.get(sweep.y_name)
    joint = sweep.joint or (len(spec.joints) if row == "phase" else None)
    shaft = (sweep.shaft or len(spec.shafts)) if row == "length_ratio" else None
    axis = "none" if not sweep.alpha_given else (sweep.joint or "all")
    return spec.with_binding(row=row, joint=joint, shaft=shaft, axis=axis)


def _read_solver(reader, data):
    table = reader.table(data, "solver")
    d = DEFAULTS["solver"]
    reader.check_keys(table, list(d), "solver.")
    method = table.get("method", d["method"])
    if method not in METHODS:
        reader.fail("solver.method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    about = table.get("about", d["about"])
    if about not in ABOUT:
        reader.fail("solver.about", f"must be one of {', '.join(ABOUT)}, got {about!r}")
    return SolverSpec(
        tolerance=reader.number(table, "tolerance", "solver.", d["tolerance"]),
        method=method,
        resolution=reader.number(table, "resolution", "solver.", d["resolution"]),
        about=about,
    )


def _read_plot(reader, data, joints=None):
    """[plot]; ``joints`` is the number of joints of a chain (``torque_joint`` ≤ it; only a
    chain's [plot] has that key), None for the two-shaft model."""
    table = reader.table(data, "plot")
    d = DEFAULTS["plot"]
    reader.check_keys(table, list(d) + (["torque_joint"] if joints else []), "plot.")
    kinds = table.get("resonances", d["resonances"])
    if not isinstance(kinds, list):
        reader.fail("plot.resonances", f"must be a list, got {kinds!r}")
    for kind in kinds:
        if kind not in RESONANCE_TYPES:
            reader.fail("plot.resonances",
                        f"must be among {', '.join(RESONANCE_TYPES)}, got {kind!r}")
    orders = table.get("orders", d["orders"])
    whole = isinstance(orders, list) and all(
        isinstance(k, int) and not isinstance(k, bool) and k >= 1 for k in orders)
    if orders != "auto" and not whole:
        reader.fail("plot.orders", f"must be \"auto\" or a list of whole numbers ≥ 1, got "
                    f"{orders!r}")
    if orders != "auto" and (len(set(orders)) != len(orders) or not orders):
        reader.fail("plot.orders", f"must list each order once (at least one), got {orders!r}")
    if len(set(kinds)) != len(kinds):
        reader.fail("plot.resonances", f"must list each type once, got {kinds!r}")
    choices = {}
    for key, allowed in (("lines", PLOT_LINES), ("shade", PLOT_SHADES)):
        value = table.get(key, d[key])
        if value not in allowed:
            reader.fail(f"plot.{key}", f"must be one of {', '.join(map(repr, allowed))}, "
                        f"got {value!r}")
        choices[key] = value
    resolved_only = table.get("resolved_only", d["resolved_only"])
    if not isinstance(resolved_only, bool):
        reader.fail("plot.resolved_only", f"must be true or false, got {resolved_only!r}")
    joint = table.get("torque_joint", 1)
    if not (isinstance(joint, int) and not isinstance(joint, bool)
            and 1 <= joint <= (joints or 1)):
        reader.fail("plot.torque_joint", f"must be a joint number 1..{joints} (the joint whose "
                    f"torque shade = \"torque\" shows), got {joint!r}")
    return PlotSpec(tuple(kinds), orders if orders == "auto" else tuple(orders),
                    resolved_only=resolved_only, torque_joint=joint, **choices)


NAME_MAX_BYTES = 160
"""Longest accepted name in UTF-8 bytes: the longest file made from it (a simulation's
``NAME_sim_omegaW_alphaA.csv`` and the staging directories of ujstab/outputs.py) stays
within the 255-byte limit of common file systems."""


def name_problem(name):
    """Why ``name`` cannot name output files, or None if it can."""
    if not isinstance(name, str) or not name:
        return "must be a non-empty string"
    if any(c in name for c in "/\\") or name.startswith(".") or not name.isprintable():
        return "must be a plain file basename (printable, no slashes, not starting with '.')"
    if name.strip() != name:
        return "must not start or end with a space"
    size = len(name.encode("utf-8"))
    if size > NAME_MAX_BYTES:
        return f"must be at most {NAME_MAX_BYTES} bytes in UTF-8, got {size}"
    return None


def check_name(name, path=None):
    """Raise :class:`ConfigError` (key ``name``) unless ``name`` can name output files."""
    problem = name_problem(name)
    if problem is not None:
        raise ConfigError(f"{problem}; got {name!r}"[:300], path=path, key="name")
    return name
def _read_compute(reader, data):
    table = reader.table(data, "compute")
    reader.check_keys(table, list(DEFAULTS["compute"]), "compute.")
    scheduler = table.get("scheduler", DEFAULTS["compute"]["scheduler"])
    if scheduler is not None:
        problem = check_scheduler_address(scheduler)
        if problem:
            reader.fail("compute.scheduler", problem)
    return ComputeSpec(scheduler)


def parse_config(data, path=None):
    """Validate a TOML-decoded dict; ``path`` only labels the error messages."""
    reader = _Reader(path)
    reader.check_keys(data, list(_TOP_KEYS))
    name = data.get("name")
    if name is not None:
        check_name(name, path)
    title = data.get("title")
    if title is not None and not (isinstance(title, str) and title.isprintable()):
        reader.fail("title", f"must be a one-line string, got {title!r}")
    version = data.get("ujstab_version")
    if version is not None and not (isinstance(version, str) and version.isprintable()):
        reader.fail("ujstab_version", f"must be a version string, got {version!r}")
    model_spec = _read_physical(reader, data) if "physical" in data else \
        _read_model(reader, data)
    sweep = _read_sweep(reader, data, model_spec)
    if isinstance(model_spec, (ChainSpec, PhysicalChainSpec)):
        model_spec = _bind_chain(model_spec, sweep)
    _check_models(reader, model_spec, sweep)
    config = Config(name, title, model_spec, sweep, _read_solver(reader, data),
                    _read_plot(reader, data, len(getattr(model_spec, "joints", None) or ())
                               or None),
                    None if path is None else str(path),
                    _read_compute(reader, data))
    if sweep is not None:
        config = with_omega_range(config, sweep.omega.start, sweep.omega.stop)
    return config


CONFIG_MAX_BYTES = 1 << 20
"""Largest config file accepted [bytes]; real configs are a few kB."""


def load_config(path):
    """Read and validate a TOML config file; raises :class:`ConfigError` on any problem.

    Refused before parsing: a directory, a file over :data:`CONFIG_MAX_BYTES` (also an
    endless stream such as /dev/urandom), text that is not UTF-8. A UTF-8 byte-order mark at
    the start (as some Windows editors write) is accepted and ignored.
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise ConfigError("is a directory; give a config file", path=path)
        with open(path, "rb") as fh:
            raw = fh.read(CONFIG_MAX_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read the file ({exc.strerror or exc})", path=path) from None
    if len(raw) > CONFIG_MAX_BYTES:
        raise ConfigError(f"larger than {CONFIG_MAX_BYTES // 1024} kB; not a ujstab config",
                          path=path)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text (byte {exc.start}); not a ujstab config",
                          path=path) from None
    if "\x00" in text:
        raise ConfigError("contains NUL bytes; not a text file", path=path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML ({exc})", path=path) from None
    return parse_config(data, path)


def default_config():
    """The seed's model with no sweep: what commands use without a CONFIG argument."""
    return Config()


def with_overrides(config, **solver):
    """A copy of ``config`` with some [solver] values replaced (None values are ignored)."""
    changes = {k: v for k, v in solver.items() if v is not None}
    return replace(config, solver=replace(config.solver, **changes)) if changes else config


def with_grid(config, nx, ny):
    """A copy of ``config`` whose sweep has ``nx`` Ω points and ``ny`` y points."""
    sweep = config.sweep
    changes = {"omega": replace(sweep.omega, num=nx)}
    if sweep.speed_rpm is not None:
        changes["speed_rpm"] = replace(sweep.speed_rpm, num=nx)
    y_keys = {"alpha": ("alpha", "alpha_deg"), "phase": ("phase", "phase_deg")}.get(
        sweep.y_name, ("length_ratio",))
    for key in y_keys:
        if isinstance(getattr(sweep, key), Axis):
            changes[key] = replace(getattr(sweep, key), num=ny)
    return replace(config, sweep=replace(sweep, **changes))
