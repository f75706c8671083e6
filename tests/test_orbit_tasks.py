"""Orbit charts' tasks (issue 13): a point's orbit does not depend on the points shot with it,
on the task split or on the jobs, and the plan's cost model follows the measured CPU.

Apart from tests/test_orbit_sweep.py so that the two files' orbit charts run in parallel
under `make test` (pytest-xdist distributes whole files).
"""

import numpy as np
import pytest

from ujstab import floquet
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


def test_orbit_plan_cuts_bands_of_columns_of_all_rows_and_sends_the_largest_omega_first():
    sweep = _orbit_sweep_module()

    def plan(nx, ny, low=0.05, length_ratio=False):
        sweep_table = {"omega": [low, 6.0, nx], "alpha": [0.0, 1.2, ny]}
        if length_ratio:
            sweep_table = {"omega": [low, 6.0, nx], "length_ratio": [0.5, 2.0, ny],
                           "alpha": 0.5}
        return sweep.plan_sweep(with_overrides(parse_config(
            {"name": "c", "sweep": sweep_table}), about="orbit"))

    def spans(plan):
        return [sorted({sweep.row_span(row, len(plan.omegas)) for row in chunk})
                for chunk in plan.chunks]

    big = plan(200, 21)
    # every task has every row, each once, over one band of columns; the bands tile the row
    for chunk in big.chunks:
        assert [row[:2] for row in chunk] == big.rows
    bands = [span for (span,) in spans(big)]
    assert sorted(bands) == [(a, b) for a, b in zip([0] + [b for _, b in sorted(bands)],
                                                     [b for _, b in sorted(bands)])]
    assert sorted(bands)[-1][1] == 200 and len(bands) == 1 + sweep._ORBIT_TASKS
    # the lead task is the largest Ω (the fewest steps), predicted to cost at most
    # _ORBIT_LEAD_SECONDS, one column more would not fit; the chunks run down in Ω
    lead = bands[0]
    assert lead[1] == 200 and 0 < lead[0] < 200 and big.lead == 1
    assert big.cost(0) <= sweep._ORBIT_LEAD_SECONDS
    assert sweep._band_costs(big)(lead[0] - 1, 200) > sweep._ORBIT_LEAD_SECONDS
    assert [b for _, b in bands] == sorted([b for _, b in bands], reverse=True)
    # the dispatch order sends the lead, then the band of the lowest Ω
    assert big.dispatch_order == [0, 4, 3, 2, 1] and bands[4][0] == 0
    # the bands below the lead cost about the same (the widest costs at most … the cheapest)
    costs = [big.cost(i) for i in range(1, len(big.chunks))]
    assert max(costs) <= 1.5 * min(costs)
    # the fast sum of the band costs is orbit_task_cost itself
    for i in range(len(big.chunks)):
        assert sweep._band_costs(big)(*bands[i]) == pytest.approx(big.cost(i), rel=1e-12)
    # below _ORBIT_LEAD_ROWS rows: no lead, bands only
    small = plan(200, 19)
    assert small.lead == 0 and len(small.chunks) == sweep._ORBIT_TASKS
    assert small.dispatch_order == [3, 2, 1, 0]
    # at most one band per column
    assert [len(c) for c in plan(2, 19).chunks] == [19, 19]
    # sweeps of l2/l1 have a model per row: whole rows per task, as before
    ratio = plan(200, 21, length_ratio=True)
    assert all(len(row) == 2 or row[:2] == ratio.rows[0]
               for chunk in ratio.chunks for row in chunk)


# CPU seconds of fig2's orbit tasks, the plan's bands of columns (in chunk order: the lead of
# the largest Ω, then down in Ω), each computed alone in one process by
# `benchmarks/orbit_tasks.py --grid NXxNY` (25 Dec 2026, load 0.6–0.9). The model's three
# seconds were fitted to the same tasks on the plan before this one (bands of the previous
# constants).
MEASURED_TASK_CPU = {(200, 100): ([(194, 200), (62, 194), (11, 62), (2, 11), (0, 2)],
                                  [1.1, 15.8, 20.4, 18.9, 15.6]),
                     (100, 50): ([(90, 100), (21, 90), (4, 21), (1, 4), (0, 1)],
                                 [1.0, 5.2, 7.6, 10.5, 4.9])}


