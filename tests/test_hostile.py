"""Hostile inputs and faults, by class (issue 11). Every case: one line, the documented exit
code (2 bad input, 1 failed run, 130 interrupt, 143 SIGTERM), no traceback, nothing written.

The classes: out-of-range config values, unreadable or non-config files, bad options (the
same validator as the config), accepted extremes (must run cleanly), failed runs, the init
template, option combinations, and signals/worker deaths (subprocesses, few and targeted).
"""

import csv
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
import tomli_w
from click.testing import CliRunner

from ujstab import floquet, ranges
from ujstab.cli import main
from ujstab.config import NAME_MAX_BYTES, load_config
from ujstab.errors import ParameterError, UjstabError
from ujstab.model import Model
from ujstab.outputs import OutputLock

ROOT = Path(__file__).resolve().parents[1]
SWEEP = {"omega": [0.5, 3.0, 6], "alpha": [0.0, 0.8, 3]}
SHAFT = {"length": 1.0, "outer_diameter": 0.09, "inner_diameter": 0.084,
         "shear_modulus": 80e9, "density": 7850.0}


PROGRESS = re.compile(r"(\w+: )?\d+/\d+ points")  # plain progress lines off a terminal


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def assert_one_line(result, code, *needles):
    text = result.output.strip()
    assert result.exit_code == code, text
    assert "Traceback" not in text and "Warning" not in text, text
    lines = [line for line in text.splitlines()
             if not line.startswith("ujstab: warning:") and not PROGRESS.match(line)]
    assert len(lines) == 1, text
    # one scheme (README, "Exit codes and messages"): errors begin "ujstab: error: "
    if code in (1, 2):
        assert lines[0].startswith("ujstab: error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def config_file(tmp_path, **tables):
    data = {"name": "h"}
    data.update({"sweep": SWEEP} if "sweep" not in tables else {})
    data.update(tables)
    path = tmp_path / "h.toml"
    path.write_bytes(tomli_w.dumps(data).encode())
    return path


def chain(index=None, joint=None, **changes):
    """A three-shaft chain table with ``changes`` applied to shaft ``index`` (1-based) and
    ``joint = (j, values)`` to joint j."""
    shafts = [{"elements": 1}, {"elements": 1, "gamma": 1.0, "mu": 1.0},
              {"elements": 1, "gamma": 1.0, "mu": 1.0}]
    joints = [{"alpha": 0.1}, {"alpha": 0.1, "phase": 1.5708}]
    if index is not None:
        shafts[index - 1] = {k: v for k, v in shafts[index - 1].items()
                             if not ("length_ratio" in changes and k in ("gamma", "mu"))}
        shafts[index - 1].update(changes)
    if joint is not None:
        joints[joint[0] - 1] = {**joints[joint[0] - 1], **joint[1]}
    return {"shaft": shafts, "joint": joints}


def physical(**shaft1):
    return {"shaft1": {**SHAFT, **shaft1}, "shaft2": dict(SHAFT)}


# --- 1. Config values out of their physical range: exit 2, naming the file and the key -------

BAD_VALUES = {
    "zeta 10": ({"model": {"zeta": 10.0}}, "model.zeta"),
    "zeta 1.01": ({"model": {"zeta": 1.01}}, "model.zeta"),
    "zeta nan": ({"model": {"zeta": math.nan}}, "model.zeta"),
    "lambda 1e9": ({"model": {"lambda": 1e9}}, "model.lambda"),
    "gamma2 tiny, mu2 huge": ({"model": {"gamma2": 1e-300, "mu2": 1e300}}, "model.gamma2"),
    "length_ratio 1e-300": ({"model": {"length_ratio": 1e-300}}, "model.length_ratio"),
    "length_ratio 1e300": ({"model": {"length_ratio": 1e300}}, "model.length_ratio"),
    "elements 10000": ({"model": {"elements": [10000, 1]}}, "model.elements"),
    "elements 0": ({"model": {"elements": [0, 1]}}, "model.elements"),
    "shaft length 1e300": ({"physical": physical(length=1e300)}, "physical.shaft1.length"),
    "shaft length 1e-300": ({"physical": physical(length=1e-300)}, "physical.shaft1.length"),
    "density 1e300": ({"physical": physical(density=1e300)}, "physical.shaft1.density"),
    "inner ≥ outer": ({"physical": physical(inner_diameter=0.1)},
                      "physical.shaft1.inner_diameter"),
    "Rayleigh b1 → ζ > 1": ({"physical": {**physical(), "b1": 0.5}}, "physical.b1"),
    "omega num 1e11": ({"sweep": {"omega": [0.1, 2.0, 99999999999], "alpha": [0, 1, 3]}},
                       "sweep.omega"),
    "omega stop 1e300": ({"sweep": {"omega": [0.1, 1e300, 10], "alpha": [0, 1, 3]}},
                         "sweep.omega.stop"),
    "alpha π/2": ({"sweep": {"omega": [0.1, 2.0, 5], "alpha": [0, 1.5708, 3]}},
                  "sweep.alpha.stop"),
    "alpha 1.45": ({"sweep": {"omega": [0.1, 2.0, 5], "alpha": [0, 1.45, 3]}},
                   "sweep.alpha.stop"),
    "alpha_deg 89": ({"sweep": {"omega": [0.1, 2.0, 5], "alpha_deg": [0, 89, 3]}},
                     "sweep.alpha_deg.stop"),
    "grid 5000 × 5000": ({"sweep": {"omega": [0.1, 2.0, 5000], "alpha": [0, 1, 5000]}},
                         "'sweep'"),
    "rpm beyond Ω range": ({"physical": physical(length=5.0),
                            "sweep": {"speed_rpm": [1e3, 9e6, 5], "alpha_deg": [0, 10, 3]}},
                           "sweep.speed_rpm.stop"),
    "resolution 0.01": ({"solver": {"resolution": 0.01}}, "solver.resolution"),
    "resolution 1e-300": ({"solver": {"resolution": 1e-300}}, "solver.resolution"),
    "tolerance inf": ({"solver": {"tolerance": math.inf}}, "solver.tolerance"),
    "tolerance 0": ({"solver": {"tolerance": 0.0}}, "solver.tolerance"),
    "modes negative": ({"model": {"modes": [-1, 2]}}, "model.modes"),
    "modes text": ({"model": {"modes": "many"}}, "model.modes"),
    # chains of shafts ([[model.shaft]], [[model.joint]]; docs/theory.md §13)
    "chain gamma 1e300": ({"model": chain(2, gamma=1e300)}, "model.shaft[2].gamma"),
    "chain elements 10000": ({"model": chain(1, elements=10000)}, "model.shaft[1].elements"),
    "chain length_ratio 1e-300": ({"model": chain(3, length_ratio=1e-300)},
                                  "model.shaft[3].length_ratio"),
    "chain length_ratio gives γ < 1e-3": ({"model": chain(2, length_ratio=0.03,
                                                          inertia_ratio=0.03)},
                                          "model.shaft[2].length_ratio"),
    "chain nu 1e9": ({"model": chain(1, nu=1e9)}, "model.shaft[1].nu"),
    "chain zeta 10": ({"model": {**chain(), "zeta": 10.0}}, "model.zeta"),
    "chain lambda 1e9": ({"model": chain(joint=(1, {"lambda": 1e9}))}, "model.joint[1].lambda"),
    "chain phase 1e300": ({"model": chain(joint=(2, {"phase": 1e300}))},
                          "model.joint[2].phase"),
    "chain alpha π/2": ({"model": chain(joint=(2, {"alpha": 1.5708}))},
                        "model.joint[2].alpha"),
    "chain 9 shafts": ({"model": {"shaft": [{"elements": 1}] * 9,
                                  "joint": [{"alpha": 0.1}] * 8}}, "model.shaft"),
    "chain phase axis 1e300": ({"model": chain(), "sweep": {"omega": [0.5, 3.0, 4],
                                                            "phase": [0, 1e300, 3]}},
                               "sweep.phase.stop"),
    "chain length axis gives γ < 1e-3": ({"model": chain(3, length_ratio=1.0,
                                                         inertia_ratio=0.03),
                                         "sweep": {"omega": [0.5, 3.0, 4], "shaft": 3,
                                                   "length_ratio": [0.03, 1.0, 3]}},
                                        "sweep.length_ratio"),
    "physical chain length 1e300": ({"physical": {"shaft": [dict(SHAFT, length=1e300),
                                                            dict(SHAFT)],
                                                  "joint": [{"alpha_deg": 5.0}]}},
                                    "physical.shaft[1].length"),
    "name 300 bytes": ({"name": "é" * 150}, "'name'"),
    "name newline": ({"name": "a\nb"}, "'name'"),
    "name dot": ({"name": ".hidden"}, "'name'"),
}


@pytest.mark.parametrize("case", sorted(BAD_VALUES))
def test_out_of_range_config_values(tmp_path, case):
    tables, key = BAD_VALUES[case]
    path = config_file(tmp_path, **tables)
    out = tmp_path / "out"
    result = run("sweep", path, "--out", out, "--jobs", 1)
    assert_one_line(result, 2, str(path), key)
    assert not out.exists() or not any(out.iterdir())


def test_name_limit_is_in_bytes(tmp_path):
    fits = "é" * (NAME_MAX_BYTES // 2)
    path = config_file(tmp_path, name=fits, sweep={"omega": [0.5, 1.0, 2], "alpha": [0, .1, 2]})
    out = tmp_path / "out"
    result = run("sweep", path, "--out", out, "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert (out / f"{fits}_resonances.csv").exists()


# --- 2. Files that are not configs ------------------------------------------------------------

def test_bom_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf[model]\nzeta = 0.01\n")
    assert load_config(path).model.zeta == 0.01
    assert run("frequencies", path).exit_code == 0


BAD_FILES = {
    "binary": (lambda p: p.write_bytes(bytes(range(256)) * 4), "not UTF-8"),
    "NUL": (lambda p: p.write_bytes(b"[model]\x00\n"), "NUL"),
    "huge": (lambda p: p.write_bytes(b"# " + b"x" * (1 << 20) + b"\n"), "larger than"),
    "directory": (lambda p: p.mkdir(), "directory"),
    "missing": (lambda p: None, "No such file"),
    "bad TOML": (lambda p: p.write_text("[model\n"), "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
@pytest.mark.parametrize("command", ["frequencies", "sweep"])
def test_files_that_are_not_configs(tmp_path, case, command):
    make, needle = BAD_FILES[case]
    path = tmp_path / "c.toml"
    make(path)
    assert_one_line(run(command, path, *(["--out", tmp_path / "o"] if command == "sweep"
                                         else [])), 2, needle)


def test_an_endless_stream_is_refused():
    assert_one_line(run("frequencies", "/dev/urandom"), 2, "/dev/urandom")


@pytest.mark.parametrize("args, needle", [
    (("sweep", ""), "CONFIG"), (("point", "", "--omega", 1, "--alpha", 0), "CONFIG"),
    (("sweep", ROOT / "configs" / "fig2.toml", "--out", ""), "--out"),
    (("init", ""), "PATH"),
])
def test_empty_paths_say_what_is_wrong(args, needle):
    assert_one_line(run(*args), 2, needle, "empty")


# --- 3. Options: the same validator as the config ---------------------------------------------

BAD_OPTIONS = [
    ("point", "--omega", 1, "--alpha", 0.3, "--tolerance", "inf"),
    ("point", "--omega", 1, "--alpha", 0.3, "--tolerance", "nan"),
    ("point", "--omega", 1, "--alpha", 0.3, "--tolerance", 0),
    ("point", "--omega", 1, "--alpha", 0.3, "--resolution", "1e-300"),
    ("point", "--omega", 1, "--alpha", 0.3, "--resolution", 100),
    ("point", "--omega", "1e300", "--alpha", 0.3),
    ("point", "--omega", -1, "--alpha", 0.3),
    ("point", "--omega", "abc", "--alpha", 0.3),
    ("point", "--omega", 1, "--alpha", "nan"),
    ("point", "--omega", 1, "--alpha", 1.5708),
    ("point", "--omega", 1, "--alpha-deg", 95),
    ("point", "--rpm", 1000, "--alpha", 0.1),
    ("point", "--omega", 1, "--alpha", 0.3, "--method", "rk4"),
    ("point", "--omega", 1, "--alpha", 0.3, "--bogus"),
    ("verify", "--omega", 0, "--alpha", 0.3),
    ("simulate", "--omega", 2.55, "--alpha", 0.8, "--periods", "1e9"),
    ("simulate", "--omega", 2.55, "--alpha", 0.8, "--periods", 0),
    ("simulate", "--omega", 2.55, "--alpha", 0.8, "--periods", 5001),
    ("simulate", "--omega", 0.05, "--alpha", 0.8, "--periods", 1000),  # history too long
    ("simulate", "--omega", 2.55, "--alpha", 0.8, "--perturbation", 0),
    ("simulate", "--omega", 2.55, "--alpha", 0.8, "--perturbation", 2),
    ("frequencies", "--alpha", 2),
    ("sweep",),
    ("sweep", ROOT / "configs" / "fig2.toml", "--jobs", "abc"),
    ("sweep", ROOT / "configs" / "fig2.toml", "--jobs", 0),
    ("sweep", ROOT / "configs" / "fig2.toml", "--jobs", -1000),
    ("sweep", ROOT / "configs" / "fig2.toml", "--grid", "100000x100000"),
    ("sweep", ROOT / "configs" / "fig2.toml", "--grid", "1x5"),
    ("sweep", ROOT / "configs" / "fig2.toml", "--grid", "big"),
    ("sweep", ROOT / "configs", "--out", "/tmp"),
    ("sweep", ROOT / "configs" / "fig2.toml", "--out", ROOT / "README.md"),
    ("nonsense",),
]


@pytest.mark.parametrize("args", BAD_OPTIONS, ids=lambda a: " ".join(map(str, a))[-50:])
def test_bad_options_are_one_line_exit_2(tmp_path, args):
    assert_one_line(run(*args), 2)


def test_option_and_config_refuse_the_same_values(tmp_path):
    for parameter, option, values in (("tolerance", "--tolerance", (math.inf, 0.0, 0.9)),
                                      ("resolution", "--resolution", (0.2, 1e-300, 17.0))):
        for value in values:
            with pytest.raises(ParameterError):
                ranges.check(parameter, value)
            result = run("point", "--omega", 1, "--alpha", 0.3, option, value)
            assert result.exit_code == 2
            path = config_file(tmp_path, solver={parameter: value})
            assert run("point", path, "--omega", 1, "--alpha", 0.3).exit_code == 2


def test_jobs_above_the_core_count_is_capped_with_a_warning(tmp_path):
    path = config_file(tmp_path, sweep={"omega": [0.5, 1.0, 3], "alpha": [0, 0.2, 2]})
    result = run("sweep", path, "--out", tmp_path / "o", "--jobs", os.cpu_count() + 3)
    assert result.exit_code == 0
    assert "warning: --jobs" in result.stderr and "Traceback" not in result.output


# --- 4. The library validates its arguments ---------------------------------------------------

@pytest.mark.parametrize("call, name", [
    (lambda: floquet.analyze_point(Model(), -1.0, 0.3), "omega"),
    (lambda: floquet.analyze_point(Model(), 1.0, math.nan), "alpha"),
    (lambda: floquet.analyze_point(Model(), 1.0, math.pi / 2), "alpha"),
    (lambda: floquet.analyze_point(Model(), 1.0, 0.3, tolerance=math.inf), "tolerance"),
    (lambda: floquet.analyze_point(Model(), 1.0, 0.3, resolution=0.01), "resolution"),
    (lambda: floquet.analyze_point(Model(), 1.0, 0.3, method="rk4"), "method"),
    (lambda: floquet.monodromies(Model(), [1.0, math.inf], 0.3), "omegas"),
    (lambda: Model(zeta=10.0), "zeta"),
    (lambda: Model(gamma2=-1.0), "gamma2"),
    (lambda: Model(elements=(1, 10000)), "elements"),
    (lambda: Model(elements=(1.5, 1)), "elements"),
    (lambda: Model(lam=math.nan), "lam"),
])
def test_library_entry_points_name_the_argument(call, name):
    with pytest.raises(ParameterError, match=f"'{name}'") as err:
        call()
    assert isinstance(err.value, UjstabError) and isinstance(err.value, ValueError)


@pytest.mark.parametrize("call, name", [
    (lambda api: api.Model(zeta=10.0), "zeta"),
    (lambda api: api.Model(length_ratio=1e300), "length_ratio"),
    (lambda api: api.Model(elements=(10000, 1)), "elements"),
    (lambda api: api.Model(modes=(-1, 2)), "modes"),
    (lambda api: api.Model.chain([{}, {"gamma": 1e300}], [{"alpha": 0.1}]), "shafts"),
    (lambda api: api.Model.chain([{}, {}], [{"phase": math.inf}]), "joints"),
    (lambda api: api.Model.chain([{}] * 9, [{}] * 8), "shafts"),
    (lambda api: api.analyze_point(api.Model(), 1e300, 0.3), "omega"),
    (lambda api: api.analyze_point(api.Model(), 1.0, 0.3, tolerance=math.inf), "tolerance"),
    (lambda api: api.analyze_point(api.Model(), 1.0, 0.3, resolution=1e-300), "resolution"),
    (lambda api: api.analyze_point(api.Model.chain([{}, {}], [{}]), 1.0, 2.0), "alpha"),
    (lambda api: api.sweep(api.Model(), omega=(0.1, 2.0, 99999999999), alpha=(0, 1, 3)),
     "omega"),
    (lambda api: api.sweep(api.Model(), omega=(0.1, 2.0, 5000), alpha=(0, 1, 5000)), "sweep"),
    (lambda api: api.sweep(api.Model(), omega=(0.1, 2, 4), alpha=(0, 1, 3), jobs=-1000),
     "jobs"),
])
def test_the_public_api_names_the_argument(call, name):
    """ujstab.api (``import ujstab``): the same ranges, raised as ArgumentError naming the
    argument (a UjstabError and a ValueError), before anything is computed."""
    from ujstab import api
    from ujstab.errors import ArgumentError

    with pytest.raises((ArgumentError, ParameterError)) as err:
        call(api)
    assert name in str(err.value).split(":")[0] + str(getattr(err.value, "argument", ""))
    assert isinstance(err.value, UjstabError) and isinstance(err.value, ValueError)


def test_chain_and_reduced_commands_refuse_in_one_line(tmp_path):
    """The chain and reduced-model paths of the commands give the same one-line errors."""
    path = config_file(tmp_path, model=chain(2, gamma=1e300))
    for args in (("point", path, "--omega", 1, "--alpha", 0.1), ("frequencies", path),
                 ("simulate", path, "--omega", 1, "--alpha", 0.1, "--out", tmp_path / "o"),
                 ("verify", path, "--omega", 1, "--alpha", 0.1)):
        assert_one_line(run(*args), 2, "model.shaft[2].gamma")
    good = config_file(tmp_path, model=chain())
    assert_one_line(run("point", good, "--omega", 1e300, "--alpha", 0.1), 2, "--omega")
    assert_one_line(run("point", good, "--omega", 1, "--alpha", 0.1, "--tolerance", "inf"), 2,
                    "--tolerance")
    assert_one_line(run("simulate", good, "--omega", 1, "--alpha", 0.1, "--periods", 0,
                        "--out", tmp_path / "o"), 2, "--periods")
    assert_one_line(run("converge", good, "--elements", "0,2", "--out", tmp_path / "o"), 2,
                    "--elements")
    reduced = config_file(tmp_path, model={"elements": [2, 2], "modes": [2, 2]})
    assert_one_line(run("verify", reduced, "--omega", 1, "--alpha", 0.1), 2, "model.modes")
    assert_one_line(run("converge", reduced, "--elements", "1,100", "--out", tmp_path / "o"), 2,
                    "--elements")
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


# --- 5. Extremes that are accepted must run cleanly (no warning, no crash) --------------------

@pytest.mark.parametrize("tables, args", [
    ({}, ("point", "--omega", 1000, "--alpha", 1.4, "--json")),
    ({}, ("point", "--omega", 0.05, "--alpha", 1.4, "--json")),
    ({"model": {"gamma2": 1e-3, "mu2": 1e3}}, ("frequencies", "--json")),
    ({"model": {"zeta": 1.0, "nu1": 100.0, "nu2": 100.0}},
     ("point", "--omega", 3.0, "--alpha", 0.8, "--json")),
    ({"physical": physical(length=1e-3, outer_diameter=1e-4, inner_diameter=0.0)},
     ("frequencies", "--json")),
    ({"physical": physical(length=100.0, outer_diameter=10.0, inner_diameter=0.0)},
     ("frequencies", "--json")),
])
def test_accepted_extremes_run_cleanly(tmp_path, tables, args):
    path = config_file(tmp_path, **tables)
    result = run(args[0], path, *args[1:])
    text = result.output
    assert "Traceback" not in text and "Warning" not in text
    if result.exit_code == 2:  # refused up front (e.g. the step limit): one line
        assert_one_line(result, 2)
        return
    assert result.exit_code == 0, text
    values = json.loads(result.stdout)
    numbers = [values["rho_max"]] if "rho_max" in values else values["frequencies"]
    assert all(math.isfinite(v) for v in numbers)


# --- 6. Failed runs: exit 1, one line, the old outputs untouched ------------------------------

def small_sweep(tmp_path):
    return config_file(tmp_path, name="s", sweep={"omega": [0.5, 2.0, 4], "alpha": [0, .5, 2]})


def test_a_second_sweep_of_the_same_name_is_refused(tmp_path):
    path, out = small_sweep(tmp_path), tmp_path / "out"
    out.mkdir()
    with OutputLock(out, "s"):
        assert_one_line(run("sweep", path, "--out", out, "--jobs", 1), 1, "another ujstab run",
                        f"PID {os.getpid()}")
    assert run("sweep", path, "--out", out, "--jobs", 1).exit_code == 0


def test_a_directory_in_the_way_leaves_the_old_set(tmp_path):
    path, out = small_sweep(tmp_path), tmp_path / "out"
    assert run("sweep", path, "--out", out, "--jobs", 1).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    (out / "s_zones.csv").unlink()
    (out / "s_zones.csv").mkdir()
    path.write_text(path.read_text().replace("0.5, 2.0", "0.6, 2.0"))
    result = run("sweep", path, "--out", out, "--jobs", 1)
    assert_one_line(result, 1, "in the way")
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == {k: v for k, v in before.items() if k != "s_zones.csv"}
    # no staging or lock file is left; the finished tasks are kept for --resume
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == [".s.partial"]
    assert "--resume" in result.output


def test_simulate_start_orbit_without_an_orbit_is_a_failed_run(tmp_path):
    result = run("simulate", "--omega", 1.1976, "--alpha", 0.8, "--start", "orbit",
                 "--periods", 2, "--out", tmp_path)
    assert_one_line(result, 1, "no periodic orbit")
    assert list(tmp_path.iterdir()) == []


# --- 7. init: any path gives valid TOML that runs, named as documented ------------------------

@pytest.mark.parametrize("filename, name", [("new\nline.toml", "new_line"),
                                            ("my drive line.toml", "my drive line"),
                                            ("ünï cødé.toml", "ünï cødé"),
                                            ('q"uote\\.toml', 'q"uote_')])
def test_init_any_path_gives_a_valid_named_config(tmp_path, filename, name):
    path = tmp_path / filename
    result = run("init", path)
    assert result.exit_code == 0, result.output
    assert len(result.output.strip().splitlines()) == 1
    conf = load_config(path)
    assert conf.name == name and conf.sweep is not None


# --- 8. Option combinations and honest reports ------------------------------------------------

def test_point_about_orbit_honours_dop853():
    args = ("point", "--omega", 2.55, "--alpha", 0.8, "--about", "orbit", "--json")
    rk8 = json.loads(run(*args).stdout)
    dop = json.loads(run(*args, "--method", "dop853").stdout)
    assert dop["solver"]["method"] == "dop853" and rk8["solver"]["method"] == "magnus6"
    assert dop["rho_max"] == pytest.approx(rk8["rho_max"], abs=1e-8)  # docs/theory.md §10: 1.181
    text = run(*args[:-1], "--method", "dop853").output
    assert "dop853 shooting" in text


@pytest.mark.parametrize("periods, needle", [(1, "no measured growth"), (12, "±1σ")])
def test_simulate_growth_needs_enough_periods(tmp_path, periods, needle):
    result = run("simulate", "--omega", 2.55, "--alpha", 0.8, "--start", "orbit",
                 "--periods", periods, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert needle in result.output
    assert f"{periods} period{'s' if periods > 1 else ''} " in result.output


def test_csv_coordinates_round_trip(tmp_path):
    omega = [1.0, 1.0000001, 3]  # 7 significant digits would print 1 three times
    path = config_file(tmp_path, name="p", sweep={"omega": omega, "alpha": [0.1, 0.1000001, 2]})
    assert run("sweep", path, "--out", tmp_path / "o", "--jobs", 1).exit_code == 0
    conf = load_config(path)
    rows = list(csv.DictReader(open(tmp_path / "o" / "p_grid.csv")))
    assert [float(r["omega"]) for r in rows[:3]] == list(conf.sweep.omega.values())
    assert len({(r["omega"], r["alpha"]) for r in rows}) == 6
    assert {float(r["alpha"]) for r in rows} == set(conf.sweep.alpha.values())


# --- 9. Signals and dead workers (subprocesses: the real console script) -----------------------

def start(args, tmp_path):
    """The ujstab console script in its own process group, marked for finding its children."""
    mark = uuid.uuid4().hex
    env = {**os.environ, "UJSTAB_TEST_MARK": mark}
    script = Path(sys.executable).with_name("ujstab")
    proc = subprocess.Popen([str(script), *map(str, args)], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, mark


def marked(mark):
    """PIDs and command lines of live processes whose environment carries ``mark``."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if f"UJSTAB_TEST_MARK={mark}".encode() in (entry / "environ").read_bytes():
                found[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
    return found


def wait_for_workers(proc, mark, timeout=60):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        workers = [p for p, cmd in marked(mark).items() if p != proc.pid and b"loky" in cmd
                   and b"resource_tracker" not in cmd]
        if workers:
            return workers
        time.sleep(0.1)
    pytest.fail("no worker processes started")


def finish(proc, timeout=60):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


FIG2 = ROOT / "configs" / "fig2.toml"


def _has_signal(pid, mask, signum):
    """Whether ``signum`` is in the process's signal ``mask`` of /proc/PID/status ("SigCgt",
    caught: it has a handler; "SigBlk", blocked); False once the process is gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    bits = int(next(line.split()[1] for line in status.splitlines()
                    if line.startswith(f"{mask}:")), 16)
    return bool(bits >> (signum - 1) & 1)


def _catches_sigterm(pid):
    """Whether ``pid`` has a SIGTERM handler: ujstab/__init__.py installs one as the first thing
    ujstab's code does (the interpreter itself leaves SIGTERM alone)."""
    return _has_signal(pid, "SigCgt", signal.SIGTERM)


@pytest.mark.parametrize("delay", [0.0, 0.1])
def test_ctrl_c_at_start_exits_130_in_one_line(tmp_path, delay):
    # From the first instant ujstab's code runs (then numpy and friends are being imported):
    # before it, during the interpreter's own start-up, SIGINT has its default action.
    proc, _ = start(["sweep", FIG2, "--out", tmp_path / "o"], tmp_path)
    end = time.monotonic() + 30
    while not _catches_sigterm(proc.pid) and time.monotonic() < end:
        time.sleep(0.002)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    code, out, err = finish(proc)
    assert code == 130 and "Traceback" not in err, err
    # one line; on a loaded machine the signal may land once the sweep runs (then it says
    # what is kept: "ujstab: interrupted; no task had finished"), begun alike either way
    lines = [line for line in err.strip().splitlines() if not line.startswith("ujstab: warning:")]
    assert len(lines) == 1 and re.match(r"^ujstab: interrupted(;|$)", lines[0]), err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


# Where a traceback may come from when Ctrl-C lands during start-up: the interpreter's own
# start-up (site, .pth files, the import system: docs/theory.md §14.3) and the lines of the
# console script that pip writes before ujstab's code runs: line 0 (the script not yet
# started), `import re` (line 3), `import sys` (4) and the import of ujstab/__main__.py (5).
# (Both seen on clean clones, whose first runs start slower: line 3 at 30 ms, line 0 at
# 10 ms.) Never ujstab's code, never a later line of the script.
_OWN_FRAME = re.compile(r'File "[^"]*/ujstab/[^"/]*\.py"|File "[^"]*/bin/ujstab", line (?![0-5],)')


@pytest.mark.parametrize("delays", [(0, 3, 6, 10, 15, 20, 30), (45, 60, 80, 120, 200, 300)])
def test_ctrl_c_at_any_delay_never_shows_a_traceback_of_ujstab(tmp_path, delays):
    """SIGINT 0–300 ms after the spawn: killed by the signal (before Python handles it),
    130 with one line, or (in the interpreter's start-up only) Python's own traceback."""
    for delay in delays:
        proc, _ = start(["sweep", FIG2, "--out", tmp_path / f"o{delay}", "--grid", "10x4"],
                        tmp_path)
        time.sleep(delay / 1000)
        proc.send_signal(signal.SIGINT)
        code, out, err = finish(proc)
        assert not _OWN_FRAME.search(err), (delay, err)
        lines = [line for line in err.strip().splitlines()
                 if not line.startswith("ujstab: warning:") and not PROGRESS.match(line)]
        if "Traceback" not in err:
            if code == 1 and err.strip() == "KeyboardInterrupt":
                continue  # the interpreter's window too (docs/theory.md §14.3): Python
                # compiling pip's script when the signal comes, before any line of it runs
            assert code in (-signal.SIGINT, 0, 130), (delay, code, err)
            assert code != 130 or lines == ["ujstab: interrupted"] or (
                len(lines) == 1 and lines[0].startswith("ujstab: interrupted; ")), (delay, err)


_BLOCKING_ENV = subprocess.run(["env", "--block-signal=INT", "true"],
                               capture_output=True).returncode == 0


@pytest.mark.skipif(not _BLOCKING_ENV, reason="env has no --block-signal (GNU coreutils ≥ 8.31)")
def test_ctrl_c_during_the_interpreters_start_up_with_the_signals_blocked(tmp_path):
    """Started by `env --block-signal=INT,TERM ujstab …` (README, "Ctrl-C while starting up"),
    a Ctrl-C at any time, the interpreter's own start-up included, ends in 130 and one line:
    it stays pending until ujstab/__init__.py has its handler in place and unblocks it. (The
    same delays without the blocking gave Python's traceback or a kill in 8 of 40 tries.)
    `point`, not `sweep`: a sweep's pool start unblocks the signals as a side effect
    (multiprocessing's resource tracker blocks them around its spawn, then unblocks them)."""
    script = Path(sys.executable).with_name("ujstab")
    for delay in (0, 2, 5, 10, 15, 20, 30, 45, 70):
        proc = subprocess.Popen(
            ["env", "--block-signal=INT,TERM", str(script), "point", str(FIG2), "--omega", "1",
             "--alpha", "0.3"], cwd=tmp_path,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        end = time.monotonic() + 10
        while not _has_signal(proc.pid, "SigBlk", signal.SIGINT) and time.monotonic() < end:
            pass  # env blocks the signals within a millisecond or two of the spawn
        time.sleep(delay / 1000)
        proc.send_signal(signal.SIGINT)
        code, out, err = finish(proc)
        lines = [line for line in err.strip().splitlines()
                 if not line.startswith("ujstab: warning:") and not PROGRESS.match(line)]
        assert code == 130 and "Traceback" not in err, (delay, code, err)
        assert lines == ["ujstab: interrupted"] or (
            len(lines) == 1 and lines[0].startswith("ujstab: interrupted; ")), (delay, err)


# The console script's main() with a command that first runs ``prelude`` (Python source),
# then sleeps: a stand-in for a library doing something awkward when Ctrl-C comes.
_PRELUDE_RUN = """
import sys, time
sys.argv = ["ujstab", "frequencies"]
import ujstab.__main__ as entry
from ujstab import cli_group
def command(self, *args, **kwargs):
{prelude}
    time.sleep(20)
cli_group.LazyGroup.main = command
entry.main()
"""


def _console_main_with(prelude, tmp_path):
    code = _PRELUDE_RUN.format(prelude="\n".join("    " + line for line in prelude))
    started = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=60)
    return proc.returncode, proc.stderr, time.monotonic() - started


def test_ctrl_c_inside_a_callback_that_cannot_raise_still_ends_the_run(tmp_path):
    # a weakref callback (importlib's module locks have one at every import) cannot raise:
    # Python prints the KeyboardInterrupt as "Exception ignored" and the run went on to its end
    code, err, seconds = _console_main_with([
        "import os, signal, weakref",
        "class Thing: pass",
        "thing = Thing()",
        "ref = weakref.ref(thing, lambda r: os.kill(os.getpid(), signal.SIGINT))",
        "del thing",
    ], tmp_path)
    assert (code, err.strip()) == (130, "ujstab: interrupted"), (code, err)
    assert seconds < 15  # not after the 20 s command


def test_ctrl_c_ends_at_once_although_a_thread_is_left(tmp_path):
    # an import or a pool cut short by Ctrl-C can leave a thread (or a half-made extension
    # module) that the interpreter's finalization waits for or trips over; the one line and
    # exit 130 come without it
    code, err, seconds = _console_main_with([
        "import os, signal, threading",
        "threading.Thread(target=time.sleep, args=(30,)).start()",
        "os.kill(os.getpid(), signal.SIGINT)",
    ], tmp_path)
    assert (code, err.strip()) == (130, "ujstab: interrupted"), (code, err)
    assert seconds < 15  # not after the thread's 30 s


def test_ctrl_c_that_comes_out_as_another_error_is_still_the_interrupt(monkeypatch):
    # Ctrl-C inside a C extension's initialization can surface as "ImportError:
    # initialization failed" (seen 2 times in 456 tries under load): once ujstab/__main__.py
    # saw the signal, any such error is reported as the interrupt
    import types

    from ujstab import cli

    def broken(*args, **kwargs):
        raise ImportError("initialization failed")

    monkeypatch.setattr(cli, "_mesh_warning", broken)
    result = run("point", "--omega", 1.0, "--alpha", 0.3)
    assert result.exit_code == 1 and "internal error (ImportError" in result.output
    # (not imported here: as the program, ujstab/__main__.py takes this process's signals)
    monkeypatch.setitem(sys.modules, "ujstab.__main__", types.SimpleNamespace(interrupted=True))
    result = run("point", "--omega", 1.0, "--alpha", 0.3)
    assert result.exit_code == 130 and result.output.strip() == "ujstab: interrupted"


def test_sigterm_stops_the_pool_and_writes_nothing(tmp_path):
    proc, mark = start(["sweep", FIG2, "--out", tmp_path / "o", "--grid", "400x200"], tmp_path)
    wait_for_workers(proc, mark)
    proc.send_signal(signal.SIGTERM)
    code, out, err = finish(proc)
    assert code == 143 and "Traceback" not in err, err
    # one line, begun like every other signal's ("ujstab: interrupted"), progress lines aside
    lines = [line for line in err.strip().splitlines()
             if not re.match(r"^\d+/\d+ points \(", line)
             and not line.startswith("ujstab: warning:")]
    assert len(lines) == 1 and lines[0].startswith("ujstab: terminated (SIGTERM); "), err
    # no outputs, staging directory or lock is left; only issue 15's resumable task cache
    # (OUT/.NAME.partial/, kept for --resume) may stay
    assert [p.name for p in (tmp_path / "o").iterdir()] in ([], [".fig2.partial"])
    end = time.monotonic() + 10
    while marked(mark) and time.monotonic() < end:
        time.sleep(0.2)
    assert marked(mark) == {}, "workers or resource trackers outlived the command"


def test_sigterm_whose_exception_another_error_replaced_is_still_sigterm(tmp_path, monkeypatch):
    # SIGTERM while joblib starts its pool's manager thread came out of the pool's shutdown
    # as "RuntimeError: cannot join thread before it is started": an internal error, exit 1
    # (4 in 24 tries of test_sigterm_stops_the_pool_and_writes_nothing, run 6 at a time)
    from ujstab import cli_study

    def run_plans(*args, **kwargs):
        try:
            os.kill(os.getpid(), signal.SIGTERM)  # the command's handler raises Terminated
            time.sleep(5)
        except KeyboardInterrupt:
            raise RuntimeError("cannot join thread before it is started") from None

    monkeypatch.setattr(cli_study, "run_plans", run_plans)
    result = run("sweep", FIG2, "--out", tmp_path / "o", "--grid", "8x4", "--jobs", 1)
    assert result.exit_code == 143, result.output
    assert result.output.strip().splitlines()[-1] == \
        "ujstab: terminated (SIGTERM); no task had finished", result.output
    assert not (tmp_path / "o").exists() or list((tmp_path / "o").iterdir()) == []


def test_a_killed_worker_is_one_line_exit_1(tmp_path):
    proc, mark = start(["sweep", FIG2, "--out", tmp_path / "o", "--grid", "400x200"], tmp_path)
    os.kill(wait_for_workers(proc, mark)[0], signal.SIGKILL)
    code, out, err = finish(proc)
    assert code == 1 and "Traceback" not in err, err
    lines = [line for line in err.strip().splitlines() if not line.startswith("ujstab: warning:")]
    assert len(lines) == 1 and "worker process died" in lines[0], err
    assert list((tmp_path / "o").iterdir()) == []


# --- 10. The documented ranges are the validator's --------------------------------------------

@pytest.mark.parametrize("doc", ["README.md", "docs/theory.md"])
def test_documented_ranges_are_the_table(doc):
    text = (ROOT / doc).read_text()
    for row in ranges.describe().splitlines()[2:]:
        assert row in text, f"{doc} lacks or misstates: {row}"
