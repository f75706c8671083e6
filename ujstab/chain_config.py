"""Config tables of a chain of shafts and U-joints (docs/theory.md §13).

A [model] table with ``[[model.shaft]]`` and ``[[model.joint]]`` arrays of tables, or a
[physical] table with ``[[physical.shaft]]`` and ``[[physical.joint]]``, describes a chain of
S ≥ 2 shafts and S − 1 joints (shafts and joints in order from the driven end). The specs here
offer the interface of :class:`ujstab.config.ModelSpec` (``model(value)``,
``effective_length_ratio``, ``to_toml()``), so sweeps and reports use them unchanged:
``model(value)`` builds the :class:`ujstab.chain.Chain`, with ``value`` the row value of the
sweep (the length ratio of shaft :attr:`shaft` or the phase of joint :attr:`joint`, as
:attr:`row` says).

Dimensionless shafts: ``elements``, then either ``gamma`` = J_s/J_1 and ``mu`` = k_s/k_1, or
``length_ratio`` = l_s/l_1 with ``inertia_ratio`` = (ρI)_s/(ρI)_1 and ``rigidity_ratio`` =
(GI)_s/(GI)_1 (γ_s = inertia_ratio·l_s/l_1, μ_s = rigidity_ratio·l_1/l_s, as in [model]);
damping ``nu`` (ν_s) and ``theta`` (ϑ_s = b_s/b_1). Shaft 1 sets the units: only ``elements``
and ``nu``. Joints: ``alpha`` [rad] or ``alpha_deg`` [°], ``phase`` [rad] or ``phase_deg`` [°],
``lambda`` (= J_d/J_1 of each yoke). [model] ``zeta`` is ζ of shaft 1.

Physical shafts: the keys of a [physical.shaftN] table (ujstab/physical.py) plus Rayleigh
damping ``a`` [1/s] and ``b`` [s] (C_s = a M_s + b K_s; b of shaft 1 must be > 0 when any
coefficient is). Joints: ``alpha_deg`` or ``alpha``, ``phase_deg`` or ``phase``,
``yoke_inertia`` [kg·m²].
"""

import math
from dataclasses import dataclass, replace

from . import ranges
from .chain import Chain
from .chain_reduction import reduced_chain
from .errors import ConfigError
from .physical import RPM, Shaft
from .reduction import AUTO

SHAFT_KEYS = ("elements", "gamma", "mu", "length_ratio", "inertia_ratio", "rigidity_ratio",
              "nu", "theta")
JOINT_KEYS = ("alpha", "alpha_deg", "phase", "phase_deg", "lambda")
MODEL_KEYS = ("shaft", "joint", "zeta", "modes")
PHYSICAL_SHAFT_KEYS = ("length", "outer_diameter", "inner_diameter", "shear_modulus",
                       "density", "elements", "a", "b")
PHYSICAL_JOINT_KEYS = ("alpha", "alpha_deg", "phase", "phase_deg", "yoke_inertia")
PHYSICAL_KEYS = ("shaft", "joint", "modes")


@dataclass(frozen=True)
class ShaftSpec:
    """One [[model.shaft]] table. ``gamma``/``mu`` None where the length ratio gives them."""

    elements: int = 1
    gamma: float | None = None
    mu: float | None = None
    length_ratio: float | None = None
    inertia_ratio: float = 1.0
    rigidity_ratio: float = 1.0
    nu: float = 0.0
    theta: float = 1.0

    def ratios(self, length_ratio=None):
        """(γ_s, μ_s) of this shaft, optionally at another l_s/l_1. [-]"""
        r = self.length_ratio if length_ratio is None else length_ratio
        if r is None:
            return (1.0 if self.gamma is None else self.gamma,
                    1.0 if self.mu is None else self.mu)
        return self.inertia_ratio * r, self.rigidity_ratio / r

    def to_toml(self, first):
        out = {"elements": self.elements}
        if not first:
            if self.length_ratio is None:
                out.update(gamma=self.ratios()[0], mu=self.ratios()[1])
            else:
                out.update(length_ratio=self.length_ratio, inertia_ratio=self.inertia_ratio,
                           rigidity_ratio=self.rigidity_ratio)
            out["theta"] = self.theta
        out["nu"] = self.nu
        return out


