"""Chain configs ([[model.shaft]], [[model.joint]], [[physical.shaft]], [[physical.joint]]),
their sweep axes (alpha with `joint`, phase/phase_deg, length_ratio with `shaft`) and the
commands that take them (docs/theory.md §13)."""

import csv
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from ujstab import chain as ch
from ujstab import floquet
from ujstab.cli import main
from ujstab.config import ConfigError, load_config, parse_config
from ujstab.physical import PhysicalSpec, RayleighDamping, Shaft
from ujstab.sweep import run_sweep

CHAIN = {
    "zeta": 0.01,
    "shaft": [{"elements": 1, "nu": 0.1},
              {"elements": 2, "length_ratio": 1.4, "inertia_ratio": 1.2, "nu": 0.05,
               "theta": 0.9},
              {"elements": 1, "gamma": 0.8, "mu": 1.3}],
    "joint": [{"alpha": 0.3, "phase": 0.0, "lambda": 0.1},
              {"alpha_deg": 20.0, "phase_deg": 90.0, "lambda": 0.05}],
}


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def chain_config(sweep=None, **model):
    data = {"model": {**CHAIN, **model}}
    if sweep is not None:
        data.update(name="c", sweep=sweep)
    return parse_config(data)


def test_model_tables_give_the_chain():
    chain = chain_config().model.model()
    assert chain.elements == (1, 2, 1)
    assert chain.gamma == pytest.approx((1.2 * 1.4, 0.8))
    assert chain.mu == pytest.approx((1 / 1.4, 1.3))
    assert chain.nu == (0.1, 0.05, 0.0) and chain.theta == (0.9, 1.0)
    assert chain.lam == (0.1, 0.05) and chain.zeta == 0.01
    assert chain.alpha == pytest.approx((0.3, math.radians(20.0)))
    assert chain.phase == pytest.approx((0.0, math.pi / 2))


def test_two_shaft_chain_config_is_the_two_shaft_model():
    two = parse_config({"model": {"elements": [2, 1], "length_ratio": 0.7, "lambda": 0.1,
                                  "zeta": 0.02, "nu1": 0.1, "nu2": 0.2, "theta2": 0.8}})
    chain = parse_config({"model": {"zeta": 0.02, "shaft": [
        {"elements": 2, "nu": 0.1},
        {"elements": 1, "length_ratio": 0.7, "nu": 0.2, "theta": 0.8}],
        "joint": [{"alpha": 0.0, "lambda": 0.1}]}})
    model, as_chain = two.model.model(), chain.model.model()
    assert as_chain == ch.Chain.from_model(model)
    for omega, alpha in ((0.9, 0.3), (2.4, 0.7)):
        a = floquet.analyze_point(model, omega, alpha).multipliers
        b = floquet.analyze_point(as_chain, omega, alpha).multipliers
        assert np.max(np.abs(a - b)) <= 1e-13


def test_physical_tables_convert_like_the_two_shaft_physical_model():
    tube = {"outer_diameter": 0.09, "inner_diameter": 0.084, "shear_modulus": 80e9,
            "density": 7850.0}
    chain = parse_config({"physical": {
        "shaft": [{"length": 1.2, **tube, "a": 0.5, "b": 4e-6},
                  {"length": 1.0, **tube, "elements": 2, "a": 0.3, "b": 5e-6}],
        "joint": [{"alpha_deg": 10.0, "yoke_inertia": 0.012}]}}).model
    two = PhysicalSpec(Shaft(1.2, 0.09, 80e9, 7850.0, 0.084),
                       Shaft(1.0, 0.09, 80e9, 7850.0, 0.084, elements=2), 0.012,
                       RayleighDamping(0.5, 0.3, 4e-6, 5e-6))
    model = two.model()
    expected = ch.Chain.from_model(model, math.radians(10.0))
    got = chain.model()
    for key in ("elements", "gamma", "mu", "lam", "nu", "theta", "alpha", "phase"):
        assert getattr(got, key) == pytest.approx(getattr(expected, key), rel=1e-14), key
    assert got.zeta == pytest.approx(expected.zeta, rel=1e-14)
    assert chain.rpm_from_omega(1.0) == pytest.approx(two.rpm_from_omega(1.0), rel=1e-14)


