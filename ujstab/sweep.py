"""Stability charts over a grid: rows of constant α (or l2/l1), Ω along each row.

A chart is planned as a list of tasks (chunks of rows, :func:`plan_sweep`), run by a backend
of ujstab/backends.py (local processes through joblib, or a Dask cluster), and assembled from
the tasks' outputs (:func:`assemble`). Each row is computed the same way whatever the chunking
or the machine, so results do not depend on the number of jobs or on where they ran.
"""

import time
import warnings
from dataclasses import dataclass

import numpy as np

from . import floquet, reduction


def shutdown_workers():
    """Stop joblib's worker processes now instead of leaving them idle for reuse.

    Called by the CLI on every exit path (also after Ctrl-C and SIGTERM), so no worker or
    resource tracker outlives the command. Harmless when no pool was started.
    """
    try:
        from joblib.externals.loky import reusable_executor
    except ImportError:  # pragma: no cover (another joblib layout)
        return
    executor = getattr(reusable_executor, "_executor", None)
    if executor is not None:
        try:
            executor.shutdown(wait=True, kill_workers=True)
        except Exception:  # pragma: no cover (already broken: nothing left to stop)
            pass



_ROWS_PER_TASK = 2  # small tasks keep both workers busy and the progress bar moving
_ORBIT_TASKS = 4  # orbit sweeps: the points of one task are shot together, so few large
# tasks (bands of columns of all rows over α, :func:`_band_plan`; else quarters of the rows) …
_ORBIT_LEAD_SECONDS = 1.0  # … after a first task sent out alone, of the largest Ω (the
# cheapest points: fewest steps per period), as many as fit in about this predicted CPU time
# (1.0–1.1 s measured on fig2's charts), so that the first progress report and
# its time left come early. Grids of fewer than _ORBIT_LEAD_ROWS rows have no lead task.
_ORBIT_LEAD_ROWS = 20

# Predicted cost of a task [CPU s on this project's machine], for the time left of the
# progress reports (run_plans rescales each kind by the measured task times). Kinematic rows
# (fig2, 100 × 50 and 200 × 100, CPU: 45 ms and 62 ms per row at α = 0, twice that at
# α = 1.2): _KINEMATIC_ROW_SECONDS + _KINEMATIC_POINT_SECONDS per point, times
# 0.46 + 0.54 / cos α. A chain's orbit point (truck_two_joint: 4.1–6.8 s): _CHAIN_ORBIT_-
# POINT_SECONDS. Orbit tasks (docs/theory.md §11.6; fitted on fig2, p = q = 1, at 200 × 100
# from the integrator's own counts): the RK integrator costs about _ORBIT_LOOP_SECONDS per
# step it takes for a batch, whatever its size, plus _ORBIT_STEP_SECONDS per step and point,
# and every point _ORBIT_POINT_SECONDS (its linear start, multipliers and peaks).
# A task's batch (in its blocks) has one group per step count, each marched for as many
# Newton iterations as its slowest point needs (about 1 + 4.1 α_max); a point takes about
# 1.4 + 2.6 α of them
# (α ≤ 0.9; 1 at α = 0). A share 0.3 (α − 0.35)² of the points (by steps) fails from its
# linear start and is continued along Ω, for about 16 point-steps and 3.2 (25 / rows)^0.6
# batch steps of its own step count (the failing rows of a column share their batch).
# The three seconds were refitted on 25 Dec 2026 to the bands of columns of fig2's orbit
# charts at 200 × 100 and 100 × 50 (10 tasks, CPU time of each alone; the other constants
# are the fit of the code before 25 Dec 2026, whose continuation along Ω in substeps is gone:
# the continuation along α after the tasks, docs/theory.md §11.6, is in no task's cost).
_KINEMATIC_ROW_SECONDS = 0.028
_KINEMATIC_POINT_SECONDS = 1.7e-4
_CHAIN_ORBIT_POINT_SECONDS = 5.0
_ORBIT_LOOP_SECONDS = 4.1e-4
_ORBIT_STEP_SECONDS = 1.17e-5
_ORBIT_POINT_SECONDS = 1.0e-4
_ORBIT_GROUP_ITERATIONS = (1.0, 4.1)  # 1 + 4.1 α_max
_ORBIT_POINT_ITERATIONS = (1.4, 2.6, 0.9)  # 1.4 + 2.6 min(α, 0.9)
_ORBIT_FAILING = (0.3, 0.35)  # 0.3 max(0, α − 0.35)²
_ORBIT_CONTINUATION = (3.2, 0.6, 16.0)  # 3.2 (25 / rows)^0.6 batch steps, 16 point-steps


