"""Chains of shafts and U-joints (docs/theory.md §13): kinematics, linearized equations,
Floquet multipliers through the shared engine, and their checks.

Oracles: the classic double-joint result (equal angles, ψ_2 = ψ_1 + π/2 → output = input), the
chain rule checked by finite differences, the two-shaft model of docs/theory.md §5 (a two-shaft
chain is that model; a chain with one straight joint is that model with two shafts merged),
time-shift invariance, Liouville's formula, and an independent derivation (tests/chain_reference.py:
complex-step linearization of the exact constrained equations, DOP853 at rtol 1e-12).
"""

import json
import math
from dataclasses import fields
from pathlib import Path

import chain_reference as ref
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from ujstab import chain as ch
from ujstab import chain_exact, floquet
from ujstab import model as mdl
from ujstab.errors import ConfigError

HALF_PI = math.pi / 2
REFERENCE = Path(__file__).parent / "data" / "chain_reference.json"


def matched_distance(a, b):
    """Largest distance between two multiplier sets paired to minimize it."""
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None])
    rows, cols = linear_sum_assignment(cost)
    return cost[rows, cols].max()


def chain_of(spec):
    """A :class:`ujstab.chain.Chain` from a tests/chain_reference.py dict (its own angles)."""
    return ch.Chain(tuple(spec["elements"]), tuple(spec["gamma"]), tuple(spec["mu"]),
                    tuple(spec["lam"]), spec["zeta"], tuple(spec["nu"]), tuple(spec["theta"]),
                    tuple(spec["alpha"]), tuple(spec["phase"]), axis="none")


# --- kinematics ------------------------------------------------------------------------------

@pytest.mark.parametrize("alpha, psi1", [(0.3, 0.0), (0.9, 0.0), (1.3, 0.7), (0.6, -2.0)])
def test_equal_angles_in_phase_give_output_equal_to_input(alpha, psi1):
    # The classic result: α_1 = α_2 and ψ_2 = ψ_1 + π/2 undo each other exactly.
    tau = np.linspace(-4 * np.pi, 4 * np.pi, 20001)
    motion = ch.nominal_motion(tau, [alpha, alpha], [psi1, psi1 + HALF_PI])
    assert np.max(np.abs(motion.outputs[-1] - tau)) <= 1e-14 * 4 * np.pi
    assert np.max(np.abs(motion.speed[-1] - 1.0)) <= 1e-14
    assert np.max(np.abs(motion.accel[-1])) <= 1e-13
    # … while the intermediate shaft still fluctuates as one joint makes it.
    eta, _, _ = mdl.speed_ratio(tau - psi1, alpha)
    assert np.max(np.abs(motion.speed[1] - eta)) <= 1e-15
    assert np.ptp(motion.speed[1]) > 0.5 * (1 / np.cos(alpha) - np.cos(alpha))


def test_crossed_joints_double_the_fluctuation():
    # ψ_2 = ψ_1 (the second joint in the plane of the first): the fluctuations add instead.
    tau = np.linspace(0.0, np.pi, 2001)
    alpha = 0.3
    one = ch.nominal_motion(tau, [alpha], [0.0]).speed[-1]
    two = ch.nominal_motion(tau, [alpha, alpha], [0.0, 0.0]).speed[-1]
    assert np.ptp(two) == pytest.approx(2 * np.ptp(one), rel=0.02)


def test_chain_rule_derivatives_match_finite_differences():
    alphas, phases = [0.7, 0.4, 1.1], [0.0, 2.0, -0.6]
    tau = np.linspace(0.1, 3.0, 7)
    h = 1e-5
    motion = ch.nominal_motion(tau, alphas, phases)
    plus, minus = (ch.nominal_motion(tau + s, alphas, phases) for s in (h, -h))
    speed_fd = (plus.outputs - minus.outputs) / (2 * h)
    assert np.max(np.abs(speed_fd - motion.speed[1:])) <= 1e-7
    for value, rate in (("eta", "eta1"), ("eta1", "eta2"), ("speed", "accel")):
        slope = (getattr(plus, value) - getattr(minus, value)) / (2 * h)
        expected = getattr(motion, rate)
        assert np.max(np.abs(slope - expected) / np.maximum(1.0, np.abs(expected))) <= 1e-7, rate
    # the T-term slope is ∂η/∂Θ: the τ-derivative over the input's speed
    assert np.allclose(motion.eta_theta * motion.speed[:-1], motion.eta1, rtol=0, atol=1e-14)


