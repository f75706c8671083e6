"""The exact nonlinear equations (MODEL.md §9), periodic orbits by shooting and simulation (§10).

Oracles, in order: the Jacobian against finite differences of the right-hand side (not of the
flow); at α = 0 the exact equations are the linearized ones (§5) and the orbit is the rigid
rotation; the linearized analysis where the forced twist is small; the measured values of
MODEL.md §10; time integration of the perturbed orbit. The independent exact oracle
(tests/reference_exact.py) and the α⁴ law of the small-angle difference are in
test_exact_reference.py. Tolerances are stated at each assertion.
"""

import json
import struct

import numpy as np
import pytest
import reference_exact as rx
from click.testing import CliRunner
from scipy.optimize import linear_sum_assignment

from ujstab import exact, floquet
from ujstab.cli_verify import simulate, verify
from ujstab.model import Model, first_order_matrix

SEED = Model()
SEED_DAMPED = Model(zeta=0.01)  # stiffness-proportional damping only, as configs/damped.toml
# Every parameter away from its default, mass-proportional damping included (steady drag).
ODD = Model(elements=(2, 1), gamma2=1.3, mu2=0.7, lam=0.1, zeta=0.02, nu1=1.0, nu2=0.3,
            theta2=0.5)
FINE = Model(elements=(2, 2), gamma2=1.5, mu2=0.7, lam=0.2)


def matched_distance(a, b):
    """Largest distance between two multiplier sets paired to minimize it."""
    cost = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None])
    rows, cols = linear_sum_assignment(cost)
    return cost[rows, cols].max()


# --- the equations -------------------------------------------------------------------------

@pytest.mark.parametrize("model", [SEED, ODD, FINE], ids=["seed", "odd", "fine"])
def test_jacobian_matches_central_differences_of_the_right_hand_side(model):
    system = exact.exact_system(model)
    rng = np.random.default_rng(1)
    size, d = 5, 2 * model.n_free
    state = 0.3 * rng.normal(size=(size, d))
    tau, omega = rng.uniform(0, np.pi, size), rng.uniform(0.3, 4.0, size)
    alpha = rng.uniform(0.0, 1.3, size)
    _, jac = exact.right_hand_side(system, tau, state, omega, alpha, jacobian=True)
    h = 1e-6
    numeric = np.empty_like(jac)
    for j in range(d):
        step = np.zeros(d)
        step[j] = h
        plus = exact.right_hand_side(system, tau, state + step, omega, alpha)
        minus = exact.right_hand_side(system, tau, state - step, omega, alpha)
        numeric[:, :, j] = (plus - minus) / (2 * h)
    # Central differences are good to about h² |g'''| + ε|g|/h ≈ 1e-9 relative here.
    assert np.max(np.abs(jac - numeric)) <= 1e-7 * max(1.0, np.max(np.abs(jac)))


@pytest.mark.parametrize("model", [SEED, ODD, FINE], ids=["seed", "odd", "fine"])
def test_closed_form_inverse_mass_matrix(model):
    system = exact.exact_system(model)
    eta = np.linspace(0.2, 5.0, 7)
    # Jᵀ Mf J = T0 + η (m e_kᵀ + e_k mᵀ) + η² m00 e_k e_kᵀ, assembled here by brute force
    # from the independent matrices of tests/reference_exact.py.
    mf = rx.system_matrices(rx.params_of(model), 1.0)[0]
    p, _ = model.elements
    n = model.n_free
    free = np.r_[1 : 2 * p + 1, 2 * p + 2 : n + 2]
    for value in eta:
        jmat = np.zeros((n + 2, n))
        jmat[free, np.arange(n)] = 1.0
        jmat[2 * p + 1, 2 * p - 1] = value
        mass = jmat.T @ mf @ jmat
        inverse = exact._inverse_mass(system, np.array([value]))[0]
        assert np.max(np.abs(inverse @ mass - np.eye(n))) <= 1e-12


@pytest.mark.parametrize("model", [SEED, SEED_DAMPED, FINE], ids=["seed", "damped", "fine"])
def test_jacobian_at_alpha_zero_is_the_linearized_state_matrix(model):
    # At α = 0, η ≡ 1: the variational equation of §9 is the constant A of §5, everywhere.
    system = exact.exact_system(model)
    d = 2 * model.n_free
    state = 0.1 * np.random.default_rng(2).normal(size=(3, d))
    tau = np.array([0.0, 0.7, 2.9])
    _, jac = exact.right_hand_side(system, tau, state, np.full(3, 1.3), np.zeros(3), True)
    linear = first_order_matrix(model, 1.3, 0.0, tau)
    assert np.max(np.abs(jac - linear)) <= 1e-13


