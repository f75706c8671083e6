"""Theory oracles (docs/theory.md §6–8, §10): results ujstab must reproduce with no reference run.

Every expected value comes from theory, from published numbers (docs/theory.md §8, §10) or from an
independent computation in ``tests/reference.py`` (which shares no code with ujstab); none is
copied from ujstab's own output. Each tolerance is stated next to the assertion that uses it.
"""

import numpy as np
import pytest
import scipy.linalg
import scipy.special

import reference as ref
from ujstab import floquet
from ujstab.errors import ParameterError
from ujstab.model import Model, first_order_matrix
from ujstab.resonance import natural_frequencies

# Seed model with all the damping terms and a yoke inertia switched on (docs/theory.md §2).
DAMPED = Model(zeta=0.02, nu1=0.1, nu2=0.1, lam=0.1, theta2=1.0)
# A refined, unequal-shaft model (equal material, length ratio r = 0.8: γ2 = r, μ2 = 1/r).
FINE = Model(elements=(2, 3), gamma2=0.8, mu2=1.25, lam=0.05)
FINE_DAMPED = Model(elements=(2, 3), gamma2=0.8, mu2=1.25, lam=0.05, zeta=0.02, nu1=0.1,
                    nu2=0.2, theta2=0.5)


# ---------------------------------------------------------------------------------------------
# §8 natural frequencies: Table I and mesh convergence

TABLE_I = [0.785599, 2.395108, 4.389281, 7.048023]  # docs/theory.md §8 (seed Table I, 6 decimals)


def test_table_one_frequencies():
    # Published values are rounded to 6 decimals: tolerance 1e-6 absolute.
    np.testing.assert_allclose(natural_frequencies(Model()), TABLE_I, rtol=0, atol=1e-6)


def test_table_one_by_independent_reference():
    # The same table from tests/reference.py (checks the reference itself): 1e-6 absolute.
    np.testing.assert_allclose(ref.natural_frequencies(Model()), TABLE_I, rtol=0, atol=1e-6)


@pytest.mark.parametrize("model", [Model(), FINE], ids=["seed", "p2q3"])
def test_frequencies_match_independent_eigensolve(model):
    # Two implementations of the same generalized eigenproblem: 1e-12 relative.
    np.testing.assert_allclose(natural_frequencies(model), ref.natural_frequencies(model),
                               rtol=1e-12, atol=0)


def test_mesh_convergence_to_fixed_free_bar():
    # γ2 = μ2 = 1, λ = 0: a fixed–free bar of length 2, ω_k = (2k − 1)π/4 (docs/theory.md §8).
    exact = (2 * np.arange(1, 5) - 1) * np.pi / 4
    meshes = (1, 2, 4, 8)
    freqs = np.array([natural_frequencies(Model(elements=(n, n)))[:4] for n in meshes])
    errors = freqs - exact
    # Conforming FE (Rayleigh–Ritz) frequencies are upper bounds: strictly above the exact ones.
    assert np.all(errors > 0), errors
    # Refining (nested meshes) can only lower them: strictly decreasing with p = q.
    assert np.all(np.diff(freqs, axis=0) < 0), freqs
    # Quadratic elements converge as h⁴: halving h divides the error by ≈ 16. Finest pair:
    # ratio between 12 and 17 for every one of the four modes.
    ratio = errors[-2] / errors[-1]
    assert np.all((ratio > 12) & (ratio < 17)), ratio
    # And the finest mesh is close: within 1e-3 absolute of the exact bar.
    assert np.all(errors[-1] < 1e-3), errors[-1]


# ---------------------------------------------------------------------------------------------
# §6 α = 0: constant coefficients


@pytest.mark.parametrize("model", [Model(), FINE], ids=["seed", "p2q3"])
@pytest.mark.parametrize("omega", [0.37, 1.3, 2.9, 6.1])
def test_alpha_zero_multipliers_undamped(model, omega):
    # ρ = exp(±iπ ω_k/Ω) with ω_k from the independent eigensolve: every expected multiplier
    # has a computed one within 1e-9 and vice versa.
    w = ref.natural_frequencies(model)
    expected = np.concatenate([np.exp(1j * np.pi * w / omega), np.exp(-1j * np.pi * w / omega)])
    computed = floquet.analyze_point(model, omega, 0.0).multipliers
    assert len(computed) == len(expected)
    assert ref.match_sets(expected, computed) < 1e-9


