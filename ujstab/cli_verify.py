"""The `verify` and `simulate` commands: check an operating point against the exact equations.

Both are plain click commands; ``ujstab.cli`` registers them on its group. The numerics live
in :mod:`ujstab.exact` (docs/theory.md §9–10); this module only parses options, prints and writes
files (a PNG through matplotlib's Figure API and a CSV, both renamed into place when complete).
"""

import csv
import math
import time

import click
import numpy as np

from . import floquet
from .cli_options import chart_options, point_options
from .cli_types import Ranged

MIN_GROWTH_PERIODS = 6  # = exact.MIN_GROWTH_PERIODS (not imported here: scipy.integrate)

config_argument = click.argument("config", required=False, type=click.Path(dir_okay=False))


def _point_inputs(config, omega, rpm, alpha, alpha_deg, tolerance):
    """Config, model, the checked point (Ω, α) and the tolerance; bad input raises the CLI's
    one-line error. A chain without --alpha/--alpha-deg keeps its config's joint angles (α
    reports the angle of the joint a sweep would vary); with one, α sets the joints the
    sweep's α axis would set (docs/theory.md §13)."""
    from . import api, exact
    from .cli import (
        InputError,
        _chain_point,
        _is_chain,
        _load,
        _model,
        _operating_point,
        _option_error,
    )
    from .errors import ArgumentError, UjstabError

    conf = _load(config)
    if conf.model.modes is not None:
        from .reduction import EXACT_REFUSAL

        raise InputError(f"{config}: key '{conf.model.table}.modes': {EXACT_REFUSAL}")
    model = _model(conf)
    chain = _is_chain(conf)
    if chain and alpha is None and alpha_deg is None:  # the config's joint angles
        omega, _ = _operating_point(conf, omega, rpm, 0.0, None)
        alpha = None
    else:
        omega, alpha = _operating_point(conf, omega, rpm, alpha, alpha_deg)
    if chain:
        model, alpha = _chain_point(conf, model, alpha)
    try:
        tol = api.solver_settings(conf, tolerance=tolerance).tolerance
    except ArgumentError as exc:
        raise _option_error(exc) from None
    try:
        omega_max, damping = floquet.model_rates(model)
        exact.step_count(omega, alpha, omega_max, conf.solver.resolution, damping)
    except UjstabError as exc:
        raise InputError(f"options '--omega', '--alpha': {exc}" if isinstance(
            exc, floquet.SolverRangeError) else str(exc)) from None
    return conf, model, omega, alpha, tol


def _physical_time(conf, omega):
    """Seconds of one period π of τ (half a revolution of the input shaft) for a [physical]
    config, else None: τ = Ω0 t with Ω0 = Ω √(k1/J1) [rad/s]."""
    from .cli import _physical

    physical = _physical(conf)
    return None if physical is None else math.pi / (omega * physical.speed_unit)


def _verdict(stable, zone):
    if stable is None:
        return "no verdict"
    return "stable" if stable else f"UNSTABLE ({zone} type)"


def _complex_pairs(values):
    return [[float(v.real), float(v.imag)] for v in values]


@click.command(short_help="Check one point against the exact nonlinear equations.")
@config_argument
@point_options
@click.option("--tolerance", type=float, default=None,
              help="Unstable where max|ρ| > 1 + tolerance [default: config, 1e-6].")