@dataclass(frozen=True)
class SweepResult:
    """A computed stability chart.

    omega : (nx,) dimensionless speeds Ω (x axis). [-]
    y_name : "alpha", "length_ratio" or (chains) "phase" — what the rows vary.
    alpha, length_ratio : (ny,) value of each row. [rad], [-]
    multipliers : (ny, nx, 2n) complex, sorted by decreasing modulus. [-]
    rho_max : (ny, nx) largest multiplier modulus. [-]
    zone : (ny, nx) "harmonic" / "subharmonic" / "combination", "" where stable.
    steps : (ny, nx) Magnus steps per period used at each point.
    tolerance : unstable where rho_max > 1 + tolerance.
    seconds : wall time of the computation. [s]
    rpm_per_omega : input speed at Ω = 1 for a physical model, else None. [rpm]
    degrees : whether α is also reported in degrees (physical model or a sweep in degrees).
    about : "kinematic" (linearized about the rigid kinematic motion, docs/theory.md §5) or "orbit"
        (about the exact periodic orbit, docs/theory.md §10).
    converged : (ny, nx) False where no periodic orbit was found: such points have NaN
        multipliers and no verdict (neither stable nor unstable). All True for "kinematic".
    twist1, twist2 : (ny, nx) peak forced twist of shaft 1 (|θ_2p − θ_0|) and shaft 2
        (|φ_2q − φ_0|) over a period (docs/theory.md §11); NaN where there is no number. [rad]
    torque1 : (ny, nx) peak torque of shaft 1 at the joint from its end element's strain
        (§11); NaN where there is no number. [k1·rad]
    response : (ny, nx) "finite", "resonant" (the forced response does not exist or exceeds
        :data:`ujstab.forced.TWIST_BOUND`), or "" where no orbit was found (about = "orbit").
    orbit : (ny, nx) "converged", "failed" or "resonant" for about = "orbit", else None.
    torque_unit : k1 [N·m/rad] of a physical model (torque1 × torque_unit is in N·m), else None.
    phase : (ny,) ψ of the swept joint in each row for a phase sweep of a chain
        (docs/theory.md §13), else None. [rad]
    twists, torques : (ny, nx, S) and (ny, nx, J) for a chain about the kinematic motion:
        the peak twist of every shaft and the peak torque every joint's input shaft carries
        at it (docs/theory.md §13.7; twist1, twist2, torque1 are their first entries), NaN
        where there is no number; else None. [rad], [k1·rad]
    """

    omega: np.ndarray
    y_name: str
    alpha: np.ndarray
    length_ratio: np.ndarray
    multipliers: np.ndarray
    rho_max: np.ndarray
    zone: np.ndarray
    steps: np.ndarray
    tolerance: float
    seconds: float
    rpm_per_omega: float | None = None
    degrees: bool = False
    about: str = "kinematic"
    converged: np.ndarray | None = None
    phase: np.ndarray | None = None
    twist1: np.ndarray | None = None
    twist2: np.ndarray | None = None
    torque1: np.ndarray | None = None
    response: np.ndarray | None = None
    orbit: np.ndarray | None = None
    torque_unit: float | None = None
    twists: np.ndarray | None = None
    torques: np.ndarray | None = None

    @property
    def torque1_nm(self):
        """(ny, nx) peak torque of shaft 1 at the joint, or None without a physical model. [N·m]"""
        if self.torque_unit is None or self.torque1 is None:
            return None
        return self.torque1 * self.torque_unit

    def joint_torque(self, joint=1):
        """(ny, nx) peak torque at joint ``joint`` (1 for a two-shaft model), in N·m for a
        physical model, else k1·rad; None without a forced response."""
        values = self.torque1 if joint == 1 or self.torques is None \
            else self.torques[..., joint - 1]
        if values is None or self.torque_unit is None:
            return values
        return values * self.torque_unit

    @property
    def speed_rpm(self):
        """(nx,) input speeds of the columns, or None without a physical model. [rpm]"""
        return None if self.rpm_per_omega is None else self.omega * self.rpm_per_omega

    @property
    def alpha_deg(self):
        """(ny,) joint angles of the rows, or None where α is reported in rad only. [°]"""
        return np.degrees(self.alpha) if self.degrees else None

    @property
    def y(self):
        if self.y_name == "phase":
            return self.phase
        return self.alpha if self.y_name == "alpha" else self.length_ratio

    @property
    def stable(self):
        """(ny, nx) True where max|ρ| ≤ 1 + tolerance (False where there is no verdict)."""
        return self.rho_max <= 1.0 + self.tolerance

    @property
    def unstable(self):
        """(ny, nx) True where max|ρ| > 1 + tolerance (False where there is no verdict)."""
        return self.rho_max > 1.0 + self.tolerance

    @property
    def failed(self):
        """(ny, nx) True where no periodic orbit was found (about = "orbit" only)."""
        return np.zeros(self.shape, dtype=bool) if self.converged is None else ~self.converged

    @property
    def unstable_fraction(self):
        """Share of all grid points that are unstable."""
        return float(np.mean(self.unstable))

    @property
    def shape(self):
        return self.rho_max.shape


def grid_rows(config):
    """(alpha, length_ratio) of every row of ``config.sweep``; length_ratio None = model's.

    For a chain the second entry is the row value its spec's ``model(value)`` applies: the
    length ratio of the swept shaft or the phase of the swept joint (docs/theory.md §13)."""
    sweep = config.sweep
    if sweep.y_name == "alpha":
        return [(float(a), sweep.length_ratio) for a in sweep.alpha.values()]
    return [(sweep.alpha, float(r)) for r in sweep.y_axis.values()]


def check_grid(config):
    """Raise :class:`ujstab.floquet.SolverRangeError` before any computation if a grid point
    needs more steps than the solver allows (the smallest Ω of each row decides)."""
    omega_min = float(config.sweep.omega.values().min())
    rates = {}  # per length ratio: over α every row has the same model
    for alpha, length_ratio in grid_rows(config):
        if length_ratio not in rates:
            ((model, _),) = reduction.speed_groups(config.model.model(length_ratio),
                                                   [omega_min])
            rates[length_ratio] = model, *floquet.model_rates(model)
        model, omega_max, damping = rates[length_ratio]
        if config.solver.about == "orbit":
            from . import exact

            exact.step_count(omega_min, alpha, omega_max, config.solver.resolution, damping)
        elif config.solver.method == "magnus6":
            floquet.step_count(omega_min, floquet.step_angle(model, alpha), omega_max,
                               config.solver.resolution, damping, 2 * model.n_free,
                               floquet.phase_joint(model))


def compute_row(model_spec, solver, omegas, alpha, length_ratio):
    """Multipliers, verdicts and zones of one row. Pure: same inputs, same bits.

    With ``modes = "auto"`` each speed has the basis chosen for it
    (:func:`ujstab.reduction.speed_groups`); the row's multipliers are then as many as the
    chart's largest basis has, and those beyond a speed's own basis are 0.
    """
    rho, steps = speed_multipliers(model_spec.model(length_ratio), omegas, alpha,
                                   solver.resolution, solver.method)
    zones = [floquet.classify(r, solver.tolerance)[1] for r in rho]
    return rho, np.array(zones, dtype="<U11"), steps


def speed_multipliers(model, omegas, alpha, resolution=floquet.DEFAULT_RESOLUTION,
                      method="magnus6"):
    """Sorted multipliers (len(omegas), 2n) and Magnus steps of one row of ``model``, each
    speed with its own basis under ``modes = "auto"`` (:func:`ujstab.reduction.speed_groups`;
    multipliers beyond a speed's basis are 0)."""
    rho = np.zeros((len(omegas), 2 * model.n_free), dtype=complex)
    steps = np.zeros(len(omegas), dtype=int)
    for part, where in reduction.speed_groups(model, omegas):
        phi, steps[where] = floquet.monodromies(part, omegas[where], alpha, resolution, method)
        rho[where, : phi.shape[-1]] = floquet.sorted_multipliers(phi)
    return rho, steps