@pytest.mark.parametrize("phases", [[0.0, HALF_PI], [0.0, 0.37], [0.4, 2.9, 1.0]])
def test_coefficients_have_period_pi_for_any_phase(phases):
    chain = ch.Chain(elements=(1,) * (len(phases) + 1), gamma=(1.0,) * len(phases),
                     mu=(1.0,) * len(phases), lam=(0.1,) * len(phases),
                     nu=(0.0,) * (len(phases) + 1), theta=(1.0,) * len(phases),
                     alpha=(0.8,) * len(phases), phase=tuple(phases), axis="none")
    tau = np.linspace(0.0, np.pi, 13)
    a, b = chain.coefficients(tau, 0.0), chain.coefficients(tau + np.pi, 0.0)
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert np.max(np.abs(x - y)) <= 1e-12 * max(1.0, np.max(np.abs(x))), f.name
    outputs = ch.nominal_motion(np.array([0.3, 0.3 + np.pi]), chain.alpha, chain.phase).outputs
    assert np.allclose(outputs[:, 1] - outputs[:, 0], np.pi, rtol=0, atol=1e-13)


def test_reversibility_follows_the_phases():
    assert ch.Chain(phase=(0.0, HALF_PI)).reversible(0.5)
    assert ch.Chain(phase=(0.0, np.pi)).reversible(0.5)
    assert not ch.Chain(phase=(0.0, 1.0)).reversible(0.5)
    assert ch.Chain(phase=(0.0, 1.0)).reversible(0.0)  # straight joints: no phase matters
    assert not ch.Chain(zeta=0.01).reversible(0.5)


def test_axis_sets_the_swept_joint_angles():
    chain = ch.Chain(alpha=(0.1, 0.2))
    assert list(chain.angles(0.5)) == [0.5, 0.5]
    assert list(chain.with_axis(2).angles(0.5)) == [0.1, 0.5]
    assert list(chain.with_axis("none").angles(0.5)) == [0.1, 0.2]


@pytest.mark.parametrize("changes, key", [
    ({"elements": (1,)}, "elements"), ({"gamma": (1.0,)}, "gamma"),
    ({"mu": (1.0, -1.0)}, "shaft[3].mu"), ({"lam": (0.0, -0.1)}, "joint[2].lambda"),
    ({"alpha": (0.0, 1.6)}, "joint[2].alpha"), ({"phase": (0.0, math.nan)}, "joint[2].phase"),
    ({"axis": 3}, "axis"), ({"elements": (1, 0, 1)}, "shaft[2].elements"),
    ({"zeta": -1.0}, "zeta"),
])
def test_bad_chain_parameters_are_refused(changes, key):
    with pytest.raises(ConfigError) as info:
        ch.Chain(**changes)
    assert info.value.key == key


# --- the linearized chain and the two-shaft model --------------------------------------------

TWO_SHAFT = mdl.Model(elements=(2, 3), gamma2=0.8, mu2=1.25, lam=0.1, zeta=0.02, nu1=0.1,
                      nu2=0.1, theta2=0.7)


@pytest.mark.parametrize("model", [mdl.Model(), TWO_SHAFT], ids=["seed", "damped"])
def test_two_shaft_chain_is_the_two_shaft_model(model):
    chain = ch.Chain.from_model(model)
    tau = np.linspace(0.0, np.pi, 17)
    a, b = mdl.coefficients(model, tau, 0.7), chain.coefficients(tau, 0.7)
    for f in fields(a):
        assert np.max(np.abs(getattr(a, f.name) - getattr(b, f.name))) <= 1e-15, f.name
    for omega, alpha in ((0.786, 0.3), (2.45, 0.8)):
        one = floquet.analyze_point(model, omega, alpha)
        other = floquet.analyze_point(chain, omega, alpha)
        assert other.steps == one.steps
        assert matched_distance(one.multipliers, other.multipliers) <= 1e-13


