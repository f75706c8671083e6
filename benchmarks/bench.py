"""ujstab's speed benchmark (`make bench`): prints every figure the speed issue asks for.

All ratios are measured side by side in this one run. Timings are wall-clock on whatever
machine runs this; the README quotes one run with the machine description.

    python benchmarks/bench.py [--quick]

--quick uses smaller grids and fewer reference points (for a smoke run).
"""

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ujstab import floquet
from ujstab.config import load_config, with_grid
from ujstab.model import Model
from ujstab.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[1]
FIG2 = ROOT / "configs" / "fig2.toml"


def tree_rss_bytes(pid):
    """Resident memory of a process and all its descendants (Linux /proc). [B]"""
    children = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
                children.setdefault(int(fields[1]), []).append(int(entry))
            except OSError:
                pass
    total, stack = 0, [pid]
    while stack:
        p = stack.pop()
        stack.extend(children.get(p, []))
        try:
            with open(f"/proc/{p}/status") as fh:
                for line in fh:
                    if line.startswith("VmRSS:"):
                        total += int(line.split()[1]) * 1024
        except OSError:
            pass
    return total


def run_cli_sweep(config, jobs, grid=None):
    """Time `ujstab sweep` end to end in a subprocess; returns (wall s, peak tree RSS B)."""
    exe = Path(sys.executable).with_name("ujstab")
    with tempfile.TemporaryDirectory() as out:
        cmd = [str(exe), "sweep", str(config), "--out", out, "--jobs", str(jobs)]
        if grid:
            cmd += ["--grid", grid]
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        peak = 0
        while proc.poll() is None:
            peak = max(peak, tree_rss_bytes(proc.pid))
            time.sleep(0.05)
        wall = time.perf_counter() - start
        if proc.returncode != 0:
            raise SystemExit(f"sweep failed: {proc.stderr.read().decode()}")
    return wall, peak


def sample_points(count, seed=7):
    """Points spread over the chart range: (Ω, α) pairs, Ω ∈ [0.1, 6], α ∈ [0, 1.2]."""
    rng = np.random.default_rng(seed)
    return list(zip(rng.uniform(0.1, 6.0, count), rng.uniform(0.0, 1.2, count)))


def accuracy_and_cost(model, points):
    """Per-point cost and max |Δ max|ρ|| of Magnus-6 and of DOP853 (rtol 1e-10), both
    against a tight DOP853 reference (rtol 1e-13)."""
    ref = [np.max(np.abs(np.linalg.eigvals(floquet.dop853_monodromy(model, w, a, 1e-13))))
           for w, a in points]
    start = time.perf_counter()
    ivp = [np.max(np.abs(np.linalg.eigvals(floquet.dop853_monodromy(model, w, a, 1e-10))))
           for w, a in points]
    t_ivp = (time.perf_counter() - start) / len(points)
    start = time.perf_counter()
    single = [floquet.analyze_point(model, w, a).rho_max for w, a in points]
    t_single = (time.perf_counter() - start) / len(points)
    err_ivp = np.max(np.abs(np.array(ivp) - ref))
    err_magnus = np.max(np.abs(np.array(single) - ref))
    return t_ivp, t_single, err_ivp, err_magnus


def row_cost(model, alpha=0.5, count=200):
    """Seconds per point of one batched row of ``count`` Ω values in [0.05, 6] (one core)."""
    omegas = np.linspace(0.05, 6.0, count)
    start = time.perf_counter()
    floquet.monodromies(model, omegas, alpha)
    return (time.perf_counter() - start) / count


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    quick = args.quick

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, "
          f"{platform.python_implementation()} {platform.python_version()}, "
          f"numpy {np.__version__}")
    print()

    conf = load_config(FIG2)
    full = (conf.sweep.omega.num, conf.sweep.y_axis.num)
    print("1. fig2 chart end to end (`ujstab sweep configs/fig2.toml`, PNG and CSVs included)")
    grid = "100x50" if quick else None
    chart_points = 5000 if quick else full[0] * full[1]
    print(f"{'grid':>10} {'jobs':>5} {'wall s':>8} {'points/s':>10} {'peak MB':>8}")
    walls = {}
    for jobs in (2, 1):
        wall, peak = run_cli_sweep(FIG2, jobs, grid)
        walls[jobs] = wall
        print(f"{grid or '%dx%d' % full:>10} {jobs:>5} {wall:>8.2f} {chart_points / wall:>10.0f} "
              f"{peak / 2**20:>8.0f}")
    print(f"   speed-up of 2 jobs over 1: {walls[1] / walls[2]:.2f}x")
    print()

    print("2. cost per point as the grid grows (run_sweep, 2 jobs, no file output)")
    print(f"{'grid':>10} {'points':>8} {'wall s':>8} {'us/point':>9}")
    run_sweep(with_grid(conf, 20, 10), jobs=2)  # warm-up: start the workers once
    for nx, ny in ([(50, 25), (100, 50)] if quick else [(100, 50), (200, 100), (400, 200)]):
        result = run_sweep(with_grid(conf, nx, ny), jobs=2)
        print(f"{f'{nx}x{ny}':>10} {nx * ny:>8} {result.seconds:>8.2f} "
              f"{1e6 * result.seconds / (nx * ny):>9.1f}")
    print()

    print("3. against scipy solve_ivp (DOP853, rtol 1e-10), same points, one core")
    model = Model()
    points = sample_points(6 if quick else 30)
    t_ivp, t_single, err_ivp, err_magnus = accuracy_and_cost(model, points)
    t_row = row_cost(model)
    t_chart = walls[2] * 2 / chart_points  # core-seconds per point of the whole chart, with I/O
    print(f"{'method':>34} {'ms/point':>9} {'ratio':>8} {'max|Δρ| vs rtol-1e-13 ref':>26}")
    print(f"{'solve_ivp DOP853 rtol 1e-10':>34} {1e3 * t_ivp:>9.3f} {1:>8.0f} {err_ivp:>26.1e}")
    print(f"{'ujstab, one point per call':>34} {1e3 * t_single:>9.3f} "
          f"{t_ivp / t_single:>8.0f} {err_magnus:>26.1e}")
    print(f"{'ujstab, batched row of 200':>34} {1e3 * t_row:>9.3f} {t_ivp / t_row:>8.0f}")
    print(f"{'ujstab, fig2 chart (core-s/point)':>34} {1e3 * t_chart:>9.3f} "
          f"{t_ivp / t_chart:>8.0f}")
    print("   (the per-point figure of the speed target is the batched row: that is how a sweep")
    print("    computes; the chart line adds worker start-up, eigenvalues and file output)")
    print()

    print("4. larger models: batched row of 200 Ω at α = 0.5, one core")
    print(f"{'p = q':>6} {'states':>7} {'ms/point':>9}")
    for n in (1, 2, 4):
        m = Model(elements=(n, n))
        print(f"{n:>6} {2 * m.n_free:>7} {1e3 * row_cost(m):>9.3f}")


if __name__ == "__main__":
    main()