@pytest.mark.parametrize("grid", sorted(MEASURED_TASK_CPU))
def test_orbit_task_costs_follow_the_measured_cpu(grid):
    # the time left rescales the predicted costs by the measured times of the tasks back, so
    # what matters is their ratios: measured/predicted 0.81–1.13 at 200 × 100 and 0.70–1.52
    # at 100 × 50 (where one band, Ω = 0.11–0.23, takes twice its neighbours); before the
    # refit the bands took 0.28–0.68 of it
    from ujstab.config import load_config, with_grid

    sweep = _orbit_sweep_module()
    plan = sweep.plan_sweep(with_overrides(with_grid(load_config("configs/fig2.toml"), *grid),
                                           about="orbit"))
    spans, measured = MEASURED_TASK_CPU[grid]
    assert [sweep.row_span(chunk[0], grid[0]) for chunk in plan.chunks] == spans
    ratio = np.array(measured) / [plan.cost(i) for i in range(len(plan.chunks))]
    assert np.all((0.65 <= ratio) & (ratio <= 1.6)), ratio
    assert ratio.max() / ratio.min() <= 2.3, ratio


def test_orbit_sweep_csv_is_the_same_bytes_for_any_task_split_and_jobs(tmp_path, monkeypatch):
    from ujstab.report import write_grid_csv

    sweep = _orbit_sweep_module()
    conf = with_overrides(parse_config({"name": "s", "sweep": {"omega": [1.1, 1.3, 5],
                                                               "alpha": [0.2, 0.4, 9]}}),
                          about="orbit")
    bands = sweep.plan_sweep

    def rows_apart(config):  # every whole row a task of its own
        plan = bands(config)
        return sweep.SweepPlan(plan.config, plan.omegas, plan.rows, [[r] for r in plan.rows])

    # two bands of columns below a lead of the last Ω, with 2 jobs; one band per column,
    # with 1 job; every whole row a task of its own, with 1 job
    runs = {"2 bands and a lead, 2 jobs": (2, 9, 0.0, bands, 2),
            "a band per column, 1 job": (5, 10, 2.0, bands, 1),
            "a row per task, 1 job": (4, 10, 2.0, rows_apart, 1)}
    files, splits = {}, set()
    for name, (tasks, lead_rows, lead_seconds, planner, jobs) in runs.items():
        monkeypatch.setattr(sweep, "_ORBIT_TASKS", tasks)
        monkeypatch.setattr(sweep, "_ORBIT_LEAD_ROWS", lead_rows)
        monkeypatch.setattr(sweep, "_ORBIT_LEAD_SECONDS", lead_seconds)
        monkeypatch.setattr(sweep, "plan_sweep", planner)
        plan = sweep.plan_sweep(conf)
        split = tuple(tuple(sorted((row[:2], sweep.row_span(row, 5)) for row in chunk))
                      for chunk in plan.chunks)
        assert sorted(len(c) for c in split) == {"2 bands and a lead, 2 jobs": [9, 9, 9],
                                                 "a band per column, 1 job": [9] * 5,
                                                 "a row per task, 1 job": [1] * 9}[name]
        splits.add(split)
        path = tmp_path / f"{len(files)}.csv"
        write_grid_csv(sweep.run_sweep(conf, jobs=jobs), path)
        files[name] = path.read_bytes()
    assert len(splits) == 3
    # the continuation along α ran at Ω = 1.2 (measured: the rows leave it without an orbit
    # at α = 0.3, 0.325 and 0.35, and the continuation reaches all three from α = 0.275)
    assert files["2 bands and a lead, 2 jobs"].count(b"failed") == 0
    assert len(set(files.values())) == 1, "the grid CSV depends on the task split"


