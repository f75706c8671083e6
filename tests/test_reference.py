"""Cross-checks against the independent implementation in ``tests/reference.py``.

The reference builds docs/theory.md §3–5 from the text (its own assembly, closed-form η derivatives,
M, C, K, A one τ at a time) and integrates Z' = A Z with scipy's DOP853 at rtol = atol = 1e-12.
ujstab integrates a different (canonical) form with a Magnus-6 scheme, so agreement checks both
the matrices and the engine. Tolerances are stated at each assertion.
"""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import reference as ref
from ujstab import floquet
from ujstab.model import Model, first_order_matrix, output_angle, speed_ratio
from ujstab.resonance import natural_frequencies

SEED = Model()
SEED_DAMPED = Model(zeta=0.02, nu1=0.1, nu2=0.1, lam=0.1, theta2=1.0)
FINE = Model(elements=(2, 3))
FINE_DAMPED = Model(elements=(2, 3), gamma2=0.8, mu2=1.25, lam=0.1, zeta=0.02, nu1=0.1,
                    nu2=0.1, theta2=1.0)
# Every parameter away from its default, shaft 1 finer than shaft 2 (catches swapped roles).
ODD = Model(elements=(3, 2), gamma2=1.3, mu2=0.6, lam=0.2, zeta=0.05, nu1=0.3, nu2=0.05,
            theta2=0.5)

RHO_TOLERANCE = 1e-8  # |max|ρ| − reference|, the documented accuracy (floquet.py docstring)
MONODROMY_TOLERANCE = 1e-6  # max|Φ − Φ_ref| / max|Φ_ref| (secondary check; observed ≤ 3e-8)

# (model, Ω, α): spread over Ω ∈ [0.1, 8], α ∈ [0, 1.4], including the unstable tongues at
# (0.786, 0.3) [S11], (1.59, 0.6) [C12+1], (4.0, 1.2) and (1.0, 1.4), small Ω and large α.
# The small-Ω points are the slow ones for DOP853 (≈ 1 s each).
slow = pytest.mark.slow
CROSS_POINTS = [
    (SEED, 0.786, 0.3), (SEED, 1.59, 0.6), (SEED, 4.0, 1.2), (SEED, 1.0, 1.4),
    pytest.param(SEED, 0.1, 0.5, marks=slow), (SEED, 0.25, 1.3), (SEED, 2.45, 0.8),
    (SEED, 6.0, 0.9), (SEED, 8.0, 0.2), (SEED, 3.0, 0.0),
    (SEED_DAMPED, 0.786, 0.3), (SEED_DAMPED, 1.59, 0.6), (SEED_DAMPED, 4.0, 1.2),
    (SEED_DAMPED, 1.0, 1.4), (SEED_DAMPED, 0.15, 1.0), (SEED_DAMPED, 2.7, 0.7),
    (SEED_DAMPED, 5.5, 1.35), (SEED_DAMPED, 7.9, 0.4),
    pytest.param(FINE, 0.3, 1.2, marks=slow), (FINE, 1.0, 1.4), (FINE, 4.0, 1.2),
    (FINE, 2.2, 0.5), (FINE, 7.0, 0.9),
    pytest.param(FINE_DAMPED, 0.3, 0.8, marks=slow), (FINE_DAMPED, 1.59, 0.6),
    (FINE_DAMPED, 4.0, 1.2), (FINE_DAMPED, 6.5, 1.0),
    (ODD, 0.9, 0.7), (ODD, 3.3, 1.25),
]


def _id(model):
    p, q = model.elements
    return f"p{p}q{q}{'-damped' if model.damped else ''}"


def _ids(points):
    out = []
    for point in points:
        model, omega, alpha = point.values if hasattr(point, "values") else point
        out.append(f"{_id(model)}-{omega}-{alpha}")
    return out


# ---------------------------------------------------------------------------------------------
# The reference itself (so a disagreement below points at ujstab, not at the reference)