def compute_response_row(model_spec, solver, omegas, alpha, length_ratio):
    """One row about the kinematic motion with its periodic forced response (theory §11).

    The multipliers come from the same propagation as the forced response
    (:func:`ujstab.forced.forced_responses`, identical to :func:`compute_row`'s), or from the
    dop853 reference with ``method = "dop853"`` (the response is then still Magnus-6).
    Returns (multipliers, zones, steps, converged, response) with response a dict of
    (nx,) arrays: twist1, twist2, torque1 (NaN where resonant) and response ("finite" /
    "resonant"); for a chain (docs/theory.md §13.7, nodal or reduced) also "twist" (nx, S)
    and "torque" (nx, J), every shaft's twist and every joint's torque. A reduced two-shaft
    model (docs/theory.md §12) gives each speed the basis chosen for it, as
    :func:`compute_row` does, and the same multipliers.
    """
    from . import forced  # only kinematic sweeps need it

    model = model_spec.model(length_ratio)
    chain = getattr(model_spec, "joints", None) is not None
    if chain:
        from . import chain_forced

        found = [(chain_forced.forced_responses(model, omegas, alpha, solver.resolution),
                  model, np.arange(len(omegas)))]
    else:
        found = [(forced.forced_responses(part, omegas[where], alpha, solver.resolution),
                  part, where) for part, where in reduction.speed_groups(model, omegas)]
    rho = np.zeros((len(omegas), 2 * model.n_free), dtype=complex)
    steps = np.zeros(len(omegas), dtype=int)
    for response, part, where in found:
        phi, steps[where] = response.monodromy, response.steps
        if solver.method != "magnus6":
            phi, steps[where] = floquet.monodromies(part, omegas[where], alpha,
                                                    solver.resolution, solver.method)
        rho[where, : phi.shape[-1]] = floquet.sorted_multipliers(phi)
    zones = [floquet.classify(r, solver.tolerance)[1] for r in rho]
    whole = found[0][0] if chain else forced.joined([(r, w) for r, _, w in found], len(omegas))
    response = {"twist1": whole.twist1, "twist2": whole.twist2, "torque1": whole.torque1,
                "response": whole.response.astype("<U8")}
    if chain:
        response.update(twist=whole.twist, torque=whole.torque)
    return (rho, np.array(zones, dtype="<U11"), steps, np.ones(len(omegas), bool), response)


def row_span(row, nx):
    """The columns [first, stop) of a task's row entry: (alpha, length_ratio) is a whole row
    of ``nx`` points, (alpha, length_ratio, first, stop) a part of it (orbit charts only)."""
    return (row[2], row[3]) if len(row) > 2 else (0, nx)


def compute_orbit_rows(model_spec, solver, omegas, rows):
    """Rows analysed about the exact periodic orbit (docs/theory.md §10).

    Every point first shoots from the linear forced response at that point (docs/theory.md
    §11, accurate to O(α²) relative), all points of the rows in one batch; where that fails,
    from the orbit of the column before in one whole step (all such points in one batch).
    What is still without an orbit is continued along α once the whole chart's rows are
    back (:func:`alpha_step_tasks`). Per row
    returns (multipliers, zones, steps, converged, response) as
    :func:`compute_response_row`, plus response["orbit"]: "converged",
    "resonant" (Φ − I singular: a multiplier at +1, no isolated orbit) or "failed" (Newton
    found none). Points without an orbit have NaN multipliers, zone "" and no verdict. A
    converged orbit whose twist exceeds :data:`ujstab.forced.TWIST_BOUND` keeps its verdict;
    its response is "resonant" (no numbers); response["state"] (nx, 2n) is the orbit's
    initial state (NaN where there is none), the start of that continuation.

    A row entry (alpha, length_ratio, first, stop) is the part of the row from column
    ``first`` to ``stop`` (:func:`row_span`), the same bits as in the whole row: only its
    own columns get linear starts (:func:`_linear_starts`), and where its first point fails
    from the linear start (its continuation would start before ``first``), the columns
    before it are shot too, back to the last whose linear start succeeds, and dropped.
    """
    from . import exact  # only orbit sweeps need them

    out = [None] * len(rows)
    by_model = {}
    for i, (_, ratio, *_) in enumerate(rows):
        by_model.setdefault(ratio, []).append(i)
    nx = len(omegas)
    for ratio, index in by_model.items():
        model = model_spec.model(ratio)
        system = exact.exact_system(model)
        alphas = np.array([rows[i][0] for i in index])
        ny = len(index)
        d = 2 * model.n_free
        spans = [row_span(rows[i], nx) for i in index]
        guesses = np.full((ny, nx, d), np.nan)  # the linear starts, where they are needed
        found = [[None] * nx for _ in range(ny)]
        shot = (exact, model, system, solver, omegas, alphas, guesses, found)
        _shoot_columns(*shot, [range(*span) for span in spans])
        # Where a part's first point fails from its linear start, its continuation starts
        # before the part, as in the whole row: the columns before are shot back to the last
        # one whose linear start succeeds (all rows' columns of a round in one batch).
        begin = [first for first, _ in spans]
        back = {k for k in range(ny) if begin[k] > 0 and not found[k][begin[k]].success}
        while back:
            for k in back:
                begin[k] -= 1
            _shoot_columns(*shot, [[begin[k]] if k in back else [] for k in range(ny)])
            back = {k for k in back if begin[k] > 0 and not found[k][begin[k]].success}
        # Where the linear start failed, first one whole step along Ω from the orbit of the
        # column before, for all rows and columns in one batch, again while that reaches new
        # points (docs/theory.md §11.6).
        _step_columns(exact, model, system, solver, omegas, alphas, found,
                      [range(b + 1, stop) for b, (_, stop) in zip(begin, spans)])
        for k, i in enumerate(index):
            out[i] = _orbit_row(found[k][slice(*spans[k])], d)
    return out


