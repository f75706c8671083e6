"""Precompute independent reference values for the chart tests (run: `make reference`).

Every number written here comes from ``tests/reference.py`` alone — its own assembly of
docs/theory.md §3–5 and §11 and scipy's DOP853 at rtol = atol = 1e-12 — never from ujstab's
engine. The tests then run ujstab live and compare:

* ``tests/data/reference_rows.csv`` (test_batched.py): rows computed the way a sweep computes
  them (``ujstab.sweep.compute_response_row``, the charts' path, and ``compute_row``: 64 Ω per
  row, so the points share step meshes and run the batched polynomial branches of forced.py
  and floquet.py), for six models spanning p, q = 1..3, λ > 0,
  damped with ν1 ≠ ν2 and ϑ2 ≠ 1, and undamped. One line per compared point: the row's
  model, α and Ω axis, the point's index in the row, max|ρ| and tr Φ of the reference.
  The compared indices were chosen once by hand: evenly spread over each row plus the points
  where an exploratory run found the engine's error largest, so the test is sharp.
* ``tests/data/reference_golden.csv`` (test_golden_reference.py): 24 points of each golden
  grid of tests/data (make_golden.py), with the coordinates derived here from the config
  TOML files (read with tomllib, not ujstab.config) and max|ρ| and the zone type of the
  reference. Half the points are the grid points nearest the seed's Eq. 26 subharmonic and
  sum-type lines (reference frequencies), where tongues are, half are spread at random.

* ``tests/data/reference_heavy.csv`` (test_heavy_damping.py): heavily damped rows and points
  (ζ up to 1, ν up to 100, docs/theory.md §14), where the step rule's damping term and the
  step-doubling self-check set the steps; same columns as reference_rows.csv.

* ``tests/data/reference_forced.csv`` (test_batched.py): the periodic forced response of
  docs/theory.md §11 (peaks of twist1, twist2, torque1) at every other point of
  reference_rows.csv, from ``reference.forced_response`` (its own forcing N(τ), DOP853, a
  bounded search for each peak on the dense output).

* ``tests/data/reference_orbits.csv`` (test_exact.py): periodic orbits of the exact
  equations (docs/theory.md §9–10) and their multipliers from ``tests/reference_exact.py`` (its own
  matrices, kinematics and equations; Newton shooting with DOP853 at rtol 1e-12), at
  docs/theory.md §10's points and at models with every parameter set.

Takes about 2 minutes on one core. Regenerate when the rows, GOLDEN_GRID or a bundled
config change; review the diff (values move only at round-off unless the reference changed).
"""

import csv
import sys
import tomllib
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import reference_exact as rx  # noqa: E402

import reference as ref  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
ROWS_CSV = DATA / "reference_rows.csv"
GOLDEN_CSV = DATA / "reference_golden.csv"
ORBITS_CSV = DATA / "reference_orbits.csv"
HEAVY_CSV = DATA / "reference_heavy.csv"
FORCED_CSV = DATA / "reference_forced.csv"

