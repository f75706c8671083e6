"""The periodic forced response of chains of shafts and joints (docs/theory.md §13.7).

Oracles: the two-shaft forced response of docs/theory.md §11 (a two-shaft chain is that model;
a chain with a straight second joint is it with shafts 2 and 3 merged), the independent
derivation of tests/chain_reference.py (the residual of the exact constrained equations at the
kinematic motion, live; the periodic solution by DOP853 at rtol 1e-12, stored by
tests/make_chain_reference.py), time-shift invariance, and the classic Z arrangement (no
excitation left beyond a light rigid intermediate shaft).
"""

import json
import math
from pathlib import Path

import chain_reference as ref
import numpy as np
import pytest

from ujstab import chain as ch
from ujstab import chain_forced, chain_reduction, floquet, forced
from ujstab import model as mdl

REFERENCE = Path(__file__).parent / "data" / "chain_forced_reference.json"
STORED = json.loads(REFERENCE.read_text())["points"]
TWO_EXTREMES = json.loads(REFERENCE.read_text())["two_extremes"]
DAMPED_CHAIN = ch.Chain(elements=(2, 1, 1), gamma=(0.9, 0.7), mu=(1.1, 1.4), lam=(0.05, 0.1),
                        zeta=0.02, nu=(0.1, 0.05, 0.2), theta=(0.8, 1.2), alpha=(0.55, 0.45),
                        phase=(0.0, 1.2), axis="none")


def chain_of(spec):
    return ch.Chain(tuple(spec["elements"]), tuple(spec["gamma"]), tuple(spec["mu"]),
                    tuple(spec["lam"]), spec["zeta"], tuple(spec["nu"]), tuple(spec["theta"]),
                    tuple(spec["alpha"]), tuple(spec["phase"]), axis="none")


