"""The path that draws every chart, against the independent reference.

Rows are computed live exactly as a sweep computes them (``ujstab.sweep.compute_row``, 64 Ω
per row, so the points share step meshes and floquet.py runs its batched polynomial branch),
and compared at 90 points with max|ρ| and tr Φ of ``tests/reference.py`` integrated by
DOP853 at rtol = atol = 1e-12, precomputed in tests/data/reference_rows.csv.
Regenerate that file with `make reference` (tests/make_reference.py, the reference alone);
update MEASURED below with `.venv/bin/python tests/test_batched.py` after a deliberate change
of the engine's accuracy.

Two levels of tolerance:
* the documented accuracy, |Δ max|ρ|| ≤ 1e-8 at every point (floquet.py's docstring);
* the measured accuracy: per row, the worst |Δ max|ρ|| and |Δ tr Φ| / max(1, |tr Φ|) may not
  exceed MARGIN times what was measured (plus the reference's own noise, FLOOR_*), so a
  change that makes the charts measurably less accurate fails here even while it stays
  within 1e-8 — halving the steps, a step rule with fewer steps per radian, the step ladder
  rounded down (each 2–60× worse on some rows), or any slip in the batched formulas.
The reference's own error, from rtol 1e-13 runs: ≤ 3e-14 on max|ρ|, ≤ 3e-11 on tr Φ.
"""

import csv
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

import reference as ref
from ujstab import floquet
from ujstab.config import ModelSpec, SolverSpec
from ujstab.sweep import compute_row

ROWS_CSV = Path(__file__).parent / "data" / "reference_rows.csv"
CLAIM = 1e-8  # documented max|ρ| accuracy of magnus6 at resolution 1
MARGIN = 1.5
FLOOR_RHO = 1e-12  # reference noise on max|ρ| (≤ 3e-14) with room
FLOOR_TRACE = 5e-11  # reference noise on tr Φ (≤ 3e-11) with room

# Worst errors per row (row: (|Δ max|ρ||, |Δ tr Φ| / max(1, |tr Φ|))), measured at commit
# b60a17f with `.venv/bin/python tests/test_batched.py`.
MEASURED = {
    0: (1.96e-09, 2.17e-09), 1: (7.33e-09, 2.97e-09), 2: (1.16e-10, 2.10e-10),
    3: (9.21e-10, 1.06e-09), 4: (4.78e-12, 1.10e-11), 5: (5.48e-10, 7.19e-11),
    6: (4.32e-11, 2.78e-10), 7: (1.70e-10, 3.97e-10), 8: (2.58e-10, 1.15e-10),
    9: (1.30e-11, 7.46e-11),
}


def load_rows():
    rows = defaultdict(list)
    with open(ROWS_CSV) as fh:
        for r in csv.DictReader(fh):
            rows[int(r["row"])].append(r)
    return dict(rows)


def spec_of(r):
    return ModelSpec(elements=(int(r["p"]), int(r["q"])), gamma2=float(r["gamma2"]),
                     mu2=float(r["mu2"]), lam=float(r["lam"]), zeta=float(r["zeta"]),
                     nu1=float(r["nu1"]), nu2=float(r["nu2"]), theta2=float(r["theta2"]))


def compare_row(points):
    """Errors of the live row at the reference points: (Δρ, Δtr rel, group sizes, ref, mine)."""
    first = points[0]
    omegas = np.linspace(float(first["omega_start"]), float(first["omega_stop"]),
                         int(first["omega_num"]))
    rho, _, steps = compute_row(spec_of(first), SolverSpec(), omegas, float(first["alpha"]),
                                None)
    idx = np.array([int(r["index"]) for r in points])
    np.testing.assert_allclose(omegas[idx], [float(r["omega"]) for r in points], rtol=0,
                               atol=1e-14)
    counts = {s: c for s, c in zip(*np.unique(steps, return_counts=True))}
    rho_ref = np.array([float(r["rho_max"]) for r in points])
    trace_ref = np.array([float(r["trace"]) for r in points])
    mine = np.abs(rho[idx, 0])
    trace = np.sum(rho[idx], axis=1).real  # tr Φ = Σ ρ
    d_rho = np.abs(mine - rho_ref)
    d_trace = np.abs(trace - trace_ref) / np.maximum(1.0, np.abs(trace_ref))
    return d_rho, d_trace, np.array([counts[s] for s in steps[idx]]), rho_ref, mine


ROWS = load_rows()


@pytest.fixture(scope="module")
def errors():
    return {row: compare_row(points) for row, points in ROWS.items()}


def test_reference_rows_cover_what_the_charts_need():
    points = [r for pts in ROWS.values() for r in pts]
    assert len(points) >= 60
    specs = {row: spec_of(pts[0]) for row, pts in ROWS.items()}
    assert set(specs) == set(MEASURED)
    assert max(s.elements[0] for s in specs.values()) == 3
    assert max(s.elements[1] for s in specs.values()) == 3
    damped = [s for s in specs.values() if s.zeta > 0]
    assert damped and any(s.zeta == 0 for s in specs.values())
    assert any(s.nu1 != s.nu2 and s.theta2 != 1 and s.lam > 0 for s in damped)
    assert all(len(pts) >= 7 and int(pts[0]["omega_num"]) >= 8 for pts in ROWS.values())


