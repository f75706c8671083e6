"""The public Python API (`import ujstab`): what it offers, what it refuses, and that it gives
the same numbers and files as the modules and the command line underneath."""

import math
import os
import subprocess
import sys
from importlib import metadata

import matplotlib
import numpy as np
import pytest
from click.testing import CliRunner

import ujstab
from ujstab import config as cfg
from ujstab import floquet
from ujstab.model import Model as Dimensionless
from ujstab.resonance import natural_frequencies as module_frequencies
from ujstab.sweep import run_sweep

matplotlib.use("Agg")

TRUCK_SHAFT = {"length": 1.2, "outer_diameter": 0.09, "inner_diameter": 0.082,
               "shear_modulus": 80e9, "density": 7850}


def fresh_python(code):
    """Run ``code`` in a new interpreter (nothing imported yet) and return its stdout."""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "MPLBACKEND": "Agg"})
    return out.stdout.strip()


HEAVY = ("matplotlib", "scipy.integrate", "scipy.linalg", "joblib")


@pytest.mark.parametrize("module, heavy", [("ujstab", ("numpy",) + HEAVY),
                                           ("ujstab.cli_group", ("numpy",) + HEAVY),
                                           ("ujstab.cli", HEAVY)])
def test_import_is_light(module, heavy):
    """`import ujstab` and `ujstab --help` must not wait for the numerical modules, and the
    commands not for the heavy optional parts."""
    loaded = fresh_python(
        f"import sys, {module}; print(' '.join(m for m in {heavy!r} if m in sys.modules))")
    assert loaded == ""


def test_the_sweep_function_survives_its_submodule():
    """The submodule ujstab.sweep, loaded before the function ujstab.sweep is first looked up,
    must not take its name."""
    assert fresh_python("import ujstab\nfrom ujstab.sweep import run_sweep\n"
                        "print(callable(ujstab.sweep), ujstab.sweep.__module__)") == \
        "True ujstab.api"


def test_public_names_and_version():
    assert set(ujstab.__all__) <= set(dir(ujstab))
    for name in ujstab.__all__:
        assert getattr(ujstab, name) is not None
    assert ujstab.__version__ == metadata.version("ujstab")
    assert callable(ujstab.sweep)  # not hidden by the submodule of the same name


def test_errors_are_value_errors():
    for error in (ujstab.ArgumentError, ujstab.ConfigError, ujstab.SolverRangeError):
        assert issubclass(error, ujstab.UjstabError) and issubclass(error, ValueError)


def test_model_defaults_are_the_seed_model():
    model = ujstab.Model()
    assert model == ujstab.Model(elements=(1, 1), gamma2=1.0, mu2=1.0)
    assert model.dimensionless() == Dimensionless()
    assert model.elements == (1, 1) and model.length_ratio == 1.0
    assert not model.is_physical and model.rpm_per_omega is None
    with pytest.raises(AttributeError):
        model.zeta = 1.0
    assert "Model(" in repr(model)


def test_frequencies_and_lines_match_the_modules():
    model = ujstab.Model(elements=(2, 1), length_ratio=1.5, lam=0.1)
    inner = Dimensionless((2, 1), 1.5, 1 / 1.5, 0.1)
    assert np.array_equal(ujstab.natural_frequencies(model), module_frequencies(inner))
    assert np.array_equal(ujstab.natural_frequencies(model, alpha=0.4),
                          module_frequencies(inner, 0.4))
    lines = ujstab.resonance_lines(model, types=["subharmonic"], orders=[1])
    assert [line.omega for line in lines] == list(module_frequencies(inner))
    assert [line.label for line in lines] == ["S11", "S21", "S31", "S41", "S51", "S61"]


def test_analyze_point_matches_floquet():
    model = ujstab.Model()
    result = ujstab.analyze_point(model, 0.786, 0.3)
    direct = floquet.analyze_point(Dimensionless(), 0.786, 0.3)
    assert result.rho_max == direct.rho_max and result.zone == direct.zone == "subharmonic"
    assert ujstab.analyze_point(model, 0.786, alpha_deg=math.degrees(0.3)).rho_max == \
        pytest.approx(direct.rho_max, abs=1e-12)


