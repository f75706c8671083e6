"""ujstab's speed benchmark (`make bench`): prints every figure the speed issue asks for.

All ratios are measured side by side in this one run. Timings are wall-clock on whatever
machine runs this; the README quotes one run with the machine description.

    python benchmarks/bench.py [--quick] [--forced]

--quick uses smaller grids and fewer reference points (for a smoke run); --forced runs
only section 7, the cost of the forced response.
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

from ujstab import floquet, reduction
from ujstab.config import load_config, with_grid, with_overrides
from ujstab.model import Model
from ujstab.sweep import run_sweep, speed_multipliers

ROOT = Path(__file__).resolve().parents[1]
FIG2 = ROOT / "configs" / "fig2.toml"


def tree_rss_bytes(pid):
    """Resident memory of a process and all its descendants (Linux /proc). [B]

    Walks /proc/PID/task/*/children from ``pid`` down, so a poll costs little CPU next to
    the workers being measured.
    """
    total, stack = 0, [pid]
    while stack:
        p = stack.pop()
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as fh:
                    stack.extend(int(c) for c in fh.read().split())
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
            time.sleep(0.2)
        wall = time.perf_counter() - start
        if proc.returncode != 0:
            raise SystemExit(f"sweep failed: {proc.stderr.read().decode()}")
    return wall, peak


def against_solve_ivp(model, omegas, alphas, every):
    """Same points, both methods. ujstab computes whole chart rows (as a sweep does); every
    ``every``-th point of those rows is also integrated by solve_ivp (DOP853, rtol 1e-10) and
    by a tight DOP853 (rtol 1e-13) that serves as the reference for both.

    Returns (ms per point ujstab, ms per point solve_ivp, max|Δρ| ujstab, max|Δρ| solve_ivp,
    number of compared points).
    """
    start = time.perf_counter()
    rows = [floquet.sorted_multipliers(floquet.monodromies(model, omegas, a)[0]) for a in alphas]
    t_fast = (time.perf_counter() - start) / (len(alphas) * len(omegas))
    fast, slow, ref, t_slow = [], [], [], 0.0
    for a, rho in zip(alphas, rows):
        for i in range(0, len(omegas), every):
            fast.append(abs(rho[i, 0]))
            start = time.perf_counter()
            phi = floquet.dop853_monodromy(model, omegas[i], a, 1e-10)
            t_slow += time.perf_counter() - start
            slow.append(np.max(np.abs(np.linalg.eigvals(phi))))
            tight = floquet.dop853_monodromy(model, omegas[i], a, 1e-13)
            ref.append(np.max(np.abs(np.linalg.eigvals(tight))))
    ref = np.array(ref)
    return (1e3 * t_fast, 1e3 * t_slow / len(ref), np.max(np.abs(np.array(fast) - ref)),
            np.max(np.abs(np.array(slow) - ref)), len(ref))


def previous_orbit_sweep(config, jobs=2):
    """The orbit chart the way issue 8 computed it (each point from the previous Ω's orbit of
    its row, the kinematic motion where that fails, rows shot together column by column, four
    tasks), for a side-by-side timing. Returns (wall s, points without an orbit, CPU s)."""
    import joblib

    from ujstab.sweep import grid_rows

    rows = grid_rows(config)
    omegas = config.sweep.omega.values()
    size = -(-len(rows) // 4)
    chunks = [rows[i : i + size] for i in range(0, len(rows), size)]
    start, cpu = time.perf_counter(), time.process_time()
    out = joblib.Parallel(n_jobs=jobs)(joblib.delayed(_previous_orbit_rows)(config, omegas, c)
                                       for c in chunks)
    wall = time.perf_counter() - start
    return wall, int(sum(np.sum(~ok) for ok in out)), time.process_time() - cpu


def _previous_orbit_rows(config, omegas, rows):
    from ujstab import exact

    model = config.model.model(rows[0][1])
    system = exact.exact_system(model)
    alphas = np.array([a for a, _ in rows])
    d = 2 * model.n_free
    converged = np.zeros((len(rows), len(omegas)), dtype=bool)
    guesses = None
    for col, omega in enumerate(omegas):
        found = exact.periodic_orbits(model, omega, alphas, guesses, config.solver.tolerance,
                                      system=system)
        guesses = np.array([f.initial_state if f.success else np.full(d, np.nan)
                            for f in found])
        converged[:, col] = [f.success for f in found]
    return converged


def response_overhead(config, rows=16, repeats=3):
    """CPU seconds of a kinematic chart's rows without and with the forced response, measured
    side by side: ``rows`` rows spread over the chart, each computed alternately by
    sweep.compute_row (multipliers only, the chart before issue 14) and
    sweep.compute_response_row (multipliers + forced response), ``repeats`` times; the
    fastest of each is kept, so that load from other processes on a shared machine
    inflates neither side. One process (the chart's workers run rows the same way).
    Returns (CPU s only ρ, CPU s with the response, rows measured)."""
    from ujstab.sweep import compute_response_row, compute_row, grid_rows

    all_rows = grid_rows(config)
    picked = all_rows[:: max(1, len(all_rows) // rows)]
    omegas = config.sweep.omega.values()
    compute_response_row(config.model, config.solver, omegas, *picked[0])  # warm-up
    totals = np.zeros(2)
    for alpha, ratio in picked:
        best = np.full(2, np.inf)
        for _ in range(repeats):
            for i, fn in enumerate((compute_row, compute_response_row)):
                cpu = time.process_time()
                fn(config.model, config.solver, omegas, alpha, ratio)
                best[i] = min(best[i], time.process_time() - cpu)
        totals += best
    return totals[0], totals[1], len(picked)


def forced_cost(quick):
    """Section 7: the cost of the forced response (issue 14's target: at most 30 % more)."""
    print("7. cost of the forced response (issue 14): the same chart rows, multipliers only")
    print("   (the kinematic chart before issue 14) against multipliers + forced response;")
    print("   rows interleaved, fastest of 3 each, CPU s in one process")
    print(f"{'chart':>18} {'rows':>5} {'only ρ s':>9} {'with response s':>16} {'ratio':>6}")
    truck = load_config(ROOT / "configs" / "truck_driveshaft.toml")
    damped = load_config(ROOT / "configs" / "damped.toml")
    for name, c in (("fig2 400 Ω", load_config(FIG2)), ("damped 400 Ω", damped),
                    ("truck 400 rpm", truck)):
        base, forced, rows = response_overhead(c, rows=4 if quick else 16)
        print(f"{name:>18} {rows:>5} {base:>9.2f} {forced:>16.2f} {forced / base:>6.2f}")
    # a reduced model (modes = "auto", p = q = 10): each speed's basis, 22 to 48 states
    reduced = with_grid(load_config(ROOT / "configs" / "damped_converged.toml"), 200, 100)
    base, forced, rows = response_overhead(reduced, rows=1 if quick else 3, repeats=2)
    print(f"{'damped conv. 200 Ω':>18} {rows:>5} {base:>9.2f} {forced:>16.2f} "
          f"{forced / base:>6.2f}")
    print()


def row_cost(model, alpha=0.5, count=200):
    """Seconds per point of one batched row of ``count`` Ω values in [0.05, 6] (one core)."""
    omegas = np.linspace(0.05, 6.0, count)
    start = time.perf_counter()
    floquet.monodromies(model, omegas, alpha)
    return (time.perf_counter() - start) / count


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--forced", action="store_true",
                        help="run only section 7 (the cost of the forced response, issue 14)")
    parser.add_argument("--converged-only", action="store_true",
                        help="run only section 6 (the converged damped chart, issue 12)")
    args = parser.parse_args()
    if args.converged_only:
        converged(args.quick)
        return
    quick = args.quick
    if args.forced:
        forced_cost(quick)
        return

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
        size = grid or f"{full[0]}x{full[1]}"
        print(f"{size:>10} {jobs:>5} {wall:>8.2f} {chart_points / wall:>10.0f} "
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
    model = conf.model.model()
    omegas = conf.sweep.omega.values()
    alphas = (0.3, 0.9) if quick else (0.2, 0.5, 0.8, 1.1)
    t_fast, t_ivp, err_fast, err_ivp, count = against_solve_ivp(
        model, omegas, alphas, every=80 if quick else 20)
    start = time.perf_counter()
    for a in alphas:
        for w in omegas[::20]:
            floquet.analyze_point(model, w, a)
    t_single = 1e3 * (time.perf_counter() - start) / (len(alphas) * len(omegas[::20]))
    t_chart = 1e3 * walls[2] * 2 / chart_points  # core-ms per point of the whole chart, with I/O
    print(f"   rows α = {alphas} of fig2, {len(omegas)} Ω each; {count} of their points compared")
    print(f"{'method':>34} {'ms/point':>9} {'ratio':>8} {'max|Δρ| vs rtol-1e-13 ref':>26}")
    print(f"{'solve_ivp DOP853 rtol 1e-10':>34} {t_ivp:>9.3f} {1:>8.0f} {err_ivp:>26.1e}")
    print(f"{'ujstab, chart rows (as a sweep)':>34} {t_fast:>9.3f} {t_ivp / t_fast:>8.0f} "
          f"{err_fast:>26.1e}")
    print(f"{'ujstab, one point per call':>34} {t_single:>9.3f} {t_ivp / t_single:>8.0f}")
    print(f"{'ujstab, whole fig2 CLI run':>34} {t_chart:>9.3f} {t_ivp / t_chart:>8.0f}")
    print("   (chart rows is the like-for-like figure; the CLI line adds worker start-up,")
    print("    the chart and CSV output)")
    print()

    print("4. about the exact periodic orbit: fig2 at 200 x 100, 2 jobs; issue 14's start from")
    print("   the linear forced response (all points in one batch) against issue 8's continuation")
    print("   from the previous Ω (kinematic fallback), same grid, same run")
    small = with_grid(conf, 50, 25) if quick else with_grid(conf, 200, 100)
    kin = run_sweep(small, jobs=2)
    orb = run_sweep(with_overrides(small, about="orbit"), jobs=2)
    old_wall, old_failed, old_cpu = previous_orbit_sweep(small)
    print(f"{'analysis':>26} {'wall s':>8} {'ms/point':>9} {'no orbit':>9} {'share':>7}")
    size = orb.rho_max.size
    without = int(np.sum(orb.orbit != "converged"))
    for name, wall, failed in (("kinematic", kin.seconds, 0),
                               ("orbit, previous Ω start", old_wall, old_failed),
                               ("orbit, forced-response", orb.seconds, without)):
        print(f"{name:>26} {wall:>8.2f} {1e3 * wall / size:>9.3f} {failed:>9} "
              f"{100 * failed / size:>6.2f}%")
    print(f"   speed-up of the forced-response start: {old_wall / orb.seconds:.2f}x; "
          f"orbit / kinematic cost {orb.seconds / kin.seconds:.0f}x")
    print(f"   points without an orbit: {int(np.sum(orb.orbit == 'failed'))} failed, "
          f"{int(np.sum(orb.orbit == 'resonant'))} resonant")
    print()

    forced_cost(quick)

    print("5. larger models: batched row of 200 Ω at α = 0.5, one core")
    print(f"{'p = q':>6} {'states':>7} {'ms/point':>9}")
    for n in (1, 2, 4):
        m = Model(elements=(n, n))
        print(f"{n:>6} {2 * m.n_free:>7} {1e3 * row_cost(m):>9.3f}")
    print()
    converged(quick)


def converged(quick):
    """Section 6 (issue 12): configs/damped_converged.toml (p = q = 10, modes = "auto") at
    200 x 100 on 2 jobs. The full p = q = 10 model is computed on a subset (three rows, every
    fifth Ω of them), the reduced model on the same points at the config's resolution (as the
    chart) and at 1, all in this process: CPU ms per point side by side, the full chart's time
    scaled from them, and the reduced chart's accuracy against the full model (resolution 1)
    on those points."""
    conf = load_config(ROOT / "configs" / "damped_converged.toml")
    nx, ny = (50, 20) if quick else (200, 100)
    grid = with_grid(conf, nx, ny)
    reduced_model = grid.model.model()
    nodal = reduced_model.full
    bases = [part for part, _ in reduction.speed_groups(reduced_model, grid.sweep.omega.values())]
    print(f"6. converged damped fig2 (p = q = 10, modes = \"auto\": {len(bases)} bases chosen "
          f"speed by speed, {bases[0].modes} to {bases[-1].modes} modes, {bases[0].n_free} to "
          f"{bases[-1].n_free} coordinates instead of {nodal.n_free}) at {nx} x {ny}, 2 jobs")
    for name, m in (("smallest", bases[0]), ("largest", bases[-1]), ("full", nodal)):
        w_max, c_max = floquet.model_rates(m)
        print(f"   {name:>8}: {2 * m.n_free} states, highest frequency ω_max = {w_max:.1f}, "
              f"largest damping rate c_max = {c_max:.1f} (they set the step count)")
    run_sweep(with_grid(conf, 8, 4), jobs=2)  # warm-up
    reduced = run_sweep(grid, jobs=2)
    print(f"   reduced, whole chart: {reduced.seconds:.1f} s wall on this machine "
          f"({1e3 * reduced.seconds / (nx * ny):.2f} ms per point), "
          f"{100 * reduced.unstable_fraction:.1f} % unstable")
    rows = [ny // 6, ny // 2, (5 * ny) // 6]
    columns = slice(2, None, 5)
    omegas = reduced.omega[columns]
    cpu, steps, rho = {}, {}, {}
    resolution = grid.solver.resolution
    runs = (("reduced", reduced_model, resolution), ("reduced r=1", reduced_model, 1.0),
            ("full", nodal, 1.0))
    for name, m, r in runs:
        start = time.process_time()
        out = [speed_multipliers(m, omegas, a, r) for a in reduced.alpha[rows]]
        cpu[name] = 1e3 * (time.process_time() - start) / (len(rows) * len(omegas))
        steps[name] = np.mean([s for _, s in out])
        rho[name] = [np.abs(r[:, 0]) for r, _ in out]
    points = nx * ny
    print(f"   rows α = {', '.join(f'{a:.3f}' for a in reduced.alpha[rows])} rad, every fifth Ω "
          f"({len(omegas)} per row), one process, CPU ms per point (reduced: the config's "
          f"resolution {resolution:g}, and 1; full: 1):")
    for name in ("reduced", "reduced r=1", "full"):
        print(f"   {name:>11}: {cpu[name]:8.1f} ms per point, {steps[name]:6.0f} Magnus steps "
              f"on average; whole chart on an idle 2-core machine ≈ "
              f"{cpu[name] * points / 2e3:.0f} s")
    print(f"   full / reduced: {cpu['full'] / cpu['reduced']:.1f}x per point on these rows "
          f"({cpu['full'] / cpu['reduced r=1']:.1f}x at resolution 1); the whole chart: "
          f"{cpu['full'] * points / 2e3 / reduced.seconds:.0f}x (goal for the chart: under 120 s)")
    for a, row, full_rho, red_rho in zip(reduced.alpha[rows], rows, rho["full"], rho["reduced"]):
        error = np.max(np.abs(reduced.rho_max[row, columns] - full_rho))
        differ = int(np.sum(reduced.unstable[row, columns] != (full_rho > 1 + reduced.tolerance)))
        same = np.max(np.abs(red_rho - reduced.rho_max[row, columns]))
        print(f"   α = {a:.3f}: max|Δ max|ρ|| reduced vs full {error:.2e} (goal 5e-4 for "
              f"α ≤ 0.8), verdicts differ at {differ} of {len(omegas)} points "
              f"(chart vs recomputed reduced: {same:.0e})")


if __name__ == "__main__":
    main()