def _linear_starts(model, omegas, alpha, columns, resolution):
    """The linear starts of docs/theory.md §11 (the kinematic motion plus the linear forced
    response) at the ``columns`` of a row at joint angle ``alpha``, the same bits as those of
    the whole row. A point's forced response is its own but for two things its step-count
    group decides (:func:`ujstab.forced.forced_responses`): the heavy-damping self-check runs
    on the group's lowest Ω, and a group of fewer than ``floquet.polynomial_min_points``
    points takes the other way to its commutators. So each group is computed with its
    lowest Ω and as many more of the row's points as make it as large as in the row, up to
    that size."""
    from . import exact, forced

    omega_max, damping = floquet.model_rates(model)
    steps = floquet.step_count(omegas, alpha, omega_max, resolution, damping,
                               2 * model.n_free, floquet.phase_joint(model))
    columns = np.asarray(columns)
    every = [columns]
    for count in np.unique(steps[columns]):
        group = np.flatnonzero(steps == count)
        every.append(group[np.argsort(omegas[group], kind="stable")]
                     [: floquet.polynomial_min_points(model)])
    every = np.unique(np.concatenate(every))
    linear = forced.forced_responses(model, omegas[every], alpha, resolution)
    return (exact.kinematic_state(model, alpha)
            + linear.initial_state)[np.searchsorted(every, columns)]


def _shoot_columns(exact, model, system, solver, omegas, alphas, guesses, found, columns):
    """Shoot, from their linear starts ``guesses`` (rows, nx, 2n; NaN where not yet computed:
    :func:`_linear_starts` fills them in), the points of every row k at ``columns[k]`` not
    yet in ``found[k]`` (all in one batch: a point's orbit is the same bits in any batch,
    docs/theory.md §11.6), into ``found``."""
    where = [(k, c) for k, cols in enumerate(columns) for c in cols if found[k][c] is None]
    if not where:
        return
    missing = {}
    for k, c in where:
        if np.isnan(guesses[k, c, 0]):
            missing.setdefault(k, []).append(c)
    for k, cols in missing.items():
        guesses[k, cols] = _linear_starts(model, omegas, alphas[k], cols, solver.resolution)
    rows, cols = (np.array(v) for v in zip(*where))
    shot = exact.periodic_orbits(model, omegas[cols], alphas[rows], guesses[rows, cols],
                                 solver.tolerance, resolution=solver.resolution, system=system,
                                 fallback=False)
    for (k, c), orbit in zip(where, shot):
        found[k][c] = orbit


_CONTINUATION_ITERATIONS = 8  # Newton steps per continuation solve at most (the default is 12;
# fig2 at 100 × 50: no converged solve of the continuation along Ω in substeps, since
# replaced by the one along α, needed more than 7, docs/theory.md §11.6)


_ALPHA_AHEAD = 8  # points of a run shot in one round of the continuation along α …
_AHEAD_ITERATIONS = 5  # … those above its first with at most this many Newton steps


def _step_columns(exact, model, system, solver, omegas, alphas, found, columns):
    """Continuation in whole steps, batched: every point of row k at ``columns[k]`` without
    an orbit whose column before has one is shot from that orbit (all such points in one
    batch), and a point reached replaces the failure in ``found``; then the next column of
    each point reached, while new points are reached. Each point is tried once, as its
    column before gains an orbit once at most. What a point gets depends only on its row's
    columns before it, so a part of a row gets the same bits as the whole row."""
    where = [(k, c) for k, cols in enumerate(columns) for c in cols
             if not found[k][c].success and found[k][c - 1].success]
    while where:
        rows, cols = (np.array(v) for v in zip(*where))
        guesses = np.array([found[k][c - 1].initial_state for k, c in where])
        shot = exact.periodic_orbits(model, omegas[cols], alphas[rows], guesses,
                                     solver.tolerance, resolution=solver.resolution,
                                     system=system, fallback=False,
                                     max_iterations=_CONTINUATION_ITERATIONS)
        reached = []
        for (k, c), orbit in zip(where, shot):
            if orbit.success:
                found[k][c] = orbit
                reached.append((k, c))
        where = [(k, c + 1) for k, c in reached
                 if c + 1 in columns[k] and not found[k][c + 1].success]


def alpha_step_tasks(plan, rows, slots=2):
    """The continuation along α of an orbit chart (docs/theory.md §11.6), as arguments of
    :func:`compute_alpha_steps`: every column with a point still without an orbit
    (``orbit = failed``) goes with its states and statuses (``rows``: the chart's whole rows,
    in the plan's order), the columns dealt into at most ``slots`` tasks of about equal
    predicted work. Each column is continued alone, so neither the split of the rows into
    tasks nor this split changes a bit. None for charts that have no such pass: about the
    kinematic motion, chains, and sweeps of l2/l1 (whose rows are different models)."""
    if plan.kind != "orbit" or plan.config.sweep.y_name != "alpha":
        return []
    status = np.stack([row[4]["orbit"] for row in rows])
    columns = np.nonzero((status == "failed").any(axis=0))[0]
    if not len(columns):
        return []
    order = np.argsort([alpha for alpha, _ in plan.rows], kind="stable")  # lowest α first
    states = np.stack([row[4]["state"] for row in rows])[order]
    steps = plan._steps(plan.rows[0][1])(max(alpha for alpha, _ in plan.rows))
    # predicted work: a column's rounds cost its step count each, whatever their points
    # share of the batch (numpy's per-call overhead); counted as one round per point (the
    # rule of one point per round: with _ALPHA_AHEAD points a round there are fewer rounds,
    # but this only deals the columns)
    work = steps[columns] * (1 + (status[:, columns] == "failed").sum(axis=0))
    tasks = [[] for _ in range(min(slots, len(columns)))]
    load = np.zeros(len(tasks))
    for i in np.argsort(-work, kind="stable"):  # the costliest column first, to the least load
        k = int(np.argmin(load))
        tasks[k].append((int(columns[i]), states[:, columns[i]], status[order, columns[i]],
                         order))
        load[k] += work[i]
    alphas = np.array([alpha for alpha, _ in plan.rows])[order]
    return [(plan.config.model, plan.config.solver, plan.omegas, alphas, plan.rows[0][1],
             sorted(task, key=lambda t: t[0])) for task in tasks]


