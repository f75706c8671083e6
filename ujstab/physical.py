"""Shaft drawings in SI units → the dimensionless model of docs/theory.md §2.

A driveline engineer knows lengths, tube diameters, materials and a speed range in rpm; the
Floquet analysis works with the dimensionless groups γ2, μ2, λ, ζ, ν1, ν2, ϑ2 and the speed
Ω = Ω0 √(J1/k1). This module converts one into the other and back (critical speeds in rpm,
frequencies in Hz). Pure: dataclasses in, numbers and :class:`~ujstab.model.Model` out; bad
values raise :class:`~ujstab.errors.ConfigError` naming the ``physical.…`` key.

Conversion (docs/theory.md §2), per shaft i:

    I_i = π (D_i⁴ − d_i⁴) / 32      polar second moment of the section [m⁴]
    J_i = ρ_i I_i l_i               polar mass moment of inertia of the shaft [kg·m²]
    k_i = G_i I_i / l_i             torsional stiffness [N·m/rad]

and γ2 = J2/J1, μ2 = k2/k1, λ = J_d/J1, Ω = Ω0 √(J1/k1). Rayleigh damping (C_i = a_i M_i +
b_i K_i) gives ζ = b1 k1 / (2 √(k1 J1)), ϑ2 = b2/b1, ν1 = a1 J1/(b1 k1), ν2 = a2 J2/(b2 k2).
"""

import math
from dataclasses import dataclass, replace

from . import ranges
from .errors import ConfigError, ParameterError
from .model import Model
from .reduction import reduced_model

RPM = 2.0 * math.pi / 60.0
"""One revolution per minute in rad/s."""

SHAFT_UNITS = {"length": "m", "outer_diameter": "m", "inner_diameter": "m",
               "shear_modulus": "Pa", "density": "kg/m³", "elements": "-"}
"""The keys of a [physical.shaftN] table and their units."""
SEED_DAMPING_KEYS = ("zeta", "nu1", "nu2", "theta2")
RAYLEIGH_KEYS = ("a1", "a2", "b1", "b2")


# The derived dimensionless group of each Model argument, and the [physical] keys it comes from.
_DERIVED_SOURCES = {
    "gamma2": ("physical.shaft2", "γ2 = J2/J1", "gamma2"),
    "mu2": ("physical.shaft2", "μ2 = k2/k1", "mu2"),
    "lam": ("physical.yoke_inertia", "λ = J_d/J1", "lambda"),
    "zeta": ("physical.b1", "ζ = b1 k1/(2√(k1 J1))", "zeta"),
    "nu1": ("physical.a1", "ν1 = a1 J1/(b1 k1)", "nu1"),
    "nu2": ("physical.a2", "ν2 = a2 J2/(b2 k2)", "nu2"),
    "theta2": ("physical.b2", "ϑ2 = b2/b1", "theta2"),
}


def _fail(key, message):
    raise ConfigError(message, key=key)


def _check(key, value, parameter=None):
    """``value`` checked against the accepted range of ``parameter`` (default: the last part
    of ``key``), ujstab/ranges.py."""
    return ranges.check(parameter or key.rsplit(".", 1)[-1], value, key=key)


@dataclass(frozen=True)
class Shaft:
    """One uniform shaft loaded in torsion: a solid bar or a tube.

    length : l. [m]
    outer_diameter : D. [m]
    shear_modulus : G (steel about 80e9). [Pa]
    density : ρ (steel about 7850). [kg/m³]
    inner_diameter : d; 0 for a solid shaft, else < D. [m]
    elements : number of quadratic finite elements along the shaft (docs/theory.md §3). [-]
    """

    length: float
    outer_diameter: float
    shear_modulus: float
    density: float
    inner_diameter: float = 0.0
    elements: int = 1

    def validate(self, prefix):
        """Raise :class:`ConfigError` naming ``prefix + key`` for the first bad value."""
        for key in ("length", "outer_diameter", "inner_diameter", "shear_modulus", "density"):
            _check(prefix + key, getattr(self, key))
        if self.inner_diameter >= self.outer_diameter:
            _fail(prefix + "inner_diameter", f"must be smaller than outer_diameter "
                  f"({self.outer_diameter:g} m), got {self.inner_diameter:g} m")
        _check(prefix + "elements", self.elements)

    @property
    def polar_moment(self):
        """I = π (D⁴ − d⁴) / 32, polar second moment of area of the section. [m⁴]"""
        return math.pi * (self.outer_diameter ** 4 - self.inner_diameter ** 4) / 32.0

    @property
    def inertia(self):
        """J = ρ I l, polar mass moment of inertia of the whole shaft. [kg·m²]"""
        return self.density * self.polar_moment * self.length

    @property
    def stiffness(self):
        """k = G I / l, torsional stiffness of the whole shaft. [N·m/rad]"""
        return self.shear_modulus * self.polar_moment / self.length

    def to_toml(self):
        out = {"length": self.length, "outer_diameter": self.outer_diameter}
        if self.inner_diameter:
            out["inner_diameter"] = self.inner_diameter
        out.update(shear_modulus=self.shear_modulus, density=self.density,
                   elements=self.elements)
        return out