@dataclass(frozen=True)
class JointSpec:
    """One [[model.joint]] / [[physical.joint]] table: α [rad], ψ [rad], yoke inertia
    (λ = J_d/J_1 for [model], J_d [kg·m²] for [physical]); ``alpha_deg``, ``phase_deg`` keep
    the values given in degrees (None where given in rad), so that the resolved config writes
    back what was read: radians(degrees(x)) is not always x (e.g. at 12°), so a value
    converted back would not read back to the same float."""

    alpha: float = 0.0
    phase: float = 0.0
    yoke: float = 0.0
    alpha_deg: float | None = None
    phase_deg: float | None = None

    def to_toml(self, yoke_key):
        out = {}
        for key in ("alpha", "phase"):
            given = getattr(self, f"{key}_deg")
            if given is None:
                out[key] = getattr(self, key)
            else:
                out[f"{key}_deg"] = given
        out[yoke_key] = self.yoke
        return out


class _ChainSpecBase:
    """What the dimensionless and the physical chain specs share: row binding and joints."""

    def _reduced(self, chain):
        """``chain`` reduced shaft by shaft as ``modes`` asks (docs/theory.md §13.6)."""
        try:
            return reduced_chain(chain, self.modes, self.omega_range)
        except ConfigError as exc:
            raise ConfigError(exc.message, key=f"{self.table}.modes") from None

    def _modes_toml(self, out):
        if self.modes is not None:
            out["modes"] = self.modes if isinstance(self.modes, str) else list(self.modes)
        return out

    def _bound(self, value):
        """(shafts, joints) with the sweep's row ``value`` applied."""
        shafts, joints = list(self.shafts), list(self.joints)
        if value is not None:
            if self.row == "phase":
                joints[self.joint - 1] = replace(joints[self.joint - 1], phase=float(value),
                                                 phase_deg=None)
            else:
                shafts[self.shaft - 1] = self._with_length_ratio(shafts[self.shaft - 1],
                                                                 float(value))
        return shafts, joints

    @property
    def swept_joint(self):
        """The joint a phase sweep varies (default: the last)."""
        return self.joint or len(self.joints)

    def with_binding(self, row=None, joint=None, shaft=None, axis="all"):
        return replace(self, row=row, joint=joint, shaft=shaft, axis=axis)

    def joint_angles(self):
        return [j.alpha for j in self.joints]

    def joint_phases(self):
        return [j.phase for j in self.joints]


@dataclass(frozen=True)
class ChainSpec(_ChainSpecBase):
    """A dimensionless chain: [model] with [[model.shaft]] and [[model.joint]] tables.

    row : what ``model(value)`` sets: "length_ratio" (of shaft ``shaft``), "phase" (of joint
        ``joint``) or None; axis : the joints the engine's α sets (:class:`Chain` ``axis``).
    """

    shafts: tuple
    joints: tuple
    zeta: float = 0.0
    row: str | None = None
    joint: int | None = None
    shaft: int | None = None
    axis: str | int = "all"
    modes: tuple | str | None = None  # None, (m_1, …, m_S) or "auto" (reduced, theory §13.6)
    omega_range: tuple | None = None  # (Ω_min, Ω_max) for modes = "auto"; not in the file

    table = "model"

    @staticmethod
    def _with_length_ratio(shaft, value):
        return replace(shaft, length_ratio=value)

    def model(self, value=None):
        """The :class:`ujstab.chain.Chain`, with the sweep's row ``value`` applied."""
        shafts, joints = self._bound(value)
        ratios = [s.ratios() for s in shafts[1:]]
        try:
            chain = Chain(tuple(s.elements for s in shafts), tuple(r[0] for r in ratios),
                          tuple(r[1] for r in ratios), tuple(j.yoke for j in joints),
                          self.zeta, tuple(s.nu for s in shafts),
                          tuple(s.theta for s in shafts[1:]), tuple(j.alpha for j in joints),
                          tuple(j.phase for j in joints), self.axis)
        except ConfigError as exc:
            raise ConfigError(exc.message, key=f"model.{exc.key}") from None
        return self._reduced(chain)

    @property
    def effective_length_ratio(self):
        """l_k/l_1 of the shaft a length sweep varies (k = ``shaft``, default the last)."""
        shaft = self.shafts[(self.shaft or len(self.shafts)) - 1]
        if shaft.length_ratio is not None:
            return shaft.length_ratio
        return 1.0 if (shaft.gamma, shaft.mu) in ((None, None), (1.0, 1.0)) else None

    def to_toml(self):
        return self._modes_toml({
            "zeta": self.zeta, "shaft": [s.to_toml(i == 0) for i, s in enumerate(self.shafts)],
            "joint": [j.to_toml("lambda") for j in self.joints]})


