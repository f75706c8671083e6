"""Orbit charts' tasks (issue 13): a point's orbit does not depend on the points shot with it,
on the task split or on the jobs, and the plan's cost model follows the measured CPU.

Apart from tests/test_orbit_sweep.py so that the two files' orbit charts run in parallel
under `make test` (pytest-xdist distributes whole files).
"""

import numpy as np
import pytest

from ujstab.config import parse_config, with_overrides

# --- A point's orbit does not depend on the points shot with it (issue 13) -------------------

def _orbit_sweep_module():
    import importlib

    # the module, not the API function `ujstab.sweep`; imported here, so that the file also
    # runs alone (sys.modules had it only after another file's test had imported it)
    return importlib.import_module("ujstab.sweep")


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


def test_points_of_different_step_counts_march_together_as_alone():
    # exact._integrate marches the points of a batch in decreasing step count, each on its own
    # mesh; a point's end state, monodromy and recorded path are the bits of the point
    # integrated alone, whatever the order of the batch and the step counts of the others
    from ujstab import exact, floquet
    from ujstab.model import Model

    model = Model()
    system = exact.exact_system(model)
    omegas = np.array([2.4, 0.7, 1.3, 2.55])
    alphas = np.array([0.3, 0.8, 0.5, 0.8])
    steps = np.array([12, 40, 12, 20])  # two equal, one shorter and one longer
    meshes = [floquet.step_mesh(a, int(s), np.pi / 2) for a, s in zip(alphas, steps)]
    mesh = np.full((4, steps.max() + 1), np.nan)
    for i, m in enumerate(meshes):
        mesh[i, : len(m)] = m
    states = np.random.default_rng(5).normal(scale=0.02, size=(4, 2 * system.n))
    end, big, path = exact._integrate(system, states, omegas, alphas, mesh,
                                      variational=True, record=True, steps=steps)
    for i in range(4):
        alone = exact._integrate(system, states[i : i + 1], omegas[i : i + 1],
                                 alphas[i : i + 1], meshes[i][None], variational=True,
                                 record=True)
        assert end[i].tobytes() == alone[0][0].tobytes()
        assert big[i].tobytes() == alone[1][0].tobytes()
        assert path[i, : steps[i] + 1].tobytes() == alone[2][0].tobytes()


def _task_bytes(output):
    """Every array of a task's rows, as bytes."""
    out = []
    for rho, zone, steps, converged, response in output:
        out += [rho.tobytes(), zone.tobytes(), steps.tobytes(), converged.tobytes()]
        out += [response[key].tobytes() for key in sorted(response)]
    return out


def _columns_of(sweep, parts, rows):
    """The columns [first, stop) of each part (a row entry) cut from its whole row's output."""
    return [tuple(x[slice(*sweep.row_span(p, len(row[0])))] for x in row[:4])
            + ({k: v[slice(*sweep.row_span(p, len(row[0])))] for k, v in row[4].items()},)
            for p, row in zip(parts, rows)]


def test_orbit_rows_are_the_same_bits_in_any_task_split():
    # Ω = 1.2 ≈ ω2/2: the linear start fails at both rows, and so does the whole step from
    # Ω = 1.1, shot for the two rows together (the continuation along α comes after the
    # tasks)
    from ujstab import exact, forced

    sweep = _orbit_sweep_module()
    conf = with_overrides(parse_config({"name": "c", "sweep": {"omega": [1.1, 1.3, 3],
                                                               "alpha": [0.3, 0.35, 2]}}),
                          about="orbit")
    rows, omegas = sweep.grid_rows(conf), conf.sweep.omega.values()
    together = sweep.compute_task(conf.model, conf.solver, omegas, rows)
    apart = [out for row in rows
             for out in sweep.compute_task(conf.model, conf.solver, omegas, [row])]
    assert [list(r[4]["orbit"]) for r in together] == [["converged", "failed", "converged"]] * 2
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
        want = _columns_of(sweep, parts, [together[rows.index(p[:2])] for p in parts])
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
    # the continuation along α ran at Ω = 1.2 (measured: the rows leave it without an orbit
    # at α = 0.3, 0.325 and 0.35, and the continuation reaches all three from α = 0.275)
    assert files["plan, 2 jobs"].count(b"failed") == 0
    assert len(set(files.values())) == 1, "the grid CSV depends on the task split"


def test_the_continuation_along_alpha_is_the_same_bytes_for_any_task_split(tmp_path,
                                                                          monkeypatch):
    # test_orbit_sweep.py's grid: its rows leave 7 points in 3 columns without an orbit
    # (Ω = 1.2 at α = 0.3, 0.5, 0.6, 0.7, 0.9; (0.6, 0.6) and (2.3, 0.9)), which the
    # continuation along α reaches after the rows are back. With 2 jobs: the plan's 4
    # tasks, and the pass's columns dealt over 2 tasks; with 1 job: a task per row, and all
    # columns in one pass task.
    from ujstab.report import write_grid_csv

    sweep = _orbit_sweep_module()
    conf = with_overrides(parse_config({"name": "s", "sweep": {"omega": [0.5, 3.0, 26],
                                                               "alpha": [0.0, 0.9, 10]}}),
                          about="orbit")
    plan = sweep.plan_sweep(conf)
    rows = sweep.whole_rows(plan, [sweep.compute_task(*plan.args(i))
                                   for i in range(len(plan.chunks))])
    assert sum(int(np.sum(r[4]["orbit"] == "failed")) for r in rows) == 7
    two = sweep.alpha_step_tasks(plan, rows, 2)
    assert len(two) == 2 and sorted(c for t in two for c, *_ in t[-1]) == [1, 7, 18]
    files = []
    for tasks, jobs in ((sweep._ORBIT_TASKS, 2), (10, 1)):
        monkeypatch.setattr(sweep, "_ORBIT_TASKS", tasks)
        result = sweep.run_sweep(conf, jobs=jobs)
        assert not result.failed.any()
        path = tmp_path / f"{jobs}.csv"
        write_grid_csv(result, path)
        files.append(path.read_bytes())
    assert files[0] == files[1], "the grid CSV depends on the task split"


def test_a_part_whose_first_point_needs_the_column_before_shoots_it():
    # Ω = 1.2 at α = 0.5 and 0.6: the linear start fails and one whole step from the orbit at
    # Ω = 1.15 reaches it (measured), so a part of the row from Ω = 1.2 on must shoot Ω = 1.15
    # too, as the whole row does, or it would leave Ω = 1.2 without an orbit
    sweep = _orbit_sweep_module()
    conf = with_overrides(parse_config({"name": "c", "sweep": {"omega": [1.15, 1.25, 3],
                                                               "alpha": [0.5, 0.6, 2]}}),
                          about="orbit")
    rows, omegas = sweep.grid_rows(conf), conf.sweep.omega.values()
    whole = sweep.compute_task(conf.model, conf.solver, omegas, rows)
    assert [list(r[4]["orbit"]) for r in whole] == [["converged"] * 3] * 2
    (a, r), (b, _) = rows
    parts = [(a, r, 1, 3), (b, r, 1, 2)]
    out = sweep.compute_task(conf.model, conf.solver, omegas, parts)
    assert _task_bytes(out) == _task_bytes(_columns_of(sweep, parts, whole))