@dataclass(frozen=True)
class SeedDamping:
    """Damping given directly as the seed's dimensionless ζ, ν1, ν2, ϑ2 (docs/theory.md §2). [-]"""

    zeta: float = 0.0
    nu1: float = 0.0
    nu2: float = 0.0
    theta2: float = 1.0

    def validate(self, prefix):
        for key in SEED_DAMPING_KEYS:
            _check(prefix + key, getattr(self, key))

    def dimensionless(self, shaft1, shaft2):
        return self.zeta, self.nu1, self.nu2, self.theta2

    def to_toml(self):
        return {key: getattr(self, key) for key in SEED_DAMPING_KEYS}


@dataclass(frozen=True)
class RayleighDamping:
    """Rayleigh damping of each shaft, C_i = a_i M_i + b_i K_i.

    a1, a2 : mass-proportional coefficients. [1/s]
    b1, b2 : stiffness-proportional coefficients. [s]

    The dimensionless model scales every damping term by ζ ∝ b1 (docs/theory.md §3), so b1 must be
    > 0 as soon as any coefficient is, and b2 > 0 whenever a2 is.
    """

    a1: float = 0.0
    a2: float = 0.0
    b1: float = 0.0
    b2: float = 0.0

    def validate(self, prefix):
        for key in RAYLEIGH_KEYS:
            _check(prefix + key, getattr(self, key))
        if self.b1 == 0 and (self.a1 or self.a2 or self.b2):
            _fail(prefix + "b1", "must be > 0 when other Rayleigh coefficients are given: the "
                  "dimensionless model scales all damping by ζ = b1 k1 / (2 √(k1 J1))")
        if self.b2 == 0 and self.a2:
            _fail(prefix + "b2", "must be > 0 when a2 is given (ν2 = a2 J2 / (b2 k2))")

    def dimensionless(self, shaft1, shaft2):
        """(ζ, ν1, ν2, ϑ2) of docs/theory.md §2 for the two shafts. [-]"""
        if self.b1 == 0:
            return 0.0, 0.0, 0.0, 1.0
        j1, k1, j2, k2 = shaft1.inertia, shaft1.stiffness, shaft2.inertia, shaft2.stiffness
        zeta = self.b1 * k1 / (2.0 * math.sqrt(k1 * j1))
        nu1 = self.a1 * j1 / (self.b1 * k1)
        nu2 = self.a2 * j2 / (self.b2 * k2) if self.b2 > 0 else 0.0
        return zeta, nu1, nu2, self.b2 / self.b1

    def to_toml(self):
        return {key: getattr(self, key) for key in RAYLEIGH_KEYS}


@dataclass(frozen=True)
class Derived:
    """Everything the conversion computes, for display (``ujstab frequencies --verbose``).

    polar_moment1, polar_moment2 : I_i. [m⁴]
    inertia1, inertia2 : J_i. [kg·m²]
    stiffness1, stiffness2 : k_i. [N·m/rad]
    speed_unit : √(k1/J1), the physical speed of Ω = 1 and of ω = 1. [rad/s]
    length_ratio : l2/l1. [-]
    model : the dimensionless :class:`Model`.
    """

    polar_moment1: float
    polar_moment2: float
    inertia1: float
    inertia2: float
    stiffness1: float
    stiffness2: float
    speed_unit: float
    length_ratio: float
    model: Model

    @property
    def rpm_per_omega(self):
        """Input speed in rpm at Ω = 1. [rpm]"""
        return self.speed_unit / RPM