def relative(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


@pytest.mark.parametrize("model", [
    mdl.Model(elements=(2, 3), gamma2=0.7, mu2=1.3, lam=0.05),
    mdl.Model(elements=(2, 3), gamma2=0.7, mu2=1.3, lam=0.05, zeta=0.01, nu1=0.3, nu2=0.2,
              theta2=0.8)], ids=["undamped", "damped"])
def test_two_shaft_chain_has_the_two_shaft_response(model):
    omegas = np.array([0.6, 1.3, 2.2, 3.1])
    one = forced.forced_responses(model, omegas, 0.5)
    other = chain_forced.forced_responses(ch.Chain.from_model(model), omegas, 0.5)
    for key in ("twist1", "twist2", "torque1"):
        assert relative(getattr(other, key), getattr(one, key)) <= 1e-12, key  # measured 7e-14
    assert relative(other.initial_state, one.initial_state) <= 1e-12
    assert np.array_equal(other.response, one.response)
    assert np.max(np.abs(other.monodromy - one.monodromy)) <= 1e-12


def test_residual_forcing_is_what_the_exact_equations_leave_at_the_kinematic_motion():
    # ujstab: −Gᵀ(Mf a + Cf v) from the chain's G and nominal speeds. Reference: the residual R
    # of the exact constrained equations (absolute angles, no G) with every node on its
    # shaft's nominal motion. Damped (drag), unequal angles, a general phase.
    spec = {"elements": [2, 1, 1], "gamma": [0.9, 0.7], "mu": [1.1, 1.4], "theta": [0.8, 1.2],
            "nu": [0.1, 0.05, 0.2], "lam": [0.05, 0.1], "alpha": [0.55, 0.45],
            "phase": [0.0, 1.2], "zeta": 0.02}
    chain = chain_of(spec)
    omega = 1.7
    mass, damp, stiff = ref.full_matrices(spec)
    mats = (mass, damp / omega, stiff / omega**2)
    tau = np.array([0.0, 0.37, 1.1, 2.05, 2.9])
    inertial, drag = chain_forced.residual_forcing(chain, 0.0, tau)
    expected = np.array([ref.forcing(spec, mats, t) for t in tau])
    assert np.max(np.abs(inertial + drag / omega - expected)) <= 1e-13 * np.max(np.abs(expected))


@pytest.mark.parametrize("point", STORED, ids=[f"{p['name']}-{p['omega']}" for p in STORED])
def test_three_shaft_response_matches_the_independent_derivation(point):
    found = chain_forced.forced_responses(chain_of(point["chain"]), [point["omega"]], 0.0)
    assert found.response[0] == "finite"
    assert relative(found.initial_state[0], point["initial_state"]) <= 1e-7  # measured ≤ 1e-9
    # the reference's peaks are the largest of 20001 samples (measured ≤ 1.2e-8 apart)
    assert relative(found.twist[0], point["twist"]) <= 1e-6
    assert relative(found.torque[0], point["torque"]) <= 1e-6


@pytest.mark.parametrize("point", TWO_EXTREMES + [None],
                         ids=[f"{p['name']}-{p['omega']}" for p in TWO_EXTREMES] + ["seed"])
def test_reversible_chain_peaks_are_two_extremes_of_the_half_period(point):
    # Undamped with phases multiples of π/2, x is odd about π/2 (docs/theory.md §11.2), so
    # each extreme of a signal's magnitude recurs at π − τ. Searched over the mirrored whole
    # period, the second candidate was the first one's mirror image, and where two different
    # extremes differ by less than the steps' sampling error the lower one was refined:
    # torque1 came out 1.4e-3 low (W, crossed), 1.9e-4 low (E) and twist1 4.4e-4 low (the
    # seed model as a two-shaft chain, Ω = 1.72, α = 0.58). Searched over the half period,
    # against the independent DOP853 references (rtol 1e-12, 20001 dense samples): measured
    # 1.0e-7 (W), 2.6e-8 (E), 2.2e-8 (seed), within the claim of 2e-7 (docs/theory.md §11.3).
    if point is None:
        import reference as two_shaft

        model = mdl.Model()
        chain, alpha = ch.Chain.from_model(model), 0.58
        _, peaks, _ = two_shaft.forced_response(model, 1.72, alpha, samples=20001)
        omega, expected = 1.72, peaks  # twist1, twist2, torque1
    else:
        chain, alpha, omega = chain_of(point["chain"]), 0.0, point["omega"]
        expected = np.array(point["twist"] + point["torque"])
    assert chain.reversible(alpha)
    found = chain_forced.forced_responses(chain, [omega], alpha)
    ours = np.hstack([found.twist[0], found.torque[0]])
    np.testing.assert_allclose(ours, expected, rtol=2e-7)


def test_stored_reference_has_damped_and_undamped_points():
    assert sum(p["chain"]["zeta"] > 0 for p in STORED) >= 3
    assert sum(p["chain"]["zeta"] == 0 for p in STORED) >= 3


def test_no_number_where_an_undamped_chain_resonates():
    # Forcing twice per revolution meets mode 2 near its harmonic line Ω = ω2/2 (Eq. 26); ω2
    # of the straight chain comes from the independent derivation (generalized eigenvalues
    # of its M and K at α = 0). Undamped at α = 0.3 the response grows without bound there,
    # so a fine scan (0.05 % apart) must meet points beyond TWIST_BOUND, reported as resonant
    # with no numbers. Measured: resonant on 0.782–0.791 (within 0.6 % of ω2/2 = 0.7864),
    # largest finite twist 0.997 against 0.14–0.19 at the scan's ends.
    spec = {"elements": [1, 1, 1], "gamma": [0.8, 1.1], "mu": [1.25, 0.9], "theta": [1.0, 1.0],
            "nu": [0.0, 0.0, 0.0], "lam": [0.05, 0.05], "alpha": [0.0, 0.0],
            "phase": [0.0, 1.2], "zeta": 0.0}
    mass, damp, stiff = ref.full_matrices(spec)
    m, _, k = ref.mck(spec, (mass, damp, stiff), 0.0)
    line = math.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(m, k)).real)[1]) / 2
    chain = chain_of(dict(spec, alpha=[0.3, 0.3]))
    omegas = line * np.linspace(0.97, 1.03, 121)
    found = chain_forced.forced_responses(chain, omegas, 0.0)
    resonant = found.resonant
    assert resonant.any() and not resonant.all()
    assert np.all(np.abs(omegas[resonant] / line - 1.0) <= 0.01)
    assert np.all(np.isnan(found.twist[resonant])) and np.all(np.isnan(found.torque[resonant]))
    assert np.all(np.isfinite(found.twist[~resonant])) and np.all(np.isfinite(
        found.torque[~resonant]))
    assert np.all(found.twist[~resonant] <= forced.TWIST_BOUND)
    assert np.nanmax(found.twist) > 3 * max(found.twist[0].max(), found.twist[-1].max())


