"""The ujstab command line: the only module that prints, exits or reads argv."""

import json
import math
import sys
import time

import click
import numpy as np

from . import config as cfg
from . import floquet
from .errors import UjstabError
from .report import write_frequency_tables, write_sweep_outputs
from .resonance import natural_frequencies, resonance_lines
from .sweep import run_sweep


class InputError(click.ClickException):
    """Bad input (config or option): one line on stderr, exit code 2, no traceback."""

    exit_code = 2


def _load(config_path):
    try:
        return cfg.load_config(config_path) if config_path else cfg.default_config()
    except UjstabError as exc:
        raise InputError(str(exc)) from None


def _check_alpha(alpha, option="--alpha"):
    if not (math.isfinite(alpha) and 0.0 <= alpha < math.pi / 2):
        raise InputError(f"option '{option}': the joint angle must satisfy 0 ≤ α < π/2 "
                         f"(1.5708) rad, got {alpha:g}")
    return alpha


def _check_omega(omega, option="--omega"):
    if not (math.isfinite(omega) and omega > 0):
        raise InputError(f"option '{option}': the speed Ω must be > 0, got {omega:g}")
    return omega


def _model(config):
    try:
        return config.model.model()
    except UjstabError as exc:
        raise InputError(str(exc)) from None


config_argument = click.argument("config", required=False, type=click.Path(dir_okay=False))


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ujstab")
def main():
    """Parametric torsional stability of two shafts linked by a U-joint.

    Floquet analysis of the linearized driveline model (MODEL.md): natural frequencies,
    single operating points and stability charts over speed and joint angle.

    Example: ujstab frequencies
    """


@main.command()
@config_argument
@click.option("--alpha", type=float, default=0.0, show_default=True,
              help="Joint angle [rad]; above 0, frequencies of the time-averaged system.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of tables.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Also write table1.csv (frequencies) and table2.csv (Eq. 26) into this "
                   "directory.")
def frequencies(config, alpha, as_json, out_dir):
    """Natural frequencies and Eq. 26 resonance locations (the seed's Tables I–II).

    Without CONFIG the seed's model is used (p = q = 1, γ2 = μ2 = 1, λ = 0). Frequencies
    are in units of sqrt(k1/J1), the unit of the dimensionless speed Ω.

    Example: ujstab frequencies configs/fig2.toml --alpha 0.4
    """
    conf = _load(config)
    _check_alpha(alpha)
    omegas = natural_frequencies(_model(conf), alpha)
    lines = resonance_lines(omegas, orders=(1, 2))
    if out_dir is not None:
        write_frequency_tables(omegas, lines, out_dir)
    if as_json:
        click.echo(json.dumps({
            "alpha": alpha,
            "frequencies": [float(w) for w in omegas],
            "resonances": [{"type": r.type, "i": r.i, "j": r.j, "k": r.k,
                            "omega": float(r.omega)} for r in lines],
        }, indent=2))
        return
    click.echo(_frequency_table(omegas, alpha))
    click.echo()
    click.echo(_resonance_table(lines, len(omegas)))


def _frequency_table(omegas, alpha):
    head = "Natural frequencies" + (f" (time-averaged, α = {alpha:g} rad)" if alpha else "")
    rows = [head, f"{'mode':>6}  {'ω':>10}"]
    rows += [f"{i + 1:>6}  {w:>10.6f}" for i, w in enumerate(omegas)]
    return "\n".join(rows)


def _resonance_table(lines, n_modes):
    by_key = {(r.type, r.i, r.j, r.k): r.omega for r in lines}
    out = []
    for k in (1, 2):
        out.append(f"Resonance locations Ω, order k = {k} (Eq. 26)")
        out.append(f"{'mode':>8}  {'harmonic':>10}  {'subharm.':>10}")
        for i in range(1, n_modes + 1):
            out.append(f"{'Ω_' + str(i) + str(k):>8}  {by_key[('harmonic', i, 0, k)]:>10.4f}  "
                       f"{by_key[('subharmonic', i, 0, k)]:>10.4f}")
        out.append(f"{'pair':>8}  {'sum-type':>10}  {'diff.-type':>10}")
        for i in range(1, n_modes + 1):
            for j in range(i + 1, n_modes + 1):
                out.append(f"{'Ω_' + str(i) + str(j) + str(k):>8}  "
                           f"{by_key[('sum', i, j, k)]:>10.4f}  "
                           f"{by_key[('difference', i, j, k)]:>10.4f}")
        out.append("")
    return "\n".join(out).rstrip()


def _solver_options(fn):
    fn = click.option("--resolution", type=float, default=None,
                      help="Multiply the Magnus step count (error ∝ resolution⁻⁶).")(fn)
    fn = click.option("--method", type=click.Choice(floquet.METHODS), default=None,
                      help="Integrator: magnus6 (fast, |Δρ| ≤ 1e-8) or dop853 (slow reference).")(fn)
    fn = click.option("--tolerance", type=float, default=None,
                      help="Unstable where max|ρ| > 1 + tolerance [default: config, 1e-6].")(fn)
    return fn


