"""Throughput of the backends on one machine, measured side by side in one run.

The same tasks (the fig2 chart at 200 × 100: 50 tasks of 2 rows × 200 Ω) through
  * local joblib with 1 and 2 jobs (``ujstab sweep --jobs``),
  * a distributed.LocalCluster of 1 worker and of 2 workers (1 thread each) on 127.0.0.1,
    reached through the Dask backend as ``--scheduler`` would,
and the overhead per task of each backend from 200 tasks that do nothing. Each measurement
is the best of ``--repeat`` runs, the backends interleaved, after one warm-up run each (pools
started, modules imported on the workers). Prints every figure the README quotes.

Besides wall time it counts CPU time (user + system) of this process and all its descendants
(the joblib workers, the Dask nannies and workers; the LocalCluster's scheduler runs in this
process), so on a shared machine the work done per point is still measured honestly: CPU time
does not grow with the machine's load the way wall time does. The idle-machine estimate of a
backend is its CPU time spread over its parallel workers (at most the cores).

    nice -n 10 .venv/bin/python benchmarks/cluster.py [--grid 200x100] [--repeat 2]
"""

import argparse
import logging
import os
import time
from pathlib import Path

import numpy as np
import psutil  # a dependency of distributed
from distributed import LocalCluster

from ujstab.backends import DaskBackend, LocalBackend, run_plans
from ujstab.config import load_config, with_grid
from ujstab.sweep import plan_sweep

FIG2 = Path(__file__).resolve().parents[1] / "configs" / "fig2.toml"
NOOP_TASKS = 200


def noop():
    return None


def cpu_seconds():
    """User + system CPU seconds of this process and every live descendant, {pid: seconds}."""
    me = psutil.Process()
    seconds = {}
    for proc in [me, *me.children(recursive=True)]:
        try:
            times = proc.cpu_times()
        except psutil.Error:  # gone meanwhile
            continue
        seconds[proc.pid] = times.user + times.system
    return seconds


def cpu_since(before):
    """CPU seconds used since ``before`` (a :func:`cpu_seconds`), new processes counted whole."""
    after = cpu_seconds()
    return sum(t - before.get(pid, 0.0) for pid, t in after.items())


def measured(run):
    """(wall seconds, CPU seconds of all processes) of ``run()``."""
    cpu = cpu_seconds()
    start = time.perf_counter()
    run()
    return time.perf_counter() - start, cpu_since(cpu)


def noop_overhead(backend):
    """(wall, CPU) seconds per task for tasks that do nothing (dispatch, transfer, collection)."""
    wall, cpu = measured(lambda: [None for _ in backend.run(noop, [()] * NOOP_TASKS)])
    return wall / NOOP_TASKS, cpu / NOOP_TASKS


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
    cores = len(os.sched_getaffinity(0))
    print(f"load average before: {os.getloadavg()[0]:.1f} on {cores} cores "
          "(other work on the machine slows every backend's wall time alike)")
    print(f"fig2 at {nx} x {ny}: {points} points in {tasks} tasks "
          f"({len(plan.chunks[0])} rows x {nx} Ω per task)", flush=True)

    clusters = {n: LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                host="127.0.0.1", dashboard_address=None,
                                worker_dashboard_address=None) for n in (1, 2)}
    try:
        setups = {"local joblib, 1 job": (lambda: LocalBackend(1), 1),
                  "local joblib, 2 jobs": (lambda: LocalBackend(2), 2),
                  "LocalCluster, 1 worker": (lambda: DaskBackend(clusters[1].scheduler_address),
                                             1),
                  "LocalCluster, 2 workers": (lambda: DaskBackend(clusters[2].scheduler_address),
                                              2)}
        with setups["local joblib, 2 jobs"][0]() as backend:  # start the loky workers
            run_plans([plan_sweep(with_grid(load_config(FIG2), 10, 4))], backend)
        idle = measured(lambda: time.sleep(3.0))[1] / 3.0  # what every run also counts
        runs = {name: [] for name in setups}
        reference = None
        for name, (make, _) in setups.items():  # warm-up, and the bit-identity check
            with make() as backend:
                (result,) = run_plans([plan], backend)
            if reference is None:
                reference = result
            same = np.array_equal(result.multipliers.view(np.uint8),
                                  reference.multipliers.view(np.uint8))
            assert same, f"{name}: results differ from the 1-job run"
        for repeat in range(args.repeat):
            for name, (make, _) in setups.items():
                with make() as backend:
                    wall, cpu = measured(lambda b=backend: run_plans([plan], b))
                runs[name].append((wall, cpu))
                print(f"  run {repeat + 1}, {name}: {wall:.2f} s wall, {cpu:.2f} s CPU, "
                      f"load {os.getloadavg()[0]:.1f}", flush=True)
        overhead = {}
        for name in ("local joblib, 2 jobs", "LocalCluster, 2 workers"):
            with setups[name][0]() as backend:
                noop_overhead(backend)  # warm-up
                overhead[name] = min(noop_overhead(backend) for _ in range(args.repeat))
    finally:
        for cluster in clusters.values():
            cluster.close()

    best = {name: min(r, key=lambda x: x[0]) for name, r in runs.items()}
    cpu = {name: min(c for _, c in r) for name, r in runs.items()}
    base = best["local joblib, 2 jobs"][0]
    print(f"\n{'backend':<26}{'wall s':>8}{'points/s':>10}{'vs joblib 2':>12}"
          f"{'CPU s':>8}{'CPU µs/pt':>10}{'idle est. pts/s':>16}")
    for name, (wall, _) in best.items():
        parallel = min(setups[name][1], cores)
        print(f"{name:<26}{wall:>8.2f}{points / wall:>10.0f}{base / wall:>11.2f}x"
              f"{cpu[name]:>8.2f}{1e6 * cpu[name] / points:>10.0f}"
              f"{points * parallel / cpu[name]:>16.0f}")
    print(f"\noverhead per task, {NOOP_TASKS} tasks that do nothing:")
    for name, (wall, cpu_task) in overhead.items():
        print(f"  {name:<26}{1e3 * wall:>7.2f} ms wall, {1e3 * cpu_task:>6.2f} ms CPU")
    one, two = best["LocalCluster, 1 worker"][0], best["LocalCluster, 2 workers"][0]
    task_cpu = cpu["local joblib, 1 job"] / tasks
    dask_cpu = overhead["LocalCluster, 2 workers"][1]
    print(f"\nLocalCluster 2 workers vs 1 (wall): {one / two:.2f}x; joblib 2 jobs vs 1 (wall): "
          f"{best['local joblib, 1 job'][0] / base:.2f}x")
    print(f"one task of this chart costs {1e3 * task_cpu:.0f} ms CPU (1 job), so the Dask "
          f"overhead of {1e3 * dask_cpu:.2f} ms CPU per task is {100 * dask_cpu / task_cpu:.1f} "
          "% of a task")
    print(f"CPU per point, Dask vs joblib (2 each): "
          f"{cpu['LocalCluster, 2 workers'] / cpu['local joblib, 2 jobs']:.2f}x")
    print(f"background CPU of the idle processes (clusters, pools): {1e3 * idle:.0f} ms per "
          "second, included in every CPU figure above")
    print("all backends gave bit-identical multipliers")
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
