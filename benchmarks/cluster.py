"""Throughput of the backends on one machine, measured side by side in one run.

The same tasks (the fig2 chart at 200 × 100: 50 tasks of 2 rows × 200 Ω) through
  * local joblib with 1 and 2 jobs (``ujstab sweep --jobs``),
  * a distributed.LocalCluster of 1 worker and of 2 workers (1 thread each) on 127.0.0.1,
    reached through the Dask backend as ``--scheduler`` would,
and the overhead per task of each backend from 200 tasks that do nothing. Each measurement
is the best of ``--repeat`` runs (interleaved). Prints every figure the README quotes.

    .venv/bin/python benchmarks/cluster.py [--grid 200x100] [--repeat 2]
"""

import argparse
import logging
import os
import time
from pathlib import Path

import numpy as np
from distributed import LocalCluster

from ujstab.backends import DaskBackend, LocalBackend, run_plans
from ujstab.config import load_config, with_grid
from ujstab.sweep import plan_sweep

FIG2 = Path(__file__).resolve().parents[1] / "configs" / "fig2.toml"
NOOP_TASKS = 200


def noop():
    return None


def timed_sweep(plan, backend):
    start = time.perf_counter()
    (result,) = run_plans([plan], backend)
    return time.perf_counter() - start, result


def noop_overhead(backend):
    """Seconds per task for tasks that do nothing (dispatch, transfer and collection)."""
    start = time.perf_counter()
    for _ in backend.run(noop, [()] * NOOP_TASKS):
        pass
    return (time.perf_counter() - start) / NOOP_TASKS


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default="200x100")
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    nx, ny = (int(v) for v in args.grid.split("x"))
    logging.getLogger("distributed").setLevel(logging.ERROR)
    plan = plan_sweep(with_grid(load_config(FIG2), nx, ny))
    points = len(plan.rows) * len(plan.omegas)
    tasks = len(plan.chunks)
    print(f"load average before: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
          "(other work on the machine slows every backend alike)")
    print(f"fig2 at {nx} x {ny}: {points} points in {tasks} tasks "
          f"({len(plan.chunks[0])} rows x {nx} Ω per task)")

    clusters = {n: LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                host="127.0.0.1", dashboard_address=None,
                                worker_dashboard_address=None) for n in (1, 2)}
    try:
        setups = {"local joblib, 1 job": lambda: LocalBackend(1),
                  "local joblib, 2 jobs": lambda: LocalBackend(2),
                  "LocalCluster, 1 worker": lambda: DaskBackend(clusters[1].scheduler_address),
                  "LocalCluster, 2 workers": lambda: DaskBackend(clusters[2].scheduler_address)}
        walls = {name: [] for name in setups}
        reference = None
        for name, make in setups.items():  # warm-up: pools started, modules imported
            with make() as backend:
                _, result = timed_sweep(plan, backend)
                if reference is None:
                    reference = result
                same = np.array_equal(result.multipliers.view(np.uint8),
                                      reference.multipliers.view(np.uint8))
                assert same, f"{name}: results differ from the 1-job run"
        for _ in range(args.repeat):
            for name, make in setups.items():
                with make() as backend:
                    walls[name].append(timed_sweep(plan, backend)[0])
        overhead = {}
        for name in ("local joblib, 2 jobs", "LocalCluster, 2 workers"):
            with setups[name]() as backend:
                noop_overhead(backend)
                overhead[name] = min(noop_overhead(backend) for _ in range(args.repeat))
    finally:
        for cluster in clusters.values():
            cluster.close()

    base = min(walls["local joblib, 2 jobs"])
    print(f"\n{'backend':<26}{'wall s':>8}{'points/s':>10}{'ms/task':>9}{'vs joblib 2':>13}")
    for name, runs in walls.items():
        wall = min(runs)
        print(f"{name:<26}{wall:>8.2f}{points / wall:>10.0f}{1e3 * wall / tasks:>9.1f}"
              f"{base / wall:>12.2f}x")
    print(f"\noverhead per task, {NOOP_TASKS} tasks that do nothing:")
    for name, seconds in overhead.items():
        print(f"  {name:<26}{1e3 * seconds:>7.2f} ms")
    one, two = min(walls["LocalCluster, 1 worker"]), min(walls["LocalCluster, 2 workers"])
    print(f"\nLocalCluster 2 workers vs 1: {one / two:.2f}x; one task of this chart takes "
          f"{1e3 * one / tasks:.0f} ms on one worker, so the Dask overhead is "
          f"{100 * overhead['LocalCluster, 2 workers'] / (one / tasks):.1f} % of a task")
    print("all backends gave bit-identical multipliers")
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