@dataclass(frozen=True)
class PhysicalShaft:
    """One [[physical.shaft]] table: the :class:`ujstab.physical.Shaft` and its Rayleigh
    damping a [1/s], b [s]."""

    shaft: Shaft
    a: float = 0.0
    b: float = 0.0

    def to_toml(self):
        out = self.shaft.to_toml()
        out.update(a=self.a, b=self.b)
        return out


@dataclass(frozen=True)
class PhysicalChainSpec(_ChainSpecBase):
    """A chain in SI units: [physical] with [[physical.shaft]] and [[physical.joint]] tables.

    Offers the physical interface of :class:`ujstab.physical.PhysicalSpec` (speed unit, rpm
    and Hz conversions), all from shaft 1: Ω = Ω0 √(J_1/k_1).
    """

    shafts: tuple
    joints: tuple
    row: str | None = None
    joint: int | None = None
    shaft: int | None = None
    axis: str | int = "all"
    modes: tuple | str | None = None  # None, (m_1, …, m_S) or "auto" (reduced, theory §13.6)
    omega_range: tuple | None = None  # (Ω_min, Ω_max) for modes = "auto"; not in the file

    table = "physical"

    @staticmethod
    def _with_length_ratio(shaft, value):
        return shaft  # applied in model(): l_k = value · l_1 needs shaft 1

    def _shafts_at(self, value):
        shafts, joints = self._bound(value)
        if value is not None and self.row == "length_ratio":
            k = self.shaft - 1
            length = float(value) * shafts[0].shaft.length
            shafts[k] = replace(shafts[k], shaft=replace(shafts[k].shaft, length=length))
        return shafts, joints

    def model(self, value=None):
        """The dimensionless :class:`ujstab.chain.Chain` (docs/theory.md §2 per shaft)."""
        shafts, joints = self._shafts_at(value)
        first = shafts[0]
        j1, k1 = first.shaft.inertia, first.shaft.stiffness
        b1 = first.b
        zeta = b1 * k1 / (2.0 * math.sqrt(k1 * j1))
        nu = tuple((s.a * s.shaft.inertia / (s.b * s.shaft.stiffness)) if s.b > 0 else 0.0
                   for s in shafts)
        theta = tuple((s.b / b1) if b1 > 0 else 1.0 for s in shafts[1:])
        return self._reduced(Chain(
            tuple(s.shaft.elements for s in shafts),
            tuple(s.shaft.inertia / j1 for s in shafts[1:]),
            tuple(s.shaft.stiffness / k1 for s in shafts[1:]),
            tuple(j.yoke / j1 for j in joints), zeta, nu, theta,
            tuple(j.alpha for j in joints), tuple(j.phase for j in joints), self.axis))

    @property
    def effective_length_ratio(self):
        shaft = self.shafts[(self.shaft or len(self.shafts)) - 1]
        return shaft.shaft.length / self.shafts[0].shaft.length

    @property
    def speed_unit(self):
        """√(k_1/J_1): the input speed at Ω = 1. [rad/s]"""
        first = self.shafts[0].shaft
        return math.sqrt(first.stiffness / first.inertia)

    def omega_from_rpm(self, rpm):
        return rpm * RPM / self.speed_unit

    def rpm_from_omega(self, omega):
        return omega * self.speed_unit / RPM

    def hz_from_omega(self, omega):
        return omega * self.speed_unit / (2.0 * math.pi)

    def to_toml(self):
        return self._modes_toml({"shaft": [s.to_toml() for s in self.shafts],
                                 "joint": [j.to_toml("yoke_inertia") for j in self.joints]})