@pytest.mark.parametrize("zeta", [0.0, 0.03])
def test_straight_second_joint_merges_shafts_2_and_3(zeta):
    # α_2 = 0, shafts 2 and 3 of one material with equal element length (0.6/2 = 0.9/3):
    # the two-shaft model whose shaft 2 is both (5 elements, l2/l1 = 1.5). Any ψ_2.
    chain = ch.Chain(elements=(2, 2, 3), gamma=(0.6, 0.9), mu=(1 / 0.6, 1 / 0.9),
                     lam=(0.1, 0.0), zeta=zeta, nu=(0.1, 0.0, 0.0), theta=(0.7, 0.7),
                     alpha=(0.0, 0.0), phase=(0.0, 1.1), axis=1)
    model = mdl.Model(elements=(2, 5), gamma2=1.5, mu2=1 / 1.5, lam=0.1, zeta=zeta, nu1=0.1,
                      theta2=0.7)
    worst = 0.0
    for omega, alpha in ((0.7, 0.5), (1.9, 0.5), (3.3, 1.0)):
        one = floquet.analyze_point(model, omega, alpha).multipliers
        other = floquet.analyze_point(chain, omega, alpha).multipliers
        worst = max(worst, matched_distance(one, other))
    assert worst <= 1e-9  # measured 6e-14


@pytest.mark.parametrize("zeta", [0.0, 0.03])
def test_straight_first_joint_merges_shafts_1_and_2(zeta):
    # α_1 = 0: shafts 1 (l1, 2 elements) and 2 (0.5 l1, 1 element) form one shaft A of length
    # L = 1.5 l1. In units of shaft A: γ = 0.8/L, μ = L/0.8, λ = λ_2/L, ζ_A = ζ/L, Ω_A = L Ω
    # (same τ, so the same multipliers). ψ_2 − ψ_1 = 0.6 is a mere time shift here.
    length = 1.5
    chain = ch.Chain(elements=(2, 1, 2), gamma=(0.5, 0.8), mu=(2.0, 1 / 0.8), lam=(0.0, 0.12),
                     zeta=zeta, nu=(0.0, 0.0, 0.0), theta=(1.0, 1.0), alpha=(0.0, 0.0),
                     phase=(0.4, 1.0), axis=2)
    model = mdl.Model(elements=(3, 2), gamma2=0.8 / length, mu2=length / 0.8,
                      lam=0.12 / length, zeta=zeta / length)
    worst = 0.0
    for omega, alpha in ((0.5, 0.6), (1.3, 0.6), (2.9, 1.1)):
        one = floquet.analyze_point(model, length * omega, alpha).multipliers
        other = floquet.analyze_point(chain, omega, alpha).multipliers
        worst = max(worst, matched_distance(one, other))
    assert worst <= 1e-9  # measured 6e-12 (different step meshes: the chain's is not reversible)


def test_common_phase_shift_is_a_time_shift():
    base = ch.Chain(elements=(1, 2, 1), gamma=(0.7, 1.2), mu=(1.4, 0.8), lam=(0.1, 0.1),
                    alpha=(0.6, 0.4), phase=(0.0, 2.0), axis="none")
    shifted = ch.Chain(elements=(1, 2, 1), gamma=(0.7, 1.2), mu=(1.4, 0.8), lam=(0.1, 0.1),
                       alpha=(0.6, 0.4), phase=(0.9, 2.9), axis="none")
    for omega in (0.6, 1.6, 3.1):
        a = floquet.analyze_point(base, omega, 0.0).multipliers
        b = floquet.analyze_point(shifted, omega, 0.0).multipliers
        assert matched_distance(a, b) <= 1e-9


def test_liouville_for_a_damped_chain():
    chain = ch.Chain(elements=(1, 1, 2), gamma=(0.9, 0.7), mu=(1.1, 1.4), lam=(0.05, 0.1),
                     zeta=0.03, nu=(0.1, 0.05, 0.2), theta=(0.8, 1.2), alpha=(0.7, 0.5),
                     phase=(0.0, 1.2), axis="none")
    omega = 1.4
    result = floquet.analyze_point(chain, omega, 0.0)
    tau = np.linspace(0.0, np.pi, 4097)[:-1]
    co = chain.coefficients(tau, 0.0)
    damping = co.damping_free + co.damping / omega
    trace = np.trace(np.linalg.solve(co.mass, damping), axis1=1, axis2=2)
    expected = np.exp(-np.mean(trace) * np.pi)  # periodic trapezoid rule, spectral accuracy
    assert np.linalg.det(result.monodromy) == pytest.approx(expected, rel=1e-9)