@pytest.mark.parametrize("alpha", [0.3, 0.9, 1.4])
def test_reference_speed_ratio_is_derivative_of_output_angle(alpha):
    theta = np.linspace(0.0, np.pi, 37)
    h = 1e-5
    eta, eta1, eta2 = ref.eta_derivatives(theta, alpha)
    # Central differences (error ~ h² × derivative scale): 1e-7 relative to max|·|.
    fd = (ref.output_angle(theta + h, alpha) - ref.output_angle(theta - h, alpha)) / (2 * h)
    np.testing.assert_allclose(fd, eta, rtol=0, atol=1e-7 * np.abs(eta).max())
    fd1 = (ref.eta_derivatives(theta + h, alpha)[0] - ref.eta_derivatives(theta - h, alpha)[0])
    np.testing.assert_allclose(fd1 / (2 * h), eta1, rtol=0, atol=1e-6 * np.abs(eta1).max())
    fd2 = (ref.eta_derivatives(theta + h, alpha)[1] - ref.eta_derivatives(theta - h, alpha)[1])
    np.testing.assert_allclose(fd2 / (2 * h), eta2, rtol=0, atol=1e-6 * np.abs(eta2).max())
    # The output yoke makes exactly half a turn per half turn of the input: F(π) − F(0) = π.
    assert ref.output_angle(np.pi, alpha) - ref.output_angle(0.0, alpha) == pytest.approx(
        np.pi, abs=1e-14)


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.2, 1.4])
def test_reference_speed_ratio_mean_is_one(alpha):
    # docs/theory.md §4: the mean of η over a period is exactly 1. quad, 1e-12 absolute.
    mean = scipy.integrate.quad(lambda t: ref.eta_derivatives(t, alpha)[0], 0.0, np.pi,
                                epsabs=1e-14, limit=200)[0] / np.pi
    assert mean == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("model", [SEED_DAMPED, FINE_DAMPED, ODD], ids=_id)
def test_reference_matrix_structure(model):
    par = ref.params_of(model)
    for tau in (0.0, 0.4, 1.3):
        m, c, k = ref.mck(par, 1.7, 0.9, tau)
        # M = Gᵀ Mf G is symmetric positive definite (θ_0 held): exact symmetry, eigenvalues > 0.
        np.testing.assert_array_equal(m, m.T)
        assert np.linalg.eigvalsh(m).min() > 0
    # At α = 0 (η ≡ 1): no gyroscopic or parametric terms, C and K symmetric to 1e-15.
    m, c, k = ref.mck(par, 1.7, 0.0, 0.3)
    np.testing.assert_allclose(c, c.T, rtol=0, atol=1e-15)
    np.testing.assert_allclose(k, k.T, rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------------------------
# Matrices


@pytest.mark.parametrize("alpha", [0.0, 0.3, 1.0, 1.4])
def test_speed_ratio_matches_closed_form(alpha):
    # ujstab's η, η', η'' and F against the reference's closed forms: 1e-12 relative to max.
    tau = np.linspace(-1.0, 4.0, 41)
    for mine, theirs in zip(speed_ratio(tau, alpha), ref.eta_derivatives(tau, alpha)):
        scale = max(1.0, np.abs(theirs).max())
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(output_angle(tau, alpha), ref.output_angle(tau, alpha),
                               rtol=0, atol=1e-13)


@pytest.mark.parametrize("model", [SEED, SEED_DAMPED, FINE, FINE_DAMPED, ODD], ids=_id)
@pytest.mark.parametrize("omega, alpha", [(0.2, 1.4), (0.786, 0.3), (2.5, 0.8), (8.0, 1.2)])
def test_first_order_matrix_matches_reference(model, omega, alpha):
    # A(τ) of docs/theory.md §5 from two implementations: equal to 1e-12 relative to max|A|.
    tau = np.array([0.0, 0.37, 1.1, np.pi / 2, 2.9])
    mine = first_order_matrix(model, omega, alpha, tau)
    par = ref.params_of(model)
    theirs = np.array([ref.state_matrix(par, omega, alpha, t) for t in tau])
    np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-12 * np.abs(theirs).max())


