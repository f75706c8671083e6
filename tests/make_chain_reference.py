"""Regenerate tests/data/chain_reference.json (multipliers of three-shaft chains) and
tests/data/chain_forced_reference.json (their periodic forced response, docs/theory.md §13.7),
computed by the independent derivation of tests/chain_reference.py alone (complex-step
linearization of the exact constrained equations, DOP853 at rtol = atol = 1e-12). Nothing from
ujstab is used.

    .venv/bin/python tests/make_chain_reference.py           # both files, about two minutes
    .venv/bin/python tests/make_chain_reference.py --forced  # the forced-response file only

The files hold the chains, the speeds and the results; tests/test_chain.py and
tests/test_chain_forced.py compare ujstab with them (and recompute parts live, so the files
stay honest).
"""

import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import chain_reference as ref

# Undamped: a Z arrangement (equal angles, ψ_2 = π/2) and unequal angles with a phase error.
Z = {"elements": [1, 1, 1], "gamma": [0.8, 1.1], "mu": [1.25, 0.9], "theta": [1.0, 1.0],
     "nu": [0.0, 0.0, 0.0], "lam": [0.05, 0.05], "alpha": [0.5, 0.5],
     "phase": [0.0, math.pi / 2], "zeta": 0.0}
B = {"elements": [1, 2, 1], "gamma": [0.6, 1.3], "mu": [1.6, 0.75], "theta": [1.0, 1.0],
     "nu": [0.0, 0.0, 0.0], "lam": [0.1, 0.02], "alpha": [0.6, 0.35],
     "phase": [0.0, math.pi / 2 + 0.5], "zeta": 0.0}
# Damped: every damping key away from its default, a general phase.
C = {"elements": [2, 1, 1], "gamma": [0.9, 0.7], "mu": [1.1, 1.4], "theta": [0.8, 1.2],
     "nu": [0.1, 0.05, 0.2], "lam": [0.05, 0.1], "alpha": [0.55, 0.45], "phase": [0.0, 1.2],
     "zeta": 0.02}
D = dict(B, zeta=0.015, nu=[0.05, 0.1, 0.0], theta=[1.1, 0.9])

# (name, chain, Ω): tongues (Z 1.05, 2.2; B 0.53, 1.63; C 0.552, 1.78) and stable points.
POINTS = [("Z", Z, 0.6), ("Z", Z, 1.05), ("Z", Z, 2.2), ("B", B, 0.53), ("B", B, 1.63),
          ("B", B, 4.0), ("C", C, 0.552), ("C", C, 0.9), ("C", C, 1.78), ("C", C, 3.0),
          ("D", D, 0.53), ("D", D, 2.2)]


# The forced response at 3 undamped and 3 damped points (in tongues and between them).
FORCED_POINTS = [("Z", Z, 0.6), ("Z", Z, 2.2), ("B", B, 1.63), ("C", C, 0.9), ("C", C, 1.78),
                 ("D", D, 2.2)]


# Undamped and reversible (phases multiples of π/2), where two different extremes of one
# signal are nearly equal over the half period (docs/theory.md §13.7): W crossed (ψ_2 = 0),
# E unequal angles in the Z phase.
W = dict(Z, phase=[0.0, 0.0])
E = {"elements": [2, 1, 2], "gamma": [0.9, 0.7], "mu": [1.1, 1.4], "theta": [0.8, 1.2],
     "nu": [0.0, 0.0, 0.0], "lam": [0.05, 0.1], "alpha": [0.55, 0.45],
     "phase": [0.0, math.pi / 2], "zeta": 0.0}
TWO_EXTREMES = [("W", W, 0.84055), ("E", E, 0.7701)]


def _forced_points(points):
    out = []
    for name, chain, omega in points:
        start = time.perf_counter()
        z0, peaks, back = ref.forced_response(chain, omega)
        shafts = len(chain["elements"])
        print(f"{name} Ω = {omega}: twists {peaks[:shafts]}, torques {peaks[shafts:]}, "
              f"periodic to {abs(back - z0).max():.1e} ({time.perf_counter() - start:.1f} s)")
        out.append({"name": name, "chain": chain, "omega": omega,
                    "initial_state": [float(v) for v in z0],
                    "twist": [float(v) for v in peaks[:shafts]],
                    "torque": [float(v) for v in peaks[shafts:]]})
    return out


def forced():
    path = Path(__file__).parent / "data" / "chain_forced_reference.json"
    path.write_text(json.dumps({"generated_by": "tests/make_chain_reference.py",
                                "points": _forced_points(FORCED_POINTS),
                                "two_extremes": _forced_points(TWO_EXTREMES)},
                               indent=1) + "\n")
    print(f"wrote {path}")


def main():
    if "--forced" in sys.argv[1:]:
        forced()
        return
    forced()
    out = []
    for name, chain, omega in POINTS:
        start = time.perf_counter()
        rho = ref.multipliers(chain, omega)
        print(f"{name} Ω = {omega}: max|ρ| = {abs(rho[0]):.12f} "
              f"({time.perf_counter() - start:.1f} s)")
        out.append({"name": name, "chain": chain, "omega": omega,
                    "multipliers": [[float(r.real), float(r.imag)] for r in rho]})
    path = Path(__file__).parent / "data" / "chain_reference.json"
    path.write_text(json.dumps({"generated_by": "tests/make_chain_reference.py",
                                "points": out}, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
