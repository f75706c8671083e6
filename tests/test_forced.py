"""The periodic forced response (docs/theory.md §11, issue 14).

Expected values come from independent computations: the exact equations of docs/theory.md §9
evaluated by ujstab.exact (for the residual forcing), scipy's solve_ivp (DOP853, tight
tolerances) on the linear forced equations assembled from ujstab.model (for the periodic
solution and its peaks), and solve_ivp on the exact equations over a long time (for the
orbit's peaks). Tolerances are stated next to each assertion.
"""

import json

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.integrate import solve_ivp

from ujstab import exact, floquet, forced
from ujstab import model as mdl
from ujstab.cli import main
from ujstab.model import Model

SEED = Model()
DAMPED = Model(zeta=0.02, nu1=0.1, nu2=0.1, lam=0.1)
FINE_DAMPED = Model(elements=(2, 3), gamma2=0.8, mu2=1.25, lam=0.05, zeta=0.02, nu1=0.1,
                    nu2=0.2, theta2=0.5)


def test_residual_forcing_is_what_the_exact_equations_leave_at_the_kinematic_motion():
    # docs/theory.md §9 at x = 0 (θ = 0, Φ = F(τ), Φ' = η0): M (x''_exact − x''_kinematic) = N(τ),
    # the kinematic motion's own acceleration being η0' on shaft 2. 1e-12 relative.
    for model in (SEED, DAMPED, FINE_DAMPED):
        system = exact.exact_system(model)
        n, p = model.n_free, model.elements[0]
        omega, alpha = 1.7, 0.6
        tau = np.linspace(0.0, np.pi, 13)
        eta, eta1, _ = mdl.speed_ratio(tau, alpha)
        state = np.zeros((len(tau), 2 * n))
        state[:, 2 * p : n] = (mdl.output_angle(tau, alpha) - tau)[:, None]  # ψ = Φ − τ
        state[:, n + 2 * p :] = (eta - 1.0)[:, None]
        g = exact.right_hand_side(system, tau, state, np.full(len(tau), omega),
                                  np.full(len(tau), alpha))
        deviation = g[:, n:].copy()
        deviation[:, 2 * p :] -= eta1[:, None]
        co = mdl.coefficients(model, tau, alpha)
        inertial, drag = forced.residual_forcing(model, alpha, tau)
        lhs = np.einsum("tij,tj->ti", co.mass, deviation)
        np.testing.assert_allclose(lhs, inertial + drag / omega, rtol=1e-12, atol=1e-12)


def _linear_rhs(model, omega, alpha):
    """z' of M x'' + C x' + K x = N (docs/theory.md §5 with the forcing), assembled from the
    model's matrices, for scipy."""
    n = model.n_free
    full = mdl.full_matrices(model)

    def rhs(tau, z):
        a = mdl.first_order_matrix(model, omega, alpha, [tau], full)[0]
        co = mdl.coefficients(model, [tau], alpha, full)
        inertial, drag = forced.residual_forcing(model, alpha, [tau], full)
        out = a @ z
        out[n:] += np.linalg.solve(co.mass[0], inertial[0] + drag[0] / omega)
        return out

    return rhs


@pytest.mark.parametrize("model, omega, alpha", [
    (SEED, 0.7, 0.4), (SEED, 2.8, 0.8), (DAMPED, 4.7, 0.4), (FINE_DAMPED, 2.8, 0.6)],
    ids=["seed-0.7", "seed-2.8", "damped", "p2q3-damped"])
def test_periodic_solution_returns_to_itself_and_its_peaks_lie_between_steps(model, omega,
                                                                           alpha):
    found = forced.forced_response(model, omega, alpha)
    z0 = found.initial_state[0]
    assert found.response[0] == "finite"
    sol = solve_ivp(_linear_rhs(model, omega, alpha), (0.0, np.pi), z0, method="DOP853",
                    rtol=1e-12, atol=1e-12, dense_output=True)
    # Periodic: the state after one period is the initial one, to 1e-8 of its size (the
    # Magnus-6 engine's accuracy; observed 4e-9 at most).
    assert np.max(np.abs(sol.y[:, -1] - z0)) <= 1e-8 * np.max(np.abs(z0))
    # The peaks against 20001 dense samples of the reference: 1e-6 relative.
    tau = np.linspace(0.0, np.pi, 20001)
    signals = forced.response_signals(model, alpha, tau, sol.sol(tau)[: model.n_free].T)
    reference = np.abs(signals).max(axis=0)
    ours = np.array([found.twist1[0], found.twist2[0], found.torque1[0]])
    np.testing.assert_allclose(ours, reference, rtol=1e-6)
    # The same monodromy as the stability engine, to round-off.
    phi, _ = floquet.monodromies(model, [omega], alpha)
    np.testing.assert_allclose(found.monodromy, phi, rtol=0, atol=1e-12 * np.abs(phi).max())


