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


def test_analyses_agree_at_small_angles_and_disagree_at_large(both):
    kinematic, orbit = both
    codes, disagree = compare_classes(kinematic, orbit)
    small, large = kinematic.alpha <= 0.2 + 1e-12, kinematic.alpha >= 0.7 - 1e-12
    assert np.all(np.isin(codes[small], (0, 1))), "verdicts differ at α ≤ 0.2"
    assert np.any(np.isin(codes[large], (2, 3))), "no disagreement at α ≥ 0.7"
    # Measured on this grid: 23 of the 250 points with an orbit disagree (share 0.092; 13
    # unstable only per §5, 10 only about the orbit). Bounds: the measured counts ± 30% (a
    # shift of the exact tongues by one Ω step moves a few points). 5 points have no orbit
    # (Ω = 1.2 at α ≥ 0.6, Ω = 2.3 at α = 0.9; 8 before the adaptive continuation of
    # docs/theory.md §11.6, which also reaches (1.2, 0.3), (0.6, 0.6) and (0.6, 0.7)).
    assert 0.065 <= disagree <= 0.12, disagree
    assert 9 <= np.sum(codes == 2) <= 17 and 7 <= np.sum(codes == 3) <= 13
    assert 3 <= np.sum(orbit.failed) <= 7
    # α = 0: both are the same constant-coefficient system (docs/theory.md §6)
    np.testing.assert_allclose(orbit.rho_max[0], kinematic.rho_max[0], atol=1e-9, rtol=0)
    # α ≤ 0.2: max|ρ| within 1e-4 wherever an orbit exists (measured 3.9e-5; the gap grows
    # like α⁴, test_exact_reference.py)
    judged = small[:, None] & ~orbit.failed
    assert np.max(np.abs(orbit.rho_max - kinematic.rho_max)[judged]) <= 1e-4


