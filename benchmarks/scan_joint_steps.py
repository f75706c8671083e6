"""Scan the joint factor of the Magnus step rule (docs/theory.md §6.4, §14.2) at large α.

    python benchmarks/scan_joint_steps.py [--elements P Q] [--nodal] [--zeta Z]
        [--omegas LO HI NUM] [--alphas A ...] [--gamma2 G] [--mu2 M] [--lam L]

For each (Ω, α) on a geometric Ω axis: the model (by default the `modes = "auto"` reduced
model of the given mesh at that Ω, as a chart computes it; --nodal for the nodal model),
max|ρ| at the rule's step count without the joint factor (old) and with it (new), against
the same engine at four times the old count (its error (1/4)⁶ of the old one). Prints per α
the worst errors and the factor c the worst point needs on the phase term, 1 + c sin²α, for
5e-9 (assuming error ∝ S⁻⁶); the rule uses c = floquet._STEPS_PHASE_JOINT for reduced models
and 0 for nodal ones (floquet.phase_joint), whatever the model, "with it" means c. Stable undamped
points are exact (|ρ| = 1 to round-off) and show errors of 1e-15. Minutes for 22 states.
"""

import argparse

import numpy as np

from ujstab import floquet, reduction
from ujstab.model import Model

TARGET = 5e-9


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--elements", type=int, nargs=2, default=(10, 10))
    parser.add_argument("--nodal", action="store_true", help="the nodal model, not reduced")
    parser.add_argument("--zeta", type=float, default=0.0)
    parser.add_argument("--gamma2", type=float, default=1.0)
    parser.add_argument("--mu2", type=float, default=1.0)
    parser.add_argument("--lam", type=float, default=0.0)
    parser.add_argument("--omegas", type=float, nargs=3, default=(0.15, 6.0, 45),
                        metavar=("LO", "HI", "NUM"))
    parser.add_argument("--alphas", type=float, nargs="+", default=(0.6, 0.8, 1.0, 1.2, 1.4))
    args = parser.parse_args()
    full = Model(tuple(args.elements), gamma2=args.gamma2, mu2=args.mu2, lam=args.lam,
                 zeta=args.zeta)
    factor = floquet._STEPS_PHASE_JOINT

    def count(part, omega, alpha, c):
        om, dr = floquet.model_rates(part)
        return int(floquet.step_count(np.array([omega]), alpha, om, 1.0, dr,
                                      phase_joint=c)[0])

    def rho(part, omega, alpha, steps):
        phi = floquet._canonical_monodromies(part, np.array([omega]), alpha, steps)
        return float(np.max(np.abs(np.linalg.eigvals(phi[0]))))

    worst = {a: [0.0, 0.0, 0.0] for a in args.alphas}  # old error, new error, needed c
    lo, hi, num = args.omegas
    for omega in np.geomspace(lo, hi, int(num)):
        part = full if args.nodal else reduction.reduce(full, reduction.auto_modes(full, omega))
        om, dr = floquet.model_rates(part)
        for alpha in args.alphas:
            try:
                old, new = count(part, omega, alpha, 0.0), count(part, omega, alpha, factor)
            except floquet.SolverRangeError:
                continue
            ref = rho(part, omega, alpha, 4 * old)
            e_old = abs(rho(part, omega, alpha, old) - ref)
            e_new = abs(rho(part, omega, alpha, new) - ref)
            need = (e_old / TARGET) ** (1 / 6) * old  # steps for TARGET if error ∝ S⁻⁶
            phase = floquet._STEPS_PER_RADIAN * np.pi * om / omega
            rest = old - phase  # the other terms, to the ladder's rounding (conservative)
            c = max(0.0, ((need - rest) / phase - 1.0) / np.sin(alpha) ** 2)
            w = worst[alpha]
            worst[alpha] = [max(w[0], e_old), max(w[1], e_new), max(w[2], c)]
            print(f"Ω = {omega:.4f} α = {alpha:.2f} ({2 * part.n_free} states): steps {old} → "
                  f"{new}, error {e_old:.1e} → {e_new:.1e}", flush=True)
    print(f"model {full}{' (nodal)' if args.nodal else ' (auto reduced)'}; rule factor "
          f"1 + {factor} sin²α")
    for alpha, (e_old, e_new, c) in worst.items():
        print(f"  α = {alpha:.2f}: worst error {e_old:.1e} without the factor, {e_new:.1e} with it;"
              f" needed c ≤ {c:.2f}")


if __name__ == "__main__":
    main()