# ---------------------------------------------------------------------------------------------
# Monodromy and multipliers


@pytest.mark.parametrize("model, omega, alpha", CROSS_POINTS, ids=_ids(CROSS_POINTS))
def test_rho_max_matches_dop853_reference(model, omega, alpha):
    phi_ref = ref.monodromy(model, omega, alpha)
    result = floquet.analyze_point(model, omega, alpha)
    # The documented accuracy: max|ρ| within 1e-8 of the independent DOP853 integration.
    assert abs(result.rho_max - np.abs(ref.multipliers(phi_ref)[0])) < RHO_TOLERANCE
    # The whole monodromy (reported in z = [x; x']): 1e-6 relative to its largest entry. This
    # catches errors that leave max|ρ| alone, e.g. a wrong change of coordinates.
    scale = np.abs(phi_ref).max()
    assert np.abs(result.monodromy - phi_ref).max() < MONODROMY_TOLERANCE * scale


# The whole monodromy against the reference where the step rule is tight, relative to
# max|Φ_ref|, at most twice what was measured on this tree (the reference's own error, rtol
# 1e-13 against 1e-12, is ≤ 7e-12):
# * at the steepest joint angle the speed ratio η peaks sharply (η(π/2)/η(0) = 1/cos²α ≈ 34
#   at α = 1.4) and the step mesh uniform in s = τ + F(τ) (docs/theory.md §6.4) puts the
#   steps there: a mesh uniform in τ errs 29× (undamped) and 25× (damped) more at the same
#   step count;
# * for p = 2, q = 3 at Ω = 1, α = 0.5 the count is set by the fastest mode (ω_max π/Ω): a
#   step rule with 1.2 steps per radian instead of 1.6 (112 steps instead of 160) errs 8.3×
#   more.
STEEP_POINTS = [(SEED, 1.0, 1.4, 2.19e-10), (SEED_DAMPED, 1.0, 1.4, 8.37e-11),
                (FINE, 1.0, 0.5, 2.93e-10)]


@pytest.mark.parametrize("model, omega, alpha, measured", STEEP_POINTS,
                         ids=["steep", "steep-damped", "p2q3-fast-modes"])
def test_whole_monodromy_within_its_measured_accuracy(model, omega, alpha, measured):
    phi_ref = ref.monodromy(model, omega, alpha)
    found = floquet.analyze_point(model, omega, alpha).monodromy
    error = np.abs(found - phi_ref).max() / np.abs(phi_ref).max()
    assert error <= 2.0 * measured + 1e-11, f"{error:.2e}"


# A coarse chart: 9 Ω (geometric, 0.12–8) × 5 α for the seed model, alternating damped and
# undamped, and a smaller one for the refined model. max|ρ| only, same 1e-8.
CHART_POINTS = [
    (SEED_DAMPED if (i + j) % 2 else SEED, float(w), a)
    for i, w in enumerate(np.round(np.geomspace(0.12, 8.0, 9), 4))
    for j, a in enumerate((0.15, 0.5, 0.9, 1.25, 1.4))
] + [
    (FINE_DAMPED if (i + j) % 2 else FINE, float(w), a)
    for i, w in enumerate((0.6, 1.3, 2.9, 5.0, 8.0))
    for j, a in enumerate((0.4, 0.9, 1.3))
]


@slow
@pytest.mark.parametrize("model, omega, alpha", CHART_POINTS, ids=_ids(CHART_POINTS))
def test_rho_max_over_a_chart(model, omega, alpha):
    rho = floquet.analyze_point(model, omega, alpha).rho_max
    assert abs(rho - ref.rho_max(model, omega, alpha)) < RHO_TOLERANCE