@pytest.mark.parametrize("zeta", [0.0, 0.03])
def test_straight_second_joint_merges_shafts_2_and_3(zeta):
    # α_2 = 0 with shafts 2 and 3 of one material and equal element length: the two-shaft
    # model whose shaft 2 is both. The free coordinates are the same nodes in the same order,
    # so the periodic states agree entry by entry; shaft 1's twist and torque are the model's.
    chain = ch.Chain(elements=(1, 1, 2), gamma=(0.5, 1.0), mu=(2.0, 1.0),
                     lam=(0.1, 0.0), zeta=zeta, nu=(0.1, 0.0, 0.0), theta=(0.7, 0.7),
                     alpha=(0.0, 0.0), phase=(0.0, 1.1), axis=1)
    model = mdl.Model(elements=(1, 3), gamma2=1.5, mu2=1 / 1.5, lam=0.1, zeta=zeta, nu1=0.1,
                      theta2=0.7)
    omegas = np.array([1.1, 1.9, 3.3])
    one = forced.forced_responses(model, omegas, 0.5)
    other = chain_forced.forced_responses(chain, omegas, 0.5)
    assert relative(other.initial_state, one.initial_state) <= 1e-9  # measured 1e-13
    assert relative(other.torque1, one.torque1) <= 1e-9
    assert relative(other.twist1, one.twist1) <= 1e-9


def test_common_phase_shift_is_a_time_shift():
    base = DAMPED_CHAIN
    shifted = ch.Chain(**{**{f: getattr(base, f) for f in ("elements", "gamma", "mu", "lam",
                                                            "zeta", "nu", "theta", "alpha")},
                          "phase": (0.9, 2.1), "axis": "none"})
    omegas = np.array([0.8, 2.3])
    a = chain_forced.forced_responses(base, omegas, 0.0)
    b = chain_forced.forced_responses(shifted, omegas, 0.0)
    # the same peaks, located on shifted meshes (to about 1e-7, docs/theory.md §11.3)
    assert relative(b.twist, a.twist) <= 1e-6  # measured 1e-8
    assert relative(b.torque, a.torque) <= 1e-6


@pytest.mark.parametrize("omega", [0.5, 0.7])
def test_z_arrangement_leaves_no_torque_beyond_a_light_rigid_intermediate_shaft(omega):
    # γ2 = 0.01, μ2 = 100: in phase the joints compose to the identity and nothing drives
    # shaft 3, so joint 2 carries (almost) no torque and shaft 3 (almost) no twist; crossed,
    # the two fluctuations add and shaft 3 is driven as by one joint at twice the excitation.
    # What is left in phase is of the order of shaft 2's 1 % inertia and compliance (measured
    # torque ratios 0.008 at Ω = 0.5 and 0.034 at 0.7, twist ratios 0.008 and 0.02).
    def chain(psi):
        return ch.Chain(elements=(1, 1, 1), gamma=(0.01, 1.0), mu=(100.0, 1.0),
                        lam=(0.0, 0.0), alpha=(0.5, 0.5), phase=(0.0, psi), axis="none")

    in_phase = chain_forced.forced_responses(chain(math.pi / 2), [omega], 0.0)
    crossed = chain_forced.forced_responses(chain(0.0), [omega], 0.0)
    assert in_phase.torque[0, 1] <= 0.05 * crossed.torque[0, 1]
    assert in_phase.twist[0, 2] <= 0.05 * crossed.twist[0, 2]


def test_reduced_chain_converges_to_the_nodal_response():
    omegas = np.array([0.9, 2.4])
    nodal = chain_forced.forced_responses(DAMPED_CHAIN, omegas, 0.0)
    errors = []
    for modes in ((0, 0, 0), (1, 1, 1), (99, 99, 99)):
        reduced = chain_reduction.reduce_chain(DAMPED_CHAIN, modes)
        found = chain_forced.forced_responses(reduced, omegas, 0.0)
        errors.append(relative(found.torque, nodal.torque))
    assert errors[-1] <= 1e-8  # every mode kept: the nodal chain in other coordinates
    assert errors[0] > errors[1] > errors[2]


