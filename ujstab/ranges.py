"""The accepted range of every input, in one table, and the one validator that checks them.

Config files (ujstab/config.py), command-line options (ujstab/cli.py) and the library's entry
points (:class:`ujstab.model.Model`, :func:`ujstab.floquet.analyze_point`, …) all call
:func:`check`, so a value is accepted or refused the same way wherever it comes from, with a
one-line :class:`ujstab.errors.ParameterError` naming the key or argument.

The ranges are physically sensible (a driveline, not an arbitrary ODE) and they bound where
the documented accuracy has been checked (docs/theory.md §14; README "Accepted ranges"):
max|ρ| within about 1e-8 of DOP853 at rtol 1e-12 for every accepted input, together with the
step limit of :data:`ujstab.floquet.MAX_STEPS`, which refuses points (very low Ω for a stiff
or heavily damped model) that would need more steps. They also bound the work of a run before
it starts (elements, grid points, periods; see :mod:`ujstab.resources`).
"""

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError


@dataclass(frozen=True)
class Range:
    """An accepted interval ``[low, high]`` (ends open where ``*_open``) and its unit."""

    low: float
    high: float
    unit: str
    meaning: str
    low_open: bool = False
    high_open: bool = False
    integer: bool = False

    def contains(self, value):
        if self.low_open and not value > self.low or not value >= self.low:
            return False
        return not (self.high_open and not value < self.high or not value <= self.high)

    def text(self):
        """The interval as written in messages and docs, e.g. ``0 < Ω ≤ 1000``."""
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        unit = f" {self.unit}" if self.unit and self.unit != "-" else ""
        return f"{lo}{_num(self.low)}, {_num(self.high)}{hi}{unit}"


def _num(x):
    if x == math.pi / 2:
        return "π/2 (1.5708)"
    if abs(x) == 2 * math.pi:
        return f"{'-' if x < 0 else ''}2π ({x:.5g})"
    return f"{x:g}"


HALF_PI = math.pi / 2

RANGES = {
    # Operating point (docs/theory.md §2): dimensionless speed and joint angle.
    "omega": Range(0.0, 1000.0, "-", "dimensionless input speed Ω = Ω0 √(J1/k1)",
                   low_open=True),
    "alpha": Range(0.0, 1.4, "rad", "joint angle α (80.2°)"),
    "alpha_deg": Range(0.0, 80.0, "°", "joint angle α"),
    "phase": Range(-2 * math.pi, 2 * math.pi, "rad", "phase ψ of a joint's yoke (chains)"),
    "phase_deg": Range(-360.0, 360.0, "°", "phase ψ of a joint's yoke (chains)"),
    "speed_rpm": Range(0.0, 1e7, "rpm", "input speed Ω0", low_open=True),
    # The dimensionless model (docs/theory.md §2).
    "elements": Range(1, 16, "-", "quadratic finite elements per shaft", integer=True),
    # Model objects also serve as internal reference meshes (ujstab/mesh.py: 4× finer).
    "model_elements": Range(1, 64, "-", "quadratic finite elements per shaft of a Model",
                            integer=True),
    "shafts": Range(2, 8, "-", "shafts of a chain (docs/theory.md §13)", integer=True),
    "gamma2": Range(1e-3, 1e3, "-", "γ2 = J2/J1"),
    "mu2": Range(1e-3, 1e3, "-", "μ2 = k2/k1"),
    "length_ratio": Range(0.03, 30.0, "-", "l2/l1"),
    "inertia_ratio": Range(0.03, 30.0, "-", "(ρ2 I2)/(ρ1 I1)"),
    "rigidity_ratio": Range(0.03, 30.0, "-", "(G2 I2)/(G1 I1)"),
    "lambda": Range(0.0, 100.0, "-", "λ = J_d/J1, inertia of each yoke"),
    "zeta": Range(0.0, 1.0, "-", "ζ, stiffness-proportional damping ratio of shaft 1"),
    "nu1": Range(0.0, 100.0, "-", "ν1, mass- to stiffness-proportional damping of shaft 1"),
    "nu2": Range(0.0, 100.0, "-", "ν2, mass- to stiffness-proportional damping of shaft 2"),
    "theta2": Range(0.0, 100.0, "-", "ϑ2 = b2/b1"),
    # [physical] (SI units, ujstab/physical.py).
    "length": Range(1e-3, 100.0, "m", "shaft length"),
    "outer_diameter": Range(1e-4, 10.0, "m", "outer diameter"),
    "inner_diameter": Range(0.0, 10.0, "m", "inner diameter", high_open=True),
    "shear_modulus": Range(1e5, 1e12, "Pa", "shear modulus G"),
    "density": Range(1.0, 1e5, "kg/m³", "density ρ"),
    "yoke_inertia": Range(0.0, 1e4, "kg·m²", "inertia of each yoke J_d"),
    "a1": Range(0.0, 1e6, "1/s", "mass-proportional Rayleigh coefficient"),
    "a2": Range(0.0, 1e6, "1/s", "mass-proportional Rayleigh coefficient"),
    "b1": Range(0.0, 1.0, "s", "stiffness-proportional Rayleigh coefficient"),
    "b2": Range(0.0, 1.0, "s", "stiffness-proportional Rayleigh coefficient"),
    # [solver]
    "tolerance": Range(1e-10, 0.5, "-", "verdict threshold: unstable where max|ρ| > 1 + it"),
    "resolution": Range(0.25, 16.0, "-", "step-count multiplier"),
    # Grids and runs (bounded work; ujstab/resources.py estimates the rest).
    "num": Range(2, 5000, "-", "points of a sweep axis", integer=True),
    "grid_points": Range(4, 1_000_000, "-", "points of a whole grid", integer=True),
    "periods": Range(1, 5000, "-", "periods of π to simulate", integer=True),
    "perturbation": Range(-1.0, 1.0, "rad", "added to every angle and speed",
                          low_open=True, high_open=True),
}
"""Every bounded input, by parameter name. Keys of config tables use the same names."""