def is_chain_table(table):
    """Whether a [model] or [physical] table describes a chain (has shaft/joint arrays)."""
    return isinstance(table, dict) and ("shaft" in table or "joint" in table)


CHAIN_MODES_PLACE = ("a chain is reduced shaft by shaft from one key: give modes = [m1, …, mS] "
                     "(one count per shaft) or \"auto\" in the [model] or [physical] table, "
                     "not in a shaft's table (docs/theory.md §13.6)")


def _refuse_modes(reader, table, prefix):
    """``modes`` in a shaft's table gets its own one-line error, not "unknown key"."""
    if isinstance(table, dict) and "modes" in table:
        reader.fail(f"{prefix}modes", CHAIN_MODES_PLACE)


def _tables(reader, table, key, prefix):
    value = table.get(key)
    if value is None:
        reader.fail(f"{prefix}.{key}", f"missing: a chain needs [[{prefix}.{key}]] tables")
    if not (isinstance(value, list) and all(isinstance(t, dict) for t in value)):
        reader.fail(f"{prefix}.{key}", f"must be an array of tables ([[{prefix}.{key}]])")
    return value


def _count(reader, shafts, joints, prefix):
    if len(shafts) < 2:
        reader.fail(f"{prefix}.shaft", f"a chain needs at least 2 [[{prefix}.shaft]] tables, "
                    f"got {len(shafts)}")
    ranges.check("shafts", len(shafts), key=f"{prefix}.shaft", path=reader.path)
    if len(joints) != len(shafts) - 1:
        reader.fail(f"{prefix}.joint", f"{len(shafts)} shafts need {len(shafts) - 1} "
                    f"[[{prefix}.joint]] tables (one between each pair), got {len(joints)}")


def _elements(reader, table, name):
    return ranges.check("elements", table.get("elements", 1), key=name, path=reader.path)


def _modes(reader, table, prefix, shafts):
    """``modes``: None, "auto" or one whole number ≥ 0 per shaft (docs/theory.md §13.6)."""
    value = table.get("modes")
    if value is None or value == AUTO:
        return value
    if not (isinstance(value, list) and len(value) == shafts and all(
            isinstance(m, int) and not isinstance(m, bool) and m >= 0 for m in value)):
        reader.fail(f"{prefix}.modes", f"must be [m1, …, m{shafts}] (fixed-interface modes "
                    f"kept per shaft, {shafts} whole numbers ≥ 0) or \"auto\", got {value!r}")
    return tuple(value)


def _joint(reader, table, prefix, yoke_key):
    """α, ψ [rad] (given in rad or degrees, not both) and the yoke value of one joint."""
    reader.check_keys(table, list(PHYSICAL_JOINT_KEYS if yoke_key == "yoke_inertia"
                                  else JOINT_KEYS), prefix)
    values = {}
    for key in ("alpha", "phase"):
        if key in table and f"{key}_deg" in table:
            reader.fail(f"{prefix}{key}_deg", f"give either {key} [rad] or {key}_deg [°], "
                        "not both")
        if f"{key}_deg" in table:
            given = reader.number(table, f"{key}_deg", prefix, None)
            values[f"{key}_deg"] = given
            values[key] = math.radians(given)
        else:
            values[key] = reader.number(table, key, prefix, 0.0)
    yoke = reader.number(table, yoke_key, prefix, 0.0)
    return JointSpec(yoke=yoke, **values)


