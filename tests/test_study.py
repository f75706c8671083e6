"""`ujstab study`: one chart per varied value, a summary table and small multiples."""

import csv
import os
from pathlib import Path

import numpy as np
import pytest
from cli_runs import files, run

from ujstab.study import load_study

BASE = """name = "b"
title = "base"
[model]
length_ratio = 1.0
[sweep]
omega = [0.3, 3.0, 28]
alpha = [0.05, 1.0, 8]
"""

@pytest.fixture(scope="module")
def study_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    (root / "configs").mkdir()
    (root / "configs" / "b.toml").write_text(BASE)
    (root / "configs" / "s.toml").write_text(
        'name = "s"\ntitle = "two keys"\nbase = "b.toml"\n[vary]\n'
        'zeta = [0.0, 0.02]\nlambda = [0.0, 0.2]\n')
    result = run("study", root / "configs" / "s.toml", "--out", root / "out", "--jobs", 1)
    assert result.exit_code == 0, result.output
    return root


def test_every_combination_gets_the_usual_files(study_run):
    out = study_run / "out"
    folders = sorted(p.name for p in (out / "s").iterdir())
    assert folders == sorted(["zeta=0_lambda=0", "zeta=0_lambda=0.2", "zeta=0.02_lambda=0",
                              "zeta=0.02_lambda=0.2"])
    for folder in folders:
        names = sorted(p.name for p in (out / "s" / folder).iterdir())
        assert names == ["s.png", "s.toml", "s_grid.csv", "s_resonances.csv", "s_zones.csv"]
    assert {p.name for p in out.iterdir()} == {"s", "s_study.csv", "s_study.png",
                                               "s_study.toml"}