def compute_alpha_steps(model_spec, solver, omegas, alphas, length_ratio, columns):
    """Continuation along α at fixed Ω (docs/theory.md §11.6), in rounds. A run of points
    of a column without an orbit (``orbit = failed``) whose point below it (the next smaller
    α) has one is shot from that orbit in one whole step, with the secant through the two
    orbits below it where both exist (in deviation from the kinematic motion); in the same
    round, so are up to :data:`_ALPHA_AHEAD` − 1 points of the run above it, from the same
    secant (at most :data:`_AHEAD_ITERATIONS` Newton steps each). A point is reached only
    where every point of its run below it in the round is: the first that is not ends the
    round's run; shot from further below, it starts the next round's run from the orbit
    just below it, and shot from just below, it ends the run. All columns' runs go in one
    batch per round. What a point gets depends only on its column.

    alphas : (ny,) the rows' joint angles in increasing order. [rad]
    columns : (column, states (ny, 2n), statuses (ny,), rows (ny,)) per column, in the order
        of ``alphas``, with ``rows`` the index of each in the chart.
    Returns (column, chart row, output) per point reached, the output the arrays of one
    point as :func:`_orbit_row` gives them.
    """
    from . import exact

    model = model_spec.model(length_ratio)
    system = exact.exact_system(model)
    d = 2 * model.n_free
    ny = len(alphas)
    states = {c: s.copy() for c, s, _, _ in columns}
    rows = {c: r for c, _, _, r in columns}
    failed = {c: f == "failed" for c, _, f, _ in columns}
    runs = [(c, j) for c, _, _, _ in columns for j in range(1, ny)
            if failed[c][j] and np.all(np.isfinite(states[c][j - 1]))]
    reached = []
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        while runs:
            shots = [(c, j, j + i) for c, j in runs for i in range(_ALPHA_AHEAD)
                     if j + i < ny and failed[c][j : j + i + 1].all()]
            cols, targets = (np.array(v) for v in zip(*[(c, t) for c, _, t in shots]))
            guesses = np.array([_alpha_guess(model, alphas, states[c], j, t)
                                for c, j, t in shots])
            limits = np.array([_CONTINUATION_ITERATIONS if t == j else _AHEAD_ITERATIONS
                               for _, j, t in shots])
            shot = exact.periodic_orbits(model, omegas[cols], alphas[targets], guesses,
                                         solver.tolerance, resolution=solver.resolution,
                                         system=system, fallback=False,
                                         max_iterations=limits)
            runs, ended = [], set()
            for (c, j, t), orbit in zip(shots, shot):  # each run's shots in increasing α
                if (c, j) in ended:
                    continue
                if not orbit.success:
                    ended.add((c, j))
                    if t > j:  # shot from further below: again from just below
                        runs.append((c, t))
                    continue
                states[c][t] = orbit.initial_state
                reached.append((c, int(rows[c][t]), _orbit_row([orbit], d)))
                if t == j + _ALPHA_AHEAD - 1 and t + 1 < ny and failed[c][t + 1]:
                    runs.append((c, t + 1))
    return reached


def _alpha_guess(model, alphas, states, j, target=None):
    """The start at row ``target`` (default ``j``) of a column from the orbits ``states`` of
    the rows below row ``j``: the one just below it, moved along the secant through the one
    below that where it has an orbit, in deviation from the kinematic motion (which depends
    on α)."""
    from .exact import kinematic_state

    target = j if target is None else target
    deviation = states[j - 1] - kinematic_state(model, alphas[j - 1])
    if j >= 2 and np.all(np.isfinite(states[j - 2])):
        slope = (deviation - states[j - 2] + kinematic_state(model, alphas[j - 2])) \
            / (alphas[j - 1] - alphas[j - 2])
        deviation = deviation + slope * (alphas[target] - alphas[j - 1])
    return kinematic_state(model, alphas[target]) + deviation


def with_alpha_steps(rows, reached):
    """The chart's whole ``rows`` with the points ``reached`` by :func:`compute_alpha_steps`
    (lists of (column, row, output)) written in, as new arrays."""
    rows = [(*(a.copy() for a in row[:4]), {k: v.copy() for k, v in row[4].items()})
            for row in rows]
    for found in reached:
        for c, j, point in found:
            for k in range(4):
                rows[j][k][c] = point[k][0]
            for key, value in point[4].items():
                rows[j][4][key][c] = value[0]
    return rows


def _orbit_row(found, d):
    """The per-row arrays of :func:`compute_orbit_rows` from a row of OrbitResults."""
    from . import exact

    steps = np.array([f.steps for f in found], dtype=int)
    rho, zone, converged, twist, torque, response = _orbit_verdicts(
        found, d, 2, 1, lambda o: (o.peak_twist, (o.torque1,)),
        lambda o: o.status == exact.SINGULAR)
    response["state"] = np.array([f.initial_state if f.success else np.full(d, np.nan)
                                  for f in found]).reshape(len(found), d)
    return rho, zone, steps, converged, response


def _orbit_verdicts(found, d, shafts, joints, peaks, singular):
    """Multipliers, zones and forced response of a row of orbits (two-shaft or chain), the
    one place that decides a point's verdict and response word. ``peaks(orbit)`` gives
    (twists (S,), torques (J,)) of a converged orbit; ``singular(orbit)`` whether a failed
    Newton met Φ − I singular. A converged orbit whose twist exceeds
    :data:`ujstab.forced.TWIST_BOUND` keeps its verdict, with response "resonant" and no
    numbers. Returns rho, zone, converged, twist (nx, S), torque (nx, J) and the response
    dict (twist1, twist2, torque1, response, orbit)."""
    from . import forced

    nx = len(found)
    rho = np.full((nx, d), np.nan, dtype=complex)
    zone = np.full(nx, "", dtype="<U11")
    converged = np.array([f.success for f in found])
    twist = np.full((nx, shafts), np.nan)
    torque = np.full((nx, joints), np.nan)
    word = np.full(nx, "", dtype="<U8")
    status = np.full(nx, "failed", dtype="<U9")
    for col, orbit in enumerate(found):
        if orbit.success:
            rho[col], zone[col] = orbit.multipliers, orbit.zone
            status[col] = "converged"
            twists, torques = peaks(orbit)
            if max(twists) > forced.TWIST_BOUND:  # the verdict stands; the size is no number
                word[col] = "resonant"
            else:
                twist[col], torque[col] = twists, torques
                word[col] = "finite"
        elif singular(orbit):
            word[col] = status[col] = "resonant"
    response = {"twist1": twist[:, 0], "twist2": twist[:, 1], "torque1": torque[:, 0],
                "response": word, "orbit": status}
    return rho, zone, converged, twist, torque, response