@main.command()
@config_argument
@click.option("--omega", type=float, required=True, help="Dimensionless input speed Ω.")
@click.option("--alpha", type=float, required=True, help="Joint angle α [rad].")
@_solver_options
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def point(config, omega, alpha, tolerance, method, resolution, as_json):
    """Floquet multipliers, max|ρ|, verdict and zone type at one operating point.

    Example: ujstab point --omega 0.786 --alpha 0.3
    """
    conf = _load(config)
    _check_omega(omega)
    _check_alpha(alpha)
    if tolerance is not None and not tolerance > 0:
        raise InputError(f"option '--tolerance': must be > 0, got {tolerance:g}")
    if resolution is not None and not resolution > 0:
        raise InputError(f"option '--resolution': must be > 0, got {resolution:g}")
    conf = cfg.with_overrides(conf, tolerance=tolerance, method=method, resolution=resolution)
    model = _model(conf)
    result = floquet.analyze_point(model, omega, alpha, conf.solver.tolerance,
                                   conf.solver.resolution, conf.solver.method)
    if as_json:
        click.echo(json.dumps({
            "omega": omega, "alpha": alpha,
            "model": conf.model.to_toml(), "solver": conf.to_toml()["solver"],
            "multipliers": [[float(r.real), float(r.imag)] for r in result.multipliers],
            "rho_max": result.rho_max, "stable": result.stable, "zone": result.zone,
            "steps": result.steps,
        }, indent=2))
        return
    verdict = "stable" if result.stable else f"UNSTABLE ({result.zone} type)"
    click.echo(f"Ω = {omega:g}, α = {alpha:g} rad   max|ρ| = {result.rho_max:.10f}   {verdict}")
    click.echo(f"tolerance {result.tolerance:g}, method {conf.solver.method}, "
               f"{result.steps} steps per period")
    click.echo(f"{'multiplier ρ':>34}  {'|ρ|':>12}  {'arg ρ / π':>10}")
    for rho in result.multipliers:
        click.echo(f"{rho.real:>16.10f} {rho.imag:+16.10f}i  {abs(rho):>12.10f}  "
                   f"{np.angle(rho) / np.pi:>10.6f}")


def _parse_grid(text):
    try:
        nx, ny = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"option '--grid': must look like 200x100 (NX x NY), got {text!r}") \
            from None
    if nx < 2 or ny < 2:
        raise InputError(f"option '--grid': both counts must be ≥ 2, got {text!r}")
    return nx, ny


class _Progress:
    """Points done, rate and time left on stderr; silent when stderr is not a terminal."""

    def __init__(self):
        self.enabled = sys.stderr.isatty()
        self.start = time.perf_counter()

    def __call__(self, done, total):
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        rate = done / elapsed if elapsed > 0 else 0.0
        left = (total - done) / rate if rate > 0 else float("nan")
        width = 30
        bar = "#" * int(width * done / total)
        click.echo(f"\r[{bar:<{width}}] {done}/{total} points  {rate:,.0f} pts/s  "
                   f"{left:5.0f} s left ", nl=False, err=True)
        if done == total:
            click.echo("", err=True)


@main.command()
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="outputs",
              show_default=True, help="Directory for the chart, tables and resolved config.")
@click.option("--jobs", type=int, default=2, show_default=True, help="Parallel workers.")
@click.option("--grid", default=None, metavar="NXxNY",
              help="Override the number of Ω and y points, e.g. 100x50 for a quick preview.")
def sweep(config, out_dir, jobs, grid):
    """Compute a stability chart over the grid of CONFIG's [sweep] table.

    Writes into --out: NAME.png (the chart with Eq. 26 lines), NAME_grid.csv (every point:
    omega, alpha, length_ratio, rho_max, stable, zone), NAME_resonances.csv (Eq. 26 at α = 0),
    NAME_zones.csv (unstable Ω intervals per row) and NAME.toml (the resolved config).
    Files appear only when all are complete.

    Example: ujstab sweep configs/fig2.toml --grid 200x100
    """
    conf = _load(config)
    if conf.sweep is None:
        raise InputError(f"{config}: key 'sweep': missing; a sweep needs a [sweep] table")
    if conf.name is None:
        raise InputError(f"{config}: key 'name': missing; it names every output file")
    if jobs < 1:
        raise InputError(f"option '--jobs': must be ≥ 1, got {jobs}")
    if grid is not None:
        nx, ny = _parse_grid(grid)
        conf = cfg.with_grid(conf, nx, ny)
    _model(conf)
    result = run_sweep(conf, jobs=jobs, progress=_Progress())
    written = write_sweep_outputs(conf, result, out_dir)
    ny, nx = result.shape
    click.echo(f"{conf.name}: {nx * ny} points ({nx} × {ny}), "
               f"{100 * result.unstable_fraction:.1f}% unstable, {result.seconds:.1f} s "
               f"with {jobs} job{'s' if jobs > 1 else ''} → {written[0]}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
