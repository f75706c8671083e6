"""ujstab converge: the same chart on several meshes, compared with the finest."""

import csv

import numpy as np
import pytest
from click.testing import CliRunner

from ujstab.cli import main
from ujstab.config import load_config
from ujstab.convergence import CONVERGENCE_COLUMNS, with_elements
from ujstab.sweep import run_sweep

SMALL = ('name = "cv"\n[model]\nzeta = 0.01\n[sweep]\nomega = [1.2, 3.0, 8]\n'
         "alpha = [0.4, 1.0, 4]\n")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_converge_table_matches_separate_sweeps(tmp_path):
    config = tmp_path / "cv.toml"
    config.write_text(SMALL)
    result = run("converge", config, "--elements", "1,2,3", "--out", tmp_path / "o",
                 "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["cv_convergence.csv",
                                                                 "cv_convergence.png"]
    with open(tmp_path / "o" / "cv_convergence.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == CONVERGENCE_COLUMNS and [r["elements"] for r in rows] == \
        ["1", "2", "3"]
    conf = load_config(config)
    charts = [run_sweep(with_elements(conf, e), jobs=1) for e in (1, 2, 3)]
    for row, chart in zip(rows, charts):
        assert row["modes"] == "full"
        assert float(row["unstable_share"]) == pytest.approx(chart.unstable_fraction, abs=1e-6)
        assert float(row["disagreement"]) == pytest.approx(
            np.mean(chart.unstable != charts[-1].unstable), abs=1e-6)
        assert float(row["rho_change"]) == pytest.approx(
            np.max(np.abs(chart.rho_max - charts[-1].rho_max)), rel=1e-5, abs=1e-12)
    assert float(rows[-1]["disagreement"]) == 0 and float(rows[0]["rho_change"]) > 0


def test_converge_rejects_bad_element_lists(tmp_path):
    config = tmp_path / "cv.toml"
    config.write_text(SMALL)
    for bad in ("1", "2,1", "1,x", "0,2"):
        result = run("converge", config, "--elements", bad, "--out", tmp_path / "o")
        assert result.exit_code == 2 and "--elements" in result.output, bad
        assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_converge_names_the_bases_of_auto_chosen_speed_by_speed(tmp_path):
    # modes = "auto" chooses a basis at each speed (docs/theory.md §12.3): the table shows
    # the smallest and the largest of the chart, as reduction.auto_modes chooses them
    from ujstab.model import Model
    from ujstab.reduction import auto_modes

    config = tmp_path / "cv.toml"
    config.write_text(SMALL.replace("zeta = 0.01\n", 'zeta = 0.01\nmodes = "auto"\n'))
    result = run("converge", config, "--elements", "2,4", "--out", tmp_path / "o",
                 "--jobs", 1, "--grid", "8x2")
    assert result.exit_code == 0, result.output
    with open(tmp_path / "o" / "cv_convergence.csv") as fh:
        rows = list(csv.DictReader(fh))
    low, high = auto_modes(Model((4, 4), zeta=0.01), 1.2), auto_modes(Model((4, 4), zeta=0.01), 3.0)
    assert low != high
    assert rows[1]["modes"] == f"{low[0]} {low[1]} to {high[0]} {high[1]}"
    assert f"modes {low[0]} {low[1]} to {high[0]} {high[1]}" in result.output