@pytest.mark.parametrize("model", [DAMPED, FINE_DAMPED], ids=["seed", "p2q3"])
@pytest.mark.parametrize("omega", [0.37, 1.3, 6.1])
def test_alpha_zero_multipliers_damped(model, omega):
    # Constant A: Φ = expm(π A), A built by tests/reference.py. Multipliers within 1e-9.
    a = ref.state_matrix(ref.params_of(model), omega, 0.0, 0.0)
    expected = np.linalg.eigvals(scipy.linalg.expm(np.pi * a))
    computed = floquet.analyze_point(model, omega, 0.0).multipliers
    assert ref.match_sets(expected, computed) < 1e-9


# ---------------------------------------------------------------------------------------------
# §6 Liouville, symplectic structure

LIOUVILLE_POINTS = [(DAMPED, 0.786, 0.3), (DAMPED, 0.25, 1.3), (DAMPED, 1.59, 0.6),
                    (DAMPED, 4.0, 1.2), (DAMPED, 7.5, 0.9), (FINE_DAMPED, 2.2, 1.4),
                    (FINE_DAMPED, 4.5, 1.3), (FINE_DAMPED, 6.0, 0.4)]
# (Not the fine model at small Ω: there det Φ ≈ 1e-115, far below what the determinant of a
# floating-point monodromy with O(1) entries can resolve.)


@pytest.mark.parametrize("model, omega, alpha", LIOUVILLE_POINTS)
def test_liouville_determinant(model, omega, alpha):
    # det Φ = exp(−∫₀^π tr(M⁻¹C) dτ), the integral by scipy quad on the reference's M, C.
    # Relative tolerance 1e-10.
    expected = np.exp(-ref.damping_trace_integral(model, omega, alpha))
    assert expected < 1.0  # damping removes volume: the check is not the trivial det = 1
    det = np.linalg.det(floquet.analyze_point(model, omega, alpha).monodromy)
    assert det == pytest.approx(expected, rel=1e-10, abs=0)


UNDAMPED_POINTS = [(Model(), 0.786, 0.3), (Model(), 1.59, 0.6), (Model(), 4.0, 1.2),
                   (Model(), 1.0, 1.4), (Model(), 0.1, 0.5), (Model(), 0.3, 1.3),
                   (Model(), 3.0, 0.2), (Model(), 5.2, 0.5), (Model(), 8.0, 0.5),
                   (Model(), 2.7, 0.8), (FINE, 0.4, 0.7), (FINE, 2.2, 0.5), (FINE, 7.0, 0.3)]


@pytest.mark.parametrize("model, omega, alpha", UNDAMPED_POINTS)
def test_reciprocal_pairs_undamped(model, omega, alpha):
    # ζ = 0 is Lagrangian: Φ is symplectic, multipliers come as ρ, 1/ρ̄. Each 1/ρ̄ has a
    # multiplier within 1e-9 · max(1, |ρ|⁻¹).
    rho = floquet.analyze_point(model, omega, alpha).multipliers
    mirror = 1.0 / np.conj(rho)
    dist = np.abs(mirror[:, None] - rho[None, :]).min(axis=1)
    assert np.all(dist < 1e-9 * np.maximum(1.0, np.abs(mirror))), dist
    # det Φ = 1 (Liouville with C's trace integrating to zero): 1e-10 relative.
    assert np.prod(rho).real == pytest.approx(1.0, abs=1e-10)


def test_stable_undamped_points_lie_on_unit_circle():
    # Stable undamped points have |ρ| = 1 exactly; the engine must keep it to 1e-9. The stable
    # points are chosen by the independent DOP853 reference (max|ρ| < 1 + 1e-7), and there must
    # be at least five of them so the check is not vacuous.
    stable = [(m, w, a) for m, w, a in UNDAMPED_POINTS if ref.rho_max(m, w, a) < 1 + 1e-7]
    assert len(stable) >= 5
    for model, omega, alpha in stable:
        result = floquet.analyze_point(model, omega, alpha)
        assert np.max(np.abs(np.abs(result.multipliers) - 1.0)) < 1e-9, (omega, alpha)
        assert result.stable and result.zone == ""


