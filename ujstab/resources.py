"""Work and memory of a run, estimated before it starts.

The accepted ranges (ujstab/ranges.py) bound each input; this module bounds their products:
the time of a whole sweep (points × steps × state size), the memory of one step mesh, and the
length of a simulated history. :func:`check_sweep` and :func:`check_simulation` raise
:class:`ResourceError` with the estimate and what to change when a run is beyond the limits
below; the CLI lets ``--force`` override the time limit only.

The time model was measured on this project's machine (benchmarks/bench.py and the README's
Performance section): one Magnus step of a point costs about ``_STEP_SECONDS`` at 8 states and
grows as (d/8)^2.2 with the state size d = 4(p + q); an analysis about the exact orbit costs
about ``_ORBIT_FACTOR`` times the kinematic one. It is an estimate (±50 %), not a promise.
"""

import os

import numpy as np

from . import floquet, reduction
from .errors import ResourceError

TIME_LIMIT = 3600.0
"""A sweep estimated to take longer than this [s] is refused unless forced."""
HISTORY_LIMIT = 500_000
"""Most time steps a simulation records (each a CSV row)."""
_STEP_SECONDS = 6e-6  # one Magnus step of one point at d = 8, including its share of overheads
_STATE_POWER = 2.2
_ORBIT_FACTOR = 50.0
_ROWS_SAMPLED = 25  # rows whose step counts are computed exactly; the others interpolated


def cpu_count():
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def sweep_seconds(config, jobs):
    """Estimated wall time [s] of ``config``'s sweep with ``jobs`` workers.

    Sums the step count of every grid point (exact for up to :data:`_ROWS_SAMPLED` rows,
    else from evenly spaced rows), which also raises :class:`ujstab.floquet.SolverRangeError`
    for a point beyond the step limit.
    """
    from .sweep import grid_rows

    rows = grid_rows(config)
    omegas = config.sweep.omega.values()
    solver = config.solver
    picked = np.unique(np.linspace(0, len(rows) - 1, min(len(rows), _ROWS_SAMPLED)).astype(int))
    total, d = 0.0, 0
    for i in picked:
        alpha, ratio = rows[i]
        for model, where in reduction.speed_groups(config.model.model(ratio), omegas):
            d = 2 * model.n_free  # (each speed's own basis with modes = "auto")
            omega_max, damping = floquet.model_rates(model)
            steps = floquet.step_count(omegas[where], alpha, omega_max, solver.resolution,
                                       damping, states=d,
                                       phase_joint=floquet.phase_joint(model))
            total += float(np.sum(steps)) * (d / 8.0) ** _STATE_POWER
    seconds = total * len(rows) / len(picked) * _STEP_SECONDS
    if solver.about == "orbit":
        seconds *= _ORBIT_FACTOR
    elif solver.method == "dop853":
        seconds *= 300.0  # README: the reference is 100–1000× slower
    return seconds / max(1, min(jobs, cpu_count()))


def check_sweep(config, jobs, force=False):
    """Raise :class:`ResourceError` if the sweep's estimated time exceeds :data:`TIME_LIMIT`
    (unless ``force``); returns the estimate [s]."""
    seconds = sweep_seconds(config, jobs)
    if seconds > TIME_LIMIT and not force:
        sweep = config.sweep
        points = sweep.omega.num * sweep.y_axis.num
        raise ResourceError(
            f"this sweep of {points} points is estimated to take {_duration(seconds)} with "
            f"{jobs} job{'s' if jobs > 1 else ''} (the limit is {_duration(TIME_LIMIT)}); use "
            "--grid for fewer points, fewer elements or a higher start speed, or --force")
    return seconds


POINT_TIME_LIMIT = 600.0
"""A single operating point estimated to take longer than this [s] is refused."""


def check_point(model, omega, alpha, solver):
    """Raise :class:`ResourceError` if one point of ``model`` would take longer than
    :data:`POINT_TIME_LIMIT` (a fine nodal mesh: give [model] modes to reduce it)."""
    d = 2 * model.n_free
    omega_max, damping = floquet.model_rates(model)
    steps = int(floquet.step_count(omega, floquet.step_angle(model, alpha), omega_max,
                                   solver.resolution, damping, d, floquet.phase_joint(model)))
    seconds = steps * (d / 8.0) ** _STATE_POWER * _STEP_SECONDS
    if solver.about == "orbit":
        seconds *= _ORBIT_FACTOR
    elif solver.method == "dop853":
        seconds *= 300.0
    if seconds > POINT_TIME_LIMIT:
        raise ResourceError(f"this point of a model with {d} states is estimated to take "
                            f"{_duration(seconds)} (the limit is {_duration(POINT_TIME_LIMIT)}); "
                            "use fewer elements or reduce the model ([model] modes)")
    return seconds


def check_simulation(steps_per_period, periods):
    """Raise :class:`ResourceError` if a simulated history would exceed
    :data:`HISTORY_LIMIT` steps."""
    total = steps_per_period * periods
    if total > HISTORY_LIMIT:
        most = max(1, HISTORY_LIMIT // steps_per_period)
        raise ResourceError(f"{periods} periods of {steps_per_period} steps would record "
                            f"{total} time steps (the limit is {HISTORY_LIMIT}); at this point "
                            f"give at most --periods {most}")


def _duration(seconds):
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