# The models of the rows: (p, q, γ2, μ2, λ, ζ, ν1, ν2, ϑ2).
MODELS = {
    "A": ref.Params(1, 1),  # the seed's model
    "B": ref.Params(2, 3, gamma2=0.8, mu2=1.3, lam=0.15),
    "C": ref.Params(3, 1, gamma2=1.4, mu2=0.7, lam=0.1, zeta=0.02, nu1=0.3, nu2=0.05,
                    theta2=0.6),
    "D": ref.Params(1, 2, gamma2=1.1, mu2=0.9, lam=0.05, zeta=0.01, nu1=0.0, nu2=0.2,
                    theta2=1.5),
    "E": ref.Params(3, 3, gamma2=1.2, mu2=0.8, lam=0.1),
    "F": ref.Params(2, 2, gamma2=0.7, mu2=1.6, lam=0.2, zeta=0.03, nu1=0.1, nu2=0.4,
                    theta2=0.8),
}
# (model, α [rad], Ω axis (start, stop, num) as np.linspace, compared indices of the row).
ROWS = [
    ("A", 1.2, (0.6, 3.0, 64), [5, 6, 12, 15, 19, 30, 34, 42, 49, 63]),
    ("A", 0.8, (1.5, 6.0, 64), [6, 7, 10, 12, 20, 28, 34, 49, 63]),
    ("B", 1.0, (2.0, 6.0, 64), [5, 6, 8, 9, 11, 19, 34, 49, 60, 63]),
    ("C", 1.2, (2.5, 6.0, 64), [0, 16, 32, 46, 47, 48, 62, 63]),
    ("C", 0.6, (1.5, 4.0, 64), [0, 1, 2, 16, 32, 47, 58, 59, 60, 63]),
    ("D", 1.3, (0.8, 3.0, 64), [0, 9, 16, 32, 38, 39, 43, 44, 47, 63]),
    ("D", 0.9, (1.5, 5.0, 64), [3, 11, 16, 17, 18, 33, 48, 63]),
    ("E", 1.1, (2.0, 6.0, 64), [2, 4, 10, 17, 21, 32, 42, 44, 48, 63]),
    ("F", 1.2, (2.5, 6.0, 64), [0, 16, 32, 34, 35, 47, 62, 63]),
    ("F", 0.5, (1.5, 5.0, 64), [7, 15, 16, 20, 33, 46, 59]),
]
# Heavy damping (docs/theory.md §14): two rows of 32 Ω whose points share step meshes (the
# batched branch) and whose steps the damping term of the rule sets, and single points of a
# model on which the step-doubling self-check doubles the rule's steps.
HEAVY_MODELS = {
    "G": ref.Params(1, 1, zeta=0.3),
    "H": ref.Params(1, 1, gamma2=0.9, mu2=1.2, lam=0.1, zeta=0.05, nu1=100.0, nu2=30.0,
                    theta2=0.7),
    "I": ref.Params(2, 2, zeta=1.0),
}
HEAVY_ROWS = [
    ("G", 0.8, (2.5, 8.0, 32), [10, 13, 16, 19, 20, 25, 31]),
    ("H", 0.8, (2.5, 8.0, 32), [10, 14, 18, 22, 23, 27, 31]),
    ("I", 1.2, (8.0, 8.0, 1), [0]),
    ("I", 1.2, (6.0, 6.0, 1), [0]),
]
PARAM_COLUMNS = ("p", "q", "gamma2", "mu2", "lam", "zeta", "nu1", "nu2", "theta2")

FIGURES = ("fig2", "fig3a", "fig3b", "fig4a", "fig4b", "damped")
GOLDEN_GRID = (48, 16)  # as tests/make_golden.py; test_golden_reference.py checks they agree
GOLDEN_SAMPLES = 24
OMEGA_MIN_SAMPLE = 0.3  # below it DOP853 needs many seconds per point


# Exact orbits: (name, (p, q, γ2, μ2, λ, ζ, ν1, ν2, ϑ2), Ω, α).
ORBIT_MODELS = {
    "seed": rx.Params(),
    "damped": rx.Params(zeta=0.01),
    "odd": rx.Params(2, 1, gamma2=1.3, mu2=0.7, lam=0.1, zeta=0.02, nu1=1.0, nu2=0.3,
                     theta2=0.5),
    "fine": rx.Params(2, 2, gamma2=1.5, mu2=0.7, lam=0.2),
    "long": rx.Params(1, 3, gamma2=0.8, mu2=1.2, lam=0.05, zeta=0.015, nu1=0.2, nu2=0.6,
                      theta2=1.4),
}
ORBITS = [
    ("seed", 0.786, 0.3), ("seed", 1.59, 0.6), ("seed", 2.45, 0.8), ("seed", 2.55, 0.8),
    ("seed", 2.70, 0.8), ("seed", 2.70, 0.7), ("seed", 3.0, 1.1), ("damped", 2.55, 0.8),
    ("odd", 0.9, 0.6), ("fine", 1.3, 0.7), ("long", 1.7, 0.5),
]