# --- the orbit at α = 0 -----------------------------------------------------------------

@pytest.mark.parametrize("model", [SEED, SEED_DAMPED], ids=["undamped", "damped"])
@pytest.mark.parametrize("omega", [0.5, 1.3, 3.7])
def test_alpha_zero_orbit_is_rigid_rotation_and_multipliers_coincide(model, omega):
    orbit = exact.periodic_orbit(model, omega, 0.0)
    assert orbit.success and orbit.residual <= 1e-12
    # The rigid rotation: θ = 0, Φ = τ, so z0 = [0, 0, 0, 0, 0, 0, 1, 1].
    assert np.max(np.abs(orbit.initial_state - exact.kinematic_state(model, 0.0))) <= 1e-12
    assert max(orbit.peak_twist) <= 1e-15
    linear = floquet.analyze_point(model, omega, 0.0)
    # Both are e^(π A) here: the monodromies themselves coincide (δφ = δΦ for shaft 2).
    assert np.max(np.abs(orbit.monodromy - linear.monodromy)) <= 1e-9
    assert matched_distance(orbit.multipliers, linear.multipliers) <= 1e-9
    assert abs(orbit.rho_max - linear.rho_max) <= 1e-9


def test_mass_proportional_damping_gives_a_steady_twist_at_alpha_zero():
    # The drag of ν > 0 acts on absolute speed: the steady state carries a constant torque,
    # so the orbit is a constant twist (not the rigid rotation), with the same multipliers.
    orbit = exact.periodic_orbit(ODD, 1.1, 0.0)
    assert orbit.success and orbit.residual <= 1e-10
    assert orbit.peak_twist[0] > 1e-3
    speeds = orbit.initial_state[ODD.n_free :]
    assert np.max(np.abs(speeds - exact.kinematic_state(ODD, 0.0)[ODD.n_free :])) <= 1e-10
    linear = floquet.analyze_point(ODD, 1.1, 0.0)
    assert matched_distance(orbit.multipliers, linear.multipliers) <= 1e-9


# --- against an independent shooting: tests/test_exact_reference.py -------------------------
# (tests/reference_exact.py: its own matrices, kinematics and §9 equations, DOP853 shooting)


def test_converged_residual_holds_over_a_whole_period():
    # Undamped models shoot for the symmetric orbit over half a period; the reported residual
    # is that of the full-period map, checked here by integrating the whole period.
    orbit = exact.periodic_orbit(SEED, 2.55, 0.8)
    sim = exact.simulate(SEED, 2.55, 0.8, periods=1, perturbation=0.0,
                         initial=orbit.initial_state, orbit=orbit)
    shift = np.zeros(2 * SEED.n_free)
    shift[2:4] = np.pi  # s adds π to shaft 2's angles
    residual = sim.state[-1] - shift - sim.state[0]
    assert np.max(np.abs(residual)) <= 1e-10


# --- against the linearized analysis where the forced twist is small -----------------------

# Tongue centres: ω1 subharmonic (S11, Ω ≈ 0.786) and the sum type (C12+1, Ω ≈ 1.59), and
# stable points. Near a tongue's edges the two analyses differ by more (up to 5e-2 at α = 0.5,
# 5e-3 at α = 0.3): the exact tongue is shifted to lower Ω by the orbit's twist, and max|ρ|
# changes steeply across an edge. At ζ = 0.01 the ω1 tongue at α = 0.5 differs by 3.5e-3.
SMALL_ANGLE_POINTS = [
    (SEED, 0.786, 0.3), (SEED, 0.785, 0.4), (SEED, 0.78, 0.5), (SEED, 1.59, 0.3),
    (SEED, 1.59, 0.5), (SEED, 2.0, 0.5), (SEED, 0.5, 0.5),
    (SEED_DAMPED, 0.786, 0.3), (SEED_DAMPED, 0.785, 0.4), (SEED_DAMPED, 1.59, 0.5),
    (SEED_DAMPED, 0.5, 0.5), (SEED_DAMPED, 2.0, 0.5),
]