def test_monodromy_is_the_stability_engines():
    omegas = np.array([0.55, 1.78, 3.0])
    found = chain_forced.forced_responses(DAMPED_CHAIN, omegas, 0.0)
    phi, steps = floquet.monodromies(DAMPED_CHAIN, omegas, 0.0)
    assert np.array_equal(found.steps, steps)
    assert np.max(np.abs(found.monodromy - phi)) <= 1e-12


def test_chain_chart_has_every_shaft_and_joint_in_its_grid(tmp_path):
    # The truck chain of configs/truck_two_joint.toml on a small grid, shaded by the torque
    # at joint 2: the grid CSV carries twist3 and torque2 (and N·m), equal to what the API's
    # forced_response gives for the same points.
    import csv

    from click.testing import CliRunner

    import ujstab
    from ujstab.cli import main

    text = Path(__file__).parents[1].joinpath("configs", "truck_two_joint.toml").read_text()
    text = text.split("[sweep]")[0] + (
        '[sweep]\nspeed_rpm = [6000, 30000, 3]\nalpha_deg = [5, 15, 2]\n'
        '[plot]\nshade = "torque"\ntorque_joint = 2\n')
    path = tmp_path / "t.toml"
    path.write_text(text.replace('name = "truck_two_joint"', 'name = "t"'))
    result = CliRunner().invoke(main, ["sweep", str(path), "--out", str(tmp_path / "out"),
                                       "--jobs", "1", "--dpi", "20"])
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader(open(tmp_path / "out" / "t_grid.csv")))
    for key in ("twist3", "torque2", "torque2_Nm"):
        assert key in rows[0]
    conf = ujstab.load_config(path)
    unit = conf.model.shafts[0].shaft.stiffness  # k1 [N·m/rad]
    for alpha_deg in (5.0, 15.0):
        mine = [r for r in rows if abs(float(r["alpha_deg"]) - alpha_deg) < 1e-9]
        assert len(mine) == 3
        found = ujstab.forced_response(conf, rpm=[float(r["speed_rpm"]) for r in mine],
                                       alpha_deg=alpha_deg)
        for k, r in enumerate(mine):
            assert float(r["twist3"]) == pytest.approx(found.twist[k, 2], rel=1e-12)
            assert float(r["torque2"]) == pytest.approx(found.torque[k, 1], rel=1e-12)
            assert float(r["torque2_Nm"]) == pytest.approx(found.torque[k, 1] * unit,
                                                           rel=1e-12)
    written = (tmp_path / "out" / "t.toml").read_text()
    assert "torque_joint = 2" in written
    bad = tmp_path / "bad.toml"
    bad.write_text(path.read_text().replace("torque_joint = 2", "torque_joint = 3"))
    result = CliRunner().invoke(main, ["sweep", str(bad), "--out", str(tmp_path / "no")])
    assert result.exit_code == 2 and "plot.torque_joint" in result.output, result.output
    assert len(result.output.strip().splitlines()) == 1


def test_task_cache_keeps_every_shaft_and_joint(tmp_path):
    # A resumed chain chart must have the same columns as one computed at once.
    import importlib

    from ujstab import cache
    from ujstab import config as cfg

    sweep = importlib.import_module("ujstab.sweep")
    path = tmp_path / "c.toml"
    path.write_text('name = "c"\n[model]\nzeta = 0.01\n[[model.shaft]]\n[[model.shaft]]\n'
                    '[[model.shaft]]\n[[model.joint]]\nalpha = 0.3\n[[model.joint]]\n'
                    'alpha = 0.3\nphase = 1.9\n[sweep]\nomega = [0.8, 2.0, 3]\n'
                    'alpha = [0.2, 0.4, 2]\n')
    plan = sweep.plan_sweep(cfg.load_config(path))
    output = sweep.compute_task(*plan.args(0))
    key = cache.task_key(plan, 0)
    back = cache.decode(cache.encode(key, output), key, len(plan.chunks[0]), len(plan.omegas))
    assert back is not None
    for row, again in zip(output, back):
        assert sorted(again[4]) == sorted(row[4]) and "torque" in row[4]
        for name, values in row[4].items():
            assert np.array_equal(again[4][name], values, equal_nan=values.dtype.kind == "f")
    # and about the exact orbit (α = 0: the orbit is found at once), with the orbit column
    conf = cfg.load_config(path)
    output = sweep.compute_chain_orbit_rows(conf.model, conf.solver, np.array([0.8, 1.1]),
                                            [(0.0, None)])
    back = cache.decode(cache.encode(key, output), key, 1, 2)
    assert back is not None and {"orbit", "twist", "torque"} <= set(back[0][4])
    for name, values in output[0][4].items():
        assert np.array_equal(back[0][4][name], values, equal_nan=values.dtype.kind == "f")


