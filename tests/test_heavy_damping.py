"""Heavy damping (docs/theory.md §14) against the independent reference.

Where damping is heavy, the damping term of the step rule sets most of the steps, and on
damping-dominated meshes the engine checks itself by step doubling (floquet.py). Both are
empirical fits, so both are checked here against ``tests/reference.py`` + DOP853 at rtol
1e-12, precomputed in tests/data/reference_heavy.csv by `make reference` (HEAVY_ROWS of
tests/make_reference.py): two rows of 32 Ω computed the way a sweep computes them (so the
batched branch runs; ζ = 0.3, and ζ = 0.05 with ν1 = 100 ≠ ν2, ϑ2 ≠ 1, λ > 0), and two
single points of a p = q = 2 model at ζ = 1, α = 1.2, where the self-check doubles the rule's
steps. Each is computed by both row paths, the charts' (``compute_response_row``, forced.py)
and the stability engine's (``compute_row``, floquet.py), which run the self-check each.

Tolerances as in test_batched.py: the documented 1e-8 at every point, and per row MARGIN
times the error measured (update MEASURED with `.venv/bin/python tests/test_heavy_damping.py`
after a deliberate change of the engine's accuracy). Measured on the planted bugs of
tools/mutants.toml: without the rule's damping term (the self-check still runs) the errors
grow 3–20× on rows 1–3, without the self-check 60–70× on the ζ = 1 points; both stay below
1e-8, which is why the measured bound is the sharp one. With c_max taken from the least
damped mode instead of the most, the ζ = 1 points are off by 1.4e-6, beyond the claim.
"""

import csv
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from test_batched import (
    CLAIM,
    FLOOR_RHO,
    FLOOR_TRACE,
    MARGIN,
    batched_from_eight,
    compare_row,
    spec_of,
)

from ujstab import floquet
from ujstab.sweep import compute_response_row, compute_row

HEAVY_CSV = Path(__file__).parent / "data" / "reference_heavy.csv"

# Worst (|Δ max|ρ||, |Δ tr Φ| / max(1, |tr Φ|)) per row, measured with
# `.venv/bin/python tests/test_heavy_damping.py`.
MEASURED = {0: (5.07e-12, 1.49e-11), 1: (8.13e-12, 1.23e-11), 2: (1.77e-11, 1.57e-12),
            3: (1.99e-11, 1.58e-12)}


def load_rows():
    rows = defaultdict(list)
    with open(HEAVY_CSV) as fh:
        for r in csv.DictReader(fh):
            rows[int(r["row"])].append(r)
    return dict(rows)


ROWS = load_rows()
# Both row paths settle their step counts by the same rule and self-check: the charts'
# (forced.py) and the stability engine's (floquet.py, also `ujstab point` for one Ω).
PATHS = {"chart": compute_response_row, "engine": compute_row}


@pytest.fixture(scope="module")
def errors():
    with batched_from_eight():  # the batched branch, as these rows were measured with it
        return {(path, row): compare_row(points, PATHS[path]) for row, points in ROWS.items()
                for path in PATHS}


def test_rows_are_heavily_damped_and_the_rows_run_batched(errors):
    assert set(ROWS) == set(MEASURED)
    for row, points in ROWS.items():
        model = spec_of(points[0]).model()
        omega_max, damping_rate = floquet.model_rates(model)
        assert damping_rate > omega_max, row  # damping is the fast rate, not stiffness
        group = errors["chart", row][2]
        if len(points) > 1:
            assert np.all(group >= floquet._POLYNOMIAL_MIN_POINTS), (row, group)