def test_undamped_chain_multipliers_come_in_symplectic_pairs():
    chain = ch.Chain(alpha=(0.0, 0.0), phase=(0.0, 1.3), lam=(0.1, 0.1))
    for omega, alpha in ((1.05, 0.5), (2.2, 0.9)):
        rho = floquet.analyze_point(chain, omega, alpha).multipliers
        assert matched_distance(rho, 1.0 / np.conj(rho)) <= 1e-10


# --- independent cross-check (tests/chain_reference.py, DOP853 rtol 1e-12) -------------------

STORED = json.loads(REFERENCE.read_text())["points"]


@pytest.mark.parametrize("point", STORED, ids=[f"{p['name']}-{p['omega']}" for p in STORED])
def test_three_shaft_chains_match_the_independent_derivation(point):
    expected = np.array([complex(*r) for r in point["multipliers"]])
    result = floquet.analyze_point(chain_of(point["chain"]), point["omega"], 0.0)
    assert abs(result.rho_max - abs(expected[0])) <= 1e-7  # measured ≤ 6e-11
    assert matched_distance(result.multipliers, expected) <= 1e-7  # measured ≤ 3e-9


def test_stored_reference_has_damped_undamped_and_unstable_points():
    damped = [p for p in STORED if p["chain"]["zeta"] > 0]
    undamped = [p for p in STORED if p["chain"]["zeta"] == 0]
    assert len(damped) >= 6 and len(undamped) >= 6
    assert all(len(p["chain"]["elements"]) == 3 for p in STORED)
    unstable = [p for p in STORED if math.hypot(*p["multipliers"][0]) > 1 + 1e-3]
    assert len(unstable) >= 6


@pytest.mark.parametrize("name, omega", [("Z", 2.2), ("C", 3.0)])
def test_reference_file_is_what_the_independent_code_computes(name, omega):
    point = next(p for p in STORED if p["name"] == name and p["omega"] == omega)
    rho = ref.multipliers(point["chain"], omega)
    stored = np.array([complex(*r) for r in point["multipliers"]])
    assert matched_distance(rho, stored) <= 1e-12


# --- Z arrangement: what phasing removes and what it leaves ---------------------------------

@pytest.mark.parametrize("omega", [0.786, 1.59, 2.395])
def test_z_arrangement_with_a_light_rigid_intermediate_shaft_has_no_excitation_left(omega):
    # Shaft 2 light and rigid (γ2 = 0.01, μ2 = 100: its own frequency ~100× the others): in
    # phase (ψ2 = π/2, equal angles) the joints compose to the identity, the coupling of
    # shaft 3 to shaft 1 is constant and nothing pulsates; the undamped multipliers stay on the
    # unit circle to round-off. Crossed (ψ2 = 0) the same chain is unstable at these speeds
    # (the tongues of the seed's model, shafts 1 and 3 alone, α = 0.5).
    def chain(psi):
        return ch.Chain(elements=(1, 1, 1), gamma=(0.01, 1.0), mu=(100.0, 1.0), lam=(0.0, 0.0),
                        alpha=(0.5, 0.5), phase=(0.0, psi), axis="none")

    in_phase = floquet.analyze_point(chain(HALF_PI), omega, 0.0)
    crossed = floquet.analyze_point(chain(0.0), omega, 0.0)
    assert in_phase.rho_max - 1.0 <= 1e-12  # measured ≤ 7e-16
    assert crossed.rho_max - 1.0 >= 0.05  # measured 0.097, 0.077, 0.086
    # and the in-phase multipliers are those of the seed's model at α = 0 (shafts 1 and 3
    # joined straight), up to the 1 % inertia and compliance of shaft 2 (measured 0.11-0.28;
    # 0.011-0.034 with γ2 = 1/μ2 = 0.001: first order in them)
    straight = floquet.analyze_point(mdl.Model(), omega, 0.0).multipliers
    cost = np.abs(straight[:, None] - in_phase.multipliers[None])
    rows, cols = linear_sum_assignment(cost)
    assert cost[rows, cols].max() <= 0.3