def test_no_number_where_the_response_is_resonant():
    # Undamped, the response grows without bound where a multiplier reaches +1: at the edge
    # of the H21 tongue near Ω = ω2/2 = 1.1976 (α = 0.3). A fine scan meets it.
    omegas = np.linspace(1.18, 1.215, 351)
    found = forced.forced_responses(SEED, omegas, 0.3)
    resonant = found.resonant
    assert resonant.any() and not resonant.all()
    assert np.all(np.isnan(found.twist1[resonant]) & np.isnan(found.torque1[resonant]))
    assert np.all(found.twist1[~resonant] <= forced.TWIST_BOUND)
    assert set(found.response) == {"finite", "resonant"}
    # Away from it the response is small and grows toward the resonance (a ridge).
    assert found.twist1[0] < 0.2 and np.nanmax(found.twist1) > 2 * found.twist1[0]


def test_the_harmonic_lines_are_torque_ridges():
    # Forcing twice per revolution meets mode i at Ω = ω_i/2k (Eq. 26 harmonic lines): the
    # torque peaks within 2 % of the k = 1 harmonic lines of modes 1–3 (ζ = 0.01; the
    # stiffness-proportional damping of mode 4, ζ ω4²/Ω ≈ 0.14 per τ, flattens its ridge).
    from ujstab.resonance import natural_frequencies

    omegas = np.linspace(0.3, 4.0, 1500)
    torque = forced.forced_responses(Model(zeta=0.01), omegas, 0.2).torque1
    for w in natural_frequencies(SEED)[:3] / 2:
        if not omegas[0] < w < omegas[-1]:
            continue
        near = np.abs(omegas - w) < 0.05 * w
        peak = omegas[near][np.nanargmax(torque[near])]
        assert abs(peak - w) < 0.02 * w, (w, peak)
        assert np.nanmax(torque[near]) > 1.5 * np.nanmin(torque[near])


ALPHAS = (0.05, 0.1, 0.2)


@pytest.fixture(scope="module")
def kinematic_vs_orbit():
    """Relative difference of kinematic and exact-orbit twist1 at three Ω away from the Eq. 26
    lines (seed model, undamped and ζ = 0.01), for each α of :data:`ALPHAS`."""
    omegas = np.array([1.0, 3.0])
    table = {}
    for model in (SEED, Model(zeta=0.01)):
        rows = []
        for alpha in ALPHAS:
            linear = forced.forced_responses(model, omegas, alpha)
            orbits = exact.periodic_orbits(model, omegas, alpha)
            orbit = np.array([o.peak_twist[0] for o in orbits])
            rows.append(np.abs(linear.twist1 / orbit - 1.0))
        table[model.zeta] = np.array(rows)
    return table


def test_kinematic_twist_agrees_with_the_exact_orbit_to_second_order(kinematic_vs_orbit):
    print("\nrelative difference of twist1, kinematic vs exact orbit (Ω = 1.0, 3.0)")
    for zeta, rows in kinematic_vs_orbit.items():
        for alpha, row in zip(ALPHAS, rows):
            print(f"  ζ = {zeta:<5g} α = {alpha:<5g}", "  ".join(f"{v:.2e}" for v in row))
        # Issue 14: ≤ 5 % at α ≤ 0.2 away from resonances (observed ≤ 4e-4).
        assert np.all(rows <= 0.05)
        # At least second order: doubling α from 0.1 to 0.2 multiplies the difference by at
        # least 4. Observed about 16: the difference is O(α⁴) relative, because the neglected
        # terms (η'' θ², …) are O(α²) coefficients times the square of an O(α²) response.
        ratio = rows[2] / rows[1]
        assert np.all((3.5 < ratio) & (ratio < 25.0)), ratio


