"""The command line end to end, through click's CliRunner."""

import csv
import json
import struct

import pytest
from click.testing import CliRunner

from ujstab.cli import main

TABLE_I = (0.785599, 2.395108, 4.389281, 7.048023)  # MODEL.md §8


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_every_command_has_help_with_an_example():
    for name, command in main.commands.items():
        result = run(name, "--help")
        assert result.exit_code == 0, name
        assert command.help and "Example:" in command.help, f"{name} lacks help or an example"


def test_frequencies_json_is_table_one():
    out = json.loads(run("frequencies", "--json").output)
    assert out["frequencies"] == pytest.approx(TABLE_I, abs=1e-6)
    sub = [r for r in out["resonances"] if r["type"] == "subharmonic" and r["k"] == 1]
    assert [r["omega"] for r in sub] == pytest.approx(TABLE_I, abs=1e-6)
    assert set(out["resonances"][0]) == {"type", "i", "j", "k", "omega", "label"}
    assert [r["label"] for r in sub] == ["S11", "S21", "S31", "S41"]


def test_frequencies_table_prints_the_seed_values():
    text = run("frequencies").output
    for w in TABLE_I:
        assert f"{w:.6f}" in text
    assert "Ω_341" in text and "Ω_342" in text


def test_point_json():
    out = json.loads(run("point", "--omega", 0.786, "--alpha", 0.3, "--json").stdout)
    assert {"multipliers", "rho_max", "stable", "zone", "omega", "alpha", "model",
            "solver"} <= set(out)
    assert len(out["multipliers"]) == 8 and out["stable"] is False
    assert out["zone"] == "subharmonic"
    assert out["rho_max"] == pytest.approx(1.0450, abs=1e-3)  # MODEL.md §10, the §5 value


def test_point_text_reports_verdict():
    text = run("point", "--omega", 2.0, "--alpha", 0.1).output
    assert "stable" in text and "max|ρ|" in text


BAD_CONFIGS = {
    "malformed": ("[model\n", "not valid TOML"),
    "unknown": ("[model]\ngama2 = 1\n", "model.gama2"),
    "elements": ("[model]\nelements = [0, 1]\n", "model.elements"),
    "inertia": ("[model]\ngamma2 = -2.0\n", "model.gamma2"),
    "yoke": ("[model]\nlambda = -0.5\n", "model.lambda"),
    "damping": ("[model]\nzeta = -0.01\n", "model.zeta"),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIGS))