def test_physical_model_takes_rpm_and_degrees():
    model = ujstab.Model.from_physical(TRUCK_SHAFT, TRUCK_SHAFT | {"length": 0.9},
                                       yoke_inertia=0.01)
    assert model.is_physical and model.length_ratio == pytest.approx(0.75)
    omega = model.omega_from_rpm(3000.0)
    assert model.rpm_from_omega(omega) == pytest.approx(3000.0)
    by_rpm = ujstab.analyze_point(model, rpm=3000, alpha_deg=20)
    by_omega = ujstab.analyze_point(model, omega, math.radians(20))
    assert by_rpm.rho_max == pytest.approx(by_omega.rho_max, abs=1e-12)


BAD_CALLS = {
    "alpha beyond π/2": (lambda m: ujstab.analyze_point(m, 0.786, 2.0), "alpha"),
    "negative omega": (lambda m: ujstab.analyze_point(m, -1.0, 0.2), "omega"),
    "NaN alpha": (lambda m: ujstab.analyze_point(m, 1.0, float("nan")), "alpha"),
    "omega missing": (lambda m: ujstab.analyze_point(m, alpha=0.2), "omega"),
    "both angles": (lambda m: ujstab.analyze_point(m, 1.0, 0.2, alpha_deg=3), "alpha_deg"),
    "rpm without shafts": (lambda m: ujstab.analyze_point(m, rpm=3000, alpha=0.1), "rpm"),
    "tiny omega": (lambda m: ujstab.analyze_point(m, 1e-5, 0.2), "omega"),
    "bad method": (lambda m: ujstab.analyze_point(m, 1.0, 0.2, method="rk4"), "method"),
    "bad tolerance": (lambda m: ujstab.analyze_point(m, 1.0, 0.2, tolerance=-1), "tolerance"),
    "negative damping": (lambda m: ujstab.Model(zeta=-1), "zeta"),
    "text yoke": (lambda m: ujstab.Model(lam="heavy"), "lam"),
    "no elements": (lambda m: ujstab.Model(elements=(0, 1)), "elements"),
    "ratios twice": (lambda m: ujstab.Model(gamma2=2, length_ratio=2), "gamma2"),
    "shaft incomplete": (lambda m: ujstab.Model.from_physical({"length": 1}, TRUCK_SHAFT),
                         'shaft1["outer_diameter"]'),
    "shaft not a mapping": (lambda m: ujstab.Model.from_physical(1.0, TRUCK_SHAFT), "shaft1"),
    "not a model": (lambda m: ujstab.natural_frequencies("seed"), "model"),
    "line type": (lambda m: ujstab.resonance_lines(m, types=["sideband"]), "types"),
    "line order": (lambda m: ujstab.resonance_lines(m, orders=[0]), "orders"),
    "line types not a list": (lambda m: ujstab.resonance_lines(m, types=3), "types"),
    "NaN alpha of the lines": (lambda m: ujstab.resonance_lines(m, alpha=math.nan), "alpha"),
    "text speed": (lambda m: ujstab.analyze_point(m, "1", 0.2), "omega"),
    "NaN axis": (lambda m: ujstab.sweep(m, omega=(math.nan, 1, 3), alpha=(0, 1, 3)),
                 "omega[0]"),
    "progress not callable": (lambda m: ujstab.sweep(m, omega=(1, 2, 3), alpha=(0, 1, 3),
                                                     progress=3), "progress"),
    "reversed axis": (lambda m: ujstab.sweep(m, omega=(1, 0.5, 3), alpha=(0, 1, 4)), "omega"),
    "axis start": (lambda m: ujstab.sweep(m, omega=(-1, 2, 3), alpha=(0, 1, 4)), "omega[0]"),
    "no y axis": (lambda m: ujstab.sweep(m, omega=(1, 2, 3)), "alpha"),
    "two y ranges": (lambda m: ujstab.sweep(m, omega=(1, 2, 3), alpha=(0, 1, 3),
                                            length_ratio=(1, 2, 3)), "alpha"),
    "no jobs": (lambda m: ujstab.sweep(m, omega=(1, 2, 3), alpha=(0, 1, 3), jobs=0), "jobs"),
    "float count": (lambda m: ujstab.sweep(m, omega=(1, 2, 3.5), alpha=(0, 1, 3)), "omega"),
    "bad name": (lambda m: ujstab.sweep(m, omega=(1, 2, 3), alpha=(0, 1, 3), name="a/b"),
                 "name"),
    "not a path": (lambda m: ujstab.load_config(3), "path"),
}