@pytest.mark.parametrize("change, key", [
    ({"joint": CHAIN["joint"][:1]}, "model.joint"),
    ({"shaft": CHAIN["shaft"][:1], "joint": []}, "model.shaft"),
    ({"shaft": [{"elements": 1, "gamma": 2.0}] + CHAIN["shaft"][1:]}, "model.shaft[1].gamma"),
    ({"shaft": CHAIN["shaft"][:1] + [{"elemnts": 2}] + CHAIN["shaft"][2:]},
     "model.shaft[2].elemnts"),
    ({"shaft": CHAIN["shaft"][:2] + [{"gamma": 1.0, "length_ratio": 1.0}]},
     "model.shaft[3].gamma"),
    ({"joint": [{"alpha": 1.6}, CHAIN["joint"][1]]}, "model.joint[1].alpha"),
    ({"joint": [{"alpha": 0.1, "alpha_deg": 5.0}, CHAIN["joint"][1]]},
     "model.joint[1].alpha_deg"),
    ({"joint": [CHAIN["joint"][0], {"phase": "x"}]}, "model.joint[2].phase"),
    ({"shaft": "x"}, "model.shaft"),
    ({"gamma2": 1.0}, "model.gamma2"),
])
def test_bad_chain_tables_name_the_key(change, key):
    with pytest.raises(ConfigError) as info:
        chain_config(**change)
    assert info.value.key == key


@pytest.mark.parametrize("sweep, key", [
    ({"omega": [0.5, 1, 3], "alpha": [0, 0.5, 3], "joint": 3}, "sweep.joint"),
    ({"omega": [0.5, 1, 3], "alpha": [0, 0.5, 3], "shaft": 2}, "sweep.shaft"),
    ({"omega": [0.5, 1, 3], "phase": [0, 1, 3], "phase_deg": [0, 9, 3]}, "sweep.phase_deg"),
    ({"omega": [0.5, 1, 3], "alpha": [0, 0.5, 3], "phase": [0, 1, 3]}, "sweep"),
    ({"omega": [0.5, 1, 3], "alpha": [0, 0.5, 3], "phase": 1.0}, "sweep.phase"),
    ({"omega": [0.5, 1, 3], "length_ratio": [0.5, 2, 3], "shaft": 3}, "sweep.length_ratio"),
    ({"omega": [0.5, 1, 3], "length_ratio": [0.5, 2, 3], "shaft": 1}, "sweep.shaft"),
])
def test_bad_chain_sweeps_name_the_key(sweep, key):
    with pytest.raises(ConfigError) as info:
        chain_config(sweep)
    assert info.value.key == key


def test_chain_sweep_keys_need_a_chain():
    with pytest.raises(ConfigError) as info:
        parse_config({"sweep": {"omega": [0.5, 1, 3], "alpha": [0, 0.5, 3], "joint": 1}})
    assert info.value.key == "sweep.joint"


def _rows_match_points(result, chain_at_row):
    for row in range(result.shape[0]):
        chain, alpha = chain_at_row(row)
        phi, _ = floquet.monodromies(chain, result.omega, alpha)
        rho = floquet.sorted_multipliers(phi)
        assert np.max(np.abs(rho - result.multipliers[row])) <= 1e-13


def test_alpha_axis_sets_every_joint_or_the_named_one():
    base = chain_config().model.model()
    everyone = chain_config({"omega": [0.8, 2.0, 3], "alpha": [0.1, 0.4, 2]})
    result = run_sweep(everyone, jobs=1)
    _rows_match_points(result, lambda r: (ch.Chain(**{**_fields(base), "axis": "none",
                                                    "alpha": (result.alpha[r],) * 2}), 0.0))
    second = chain_config({"omega": [0.8, 2.0, 3], "alpha": [0.1, 0.4, 2], "joint": 2})
    result = run_sweep(second, jobs=1)
    _rows_match_points(result, lambda r: (ch.Chain(**{**_fields(base), "axis": "none",
                                                    "alpha": (0.3, result.alpha[r])}), 0.0))


def _fields(chain):
    keys = ("elements", "gamma", "mu", "lam", "zeta", "nu", "theta", "alpha", "phase")
    return {k: getattr(chain, k) for k in keys}


def test_phase_axis_sweeps_the_last_joint_with_the_model_angles():
    conf = chain_config({"omega": [0.8, 2.0, 3], "phase_deg": [90, 135, 3]})
    result = run_sweep(conf, jobs=1)
    assert result.y_name == "phase"
    assert result.phase == pytest.approx(np.radians([90, 112.5, 135]))
    base = chain_config().model.model()
    _rows_match_points(result, lambda r: (ch.Chain(**{**_fields(base), "axis": "none",
                                                    "phase": (0.0, result.phase[r])}), 0.0))
    # the resolved config keeps the sweep as given (no alpha: the joint angles of the model)
    again = parse_config(conf.to_toml())
    assert again.sweep == conf.sweep and again.model == conf.model


def test_length_ratio_axis_takes_the_shaft():
    conf = chain_config({"omega": [0.8, 2.0, 3], "length_ratio": [0.8, 1.6, 2], "shaft": 2,
                         "alpha": 0.2})
    result = run_sweep(conf, jobs=1)
    assert list(result.length_ratio) == [0.8, 1.6]
    base = chain_config().model.model()

    def chain_at(row):
        r = result.length_ratio[row]
        return ch.Chain(**{**_fields(base), "axis": "none", "alpha": (0.2, 0.2),
                           "gamma": (1.2 * r, 0.8), "mu": (1 / r, 1.3)}), 0.0

    _rows_match_points(result, chain_at)