def compute_chain_orbit_rows(model_spec, solver, omegas, rows):
    """Orbit rows of a chain of shafts (docs/theory.md §13.5): the reference shooting of
    :mod:`ujstab.chain_exact`, one point at a time (seconds each), continued along Ω from the
    previous point's orbit. Same per-row output as :func:`compute_orbit_rows`, with the
    orbit's forced response of every shaft and joint ("twist" (nx, S), "torque" (nx, J);
    docs/theory.md §13.7) as the kinematic chain rows have it."""
    from . import chain_exact

    out = []
    for alpha, value in rows:
        chain = model_spec.model(value)
        found = []
        guess = None
        for omega in omegas:
            orbit = chain_exact.periodic_orbit(chain, omega, alpha, solver.tolerance, guess)
            if not orbit.success and guess is not None:  # restart from the kinematic motion
                orbit = chain_exact.periodic_orbit(chain, omega, alpha, solver.tolerance)
            guess = orbit.initial_state if orbit.success else None
            found.append(orbit)
        out.append(_chain_orbit_row(found, chain))
    return out


def _chain_orbit_row(found, chain):
    """The per-row arrays of :func:`compute_chain_orbit_rows` from a row of ChainOrbits."""
    rho, zone, converged, twist, torque, response = _orbit_verdicts(
        found, 2 * chain.n_free, chain.shafts, chain.joints,
        lambda o: (o.peak_twist, o.peak_torque), lambda o: o.singular)
    response.update(twist=twist, torque=torque)
    return rho, zone, np.zeros(len(found), dtype=int), converged, response


def _compute_rows(model_spec, solver, omegas, rows):
    # Overflow in a strongly unstable monodromy is handled by the finiteness check below, not
    # by warnings printed from a worker process.
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        if solver.about == "orbit" and getattr(model_spec, "joints", None) is not None:
            return compute_chain_orbit_rows(model_spec, solver, omegas, rows)
        if solver.about == "orbit":
            return compute_orbit_rows(model_spec, solver, omegas, rows)
        return [compute_response_row(model_spec, solver, omegas, a, r) for a, r in rows]


@dataclass(frozen=True)
class SweepPlan:
    """The tasks of one chart: ``chunks[i]`` is a list of (alpha, length_ratio) rows, computed
    by ``compute_task(plan, i)``; an orbit chart's rows may be split into parts (alpha,
    length_ratio, first, stop) of columns [first, stop) (:func:`row_span`): over α, each task
    is a band of columns of every row (:func:`_band_plan`); over l2/l1, the first row is
    split between the lead task and the next. Task sizes depend on the grid only, never on
    the number of workers or on where they run; and every row's results are the same bits
    whatever rows or parts of rows share its task (about the orbit too: docs/theory.md
    §11.6), so the results depend on neither. ``lead`` tasks at the start are sent out
    first (small ones: an early report)."""

    config: object
    omegas: np.ndarray
    rows: list
    chunks: list
    lead: int = 0

    def args(self, index):
        """The arguments of :func:`_compute_rows` for task ``index``."""
        return (self.config.model, self.config.solver, self.omegas, self.chunks[index])

    def widths(self, index):
        """The number of points of each row entry of task ``index``."""
        nx = len(self.omegas)
        return [stop - first for first, stop in (row_span(row, nx) for row in self.chunks[index])]

    def points(self, index):
        return sum(self.widths(index))

    @property
    def kind(self):
        """What the cost of a task is predicted for: "kinematic", "orbit" or "chain orbit"
        (the time left rescales each kind by its own measured times)."""
        if self.config.solver.about != "orbit":
            return "kinematic"
        return "chain orbit" if getattr(self.config.model, "joints", None) is not None \
            else "orbit"

    def cost(self, index):
        """Predicted CPU time of task ``index`` [s] (see :data:`_ORBIT_LOOP_SECONDS`): a
        guide for the time left (docs/theory.md §11.6 gives its accuracy), never for the
        results."""
        if self.kind == "chain orbit":
            return _CHAIN_ORBIT_POINT_SECONDS * self.points(index)
        if self.kind == "kinematic":
            return float(sum((_KINEMATIC_ROW_SECONDS + _KINEMATIC_POINT_SECONDS * width)
                             * (0.46 + 0.54 / np.cos(row[0]))
                             for row, width in zip(self.chunks[index], self.widths(index))))
        nx, by_model = len(self.omegas), {}
        for row in self.chunks[index]:  # the rows of one model are shot as one batch
            by_model.setdefault(row[1], []).append(row)
        total = 0.0
        for ratio, rows in by_model.items():
            steps = self._steps(ratio)
            total += orbit_task_cost([row[0] for row in rows],
                                     [steps(row[0])[slice(*row_span(row, nx))] for row in rows],
                                     not self.config.model.model(ratio).damped)
        return total

    def _steps(self, length_ratio):
        """steps(alpha): the RK steps per period of every Ω of a row (exact.step_count)."""
        from . import exact

        solver = self.config.solver
        omega_max, damping = floquet.model_rates(self.config.model.model(length_ratio))
        return lambda alpha: exact.step_count(self.omegas, np.full(len(self.omegas), alpha),
                                              omega_max, solver.resolution, damping)

    @property
    def dispatch_order(self):
        """The ``lead`` tasks first; then the last chunks first (the rows of largest α, or
        an orbit chart's band of the lowest Ω: the costliest), so that no worker is left with a
        long task at the end."""
        return list(range(self.lead)) + list(reversed(range(self.lead, len(self.chunks))))