# --- about the exact orbit (docs/theory.md §13.5, §13.7) -------------------------------------

ORBIT_SPEC = {"elements": [1, 1, 1], "gamma": [0.8, 1.1], "mu": [1.25, 0.9],
              "theta": [1.0, 1.0], "nu": [0.0, 0.0, 0.0], "lam": [0.05, 0.05],
              "alpha": [0.3, 0.3], "phase": [0.0, 1.2], "zeta": 0.0}
DAMPED_SPEC = {"elements": [2, 1, 1], "gamma": [0.9, 0.7], "mu": [1.1, 1.4], "theta": [0.8, 1.2],
               "nu": [0.1, 0.05, 0.2], "lam": [0.05, 0.1], "alpha": [0.55, 0.45],
               "phase": [0.0, 1.2], "zeta": 0.02}


@pytest.mark.parametrize("spec, omega", [(ORBIT_SPEC, 1.3), (DAMPED_SPEC, 1.78)],
                         ids=["undamped", "damped"])
def test_orbit_response_matches_the_independent_exact_equations(spec, omega):
    # ujstab's orbit start, integrated over a period by the exact equations of
    # tests/chain_reference.py (absolute angles, its own kinematics and matrices, X″ from the
    # residual by complex steps, DOP853 rtol 1e-12): it returns to itself (measured ≤ 2e-11),
    # and the peaks of 20001 dense samples of its own twists and torques are the orbit's
    # (measured ≤ 6.5e-9 apart, of the order of the samples' spacing).
    from ujstab import chain_exact

    orbit = chain_exact.periodic_orbit(chain_of(spec), omega, 0.0)
    assert orbit.success and len(orbit.peak_twist) == 3 and len(orbit.peak_torque) == 2
    n = len(orbit.initial_state) // 2
    start = np.concatenate([orbit.initial_state[:n], 1.0 + orbit.initial_state[n:]])
    end, peaks = ref.orbit_peaks(spec, omega, start)
    assert np.max(np.abs(end - start - np.r_[np.full(n, np.pi), np.zeros(n)])) <= 1e-9
    assert relative(orbit.peak_twist, peaks[:3]) <= 1e-6
    assert relative(orbit.peak_torque, peaks[3:]) <= 1e-6


def test_orbit_response_tends_to_the_kinematic_one_as_the_angles_vanish():
    # The two are independent derivations (exact equations about their orbit, linearization
    # about the kinematic motion), so their agreement checks both. At α = 0 they solve the same
    # equations (the steady drag of ν > 0 twists the shafts alike): measured 1e-13. Undamped
    # the relative difference falls as α⁴ (as for one joint, docs/theory.md §11.5): measured
    # 1.7e-6 at α = 0.05 and 2.8e-5 at 0.1 (Ω = 3). With a steady drag twist θ_d it falls as
    # α² θ_d only (the neglected terms of order α² x² include α² θ_d x): 2.0e-5 at 0.0125,
    # 7.5e-5 at 0.025.
    from ujstab import chain_exact

    def difference(spec, alpha, omega=3.0):
        chain = chain_of(dict(spec, alpha=[alpha, alpha]))
        orbit = chain_exact.periodic_orbit(chain, omega, 0.0)
        kinematic = chain_forced.forced_responses(chain, [omega], 0.0)
        assert orbit.success and kinematic.response[0] == "finite"
        mine = np.r_[orbit.peak_twist, orbit.peak_torque]
        return np.max(np.abs(np.r_[kinematic.twist[0], kinematic.torque[0]] / mine - 1.0))

    damped = dict(ORBIT_SPEC, zeta=0.01, nu=[0.1, 0.05, 0.2])
    assert difference(damped, 0.0) <= 1e-9
    low, high = difference(ORBIT_SPEC, 0.05), difference(ORBIT_SPEC, 0.1)
    assert high <= 6e-5 and 3.7 <= math.log2(high / low) <= 4.3
    low, high = difference(damped, 0.0125), difference(damped, 0.025)
    assert high <= 1.5e-4 and 1.7 <= math.log2(high / low) <= 2.3