# ---------------------------------------------------------------------------------------------
# §8 Mathieu's equation through the generic engine

MATHIEU_STEPS = 400  # Magnus-6 steps over π; for a ≤ 10 the step error is far below 1e-12
MATHIEU_OFFSET = 1e-3


def _mathieu_rho_max(a, q, c=0.0):
    phi = floquet.monodromy(ref.mathieu_state(a, q, c), np.pi, MATHIEU_STEPS)
    return np.max(np.abs(np.linalg.eigvals(phi)))


def _transition_cases():
    # Ordering for q > 0: a0 < b1 < a1 < b2 < a2 < ...; unstable below a0 and in (b_m, a_m).
    cases = []
    for q in (1.0, 2.0):
        for m in range(4):
            cases.append((q, "a", m, -1, False))  # below a_m: unstable (a < a0, or in (b_m, a_m))
            cases.append((q, "a", m, +1, True))
            if m >= 1:
                cases.append((q, "b", m, -1, True))  # below b_m: stable (in (a_{m−1}, b_m))
                cases.append((q, "b", m, +1, False))
    return cases


@pytest.mark.parametrize("q", [1.0, 2.0])
def test_mathieu_curves_are_separated(q):
    # The ±1e-3 offsets below stay in one region only if consecutive curves
    # a0 < b1 < a1 < b2 < a2 < b3 < a3 < b4 are more than 2e-3 apart.
    curves = [scipy.special.mathieu_a(0, q)]
    for m in range(1, 4):
        curves += [scipy.special.mathieu_b(m, q), scipy.special.mathieu_a(m, q)]
    curves.append(scipy.special.mathieu_b(4, q))
    assert np.all(np.diff(curves) > 2 * MATHIEU_OFFSET), curves


@pytest.mark.parametrize("q, kind, order, side, stable", _transition_cases())
def test_mathieu_transition_curves(q, kind, order, side, stable):
    curve = (scipy.special.mathieu_a if kind == "a" else scipy.special.mathieu_b)(order, q)
    rho = _mathieu_rho_max(curve + side * MATHIEU_OFFSET, q)
    if stable:
        # Stable undamped: |ρ| = 1; the symplectic engine keeps it to 1e-9.
        assert abs(rho - 1.0) < 1e-9, rho
    else:
        # 1e-3 inside a tongue max|ρ| − 1 is ≳ 3e-3 (narrowest tongue here: m = 3, q = 1);
        # require > 1e-4, well above any integration error.
        assert rho > 1.0 + 1e-4, rho


@pytest.mark.parametrize("a, q, c", [(0.7, 1.0, 0.3), (3.0, 1.0, 0.2), (1.2, 2.0, 0.5),
                                     (6.5, 2.0, 0.1), (0.9, 0.5, 0.4)])
def test_damped_mathieu_maps_to_undamped(a, q, c):
    # y = e^(−cτ/2) w turns y'' + c y' + (a − 2q cos 2τ) y = 0
    # into w'' + (a − c²/4 − 2q cos 2τ) w = 0,
    # so Φ_y = e^(−cπ/2) S Φ_w S⁻¹ with S = [[1, 0], [−c/2, 1]] and ρ_y = e^(−cπ/2) ρ_w.
    phi_y = floquet.monodromy(ref.mathieu_state(a, q, c), np.pi, MATHIEU_STEPS)
    phi_w = floquet.monodromy(ref.mathieu_state(a - c**2 / 4, q), np.pi, MATHIEU_STEPS)
    s = np.array([[1.0, 0.0], [-c / 2, 1.0]])
    decay = np.exp(-c * np.pi / 2)
    # Matrices: 1e-10 absolute (their entries are O(1–10)).
    np.testing.assert_allclose(phi_y, decay * s @ phi_w @ np.linalg.inv(s), rtol=0, atol=1e-10)
    # Multipliers as sets: 1e-10.
    assert ref.match_sets(decay * np.linalg.eigvals(phi_w), np.linalg.eigvals(phi_y)) < 1e-10


