"""An orbit chart's tasks: CPU time against predicted cost, the time left, the lead's overhead.

fig2 about the exact orbit (``ujstab sweep configs/fig2.toml --about orbit --grid NXxNY``):

  * every task of the plan computed here, one after the other, in this process (CPU time of
    this process: the machine's load does not enter it the way it enters wall time), beside
    its predicted cost (:meth:`ujstab.sweep.SweepPlan.cost`); the ratio measured/predicted
    of every task, and its spread (max/min), is the accuracy of the time left once the
    first task is back;
  * the time left of the progress lines played out with those CPU times as the tasks'
    durations on ``--slots`` workers (:class:`ujstab.backends._Clock`, as ``run_plans``
    uses it), against the true time left at every report;
  * with ``--lead``: the lead task's overhead, side by side in one run: the lead task and
    the next (which carries the rest of the first row) against that next task with the
    whole first row instead, alternated ``--repeat`` times (best of each), and the first
    row's bytes compared between the two.

    nice -n 10 .venv/bin/python benchmarks/orbit_tasks.py [--grid 100x50] [--lead]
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
    print(f"{'task':>4} {'rows':>5} {'alpha':>13} {'predicted':>9} {'CPU':>7} {'ratio':>6}")
    seconds, costs = [], []
    for i in order:
        chunk = plan.chunks[i]
        spent, _ = cpu(chunk, plan)
        seconds.append(spent)
        costs.append(plan.cost(i))
        alphas = [row[0] for row in chunk]
        print(f"{i:>4} {len(chunk):>5} {min(alphas):5.3f}–{max(alphas):5.3f} "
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


def lead_overhead(plan, repeat):
    """The lead's CPU cost against the first row shot whole in the next task."""
    lead, rest = plan.chunks[0], plan.chunks[1]
    whole = [plan.rows[0]] + rest[1:]
    best = {"lead": np.inf, "next": np.inf, "whole": np.inf}
    for _ in range(repeat):
        for name, task in (("lead", lead), ("next", rest), ("whole", whole)):
            spent, output = cpu(task, plan)
            best[name] = min(best[name], spent)
            if name == "lead":
                tail = output[0]
            elif name == "next":
                head = output[0]
            else:
                row = output[0]
    joined = sweep._joined([head, tail])
    same = all(a.tobytes() == b.tobytes() for a, b in zip(joined[:4], row[:4])) and all(
        joined[4][k].tobytes() == row[4][k].tobytes() for k in row[4])
    first = lead[0][2]
    print(f"lead: Ω from column {first} of {len(plan.omegas)} of row α = {lead[0][0]:g}: "
          f"{best['lead']:.2f} s CPU (predicted {plan.cost(0):.2f} s)")
    extra = best["lead"] + best["next"] - best["whole"]
    print(f"next task with the rest of the row {best['next']:.2f} s, with the whole row "
          f"{best['whole']:.2f} s: the lead costs {extra:+.2f} s CPU "
          f"({100 * extra / best['whole']:+.1f} % of that task); first row's bytes "
          f"{'identical' if same else 'DIFFER'}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default="100x50")
    parser.add_argument("--slots", type=int, default=2)
    parser.add_argument("--lead", action="store_true", help="only the lead's overhead")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    nx, ny = (int(v) for v in args.grid.split("x"))
    config = with_overrides(with_grid(load_config(FIG2), nx, ny), about="orbit")
    plan = sweep.plan_sweep(config)
    print(f"fig2 about the orbit at {nx} x {ny}: {len(plan.chunks)} tasks, "
          f"load {os.getloadavg()[0]:.1f} at the start", flush=True)
    sweep.compute_task(config.model, config.solver, plan.omegas[-2:],
                       [plan.rows[0]])  # warm-up: imports
    if args.lead:
        lead_overhead(plan, args.repeat)
    else:
        tasks_table(plan, args.slots)
    print(f"load {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