@pytest.mark.parametrize("model,omega,alpha", SMALL_ANGLE_POINTS)
def test_exact_orbit_agrees_with_linearization_at_small_angles(model, omega, alpha):
    orbit = exact.periodic_orbit(model, omega, alpha)
    linear = floquet.analyze_point(model, omega, alpha)
    assert orbit.success
    assert abs(orbit.rho_max - linear.rho_max) <= 2e-3
    assert orbit.stable == linear.stable and orbit.zone == linear.zone


# MODEL.md §10, seed model, ζ = 0: (α, Ω) → (exact max|ρ|, linearized max|ρ|), and the
# peak twist of shaft 1 on the orbit (≈ 0.20 rad at α = 0.8, 0.14 at 0.7).
SECTION_10 = [
    (0.3, 0.786, 1.0445, 1.0450, None), (0.6, 1.59, 1.0598, 1.0616, None),
    (0.8, 2.45, 1.157, 1.114, 0.22), (0.8, 2.55, 1.181, 1.000, 0.20),
    (0.8, 2.70, 1.000, 1.118, 0.18), (0.7, 2.70, 1.000, 1.059, 0.14),
]


@pytest.mark.parametrize("alpha,omega,rho_exact,rho_linear,twist", SECTION_10)
def test_model_section_10_values(alpha, omega, rho_exact, rho_linear, twist):
    orbit = exact.periodic_orbit(SEED, omega, alpha)
    linear = floquet.analyze_point(SEED, omega, alpha)
    digits = 5e-5 if rho_exact > 1.01 and alpha < 0.7 else 5e-4  # as printed in §10
    assert orbit.rho_max == pytest.approx(rho_exact, abs=digits)
    assert linear.rho_max == pytest.approx(rho_linear, abs=digits)
    if twist is not None:
        assert orbit.peak_twist[0] == pytest.approx(twist, abs=0.01)


def test_linearization_verdicts_are_wrong_at_large_angles():
    stable_only_linear = exact.periodic_orbit(SEED, 2.55, 0.8)
    assert stable_only_linear.stable is False
    assert floquet.analyze_point(SEED, 2.55, 0.8).stable
    unstable_only_linear = exact.periodic_orbit(SEED, 2.70, 0.8)
    assert unstable_only_linear.stable is True
    assert not floquet.analyze_point(SEED, 2.70, 0.8).stable


# --- honest failure, batches and continuation ------------------------------------------------

def test_no_orbit_inside_a_forced_resonance_gives_no_verdict():
    # Ω = 1.2 ≈ ω2/2: the forcing at 2Ω excites mode 2; no orbit near the kinematic motion.
    orbit = exact.periodic_orbit(SEED, 1.2, 0.3)
    assert not orbit.success and orbit.status == exact.DIVERGED
    assert orbit.stable is None and orbit.zone == ""
    assert np.isnan(orbit.rho_max) and np.all(np.isnan(orbit.multipliers))
    assert "no periodic orbit" in orbit.message


def test_iteration_limit_is_reported():
    orbit = exact.periodic_orbit(SEED, 2.55, 0.8, max_iterations=1)
    assert not orbit.success and orbit.status == exact.NOT_CONVERGED
    assert "did not converge in 1 Newton steps" in orbit.message and orbit.stable is None


def test_batch_with_failures_matches_single_points_and_continuation_helps():
    omegas = np.array([2.55, 1.2, 0.786])
    alphas = np.array([0.8, 0.3, 0.3])
    batch = exact.periodic_orbits(SEED, omegas, alphas)
    assert [r.success for r in batch] == [True, False, True]
    for omega, alpha, result in zip(omegas, alphas, batch):
        if result.success:
            alone = exact.periodic_orbit(SEED, omega, alpha)
            assert result.rho_max == pytest.approx(alone.rho_max, abs=1e-12)
    # The orbit at Ω = 2.55 is a better start at Ω = 2.56 than the kinematic motion.
    cold = exact.periodic_orbit(SEED, 2.56, 0.8)
    warm = exact.periodic_orbit(SEED, 2.56, 0.8, guess=batch[0].initial_state)
    assert warm.success and warm.iterations < cold.iterations
    assert warm.rho_max == pytest.approx(cold.rho_max, abs=1e-9)
    # NaN rows of a guess array mean "start from the kinematic motion".
    mixed = exact.periodic_orbits(SEED, [2.56, 2.56], [0.8, 0.8],
                                  guesses=[batch[0].initial_state, np.full(8, np.nan)])
    assert mixed[1].iterations == cold.iterations


