"""Check the accuracy claim under heavy damping against DOP853 (docs/theory.md §14).

    python benchmarks/heavy_damping.py [--quick]

For a grid of heavily damped points at the edges of the accepted ranges (ζ up to 1, ν up to
100, α up to 1.4 rad, p = q = 1 and 2), computes max|ρ| with the default fast method (magnus6,
resolution 1) and with ``method = "dop853"`` (scipy's DOP853 at rtol 1e-12 on the state form of
docs/theory.md §5, a different formulation from the canonical Magnus engine), and prints every error
and the worst. The claim is max|ρ| within about 1e-8. Points the step limit refuses are listed
as refused. Takes a few minutes (--quick: p = q = 1 only).
"""

import argparse
import itertools
import time

from ujstab import floquet
from ujstab.model import Model


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    elements = [(1, 1)] if args.quick else [(1, 1), (2, 2)]
    worst, count, refused = (0.0, None), 0, 0
    start = time.perf_counter()
    for p, (zeta, nu), omega, alpha in itertools.product(
            elements, [(0.3, 0.0), (1.0, 0.0), (1.0, 100.0), (0.05, 100.0)],
            [0.3, 1.0, 3.244, 8.0], [0.3, 0.8, 1.2, 1.4]):
        model = Model(elements=p, zeta=zeta, nu1=nu, nu2=nu)
        try:
            fast = floquet.analyze_point(model, omega, alpha)
        except floquet.SolverRangeError:
            refused += 1
            print(f"p,q={p} ζ={zeta} ν={nu} Ω={omega} α={alpha}: refused (step limit)")
            continue
        ref = floquet.analyze_point(model, omega, alpha, method="dop853")
        error = abs(fast.rho_max - ref.rho_max)
        count += 1
        if error > worst[0]:
            worst = (error, (p, zeta, nu, omega, alpha))
        print(f"p,q={p} ζ={zeta} ν={nu} Ω={omega} α={alpha}: max|ρ| {ref.rho_max:.10f} "
              f"(dop853), error {error:.1e}, {fast.steps} steps", flush=True)
    print(f"{count} points ({refused} refused) in {time.perf_counter() - start:.0f} s; "
          f"largest error {worst[0]:.1e} at p,q, ζ, ν, Ω, α = {worst[1]}")


if __name__ == "__main__":
    main()
