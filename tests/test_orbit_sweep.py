"""Charts about the exact periodic orbit (issue 8): continuation, failures, comparison.

The orbit multipliers themselves are checked against an independent DOP853 shooting in
test_exact.py; here the sweep machinery built on them.
"""

import csv
import json

import numpy as np
import pytest
from click.testing import CliRunner

from ujstab.cli import main
from ujstab.config import parse_config, with_overrides
from ujstab.report import COMPARE_CLASSES, compare_classes
from ujstab.sweep import run_sweep

# Ω ∈ [0.5, 3], α ∈ [0, 0.9] at spacing 0.1: the seed's model, undamped.
GRID = {"omega": [0.5, 3.0, 26], "alpha": [0.0, 0.9, 10]}


@pytest.fixture(scope="module")
def both():
    conf = parse_config({"name": "c", "sweep": GRID})
    return run_sweep(conf, jobs=1), run_sweep(with_overrides(conf, about="orbit"), jobs=1)


@pytest.fixture(scope="module")
def failing():
    # Ω = 1.2 ≈ ω2/2 at α = 0.6 and 0.7: neither the linear start nor a whole step from
    # Ω = 1.1 converges, and the chart has no row below α = 0.6 to continue along α from
    return run_sweep(with_overrides(parse_config(
        {"name": "c", "sweep": {"omega": [1.1, 1.3, 3], "alpha": [0.6, 0.7, 2]}}),
        about="orbit"), jobs=1)


def test_analyses_agree_at_small_angles_and_disagree_at_large(both):
    kinematic, orbit = both
    codes, disagree = compare_classes(kinematic, orbit)
    small, large = kinematic.alpha <= 0.2 + 1e-12, kinematic.alpha >= 0.7 - 1e-12
    assert np.all(np.isin(codes[small], (0, 1))), "verdicts differ at α ≤ 0.2"
    assert np.any(np.isin(codes[large], (2, 3))), "no disagreement at α ≥ 0.7"
    # Measured on this grid: 23 of the 250 points with an orbit disagree (share 0.092; 13
    # unstable only per §5, 10 only about the orbit). Bounds: the measured counts ± 30% (a
    # shift of the exact tongues by one Ω step moves a few points). Every point has an
    # orbit: the rows leave 7 without one (Ω = 1.2 at α = 0.3 and 0.5–0.9 but 0.8,
    # (0.6, 0.6) and (2.3, 0.9)), which the continuation along α of docs/theory.md §11.6
    # reaches from the rows below (the code before it, with substeps along Ω instead, left
    # 5 without an orbit: (0.6, 0.6), Ω = 1.2 at α = 0.6, 0.7 and 0.9, and (2.3, 0.9)).
    assert 0.065 <= disagree <= 0.12, disagree
    assert 9 <= np.sum(codes == 2) <= 17 and 7 <= np.sum(codes == 3) <= 13
    assert not orbit.failed.any()
    # α = 0: both are the same constant-coefficient system (docs/theory.md §6)
    np.testing.assert_allclose(orbit.rho_max[0], kinematic.rho_max[0], atol=1e-9, rtol=0)
    # α ≤ 0.2: max|ρ| within 1e-4 wherever an orbit exists (measured 3.9e-5; the gap grows
    # like α⁴, test_exact_reference.py)
    judged = small[:, None] & ~orbit.failed
    assert np.max(np.abs(orbit.rho_max - kinematic.rho_max)[judged]) <= 1e-4


def test_failed_orbits_have_no_verdict(failing):
    orbit = failing
    failed = orbit.failed
    assert failed[:, 1].all() and not failed[:, [0, 2]].any(), "Ω = 1.2 has no orbit"
    assert np.all(np.isnan(orbit.rho_max[failed]))
    assert not orbit.stable[failed].any() and not orbit.unstable[failed].any()
    assert np.all(orbit.zone[failed] == "") and np.all(orbit.orbit[failed] == "failed")
    kinematic = run_sweep(parse_config({"name": "c", "sweep": {"omega": [1.1, 1.3, 3],
                                                                "alpha": [0.6, 0.7, 2]}}),
                          jobs=1)
    codes, _ = compare_classes(kinematic, orbit)
    assert np.all(codes[failed] == COMPARE_CLASSES.index("no periodic orbit"))


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


SMALL = """
name = "o"
[sweep]
omega = [1.0, 1.4, 5]
alpha = [0.25, 0.35, 2]
"""


