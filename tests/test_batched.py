"""The path that draws every chart, against the independent reference.

Rows are computed live exactly as a sweep computes them (``ujstab.sweep.compute_response_row``,
the charts' path through forced.py, 64 Ω per row, so the points share step meshes and the
batched polynomial branch runs), and compared at 90 points with max|ρ| and tr Φ of
``tests/reference.py`` integrated by DOP853 at rtol = atol = 1e-12, precomputed in
tests/data/reference_rows.csv, and at 46 of them with the peaks of the periodic forced response
(twist1, twist2, torque1; docs/theory.md §11) of ``reference.forced_response``, precomputed in
tests/data/reference_forced.csv. The stability engine's own row path
(``ujstab.sweep.compute_row``, floquet.py, which chains and reduced models use) must give the
chart path's multipliers to round-off.
Regenerate the data with `make reference` (tests/make_reference.py, the reference alone);
update MEASURED below with `.venv/bin/python tests/test_batched.py` after a deliberate change
of the engine's accuracy.

Two levels of tolerance:
* the documented accuracy, |Δ max|ρ|| ≤ 1e-8 at every point (floquet.py's docstring), and the
  forced response's peaks within 2e-7 relative (docs/theory.md §11.3; worst measured 1.3e-7,
  twist1 of row 2 at Ω = 5.81, which falls to 2e-10 at resolution 2: the engine's error);
* the measured accuracy: per row, the worst |Δ max|ρ||, |Δ tr Φ| / max(1, |tr Φ|) and peak
  error may not exceed MARGIN times what was measured (plus the reference's own noise,
  FLOOR_*), so a change that makes the charts measurably less accurate fails here even while
  it stays within the claim — halving the steps, a step rule with fewer steps per radian, the
  step ladder rounded down (each 2–60× worse on some rows), or any slip in the batched formulas.
The reference's own error, from rtol 1e-13 runs: ≤ 3e-14 on max|ρ|, ≤ 3e-11 on tr Φ; its
periodic forced state returns to itself within 7e-11 of its size (the ``drift`` column).
"""
import csv
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

import reference as ref
from ujstab import floquet, forced
from ujstab.config import ModelSpec, SolverSpec
from ujstab.model import Model
from ujstab.sweep import compute_response_row, compute_row

ROWS_CSV = Path(__file__).parent / "data" / "reference_rows.csv"
FORCED_CSV = Path(__file__).parent / "data" / "reference_forced.csv"
CLAIM = 1e-8  # documented max|ρ| accuracy of magnus6 at resolution 1
MARGIN = 1.5
FLOOR_RHO = 1e-12  # reference noise on max|ρ| (≤ 3e-14) with room
FLOOR_TRACE = 5e-11  # reference noise on tr Φ (≤ 3e-11) with room
FORCED_CLAIM = 2e-7  # documented peak accuracy of the forced response, relative (theory §11.3)
FLOOR_FORCED = 5e-10  # reference noise on the peaks (periodic to ≤ 7e-11) with room

# Worst errors per row (row: (|Δ max|ρ||, |Δ tr Φ| / max(1, |tr Φ|))), measured on main after
# issue 11's damped step rule with `.venv/bin/python tests/test_batched.py`.
MEASURED = {
    0: (1.96e-09, 2.17e-09), 1: (7.33e-09, 2.97e-09), 2: (1.16e-10, 2.10e-10),
    3: (4.13e-10, 4.74e-10), 4: (3.10e-13, 2.06e-12), 5: (2.09e-10, 3.11e-11),
    6: (1.45e-11, 3.72e-11), 7: (1.70e-10, 3.97e-10), 8: (1.09e-10, 5.22e-11),
    9: (6.31e-13, 2.86e-12),
}


def load_rows(path=ROWS_CSV):
    rows = defaultdict(list)
    with open(path) as fh:
        for r in csv.DictReader(fh):
            rows[int(r["row"])].append(r)
    return dict(rows)


def spec_of(r):
    return ModelSpec(elements=(int(r["p"]), int(r["q"])), gamma2=float(r["gamma2"]),
                     mu2=float(r["mu2"]), lam=float(r["lam"]), zeta=float(r["zeta"]),
                     nu1=float(r["nu1"]), nu2=float(r["nu2"]), theta2=float(r["theta2"]))


def live_row(points, row_function=compute_response_row):
    """The row of ``points`` computed as a sweep does: (Ω axis, the row function's output)."""
    first = points[0]
    omegas = np.linspace(float(first["omega_start"]), float(first["omega_stop"]),
                         int(first["omega_num"]))
    return omegas, row_function(spec_of(first), SolverSpec(), omegas, float(first["alpha"]),
                                None)


def errors_at(points, omegas, rho, steps):
    """Errors of a live row at the reference points: (Δρ, Δtr rel, group sizes, ref, mine)."""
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