def test_orbit_peak_twist_matches_a_long_time_integration():
    # The orbit's twist1 against the peak of θ_2p over the last period of solve_ivp (DOP853,
    # rtol 1e-11) on the exact equations, once the transients from the kinematic start have
    # died out (slowest mode: e^-13 over 50 periods). Issue 14: 1e-4 relative.
    model, omega, alpha = Model(zeta=0.1, nu1=1.0, nu2=1.0), 2.0, 0.2
    system = exact.exact_system(model)
    n, p = model.n_free, model.elements[0]
    orbit = exact.periodic_orbit(model, omega, alpha)
    assert orbit.success

    def rhs(tau, z):
        return exact.right_hand_side(system, np.array([tau]), z[None], np.array([omega]),
                                     np.array([alpha]))[0]

    start = exact.kinematic_state(model, alpha) - exact._speed_offset(n, p)
    end = 50 * np.pi
    sol = solve_ivp(rhs, (0.0, end), start, method="DOP853", rtol=1e-11, atol=1e-13,
                    dense_output=True)
    tau = np.linspace(end - np.pi, end, 40001)
    theta = sol.sol(tau)[2 * p - 1]
    reference = np.max(np.abs(theta))
    assert abs(orbit.peak_twist[0] / reference - 1.0) <= 1e-4
    torque = exact.orbit_signals(model, alpha, tau, sol.sol(tau)[:n].T)[:, 2]
    assert abs(orbit.torque1 / np.max(np.abs(torque)) - 1.0) <= 1e-4


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_point_json_has_the_response_keys():
    out = json.loads(run("point", "--omega", 3, "--alpha", 0.2, "--json").stdout)
    assert out["response"] == "finite" and 0 < out["twist1"] < 0.1
    assert {"twist2", "torque1"} <= set(out) and "torque1_Nm" not in out
    truck = json.loads(run("point", "configs/truck_driveshaft.toml", "--rpm", 12000,
                           "--alpha-deg", 10, "--json").stdout)
    assert truck["torque1_Nm"] > 0
    k1 = truck["torque1_Nm"] / truck["torque1"]
    from ujstab.config import load_config

    assert k1 == pytest.approx(load_config("configs/truck_driveshaft.toml").model.derived()
                               .stiffness1, rel=1e-12)


def test_torque_chart_and_zone_response(tmp_path):
    conf = tmp_path / "t.toml"
    conf.write_text('name = "t"\n[sweep]\nomega = [0.3, 2.5, 40]\nalpha = [0.0, 0.6, 8]\n'
                    '[plot]\nshade = "torque"\n')
    result = run("sweep", conf, "--out", tmp_path, "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "t.png").stat().st_size > 10000
    import csv

    with open(tmp_path / "t_zones.csv") as fh:
        zones = list(csv.DictReader(fh))
    assert zones and list(zones[0])[-4:] == ["peak_twist1", "peak_twist2", "peak_torque1",
                                             "response"]
    with open(tmp_path / "t_grid.csv") as fh:
        grid = list(csv.DictReader(fh))
    for z in zones:  # a zone's peak is the largest of its points' values
        inside = [float(r["torque1"]) for r in grid if r["alpha"] == z["alpha"]
                  and float(z["omega_start"]) <= float(r["omega"]) <= float(z["omega_end"])
                  and r["torque1"]]
        if z["peak_torque1"]:
            assert float(z["peak_torque1"]) == pytest.approx(max(inside), rel=1e-6)


@pytest.mark.parametrize("omega, alpha, which, measured", [(1.421, 0.3, 1, 9.2e-4),
                                                           (0.807, 1.0, 2, 1.2e-3)],
                         ids=["twist2", "torque1"])
def test_peaks_where_two_extremes_are_nearly_equal(omega, alpha, which, measured):
    # Here a signal's two extremes of opposite sign differ by less than the step values'
    # sampling error, so the largest step value is the wrong one: refining it alone left the
    # peak `measured` low (docs/theory.md §11.3). Against the independent forced response of
    # tests/reference.py (DOP853 rtol 1e-12, 20001 dense samples, each peak sharpened by a
    # scalar search): 2e-7, the claim (measured 8e-11 and 6e-10 on that peak, at most 6.3e-9
    # on the others).
    import reference as ref

    model = Model(zeta=0.01)
    found = forced.forced_response(model, omega, alpha)
    _, peaks, _ = ref.forced_response(model, omega, alpha, samples=20001)
    ours = np.array([found.twist1[0], found.twist2[0], found.torque1[0]])
    assert abs(ours[which] / peaks[which] - 1.0) <= 2e-7
    np.testing.assert_allclose(ours, peaks, rtol=2e-7)


def test_undamped_peaks_are_two_extremes_of_the_half_period():
    # Undamped, x is odd about the half period (docs/theory.md §11.2), so every extreme of a
    # signal's magnitude appears twice per period, at τ and π − τ. Searched over the whole
    # period, the second candidate was the first one's mirror image, and where two different
    # extremes differ by less than the steps' sampling error the lower one was refined: twist1
    # came out 4.4e-4 low here (seed model, 24 steps). Searched over the half period, against
    # the independent forced response of tests/reference.py (DOP853 rtol 1e-12, 20001 dense
    # samples): measured 1.4e-8, within the claim of 2e-7.
    import reference as ref

    found = forced.forced_response(SEED, 1.72, 0.58)
    _, peaks, _ = ref.forced_response(SEED, 1.72, 0.58, samples=20001)
    ours = np.array([found.twist1[0], found.twist2[0], found.torque1[0]])
    np.testing.assert_allclose(ours, peaks, rtol=2e-7)