def test_orbit_sweep_marks_failures_in_the_grid_csv(tmp_path):
    conf = tmp_path / "o.toml"
    conf.write_text(SMALL)
    result = run("sweep", conf, "--about", "orbit", "--out", tmp_path / "a", "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert "without a periodic orbit" in result.output
    # the continuation along α, after the rows, says what it does and what it reached
    assert "1 point without an orbit: continuing along α" in result.output
    assert "continuation along α: reached 1 of 1 in" in result.output
    with open(tmp_path / "a" / "o_grid.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[6:] == ["orbit", "twist1", "twist2", "torque1", "response"]
    # Ω = 1.2 ≈ ω2/2 (H21), where the linear response is resonant: continuation reaches large
    # orbits (twist2 ≈ 0.9 rad at α = 0.25, one whole step from Ω = 1.1; beyond 1 rad at 0.35,
    # continued along α from 0.25: no number).
    failed = [r for r in rows if r["orbit"] in ("failed", "resonant")]
    assert all(r["rho_max"] == r["stable"] == r["zone"] == r["twist1"] == "" for r in failed)
    assert all(r["rho_max"] != "" for r in rows if r["orbit"] == "converged")
    at = {(r["omega"], r["alpha"]): r for r in rows}
    assert at["1.2", "0.25"]["orbit"] == "converged"
    assert 0.5 < float(at["1.2", "0.25"]["twist2"]) < 1.0
    assert at["1.2", "0.35"]["response"] == "resonant" and at["1.2", "0.35"]["twist1"] == ""
    assert at["1.2", "0.35"]["rho_max"] != ""  # the orbit's verdict stands
    # the resolved config remembers the choice
    assert 'about = "orbit"' in (tmp_path / "a" / "o.toml").read_text()
    again = run("sweep", conf, "--about", "orbit", "--out", tmp_path / "b", "--jobs", 2)
    assert again.exit_code == 0
    assert (tmp_path / "a" / "o_grid.csv").read_bytes() == \
        (tmp_path / "b" / "o_grid.csv").read_bytes()


def test_point_about_orbit_json_has_the_same_keys_plus_the_orbit(tmp_path):
    base = json.loads(run("point", "--omega", 2.55, "--alpha", 0.8, "--json").stdout)
    orbit = json.loads(run("point", "--omega", 2.55, "--alpha", 0.8, "--json",
                           "--about", "orbit").stdout)
    assert set(base) <= set(orbit)
    assert {"residual", "peak_twist"} <= set(orbit)
    assert orbit["residual"] <= 1e-10 and orbit["stable"] is False and base["stable"] is True
    assert orbit["rho_max"] == pytest.approx(1.181, abs=1e-3)  # docs/theory.md §10
    failed = json.loads(run("point", "--omega", 1.2, "--alpha", 0.3, "--json",
                            "--about", "orbit").stdout)
    assert failed["stable"] is None and failed["rho_max"] is None


def test_compare_writes_chart_and_table(tmp_path):
    conf = tmp_path / "o.toml"
    conf.write_text(SMALL)
    result = run("compare", conf, "--out", tmp_path / "c", "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert "verdicts disagree at" in result.output
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == ["o_compare.csv",
                                                                 "o_compare.png"]
    with open(tmp_path / "c" / "o_compare.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 10 and {r["class"] for r in rows} <= set(COMPARE_CLASSES)


def test_about_is_validated(tmp_path):
    conf = tmp_path / "o.toml"
    conf.write_text(SMALL + "[solver]\nabout = 'orbits'\n")
    result = run("sweep", conf, "--out", tmp_path / "x")
    assert result.exit_code == 2 and "solver.about" in result.output


def strict_json(text):
    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def test_failed_orbit_json_is_strict_json_with_nulls():
    out = strict_json(run("point", "--omega", 1.2, "--alpha", 0.3, "--json", "--about",
                          "orbit").stdout)
    assert out["converged"] is False and out["peak_twist"] == [None, None]
    verify = strict_json(run("verify", "--omega", 1.2, "--alpha", 0.3, "--json").output)
    assert verify["orbit"]["success"] is False and verify["agree"] is None


def test_orbit_chart_shows_failed_points_and_says_what_it_is(failing):
    from ujstab.report import chart, row_lines

    orbit = failing
    conf = with_overrides(parse_config({"name": "c", "sweep": {"omega": [1.1, 1.3, 3],
                                                               "alpha": [0.6, 0.7, 2]}}),
                          about="orbit")
    fig = chart(conf, orbit, row_lines(conf, orbit))
    texts = [t.get_text() for legend in fig.legends for t in legend.get_texts()]
    assert any("no periodic orbit found" in t for t in texts)
    assert any("about the exact orbit" in t for t in texts)


@pytest.mark.parametrize("args", [
    ("verify", "--omega", 1e-4, "--alpha", 0.3),
    ("point", "--omega", 1e-4, "--alpha", 0.3, "--about", "orbit"),
    ("simulate", "--omega", 2.55, "--alpha", 0.8, "--periods", 1, "--out", "/proc/ujstab-x"),
    ("frequencies", "--out", "/proc/ujstab-x"),
])
def test_out_of_range_or_unwritable_is_exit_2_before_computing(args):
    result = run(*args)
    assert result.exit_code == 2, result.output
    assert len(result.output.strip().splitlines()) == 1 and "Traceback" not in result.output


def test_init_with_an_odd_file_name_still_writes_a_valid_config(tmp_path):
    path = tmp_path / 'a"b.toml'
    assert run("init", path).exit_code == 0
    assert run("frequencies", path).exit_code == 0