def compare_row(points, row_function=compute_response_row):
    """:func:`errors_at` of the row computed live by ``row_function``."""
    omegas, out = live_row(points, row_function)
    return errors_at(points, omegas, out[0], out[2])


ROWS = load_rows()


FORCED = load_rows(FORCED_CSV)
PEAKS = ("twist1", "twist2", "torque1")
# Worst peak error per row, max over the finite points and the three peaks of
# |ours − reference| / reference, measured with `.venv/bin/python tests/test_batched.py`.
FORCED_MEASURED = {0: 3.09e-08, 1: 7.28e-08, 2: 1.28e-07, 3: 2.84e-09, 4: 2.45e-09,
                   5: 2.16e-08, 6: 2.48e-09, 7: 1.56e-08, 8: 4.87e-09, 9: 3.19e-10}
# Rows whose stability-engine path (compute_row) is compared with the chart path: undamped
# 2×3 (reversible half period), undamped 3×3, and damped 2×2 with ν1 ≠ ν2, ϑ2 ≠ 1.
ENGINE_ROWS = (2, 7, 9)


@pytest.fixture(scope="module")
def charts():
    """Each reference row computed by the charts' path: {row: (Ω axis, compute_response_row)},
    with the batched (polynomial) branch from 8 points per mesh for damped rows too
    (:func:`batched_from_eight`)."""
    with batched_from_eight():
        return {row: live_row(points) for row, points in ROWS.items()}


