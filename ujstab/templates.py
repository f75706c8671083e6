"""Commented starter configs for ``ujstab init``: one dimensionless, one in SI units.

Both run as they are (``ujstab sweep FILE`` in a few seconds) and name every key with its unit,
default and meaning, so a new user edits rather than writes. The tests load and sweep both.
"""

import json
import os
import shlex
import string
import tempfile
from pathlib import Path

from .errors import OutputExistsError

DIMENSIONLESS = string.Template('''\
# ujstab config: stability chart of two elastic shafts linked by a U-joint (docs/theory.md).
# Run it:   ujstab sweep $path            (chart and tables land in outputs/)
#           ujstab frequencies $path      (natural frequencies and Eq. 26 lines)
# Every value below is the default unless marked otherwise; delete what you do not need.

name = $name                    # basename of every output file (required for a sweep)
title = "Two equal shafts, undamped (the seed's Fig. 2 model)"   # optional chart title

# The dimensionless model (docs/theory.md §2). For SI units use a [physical] table instead:
# `ujstab init --physical` writes an example.
[model]
elements = [1, 1]         # quadratic finite elements of shaft 1 and shaft 2
length_ratio = 1.0        # l2/l1; sets γ2 = inertia_ratio·l2/l1 and μ2 = rigidity_ratio·l1/l2
inertia_ratio = 1.0       # (ρ2 I2)/(ρ1 I1); only with length_ratio
rigidity_ratio = 1.0      # (G2 I2)/(G1 I1); only with length_ratio
# gamma2 = 1.0            # J2/J1 and mu2 = k2/k1 directly, instead of length_ratio
# mu2 = 1.0
lambda = 0.0              # λ = J_d/J1, inertia of each yoke
zeta = 0.0                # ζ, stiffness-proportional damping of shaft 1
nu1 = 0.0                 # ν1, mass- to stiffness-proportional damping of shaft 1
nu2 = 0.0                 # ν2, the same for shaft 2
theta2 = 1.0              # ϑ2 = b2/b1, stiffness-proportional damping of shaft 2 vs shaft 1

[sweep]
omega = [0.05, 3.0, 240]  # dimensionless speed Ω = Ω0 √(J1/k1): [start, stop, points] (x axis)
alpha = [0.0, 1.0, 40]    # joint angle [rad] (y axis); or alpha_deg = [0, 57, 40] in degrees
# length_ratio = [0.2, 2.0, 40]   # or sweep l2/l1 on the y axis (then alpha is one number)

[solver]
tolerance = 1e-6          # unstable where max|ρ| > 1 + tolerance
method = "magnus6"        # "magnus6" (fast, |Δρ| ≤ 1e-8) or "dop853" (slow reference)
resolution = 1.0          # multiplies the integration steps (error ∝ resolution⁻⁶)

[plot]
resonances = ["harmonic", "subharmonic", "sum", "difference"]  # Eq. 26 line types drawn
orders = [1, 2]           # orders k of the lines drawn
lines = "alpha0"          # "alpha0": straight lines at α = 0; "averaged": curves that follow
                          # the time-averaged frequencies as α grows
shade = "binary"          # "binary": unstable in grey; "growth": by ln(max|ρ|)/π, colour bar;
                          # "torque": peak joint torque of the forced response, unstable hatched
''')