def test_a_failing_guess_falls_back_to_the_kinematic_motion():
    bad = exact.kinematic_state(SEED, 0.3) + np.r_[0, 0, 0, 0, 3.0, -3.0, 3.0, -3.0]
    alone = exact.periodic_orbit(SEED, 0.786, 0.3, guess=bad, fallback=False)
    assert not alone.success and alone.stable is None
    rescued = exact.periodic_orbit(SEED, 0.786, 0.3, guess=bad)
    assert rescued.success and "restarted from the kinematic motion" in rescued.message
    assert rescued.rho_max == pytest.approx(1.0445, abs=5e-5)


def test_input_checks_come_first():
    with pytest.raises(ValueError, match="Ω must be > 0"):
        exact.periodic_orbits(SEED, [0.0], [0.3])
    with pytest.raises(ValueError, match="method must be one of"):
        exact.periodic_orbit(SEED, 1.0, 0.3, method="euler")
    with pytest.raises(ValueError, match="periods"):
        exact.simulate(SEED, 1.0, 0.3, periods=0)
    with pytest.raises(ValueError, match="another model"):
        exact.periodic_orbit(SEED, 1.0, 0.3, system=exact.exact_system(FINE))


# --- time simulation ---------------------------------------------------------------------

def test_perturbed_orbit_grows_at_the_predicted_rate_where_only_exact_says_unstable():
    # (0.8, 2.55): unstable about the exact orbit (max|ρ| = 1.181), stable per §5.
    orbit = exact.periodic_orbit(SEED, 2.55, 0.8)
    sim = exact.simulate(SEED, 2.55, 0.8, periods=30, perturbation=1e-7,
                         initial=orbit.initial_state, orbit=orbit)
    assert sim.success
    strobe = sim.strobe_deviation()
    # Over periods 10..30 the dominant pair has taken over: growth within 10% of max|ρ|^20,
    # and the fitted rate per period within 10% of log max|ρ|.
    assert strobe[30] / strobe[10] == pytest.approx(orbit.rho_max**20, rel=0.10)
    assert np.log(sim.growth_per_period()) == pytest.approx(np.log(orbit.rho_max), rel=0.10)
    assert strobe[-1] < 1e-3  # still small: the growth is the linear one


@pytest.mark.parametrize("model", [SEED, SEED_DAMPED], ids=["undamped", "damped"])
def test_response_in_the_omega1_tongue_grows_at_the_predicted_rate(model):
    # Start on the orbit, perturbed along the critical Floquet eigenvector: over 30 periods
    # the distance from the orbit grows by max|ρ|^30 (within 10%).
    orbit = exact.periodic_orbit(model, 0.786, 0.3)
    values, vectors = np.linalg.eig(orbit.monodromy)
    critical = np.real(vectors[:, np.argmax(np.abs(values))])
    sim = exact.simulate(model, 0.786, 0.3, periods=30,
                         perturbation=1e-7 * critical / np.max(np.abs(critical)),
                         initial=orbit.initial_state, orbit=orbit)
    strobe = sim.strobe_deviation()
    assert strobe[30] / strobe[0] == pytest.approx(orbit.rho_max**30, rel=0.10)


def test_response_stays_bounded_at_a_stable_point():
    # From the kinematic motion (plus 1e-3) at a stable point: no growth over 30 periods.
    orbit = exact.periodic_orbit(SEED, 2.0, 0.3)
    assert orbit.stable
    sim = exact.simulate(SEED, 2.0, 0.3, periods=30, orbit=orbit)
    strobe = sim.strobe_deviation()
    assert sim.success and np.max(strobe[20:]) <= 3.0 * np.max(sim.deviation[: sim.steps + 1])
    assert np.max(np.abs(sim.twist[:, 0])) <= 3.0 * (orbit.peak_twist[0] + strobe[0])


