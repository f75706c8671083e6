"""Exact orbits (docs/theory.md §9–10) against the independent ``tests/reference_exact.py``, and the
small-angle law of the linearization (§5) against the exact analysis.

reference_exact.py shares nothing with ujstab (own element matrices from the shape functions,
own assembly and kinematics, absolute coordinates for shaft 2, a complex-step Jacobian,
full-period Newton shooting with DOP853 at rtol 1e-12). Its orbits are precomputed in
tests/data/reference_orbits.csv by `make reference`; two cheap points are also shot live.
"""

import csv
from pathlib import Path

import numpy as np
import pytest
import reference_exact as rx
from scipy.optimize import linear_sum_assignment

from ujstab import chain, chain_exact, exact, floquet
from ujstab.model import Model

ORBITS_CSV = Path(__file__).parent / "data" / "reference_orbits.csv"
SEED = Model()
SEED_DAMPED = Model(zeta=0.01)

# Measured against the reference (11 points): multipliers ≤ 1.1e-10 (matched), z0 ≤ 5.4e-11.
# The bounds are the exact step rule's design target (monodromy error ≤ 1e-9, exact.py).
MULTIPLIER_BOUND = 1e-9
STATE_BOUND = 1e-9


def matched_distance(a, b):
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None])
    rows, cols = linear_sum_assignment(cost)
    return cost[rows, cols].max()


def floats(text):
    return np.array([float(v) for v in text.split()])


def load_orbits():
    with open(ORBITS_CSV) as fh:
        return list(csv.DictReader(fh))


def model_of(r):
    return Model(elements=(int(r["p"]), int(r["q"])), gamma2=float(r["gamma2"]),
                 mu2=float(r["mu2"]), lam=float(r["lam"]), zeta=float(r["zeta"]),
                 nu1=float(r["nu1"]), nu2=float(r["nu2"]), theta2=float(r["theta2"]))


ORBITS = load_orbits()


# --- the reference itself ----------------------------------------------------------------

def test_reference_element_matrices_are_those_of_model_section_3():
    # Derived from the shape functions; docs/theory.md §3 prints them for an element of length 1/n.
    for n in (1, 3):
        mass, stiffness = rx.element_matrices(1.0 / n)
        printed_m = np.array([[4, 2, -1], [2, 16, 2], [-1, 2, 4]]) / 30 / n
        printed_k = np.array([[7, -8, 1], [-8, 16, -8], [1, -8, 7]]) / 3 * n
        np.testing.assert_allclose(mass, printed_m, rtol=0, atol=1e-15)
        np.testing.assert_allclose(stiffness, printed_k, rtol=0, atol=1e-13 * n)


