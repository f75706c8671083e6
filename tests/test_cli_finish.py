"""Command-line fit and finish (issue 13): chart formats, --jobs -1, progress lines, the
version in the resolved config, labels in JSON, rpm/degree points for verify and simulate,
and whole-sentence help."""

import json
import math
import re
import tomllib

import pytest
from click.testing import CliRunner

import ujstab
from ujstab.cli import _Progress, main

SMALL = """
name = "small"
[sweep]
omega = [0.5, 3.0, 12]
alpha = [0.0, 0.9, 4]
"""
TRUCK = "configs/truck_driveshaft.toml"


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture
def small(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return path


@pytest.mark.parametrize("fmt, magic", [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_sweep_chart_formats(tmp_path, small, fmt, magic):
    result = run("sweep", small, "--out", tmp_path / "o", "--format", fmt, "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "o" / f"small.{fmt}").read_bytes().startswith(magic)
    assert not (tmp_path / "o" / "small.png").exists()


def test_dpi_sets_the_png_size_and_is_checked(tmp_path, small):
    assert run("sweep", small, "--out", tmp_path / "o", "--dpi", 50, "--jobs", 1).exit_code == 0
    head = (tmp_path / "o" / "small.png").read_bytes()[16:24]
    assert int.from_bytes(head[:4], "big") == 550  # 11 in × 50 dpi
    bad = run("sweep", small, "--out", tmp_path / "p", "--dpi", 0)
    assert bad.exit_code == 2 and "option '--dpi'" in bad.output
    assert not (tmp_path / "p").exists()


def test_every_chart_command_takes_format_and_dpi():
    for name in ("sweep", "compare", "simulate"):
        options = {o for p in main.commands[name].params for o in getattr(p, "opts", [])}
        assert {"--format", "--dpi"} <= options, name


def test_jobs_minus_one_means_all_cores(tmp_path, small):
    result = run("sweep", small, "--out", tmp_path / "o", "--jobs", -1)
    assert result.exit_code == 0, result.output
    cores = ujstab.api.jobs_count(-1)
    assert cores >= 1 and f"with {cores} job" in result.output
    assert run("sweep", small, "--out", tmp_path / "o", "--jobs", 0).exit_code == 2


def test_progress_lines_when_stderr_is_not_a_terminal(capsys):
    progress = _Progress()
    assert not progress.tty  # pytest captures stderr
    for done in range(0, 101, 3):
        progress(done, 100)
    progress(100, 100)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 11  # the first report (3 %), then every further tenth
    assert lines[0].startswith("3/100 points (3%)") and lines[1].startswith("12/100 points")
    assert lines[-1].startswith("100/100 points (100%)") and lines[-1].endswith("done")
    assert "left" in lines[5] and "\r" not in "".join(lines)


def test_progress_after_resume_counts_only_the_computed_points(capsys):
    clock = [100.0]
    progress = _Progress(clock=lambda: clock[0])
    progress.cached(60)  # --resume: 60 of 100 points came from the task cache
    progress(60, 100)
    clock[0] += 10.0
    progress(70, 100)  # 10 points computed in 10 s: the 30 left take about 30 s
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "60/100 points (60%), 0 s elapsed, from the cache"
    assert lines[1] == "70/100 points (70%), 10 s elapsed, about 30 s left"


def test_resolved_toml_records_the_version(tmp_path, small):
    assert run("sweep", small, "--out", tmp_path / "o", "--jobs", 1).exit_code == 0
    resolved = tmp_path / "o" / "small.toml"
    assert tomllib.loads(resolved.read_text())["ujstab_version"] == ujstab.__version__
    again = run("sweep", resolved, "--out", tmp_path / "again", "--jobs", 1)
    assert again.exit_code == 0, again.output  # the resolved config is still a config


def test_json_resonances_carry_labels():
    out = json.loads(run("frequencies", "--json").output)
    labels = {r["label"] for r in out["resonances"]}
    assert {"H11", "S11", "C12+1", "C12−1", "S42"} <= labels


def test_verify_in_rpm_and_degrees_equals_verify_in_omega():
    omega = ujstab.load_config(TRUCK).model.omega_from_rpm(15000)
    a = json.loads(run("verify", TRUCK, "--rpm", 15000, "--alpha-deg", 20, "--json").output)
    b = json.loads(run("verify", TRUCK, "--omega", repr(omega), "--alpha",
                       repr(math.radians(20)), "--json").output)
    assert a["linearized"]["rho_max"] == pytest.approx(b["linearized"]["rho_max"], abs=1e-12)
    assert a["speed_rpm"] == pytest.approx(15000) and a["alpha_deg"] == pytest.approx(20)
    # half a revolution at 15 000 rpm: 60 / 15000 / 2 s
    assert a["period_s"] == pytest.approx(0.002, rel=1e-12) and a["seconds"] > 0
    text = run("verify", TRUCK, "--rpm", 15000, "--alpha-deg", 20).output
    assert "15000 rpm" in text and "(20°)" in text and "2 ms" in text
    assert run("verify", "--rpm", 15000, "--alpha", 0.3).exit_code == 2  # no physical config


def test_simulate_in_rpm_reports_seconds(tmp_path):
    result = run("simulate", TRUCK, "--rpm", 15000, "--alpha-deg", 20, "--periods", 2,
                 "--out", tmp_path, "--format", "svg")
    assert result.exit_code == 0, result.output
    stem = "truck_driveshaft_sim_rpm15000_deg20"
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{stem}.csv", f"{stem}.svg"]
    header, first, *rest = (tmp_path / f"{stem}.csv").read_text().splitlines()
    assert header.split(",")[:3] == ["tau", "time_s", "revolutions"]
    last = dict(zip(header.split(","), rest[-1].split(",")))
    assert float(last["time_s"]) == pytest.approx(0.004, rel=1e-9)  # 2 periods π = 1 rev
    assert "= 0.004 s of motion" in result.output


def test_help_first_lines_are_whole_sentences():
    listing = run("--help").output.split("Commands:")[1].strip().splitlines()
    assert len(listing) == len(main.commands)
    for row in listing:
        assert row.endswith(".") and not row.endswith("..."), row
    for name, command in main.commands.items():
        first = command.help.strip().splitlines()[0]
        assert first[0].isupper() and first.endswith("."), (name, first)
        assert run(name, "--help").output.splitlines()[2].strip() == first  # not rewrapped


def test_help_listing_table_names_every_command():
    """`ujstab --help` lists commands from cli_group.SHORT_HELP without loading them: the table
    must name every registered command with the short help it declares."""
    from ujstab.cli_group import SHORT_HELP

    missing = sorted(set(main.commands) - set(SHORT_HELP))
    assert not missing, f"add {missing} with their short help to SHORT_HELP in ujstab/cli_group.py"
    assert not set(SHORT_HELP) - set(main.commands), "SHORT_HELP names a command that is gone"
    for name, command in main.commands.items():
        assert SHORT_HELP[name] == command.get_short_help_str(limit=200), \
            f"SHORT_HELP[{name!r}] in ujstab/cli_group.py must be the command's short help"


def test_top_level_help_loads_no_numerics():
    """`ujstab --help` answers without numpy (measured: ~0.15 s CPU, against ~0.4 s before),
    and `ujstab COMMAND` still finds its command."""
    import subprocess
    import sys

    code = ("import sys\nfrom ujstab.cli_group import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\nprint('LOADED', 'numpy' in sys.modules, "
            "'ujstab.cli' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert "Commands:" in out and out.strip().endswith("LOADED False False"), out
    init = run("init", "--help")
    assert init.exit_code == 0 and "template" in init.output


def test_time_left_comes_from_the_task_costs_and_the_workers(capsys):
    from ujstab.backends import LocalBackend, _Clock

    now = [0.0]

    def clock(jobs, costs):
        return _Clock(LocalBackend(jobs), costs, clock=lambda: now[0])

    # 2 workers: a small first task (cost 1) and a big one (20) start at once, then two of
    # 10. The small one takes 2 s: costs are 2 s per unit, the big one has 38 s to go, the
    # first 10 starts now (20 s) and the second after it: 40 s left
    two = clock(2, [1.0, 20.0, 10.0, 10.0])
    assert two.left() is None
    now[0] = 2.0
    two.back(0, 2.0)
    assert two.left() == pytest.approx(40.0)
    now[0] = 12.0  # 10 s later nothing came back: 30 s left
    assert two.left() == pytest.approx(30.0)
    now[0] = 60.0  # the big one is overdue (ran 60 s of a predicted 40): a quarter of that
    two.back(2, 20.0)
    two.back(3, 20.0)
    assert two.left() == pytest.approx(60.0 / 4)
    one = clock(1, [1.0, 20.0, 10.0, 10.0])  # 1 worker: one after the other
    now[0] = 14.0
    one.back(0, 2.0)
    assert one.left() == pytest.approx(80.0)
    # the progress line prints the run's estimate, not the points left at the rate so far
    times = [0.0]
    progress = _Progress(clock=lambda: times[0])
    times[0] = 2.0
    progress.left(40.0)
    progress(10, 410)
    assert capsys.readouterr().err.strip() == \
        "10/410 points (2%), 2 s elapsed, about 40 s left"


def test_progress_lines_follow_the_expected_time_and_name_the_charts(capsys):
    # compare-like run: 10 cheap kinematic tasks in the first 0.4 s, then orbit tasks for
    # 50 s, the run's estimate of the time left exact. Lines come at the first report and
    # the end of each chart and at every tenth of the time, not of the points (10 % of the
    # points is 0.2 s of this run)
    now = [0.0]
    progress = _Progress(clock=lambda: now[0], parts=("kinematic", "orbit"))
    reports = [(0.04 * k, 0, 100 * k) for k in range(1, 11)]  # (time, chart, its points done)
    reports += [(2.0, 1, 10)] + [(2.5 * j, 1, 50 * j) for j in range(2, 21)]
    for t, chart, points in reports:
        now[0] = t
        progress.left(50.0 - t)
        progress.part(chart, points, 1000)
        progress(1000 * chart + points, 2000)
    lines = capsys.readouterr().err.splitlines()
    assert lines[:3] == ["kinematic: 100/1000 points (10%), 0 s elapsed, about 50 s left",
                         "kinematic: 1000/1000 points (100%), 0 s elapsed, about 50 s left",
                         "orbit: 10/1000 points (1%), 2 s elapsed, about 48 s left"]
    assert [line.split(" elapsed")[0].split(", ")[-1] for line in lines[3:]] == \
        [f"{t} s" for t in range(5, 51, 5)]
    assert lines[-1] == "orbit: 1000/1000 points (100%), 50 s elapsed, done"


def test_compare_reports_each_chart_apart(tmp_path):
    config = tmp_path / "tiny.toml"
    config.write_text('name = "tiny"\n[sweep]\nomega = [1.5, 3.0, 8]\nalpha = [0.0, 0.6, 3]\n')
    result = CliRunner().invoke(main, ["compare", str(config), "--out", str(tmp_path / "o"),
                                       "--jobs", "1"])
    assert result.exit_code == 0, result.output
    lines = [line for line in result.stderr.splitlines() if " points (" in line]
    pattern = re.compile(r"^(kinematic|orbit): (\d+)/24 points \(\d+%\), \d+ s elapsed, "
                         r"(about .+ left|done)$")
    found = [pattern.match(line) for line in lines]
    assert all(found), lines
    charts = [m.group(1) for m in found]
    # kinematic first (its tasks go out first); each chart's first report and its end
    assert charts == sorted(charts) and charts[0] == "kinematic" and "orbit" in charts
    first = int([m.group(2) for m in found if m.group(1) == "orbit"][0])
    assert first < 24 and first % 3 == 0  # a band of columns of the 3 rows
    assert [m.group(2) for m in found if m.group(1) == "kinematic"][-1] == "24"
    assert lines[charts.index("orbit") - 1].endswith("left")  # the kinematic end: more to do
    assert lines[-1].startswith("orbit: 24/24 points (100%)") and lines[-1].endswith("done")