def test_failed_orbits_have_no_verdict(both):
    _, orbit = both
    failed = orbit.failed
    assert failed.any(), "this grid crosses Ω = 1.2 ≈ ω2/2, where none is found at α ≥ 0.6"
    assert np.all(np.isnan(orbit.rho_max[failed]))
    assert not orbit.stable[failed].any() and not orbit.unstable[failed].any()
    assert np.all(orbit.zone[failed] == "")
    codes, _ = compare_classes(*both)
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
    with open(tmp_path / "a" / "o_grid.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[6:] == ["orbit", "twist1", "twist2", "torque1", "response"]
    # Ω = 1.2 ≈ ω2/2 (H21), where the linear response is resonant: continuation from Ω = 1.1
    # reaches large orbits (twist2 ≈ 0.9 rad at α = 0.25, beyond 1 rad at 0.35: no number).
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


def test_orbit_chart_shows_failed_points_and_says_what_it_is(both):
    from ujstab.report import chart, row_lines

    _, orbit = both
    conf = with_overrides(parse_config({"name": "c", "sweep": GRID}), about="orbit")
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


# --- A point's orbit does not depend on the points shot with it (issue 13) -------------------

def _orbit_sweep_module():
    import sys

    return sys.modules["ujstab.sweep"]  # `ujstab.sweep` is the API function


def test_an_orbit_is_the_same_bits_alone_and_in_any_batch():
    from ujstab import exact
    from ujstab.model import Model

    model = Model()
    # three points that share a step count (40) and two that do not (112, 32), Newton
    # diverging at the first: shot alone, together, and together in the reverse order
    omegas = np.array([0.7, 2.55, 2.5, 2.45, 2.4])
    alphas = np.array([0.8, 0.8, 0.6, 0.7, 0.3])
    together = exact.periodic_orbits(model, omegas, alphas)
    reverse = exact.periodic_orbits(model, omegas[::-1], alphas[::-1])[::-1]
    assert [o.steps for o in together] == [112, 40, 40, 40, 32]
    assert [o.success for o in together] == [False, True, True, True, True]
    for k, (omega, alpha) in enumerate(zip(omegas, alphas)):
        alone = exact.periodic_orbit(model, omega, alpha)
        for other in (together[k], reverse[k]):
            assert other.status == alone.status and other.iterations == alone.iterations
            assert other.initial_state.tobytes() == alone.initial_state.tobytes()
            assert other.monodromy.tobytes() == alone.monodromy.tobytes()
            assert other.multipliers.tobytes() == alone.multipliers.tobytes()
            assert repr((other.residual, other.peak_twist, other.torque1)) == \
                repr((alone.residual, alone.peak_twist, alone.torque1))


def _task_bytes(output):
    """Every array of a task's rows, as bytes."""
    out = []
    for rho, zone, steps, converged, response in output:
        out += [rho.tobytes(), zone.tobytes(), steps.tobytes(), converged.tobytes()]
        out += [response[key].tobytes() for key in sorted(response)]
    return out


def test_orbit_rows_are_the_same_bits_in_any_task_split():
    # Ω = 1.2 ≈ ω2/2: the linear start fails at both rows and the continuation from Ω = 1.1
    # runs for the two rows together, in adaptive substeps that differ between the rows
    # (measured: both converge, α = 0.3 only with substeps halved; four equal substeps
    # reached α = 0.35 only)
    from ujstab import exact, forced

    sweep = _orbit_sweep_module()
    conf = with_overrides(parse_config({"name": "c", "sweep": {"omega": [1.1, 1.3, 3],
                                                               "alpha": [0.3, 0.35, 2]}}),
                          about="orbit")
    rows, omegas = sweep.grid_rows(conf), conf.sweep.omega.values()
    together = sweep.compute_task(conf.model, conf.solver, omegas, rows)
    apart = [out for row in rows
             for out in sweep.compute_task(conf.model, conf.solver, omegas, [row])]
    assert [list(r[4]["orbit"]) for r in together] == [["converged"] * 3, ["converged"] * 3]
    assert _task_bytes(together) == _task_bytes(apart)
    # The linear start at (1.2, 0.3) does fail, so a part of the row from Ω = 1.2 on must
    # shoot Ω = 1.1 too, to continue from it as the whole row does
    model = conf.model.model(None)
    linear = forced.forced_responses(model, omegas, 0.3, conf.solver.resolution)
    start = exact.kinematic_state(model, 0.3) + linear.initial_state
    assert not exact.periodic_orbits(model, [1.2], [0.3], start[1:2], fallback=False)[0].success
    # Parts of rows (columns [first, stop)), alone or with other rows and parts, are the
    # same bits as those columns of the whole rows
    (a, r), (b, _) = rows
    for parts in ([(a, r, 1, 3)], [(a, r, 2, 3), (b, r, 0, 2)], [(a, r, 0, 1), (b, r)]):
        out = sweep.compute_task(conf.model, conf.solver, omegas, parts)
        want = [tuple(x[slice(*sweep.row_span(p, 3))] for x in whole[:4])
                + ({k: v[slice(*sweep.row_span(p, 3))] for k, v in whole[4].items()},)
                for p in parts for whole in [together[rows.index(p[:2])]]]
        assert [len(o[0]) for o in out] == [len(w[0]) for w in want]
        assert _task_bytes(out) == _task_bytes(want), parts


def test_orbit_plan_sends_a_part_of_a_row_first_and_costs_it_lower():
    sweep = _orbit_sweep_module()

    def plan(nx, ny, low=0.05):
        return sweep.plan_sweep(with_overrides(parse_config(
            {"name": "c", "sweep": {"omega": [low, 6.0, nx], "alpha": [0.0, 1.2, ny]}}),
            about="orbit"))

    big = plan(200, 21)
    (lead,), (rest, *_) = big.chunks[:2]
    first = lead[2]
    # the lead task is the largest Ω of the first row (the fewest steps), predicted to cost
    # at most _ORBIT_LEAD_SECONDS; the rest of that row starts the next task
    assert 0 < first < 200 and lead == (*big.rows[0], first, 200)
    assert rest == (*big.rows[0], 0, first)
    assert big.cost(0) <= sweep._ORBIT_LEAD_SECONDS
    assert sweep.orbit_task_cost([0.0], [big._steps(None)(0.0)]) > sweep._ORBIT_LEAD_SECONDS
    assert [len(c) for c in big.chunks] == [1, 6, 5, 5, 5]
    assert [r for c in big.chunks[1:] for r in c if len(r) == 2] == big.rows[1:]
    assert big.points(0) + big.points(1) == 200 * 6 and big.widths(1)[1:] == [200] * 5
    assert big.dispatch_order == [0, 4, 3, 2, 1]
    costs = [big.cost(i) for i in range(len(big.chunks))]
    assert costs[0] < min(costs[1:]) / 4 and costs[1:] == sorted(costs[1:])
    # a row cheap enough as a whole goes first whole
    short = plan(20, 21, low=2.0)
    assert short.chunks[0] == [short.rows[0]] and [len(c) for c in short.chunks] == [1, 5, 5, 5, 5]
    # below 20 rows a lead task would cost more than it is worth: 4 tasks as before
    assert [len(c) for c in plan(200, 19).chunks] == [5, 5, 5, 4]
    assert plan(200, 19).dispatch_order == [3, 2, 1, 0]


# CPU seconds of fig2's orbit tasks (the lead task of the first row from column 10 (200 Ω)
# or 2 (100 Ω) on, then the plan's 4 tasks), each computed alone in one process, with
# counters around the integrator (22 Dec 2026, load 2.4–6.4; CPU time does not grow with the
# load the way wall time does; benchmarks/orbit_tasks.py measures the same without the
# counters). The tasks span 1.2 s to 208 s.
MEASURED_TASK_CPU = {(200, 100): (10, [1.2, 22.8, 41.7, 93.1, 208.0]),
                     (100, 50): (2, [1.8, 11.5, 17.7, 38.9, 96.0])}


@pytest.mark.parametrize("grid", sorted(MEASURED_TASK_CPU))
def test_orbit_task_costs_follow_the_measured_cpu(grid):
    # the time left rescales the predicted costs by the measured times of the tasks back, so
    # what matters is their ratios: measured/predicted within 0.83–1.16 for these 10 tasks
    # (the model was fitted on them); the earlier model had 0.29–1.67 at 200 × 100
    from ujstab.config import load_config, with_grid

    sweep = _orbit_sweep_module()
    plan = sweep.plan_sweep(with_overrides(with_grid(load_config("configs/fig2.toml"), *grid),
                                           about="orbit"))
    (first, measured), row = MEASURED_TASK_CPU[grid], plan.rows[0]
    chunks = [[(*row, first, grid[0])], [(*row, 0, first)] + plan.chunks[1][1:]] + plan.chunks[2:]
    plan = sweep.SweepPlan(plan.config, plan.omegas, plan.rows, chunks, 1)
    ratio = np.array(measured) / [plan.cost(i) for i in range(5)]
    assert np.all((0.75 <= ratio) & (ratio <= 1.25)), ratio
    assert ratio.max() / ratio.min() <= 1.4, ratio


def test_orbit_sweep_csv_is_the_same_bytes_for_any_task_split_and_jobs(tmp_path, monkeypatch):
    from ujstab.report import write_grid_csv

    sweep = _orbit_sweep_module()
    conf = with_overrides(parse_config({"name": "s", "sweep": {"omega": [1.1, 1.3, 3],
                                                               "alpha": [0.2, 0.4, 9]}}),
                          about="orbit")
    # the plan's 4 tasks after a lead task of the first row's last Ω (the rest of that row
    # starts the next task), with 2 jobs; every row a task of its own, with 1 job
    runs = {"plan, 2 jobs": (sweep._ORBIT_TASKS, 9, 0.0, 2),
            "a row per task, 1 job": (9, 10, 2.0, 1)}
    files = {}
    for name, (tasks, lead_rows, lead_seconds, jobs) in runs.items():
        monkeypatch.setattr(sweep, "_ORBIT_TASKS", tasks)
        monkeypatch.setattr(sweep, "_ORBIT_LEAD_ROWS", lead_rows)
        monkeypatch.setattr(sweep, "_ORBIT_LEAD_SECONDS", lead_seconds)
        plan = sweep.plan_sweep(conf)
        assert [plan.widths(i) for i in range(len(plan.chunks))] == \
            {4: [[1], [2, 3, 3], [3, 3], [3, 3], [3, 3]], 9: [[3]] * 9}[tasks]
        path = tmp_path / f"{len(files)}.csv"
        write_grid_csv(sweep.run_sweep(conf, jobs=jobs), path)
        files[name] = path.read_bytes()
    # the continuation ran at Ω = 1.2 (measured: with adaptive substeps no row fails there;
    # four equal substeps failed at 2 of them)
    assert files["plan, 2 jobs"].count(b"failed") == 0
    assert len(set(files.values())) == 1, "the grid CSV depends on the task split"