def zone_of(rho):
    """docs/theory.md §6 from the critical multiplier: "harmonic" (real > 0), "subharmonic" (real <
    0), "combination" (complex pair), "" if stable at 1e-6; "?" where the type is too close
    to call (|Im ρ| between 1e-9 and 1e-3 of |ρ|)."""
    critical = rho[0]
    if abs(critical) <= 1.0 + 1e-6:
        return ""
    ratio = abs(critical.imag) / abs(critical)
    if ratio <= 1e-9:
        return "harmonic" if critical.real > 0 else "subharmonic"
    return "combination" if ratio >= 1e-3 else "?"


def reference_rows(rows=ROWS, models=MODELS):
    out = []
    for row, (name, alpha, (start, stop, num), indices) in enumerate(rows):
        par = models[name]
        omegas = np.linspace(start, stop, num)
        for i in indices:
            phi = ref.monodromy(par, omegas[i], alpha)
            rho = ref.multipliers(phi)
            out.append({"row": row, "model": name,
                        **{c: getattr(par, c) for c in PARAM_COLUMNS},
                        "alpha": alpha, "omega_start": start, "omega_stop": stop,
                        "omega_num": num, "index": i, "omega": repr(float(omegas[i])),
                        "rho_max": repr(float(abs(rho[0]))),
                        "trace": repr(float(np.trace(phi)))})
        print(f"row {row}: {len(indices)} points", file=sys.stderr)
    return out


def reference_forced(rows=ROWS, models=MODELS):
    """The forced response (docs/theory.md §11) at every other compared point of ``rows``."""
    out = []
    for row, (name, alpha, (start, stop, num), indices) in enumerate(rows):
        par = models[name]
        omegas = np.linspace(start, stop, num)
        for i in indices[::2]:
            _, peaks, drift = ref.forced_response(par, omegas[i], alpha)
            out.append({"row": row, "model": name,
                        **{c: getattr(par, c) for c in PARAM_COLUMNS},
                        "alpha": alpha, "omega_start": start, "omega_stop": stop,
                        "omega_num": num, "index": i, "omega": repr(float(omegas[i])),
                        "twist1": repr(float(peaks[0])), "twist2": repr(float(peaks[1])),
                        "torque1": repr(float(peaks[2])), "drift": f"{drift:.1e}"})
        print(f"forced row {row}: {len(indices[::2])} points", file=sys.stderr)
    return out


def axis(value, num):
    """A config axis [start, stop, n] at the golden size ``num``, or a fixed scalar."""
    if isinstance(value, list):
        return np.linspace(float(value[0]), float(value[1]), num)
    return np.array([float(value)])


def golden_points(name):
    """(Ω, α, l2/l1, Params) of every golden grid point, in the grid CSV's order."""
    conf = tomllib.loads((ROOT / "configs" / f"{name}.toml").read_text())
    model, sweep = conf.get("model", {}), conf["sweep"]
    omegas = axis(sweep["omega"], GOLDEN_GRID[0])
    if "length_ratio" in sweep:
        rows = [(float(sweep["alpha"]), r) for r in axis(sweep["length_ratio"], GOLDEN_GRID[1])]
    else:
        rows = [(a, float(model.get("length_ratio", 1.0)))
                for a in axis(sweep["alpha"], GOLDEN_GRID[1])]
    p, q = model.get("elements", [1, 1])
    points = []
    for alpha, ratio in rows:  # docs/theory.md §2: γ2 = (J ratio) r, μ2 = (GI ratio) / r
        par = ref.Params(p, q, gamma2=model.get("inertia_ratio", 1.0) * ratio,
                         mu2=model.get("rigidity_ratio", 1.0) / ratio,
                         lam=model.get("lambda", 0.0), zeta=model.get("zeta", 0.0),
                         nu1=model.get("nu1", 0.0), nu2=model.get("nu2", 0.0),
                         theta2=model.get("theta2", 1.0))
        points += [(float(w), float(alpha), float(ratio), par) for w in omegas]
    return points