@pytest.mark.parametrize("case", BAD_CALLS)
def test_bad_arguments_name_the_argument(case):
    call, argument = BAD_CALLS[case]
    with pytest.raises(ujstab.UjstabError) as caught:
        call(ujstab.Model())
    assert isinstance(caught.value, ValueError)
    message = str(caught.value)
    assert message.startswith(f"argument '{argument}': ") and "\n" not in message, message


def test_numpy_scalars_are_accepted():
    model = ujstab.Model(elements=np.array([2, 1]), gamma2=np.float64(1.5), mu2=np.int64(2))
    assert model.elements == (2, 1) and model.parameters["mu2"] == 2.0


def test_sweep_matches_run_sweep_of_the_same_config(make_config):
    model = ujstab.Model(zeta=0.01)
    result = ujstab.sweep(model, omega=(0.5, 3.0, 14), alpha=(0.0, 1.0, 6), jobs=1)
    conf = make_config(name="sweep", model={"zeta": 0.01},
                       sweep={"omega": [0.5, 3.0, 14], "alpha": [0.0, 1.0, 6]})
    direct = run_sweep(conf, jobs=1)
    assert np.array_equal(result.rho_max, direct.rho_max)
    assert np.array_equal(result.omega, np.linspace(0.5, 3.0, 14))
    assert result.shape == (6, 14) and result.y_name == "alpha"
    assert result.unstable.any() and not result.failed.any()
    assert result.model == model and result.name == "sweep"


def test_sweep_of_a_config_with_overrides_and_all_cores():
    conf = ujstab.load_config("configs/fig4a.toml")  # Ω × l2/l1 at α = 0.4
    result = ujstab.sweep(conf, omega=(0.3, 3.0, 10), length_ratio=(0.5, 1.5, 4), alpha=0.4,
                          jobs=-1)
    assert result.y_name == "length_ratio" and result.shape == (4, 10)
    assert np.allclose(result.alpha, 0.4) and result.name == "fig4a"
    alpha_rows = ujstab.sweep(conf, omega=(0.3, 3.0, 10), alpha=(0.1, 0.5, 3), jobs=1)
    assert alpha_rows.y_name == "alpha"  # the config's l2/l1 range gave way to the α range


def test_plot_draws_into_the_callers_axes():
    from matplotlib.figure import Figure

    result = ujstab.sweep(ujstab.Model(), omega=(0.5, 3.0, 12), alpha=(0.0, 1.0, 6), jobs=1)
    fig = Figure()
    left, right = fig.subplots(1, 2)
    assert result.plot(ax=left, title="mine") is left
    assert left.collections and left.get_legend() is not None
    assert left.get_title() == "mine" and not right.collections
    assert left.get_xlim() == (0.5, 3.0)
    with pytest.raises(ujstab.ArgumentError, match="argument 'ax'"):
        result.plot(ax="left")
    with pytest.raises(ujstab.ArgumentError, match="argument 'shade'"):
        result.plot(ax=right, shade="rainbow")


def test_write_gives_the_files_of_the_cli(tmp_path):
    from ujstab.cli import main

    conf = ujstab.load_config("configs/fig2.toml")
    result = ujstab.sweep(conf, omega=(0.05, 6.0, 16), alpha=(0.0, 1.2, 8), jobs=1)
    written = result.write(tmp_path / "api")
    cli = CliRunner().invoke(main, ["sweep", "configs/fig2.toml", "--grid", "16x8", "--jobs",
                                    "1", "--out", str(tmp_path / "cli")])
    assert cli.exit_code == 0, cli.output
    names = sorted(p.name for p in written)
    assert names == sorted(p.name for p in (tmp_path / "cli").iterdir())
    for name in names:
        if not name.endswith(".png"):
            assert (tmp_path / "api" / name).read_text() == (tmp_path / "cli" / name).read_text()
    svg = result.write(tmp_path / "svg", format="svg", dpi=72)
    assert svg[0].name == "fig2.svg" and svg[0].read_text().lstrip().startswith("<?xml")
    with pytest.raises(ujstab.ArgumentError, match="argument 'format'"):
        result.write(tmp_path, format="jpg")


def test_config_round_trip_keeps_the_sweep():
    """The API rebuilds configs through their TOML form; it must change nothing."""
    for name in ("fig2", "fig4b", "truck_driveshaft", "damped"):
        conf = cfg.load_config(f"configs/{name}.toml")
        again = cfg.parse_config(conf.to_toml())
        assert again.model == conf.model and again.sweep == conf.sweep
        assert again.solver == conf.solver and again.plot == conf.plot