def check(parameter, value, key=None, path=None):
    """``value`` as a float (an int for integer parameters) if it lies in RANGES[parameter].

    key : how the message names the value (a config key such as ``model.zeta``, an option
        such as ``--omega``, an argument); default ``parameter``.
    path : the config file, for the message.
    Raises :class:`ParameterError` (a ConfigError and a ValueError) for a wrong type, NaN, an
    infinity or a value out of range.
    """
    spec = RANGES[parameter]
    name = parameter if key is None else key
    if spec.integer:
        if isinstance(value, bool) or not _is_integer(value):
            raise ParameterError(f"must be a whole number in {spec.text()} ({spec.meaning}), "
                                 f"got {value!r}", path=path, key=name, value=value)
        value = int(value)
    else:
        if isinstance(value, bool) or not isinstance(value, (int, float)) and \
                not _is_real(value):
            raise ParameterError(f"must be a number in {spec.text()} ({spec.meaning}), got "
                                 f"{value!r}", path=path, key=name, value=value)
        try:
            value = float(value)
        except OverflowError:  # an int too large for a float
            value = math.copysign(math.inf, value)
        if not math.isfinite(value):
            raise ParameterError(f"must be a finite number in {spec.text()} ({spec.meaning}), "
                                 f"got {value}", path=path, key=name, value=value)
    if not spec.contains(value):
        raise ParameterError(f"must be in {spec.text()} ({spec.meaning}), got {value:g}",
                             path=path, key=name, value=value)
    return value


def check_array(parameter, values, key=None, path=None):
    """``values`` as a float array if every entry lies in RANGES[parameter], else the
    :class:`ParameterError` of :func:`check` for the first entry that does not."""
    array = np.asarray(values, dtype=float) if not isinstance(values, np.ndarray) \
        else values.astype(float, copy=False)
    spec = RANGES[parameter]
    flat = array.ravel()
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(flat) & (flat > spec.low if spec.low_open else flat >= spec.low) \
            & (flat < spec.high if spec.high_open else flat <= spec.high)
    if not ok.all():
        check(parameter, float(flat[np.flatnonzero(~ok)[0]]), key, path)
    return array


def check_choice(value, choices, key):
    """``value`` if it is one of ``choices``, else a :class:`ParameterError` naming ``key``."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(f"must be one of {', '.join(choices)}, got {value!r}", key=key,
                             value=value)
    return value


def _is_integer(value):
    return isinstance(value, (int, np.integer))


def _is_real(value):
    return isinstance(value, (np.floating, np.integer))


def describe():
    """The table as Markdown rows (parameter, accepted range, meaning), for the docs."""
    rows = ["| parameter | accepted | meaning |", "| --- | --- | --- |"]
    rows += [f"| `{name}` | {spec.text()} | {spec.meaning.replace('|', chr(92) + '|')} |"
             for name, spec in RANGES.items()]
    return "\n".join(rows)
