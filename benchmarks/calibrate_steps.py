"""Check the Magnus step-count rule of ujstab.floquet over the documented range.

    python benchmarks/calibrate_steps.py [--points N] [--elements P Q] [--zeta Z]

Samples random (Ω, α) with Ω ∈ [0.1, 8], α ∈ [0, 1.4] rad, computes max|ρ| at resolution 1
(the default) and at resolution 3 (error about 3⁶ ≈ 730× smaller, so a reference), and prints
the error distribution and the worst points. The rule's constants (_STEPS_* in floquet.py)
were chosen so the worst error stays below 1e-8; the tests check 1e-7 against DOP853.
"""

import argparse

import numpy as np

from ujstab import floquet
from ujstab.model import Model


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=300)
    parser.add_argument("--elements", type=int, nargs=2, default=(1, 1))
    parser.add_argument("--zeta", type=float, default=0.0)
    args = parser.parse_args()
    model = Model(elements=tuple(args.elements), zeta=args.zeta, nu1=0.1 if args.zeta else 0.0)
    rng = np.random.default_rng(2026)
    omegas = np.exp(rng.uniform(np.log(0.1), np.log(8.0), args.points))
    alphas = rng.uniform(0.0, 1.4, args.points)
    errors, steps = [], []
    for w, a in zip(omegas, alphas):
        fast = floquet.analyze_point(model, w, a)
        fine = floquet.analyze_point(model, w, a, resolution=3.0)
        errors.append(abs(fast.rho_max - fine.rho_max))
        steps.append(fast.steps)
    errors = np.array(errors)
    print(f"model {model}")
    print(f"{args.points} points: median error {np.median(errors):.1e}, "
          f"99th percentile {np.percentile(errors, 99):.1e}, max {errors.max():.1e}, "
          f"mean steps {np.mean(steps):.0f}")
    for i in np.argsort(-errors)[:5]:
        print(f"  Ω = {omegas[i]:.4f}, α = {alphas[i]:.4f}: error {errors[i]:.1e}, "
              f"{steps[i]} steps")


if __name__ == "__main__":
    main()