def read_chain_model(reader, table):
    """[model] with [[model.shaft]] and [[model.joint]] → :class:`ChainSpec`."""
    reader.check_keys(table, list(MODEL_KEYS), "model.")
    shafts_in = _tables(reader, table, "shaft", "model")
    joints_in = _tables(reader, table, "joint", "model")
    _count(reader, shafts_in, joints_in, "model")
    shafts = []
    for i, t in enumerate(shafts_in):
        prefix = f"model.shaft[{i + 1}]."
        _refuse_modes(reader, t, prefix)
        if i == 0:
            reader.check_keys(t, ["elements", "nu"], prefix)
        else:
            reader.check_keys(t, list(SHAFT_KEYS), prefix)
        has_ratio = "length_ratio" in t
        for key in ("gamma", "mu"):
            if has_ratio and key in t:
                reader.fail(prefix + key, "give either gamma/mu or length_ratio, not both")
        if not has_ratio:
            for key in ("inertia_ratio", "rigidity_ratio"):
                if key in t:
                    reader.fail(prefix + key, "only used together with length_ratio")
        shafts.append(ShaftSpec(
            elements=_elements(reader, t, prefix + "elements"),
            gamma=reader.number(t, "gamma", prefix, 1.0, "gamma2") if "gamma" in t
            else None,
            mu=reader.number(t, "mu", prefix, 1.0, "mu2") if "mu" in t else None,
            length_ratio=reader.number(t, "length_ratio", prefix, None)
            if has_ratio else None,
            inertia_ratio=reader.number(t, "inertia_ratio", prefix, 1.0),
            rigidity_ratio=reader.number(t, "rigidity_ratio", prefix, 1.0),
            nu=reader.number(t, "nu", prefix, 0.0, "nu1"),
            theta=reader.number(t, "theta", prefix, 1.0, "theta2")))
    joints = [_joint(reader, t, f"model.joint[{i + 1}].", "lambda")
              for i, t in enumerate(joints_in)]
    zeta = reader.number(table, "zeta", "model.", 0.0)
    return ChainSpec(tuple(shafts), tuple(joints), zeta,
                     modes=_modes(reader, table, "model", len(shafts)))


def read_chain_physical(reader, table):
    """[physical] with [[physical.shaft]] and [[physical.joint]] → :class:`PhysicalChainSpec`."""
    reader.check_keys(table, list(PHYSICAL_KEYS), "physical.")
    shafts_in = _tables(reader, table, "shaft", "physical")
    joints_in = _tables(reader, table, "joint", "physical")
    _count(reader, shafts_in, joints_in, "physical")
    shafts = []
    for i, t in enumerate(shafts_in):
        prefix = f"physical.shaft[{i + 1}]."
        _refuse_modes(reader, t, prefix)
        reader.check_keys(t, list(PHYSICAL_SHAFT_KEYS), prefix)
        values = {}
        for key in ("length", "outer_diameter", "shear_modulus", "density"):
            if key not in t:
                reader.fail(prefix + key, f"missing: give the {key.replace('_', ' ')} of "
                            f"shaft {i + 1}")
            values[key] = reader.number(t, key, prefix, None)
        values["inner_diameter"] = reader.number(t, "inner_diameter", prefix, 0.0)
        values["elements"] = _elements(reader, t, prefix + "elements")
        shaft = Shaft(**values)
        try:
            shaft.validate(prefix)
        except ConfigError as exc:
            reader.fail(exc.key, exc.message)
        shafts.append(PhysicalShaft(shaft, reader.number(t, "a", prefix, 0.0, "a1"),
                                    reader.number(t, "b", prefix, 0.0, "b1")))
    if shafts[0].b == 0 and any(s.a or s.b for s in shafts):
        reader.fail("physical.shaft[1].b", "must be > 0 when other Rayleigh coefficients are "
                    "given: the dimensionless model scales all damping by ζ = b1 k1/(2√(k1 J1))")
    for i, s in enumerate(shafts):
        if s.a and not s.b:
            reader.fail(f"physical.shaft[{i + 1}].b", "must be > 0 when a is given "
                        "(ν = a J/(b k))")
    joints = [_joint(reader, t, f"physical.joint[{i + 1}].", "yoke_inertia")
              for i, t in enumerate(joints_in)]
    return PhysicalChainSpec(tuple(shafts), tuple(joints),
                             modes=_modes(reader, table, "physical", len(shafts)))
