"""An orbit chart's tasks: CPU time against predicted cost, and the time left.

fig2 about the exact orbit (``ujstab sweep configs/fig2.toml --about orbit --grid NXxNY``),
whose tasks are bands of columns of all rows (a lead band of the largest Ω first):

  * every task of the plan computed here, one after the other, in this process (CPU time of
    this process: the machine's load does not enter it the way it enters wall time), beside
    its predicted cost (:meth:`ujstab.sweep.SweepPlan.cost`); the ratio measured/predicted
    of every task, and its spread (max/min), is the accuracy of the time left once the
    first task is back;
  * the time left of the progress lines played out with those CPU times as the tasks'
    durations on ``--slots`` workers (:class:`ujstab.backends._Clock`, as ``run_plans``
    uses it), against the true time left at every report. (The continuation along α after
    the tasks is not in them.)

    nice -n 10 .venv/bin/python benchmarks/orbit_tasks.py [--grid 100x50]
"""

import argparse
import importlib
import os
import time
from pathlib import Path

import numpy as np

from ujstab.backends import LocalBackend, _Clock
from ujstab.config import load_config, with_grid, with_overrides

sweep = importlib.import_module("ujstab.sweep")  # `ujstab.sweep` is also the API function
FIG2 = Path(__file__).resolve().parents[1] / "configs" / "fig2.toml"


def cpu(task, plan):
    """(CPU seconds, output) of ``task`` (a list of row entries) of ``plan``."""
    start = time.process_time()
    output = sweep.compute_task(plan.config.model, plan.config.solver, plan.omegas, task)
    return time.process_time() - start, output


def tasks_table(plan, slots):
    """Measure every task; print them and the time left as the progress lines give it."""
    order = plan.dispatch_order
    print(f"{'task':>4} {'rows':>5} {'columns':>9} {'predicted':>9} {'CPU':>7} {'ratio':>6}")
    seconds, costs = [], []
    for i in order:
        chunk = plan.chunks[i]
        spent, _ = cpu(chunk, plan)
        seconds.append(spent)
        costs.append(plan.cost(i))
        spans = {sweep.row_span(row, len(plan.omegas)) for row in chunk}
        columns = "/".join(f"{a}–{b}" for a, b in sorted(spans))
        print(f"{i:>4} {len(chunk):>5} {columns:>9} "
              f"{costs[-1]:9.1f} {spent:7.1f} {spent / costs[-1]:6.2f}", flush=True)
    ratio = np.array(seconds) / np.array(costs)
    print(f"total: predicted {sum(costs):.1f} s, CPU {sum(seconds):.1f} s; measured/predicted "
          f"{ratio.min():.2f} to {ratio.max():.2f} (max/min {ratio.max() / ratio.min():.2f})")
    replay(costs, seconds, slots)


def replay(costs, seconds, slots):
    """The time left at each task back, with the measured ``seconds`` as durations on
    ``slots`` workers (tasks start in order, each on the first free slot)."""
    now = [0.0]
    clock = _Clock(LocalBackend(slots), costs, clock=lambda: now[0])
    free, ends = [0.0] * slots, []
    for k, spent in enumerate(seconds):
        slot = free.index(min(free))
        free[slot] += spent
        ends.append((free[slot], k))
    finish = max(free)
    print(f"time left on {slots} workers, replayed (the run takes {finish:.1f} s):")
    for end, k in sorted(ends):
        now[0] = end
        clock.back(k, seconds[k])
        left = clock.left()
        true = finish - end
        off = "" if true < 1e-9 else f" ({100 * (left - true) / true:+.0f} %)"
        print(f"  at {end:6.1f} s: estimated {left:6.1f} s left, true {true:6.1f} s{off}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default="100x50")
    parser.add_argument("--slots", type=int, default=2)
    args = parser.parse_args()
    nx, ny = (int(v) for v in args.grid.split("x"))
    config = with_overrides(with_grid(load_config(FIG2), nx, ny), about="orbit")
    plan = sweep.plan_sweep(config)
    print(f"fig2 about the orbit at {nx} x {ny}: {len(plan.chunks)} tasks, "
          f"load {os.getloadavg()[0]:.1f} at the start", flush=True)
    sweep.compute_task(config.model, config.solver, plan.omegas[-2:],
                       [plan.rows[0]])  # warm-up: imports
    tasks_table(plan, args.slots)
    print(f"load {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