def test_bad_config_is_one_line_exit_2(tmp_path, case):
    text, needle = BAD_CONFIGS[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    result = run("point", path, "--omega", 1.0, "--alpha", 0.2)
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and str(path) in lines[0]
    assert "Traceback" not in result.output


@pytest.mark.parametrize("args", [("--alpha", 1.5708), ("--alpha", 2.0), ("--alpha", -0.1),
                                  ("--omega", 0.0)])
def test_bad_options_exit_2(args):
    base = {"--omega": 1.0, "--alpha": 0.2}
    base[args[0]] = args[1]
    result = run("point", *[x for kv in base.items() for x in kv])
    assert result.exit_code == 2 and len(result.output.strip().splitlines()) == 1
    assert "Traceback" not in result.output


SWEEP_TOML = """
name = "small"
[model]
zeta = 0.0
[sweep]
omega = [0.5, 3.0, 24]
alpha = [0.0, 0.9, 6]
"""


def png_size(path):
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_sweep_writes_five_files(tmp_path):
    conf = tmp_path / "small.toml"
    conf.write_text(SWEEP_TOML)
    out = tmp_path / "out"
    result = run("sweep", conf, "--out", out, "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["small.png", "small_grid.csv", "small_resonances.csv", "small_zones.csv", "small.toml"])
    assert png_size(out / "small.png") == (1650, 975)
    with open(out / "small_grid.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["omega", "alpha", "length_ratio", "rho_max", "stable", "zone",
                             "twist1", "twist2", "torque1", "response"]
    assert len(rows) == 24 * 6
    assert {r["zone"] for r in rows} <= {"", "harmonic", "subharmonic", "combination"}
    assert all((r["stable"] == "true") == (float(r["rho_max"]) <= 1 + 1e-6) for r in rows)
    with open(out / "small_resonances.csv") as fh:
        assert next(csv.reader(fh))[:5] == ["type", "i", "j", "k", "omega"]
    with open(out / "small_zones.csv") as fh:
        assert "omega_start" in next(csv.reader(fh))
    assert "24 × 6" in result.output and "% unstable" in result.output
    # the resolved config is itself a valid config that reproduces the sweep
    again = run("sweep", out / "small.toml", "--out", tmp_path / "again", "--jobs", 1)
    assert again.exit_code == 0
    assert (tmp_path / "again" / "small_grid.csv").read_text() == \
        (out / "small_grid.csv").read_text()


def test_sweep_results_do_not_depend_on_jobs(tmp_path):
    conf = tmp_path / "small.toml"
    conf.write_text(SWEEP_TOML.replace("zeta = 0.0", "zeta = 0.01"))
    for jobs in (1, 2):
        assert run("sweep", conf, "--out", tmp_path / f"j{jobs}", "--jobs", jobs,
                   "--grid", "30x7").exit_code == 0
    for name in ("small_grid.csv", "small_zones.csv"):
        assert (tmp_path / "j1" / name).read_bytes() == (tmp_path / "j2" / name).read_bytes()


@pytest.mark.parametrize("text, needle", [
    (SWEEP_TOML.replace('name = "small"', ""), "'name'"),
    (SWEEP_TOML.replace("alpha = [0.0, 0.9, 6]", "alpha = [0.0, 0.9, 6]\n"
                        "length_ratio = [0.5, 2, 4]"), "sweep.alpha"),
    (SWEEP_TOML.replace("[0.5, 3.0, 24]", "[0.5, 3.0, 1]"), "sweep.omega"),
    (SWEEP_TOML.replace("[0.5, 3.0, 24]", "[3.0, 0.5, 24]"), "sweep.omega"),
    (SWEEP_TOML.replace("[0.0, 0.9, 6]", "[0.0, 1.9, 6]"), "sweep.alpha"),
    ('name = "x"\n', "'sweep'"),
])
def test_bad_sweep_configs_write_nothing(tmp_path, text, needle):
    conf = tmp_path / "bad.toml"
    conf.write_text(text)
    out = tmp_path / "out"
    result = run("sweep", conf, "--out", out)
    assert result.exit_code == 2, result.output
    assert len(result.output.strip().splitlines()) == 1 and needle in result.output
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("grid", ["ten", "40x1", "40x20x3", "x20"])
def test_bad_grid_option(tmp_path, grid):
    conf = tmp_path / "small.toml"
    conf.write_text(SWEEP_TOML)
    result = run("sweep", conf, "--grid", grid, "--out", tmp_path / "o")
    assert result.exit_code == 2 and "--grid" in result.output
    assert not (tmp_path / "o").exists()


def test_grid_option_sets_the_counts(tmp_path):
    conf = tmp_path / "small.toml"
    conf.write_text(SWEEP_TOML)
    assert run("sweep", conf, "--grid", "5x3", "--out", tmp_path / "o").exit_code == 0
    assert len((tmp_path / "o" / "small_grid.csv").read_text().splitlines()) == 1 + 5 * 3


@pytest.mark.parametrize("setup, args, needle", [
    (lambda d: (d / "c.toml").write_bytes(b"\xff\xfe name"), (), "UTF-8"),
    (lambda d: (d / "c.toml").write_text(SWEEP_TOML.replace("[0.5, 3.0, 24]", "[1e-9, 3.0, 4]")),
     (), "Magnus steps"),
    (lambda d: ((d / "c.toml").write_text(SWEEP_TOML), (d / "afile").write_text("")),
     ("--out", "afile/sub"), "--out"),
    (lambda d: (d / "c.toml").write_text(SWEEP_TOML.replace('"small"', '"a\\u0000b"')),
     (), "'name'"),
    (lambda d: (d / "c.toml").write_text(SWEEP_TOML + "[plot]\norders = [1, 1]\n"), (),
     "plot.orders"),
])
def test_sweep_input_errors_before_computing(tmp_path, monkeypatch, setup, args, needle):
    monkeypatch.chdir(tmp_path)
    setup(tmp_path)
    result = run("sweep", "c.toml", *(args or ("--out", "o")))
    assert result.exit_code == 2, result.output
    assert needle in result.output and len(result.output.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_point_outside_the_solver_range_is_a_clear_error():
    result = run("point", "--omega", 1e-300, "--alpha", 0.1)
    assert result.exit_code == 2 and "Magnus steps" in result.output


def test_title_is_not_parsed_as_mathtext(tmp_path):
    conf = tmp_path / "t.toml"
    conf.write_text(SWEEP_TOML.replace('name = "small"', 'name = "t"\ntitle = "cost $x^$ here"'))
    assert run("sweep", conf, "--grid", "4x2", "--out", tmp_path / "o").exit_code == 0