def test_perturbation_does_not_grow_where_only_the_linearization_says_unstable():
    # MODEL.md §10: at (0.8, 2.70) a perturbation of the orbit does not grow.
    orbit = exact.periodic_orbit(SEED, 2.70, 0.8)
    sim = exact.simulate(SEED, 2.70, 0.8, periods=30, perturbation=1e-6,
                         initial=orbit.initial_state, orbit=orbit)
    assert np.max(sim.strobe_deviation()) <= 20 * sim.strobe_deviation()[0]
    assert floquet.analyze_point(SEED, 2.70, 0.8).rho_max ** 30 > 1e1  # §5 predicts 27×


# --- command line ------------------------------------------------------------------------

def run(command, *args):
    return CliRunner().invoke(command, [str(a) for a in args])


@pytest.mark.parametrize("command", [verify, simulate], ids=["verify", "simulate"])
def test_commands_have_help_with_an_example(command):
    result = run(command, "--help")
    assert result.exit_code == 0 and "Example:" in command.help


def test_verify_json_reports_both_analyses_and_their_disagreement():
    result = run(verify, "--omega", 2.55, "--alpha", 0.8, "--json")
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["linearized"]["stable"] is True and out["orbit"]["stable"] is False
    assert out["agree"] is False and out["orbit"]["success"] is True
    assert out["orbit"]["rho_max"] == pytest.approx(1.181, abs=5e-4)
    assert out["orbit"]["residual"] <= 1e-10
    assert out["orbit"]["peak_twist"][0] == pytest.approx(0.20, abs=0.01)
    assert len(out["orbit"]["multipliers"]) == len(out["linearized"]["multipliers"]) == 8
    assert set(out["orbit"]) >= {"message", "iterations", "peak_speed_fluctuation", "zone"}


def test_verify_text_agreeing_point():
    text = run(verify, "--omega", 0.786, "--alpha", 0.3).output
    assert "verdicts agree" in text and "peak twist shaft 1" in text
    assert "1.0445" in text and "1.0449" in text


def test_verify_says_plainly_when_there_is_no_orbit(tmp_path):
    config = tmp_path / "seed.toml"
    config.write_text("[model]\nelements = [1, 1]\n")
    result = run(verify, config, "--omega", 1.2, "--alpha", 0.3)
    assert result.exit_code == 0
    assert "no verdict" in result.output and "no periodic orbit" in result.output
    out = json.loads(run(verify, config, "--omega", 1.2, "--alpha", 0.3, "--json").output)
    assert out["agree"] is None and out["orbit"]["stable"] is None
    assert out["orbit"]["rho_max"] is None and out["orbit"]["success"] is False


@pytest.mark.parametrize("args", [("--alpha", 1.6), ("--alpha", -0.1), ("--omega", 0.0),
                                  ("--tolerance", -1.0)])
def test_verify_bad_options_exit_2(args):
    base = {"--omega": 1.0, "--alpha": 0.2}
    base.update({args[0]: args[1]})
    result = run(verify, *[v for item in base.items() for v in item])
    assert result.exit_code == 2 and "Traceback" not in result.output


def test_simulate_writes_png_and_csv(tmp_path):
    result = run(simulate, "--omega", 2.55, "--alpha", 0.8, "--periods", 4, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    stem = "seed_sim_omega2.55_alpha0.8"
    png = (tmp_path / f"{stem}.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", png[16:24])
    assert width > 500 and height > 500
    lines = (tmp_path / f"{stem}.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[:5] == ["tau", "revolutions", "twist_shaft1", "twist_shaft2",
                          "speed_fluctuation"]
    steps = exact.step_count(2.55, 0.8, exact.exact_system(SEED).omega_max)
    assert len(lines) == 1 + 4 * steps + 1
    last = dict(zip(header, lines[-1].split(",")))
    assert float(last["tau"]) == pytest.approx(4 * np.pi)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{stem}.csv", f"{stem}.png"]
    assert "max|ρ| = 1.18" in result.output


def test_simulate_from_the_orbit_and_bad_options(tmp_path):
    result = run(simulate, "--omega", 2.55, "--alpha", 0.8, "--periods", 2, "--start", "orbit",
                 "--perturbation", 1e-6, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    no_orbit = run(simulate, "--omega", 1.2, "--alpha", 0.3, "--start", "orbit",
                   "--out", tmp_path)
    assert no_orbit.exit_code == 1 and "no periodic orbit" in no_orbit.output
    assert run(simulate, "--omega", 1.0, "--alpha", 0.3, "--periods", 0).exit_code == 2
    assert run(simulate, "--omega", 1.0, "--alpha", 2.0).exit_code == 2