PHYSICAL = string.Template('''\
# ujstab config in SI units: a two-piece steel tube driveshaft with a U-joint between the pieces.
# Run it:   ujstab sweep $path                 (chart and tables land in outputs/)
#           ujstab frequencies $path --verbose (frequencies in Hz, critical speeds in rpm,
#                                                and the derived dimensionless values)
# Every shaft value without a default is required. ujstab converts this table to the
# dimensionless model of docs/theory.md §2: I = π(D⁴ − d⁴)/32, J = ρ I l, k = G I / l.

name = $name                    # basename of every output file (required for a sweep)
title = "Steel tube driveshaft 1.2 m + 1.0 m, 90 × 3 mm"   # optional chart title

[physical]
yoke_inertia = 0.012      # J_d, inertia of each yoke [kg·m²] (default 0)
# Damping: Rayleigh coefficients per shaft, C_i = a_i M_i + b_i K_i (default 0) ...
a1 = 0.5                  # mass-proportional, shaft 1 [1/s]
a2 = 0.5                  # mass-proportional, shaft 2 [1/s]
b1 = 4e-6                 # stiffness-proportional, shaft 1 [s]; must be > 0 if any is
b2 = 4e-6                 # stiffness-proportional, shaft 2 [s]
# ... or, instead (not both), the seed's dimensionless zeta, nu1, nu2, theta2.

[physical.shaft1]         # the driving shaft, from the driven end to the U-joint
length = 1.2              # [m]
outer_diameter = 0.090    # [m]
inner_diameter = 0.084    # [m]; default 0 (a solid shaft)
shear_modulus = 80e9      # G [Pa] (steel)
density = 7850.0          # ρ [kg/m³] (steel)
elements = 1              # quadratic finite elements (default 1; more is slower)

[physical.shaft2]         # the driven shaft, from the U-joint to its free end
length = 1.0
outer_diameter = 0.090
inner_diameter = 0.084
shear_modulus = 80e9
density = 7850.0
elements = 1

[sweep]
speed_rpm = [1000, 40000, 200]   # input speed [rpm]: [start, stop, points] (x axis)
alpha_deg = [0, 30, 30]          # joint angle [°] (y axis)
# length_ratio = [0.5, 1.5, 30]  # or sweep l2/l1 (shaft 2's length) with alpha_deg = 10

[solver]
tolerance = 1e-6          # unstable where max|ρ| > 1 + tolerance

[plot]
resonances = ["harmonic", "subharmonic", "sum", "difference"]  # Eq. 26 line types drawn
orders = [1, 2]           # orders k of the lines drawn
lines = "alpha0"          # or "averaged": curves following the time-averaged frequencies
shade = "growth"          # or "binary": unstable points in one grey; or "torque": joint torque
''')


def shell_quote(path):
    """``path`` as one shell word that can also stand in a TOML comment (one line): quoted
    with ``shlex`` where printable, else as a bash ``$'…'`` string with escapes."""
    text = str(path)
    if text.isprintable():
        return shlex.quote(text)
    escaped = "".join(c if c.isprintable() and c not in "'\\" else
                      ("\\" + c if c in "'\\" else repr(c)[1:-1]) for c in text)
    return f"$'{escaped}'"


def template_name(path):
    """The config name for a template at ``path``: the file's stem where it is a valid name
    (config.name_problem), else the stem with offending characters replaced by "_"."""
    from .config import NAME_MAX_BYTES, name_problem

    stem = Path(path).stem
    if name_problem(stem) is None:
        return stem
    cleaned = "".join(c if c.isprintable() and c not in "/\\" else "_" for c in stem)
    cleaned = cleaned.strip().lstrip(".").strip()
    while len(cleaned.encode("utf-8")) > NAME_MAX_BYTES:
        cleaned = cleaned[:-1]
    return cleaned if name_problem(cleaned) is None else "ujstab"


def template(path, physical=False):
    """The template text for a config file at ``path`` (its stem becomes ``name``)."""
    text = PHYSICAL if physical else DIMENSIONLESS
    # json.dumps writes a valid TOML basic string (the same escapes) on one line
    return text.substitute(name=json.dumps(template_name(path), ensure_ascii=False),
                           path=shell_quote(path))


def write_template(path, physical=False, force=False):
    """Write :func:`template` to ``path`` atomically; refuse to replace a file unless ``force``.
    Returns ``(path, name)``, name being the config's name (:func:`template_name`).

    The text goes to a temporary file in the same directory first, then is linked (no
    overwrite) or renamed (``force``) into place, so ``path`` is never half-written.
    """
    path = Path(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path}: exists; use --force to overwrite it")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, temp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(template(path, physical))
        os.chmod(temp, 0o644)  # mkstemp makes it private; a config is an ordinary file
        if force:
            os.replace(temp, path)
            return path, template_name(path)
        try:
            os.link(temp, path)  # fails if path appeared meanwhile: never clobber
        except FileExistsError:
            raise OutputExistsError(f"{path}: exists; use --force to overwrite it") from None
        except OSError:  # a file system without hard links
            if path.exists():
                raise OutputExistsError(f"{path}: exists; use --force to overwrite it") \
                    from None
            os.replace(temp, path)
    finally:
        Path(temp).unlink(missing_ok=True)
    return path, template_name(path)