def _seed_grid_rows(sweep):
    """test_orbit_sweep.py's 26 × 10 grid about the orbit: (config, plan, whole rows)."""
    conf = with_overrides(parse_config({"name": "s", "sweep": {"omega": [0.5, 3.0, 26],
                                                               "alpha": [0.0, 0.9, 10]}}),
                          about="orbit")
    plan = sweep.plan_sweep(conf)
    rows = sweep.whole_rows(plan, [sweep.compute_task(*plan.args(i))
                                   for i in range(len(plan.chunks))])
    return conf, plan, rows


def test_the_continuation_along_alpha_is_the_same_bytes_for_any_task_split(tmp_path,
                                                                          monkeypatch):
    # test_orbit_sweep.py's grid: its rows leave 7 points in 3 columns without an orbit
    # (Ω = 1.2 at α = 0.3, 0.5, 0.6, 0.7, 0.9; (0.6, 0.6) and (2.3, 0.9)), which the
    # continuation along α reaches after the rows are back. With 2 jobs: the plan's bands,
    # and the pass's columns dealt over 2 tasks; with 1 job: 10 bands, and all columns in
    # one pass task.
    from ujstab.report import write_grid_csv

    sweep = _orbit_sweep_module()
    conf, plan, rows = _seed_grid_rows(sweep)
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


@pytest.mark.parametrize("zeta", [0.0, 0.3])
def test_linear_starts_of_some_columns_are_the_whole_rows_bits(zeta):
    # A band of columns shoots from linear starts computed at its columns only; they must
    # be the whole row's bits. A step-count group of fewer than 8 points takes another way
    # to its commutators, and with heavy damping (ζ = 0.3 at low Ω) the group's lowest Ω
    # runs the step-doubling self-check, so the columns alone would not do.
    from ujstab import exact, forced

    sweep = _orbit_sweep_module()
    conf = parse_config({"name": "c", "model": {"zeta": zeta},
                         "sweep": {"omega": [0.2 if zeta else 0.05, 6.0, 60],
                                   "alpha": [0.0, 1.0, 2]}})
    model, omegas, alpha = conf.model.model(None), conf.sweep.omega.values(), 0.8
    omega_max, damping = floquet.model_rates(model)
    if zeta:
        assert floquet._damping_dominated(omegas[0], alpha, omega_max, damping)
    whole = exact.kinematic_state(model, alpha) + forced.forced_responses(
        model, omegas, alpha).initial_state
    bare = 0
    for columns in ([0], [1, 2], list(range(5, 9)), list(range(20, 26)), [59],
                    list(range(30, 60, 7))):
        got = sweep._linear_starts(model, omegas, alpha, columns, 1.0)
        assert got.tobytes() == whole[columns].tobytes(), columns
        alone = exact.kinematic_state(model, alpha) + forced.forced_responses(
            model, omegas[columns], alpha).initial_state
        bare += alone.tobytes() != whole[columns].tobytes()
    assert bare > 0  # the columns alone are not the row's bits: the padding matters


def test_the_continuation_along_alpha_reaches_the_same_orbits_shooting_ahead(monkeypatch):
    # A round of the continuation along α also shoots up to _ALPHA_AHEAD − 1 points above
    # a run's first from the same secant; a point counts only where the run below it in the
    # round converged. That reaches the points and orbits of one point per round
    # (test_orbit_sweep.py's grid: 7 points in 3 columns, runs of up to 3)
    sweep = _orbit_sweep_module()
    _, plan, rows = _seed_grid_rows(sweep)
    found, default = {}, sweep._ALPHA_AHEAD
    for ahead in (1, 2, default):
        monkeypatch.setattr(sweep, "_ALPHA_AHEAD", ahead)
        (task,) = sweep.alpha_step_tasks(plan, rows, 1)
        found[ahead] = {(c, j): point for c, j, point in sweep.compute_alpha_steps(*task)}
    assert len(found[1]) == 7 and found[1].keys() == found[2].keys() == found[default].keys()
    for ahead in (2, default):
        for key, point in found[ahead].items():
            assert abs(point[0][0][0]) == pytest.approx(abs(found[1][key][0][0][0]), abs=1e-8)
            assert np.allclose(point[4]["state"], found[1][key][4]["state"], atol=1e-8)