# --- chains of shafts and joints (docs/theory.md §13) ----------------------------------------

def test_a_two_shaft_chain_is_the_two_shaft_model():
    """The oracle of docs/theory.md §13: a chain of two shafts and one joint is the model of §5."""
    chain = ujstab.Model.chain([{"elements": 2}, {"elements": 1, "gamma": 1.3, "mu": 0.7}],
                               [{"alpha": 0.2, "lambda": 0.1}], zeta=0.01)
    model = ujstab.Model(elements=(2, 1), gamma2=1.3, mu2=0.7, lam=0.1, zeta=0.01)
    assert chain.is_chain and not chain.is_physical and chain.elements == (2, 1)
    np.testing.assert_allclose(ujstab.natural_frequencies(chain),
                               ujstab.natural_frequencies(model), rtol=1e-12)
    by_chain = ujstab.analyze_point(chain, omega=2.2, alpha=0.6)
    by_model = ujstab.analyze_point(model, omega=2.2, alpha=0.6)
    assert by_model.rho_max > 1.01  # a tongue: the check compares growth, not just |ρ| = 1
    np.testing.assert_allclose(np.sort_complex(by_chain.multipliers),
                               np.sort_complex(by_model.multipliers), atol=1e-10)
    # without alpha the joint keeps its own angle (0.2 rad)
    own = ujstab.analyze_point(chain, omega=2.4)
    assert own.alpha == 0.2
    assert own.rho_max == ujstab.analyze_point(model, omega=2.4, alpha=0.2).rho_max


def test_chain_sweeps_match_run_sweep_of_the_same_config():
    conf = ujstab.load_config("configs/truck_two_joint_phasing.toml")
    model = ujstab.Model.chain_from_physical(conf.model.to_toml()["shaft"],
                                             conf.model.to_toml()["joint"])
    assert model.is_chain and model.is_physical and model.rpm_per_omega > 0
    grid = {"speed_rpm": [8000.0, 30000.0, 6], "phase_deg": [0.0, 90.0, 3]}
    result = ujstab.sweep(conf, rpm=tuple(grid["speed_rpm"]), phase_deg=(0, 90, 3), jobs=1)
    data = conf.to_toml()
    data["sweep"] = {k: v for k, v in data["sweep"].items()
                     if k not in ("omega", "phase", "phase_deg")} | grid
    direct = run_sweep(cfg.parse_config(data), jobs=1)
    assert result.y_name == "phase" and result.shape == (3, 6)
    np.testing.assert_allclose(np.degrees(result.phase), [0, 45, 90], atol=1e-12)
    assert np.array_equal(result.rho_max, direct.rho_max)
    ratio = ujstab.sweep(model, rpm=(8000, 30000, 6), length_ratio=(0.5, 1.0, 2), jobs=1)
    assert ratio.y_name == "length_ratio" and ratio.shape == (2, 6)


CHAIN = ujstab.Model.chain([{"elements": 1}, {"gamma": 1.0}, {"gamma": 1.0}],
                           [{"alpha": 0.3}, {"alpha": 0.3, "phase": math.pi / 2}])
BAD_CHAIN_CALLS = {
    "one shaft": (lambda: ujstab.Model.chain([{"elements": 1}], []), "shafts"),
    "shafts not a list": (lambda: ujstab.Model.chain({"elements": 1}, []), "shafts"),
    "negative gamma": (lambda: ujstab.Model.chain([{}, {"gamma": -1}], [{}]),
                       'shafts[1]["gamma"]'),
    "joint angle": (lambda: ujstab.Model.chain([{}, {}], [{"alpha": 2.0}]), 'joints[0]["alpha"]'),
    "modes of two shafts": (lambda: ujstab.Model.chain([{}, {}, {}], [{}, {}], modes=[1, 1]),
                            "modes"),
    "NaN speed": (lambda: ujstab.analyze_point(CHAIN, omega=float("nan")), "omega"),
    "joint number": (lambda: ujstab.sweep(CHAIN, omega=(1, 2, 3), alpha=(0, 1, 3), joint=3),
                     "joint"),
    "phase of two shafts": (lambda: ujstab.sweep(ujstab.Model(), omega=(1, 2, 3),
                                                 phase=(0, 1, 3)), "phase"),
}


