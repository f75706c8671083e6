"""Check the accuracy claim at random points of the accepted ranges (docs/theory.md §14.2).

    python benchmarks/accepted_corners.py [--points N] [--seed S]

Draws N operating points and models from the whole table of ujstab/ranges.py (log-uniform
where a range spans decades: γ2, μ2, λ, ζ, ν, ϑ2, Ω; uniform in α; p, q from 1 to 3; half of
the models undamped, a quarter with λ = 0), computes max|ρ| with the default fast method
(magnus6, resolution 1) and with ``method = "dop853"`` (scipy's DOP853 at rtol 1e-12 on the
state form of docs/theory.md §5), and prints every error and the worst. Points the step limit
or the time estimate refuses are counted as refused: the claim covers what is accepted. The
claim is max|ρ| within about 1e-8; an error above 1e-7 is printed as a FAILURE.
"""

import argparse
import math
import time

import numpy as np

from ujstab import floquet, ranges
from ujstab.errors import ResourceError
from ujstab.model import Model
from ujstab.resources import check_point


def _log_uniform(rng, low, high):
    return float(math.exp(rng.uniform(math.log(low), math.log(high))))


def draw(rng):
    """One random (model, Ω, α) inside the accepted ranges."""
    r = ranges.RANGES
    damped = rng.random() < 0.5
    model = Model(
        elements=(int(rng.integers(1, 4)), int(rng.integers(1, 4))),
        gamma2=_log_uniform(rng, r["gamma2"].low, r["gamma2"].high),
        mu2=_log_uniform(rng, r["mu2"].low, r["mu2"].high),
        lam=0.0 if rng.random() < 0.25 else _log_uniform(rng, 1e-3, r["lambda"].high),
        zeta=_log_uniform(rng, 1e-3, r["zeta"].high) if damped else 0.0,
        nu1=_log_uniform(rng, 1e-3, r["nu1"].high) if damped and rng.random() < 0.5 else 0.0,
        nu2=_log_uniform(rng, 1e-3, r["nu2"].high) if damped and rng.random() < 0.5 else 0.0,
        theta2=_log_uniform(rng, 1e-2, r["theta2"].high) if damped else 1.0,
    )
    omega = _log_uniform(rng, 0.05, r["omega"].high)
    alpha = float(rng.uniform(0.0, r["alpha"].high))
    return model, omega, alpha


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=40)
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    errors, refused, failures = [], 0, 0
    start = time.perf_counter()
    solver = type("Solver", (), {"resolution": 1.0, "about": "kinematic", "method": "magnus6"})
    for i in range(args.points):
        model, omega, alpha = draw(rng)
        label = (f"#{i} p,q={model.elements} γ2={model.gamma2:.3g} μ2={model.mu2:.3g} "
                 f"λ={model.lam:.3g} ζ={model.zeta:.3g} ν={model.nu1:.3g},{model.nu2:.3g} "
                 f"ϑ2={model.theta2:.3g} Ω={omega:.4g} α={alpha:.3f}")
        try:
            check_point(model, omega, alpha, solver)
            fast = floquet.analyze_point(model, omega, alpha)
        except (floquet.SolverRangeError, ResourceError) as exc:
            refused += 1
            print(f"{label}: refused ({exc.__class__.__name__})", flush=True)
            continue
        ref = floquet.analyze_point(model, omega, alpha, method="dop853")
        error = abs(fast.rho_max - ref.rho_max)
        errors.append(error)
        failures += error > 1e-7
        flag = "  FAILURE" if error > 1e-7 else ""
        print(f"{label}: max|ρ| {ref.rho_max:.10f} (dop853), error {error:.1e}, "
              f"{fast.steps} steps{flag}", flush=True)
    errors = np.array(errors)
    print(f"{len(errors)} points compared, {refused} refused, {failures} above 1e-7, in "
          f"{time.perf_counter() - start:.0f} s; largest error {errors.max():.1e}, median "
          f"{np.median(errors):.1e}")


if __name__ == "__main__":
    main()
