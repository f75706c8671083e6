"""Mesh diagnostics (ujstab/mesh.py): frequency error estimates and the chart warning."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from ujstab import mesh
from ujstab.cli import main
from ujstab.model import Model
from ujstab.resonance import natural_frequencies


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize("elements", [1, 2, 4])
def test_error_estimate_matches_the_exact_bar(elements):
    """docs/theory.md §8: γ2 = μ2 = 1, λ = 0 is a fixed–free bar of length 2, ω_k = (2k−1)π/4."""
    model = Model((elements, elements))
    w = natural_frequencies(model)
    true = w / ((2 * np.arange(1, len(w) + 1) - 1) * np.pi / 4) - 1.0
    estimate = mesh.frequency_errors(model)
    assert np.all(true > 0)  # quadratic elements converge from above
    # the 4× finer reference carries 1/256 of the error once resolved; a few % otherwise
    assert estimate == pytest.approx(true, rel=0.02)


def test_seed_errors_of_modes_three_and_four():
    errors = mesh.frequency_errors(Model())
    assert errors[2] == pytest.approx(4.389281 / (5 * np.pi / 4) - 1, rel=0.01)  # 11.8 %
    assert errors[3] == pytest.approx(7.048023 / (7 * np.pi / 4) - 1, rel=0.02)  # 28.2 %


def test_frequencies_json_and_text_show_the_error():
    out = json.loads(run("frequencies", "--json").stdout)
    assert len(out["frequency_error"]) == len(out["frequencies"]) == 4
    assert out["frequency_error"][3] == pytest.approx(0.28, abs=0.01)
    text = run("frequencies").stdout
    assert "mesh error" in text and "27.9%" in text


def test_point_warns_on_unresolved_modes_and_names_a_mesh(tmp_path):
    result = run("point", "--omega", 4.0, "--alpha", 0.3)
    assert result.exit_code == 0
    lines = [l for l in result.stderr.splitlines() if l.startswith("ujstab: warning:")]
    assert len(lines) == 1
    assert "modes 2 (1.6 %), 3 (12 %), 4 (28 %)" in lines[0]
    assert "elements = [3, 3]" in lines[0]
    # the suggested mesh does resolve them
    assert np.all(np.abs(mesh.frequency_errors(Model((3, 3)))[1:4]) <= mesh.RESOLVED)


def test_no_warning_when_every_reached_mode_is_resolved(tmp_path):
    config = tmp_path / "fine.toml"
    config.write_text('name = "fine"\n[model]\nelements = [4, 4]\nzeta = 0.01\n'
                      "[sweep]\nomega = [1.5, 1.7, 3]\nalpha = [0.2, 0.4, 2]\n")
    result = run("sweep", config, "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert "warning" not in result.stderr
    # the same range with the seed's mesh reaches C12+1 whose mode 2 is 1.6 % off
    config.write_text(config.read_text().replace("[4, 4]", "[1, 1]"))
    result = run("sweep", config, "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    warnings = [l for l in result.stderr.splitlines() if l.startswith("ujstab: warning:")]
    assert len(warnings) == 1 and "modes 2 (1.6 %)" in warnings[0]


def test_reached_modes_are_subharmonic_and_sum_lines_of_order_one():
    w = np.array([1.0, 3.0, 10.0])
    assert mesh.reached_modes(w, 0.9, 1.1) == [1]  # S11
    assert mesh.reached_modes(w, 1.9, 2.1) == [1, 2]  # C12+1 at 2.0
    assert mesh.reached_modes(w, 5.6, 6.0) == []  # H31 at 5 and C23+1 at 6.5 are outside