@pytest.mark.parametrize("row", sorted(ROWS))
@pytest.mark.parametrize("path", sorted(PATHS))
def test_heavily_damped_row_within_its_measured_accuracy(errors, path, row):
    d_rho, d_trace, _, _, _ = errors[path, row]
    assert d_rho.max() <= CLAIM
    rho_bound = MARGIN * MEASURED[row][0] + FLOOR_RHO
    trace_bound = MARGIN * MEASURED[row][1] + FLOOR_TRACE
    assert d_rho.max() <= rho_bound, f"row {row}: |Δ max|ρ|| {d_rho.max():.2e} > {rho_bound:.2e}"
    assert d_trace.max() <= trace_bound, \
        f"row {row}: |Δ tr Φ| {d_trace.max():.2e} > {trace_bound:.2e}"


if __name__ == "__main__":  # print the MEASURED table above
    for path, function in PATHS.items():
        for row, points in ROWS.items():
            d_rho, d_trace, _, _, _ = compare_row(points, function)
            print(f"    {row}: ({d_rho.max():.2e}, {d_trace.max():.2e}),  # {path}")


def test_resolution_below_one_stays_within_its_claim_and_is_not_doubled():
    """resolution r < 1 (docs/theory.md §14.2): the error stays within the claim 1e-8·r⁻⁶,
    and the self-check asks for agreement scaled the same way, so it does not double the
    meshes of a lightly damped reduced model back to resolution 1. Oracle: the same engine
    at resolution 1 (within 1e-8 of DOP853 by the claim)."""
    from ujstab import reduction
    from ujstab.model import Model

    model = reduction.reduced_model(Model((10, 10), zeta=0.005), "auto", (0.05, 6.0))
    omegas = np.array([0.23, 0.74, 2.0, 4.1, 6.0])
    r = 0.35
    for alpha in (0.6, 1.2):
        coarse, steps = compute_row_steps(model, omegas, alpha, r)
        fine, _ = compute_row_steps(model, omegas, alpha, 1.0)
        assert np.max(np.abs(coarse - fine)) <= 1e-8 * r**-6
        for (part, where) in reduction.speed_groups(model, omegas):
            omega_max, damping_rate = floquet.model_rates(part)
            rule = floquet.step_count(omegas[where], alpha, omega_max, r, damping_rate,
                                      2 * part.n_free, floquet.phase_joint(part))
            assert np.array_equal(steps[where], rule), (alpha, omegas[where])


def compute_row_steps(model, omegas, alpha, resolution):
    from ujstab.sweep import speed_multipliers

    rho, steps = speed_multipliers(model, omegas, alpha, resolution)
    return np.abs(rho[:, 0]), steps


def test_the_self_check_accepts_by_half_the_steps_where_they_agree(monkeypatch):
    """Where max|ρ| with S/2 steps agrees with S's within 63 × the agreement (Richardson's
    estimate of S's error for a sixth-order method), S stands after one half-step probe,
    without the 2S one; where it does not (ζ = 1, α = 1.2, Ω = 6), the doubling follows."""
    from ujstab.model import Model

    asked = []
    original = floquet._canonical_monodromies

    def recording(model, omegas, alpha, steps):
        asked.append(steps)
        return original(model, omegas, alpha, steps)

    for model, omega, alpha, doubled in ((Model((2, 2), zeta=0.3), 3.0, 0.8, False),
                                         (Model((2, 2), zeta=1.0), 6.0, 1.2, True)):
        omega_max, damping_rate = floquet.model_rates(model)
        assert floquet._damping_dominated(omega, alpha, omega_max, damping_rate)
        rule = int(floquet.step_count(np.array([omega]), alpha, omega_max, 1.0,
                                      damping_rate)[0])
        phi = original(model, np.array([omega]), alpha, rule)
        asked.clear()
        monkeypatch.setattr(floquet, "_canonical_monodromies", recording)
        steps, _ = floquet._self_checked(model, np.array([omega]), alpha, rule, phi, 8)
        monkeypatch.setattr(floquet, "_canonical_monodromies", original)
        assert asked[0] == 8 * (rule // 16)
        assert (steps == 2 * rule) == doubled and (len(asked) > 1) == doubled, asked