@pytest.mark.parametrize("alpha", [0.2, 0.8, 1.3])
def test_reference_kinematics_are_consistent(alpha):
    theta = np.linspace(0.0, np.pi, 29)
    h = 1e-30  # complex step: derivatives exact to round-off
    angle, eta, eta1 = rx.joint(theta, alpha)
    np.testing.assert_allclose(rx.joint(theta + 1j * h, alpha)[0].imag / h, eta, rtol=1e-13)
    np.testing.assert_allclose(rx.joint(theta + 1j * h, alpha)[1].imag / h, eta1, rtol=0,
                               atol=1e-12 * np.abs(eta1).max())
    assert angle[-1] - angle[0] == pytest.approx(np.pi, abs=1e-14)
    # tan F = cos α tan Θ (away from Θ = π/2) and η = cos α / (1 − sin²α sin²Θ) (docs/theory.md §4)
    away = np.abs(theta - np.pi / 2) > 0.1
    np.testing.assert_allclose(np.tan(angle[away]), np.cos(alpha) * np.tan(theta[away]),
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(eta, np.cos(alpha) / (1 - np.sin(alpha) ** 2
                                                     * np.sin(theta) ** 2), rtol=1e-13)


@pytest.mark.parametrize("omega, alpha", [(2.55, 0.8), (2.0, 0.3)])
def test_reference_orbit_live(omega, alpha):
    # Shot live (≈ 1 s each) from the kinematic motion, no input from ujstab.
    ref = rx.periodic_orbit(SEED, omega, alpha)
    assert ref.residual <= 1e-11
    fast = exact.periodic_orbit(SEED, omega, alpha)
    assert fast.success
    assert matched_distance(fast.multipliers, ref.multipliers) <= MULTIPLIER_BOUND
    assert np.max(np.abs(fast.initial_state - ref.initial_state)) <= STATE_BOUND


# --- ujstab's exact orbits ------------------------------------------------------------------

def test_reference_orbits_cover_the_cases():
    assert len(ORBITS) >= 10
    models = [model_of(r) for r in ORBITS]
    assert any(m.damped and m.nu1 != m.nu2 and m.theta2 != 1 and m.lam > 0 for m in models)
    assert any(not m.damped for m in models)
    assert {m.elements for m in models} >= {(1, 1), (2, 1), (2, 2), (1, 3)}
    assert all(float(r["residual"]) <= 1e-11 for r in ORBITS)


@pytest.mark.parametrize("r", ORBITS, ids=[f"{r['model']}-{r['omega']}-{r['alpha']}"
                                            for r in ORBITS])
def test_orbit_matches_the_independent_reference(r):
    model, omega, alpha = model_of(r), float(r["omega"]), float(r["alpha"])
    fast = exact.periodic_orbit(model, omega, alpha)
    assert fast.success and fast.residual <= 1e-10
    expected = floats(r["rho_re"]) + 1j * floats(r["rho_im"])
    assert matched_distance(fast.multipliers, expected) <= MULTIPLIER_BOUND
    assert abs(fast.rho_max - abs(expected[0])) <= MULTIPLIER_BOUND
    assert np.max(np.abs(fast.initial_state - floats(r["z0"]))) <= STATE_BOUND


# --- the exact chain equations (docs/theory.md §13.5) on a two-shaft chain ----------------------

# A chain of two shafts and one joint is the model of §9: its exact orbit (chain_exact.py, its own
# constrained equations in absolute angles) must have the reference's multipliers. At α = 0.8,
# so every η-dependent term of the joint rows is exercised (test_chain.py checks α = 0 and
# α = 0.1 only). Measured 4.5e-15 on the multipliers (both integrate at rtol 1e-12); bounds as
# for ujstab's orbits.
CHAIN_ROW = "damped-2.55-0.8"


def test_two_shaft_chain_orbit_matches_the_independent_reference():
    r = next(r for r in ORBITS if f"{r['model']}-{r['omega']}-{r['alpha']}" == CHAIN_ROW)
    omega, alpha = float(r["omega"]), float(r["alpha"])
    orbit = chain_exact.periodic_orbit(chain.Chain.from_model(model_of(r)), omega, alpha)
    assert orbit.success, orbit.message
    expected = floats(r["rho_re"]) + 1j * floats(r["rho_im"])
    assert matched_distance(orbit.multipliers, expected) <= MULTIPLIER_BOUND
    assert abs(orbit.rho_max - abs(expected[0])) <= MULTIPLIER_BOUND
    # The same orbit: the reference's speeds of shaft 2 are absolute (≈ 1), chain_exact's are
    # measured from the input's (X′ − 1); angles are the same in both.
    state = floats(r["z0"])
    state[-2 * int(r["q"]):] -= 1.0
    assert np.max(np.abs(orbit.initial_state - state)) <= STATE_BOUND


# --- the small-angle law ----------------------------------------------------------------------

# The linearization of §5 drops the forced twist x* of the orbit (∝ sin²α, §10), which enters
# the variational equation through η(τ + θ*) and the torque along x*: terms of order
# η' · x* ∝ α² · α². The multipliers of the two analyses therefore differ by K α⁴ as α → 0
# (measured slopes 4.03–4.04 on α = 0.1, 0.2, 0.4; `python tests/test_exact_reference.py`
# prints them). Matched distance of the whole multiplier
# sets (phases included, so stable undamped points count too); K measured here. A flipped sign
# of T(τ) in §5 keeps the slope but makes K 3.8× (undamped Ω = 2) or 6× (damped Ω = 2).
ALPHA_LAW = [  # (model, Ω, K = distance / α⁴ at α = 0.4, measured)
    (SEED, 2.0, 0.0923),
    (SEED_DAMPED, 2.0, 0.0500),
    (SEED_DAMPED, 0.5, 0.9961),
]
LAW_ALPHAS = (0.1, 0.2, 0.4)


@pytest.mark.parametrize("model, omega, k_measured", ALPHA_LAW,
                         ids=[f"{'damped' if m.damped else 'undamped'}-{w}"
                              for m, w, _ in ALPHA_LAW])
def test_exact_and_linearized_multipliers_differ_like_alpha_to_the_fourth(model, omega,
                                                                          k_measured):
    alphas = np.array(LAW_ALPHAS)
    gaps = []
    for alpha in alphas:
        orbit = exact.periodic_orbit(model, omega, alpha)
        assert orbit.success
        linear = floquet.analyze_point(model, omega, alpha)
        gap = matched_distance(orbit.multipliers, linear.multipliers)
        assert abs(orbit.rho_max - linear.rho_max) <= gap + 1e-15  # max|ρ| moves no more
        gaps.append(gap)
    gaps = np.array(gaps)
    slope = np.polyfit(np.log(alphas), np.log(gaps), 1)[0]
    assert 3.8 <= slope <= 4.2, f"difference grows like α^{slope:.2f}, theory says α⁴"
    # The prefactor within 15% of the measured one (it is a property of the model at Ω).
    k = gaps[-1] / alphas[-1] ** 4
    assert k == pytest.approx(k_measured, rel=0.15), f"K = {k:.4f}"


if __name__ == "__main__":  # print K of ALPHA_LAW and the slopes
    for model, omega, _ in ALPHA_LAW:
        gaps = [matched_distance(exact.periodic_orbit(model, omega, a).multipliers,
                                 floquet.analyze_point(model, omega, a).multipliers)
                for a in LAW_ALPHAS]
        slope = np.polyfit(np.log(LAW_ALPHAS), np.log(gaps), 1)[0]
        print(f"ζ = {model.zeta}, Ω = {omega}: slope {slope:.3f}, K = "
              f"{gaps[-1] / LAW_ALPHAS[-1] ** 4:.4f}")


def _alpha_steps(omega, alphas):
    """The rows of a small orbit chart of the seed's model (Ω = omega ± 0.1, joint angles
    ``alphas`` [rad]) as its tasks leave them, and what the continuation along α of
    docs/theory.md §11.6 reaches from them: (rows, [(column, row, output)])."""
    import importlib

    from ujstab.config import parse_config, with_overrides

    sweep = importlib.import_module("ujstab.sweep")
    conf = with_overrides(parse_config({"name": "c", "sweep": {
        "omega": [omega - 0.1, omega + 0.1, 3], "alpha": alphas}}), about="orbit")
    plan = sweep.plan_sweep(conf)
    rows = sweep.whole_rows(plan, [sweep.compute_task(*plan.args(i))
                                   for i in range(len(plan.chunks))])
    (task,) = sweep.alpha_step_tasks(plan, rows, 1)
    return rows, sweep.compute_alpha_steps(*task)


@pytest.mark.parametrize("alpha, twist2", [(0.3, (0.95, 1.05)), (0.9, (0.5, 0.65))])
def test_the_continuation_along_alpha_reaches_orbits_that_the_rows_do_not(alpha, twist2):
    # Ω = 1.2 ≈ ω2/2: Newton from the linear response fails at α = 0.3 and 0.9, and so does
    # the whole step from the orbit at Ω = 1.1 (the rows' own routes). One step along α
    # from the orbit at the row below (α = 0.2, with the secant through α = 0.1; α = 0.8,
    # where α = 0.7 has none) converges: at α = 0.3 to an orbit whose shaft-2 twist is
    # 1.00 rad (the substeps along Ω of the earlier code, from Ω = 1.1, reached another
    # orbit there, of 1.49 rad: the two coexist), at 0.9 to one of 0.57 rad. The
    # independent shooting, started there, must find itself at an orbit (one integration)
    # with the same multipliers.
    rows, reached = _alpha_steps(1.2, [alpha - 0.2, alpha, 3])
    assert rows[2][4]["orbit"][1] == "failed"
    ((column, row, point),) = reached
    assert (column, row) == (1, 2) and point[4]["orbit"][0] == "converged"
    orbit = exact.periodic_orbit(SEED, 1.2, alpha, point[4]["state"][0], fallback=False)
    assert orbit.success and twist2[0] < orbit.peak_twist[1] < twist2[1]  # 1.0019, 0.5743
    ref = rx.periodic_orbit(SEED, 1.2, alpha, point[4]["state"][0], residual=1e-9)
    assert ref.iterations == 1
    assert matched_distance(ref.multipliers, point[0][0]) <= MULTIPLIER_BOUND


@pytest.mark.parametrize("omega", [1.5823, 1.582274247491639])
def test_symmetric_orbit_peaks_are_two_extremes_of_the_half_period(omega):
    # Undamped, the orbit is odd about π/2 (docs/theory.md §10.2) and its second half is the
    # first one mirrored, so each extreme of |twist1| recurs at π − τ. Searched over the whole
    # period, the second candidate was the first one's mirror image, and here, where two
    # different extremes of θ_2p are nearly equal, twist1 came out 6.9e-4 and 9.2e-4 low.
    # Against the peaks of 40001 dense samples of the orbit's start integrated over a period
    # by the independent equations of tests/reference_exact.py (DOP853, rtol 1e-12): measured
    # at most 3.1e-8 (torque1), within the claim of 1e-7 (docs/theory.md §11.3).
    from scipy.integrate import solve_ivp

    alpha = 0.58
    orbit = exact.periodic_orbit(SEED, omega, alpha)
    assert orbit.success
    eq = rx.Equations(SEED, omega, alpha)
    sol = solve_ivp(lambda t, z: eq(t, z[None])[0], (0.0, np.pi), orbit.initial_state,
                    method="DOP853", rtol=rx.RTOL, atol=rx.ATOL, dense_output=True)
    tau = np.linspace(0.0, np.pi, 40001)
    x = sol.sol(tau)[: eq.n]
    p = eq.par.p
    theta = x[2 * p - 1]  # θ_2p (θ_0 = 0 is held)
    output, _, _ = rx.joint(tau + theta, alpha)
    before = x[2 * p - 3] if p > 1 else 0.0
    torque = p * (before - 4.0 * x[2 * p - 2] + 3.0 * theta)
    expected = [np.max(np.abs(theta)), np.max(np.abs(x[eq.n - 1] - output)),
                np.max(np.abs(torque))]
    ours = [orbit.peak_twist[0], orbit.peak_twist[1], orbit.torque1]
    np.testing.assert_allclose(ours, expected, rtol=1e-7)


def test_one_whole_step_reaches_an_orbit_where_the_linear_start_fails():
    # Ω = 1.2, α = 0.8 on a chart with columns 0.1 apart: Newton from the linear response
    # fails (as did the adaptive substeps along Ω of the earlier code); one whole step from
    # the orbit at Ω = 1.1 (sweep._step_columns, docs/theory.md §11.6) converges. The
    # independent shooting, started there, must find itself at an orbit (one integration)
    # with the same multipliers.
    import importlib

    from ujstab import forced
    from ujstab.config import parse_config

    sweep = importlib.import_module("ujstab.sweep")
    solver = parse_config({"name": "c"}).solver
    system = exact.exact_system(SEED)
    omegas, alpha = np.array([1.1, 1.2]), 0.8
    linear = forced.forced_responses(SEED, omegas, alpha)
    starts = exact.kinematic_state(SEED, alpha) + linear.initial_state
    found = [exact.periodic_orbits(SEED, omegas, [alpha, alpha], starts, system=system,
                                   fallback=False)]
    assert [o.success for o in found[0]] == [True, False]
    sweep._step_columns(exact, SEED, system, solver, omegas, np.array([alpha]), found,
                        [range(1, 2)])
    orbit = found[0][1]
    assert orbit.success and orbit.omega == 1.2
    assert orbit.rho_max > 1.05  # measured 1.0615: unstable about the orbit
    ref = rx.periodic_orbit(SEED, 1.2, alpha, orbit.initial_state, residual=1e-9)
    assert ref.iterations == 1
    assert matched_distance(ref.multipliers, orbit.multipliers) <= MULTIPLIER_BOUND