def test_chain_orbit_and_reduced_chain_through_the_api():
    # at α = 0 the exact orbit is the kinematic motion: both analyses agree (theory §13.5)
    orbit = ujstab.analyze_point(CHAIN, omega=1.0, alpha=0.0, about="orbit")
    kinematic = ujstab.analyze_point(CHAIN, omega=1.0, alpha=0.0)
    assert orbit.success and abs(orbit.rho_max - kinematic.rho_max) <= 1e-9
    # every mode kept: the reduced chain has the nodal multipliers (theory §13.6)
    shafts = [{"elements": 1}, {"gamma": 1.0}, {"gamma": 1.0}]
    joints = [{"alpha": 0.3}, {"alpha": 0.3, "phase": math.pi / 2}]
    reduced = ujstab.Model.chain(shafts, joints, modes=[9, 9, 9])
    assert reduced.dimensionless().n_free == 6
    assert ujstab.analyze_point(reduced, omega=1.7).rho_max == pytest.approx(
        ujstab.analyze_point(CHAIN, omega=1.7).rho_max, abs=1e-9)
    with pytest.raises(ujstab.ArgumentError, match="nodal mesh"):
        ujstab.analyze_point(reduced, omega=1.0, about="orbit")


@pytest.mark.parametrize("case", BAD_CHAIN_CALLS)
def test_bad_chain_arguments_name_the_argument(case):
    call, argument = BAD_CHAIN_CALLS[case]
    with pytest.raises(ujstab.ArgumentError) as caught:
        call()
    assert str(caught.value).startswith(f"argument '{argument}': "), str(caught.value)


# --- forced response (docs/theory.md §11) -----------------------------------------------------

def test_forced_response_of_a_point_and_of_a_chart_agree():
    from ujstab import forced

    truck = ujstab.load_config("configs/truck_driveshaft.toml")
    model = ujstab.api._as_model(truck)
    rpm = [6000.0, 9000.0, 12000.0]
    by_rpm = ujstab.forced_response(truck, rpm=rpm, alpha_deg=10)
    direct = forced.forced_responses(model.dimensionless(), model.omega_from_rpm(np.array(rpm)),
                                     math.radians(10))
    np.testing.assert_array_equal(by_rpm.torque1, direct.torque1)
    assert list(by_rpm.response) == ["finite"] * 3 and np.all(by_rpm.twist1 > 0)
    chart = ujstab.sweep(truck, rpm=(6000, 12000, 3), alpha_deg=(10, 20, 2), jobs=1)
    np.testing.assert_allclose(chart.torque1[0], by_rpm.torque1, rtol=1e-12)
    np.testing.assert_allclose(chart.torque1_nm[0], by_rpm.torque1 * model.torque_unit,
                               rtol=1e-12)
    assert chart.response.shape == (2, 3) and chart.orbit is None
    one = ujstab.forced_response(ujstab.Model(), 1.0, 0.3)
    assert one.twist1.shape == (1,) and ujstab.Model().torque_unit is None


def test_forced_response_of_a_chain_sets_the_joint_angles_as_analyze_point_does():
    from ujstab import chain_forced

    # α sets every joint; without it the joints keep their own angles (0.3 here)
    found = ujstab.forced_response(CHAIN, [0.8, 1.7], 0.4)
    assert found.twist.shape == (2, 3) and found.torque.shape == (2, 2)
    chain = CHAIN.dimensionless()
    direct = chain_forced.forced_responses(chain, [0.8, 1.7], 0.4)
    np.testing.assert_array_equal(found.torque, direct.torque)
    own = ujstab.forced_response(CHAIN, [0.8, 1.7])
    np.testing.assert_array_equal(own.torque,
                                  chain_forced.forced_responses(chain, [0.8, 1.7], 0.3).torque)
    assert not np.allclose(own.torque, found.torque, rtol=1e-3)


@pytest.mark.parametrize("call, argument", [
    (lambda: ujstab.forced_response(ujstab.Model(), [1.0, math.nan], 0.3), "omega"),
    (lambda: ujstab.forced_response(ujstab.Model(), [], 0.3), "omega"),
    (lambda: ujstab.forced_response(ujstab.Model(), 1.0, 2.0), "alpha"),
])
def test_bad_forced_response_arguments_name_the_argument(call, argument):
    with pytest.raises(ujstab.ArgumentError) as caught:
        call()
    assert str(caught.value).startswith(f"argument '{argument}': "), str(caught.value)