# ---------------------------------------------------------------------------------------------
# Invariances


@pytest.mark.parametrize("model, omega, alpha", [(Model(), 0.786, 0.3), (Model(), 4.0, 1.2),
                                                 (DAMPED, 1.59, 0.6), (FINE_DAMPED, 1.0, 1.4)])
def test_joint_angle_sign(model, omega, alpha):
    # The joint kinematics depend on α only through cos α and sin²α: α → −α changes nothing,
    # so the equations (docs/theory.md §5) are identical and the library accepts only α ≥ 0
    # (ujstab/ranges.py), refusing −α with an error that names the argument.
    tau = np.linspace(0.0, np.pi, 37)
    plus = first_order_matrix(model, omega, alpha, tau)
    minus = first_order_matrix(model, omega, -alpha, tau)
    np.testing.assert_allclose(minus, plus, rtol=1e-13, atol=1e-13)
    with pytest.raises(ParameterError, match="'alpha'"):
        floquet.analyze_point(model, omega, -alpha)


QUARTER_TURN_STEPS = 2000  # uniform Magnus-6 steps; 1000 already agree to 1e-12 with 4000


@pytest.mark.parametrize("model, omega, alpha", [(Model(), 0.786, 0.3), (Model(), 1.59, 0.6),
                                                 (Model(), 4.0, 1.2), (Model(), 1.0, 1.4),
                                                 (DAMPED, 2.7, 0.8), (FINE_DAMPED, 3.0, 1.2)])
def test_quarter_turn_yoke_phase(model, omega, alpha):
    # Turning the input yoke by a quarter turn (tan F = tan Θ / cos α) makes the speed ratio
    # η(Θ + π/2): the same periodic system started a quarter turn later, whose monodromy
    # Φ(π/2 + π, π/2) is similar to Φ(π, 0). Sorted |ρ| equal to 1e-8.
    phi = floquet.monodromy(lambda t: first_order_matrix(model, omega, alpha, t + np.pi / 2),
                            np.pi, QUARTER_TURN_STEPS)
    shifted = np.sort(np.abs(np.linalg.eigvals(phi)))[::-1]
    base = np.abs(floquet.analyze_point(model, omega, alpha).multipliers)
    np.testing.assert_allclose(shifted, base, rtol=0, atol=1e-8)


# ---------------------------------------------------------------------------------------------
# §10 published §5 values


@pytest.mark.parametrize("alpha, omega, expected, digits", [
    (0.3, 0.786, 1.0450, 4), (0.6, 1.59, 1.0616, 4), (0.8, 2.45, 1.114, 3),
    (0.8, 2.55, 1.000, 3), (0.8, 2.70, 1.118, 3), (0.7, 2.70, 1.059, 3)])
def test_published_linearized_multipliers(alpha, omega, expected, digits):
    # docs/theory.md §10 lists max|ρ| of the §5 equations for the seed model with ζ = 0, rounded to
    # `digits` decimals: tolerance half a unit in the last place.
    rho = floquet.analyze_point(Model(), omega, alpha).rho_max
    assert rho == pytest.approx(expected, abs=0.5 * 10.0**-digits)


@pytest.mark.parametrize("omega, alpha, zone", [
    (0.786, 0.3, "subharmonic"),  # S11: Ω_S = ω1/1 = 0.7856
    (2.19, 0.5, "harmonic"),      # H31: Ω_H = ω3/2 = 2.1946
    (1.59, 0.6, "combination"),   # C12+1: Ω_CS = (ω1 + ω2)/2 = 1.5904
])
def test_zone_names_follow_resonance_lines(omega, alpha, zone):
    # docs/theory.md §6–7: inside a tongue grown from a subharmonic line the critical multiplier is
    # real < 0, from a harmonic line real > 0, from a sum line a complex pair.
    result = floquet.analyze_point(Model(), omega, alpha)
    assert not result.stable
    assert result.zone == zone