def golden_sample(name, points):
    """Indices: grid points nearest the S and C+ lines of Eq. 26 (k = 1) in rows with a
    sizeable joint angle, then random ones, all with Ω ≥ OMEGA_MIN_SAMPLE."""
    rng = np.random.default_rng(sum(map(ord, name)))
    nx = GOLDEN_GRID[0]
    omegas = np.array([p[0] for p in points[:nx]])
    usable = np.flatnonzero(omegas >= OMEGA_MIN_SAMPLE)
    chosen = []
    rows = len(points) // nx
    candidates = [r for r in range(rows) if points[r * nx][1] >= 0.3] or list(range(rows))
    while len(chosen) < GOLDEN_SAMPLES // 2:
        r = int(rng.choice(candidates))
        w = ref.natural_frequencies(points[r * nx][3])
        lines = list(w[:3]) + [(w[i] + w[j]) / 2 for i in range(3) for j in range(i + 1, 3)]
        target = float(rng.choice(lines))
        i = usable[np.argmin(np.abs(omegas[usable] - target))]
        if r * nx + i not in chosen:
            chosen.append(int(r * nx + i))
    while len(chosen) < GOLDEN_SAMPLES:
        k = int(rng.integers(rows)) * nx + int(rng.choice(usable))
        if k not in chosen:
            chosen.append(k)
    return sorted(chosen)


def reference_golden():
    out = []
    for name in FIGURES:
        points = golden_points(name)
        picked = golden_sample(name, points)
        for k in picked:
            omega, alpha, ratio, par = points[k]
            rho = ref.multipliers(ref.monodromy(par, omega, alpha))
            out.append({"figure": name, "index": k, "omega": repr(omega),
                        "alpha": repr(alpha), "length_ratio": repr(ratio),
                        "rho_max": repr(float(abs(rho[0]))), "zone": zone_of(rho)})
        unstable = sum(1 for r in out if r["figure"] == name and r["zone"])
        print(f"{name}: {len(picked)} points, {unstable} unstable", file=sys.stderr)
    return out


def reference_orbits():
    out = []
    for name, omega, alpha in ORBITS:
        par = ORBIT_MODELS[name]
        orbit = rx.periodic_orbit(par, omega, alpha)
        out.append({"model": name, **{c: getattr(par, c) for c in PARAM_COLUMNS},
                    "omega": omega, "alpha": alpha, "residual": f"{orbit.residual:.3e}",
                    "z0": " ".join(repr(float(v)) for v in orbit.initial_state),
                    "rho_re": " ".join(repr(float(v)) for v in orbit.multipliers.real),
                    "rho_im": " ".join(repr(float(v)) for v in orbit.multipliers.imag)})
        print(f"orbit {name} {omega} {alpha}: max|ρ| {orbit.rho_max:.6f}", file=sys.stderr)
    return out


def write(path, rows):
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(path)
    print(f"wrote {path}: {len(rows)} points", file=sys.stderr)


def main(which=("rows", "golden", "orbits", "heavy", "forced")):
    DATA.mkdir(exist_ok=True)
    if "rows" in which:
        write(ROWS_CSV, reference_rows())
    if "golden" in which:
        write(GOLDEN_CSV, reference_golden())
    if "orbits" in which:
        write(ORBITS_CSV, reference_orbits())
    if "heavy" in which:
        write(HEAVY_CSV, reference_rows(HEAVY_ROWS, HEAVY_MODELS))
    if "forced" in which:
        write(FORCED_CSV, reference_forced())


if __name__ == "__main__":
    main(sys.argv[1:] or ("rows", "golden", "orbits", "heavy", "forced"))