@contextmanager
def batched_from_eight():
    """The generators' polynomial from 8 points per mesh for damped models as for undamped
    ones. By cost, damped meshes take it from 20 (floquet.polynomial_min_points); the reference
    rows have fewer points per mesh, and both branches must meet the claim."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(floquet, "_POLYNOMIAL_MIN_POINTS_DAMPED", floquet._POLYNOMIAL_MIN_POINTS)
        yield


@pytest.fixture(scope="module")
def errors(charts):
    return {row: errors_at(ROWS[row], omegas, out[0], out[2])
            for row, (omegas, out) in charts.items()}


def forced_errors(points, omegas, response):
    """(relative peak errors (k, 3) at the finite points, verdicts expected, verdicts found)."""
    idx = np.array([int(r["index"]) for r in points])
    np.testing.assert_allclose(omegas[idx], [float(r["omega"]) for r in points], rtol=0,
                               atol=1e-14)
    ref_peaks = np.array([[float(r[k]) for k in PEAKS] for r in points])
    ours = np.stack([response[k][idx] for k in PEAKS], axis=1)
    # The engine calls a response resonant (no number) beyond a twist of TWIST_BOUND; points
    # within 5 % of the bound are not judged.
    twist = ref_peaks[:, :2].max(axis=1)
    clear = np.abs(twist - forced.TWIST_BOUND) > 0.05 * forced.TWIST_BOUND
    expected = np.where(twist > forced.TWIST_BOUND, "resonant", "finite")[clear]
    found = response["response"][idx][clear]
    finite = (twist < forced.TWIST_BOUND) & clear & (response["response"][idx] == "finite")
    return np.abs(ours[finite] / ref_peaks[finite] - 1), expected, found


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


def test_the_engine_row_path_gives_the_chart_path_multipliers(charts):
    # compute_row (floquet.py's batched branch) and compute_response_row (forced.py's augmented
    # products) share step counts and meshes; the multipliers agree to round-off (as sets:
    # undamped, they lie on the unit circle, where round-off may reorder equal moduli).
    for row in ENGINE_ROWS:
        omegas, chart = charts[row]
        rho, _, steps = compute_row(spec_of(ROWS[row][0]), SolverSpec(), omegas,
                                    float(ROWS[row][0]["alpha"]), None)
        np.testing.assert_array_equal(steps, chart[2])
        worst = max(ref.match_sets(a, b) for a, b in zip(rho, chart[0]))
        assert worst <= 1e-12, f"row {row}: multipliers differ by {worst:.2e}"


def test_forced_rows_are_the_reference_rows():
    assert set(FORCED) == set(ROWS) == set(FORCED_MEASURED)
    for row, points in FORCED.items():
        same = ("model", "alpha", "omega_start", "omega_stop", "omega_num")
        assert all(r[k] == ROWS[row][0][k] for r in points for k in same), row
        assert max(float(r["drift"]) for r in points) <= 1e-10, row


@pytest.mark.parametrize("row", sorted(FORCED))
def test_forced_response_peaks_against_the_reference(charts, row):
    omegas, out = charts[row]
    d_peak, expected, found = forced_errors(FORCED[row], omegas, out[4])
    np.testing.assert_array_equal(found, expected, err_msg=f"row {row}: resonant or finite")
    assert len(d_peak) >= 1
    bound = MARGIN * FORCED_MEASURED[row] + FLOOR_FORCED
    assert d_peak.max() <= FORCED_CLAIM
    assert d_peak.max() <= bound, f"row {row}: peak error {d_peak.max():.2e} > {bound:.2e}"


def test_forced_comparison_covers_finite_and_resonant_points(charts):
    verdicts = np.concatenate([forced_errors(FORCED[row], omegas, out[4])[1]
                               for row, (omegas, out) in charts.items()])
    assert np.sum(verdicts == "finite") >= 30 and np.sum(verdicts == "resonant") >= 4


# --- reduced models (docs/theory.md §12), reference live -------------------------------------
# The reference integrates the Galerkin projection of docs/theory.md §5 onto the reduced model's
# basis (P0, t) with its own matrices (reference.mck with ``basis``), so this checks the
# reduced equations and their batched integration; the basis itself is ujstab's (its
# convergence to the full model is tested in test_reduction.py). Every 4th Ω of the row that
# falls on a mesh shared by ≥ 8 points is compared (≈ 0.1 s each).
REDUCED_ROWS = [  # (ModelSpec, α, Ω axis, measured worst (|Δ max|ρ||, |Δ tr Φ| rel))
    (ModelSpec(elements=(4, 4), lam=0.1, zeta=0.01, nu1=0.1, nu2=0.3, theta2=0.7,
               modes=(2, 3)), 0.8, (2.0, 5.0, 32), (1.39e-11, 7.83e-12)),
    (ModelSpec(elements=(3, 4), gamma2=1.2, mu2=0.8, lam=0.1, modes=(2, 2)), 1.1,
     (1.5, 4.5, 32), (4.97e-11, 3.01e-11)),
]


def compare_reduced(spec, alpha, axis):
    omegas = np.linspace(*axis)
    with batched_from_eight():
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


# Structural, so it comes after the oracle tests: `make mutants` (pytest -x) then reports what a
# change of the step rule or of the matrices does to the accuracy, not only to the step counts.
def test_compared_points_run_the_batched_branch(errors):
    # The damped step rule (docs/theory.md §14.1) gives the lowest Ω of a damped row meshes of
    # their own, so there a few compared points run the per-point branch; most must not.
    for row, (_, _, group, _, _) in errors.items():
        batched = group >= floquet._POLYNOMIAL_MIN_POINTS
        assert batched.sum() >= len(group) - 2 and batched.sum() >= 5, (row, group)


def test_the_two_branches_agree_and_cost_picks_between_them(monkeypatch):
    """A damped mesh of 24 points takes the generators' polynomial, one of 12 the commutators
    per point (floquet.polynomial_min_points: 59 against 3 commutators per step and point);
    an undamped mesh of 12 the polynomial (22 against 3). Either branch gives the other's
    multipliers to round-off."""
    damped, undamped = Model((2, 2), zeta=0.02), Model((2, 2))
    assert floquet.polynomial_min_points(damped) == 20
    assert floquet.polynomial_min_points(undamped) == 8
    taken = []
    original = floquet._magnus6

    def recording(a1, *rest):
        taken.append(isinstance(a1, floquet._MatrixPolynomial))
        return original(a1, *rest)

    monkeypatch.setattr(floquet, "_magnus6", recording)
    for model, size, polynomial in ((damped, 24, True), (damped, 12, False),
                                    (undamped, 12, True)):
        omegas = np.linspace(3.0, 3.02, size)  # one step count
        taken.clear()
        phi, steps = floquet.monodromies(model, omegas, 0.7)
        # the mesh's generators first (a heavy-damping self-check probe, one point, follows)
        assert len(np.unique(steps)) == 1 and taken[0] == polynomial, (size, taken)
        with pytest.MonkeyPatch.context() as patch:  # the other branch
            for name in ("_POLYNOMIAL_MIN_POINTS", "_POLYNOMIAL_MIN_POINTS_DAMPED"):
                patch.setattr(floquet, name, 1000 if polynomial else 1)
            other, _ = floquet.monodromies(model, omegas, 0.7)
        assert np.max(np.abs(other - phi)) <= 1e-11 * np.max(np.abs(phi))


if __name__ == "__main__":  # print the measured tables above
    with batched_from_eight():
        live = {row: live_row(points) for row, points in ROWS.items()}
    measured = {row: errors_at(ROWS[row], omegas, out[0], out[2])
                for row, (omegas, out) in live.items()}
    for row, (d_rho, d_trace, _, _, _) in measured.items():
        print(f"    {row}: ({d_rho.max():.2e}, {d_trace.max():.2e}),")
    print(f"worst |Δ max|ρ|| = {max(e[0].max() for e in measured.values()):.2e}")
    print("FORCED_MEASURED = {" + ", ".join(
        f"{row}: {forced_errors(FORCED[row], omegas, out[4])[0].max():.2e}"
        for row, (omegas, out) in live.items()) + "}")
    for spec, alpha, axis, _ in REDUCED_ROWS:
        d_rho, d_trace, _ = compare_reduced(spec, alpha, axis)
        print(f"reduced {spec.elements} {spec.modes}: ({d_rho.max():.2e}, {d_trace.max():.2e})"
              f" at {len(d_rho)} points")