def test_each_chart_equals_its_own_sweep(study_run, tmp_path):
    """The written config of a variant, swept on its own, gives the same bytes."""
    folder = study_run / "out" / "s" / "zeta=0.02_lambda=0.2"
    result = run("sweep", folder / "s.toml", "--out", tmp_path, "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert files(tmp_path) == files(folder)
    text = (folder / "s.toml").read_text()
    assert "zeta = 0.02" in text and "lambda = 0.2" in text


def test_summary_table_matches_the_charts(study_run):
    out = study_run / "out"
    rows = list(csv.DictReader(open(out / "s_study.csv")))
    assert [(r["zeta"], r["lambda"]) for r in rows] == [("0", "0"), ("0", "0.2"),
                                                        ("0.02", "0"), ("0.02", "0.2")]
    for row in rows:
        grid = list(csv.DictReader(open(out / row["folder"] / "s_grid.csv")))
        unstable = [g for g in grid if g["stable"] == "false"]
        assert float(row["unstable_share"]) == pytest.approx(len(unstable) / len(grid))
        omega_min = min(float(g["omega"]) for g in unstable) if unstable else None
        assert (float(row["omega_min"]) if row["omega_min"] else None) == \
            pytest.approx(omega_min)
        zones = list(csv.DictReader(open(out / row["folder"] / "s_zones.csv")))
        s11 = [float(z["alpha"]) for z in zones if z["label"] == "S11"]
        # both files print round-trip numbers (repr), so the same float reads back exactly
        assert (float(row["S11_alpha_min"]) if row["S11_alpha_min"] else None) == \
            (min(s11) if s11 else None)
    # damping lifts the S11 tongue: it opens at a larger joint angle, or not at all
    undamped, damped = rows[0]["S11_alpha_min"], rows[2]["S11_alpha_min"]
    assert undamped and (not damped or float(damped) > float(undamped))


def test_resolved_study_runs_again_to_the_same_bytes(study_run, tmp_path):
    written = study_run / "out" / "s_study.toml"
    assert load_study(written).keys == ("zeta", "lambda")
    result = run("study", written, "--out", tmp_path, "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert files(tmp_path) == files(study_run / "out")


BAD = {  # (top-level keys, tables after the base's, the key the error must name)
    "no vary": ("", "", "vary"),
    "three keys": ("", "[vary]\nzeta = [0.0]\nnu1 = [0.0]\nnu2 = [0.0]\n", "vary"),
    "not a model key": ("", "[vary]\nomega = [1.0]\n", "vary.omega"),
    "elements": ("", "[vary]\nelements = [1, 2]\n", "vary.elements"),
    "bad value": ("", "[vary]\nzeta = [0.0, -0.1]\n", "vary.zeta"),
    "text value": ("", "[vary]\nzeta = [\"a\"]\n", "vary.zeta"),
    "twice": ("", "[vary]\nzeta = [0.01, 0.010]\n", "vary.zeta"),
    "unknown key": ("colour = 1\n", "[vary]\nzeta = [0.0]\n", "colour"),
    "missing base": ('base = "nowhere.toml"\n', "[vary]\nzeta = [0.0]\n", "base"),
    "sweep axis": ("", "[vary]\nlength_ratio = [0.5]\n", "vary.length_ratio"),
    "probe": ('probes = ["S99"]\n', "[vary]\nzeta = [0.0]\n", "probes"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_study_is_one_line_exit_2(tmp_path, case):
    top, tables, key = BAD[case]
    body = BASE.replace('name = "b"\n', "")
    if case == "sweep axis":
        body = body.replace("alpha = [0.05, 1.0, 8]", "alpha = 0.3\nlength_ratio = [0.5, 2.0, 4]")
    path = tmp_path / "bad.toml"
    path.write_text(top + body + tables)
    result = run("study", path, "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and key in lines[0], result.output
    assert not (tmp_path / "out").exists()


CHAIN = """name = "c"
title = "three shafts"
[model]
[[model.shaft]]
elements = 1
[[model.shaft]]
elements = 1
gamma = 0.8
[[model.shaft]]
elements = 1
[[model.joint]]
alpha = 0.4
[[model.joint]]
alpha = 0.4
phase_deg = 90.0
lambda = 0.1
[sweep]
omega = [0.5, 2.0, 4]
alpha = [0.3, 0.6, 2]
joint = 1
"""


@pytest.fixture(scope="module")
def chain_study(tmp_path_factory):
    """A study of a chain (docs/theory.md §13) that varies the phase of joint 2."""
    root = tmp_path_factory.mktemp("chain_study")
    (root / "c.toml").write_text(CHAIN)
    (root / "s.toml").write_text('name = "s"\nbase = "c.toml"\n[vary]\n'
                                 "joint.2.phase_deg = [90.0, 135.0]\n")
    result = run("study", root / "s.toml", "--out", root / "out", "--jobs", 1)
    assert result.exit_code == 0, result.output
    return root


def test_chain_study_varies_one_joint(chain_study, tmp_path):
    out = chain_study / "out" / "s"
    assert sorted(p.name for p in out.iterdir()) == ["joint.2.phase_deg=135",
                                                     "joint.2.phase_deg=90"]
    written = load_study(chain_study / "out" / "s_study.toml")
    assert written.keys == ("joint.2.phase_deg",)
    phases = [v.config.model.joints[1].phase for v in written.variants]
    assert phases == pytest.approx([np.pi / 2, 3 * np.pi / 4], abs=1e-15)
    assert all(v.config.model.joints[0].phase == 0.0 for v in written.variants)
    # The in-phase variant is the base chart itself; the phase error changes the chart.
    result = run("sweep", chain_study / "c.toml", "--out", tmp_path, "--jobs", 1)
    assert result.exit_code == 0, result.output
    base = (tmp_path / "c_grid.csv").read_text()
    assert (out / "joint.2.phase_deg=90" / "s_grid.csv").read_text() == base
    assert (out / "joint.2.phase_deg=135" / "s_grid.csv").read_text() != base
    rows = list(csv.DictReader(open(chain_study / "out" / "s_study.csv")))
    assert [r["joint.2.phase_deg"] for r in rows] == ["90", "135"]
    # The resolved study reads back to the same chains, bit for bit (α in rad stays in rad).
    original = load_study(chain_study / "s.toml")
    assert [v.config.model.model(None) for v in written.variants] == \
        [v.config.model.model(None) for v in original.variants]


CHAIN_BAD = {  # [vary] line -> the key the error must name
    "no such joint": ("joint.3.phase = [0.1]", "vary.joint.3.phase"),
    "not a joint key": ("joint.1.elements = [2]", "vary.joint.1.elements"),
    "two-shaft key": ("gamma2 = [0.5]", "vary.gamma2"),
    "the sweep's angle": ("joint.1.alpha = [0.1]", "vary.joint.1.alpha"),
    "shaft 1 ratio": ("shaft.1.gamma = [0.5]", "vary"),
}


@pytest.mark.parametrize("case", sorted(CHAIN_BAD))
def test_bad_chain_study_is_one_line_exit_2(tmp_path, case):
    line, key = CHAIN_BAD[case]
    (tmp_path / "c.toml").write_text(CHAIN)
    path = tmp_path / "bad.toml"
    path.write_text(f'base = "c.toml"\n[vary]\n{line}\n')
    result = run("study", path, "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and key in lines[0], result.output
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def old_study(tmp_path_factory):
    """An old study "t" on disk, and a new study file of the same name with other values."""
    root = tmp_path_factory.mktemp("two")
    (root / "b.toml").write_text(BASE.replace("28]", "12]").replace("8]", "4]"))
    for name, values in (("old", "[0.0, 0.02]"), ("new", "[0.0, 0.05]")):
        (root / f"{name}.toml").write_text(f'name = "t"\nbase = "b.toml"\n[vary]\n'
                                           f"zeta = {values}\n")
    result = run("study", root / "old.toml", "--out", root / "out", "--jobs", 1)
    assert result.exit_code == 0, result.output
    return root


def _two_studies(old_study, tmp_path):
    import shutil

    shutil.copytree(old_study, tmp_path, dirs_exist_ok=True)
    return files(tmp_path / "out")


def test_a_failed_study_commit_keeps_every_old_file_and_the_cache(old_study, tmp_path,
                                                                  monkeypatch):
    from ujstab import outputs

    old = _two_studies(old_study, tmp_path)
    out, real = tmp_path / "out", outputs.os.replace

    def flaky(src, dst):  # the last move of the commit fails: the new folder t/ is in place
        if Path(dst) == out / "t_study.toml" and Path(src).parent.name == "new":
            raise OSError(28, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(outputs.os, "replace", flaky)
    result = run("study", tmp_path / "new.toml", "--out", out, "--jobs", 1)
    monkeypatch.setattr(outputs.os, "replace", real)
    assert result.exit_code == 1, result.output
    line = result.output.strip().splitlines()[-1]
    assert line.startswith("ujstab: error: ") and "old files are unchanged" in line, line
    assert "--resume" in line, line
    now = files(out)
    assert {k: v for k, v in now.items() if not k.startswith(".t.partial/")} == old
    # the cache outlives a failed commit: --resume computes nothing again
    result = run("study", tmp_path / "new.toml", "--out", out, "--jobs", 1, "--resume")
    assert result.exit_code == 0, result.output
    assert "resuming: 4 of 4 tasks" in result.output
    assert sorted(p.name for p in out.iterdir()) == ["t", "t_study.csv", "t_study.png",
                                                    "t_study.toml"]
    assert sorted(p.name for p in (out / "t").iterdir()) == ["zeta=0", "zeta=0.05"]


def test_a_signal_during_the_study_commit_waits_for_the_whole_set(old_study, tmp_path,
                                                                  monkeypatch):
    import signal

    from ujstab import outputs

    _two_studies(old_study, tmp_path)
    out, real = tmp_path / "out", outputs.os.replace

    def interrupted(src, dst):  # Ctrl-C as the member folders are swapped in
        if Path(dst) == out / "t" and Path(src).parent.name == "new":
            os.kill(os.getpid(), signal.SIGINT)
        real(src, dst)

    monkeypatch.setattr(outputs.os, "replace", interrupted)
    result = run("study", tmp_path / "new.toml", "--out", out, "--jobs", 1)
    monkeypatch.setattr(outputs.os, "replace", real)
    assert result.exit_code == 130, result.output
    assert result.output.strip().splitlines()[-1].startswith(
        "ujstab: interrupted; it came after the outputs were complete"), result.output
    assert sorted(p.name for p in out.iterdir()) == ["t", "t_study.csv", "t_study.png",
                                                    "t_study.toml"]  # no cache, no stage
    assert sorted(p.name for p in (out / "t").iterdir()) == ["zeta=0", "zeta=0.05"]
    assert "0.05" in (out / "t_study.csv").read_text()