@pytest.mark.parametrize("omega, near", [(1.05, (1, 2)), (1.6, (1, 3))])
def test_z_arrangement_with_a_flexible_intermediate_shaft_keeps_combination_zones(omega, near):
    # What phasing leaves: the same in-phase Z arrangement with shaft 2 as flexible as the
    # others (γ2 = μ2 = 1). Shaft 2 still fluctuates and its deformation couples to the
    # modes, so sum-type zones (ω_i + ω_j)/2 ≈ Ω remain (measured max|ρ| 1.124 and 1.078),
    # where the light rigid shaft above leaves nothing.
    chain = ch.Chain(elements=(1, 1, 1), gamma=(1.0, 1.0), mu=(1.0, 1.0), lam=(0.0, 0.0),
                     alpha=(0.5, 0.5), phase=(0.0, HALF_PI), axis="none")
    from ujstab.resonance import natural_frequencies

    w = natural_frequencies(chain)
    assert abs(0.5 * (w[near[0] - 1] + w[near[1] - 1]) - omega) <= 0.05 * omega
    result = floquet.analyze_point(chain, omega, 0.0)
    assert result.rho_max >= 1.05 and result.zone == "combination"


# --- exact chain equations (docs/theory.md §13.5) --------------------------------------------

EXACT = ch.Chain(elements=(1, 1, 1), gamma=(0.8, 1.1), mu=(1.25, 0.9), lam=(0.05, 0.05),
                 phase=(0.0, 1.2))
EXACT_DAMPED = ch.Chain(elements=(1, 1, 1), gamma=(0.9, 0.7), mu=(1.1, 1.4), lam=(0.05, 0.1),
                        zeta=0.02, nu=(0.1, 0.05, 0.2), theta=(0.8, 1.2), phase=(0.0, 1.2))


@pytest.mark.parametrize("chain", [EXACT, EXACT_DAMPED], ids=["undamped", "damped"])
def test_exact_equations_linearize_to_the_chain_model_at_zero_angle(chain):
    # At α = 0 the kinematic motion solves the exact equations and their Jacobian there is the
    # state matrix of the linearized chain: two derivations, one from G and T-terms, one
    # from complex steps of the exact constrained equations.
    omega = 1.3
    equations = chain_exact.ChainEquations(chain, omega, 0.0)
    z = equations.kinematic_state()
    for tau in (0.0, 0.7, 2.1):
        if not any(chain.nu):  # mass-proportional damping needs a steady drag twist
            assert np.max(np.abs(equations.rhs(tau, z[None])[0])) <= 1e-14
        linear = mdl.first_order_matrix(chain, omega, 0.0, [tau])[0]
        assert np.max(np.abs(equations.jacobian(tau, z) - linear)) <= 1e-12


def test_kinematic_and_exact_orbit_analyses_agree_as_the_angles_vanish():
    omega = 1.3
    distances = []
    for alpha in (0.0, 0.1):
        orbit = chain_exact.periodic_orbit(EXACT, omega, alpha)
        assert orbit.success, orbit.message
        kinematic = floquet.analyze_point(EXACT, omega, alpha)
        distances.append(matched_distance(orbit.multipliers, kinematic.multipliers))
    assert distances[0] <= 1e-9  # measured 6e-12: at α = 0 the orbit is the kinematic motion
    assert 1e-6 <= distances[1] <= 1e-3  # measured 9e-5: the orbit's forced twist, O(α²)


def test_simulation_grows_at_the_rate_of_the_orbit_multiplier():
    # Z arrangement with a flexible intermediate shaft, α = 0.3, inside a combination zone:
    # a small perturbation along the dominant Floquet vector grows by max|ρ| per period.
    chain = ch.Chain(elements=(1, 1, 1), gamma=(0.8, 1.1), mu=(1.25, 0.9), lam=(0.05, 0.05))
    orbit = chain_exact.periodic_orbit(chain, 1.05, 0.3)
    assert orbit.success and orbit.rho_max > 1.03
    rho, vectors = np.linalg.eig(orbit.monodromy)
    vector = np.real(vectors[:, np.argmax(np.abs(rho))])
    sim = chain_exact.simulate(chain, 1.05, 0.3, periods=12, orbit=orbit,
                               initial=orbit.initial_state,
                               perturbation=1e-6 * vector / np.max(np.abs(vector)))
    assert sim.success
    assert sim.growth_per_period() == pytest.approx(orbit.rho_max, rel=1e-3)  # measured 3e-5