# --- commands --------------------------------------------------------------------------------

def write_chain(tmp_path, sweep_text=""):
    text = """name = "chain"
[model]
zeta = 0.0
[[model.shaft]]
elements = 1
[[model.shaft]]
elements = 1
length_ratio = 0.8
[[model.shaft]]
elements = 1
length_ratio = 1.1
[[model.joint]]
alpha = 0.4
lambda = 0.05
[[model.joint]]
alpha = 0.4
phase_deg = 90
lambda = 0.05
""" + sweep_text
    path = tmp_path / "chain.toml"
    path.write_text(text)
    return path


def test_point_uses_the_config_angles_or_sets_the_axis_joints(tmp_path):
    path = write_chain(tmp_path)
    chain = load_config(path).model.model()
    out = json.loads(run("point", path, "--omega", 1.2, "--json").output)
    assert out["joint_alpha"] == [0.4, 0.4] and out["joint_phase"][1] == pytest.approx(np.pi / 2)
    direct = floquet.analyze_point(chain.with_axis("none"), 1.2, 0.0)
    assert out["rho_max"] == pytest.approx(direct.rho_max, abs=1e-14)
    out = json.loads(run("point", path, "--omega", 1.2, "--alpha", 0.6, "--json").output)
    assert out["joint_alpha"] == [0.6, 0.6]
    text = run("point", path, "--omega", 1.2).output
    assert "joints α = 22.92°, 22.92°" in text and "max|ρ|" in text


def test_frequencies_of_a_chain(tmp_path):
    path = write_chain(tmp_path)
    out = json.loads(run("frequencies", path, "--json", "--verbose").output)
    assert len(out["frequencies"]) == 6
    assert out["derived"]["gamma"] == pytest.approx([1.0, 0.8, 1.1])
    # one material, straight joints, no yokes would be one bar of length 2.9; the yokes lower it
    text = run("frequencies", path, "--verbose").output
    assert "Chain of 3 shafts and 2 U-joints" in text