@dataclass(frozen=True)
class PhysicalSpec:
    """A driveline in SI units: the [physical] table of a config file.

    shaft1, shaft2 : the driving and the driven :class:`Shaft`.
    yoke_inertia : J_d, inertia of each yoke. [kg·m²]
    damping : :class:`SeedDamping` or :class:`RayleighDamping`.
    modes : None (the nodal model), (m1, m2) or "auto": a reduced model (docs/theory.md §12).
    omega_range : (Ω_min, Ω_max) for modes = "auto" (set from [sweep] or the point). [-]

    Offers the interface of :class:`ujstab.config.ModelSpec` (``model(length_ratio)``,
    ``effective_length_ratio``, ``to_toml()``); a length ratio r means l2 = r·l1 with shaft 2's
    section and material unchanged.
    """

    shaft1: Shaft
    shaft2: Shaft
    yoke_inertia: float = 0.0
    damping: SeedDamping | RayleighDamping = SeedDamping()
    modes: tuple | str | None = None
    omega_range: tuple | None = None

    table = "physical"  # the config table this spec is read from and written to

    def __post_init__(self):
        self.shaft1.validate("physical.shaft1.")
        self.shaft2.validate("physical.shaft2.")
        _check("physical.yoke_inertia", self.yoke_inertia)
        self.damping.validate("physical.")

    def with_length_ratio(self, length_ratio):
        """The same driveline with shaft 2 of length ``length_ratio`` · l1."""
        _check("sweep.length_ratio", length_ratio, "length_ratio")
        return replace(self, shaft2=replace(self.shaft2,
                                            length=length_ratio * self.shaft1.length))

    def derived(self, length_ratio=None):
        """The :class:`Derived` values, optionally with l2 = ``length_ratio`` · l1."""
        spec = self if length_ratio is None else self.with_length_ratio(length_ratio)
        s1, s2 = spec.shaft1, spec.shaft2
        j1, k1 = s1.inertia, s1.stiffness
        zeta, nu1, nu2, theta2 = spec.damping.dimensionless(s1, s2)
        try:
            model = Model((s1.elements, s2.elements), gamma2=s2.inertia / j1,
                          mu2=s2.stiffness / k1, lam=spec.yoke_inertia / j1, zeta=zeta,
                          nu1=nu1, nu2=nu2, theta2=theta2)
        except ParameterError as exc:  # name what the user wrote, not the derived group
            where, what, parameter = _DERIVED_SOURCES[exc.key]
            raise ParameterError(f"gives {what} = {exc.value:.4g}, outside the accepted "
                                 f"{ranges.RANGES[parameter].text()}", key=where,
                                 value=exc.value) from None
        return Derived(s1.polar_moment, s2.polar_moment, j1, s2.inertia, k1, s2.stiffness,
                       math.sqrt(k1 / j1), s2.length / s1.length, model)

    def model(self, length_ratio=None):
        """The dimensionless :class:`Model`, optionally with l2 = ``length_ratio`` · l1."""
        return reduced_model(self.derived(length_ratio).model, self.modes, self.omega_range)

    @property
    def length_ratio(self):
        """l2/l1 as drawn. [-]"""
        return self.shaft2.length / self.shaft1.length

    @property
    def effective_length_ratio(self):
        return self.length_ratio

    @property
    def speed_unit(self):
        """√(k1/J1): the input speed Ω0 at Ω = 1 (shaft 1 only, so any l2/l1). [rad/s]"""
        return math.sqrt(self.shaft1.stiffness / self.shaft1.inertia)

    def omega_from_rpm(self, rpm):
        """Dimensionless speed Ω of an input speed in rpm (scalar or array). [-]"""
        return rpm * RPM / self.speed_unit

    def rpm_from_omega(self, omega):
        """Input speed in rpm of a dimensionless speed Ω (scalar or array). [rpm]"""
        return omega * self.speed_unit / RPM

    def hz_from_omega(self, omega):
        """Frequency in Hz of a dimensionless natural frequency ω (scalar or array). [Hz]"""
        return omega * self.speed_unit / (2.0 * math.pi)

    def to_toml(self):
        out = {"shaft1": self.shaft1.to_toml(), "shaft2": self.shaft2.to_toml(),
               "yoke_inertia": self.yoke_inertia}
        out.update(self.damping.to_toml())
        if self.modes is not None:
            out["modes"] = self.modes if isinstance(self.modes, str) else list(self.modes)
        return out