def test_compared_points_run_the_batched_branch(errors):
    # The damped step rule (docs/theory.md §14.1) gives the lowest Ω of a damped row meshes of
    # their own, so there a few compared points run the per-point branch; most must not.
    for row, (_, _, group, _, _) in errors.items():
        batched = group >= floquet._POLYNOMIAL_MIN_POINTS
        assert batched.sum() >= len(group) - 2 and batched.sum() >= 5, (row, group)


def test_rho_max_within_the_documented_accuracy(errors):
    worst = max(e[0].max() for e in errors.values())
    assert worst <= CLAIM, f"worst |Δ max|ρ|| = {worst:.2e}"


@pytest.mark.parametrize("row", sorted(ROWS))
def test_row_within_its_measured_accuracy(errors, row):
    d_rho, d_trace, _, _, _ = errors[row]
    rho_bound = MARGIN * MEASURED[row][0] + FLOOR_RHO
    trace_bound = MARGIN * MEASURED[row][1] + FLOOR_TRACE
    assert d_rho.max() <= rho_bound, f"row {row}: |Δ max|ρ|| {d_rho.max():.2e} > {rho_bound:.2e}"
    assert d_trace.max() <= trace_bound, \
        f"row {row}: |Δ tr Φ| {d_trace.max():.2e} > {trace_bound:.2e}"


def test_verdicts_match_the_reference(errors):
    for _, _, _, rho_ref, mine in errors.values():
        clear = np.abs(rho_ref - 1 - floquet.DEFAULT_TOLERANCE) > CLAIM
        np.testing.assert_array_equal((mine <= 1 + floquet.DEFAULT_TOLERANCE)[clear],
                                      (rho_ref <= 1 + floquet.DEFAULT_TOLERANCE)[clear])
    unstable = sum(int(np.sum(e[3] > 1 + 1e-3)) for e in errors.values())
    assert unstable >= 30  # the comparison covers growth rates, not only |ρ| = 1


# --- reduced models (docs/theory.md §12), reference live -------------------------------------
# The reference integrates the Galerkin projection of docs/theory.md §5 onto the reduced model's
# basis (P0, t) with its own matrices (reference.mck with ``basis``), so this checks the
# reduced equations and their batched integration; the basis itself is ujstab's (its
# convergence to the full model is tested in test_reduction.py). Every 4th Ω of the row that
# falls on a mesh shared by ≥ 8 points is compared (≈ 0.1 s each).
REDUCED_ROWS = [  # (ModelSpec, α, Ω axis, measured worst (|Δ max|ρ||, |Δ tr Φ| rel))
    (ModelSpec(elements=(4, 4), lam=0.1, zeta=0.01, nu1=0.1, nu2=0.3, theta2=0.7,
               modes=(2, 3)), 0.8, (2.0, 5.0, 32), (1.19e-10, 1.40e-10)),
    (ModelSpec(elements=(3, 4), gamma2=1.2, mu2=0.8, lam=0.1, modes=(2, 2)), 1.1,
     (1.5, 4.5, 32), (1.18e-10, 8.36e-11)),
]


def compare_reduced(spec, alpha, axis):
    omegas = np.linspace(*axis)
    rho, _, steps = compute_row(spec, SolverSpec(), omegas, alpha, None)
    model = spec.model()
    counts = {s: c for s, c in zip(*np.unique(steps, return_counts=True))}
    idx = [i for i in range(0, len(omegas), 4)
           if counts[steps[i]] >= floquet._POLYNOMIAL_MIN_POINTS]
    d_rho, d_trace = [], []
    for i in idx:
        phi = ref.monodromy(model, omegas[i], alpha, basis=(model.shapes, model.joint))
        d_rho.append(abs(abs(ref.multipliers(phi)[0]) - abs(rho[i, 0])))
        trace = np.trace(phi)
        d_trace.append(abs(trace - rho[i].sum().real) / max(1.0, abs(trace)))
    return np.array(d_rho), np.array(d_trace), model


@pytest.mark.parametrize("spec, alpha, axis, measured", REDUCED_ROWS,
                         ids=["damped-4x4-modes23", "undamped-3x4-modes22"])
def test_reduced_model_rows_against_the_reference(spec, alpha, axis, measured):
    d_rho, d_trace, model = compare_reduced(spec, alpha, axis)
    assert model.n_free < 2 * sum(spec.elements), "not a reduced model"
    assert len(d_rho) >= 5
    assert d_rho.max() <= CLAIM
    assert d_rho.max() <= MARGIN * measured[0] + FLOOR_RHO, f"{d_rho.max():.2e}"
    assert d_trace.max() <= MARGIN * measured[1] + FLOOR_TRACE, f"{d_trace.max():.2e}"


if __name__ == "__main__":  # print the measured tables above
    measured = {row: compare_row(points) for row, points in ROWS.items()}
    for row, (d_rho, d_trace, _, _, _) in measured.items():
        print(f"    {row}: ({d_rho.max():.2e}, {d_trace.max():.2e}),")
    print(f"worst |Δ max|ρ|| = {max(e[0].max() for e in measured.values()):.2e}")
    for spec, alpha, axis, _ in REDUCED_ROWS:
        d_rho, d_trace, _ = compare_reduced(spec, alpha, axis)
        print(f"reduced {spec.elements} {spec.modes}: ({d_rho.max():.2e}, {d_trace.max():.2e})"
              f" at {len(d_rho)} points")