def test_phase_sweep_writes_phase_columns_and_a_labeled_chart(tmp_path):
    path = write_chain(tmp_path, '[sweep]\nomega = [0.5, 3.0, 12]\nphase_deg = [90, 180, 4]\n')
    result = run("sweep", path, "--out", tmp_path / "out", "--jobs", 1)
    assert result.exit_code == 0, result.output
    with open(tmp_path / "out" / "chain_grid.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 48 and float(rows[-1]["phase_deg"]) == pytest.approx(180.0)
    with open(tmp_path / "out" / "chain_zones.csv") as fh:
        header = next(csv.reader(fh))
        fh.seek(0)
        zones = list(csv.DictReader(fh))
    where = header.index("phase")
    assert header[where : where + 2] == ["phase", "phase_deg"]
    assert "twist3" in rows[0] and "torque2" in rows[0]
    assert header[-6:] == ["peak_twist1", "peak_twist2", "peak_torque1", "peak_twist3",
                           "peak_torque2", "response"]
    # every shaft's and joint's zone peak is the largest value of the zone's grid points
    assert zones
    for z in zones:
        inside = [r for r in rows if r["phase"] == z["phase"]
                  and float(z["omega_start"]) <= float(r["omega"]) <= float(z["omega_end"])]
        assert inside
        for key in ("twist1", "twist3", "torque1", "torque2"):
            values = [float(r[key]) for r in inside if r[key]]
            if values:
                assert float(z[f"peak_{key}"]) == max(values), key
    assert (tmp_path / "out" / "chain.png").stat().st_size > 10000


def test_orbit_point_and_sweep_report_every_shaft_and_joint(tmp_path):
    # About the exact orbit a chain's point and sweep carry its forced response as the
    # kinematic ones do (docs/theory.md §13.7): every shaft's twist and every joint's torque,
    # the orbit's own peaks (checked against tests/chain_reference.py in test_chain_forced.py).
    path = write_chain(tmp_path, '[sweep]\nomega = [1.0, 1.2, 2]\nalpha = [0.0, 0.2, 2]\n')
    out = json.loads(run("point", path, "--omega", 1.2, "--alpha", 0.2, "--about", "orbit",
                         "--json").output)
    assert out["response"] == "finite" and out["converged"]
    assert out["twist"] == out["peak_twist"] and len(out["torque"]) == 2
    assert (out["twist1"], out["torque1"]) == (out["twist"][0], out["torque"][0])
    text = run("point", path, "--omega", 1.2, "--alpha", 0.2, "--about", "orbit").output
    assert "forced response: peak twist" in text and "peak torque at joint 1" in text
    result = run("sweep", path, "--about", "orbit", "--out", tmp_path / "out", "--jobs", 1,
                 "--dpi", 20)
    assert result.exit_code == 0, result.output
    with open(tmp_path / "out" / "chain_grid.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["orbit"] for r in rows] == ["converged"] * 4
    assert all(r["response"] == "finite" for r in rows)
    # α = 0, undamped: the kinematic motion is the orbit, nothing is twisted (to round-off)
    assert all(float(r[k]) <= 1e-12 for r in rows[:2] for k in ("twist3", "torque2"))
    # the sweep continues the orbit from Ω = 1.0: the same orbit to Newton's residual
    for key, value in [(f"twist{s}", t) for s, t in enumerate(out["twist"], 1)] + \
            [(f"torque{j}", t) for j, t in enumerate(out["torque"], 1)]:
        assert float(rows[3][key]) == pytest.approx(value, rel=1e-8), key


def test_orbit_analyses_take_chains(tmp_path):
    # point/sweep --about orbit and compare use the reference shooting of ujstab/chain_exact.py
    path = write_chain(tmp_path, '[sweep]\nomega = [1.0, 1.2, 2]\nalpha = [0.0, 0.1, 2]\n')
    out = json.loads(run("point", path, "--omega", 1.05, "--alpha", 0.0, "--about", "orbit",
                         "--json").output)
    assert out["converged"] and len(out["peak_twist"]) == 3
    result = run("compare", path, "--out", tmp_path / "cmp", "--jobs", 1)
    assert result.exit_code == 0, result.output
    with open(tmp_path / "cmp" / "chain_compare.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and all(r["rho_orbit"] for r in rows)
    # at α = 0 the orbit is the kinematic motion: both analyses give the same max|ρ|
    for r in rows[:2]:
        assert float(r["rho_orbit"]) == pytest.approx(float(r["rho_kinematic"]), abs=1e-9)


def test_bundled_truck_configs_load():
    for name, degrees in (("truck_two_joint", 10), ("truck_two_joint_phasing", 15)):
        conf = load_config(f"configs/{name}.toml")
        chain = conf.model.model()
        assert chain.shafts == 3 and chain.alpha == pytest.approx((math.radians(degrees),) * 2)
        assert chain.phase == pytest.approx((0.0, math.pi / 2))
    assert load_config("configs/truck_two_joint_phasing.toml").sweep.y_name == "phase"


def test_verify_checks_a_chain_against_its_exact_equations(tmp_path):
    # without --alpha the joints keep the config's angles (here 0.1 and 0.1 rad)
    path = write_chain(tmp_path)
    path.write_text(path.read_text().replace("alpha = 0.4", "alpha = 0.1"))
    result = run("verify", path, "--omega", 1.3, "--json")
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["joint_alpha"] == [0.1, 0.1] and out["orbit"]["success"]
    assert out["agree"] is True
    assert abs(out["orbit"]["rho_max"] - out["linearized"]["rho_max"]) <= 1e-3


def test_verify_and_simulate_of_two_shafts_need_alpha():
    for command in ("verify", "simulate"):
        result = run(command, "--omega", 1.0)
        assert result.exit_code == 2 and "option '--alpha': missing" in result.output


def test_simulate_a_chain_writes_the_history_of_every_shaft(tmp_path):
    path = write_chain(tmp_path)
    result = run("simulate", path, "--omega", 1.05, "--alpha", 0.3, "--periods", 2, "--out",
                 tmp_path / "sim")
    assert result.exit_code == 0, result.output
    assert "exact max|ρ| =" in result.output
    with open(tmp_path / "sim" / "chain_sim_omega1.05_alpha0.3.csv") as fh:
        header = next(csv.reader(fh))
    assert header[2:5] == ["twist_shaft1", "twist_shaft2", "twist_shaft3"]
    assert (tmp_path / "sim" / "chain_sim_omega1.05_alpha0.3.png").stat().st_size > 10000


@pytest.mark.parametrize("where, key, says", [
    ("[model]\nmodes = [1, 1]\n", "model.modes", "[m1, …, m3]"),
    ("[[model.shaft]]\nelements = 1\nmodes = [2, 2]\n", "model.shaft[1].modes",
     "not in a shaft's table")])
def test_chain_refuses_bad_modes_in_one_line_that_says_why(tmp_path, where, key, says):
    text = write_chain(tmp_path).read_text()
    if where.startswith("[model]"):
        text = text.replace("[model]\n", where, 1)
    else:
        text = text.replace("[[model.shaft]]\nelements = 1\n", where, 1)
    path = tmp_path / "modes.toml"
    path.write_text(text)
    result = run("point", path, "--omega", 1.0)
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and f"key '{key}'" in lines[0]
    assert says in lines[0] and "Traceback" not in result.output