def orbit_task_cost(alphas, steps, reversible=True):
    """Predicted CPU time [s] of an orbit task whose rows (or parts of rows) have joint
    angles ``alphas`` [rad] and RK steps per period ``steps`` (one array per row, one entry
    per point), see :data:`_ORBIT_LOOP_SECONDS`. ``reversible``: undamped, so Newton
    integrates half periods."""
    alphas = np.asarray(alphas, dtype=float)
    half = [np.asarray(s, dtype=float) / (2.0 if reversible else 1.0) for s in steps]
    every = np.concatenate(half)
    group, iterations, failing, share = _orbit_rates(alphas)
    work = np.array([h.sum() for h in half])
    return _orbit_seconds(float(np.unique(every).sum()), group, share, float(failing @ work),
                          float(iterations @ work), len(every))


def _orbit_rates(alphas):
    """The factors of the orbit cost model for a task's rows at joint angles ``alphas``
    (:data:`_ORBIT_LOOP_SECONDS`): the Newton iterations of the batch's step-count groups,
    each row's iterations per point and share of points continued, and the continuation's
    batch steps per continued point-step."""
    base, slope = _ORBIT_GROUP_ITERATIONS
    group = 1.0 if alphas.max() == 0 else base + slope * alphas.max()
    base, slope, top = _ORBIT_POINT_ITERATIONS
    scale, onset = _ORBIT_FAILING
    iterations = np.where(alphas == 0, 1.0, base + slope * np.minimum(alphas, top))
    failing = scale * np.maximum(alphas - onset, 0.0) ** 2
    shared, exponent, _ = _ORBIT_CONTINUATION
    return group, iterations, failing, shared * (25.0 / len(alphas)) ** exponent


def _orbit_seconds(distinct, group, share, continued, point_steps, points):
    """The predicted CPU time [s] from the sum of a task's distinct step counts, the factors
    of :func:`_orbit_rates`, its continued point-steps, its point-steps and its points."""
    loops = distinct * group + share * continued
    steps = point_steps + _ORBIT_CONTINUATION[2] * continued
    return float(_ORBIT_LOOP_SECONDS * loops + _ORBIT_STEP_SECONDS * steps
                 + _ORBIT_POINT_SECONDS * points)