def test_cross_points_cover_the_chart():
    # The table above must keep covering what the cross-check is meant to cover.
    points = [p.values if hasattr(p, "values") else p for p in CROSS_POINTS]
    omegas = np.array([w for _, w, _ in points])
    alphas = np.array([a for _, _, a in points])
    assert len(points) >= 20
    assert omegas.min() <= 0.3 and omegas.max() >= 7.9
    assert alphas.min() == 0.0 and alphas.max() >= 1.4 and np.sum(alphas >= 1.2) >= 5
    assert {(1, 1), (2, 3)} <= {m.elements for m, _, _ in points}
    assert any(m.damped for m, _, _ in points) and any(not m.damped for m, _, _ in points)


@pytest.mark.parametrize("omega, alpha", [(0.786, 0.3), (1.59, 0.6), (4.0, 1.2), (1.0, 1.4)])
def test_unstable_tongues_in_reference(omega, alpha):
    # The four tongue points are genuinely unstable in the reference (max|ρ| > 1.04), so the
    # cross-check above compares growth rates, not just unit moduli.
    assert ref.rho_max(SEED, omega, alpha) > 1.04


@pytest.mark.parametrize("model, omega, alpha", [(SEED, 2.45, 0.8), (SEED_DAMPED, 1.59, 0.6)],
                         ids=["seed", "seed-damped"])
def test_dop853_method_matches_reference(model, omega, alpha):
    # ujstab's own method="dop853" against the reference: all multipliers within 1e-9.
    result = floquet.analyze_point(model, omega, alpha, method="dop853")
    expected = ref.multipliers(ref.monodromy(model, omega, alpha))
    assert ref.match_sets(expected, result.multipliers) < 1e-9


@pytest.mark.parametrize("model, omega, alpha", [(SEED, 1.59, 0.6), (SEED_DAMPED, 4.0, 1.2),
                                                 (FINE_DAMPED, 1.0, 1.4)])
def test_quarter_turn_phase_in_reference(model, omega, alpha):
    # η(Θ + π/2) (input yoke turned a quarter turn): the reference's shifted monodromy has the
    # multipliers of ujstab's unshifted one. Sorted |ρ| within 1e-8.
    shifted = np.abs(ref.multipliers(ref.monodromy(model, omega, alpha, shift=np.pi / 2)))
    base = np.abs(floquet.analyze_point(model, omega, alpha).multipliers)
    np.testing.assert_allclose(shifted, base, rtol=0, atol=1e-8)


@pytest.mark.parametrize("model", [SEED, FINE_DAMPED, ODD], ids=_id)
@pytest.mark.parametrize("alpha", [0.4, 1.1])
def test_averaged_frequencies_match_reference(model, alpha):
    # docs/theory.md §7: for α > 0, the frequencies of ⟨Gᵀ Mf G⟩ and ⟨Gᵀ K̂ G⟩ over a period. The
    # reference averages its own matrices with the periodic trapezoid rule (spectrally
    # accurate for smooth periodic integrands) and checks ⟨η²⟩ = (1 + cos²α) / (2 cos α).
    par = ref.params_of(model)
    mf, _, khat = ref.full_matrices(par, 1.0)
    tau = np.linspace(0.0, np.pi, 512, endpoint=False)
    eta = ref.eta_derivatives(tau, alpha)[0]
    c = np.cos(alpha)
    assert np.mean(eta**2) == pytest.approx((1 + c * c) / (2 * c), rel=1e-13)
    g = [ref.selector(par, e) for e in eta]
    mass = np.mean([gi.T @ mf @ gi for gi in g], axis=0)
    stiffness = np.mean([gi.T @ khat @ gi for gi in g], axis=0)
    expected = np.sqrt(scipy.linalg.eigh(stiffness, mass, eigvals_only=True))
    np.testing.assert_allclose(natural_frequencies(model, alpha), expected, rtol=1e-11)