def test_a_round_along_alpha_reaches_a_point_only_above_a_reached_run(monkeypatch):
    # the bookkeeping of the rounds, with a stand-in for the shooting: in a column whose
    # rows 1–6 have no orbit, row 3 is not reached from the secant below row 1 but row 4
    # would be; row 4 must not count in that round (its run below it broke), row 3 is shot
    # again from row 2's orbit in the next round, and the run goes on from there
    from types import SimpleNamespace

    from ujstab import exact

    sweep = _orbit_sweep_module()
    conf = parse_config({"name": "s", "sweep": {"omega": [1.0, 2.0, 2],
                                                "alpha": [0.0, 0.7, 8]}})
    alphas = conf.sweep.alpha.values()
    d = 2 * conf.model.model(None).n_free
    shots = []

    def shoot(model, omegas, targets, guesses, *args, max_iterations=None, **kwargs):
        rounds = len(shots)
        shots.append([int(round(a / 0.1)) for a in targets])
        return [SimpleNamespace(success=not (rounds == 0 and round(a / 0.1) == 3),
                                initial_state=np.full(d, a)) for a in targets]

    monkeypatch.setattr(exact, "periodic_orbits", shoot)
    monkeypatch.setattr(sweep, "_orbit_row", lambda found, d: found[0].initial_state[0])
    monkeypatch.setattr(sweep, "_ALPHA_AHEAD", 4)
    states = np.full((8, d), np.nan)
    states[0] = 0.0
    status = np.array(["converged"] + ["failed"] * 6 + ["converged"])
    reached = sweep.compute_alpha_steps(conf.model, conf.solver, np.array([1.0, 2.0]),
                                        alphas, None, [(1, states, status, np.arange(8))])
    # round 1: rows 1–4 (3 fails: the run stops at 2, and 4 does not count); round 2: rows
    # 3–6 from row 2's orbit
    assert shots == [[1, 2, 3, 4], [3, 4, 5, 6]]
    assert [row for _, row, _ in reached] == [1, 2, 3, 4, 5, 6]


def test_a_band_shoots_back_past_several_failing_columns(monkeypatch):
    # the bookkeeping of the backward search, with a stand-in for the shooting: the linear
    # starts of columns 2–4 fail, every continuation step succeeds. A band of columns 4–5
    # shoots 4 and 5, then 3, 2 and 1 back (1 converges), then continues 2, 3, 4 from it, as
    # the whole row does; its own columns keep only 4 and 5
    from types import SimpleNamespace

    from ujstab import exact

    sweep = _orbit_sweep_module()
    conf = with_overrides(parse_config({"name": "s", "sweep": {"omega": [1.0, 2.0, 6],
                                                               "alpha": [0.1, 0.2, 2]}}),
                          about="orbit")
    omegas = conf.sweep.omega.values()
    column = {float(w): c for c, w in enumerate(omegas)}
    shots = []

    def shoot(model, om, al, guesses, *args, max_iterations=12, **kwargs):
        continued = np.ndim(max_iterations) == 0 and \
            max_iterations == sweep._CONTINUATION_ITERATIONS
        cols = [column[float(w)] for w in om]
        shots.append(("step" if continued else "start", cols))
        return [SimpleNamespace(success=continued or c not in (2, 3, 4), column=c,
                                initial_state=np.zeros(8)) for c in cols]

    monkeypatch.setattr(exact, "periodic_orbits", shoot)
    monkeypatch.setattr(sweep, "_linear_starts",
                        lambda model, om, alpha, cols, res: np.zeros((len(cols), 8)))
    monkeypatch.setattr(sweep, "_orbit_row", lambda found, d: [f.column for f in found])
    out = sweep.compute_orbit_rows(conf.model, conf.solver, omegas, [(0.1, None, 4, 6)])
    assert shots == [("start", [4, 5]), ("start", [3]), ("start", [2]), ("start", [1]),
                     ("step", [2]), ("step", [3]), ("step", [4])]
    assert out == [[4, 5]]