def plan_sweep(config):
    """The :class:`SweepPlan` of ``config`` (which must have a [sweep])."""
    omegas = config.sweep.omega.values()
    rows = grid_rows(config)
    if config.solver.about != "orbit":
        return SweepPlan(config, omegas, rows, _chunked(rows, _ROWS_PER_TASK))
    plan = SweepPlan(config, omegas, rows, [])
    if plan.kind == "orbit" and config.sweep.y_name == "alpha":
        return _band_plan(plan)
    if len(rows) < _ORBIT_LEAD_ROWS:
        return SweepPlan(config, omegas, rows, _chunked(rows, -(-len(rows) // _ORBIT_TASKS)))
    chunks = _chunked(rows[1:], -(-(len(rows) - 1) // _ORBIT_TASKS))
    # a chain's points continue from the previous Ω: its rows are not split
    first = 0 if plan.kind == "chain orbit" else _lead_columns(plan, rows[0])
    if first == 0:  # the whole first row is cheap enough (or a chain's)
        return SweepPlan(config, omegas, rows, [[rows[0]]] + chunks, 1)
    chunks[0] = [(*rows[0], 0, first)] + chunks[0]
    return SweepPlan(config, omegas, rows, [[(*rows[0], first, len(omegas))]] + chunks, 1)


def _band_plan(plan):
    """The tasks of an orbit chart over α of one two-shaft model: bands of columns of all
    rows (docs/theory.md §11.6). A band's points are shot as one batch (in blocks), so the
    points of the lowest Ω, which take the most steps, march with every row's instead of
    a few. With :data:`_ORBIT_LEAD_ROWS` rows or more, a lead task of the largest Ω (the
    cheapest points) predicted to cost at most :data:`_ORBIT_LEAD_SECONDS` goes first; the
    columns below it are cut into :data:`_ORBIT_TASKS` bands of about equal predicted cost
    (:func:`orbit_task_cost`); the lead has at least the last column. The chunks run from
    the largest Ω down, so the dispatch
    order (the lead, then the last chunk first) sends the band of the lowest Ω first."""
    nx, rows = len(plan.omegas), plan.rows
    cost = _band_costs(plan)
    stop = nx
    if len(rows) >= _ORBIT_LEAD_ROWS:
        stop = nx - 1  # at least the last column
        while stop > 1 and cost(stop - 1, nx) <= _ORBIT_LEAD_SECONDS:
            stop -= 1
    bands = min(_ORBIT_TASKS, stop)

    def cuts(limit):  # bands from column 0 up, each as wide as costs at most ``limit``
        out, first = [0], 0
        while first < stop:
            low, high = first + 1, stop  # the widest end: cost grows with the band
            while low < high:
                middle = (low + high + 1) // 2
                if cost(first, middle) <= limit:
                    low = middle
                else:
                    high = middle - 1
            out.append(low)
            first = low
        return out

    low, high = 0.0, cost(0, stop)
    for _ in range(30):  # the smallest limit that packs the columns into ``bands`` bands
        middle = 0.5 * (low + high)
        if len(cuts(middle)) - 1 <= bands:
            high = middle
        else:
            low = middle
    edges = cuts(high)
    spans = list(zip(edges[:-1], edges[1:])) + ([(stop, nx)] if stop < nx else [])
    chunks = [[(*row, first, end) for row in rows] for first, end in reversed(spans)]
    return SweepPlan(plan.config, plan.omegas, rows, chunks, int(stop < nx))


def _band_costs(plan):
    """cost(first, stop): :func:`orbit_task_cost` of the band of columns [first, stop) of
    all rows of ``plan``, from cumulative sums over the columns and each step count's next
    column (the same value, in a time independent of the band's width)."""
    rows = plan.rows
    alphas = np.array([alpha for alpha, _ in rows], dtype=float)
    ratio = rows[0][1]
    reversible = not plan.config.model.model(ratio).damped
    steps = plan._steps(ratio)
    half = np.array([steps(alpha) for alpha in alphas], dtype=float) / (2.0 if reversible
                                                                        else 1.0)
    group, iterations, failing, share = _orbit_rates(alphas)
    point_sum = np.concatenate([[0.0], np.cumsum(iterations @ half)])
    failing_sum = np.concatenate([[0.0], np.cumsum(failing @ half)])
    # the step counts of a band: count v is in [first, stop) where its next column at or
    # after ``first`` comes before ``stop``
    values = np.unique(half)
    nx, ny = half.shape[1], len(rows)
    following = np.empty((len(values), nx), dtype=int)
    for i, v in enumerate(values):
        columns = np.append(np.flatnonzero((half == v).any(axis=0)), nx)
        following[i] = columns[np.searchsorted(columns, np.arange(nx))]

    def cost(first, stop):
        return _orbit_seconds(float(np.sum(values[following[:, first] < stop])), group,
                              share, failing_sum[stop] - failing_sum[first],
                              point_sum[stop] - point_sum[first], ny * (stop - first))

    return cost


def _lead_columns(plan, row):
    """The first column of the lead task: the smallest for which the Ω from it to the end
    of ``row`` are predicted to cost at most :data:`_ORBIT_LEAD_SECONDS` (the largest Ω are
    the cheapest); 0 where the whole row does."""
    steps = plan._steps(row[1])(row[0])
    for first in range(len(steps)):
        if orbit_task_cost([row[0]], [steps[first:]], not plan.config.model.model(row[1]).damped) \
                <= _ORBIT_LEAD_SECONDS:
            return first
    return len(steps) - 1


def _chunked(rows, size):
    return [rows[i : i + size] for i in range(0, len(rows), size)]


compute_task = _compute_rows
"""compute_task(*plan.args(i)) → one list entry per row of the chunk: (multipliers, zones,
steps, converged, response), see :func:`compute_response_row`."""


def timed_task(*args):
    """(seconds, compute_task(*args)): the function every backend runs (local processes or a
    Dask cluster); the wall time of the task where it ran sets the time left of the progress
    reports. The modules a task needs are imported before the clock starts: a worker's first
    task would otherwise count their import (0.25 s of CPU for a kinematic chart, against
    0.09 s for a task of 200 points; about 0.6 s more for an orbit chart), which no later
    task pays."""
    import scipy.linalg  # noqa: F401 - the model's rates and the multipliers need it

    from . import forced  # noqa: F401 - every chart's rows need it

    if args[1].about == "orbit":
        from . import exact  # noqa: F401
    start = time.perf_counter()
    output = compute_task(*args)
    return time.perf_counter() - start, output


def run_sweep(config, jobs=2, progress=None, backend=None):
    """Compute the chart of ``config`` (which must have a [sweep]) with ``jobs`` local
    workers, or on ``backend`` (a :mod:`ujstab.backends` backend, e.g. a Dask cluster).

    progress : optional callable ``progress(points_done, points_total)`` called as tasks finish.
    Returns a :class:`SweepResult`.
    """
    from .backends import LocalBackend, run_plans

    backend = LocalBackend(2 if jobs is None else jobs) if backend is None else backend
    return run_plans([plan_sweep(config)], backend, progress)[0]


def torque_unit_of(physical):
    """k1 = G1 I1/l1 [N·m/rad] of a physical model or chain (torque1 × k1 is in N·m), else
    None."""
    if physical is None:
        return None
    if hasattr(physical, "derived"):
        return physical.derived().stiffness1
    return physical.shafts[0].shaft.stiffness  # a chain: shaft 1 sets the units


def whole_rows(plan, outputs):
    """The outputs of the rows of ``plan`` in the plan's order, the parts of a split row
    (in any tasks, :func:`plan_sweep`) joined along Ω."""
    nx = len(plan.omegas)
    parts = {tuple(row): [] for row in plan.rows}
    for chunk, output in zip(plan.chunks, outputs):
        for row, computed in zip(chunk, output):
            parts[tuple(row[:2])].append((row_span(row, nx)[0], computed))
    return [found[0][1] if len(found) == 1 else
            _joined([c for _, c in sorted(found, key=lambda p: p[0])])
            for found in parts.values()]


def _joined(parts):
    """One row's output from the outputs of its parts, in order of Ω."""
    response = None if parts[0][4] is None else \
        {key: np.concatenate([p[4][key] for p in parts]) for key in parts[0][4]}
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(4)) + (response,)


def assemble(plan, computed, seconds):
    """The :class:`SweepResult` of ``plan`` from its whole rows (:func:`whole_rows`, in the
    plan's order)."""
    config, omegas, rows = plan.config, plan.omegas, plan.rows
    sweep = config.sweep

    rho = np.stack([c[0] for c in computed])
    physical = config.model if config.model.table == "physical" else None
    default_ratio = config.model.effective_length_ratio
    alpha = np.array([a for a, _ in rows], dtype=float)
    phase = None
    if sweep.y_name == "phase":  # a chain's phase sweep: the rows carry ψ, not l2/l1
        phase = np.array([r for _, r in rows], dtype=float)
        rows = [(a, None) for a, _ in rows]
    # NaN where the model is given by γ2, μ2 that do not correspond to a known l2/l1
    ratio = np.array([(np.nan if default_ratio is None else default_ratio) if r is None else r
                      for _, r in rows], dtype=float)
    known = all(c[4] is not None for c in computed)
    response = {key: np.stack([c[4][key] for c in computed]) if known else None
                for key in ("twist1", "twist2", "torque1", "response")}
    orbit = np.stack([c[4]["orbit"] for c in computed]) \
        if known and config.solver.about == "orbit" else None
    for key in ("twists", "torques"):  # every shaft and joint of a chain (theory §13.7)
        response[key] = np.stack([c[4][key[:-1]] for c in computed]) \
            if known and all(key[:-1] in c[4] for c in computed) else None
    return SweepResult(
        **response, orbit=orbit,
        torque_unit=torque_unit_of(physical) if known else None,
        omega=omegas, y_name=sweep.y_name, alpha=alpha, length_ratio=ratio,
        multipliers=rho, rho_max=np.abs(rho[..., 0]),
        zone=np.stack([c[1] for c in computed]), steps=np.stack([c[2] for c in computed]),
        tolerance=config.solver.tolerance, seconds=seconds,
        rpm_per_omega=None if physical is None else physical.rpm_from_omega(1.0),
        degrees=physical is not None or sweep.alpha_deg is not None,
        about=config.solver.about, converged=np.stack([c[3] for c in computed]), phase=phase,
    )