@click.option("--reference", is_flag=True,
              help="Shoot with scipy's DOP853 (rtol 1e-12) instead of the fast RK8 (slow).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def verify(config, omega, rpm, alpha, alpha_deg, tolerance, reference, as_json):
    """Check a linearized verdict against the exact nonlinear equations.

    Finds the periodic orbit of the exact equations (docs/theory.md §9, exact joint kinematics) by
    shooting from the kinematic motion, and compares the Floquet multipliers about that orbit
    with those of the linearized model (§5). Prints both sets, max|ρ| of each, whether the
    verdicts agree, and the orbit's size: peak twist of each shaft and peak fluctuation of the
    output speed. Where Newton finds no orbit it says so, and why, and gives no verdict.
    With a [physical] CONFIG the point may be given as --rpm and --alpha-deg, and the period
    of the excitation (half a revolution) is also given in seconds.

    Example: ujstab verify --omega 2.55 --alpha 0.8
    """
    from . import exact
    from .cli import _where, json_text

    conf, model, omega, alpha, tol = _point_inputs(config, omega, rpm, alpha, alpha_deg,
                                                   tolerance)
    if getattr(conf.model, "joints", None) is not None:
        _verify_chain(conf, model, omega, alpha, tol, as_json)
        return
    start = time.perf_counter()
    linear = floquet.analyze_point(model, omega, alpha, tol, conf.solver.resolution,
                                   conf.solver.method)
    orbit = exact.periodic_orbit(model, omega, alpha, tolerance=tol,
                                 resolution=conf.solver.resolution,
                                 method="dop853" if reference else "rk8")
    seconds = time.perf_counter() - start
    period = _physical_time(conf, omega)
    agree = None if orbit.stable is None else bool(orbit.stable == linear.stable)
    if as_json:
        physical = {} if period is None else {
            "speed_rpm": float(conf.model.rpm_from_omega(omega)),
            "alpha_deg": math.degrees(alpha), "period_s": period}
        click.echo(json_text({
            "omega": omega, "alpha": alpha, **physical, "seconds": seconds,
            "model": conf.model.to_toml(), "tolerance": tol,
            "linearized": {"multipliers": _complex_pairs(linear.multipliers),
                           "rho_max": linear.rho_max, "stable": bool(linear.stable),
                           "zone": linear.zone},
            "orbit": {"success": orbit.success, "status": orbit.status,
                      "message": orbit.message, "residual": orbit.residual,
                      "iterations": orbit.iterations, "method": "dop853" if reference else "rk8",
                      "multipliers": _complex_pairs(orbit.multipliers) if orbit.success else None,
                      "rho_max": orbit.rho_max if orbit.success else None,
                      "stable": orbit.stable, "zone": orbit.zone,
                      "peak_twist": list(orbit.peak_twist) if orbit.success else None,
                      "peak_speed_fluctuation":
                          orbit.peak_speed_fluctuation if orbit.success else None},
            "agree": agree,
        }))
        return

    click.echo(f"{_where(omega, alpha, conf)}   (tolerance {tol:g}; computed in "
               f"{seconds:.2f} s)")
    if period is not None:
        click.echo(f"period of the excitation (half a revolution): {period * 1e3:.4g} ms")
    click.echo(f"{'':<10}{'linearized (§5)':>30}  {'exact orbit (§9–10)':>30}")
    exact_rho = f"{orbit.rho_max:.10f}" if orbit.success else "—"
    click.echo(f"{'max|ρ|':<10}{linear.rho_max:>30.10f}  {exact_rho:>30}")
    click.echo(f"{'verdict':<10}{_verdict(linear.stable, linear.zone):>30}  "
               f"{_verdict(orbit.stable, orbit.zone):>30}")
    if agree is None:
        click.echo(f"verdicts: cannot compare — no periodic orbit found: {orbit.message}")
        return
    if agree:
        click.echo("verdicts agree")
    else:
        click.echo("verdicts DISAGREE: the orbit's forced twist changes the stability; "
                   "trust the exact orbit")
    twist1, twist2 = orbit.peak_twist
    click.echo(f"orbit: {orbit.message}; peak twist shaft 1 {twist1:.4g} rad, shaft 2 "
               f"{twist2:.4g} rad; peak output speed fluctuation "
               f"{orbit.peak_speed_fluctuation:.4g}")
    click.echo(f"{'linearized ρ':>30} {'|ρ|':>10}   {'exact-orbit ρ':>30} {'|ρ|':>10}")
    for a, b in zip(linear.multipliers, orbit.multipliers):
        click.echo(f"{a.real:>14.9f} {a.imag:+14.9f}i {abs(a):>10.7f}   "
                   f"{b.real:>14.9f} {b.imag:+14.9f}i {abs(b):>10.7f}")


def _verify_chain(conf, chain, omega, alpha, tol, as_json):
    """verify for a chain of shafts (docs/theory.md §13.5): the exact chain equations, their
    periodic orbit by Newton shooting with DOP853 (rtol 1e-12), against the linearization."""
    from . import chain_exact
    from .cli import json_text

    linear = floquet.analyze_point(chain, omega, alpha, tol, conf.solver.resolution,
                                   conf.solver.method)
    orbit = chain_exact.periodic_orbit(chain, omega, alpha, tolerance=tol)
    agree = None if orbit.stable is None else bool(orbit.stable == linear.stable)
    angles = [float(a) for a in chain.angles(alpha)]
    if as_json:
        click.echo(json_text({
            "omega": omega, "alpha": alpha, "joint_alpha": angles,
            "joint_phase": [float(p) for p in chain.phase], "model": conf.model.to_toml(),
            "tolerance": tol,
            "linearized": {"multipliers": _complex_pairs(linear.multipliers),
                           "rho_max": linear.rho_max, "stable": bool(linear.stable),
                           "zone": linear.zone},
            "orbit": {"success": orbit.success, "message": orbit.message,
                      "residual": orbit.residual, "iterations": orbit.iterations,
                      "method": "dop853",
                      "multipliers": _complex_pairs(orbit.multipliers) if orbit.success else None,
                      "rho_max": orbit.rho_max if orbit.success else None,
                      "stable": orbit.stable, "zone": orbit.zone,
                      "peak_twist": list(orbit.peak_twist) if orbit.success else None},
            "agree": agree,
        }))
        return
    click.echo(f"Ω = {omega:g}, joints α = " + ", ".join(f"{a:g}" for a in angles)
               + " rad, ψ = " + ", ".join(f"{p:g}" for p in chain.phase)
               + f" rad   (tolerance {tol:g})")
    click.echo(f"{'':<10}{'linearized (§13.3)':>30}  {'exact orbit (§13.5)':>30}")
    exact_rho = f"{orbit.rho_max:.10f}" if orbit.success else "—"
    click.echo(f"{'max|ρ|':<10}{linear.rho_max:>30.10f}  {exact_rho:>30}")
    click.echo(f"{'verdict':<10}{_verdict(linear.stable, linear.zone):>30}  "
               f"{_verdict(orbit.stable, orbit.zone):>30}")
    if agree is None:
        click.echo(f"verdicts: cannot compare — no periodic orbit found: {orbit.message}")
        return
    click.echo("verdicts agree" if agree else "verdicts DISAGREE: the orbit's forced twist "
               "changes the stability; trust the exact orbit")
    click.echo(f"orbit: {orbit.message}; peak twist per shaft "
               + ", ".join(f"{t:.4g}" for t in orbit.peak_twist) + " rad")
    click.echo(f"{'linearized ρ':>30} {'|ρ|':>10}   {'exact-orbit ρ':>30} {'|ρ|':>10}")
    for a, b in zip(linear.multipliers, orbit.multipliers):
        click.echo(f"{a.real:>14.9f} {a.imag:+14.9f}i {abs(a):>10.7f}   "
                   f"{b.real:>14.9f} {b.imag:+14.9f}i {abs(b):>10.7f}")


@click.command(short_help="Integrate the exact equations in time at one point.")
@config_argument
@point_options
@click.option("--periods", type=Ranged("periods"), default=30, show_default=True,
              help="Periods of π to integrate (two per revolution of the input shaft); the "
                   f"growth per period is estimated from {MIN_GROWTH_PERIODS} or more.")
@click.option("--perturbation", type=Ranged("perturbation"), default=1e-3, show_default=True,
              help="Added to every angle [rad] and speed of the start state.")
@click.option("--start", type=click.Choice(("kinematic", "orbit")), default="kinematic",
              show_default=True,
              help="Start from the rigid kinematic motion, or from the periodic orbit (to see "
                   "the small-amplitude growth that max|ρ| predicts).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="outputs",
              show_default=True, help="Directory for the chart and the CSV.")
@chart_options
def simulate(config, omega, rpm, alpha, alpha_deg, periods, perturbation, start, out_dir, fmt,
             dpi):
    """Integrate the exact equations in time from a perturbed start.

    By default the motion starts from the kinematic motion plus --perturbation. With
    --start orbit it starts on the periodic orbit instead (where one is found), so a small
    perturbation grows at the rate max|ρ| per period until it is no longer small.

    Writes into --out NAME_sim_omegaW_alphaA.png (twist of each shaft and output-speed
    fluctuation against revolutions of the input shaft, with the periodic orbit and the growth
    envelope that the exact max|ρ| predicts, and the distance from the orbit on a log scale;
    .svg or .pdf with --format) and NAME_sim_omegaW_alphaA.csv (the time history). NAME is
    the config's name, or "seed". With a [physical] CONFIG the point may be given as --rpm and
    --alpha-deg (the names then say rpmR_degD), and the history also has the time in seconds.

    Example: ujstab simulate --omega 2.55 --alpha 0.8 --periods 30
    """
    from . import exact
    from .cli import InputError, RunError, _chart_format, _check_writable, _where
    from .outputs import OutputSet
    from .resources import ResourceError, check_simulation

    fmt, dpi = _chart_format(fmt, dpi)
    conf, model, omega, alpha, tol = _point_inputs(config, omega, rpm, alpha, alpha_deg, None)
    _check_writable(out_dir)
    if perturbation == 0:
        raise InputError("option '--perturbation': must not be 0 (nothing would grow)")
    if getattr(conf.model, "joints", None) is not None:
        _simulate_chain(conf, model, omega, alpha, tol, periods, perturbation, start,
                        out_dir, fmt, dpi)
        return
    system = exact.exact_system(model)
    steps = int(exact.step_count(omega, alpha, system.omega_max, conf.solver.resolution,
                                 system.damping_rate))
    try:
        check_simulation(steps, periods)
    except ResourceError as exc:
        raise InputError(f"option '--periods': {exc}") from None
    speed = f"rpm{rpm:g}" if rpm is not None else f"omega{omega:g}"
    angle = f"deg{alpha_deg:g}" if alpha_deg is not None else f"alpha{alpha:g}"
    stem = f"{conf.name or 'seed'}_sim_{speed}_{angle}"
    period = _physical_time(conf, omega)
    with OutputSet(out_dir, stem) as out:
        started = time.perf_counter()
        orbit = exact.periodic_orbit(model, omega, alpha, tolerance=tol,
                                     resolution=conf.solver.resolution, system=system)
        if start == "orbit" and not orbit.success:
            raise RunError(f"--start orbit: no periodic orbit at this point "
                           f"({orbit.message}); use --start kinematic")
        initial = orbit.initial_state if start == "orbit" else None
        sim = exact.simulate(model, omega, alpha, periods, perturbation, initial, orbit,
                             resolution=conf.solver.resolution, system=system)
        seconds = time.perf_counter() - started
        _write_history_csv(model, sim, out.path(f"{stem}.csv"), period)
        _simulation_figure(sim, period).savefig(out.path(f"{stem}.{fmt}"), format=fmt, dpi=dpi)
    if orbit.success:
        growth, spread = sim.growth_estimate()
        measured = (f"measured growth per period {growth:.6f} (±1σ factor {spread:.4f})"
                    if np.isfinite(growth) else
                    f"no measured growth: it needs --periods ≥ {exact.MIN_GROWTH_PERIODS}")
        summary = (f"exact max|ρ| = {orbit.rho_max:.6f} ({_verdict(orbit.stable, orbit.zone)}), "
                   f"{measured}")
    else:
        summary = f"no periodic orbit ({orbit.message}), no growth prediction"
    click.echo(f"{_where(omega, alpha, conf)}: {sim.message}; {summary}")
    span = f"{periods} periods of π ({periods / 2:g} revolutions)"
    if period is not None:
        span += f" = {periods * period:.4g} s of motion"
    click.echo(f"simulated {span}, computed in {seconds:.2f} s")
    if not sim.success:
        click.echo("the history stops where the motion left the range of the equations")
    click.echo(f"wrote {out.written[1]} and {out.written[0]}")


def _write_history_csv(model, sim, path, period=None):
    """The time history; with ``period`` (seconds per period π of τ, physical configs) also
    the time in seconds, ``time_s``, after τ."""
    p, q = model.elements
    names = ([f"theta{i}" for i in range(1, 2 * p + 1)] + [f"Phi{i}" for i in range(1, 2 * q + 1)])
    header = (["tau"] + ([] if period is None else ["time_s"])
              + ["revolutions", "twist_shaft1", "twist_shaft2", "speed_fluctuation",
                 "orbit_twist_shaft1", "orbit_twist_shaft2", "orbit_speed_fluctuation",
                 "deviation"] + names + [f"d{name}" for name in names])
    seconds = [] if period is None else [sim.tau * period / np.pi]
    columns = np.column_stack([sim.tau, *seconds, sim.revolutions, sim.twist,
                               sim.speed_fluctuation, sim.orbit_twist,
                               sim.orbit_speed_fluctuation, sim.deviation, sim.state])
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for row in columns:
            writer.writerow(["" if np.isnan(v) else repr(float(v)) for v in row])


def _simulation_figure(sim, period=None):
    """Twist of each shaft, output-speed fluctuation and distance from the orbit; with
    ``period`` (seconds per period π, physical configs) also a time axis in seconds."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    shafts = sim.twist.shape[1]  # 2, or more for a chain (docs/theory.md §13)
    fig = Figure(figsize=(9, 9 + 1.8 * (shafts - 2)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(shafts + 2, 1, sharex=True)
    x = sim.revolutions
    orbit = sim.orbit
    rho = orbit.rho_max if orbit.success else np.nan
    output = "output speed fluctuation Φ'_2q − 1 [-]" if shafts == 2 else \
        f"speed fluctuation of shaft {shafts}'s free end [-]"
    signals = [(sim.twist[:, s], sim.orbit_twist[:, s], f"twist of shaft {s + 1} [rad]")
               for s in range(shafts)]
    signals.append((sim.speed_fluctuation, sim.orbit_speed_fluctuation, output))
    first = sim.tau <= np.pi
    for ax, (signal, periodic, label) in zip(axes, signals):
        ax.plot(x, signal, color="tab:blue", linewidth=0.8, label="simulation")
        if orbit.success:
            ax.plot(x, periodic, color="0.5", linewidth=0.8, label="periodic orbit")
            amplitude = np.nanmax(np.abs(signal - periodic)[first])
            envelope = amplitude * rho ** (sim.tau / np.pi)
            ax.plot(x, periodic + envelope, color="tab:red", linestyle="--", linewidth=0.8,
                    label=f"orbit ± growth max|ρ|^(τ/π), max|ρ| = {rho:.4f}")
            ax.plot(x, periodic - envelope, color="tab:red", linestyle="--", linewidth=0.8)
            low, high = np.nanmin(signal), np.nanmax(signal)
            pad = 0.1 * (high - low) if high > low else 1e-3
            ax.set_ylim(low - pad, high + pad)
        ax.set_ylabel(label, fontsize=8)
    axes[0].legend(fontsize=7, loc="upper left")
    ax = axes[-1]
    if orbit.success:
        strobe = sim.strobe_deviation()
        k = np.arange(len(strobe))
        ax.semilogy(x, sim.deviation, color="tab:blue", linewidth=0.6, label="|z − z_orbit|")
        anchor = len(strobe) // 3  # where the dominant Floquet mode has taken over
        ax.semilogy(k / 2.0, strobe[anchor] * rho ** (k - anchor), color="tab:red",
                    linestyle="--", label=f"slope max|ρ| per period (max|ρ| = {rho:.4f})")
        ax.legend(fontsize=7, loc="upper left")
        ax.set_ylabel("distance from the orbit", fontsize=8)
    else:
        ax.text(0.5, 0.5, f"no periodic orbit: {orbit.message}", ha="center", va="center",
                wrap=True, fontsize=8, transform=ax.transAxes)
        ax.set_yticks([])
    ax.set_xlabel("revolutions of the input shaft (τ / 2π)")
    if period is not None:  # one revolution is two periods π
        scale = 2.0 * period
        top = axes[0].secondary_xaxis("top", functions=(lambda r: r * scale,
                                                        lambda t: t / scale))
        top.set_xlabel("time [s]", fontsize=8)
        top.tick_params(labelsize=7)
    verdict = (f"exact orbit max|ρ| = {rho:.4f} ({_verdict(orbit.stable, orbit.zone)})"
               if orbit.success else "no periodic orbit found")
    fig.suptitle(f"Exact equations, Ω = {sim.omega:g}, α = {sim.alpha:g} rad: {verdict}"
                 + ("" if sim.success else f"\n{sim.message}"), fontsize=10)
    return fig


def _simulate_chain(conf, chain, omega, alpha, tol, periods, perturbation, start, out_dir,
                    fmt="png", dpi=150):
    """simulate for a chain of shafts: the exact chain equations (docs/theory.md §13.5)."""
    from . import chain_exact
    from .cli import RunError
    from .outputs import OutputSet

    stem = f"{conf.name or 'chain'}_sim_omega{omega:g}_alpha{alpha:g}"
    with OutputSet(out_dir, stem) as out:
        orbit = chain_exact.periodic_orbit(chain, omega, alpha, tolerance=tol)
        if start == "orbit" and not orbit.success:
            raise RunError(f"--start orbit: no periodic orbit at this point "
                           f"({orbit.message}); use --start kinematic")
        initial = orbit.initial_state if start == "orbit" else None
        sim = chain_exact.simulate(chain, omega, alpha, periods, perturbation, initial, orbit)
        _write_chain_history_csv(sim, out.path(f"{stem}.csv"))
        _simulation_figure(sim).savefig(out.path(f"{stem}.{fmt}"), format=fmt, dpi=dpi)
    if orbit.success:
        measured = (f"measured growth per period {sim.growth_per_period():.6f}"
                    if periods >= MIN_GROWTH_PERIODS else
                    f"no measured growth: it needs --periods ≥ {MIN_GROWTH_PERIODS}")
        summary = (f"exact max|ρ| = {orbit.rho_max:.6f} ({_verdict(orbit.stable, orbit.zone)}), "
                   f"{measured}")
    else:
        summary = f"no periodic orbit ({orbit.message}), no growth prediction"
    click.echo(f"Ω = {omega:g}, α = {alpha:g} rad: {sim.message}; {summary}")
    if not sim.success:
        click.echo("the history stops where the motion left the range of the equations")
    click.echo(f"wrote {out.written[1]} and {out.written[0]}")


def _write_chain_history_csv(sim, path):
    shafts = sim.twist.shape[1]
    n = sim.state.shape[1] // 2
    header = (["tau", "revolutions"] + [f"twist_shaft{s + 1}" for s in range(shafts)]
              + ["speed_fluctuation"] + [f"orbit_twist_shaft{s + 1}" for s in range(shafts)]
              + ["orbit_speed_fluctuation", "deviation"] + [f"u{i + 1}" for i in range(n)]
              + [f"du{i + 1}" for i in range(n)])
    columns = np.column_stack([sim.tau, sim.revolutions, sim.twist, sim.speed_fluctuation,
                               sim.orbit_twist, sim.orbit_speed_fluctuation, sim.deviation,
                               sim.state])
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        for row in columns:
            writer.writerow(["" if np.isnan(v) else f"{v:.10g}" for v in row])
