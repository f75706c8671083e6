"""The ujstab command line: the only module that prints, exits or reads argv.

A thin layer over the Python API (:mod:`ujstab.api`, what ``import ujstab`` offers): options
are parsed here, computed there, and the results printed or written here. The heavy modules
(the report's matplotlib, the sweep's joblib, the exact equations' scipy.integrate) are
imported by the commands that use them. The command group itself is ujstab/cli_group.py,
which answers ``ujstab --help`` without importing this module.
"""

import json
import math
import sys
import tempfile
import time
from pathlib import Path

import click
import numpy as np

from . import api, floquet, mesh, ranges, resources
from . import config as cfg
from .cli_group import EXIT_BAD_INPUT, EXIT_FAILED, WARNING, main, say
from .cli_options import chart_options
from .cli_study import backend_for, compute_options, execute, study
from .cli_types import Ranged
from .errors import ArgumentError, ConfigError, OutputExistsError, UjstabError
from .outputs import OutputSet
from .reduction import EXACT_REFUSAL
from .templates import shell_quote, write_template

# numpy's RuntimeWarnings never reach the user: results are checked for finiteness instead.
np.seterr(all="ignore")


class InputError(click.ClickException):
    """Bad input (config or option): one line on stderr, exit code 2, no traceback."""

    exit_code = EXIT_BAD_INPUT


class RunError(click.ClickException):
    """A run that could not be completed: one line on stderr, exit code 1."""

    exit_code = EXIT_FAILED


def json_text(obj):
    """JSON with every non-finite number (NaN, inf: no value) written as null."""

    def clean(value):
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value]
        return value

    return json.dumps(clean(obj), indent=2, allow_nan=False)


def _option_error(exc):
    """An :class:`ujstab.errors.ArgumentError` of the API as the CLI's one-line error naming
    the option the argument came from (``alpha_deg`` → ``--alpha-deg``)."""
    return InputError(f"option '--{exc.argument.replace('_', '-')}': {exc.message}")


def _load(config_path):
    if config_path == "":
        raise InputError("argument 'CONFIG': empty path; give a config file (ujstab init "
                         "writes one)")
    try:
        return cfg.load_config(config_path) if config_path else cfg.default_config()
    except UjstabError as exc:
        raise InputError(str(exc)) from None


def _check(parameter, value, option):
    """``value`` checked by the one validator (ujstab/ranges.py), named as ``option``."""
    try:
        return ranges.check(parameter, value)
    except ConfigError as exc:
        raise InputError(f"option '{option}': {exc.message}") from None


def _check_alpha(alpha, option="--alpha"):
    return _check("alpha", alpha, option)


def _check_omega(omega, option="--omega"):
    return _check("omega", omega, option)


def _model(config):
    try:
        return config.model.model()
    except UjstabError as exc:
        raise InputError(str(exc)) from None


def _physical(config):
    """The config's :class:`PhysicalSpec` (or physical chain), or None for a dimensionless
    [model]."""
    return config.model if config.model.table == "physical" else None


def _is_chain(config):
    """Whether the config describes a chain of shafts and joints (docs/theory.md §13)."""
    return getattr(config.model, "joints", None) is not None


config_argument = click.argument("config", required=False, type=click.Path(dir_okay=False))


@main.command(short_help="Natural frequencies and the resonance speeds of Eq. 26.")
@config_argument
@click.option("--alpha", type=Ranged("alpha"), default=0.0, show_default=True,
              help="Joint angle [rad]; above 0, frequencies of the time-averaged system.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of tables.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Also write table1.csv (frequencies) and table2.csv (Eq. 26) into this "
                   "directory.")
@click.option("--verbose", "-v", is_flag=True,
              help="Also show the dimensionless model (docs/theory.md §2) and, for a [physical] "
                   "config, the section, inertia and stiffness values it is derived from.")
def frequencies(config, alpha, as_json, out_dir, verbose):
    """Natural frequencies and Eq. 26 resonance locations (the seed's Tables I–II).

    Without CONFIG the seed's model is used (p = q = 1, γ2 = μ2 = 1, λ = 0). Frequencies
    are in units of sqrt(k1/J1), the unit of the dimensionless speed Ω. For a [physical]
    config they are also given in Hz, and the Eq. 26 critical input speeds in rpm.

    Example: ujstab frequencies configs/truck_driveshaft.toml --verbose
    """
    conf = _load(config)
    model = _model(conf)
    try:
        omegas = api.natural_frequencies(conf, alpha)
        lines = api.resonance_lines(conf, alpha=alpha, orders=(1, 2))
    except ArgumentError as exc:
        raise _option_error(exc) from None
    errors = mesh.frequency_errors(model)
    physical = _physical(conf)
    rpm = None if physical is None else physical.rpm_from_omega(1.0)
    if out_dir is not None:
        from .report import write_frequency_tables

        _check_writable(out_dir)
        with OutputSet(out_dir, "tables") as out:
            write_frequency_tables(omegas, lines, out, rpm)
    if as_json:
        out = {
            "alpha": alpha,
            "frequencies": [float(w) for w in omegas],
            "frequency_error": [float(e) for e in errors],
            "resonances": [{"type": r.type, "i": r.i, "j": r.j, "k": r.k,
                            "omega": float(r.omega), "label": r.label} for r in lines],
        }
        if physical is not None:
            out["frequencies_hz"] = [float(physical.hz_from_omega(w)) for w in omegas]
            for entry, r in zip(out["resonances"], lines):
                entry["speed_rpm"] = float(physical.rpm_from_omega(r.omega))
        if verbose:
            out["derived"] = _derived(conf)
        click.echo(json_text(out))
        return
    if verbose:
        click.echo(_derived_table(conf))
        click.echo()
    click.echo(_frequency_table(omegas, alpha, physical, errors))
    click.echo()
    click.echo(_resonance_table(lines, len(omegas), rpm))


def _derived(conf):
    """The dimensionless model and, for a physical config, what it is computed from."""
    m = _model(conf)
    if _is_chain(conf):
        return _derived_chain(conf, m)
    out = {"elements": list(m.elements), "gamma2": m.gamma2, "mu2": m.mu2, "lambda": m.lam,
           "zeta": m.zeta, "nu1": m.nu1, "nu2": m.nu2, "theta2": m.theta2}
    physical = _physical(conf)
    if physical is not None:
        d = physical.derived()
        for i in (1, 2):
            out[f"shaft{i}"] = {"polar_moment_m4": getattr(d, f"polar_moment{i}"),
                                "inertia_kg_m2": getattr(d, f"inertia{i}"),
                                "stiffness_N_m_per_rad": getattr(d, f"stiffness{i}")}
        out.update(length_ratio=d.length_ratio, speed_unit_rad_s=d.speed_unit,
                   rpm_per_omega=d.rpm_per_omega)
    return out


def _derived_chain(conf, chain):
    """The dimensionless chain (docs/theory.md §13) and, for SI units, the shaft values."""
    out = {"elements": list(chain.elements), "gamma": [1.0, *chain.gamma],
           "mu": [1.0, *chain.mu], "nu": list(chain.nu), "theta": [1.0, *chain.theta],
           "zeta": chain.zeta, "lambda": list(chain.lam), "alpha": list(chain.alpha),
           "phase": list(chain.phase)}
    physical = _physical(conf)
    if physical is not None:
        out["shafts"] = [{"polar_moment_m4": s.shaft.polar_moment,
                          "inertia_kg_m2": s.shaft.inertia,
                          "stiffness_N_m_per_rad": s.shaft.stiffness} for s in physical.shafts]
        out.update(speed_unit_rad_s=physical.speed_unit,
                   rpm_per_omega=physical.rpm_from_omega(1.0))
    return out


def _derived_chain_table(conf):
    d = _derived(conf)
    physical = _physical(conf)
    rows = [f"Chain of {len(d['elements'])} shafts and {len(d['alpha'])} U-joints "
            "(docs/theory.md §13)"]
    if physical is not None:
        for i, s in enumerate(d["shafts"]):
            rows.append(f"  shaft {i + 1}: I = {s['polar_moment_m4']:.5g} m⁴   "
                        f"J = {s['inertia_kg_m2']:.5g} kg·m²   "
                        f"k = {s['stiffness_N_m_per_rad']:.5g} N·m/rad")
        rows.append(f"  √(k1/J1) = {d['speed_unit_rad_s']:.6g} rad/s: Ω = 1 is "
                    f"{d['rpm_per_omega']:.6g} rpm, ω = 1 is "
                    f"{physical.hz_from_omega(1.0):.6g} Hz")
    rows.append(f"  {'shaft':>7}{'elements':>10}{'γ = J/J1':>12}{'μ = k/k1':>12}{'ν':>9}"
                f"{'ϑ':>9}")
    for i in range(len(d["elements"])):
        rows.append(f"  {i + 1:>7}{d['elements'][i]:>10}{d['gamma'][i]:>12.6g}"
                    f"{d['mu'][i]:>12.6g}{d['nu'][i]:>9.4g}{d['theta'][i]:>9.4g}")
    rows.append(f"  {'joint':>7}{'α [°]':>10}{'ψ [°]':>12}{'λ = J_d/J1':>12}")
    for j in range(len(d["alpha"])):
        rows.append(f"  {j + 1:>7}{math.degrees(d['alpha'][j]):>10.4g}"
                    f"{math.degrees(d['phase'][j]):>12.6g}{d['lambda'][j]:>12.6g}")
    rows.append(f"  ζ = {d['zeta']:.6g}")
    return "\n".join(rows)


def _derived_table(conf):
    if _is_chain(conf):
        return _derived_chain_table(conf)
    d = _derived(conf)
    rows = ["Dimensionless model (docs/theory.md §2)"]
    physical = _physical(conf)
    if physical is not None:
        rows[0] = ("Derived from [physical] (docs/theory.md §2: I = π(D⁴ − d⁴)/32, J = ρIl, "
                   "k = GI/l)")
        for i in (1, 2):
            s = d[f"shaft{i}"]
            rows.append(f"  shaft {i}: I{i} = {s['polar_moment_m4']:.5g} m⁴   "
                        f"J{i} = {s['inertia_kg_m2']:.5g} kg·m²   "
                        f"k{i} = {s['stiffness_N_m_per_rad']:.5g} N·m/rad")
        rows.append(f"  √(k1/J1) = {d['speed_unit_rad_s']:.6g} rad/s: Ω = 1 is "
                    f"{d['rpm_per_omega']:.6g} rpm, ω = 1 is "
                    f"{physical.hz_from_omega(1.0):.6g} Hz")
        rows.append(f"  {'l2/l1':<22}{d['length_ratio']:.6g}")
    names = (("elements p, q", "elements"), ("γ2 = J2/J1", "gamma2"), ("μ2 = k2/k1", "mu2"),
             ("λ = J_d/J1", "lambda"), ("ζ", "zeta"), ("ν1", "nu1"), ("ν2", "nu2"),
             ("ϑ2 = b2/b1", "theta2"))
    for label, key in names:
        value = d[key]
        text = ", ".join(map(str, value)) if key == "elements" else f"{value:.6g}"
        rows.append(f"  {label:<22}{text}")
    return "\n".join(rows)


def _frequency_table(omegas, alpha, physical=None, errors=None):
    """The frequency table; ``errors`` adds the estimated mesh error column (ujstab/mesh.py)."""
    head = "Natural frequencies" + (f" (time-averaged, α = {alpha:g} rad)" if alpha else "")
    rows = [head, f"{'mode':>6}  {'ω':>10}" + ("" if physical is None else f"  {'f [Hz]':>10}")
            + ("" if errors is None else f"  {'mesh error':>10}")]
    for i, w in enumerate(omegas):
        row = f"{i + 1:>6}  {w:>10.6f}"
        if physical is not None:
            row += f"  {physical.hz_from_omega(w):>10.2f}"
        if errors is not None:
            row += f"  {100 * errors[i]:>9.3g}%"
        rows.append(row)
    if errors is not None:
        rows.append(f"mesh error: estimated relative error of ω at α = 0, against a mesh "
                    f"{mesh.REFINEMENT}× finer; above {100 * mesh.RESOLVED:g} % a mode is not "
                    "resolved")
    return "\n".join(rows)


def _resonance_table(lines, n_modes, rpm_per_omega=None):
    """Eq. 26 in the seed's Table II layout; with ``rpm_per_omega`` also in rpm."""
    by_key = {(r.type, r.i, r.j, r.k): r.omega for r in lines}

    def cells(*keys):
        out = ""
        for key in keys:
            omega = by_key[key]
            out += f"  {omega:>10.4f}"
            if rpm_per_omega is not None:
                out += f"  {omega * rpm_per_omega:>8.0f}"
        return out

    def heads(*names):
        return "".join(f"  {n:>10}" + ("  {:>8}".format("[rpm]") if rpm_per_omega else "")
                       for n in names)

    out = []
    for k in (1, 2):
        out.append(f"Resonance locations Ω, order k = {k} (Eq. 26)")
        out.append(f"{'mode':>8}" + heads("harmonic", "subharm."))
        for i in range(1, n_modes + 1):
            out.append(f"{'Ω_' + str(i) + str(k):>8}"
                       + cells(("harmonic", i, 0, k), ("subharmonic", i, 0, k)))
        out.append(f"{'pair':>8}" + heads("sum-type", "diff.-type"))
        for i in range(1, n_modes + 1):
            for j in range(i + 1, n_modes + 1):
                out.append(f"{'Ω_' + str(i) + str(j) + str(k):>8}"
                           + cells(("sum", i, j, k), ("difference", i, j, k)))
        out.append("")
    return "\n".join(out).rstrip()


def _solver_options(fn):
    fn = click.option("--resolution", type=Ranged("resolution"), default=None,
                      help="Multiply the Magnus step count, 0.25 to 16 (error ∝ resolution⁻⁶; "
                      "below 1 the 1e-8 claim grows to 1e-8·resolution⁻⁶).")(fn)
    fn = click.option("--method", type=click.Choice(floquet.METHODS), default=None,
                      help="Integrator: magnus6 (fast, |Δρ| ≤ 1e-8) or dop853 (slow reference; "
                           "with --about orbit the shooting uses scipy's DOP853).")(fn)
    fn = click.option("--tolerance", type=Ranged("tolerance"), default=None,
                      help="Unstable where max|ρ| > 1 + tolerance [default: config, 1e-6].")(fn)
    fn = click.option("--about", type=click.Choice(cfg.ABOUT), default=None,
                      help="Linearize about the kinematic motion (the seed's method, default) "
                           "or the exact periodic orbit (docs/theory.md §10).")(fn)
    return fn


@main.command(short_help="Floquet multipliers and the verdict at one operating point.")
@config_argument
@click.option("--omega", type=Ranged("omega"), default=None,
              help="Dimensionless input speed Ω (or give --rpm).")
@click.option("--rpm", type=Ranged("speed_rpm"), default=None,
              help="Input speed Ω0 [rpm] instead of --omega; needs a [physical] CONFIG.")
@click.option("--alpha", type=Ranged("alpha"), default=None,
              help="Joint angle α [rad] (or --alpha-deg).")
@click.option("--alpha-deg", "alpha_deg", type=Ranged("alpha_deg"), default=None,
              help="Joint angle α [°] instead of --alpha.")
@_solver_options
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
def point(config, omega, rpm, alpha, alpha_deg, about, tolerance, method, resolution, as_json):
    """Floquet multipliers, max|ρ|, verdict and zone type at one operating point.

    The speed is --omega (dimensionless) or, with a [physical] CONFIG, --rpm; the joint
    angle is --alpha [rad] or --alpha-deg [°]. With --about orbit the multipliers are those
    of the exact periodic orbit (found by shooting; where none is found there is no verdict).

    Also prints the periodic forced response there (docs/theory.md §11): peak twists, the
    peak torque shaft 1 carries at the joint (in N·m too for a [physical] CONFIG), or
    "resonant" where there is none.

    Example: ujstab point --omega 0.786 --alpha 0.3
    """
    conf = _load(config)
    physical = _physical(conf)
    chain = _is_chain(conf)
    if chain and alpha is None and alpha_deg is None:  # the config's joint angles
        omega, _ = _operating_point(conf, omega, rpm, 0.0, None)
        alpha = None
    else:
        omega, alpha = _operating_point(conf, omega, rpm, alpha, alpha_deg)
    try:
        api.solver_settings(conf, tolerance=tolerance, resolution=resolution, method=method,
                            about=about)
    except ArgumentError as exc:
        raise _option_error(exc) from None
    conf = cfg.with_omega_range(conf, omega, omega)
    model = _model(conf)
    if (about or conf.solver.about) == "orbit":
        _refuse_reduced(conf, config)
    if chain:
        model, alpha = _chain_point(conf, model, alpha)
    _mesh_warning([model], omega, omega, point=True)
    try:
        resources.check_point(model, omega, alpha,
                              cfg.with_overrides(conf, tolerance=tolerance, method=method,
                                                 resolution=resolution, about=about).solver)
        if chain:  # a chain's model is bound to the point above; the engine takes it as it is
            solver = cfg.with_overrides(conf, tolerance=tolerance, method=method,
                                        resolution=resolution, about=about).solver
            if solver.about == "orbit":
                from . import chain_exact  # the reference shooting for chains (theory §13.5)

                result = chain_exact.periodic_orbit(model, omega, alpha,
                                                    tolerance=solver.tolerance)
            else:
                result = floquet.analyze_point(model, omega, alpha, solver.tolerance,
                                               solver.resolution, solver.method)
        else:
            result = api.analyze_point(conf, omega, alpha, tolerance=tolerance,
                                       resolution=resolution, method=method, about=about)
    except floquet.SolverRangeError as exc:
        raise InputError(f"options '--omega', '--alpha': {exc}") from None
    except ArgumentError as exc:
        if exc.argument == "omega":  # the step limit depends on both
            raise InputError(f"options '--omega', '--alpha': {exc.message}") from None
        raise _option_error(exc) from None
    conf = cfg.with_overrides(conf, tolerance=tolerance, method=method, resolution=resolution,
                              about=about)
    orbit = result if conf.solver.about == "orbit" else None
    try:
        response = _point_response(model, omega, alpha, conf, orbit, physical)
    except floquet.SolverRangeError as exc:
        raise InputError(f"options '--omega', '--alpha': {exc}") from None
    if as_json:
        out = {"omega": omega, "alpha": alpha}
        if chain:
            out.update(joint_alpha=[float(a) for a in model.angles(alpha)],
                       joint_phase=[float(p) for p in model.phase])
        if physical is not None:
            out.update(speed_rpm=float(physical.rpm_from_omega(omega)),
                       alpha_deg=math.degrees(alpha))
        has_verdict = orbit is None or orbit.success
        out.update({
            "model": conf.model.to_toml(), "solver": conf.to_toml()["solver"],
            "multipliers": [[float(r.real), float(r.imag)] for r in result.multipliers]
            if has_verdict else None,
            "rho_max": result.rho_max if has_verdict else None,
            "stable": result.stable if has_verdict else None, "zone": result.zone,
            "steps": result.steps,
        })
        if orbit is not None:
            out.update(orbit=orbit.message, converged=orbit.success, residual=orbit.residual,
                       peak_twist=[float(t) for t in orbit.peak_twist])
        out.update(response)
        click.echo(json_text(out))
        return
    if orbit is not None and not orbit.success:
        click.echo(f"Ω = {omega:g}, α = {alpha:g} rad   no verdict: {orbit.message}")
        return
    forced_line = _response_line(response)
    verdict = "stable" if result.stable else f"UNSTABLE ({result.zone} type)"
    click.echo(f"{_where(omega, alpha, conf, model if chain else None)}   "
               f"max|ρ| = {result.rho_max:.10f}   {verdict}")
    if orbit is not None:
        twists = ", ".join(f"{t:.4g} rad (shaft {s + 1})" for s, t in enumerate(orbit.peak_twist))
        click.echo(f"about the exact periodic orbit: {orbit.message}; peak twist {twists}")
    click.echo(forced_line)
    method = conf.solver.method if orbit is None else \
        ("dop853" if conf.solver.method == "dop853" or chain else "rk8") + " shooting"
    steps = "adaptive steps (rtol 1e-12)" if chain and orbit is not None else \
        f"{result.steps} steps per period"
    click.echo(f"tolerance {result.tolerance:g}, method {method}, {steps}")
    click.echo(f"{'multiplier ρ':>34}  {'|ρ|':>12}  {'arg ρ / π':>10}")
    for rho in result.multipliers:
        click.echo(f"{rho.real:>16.10f} {rho.imag:+16.10f}i  {abs(rho):>12.10f}  "
                   f"{np.angle(rho) / np.pi:>10.6f}")


def _point_response(model, omega, alpha, conf, orbit, physical):
    """The forced response at the point (docs/theory.md §11): the JSON keys twist1, twist2,
    torque1 [rad, rad, k1·rad], torque1_Nm for a physical model, and response. About the
    exact orbit the response is the orbit itself ("" and no numbers where none was found)."""
    from . import exact, forced

    if getattr(conf.model, "joints", None) is not None:
        return _chain_point_response(model, omega, alpha, conf, orbit, physical)
    if orbit is not None:
        word = ("resonant" if max(orbit.peak_twist) > forced.TWIST_BOUND else "finite") \
            if orbit.success else ("resonant" if orbit.status == exact.SINGULAR else "")
        values = (*orbit.peak_twist, orbit.torque1) if word == "finite" else (None,) * 3
    else:
        found = forced.forced_response(model, omega, alpha, conf.solver.resolution)
        word = str(found.response[0])
        values = (found.twist1[0], found.twist2[0], found.torque1[0]) if word == "finite" \
            else (None,) * 3
    values = [None if v is None else float(v) for v in values]
    out = {"twist1": values[0], "twist2": values[1], "torque1": values[2]}
    if physical is not None:
        k1 = physical.derived().stiffness1
        out["torque1_Nm"] = None if values[2] is None else values[2] * k1
    out["response"] = word
    return out


def _chain_point_response(chain, omega, alpha, conf, orbit, physical):
    """The forced response of a chain at the point (docs/theory.md §13.7): the keys of
    :func:`_point_response` plus ``twist`` (every shaft) and ``torque`` (every joint), and
    ``torque_Nm`` for a physical chain. About the exact orbit the response is the orbit's
    peaks (docs/theory.md §13.5; "" and no numbers where none was found)."""
    from . import chain_forced, forced
    from .sweep import torque_unit_of

    if orbit is not None:
        word = ("resonant" if max(orbit.peak_twist) > forced.TWIST_BOUND else "finite") \
            if orbit.success else ("resonant" if orbit.singular else "")
        twists, torques = orbit.peak_twist, orbit.peak_torque
        if not orbit.success:
            twists, torques = (None,) * chain.shafts, (None,) * chain.joints
    else:
        found = chain_forced.forced_responses(chain, [omega], alpha, conf.solver.resolution)
        word = str(found.response[0])
        twists, torques = found.twist[0], found.torque[0]
    finite = word == "finite"
    twist = [float(t) if finite else None for t in twists]
    torque = [float(t) if finite else None for t in torques]
    out = {"twist1": twist[0], "twist2": twist[1], "torque1": torque[0]}
    unit = torque_unit_of(physical)
    if unit is not None:
        out["torque1_Nm"] = None if torque[0] is None else torque[0] * unit
    out.update(twist=twist, torque=torque)
    if unit is not None:
        out["torque_Nm"] = [None if t is None else t * unit for t in torque]
    out["response"] = word
    return out


def _response_line(response):
    if response["response"] != "finite":
        return "forced response: resonant (none, or a twist beyond the bound; no numbers)"
    if "torque" in response:  # a chain (docs/theory.md §13.7)
        twists = ", ".join(f"{t:.4g}" for t in response["twist"])
        line = (f"forced response: peak twist {twists} rad (shafts 1–{len(response['twist'])});"
                " peak torque at joint " + ", ".join(
                    f"{j + 1} {t:.4g}" for j, t in enumerate(response["torque"])) + " k1·rad")
        if "torque_Nm" in response:
            line += " = " + ", ".join(f"{t:.5g}" for t in response["torque_Nm"]) + " N·m"
        return line
    line = (f"forced response: peak twist {response['twist1']:.4g} rad (shaft 1), "
            f"{response['twist2']:.4g} rad (shaft 2); peak joint torque of shaft 1 "
            f"{response['torque1']:.4g} k1·rad")
    if "torque1_Nm" in response:
        line += f" = {response['torque1_Nm']:.5g} N·m"
    return line


def _where(omega, alpha, conf, chain=None):
    """The operating point as printed: also in rpm and degrees for a [physical] config, and
    every joint's angle and phase for a chain."""
    physical = _physical(conf)
    rpm = "" if physical is None else f" ({physical.rpm_from_omega(omega):.6g} rpm)"
    if chain is not None:
        return (f"Ω = {omega:g}{rpm}, joints α = "
                + ", ".join(f"{math.degrees(a):.4g}°" for a in chain.angles(alpha))
                + ", ψ = " + ", ".join(f"{math.degrees(p):.4g}°" for p in chain.phase))
    if physical is None:
        return f"Ω = {omega:g}, α = {alpha:g} rad"
    return f"Ω = {omega:g}{rpm}, α = {alpha:g} rad ({math.degrees(alpha):.4g}°)"


def _chain_point(conf, chain, alpha):
    """(chain, α) of a point: without --alpha the config's joint angles (α reports the angle
    of the joint a sweep would vary); with it, the joints the sweep's α axis would set."""
    sweep = conf.sweep
    joint = None if sweep is None else sweep.joint
    if alpha is None:
        k = joint or chain.joints
        return chain.with_axis("none"), float(chain.alpha[k - 1])
    return chain.with_axis(joint or "all"), alpha


def _refuse_reduced(conf, config):
    """The exact analyses work on the nodal mesh only: a one-line error for a reduced model."""
    if conf.model.modes is not None:
        raise InputError(f"{config}: key '{conf.model.table}.modes': {EXACT_REFUSAL}")


def _mesh_warning(models, omega_min, omega_max, point=False):
    """One ``ujstab: warning:`` line on stderr when the range reaches unresolved modes
    (mesh.py)."""
    found = mesh.check(models, omega_min, omega_max, point=point)
    if found is not None:
        say(WARNING, found.message())


def _chart_models(conf):
    """The models of a chart's rows: one for an α sweep, five sampled rows for l2/l1."""
    sweep = conf.sweep
    if sweep.y_name != "length_ratio":  # α, or a chain's phase: one model
        return [_model(conf)]
    ratios = np.linspace(sweep.length_ratio.start, sweep.length_ratio.stop, 5)
    return [conf.model.model(float(r)) for r in ratios]


def _operating_point(conf, omega, rpm, alpha, alpha_deg):
    """(Ω, α) from exactly one of --omega and --rpm (through a [physical] CONFIG) and one of
    --alpha [rad] and --alpha-deg [°], checked by the API."""
    try:
        return api.operating_point(conf, omega, alpha, rpm=rpm, alpha_deg=alpha_deg)
    except ArgumentError as exc:
        message = exc.message.replace("omega or rpm", "--omega or --rpm").replace(
            "alpha [rad] or alpha_deg", "--alpha [rad] or --alpha-deg").replace(
            "a physical model", "a [physical] CONFIG").replace("the dimensionless omega",
                                                                "the dimensionless --omega")
        raise InputError(f"option '--{exc.argument.replace('_', '-')}': {message}") from None


def _check_writable(directory):
    """Create ``directory`` if needed and prove it writable, before any long computation."""
    if str(directory) == "":
        raise InputError("option '--out': empty path; give a directory ('.' for the current "
                         "one)")
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise InputError(f"option '--out': cannot write into {directory} "
                         f"({exc.strerror or exc})") from None


def _parse_grid(text):
    try:
        nx, ny = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"option '--grid': must look like 200x100 (NX x NY), got {text!r}") \
            from None
    for n in (nx, ny):
        _check("num", n, "--grid")
    return nx, ny


class _Progress:
    """Points done, rate and time left on stderr: a bar redrawn in place on a terminal, else
    (a log file, a batch job) plain lines: one at the first report, which gives an early ETA,
    one at every further tenth of the run's expected time (of its points while the run gives
    no time left) and one at the end.

    The time left is the run's own estimate when it gives one (:meth:`left`, from the
    predicted and measured task costs: tasks of unequal cost, such as an orbit chart's small
    first task, and several workers), else the points left at the rate so far. A run of
    several charts named by ``parts`` (compare: "kinematic", "orbit") reports each chart's
    points apart, "orbit: 200/20000 points (1%), …", with the first report and the end of
    each chart always printed; the time left is always the whole run's."""

    def __init__(self, label="points", clock=time.perf_counter, parts=None):
        self.tty = sys.stderr.isatty()
        self.label = label
        self.clock = clock
        self.start = clock()
        self.next_tenth = 0  # the first report with points done is always printed
        self.skipped = 0  # points taken from the task cache (--resume): no work done now
        self.estimate = None  # seconds left as the run estimates them, if it does
        self.parts = parts
        self.current = None  # (part, done, total) of the task just back, with parts
        self.reported = set()  # the parts whose first report was printed

    def left(self, seconds):
        """The time left [s] as the run estimates it (None: unknown), for the next report."""
        self.estimate = seconds

    def part(self, index, done, total):
        """The next report is for chart ``index`` of ``parts``, ``done`` of its ``total``
        points done."""
        self.current = (index, done, total)

    def stage(self, text):
        """A line about work after the tasks (an orbit chart's continuation along α)."""
        click.echo(text, err=True)

    def cached(self, points):
        """``points`` are done already (from the task cache): the rate and the time left
        count only the points computed from now on."""
        self.skipped = points
        self.start = self.clock()

    def __call__(self, done, total):
        elapsed = self.clock() - self.start
        fresh = done - self.skipped
        rate = fresh / elapsed if elapsed > 0 and fresh > 0 else 0.0
        left = (total - done) / rate if rate > 0 else float("nan")
        tenths = 10 * done // total  # of the work done: of the time, if the run estimates it
        if self.estimate is not None and fresh > 0:
            left = self.estimate
            tenths = int(10 * elapsed / (elapsed + left)) if elapsed + left > 0 else 10
        name, shown, of = "", done, total
        part, self.current = self.current, None
        if self.parts is not None and part is not None:
            name, shown, of = f"{self.parts[part[0]]}: ", part[1], part[2]
        if self.tty:
            width = 30
            bar = "#" * int(width * done / total)
            click.echo(f"\r{name}[{bar:<{width}}] {done}/{total} {self.label}  "
                       f"{rate:,.0f} pts/s  {left:5.0f} s left ", nl=False, err=True)
            if done == total:
                click.echo("", err=True)
            return
        first = bool(name) and part[0] not in self.reported
        if done == 0 or not (first or done == total or (name and shown == of)
                             or tenths >= self.next_tenth):
            return
        if name:
            self.reported.add(part[0])
        # after the report of the cached points, the first computed ones give the early ETA
        self.next_tenth = 0 if fresh <= 0 else max(self.next_tenth, tenths + 1)
        eta = "done" if done == total else "from the cache" if fresh <= 0 \
            else f"about {_duration(left)} left"
        click.echo(f"{name}{shown}/{of} {self.label} ({100 * shown / of:.0f}%), "
                   f"{_duration(elapsed)} elapsed, {eta}", err=True)


def _duration(seconds):
    """12 s, 3 min 05 s, 2 h 07 min."""
    if not math.isfinite(seconds):
        return "? s"
    seconds = round(seconds)
    if seconds < 60:
        return f"{seconds} s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {seconds:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


def _chart_format(fmt, dpi):
    try:
        return api.chart_format(fmt, dpi)
    except ArgumentError as exc:
        raise _option_error(exc) from None


def _grid_options(out_help):
    """CONFIG, --out, --jobs and --grid: shared by the commands that compute a chart."""

    def decorate(fn):
        fn = click.option("--grid", default=None, metavar="NXxNY",
                          help="Override the number of Ω and y points, e.g. 100x50 for a "
                               "quick preview.")(fn)
        fn = click.option("--force", is_flag=True,
                          help="Run even if the estimated time is beyond the limit "
                               f"({resources.TIME_LIMIT / 60:.0f} min).")(fn)
        fn = click.option("--jobs", type=int, default=None,
                          help="Parallel worker processes on this machine (at most the number "
                               "of cores); -1 for all cores [default: 2]. Results do not "
                               "depend on it.")(fn)
        fn = click.option("--out", "out_dir", type=click.Path(file_okay=False),
                          default="outputs", show_default=True, help=out_help)(fn)
        return click.argument("config", type=click.Path(dir_okay=False))(chart_options(fn))

    return decorate


@main.command(short_help="Compute a stability chart over the grid of a config.")
@_grid_options("Directory for the chart, tables and resolved config.")
@compute_options
@click.option("--about", type=click.Choice(cfg.ABOUT), default=None,
              help="Linearize about the kinematic motion (the seed's method) or the exact "
                   "periodic orbit (docs/theory.md §10) [default: config, kinematic].")
def sweep(config, out_dir, jobs, grid, force, scheduler, resume, about, fmt, dpi):
    """Compute a stability chart over the grid of CONFIG's [sweep] table.

    Writes into --out: NAME.png (the chart with Eq. 26 lines and zone labels; .svg or .pdf
    with --format), NAME_grid.csv
    (every point: omega, alpha, length_ratio, rho_max, stable, zone, and speed_rpm, alpha_deg
    for a [physical] config, then the forced response: twist1, twist2, torque1, torque1_Nm
    for a [physical] config, response), NAME_resonances.csv (Eq. 26 at α = 0), NAME_zones.csv
    (unstable Ω intervals per row with their resonance label) and NAME.toml (the resolved
    config). Files appear only when all are complete.

    With --about orbit (or [solver] about = "orbit") each point is analysed about the exact
    periodic orbit, continued along Ω; points where no orbit is found are marked in the grid
    CSV (orbit = failed, or resonant where Φ − I is singular), drawn in their own colour,
    and counted in the summary. [plot] shade = "torque" shades the chart by the peak joint
    torque of the forced response.

    The tasks run on --jobs local processes, or on a Dask cluster (--scheduler, or
    $UJSTAB_SCHEDULER, or [compute] scheduler). Finished tasks are kept in OUT/.NAME.partial/
    until the outputs are written: after Ctrl-C, SIGTERM, a crash or a lost cluster, the same
    command with --resume computes only what is missing.

    Example: ujstab sweep configs/fig2.toml --grid 200x100
    """
    from .report import write_sweep_outputs
    from .sweep import plan_sweep

    fmt, dpi = _chart_format(fmt, dpi)
    conf, jobs = _sweep_config(config, jobs, grid, out_dir, force, about=about)
    backend = backend_for(scheduler, jobs, conf.compute, config)
    # The lock of the name is taken before computing; the task cache OUT/.NAME.partial/ is
    # read and written under it (ujstab/outputs.py).
    with OutputSet(out_dir, conf.name) as out:
        (result,), written, where = execute(
            [plan_sweep(conf)], backend, out, resume, _Progress(),
            lambda results: write_sweep_outputs(conf, results[0], out, fmt, dpi))
    click.echo(_summary(conf.name, result, where, written[0]))


@main.command(short_help="Compare kinematic and exact-orbit verdicts on one grid.")
@_grid_options("Directory for NAME_compare.png and NAME_compare.csv.")
@compute_options
def compare(config, out_dir, jobs, grid, force, scheduler, resume, fmt, dpi):
    """Compare the seed's linearization with the exact-orbit analysis on one grid.

    Runs CONFIG's sweep twice, about the kinematic motion (docs/theory.md §5) and about the exact
    periodic orbit (§10), and writes NAME_compare.png (stable in both, unstable in both,
    unstable only kinematic, unstable only orbit, no orbit found) and NAME_compare.csv (both
    max|ρ| and the class of every point). The summary gives the share of points where the
    verdicts disagree. The orbit analysis is slow: about 15 ms per point on 2 cores.

    Example: ujstab compare configs/fig2.toml --grid 100x50
    """
    from .report import write_compare_outputs

    fmt, dpi = _chart_format(fmt, dpi)
    conf, jobs = _sweep_config(config, jobs, grid, out_dir, force, exact=True)
    from .sweep import plan_sweep

    backend = backend_for(scheduler, jobs, conf.compute, config)
    plans = [plan_sweep(cfg.with_overrides(conf, about=about)) for about in cfg.ABOUT]
    with OutputSet(out_dir, f"{conf.name}_compare") as out:  # the cache under its lock
        (kinematic, orbit), (written, disagree), _ = execute(
            plans, backend, out, resume, _Progress(parts=cfg.ABOUT),
            lambda results: write_compare_outputs(conf, *results, out, fmt, dpi))
    ny, nx = kinematic.shape
    click.echo(f"{conf.name}: {nx * ny} points ({nx} × {ny}); verdicts disagree at "
               f"{100 * disagree:.1f}% of the points with an orbit "
               f"({int(orbit.failed.sum())} without one); unstable "
               f"{100 * kinematic.unstable_fraction:.1f}% "
               f"kinematic, {100 * orbit.unstable_fraction:.1f}% orbit; "
               f"{orbit.seconds:.1f} s → {written[0]}")


def _sweep_config(config, jobs, grid, out_dir, force, exact=False, warn=True, **solver):
    """Load and check everything a sweep needs before any computation starts: the config,
    the grid, the step limits, the estimated time, the output directory. ``exact``: the
    command also analyses about the exact orbit (compare). Returns the config and the number
    of local workers (capped at the number of cores, with a warning; None when --jobs was
    not given: 2, or the cluster's)."""
    from .sweep import check_grid

    conf = _load(config)
    if conf.sweep is None:
        raise InputError(f"{config}: key 'sweep': missing; a sweep needs a [sweep] table")
    if conf.name is None:
        raise InputError(f"{config}: key 'name': missing; it names every output file")
    try:
        requested = jobs
        jobs = None if jobs is None else api.jobs_count(jobs)  # capped at the cores
    except ArgumentError as exc:
        raise _option_error(exc) from None
    if requested is not None and requested > jobs:
        say(WARNING, f"--jobs {requested} is more than the {jobs} cores available; "
                     f"using {jobs}")
    if grid is not None:
        nx, ny = _parse_grid(grid)
        _check("grid_points", nx * ny, "--grid")
        conf = cfg.with_grid(conf, nx, ny)
    conf = cfg.with_overrides(conf, **solver)
    _model(conf)
    if conf.solver.about == "orbit" or exact:
        _refuse_reduced(conf, config)
    try:
        check_grid(conf)
        resources.check_sweep(conf, 2 if jobs is None else jobs, force)
    except (floquet.SolverRangeError, resources.ResourceError) as exc:
        raise InputError(f"{config}: key 'sweep': {exc}") from None
    except UjstabError as exc:
        raise InputError(str(exc)) from None
    _check_writable(out_dir)
    if warn:
        _mesh_warning(_chart_models(conf), conf.sweep.omega.start, conf.sweep.omega.stop)
    return conf, jobs


def _summary(name, result, where, path):
    ny, nx = result.shape
    failed = int(result.failed.sum())
    orbit = f", {failed} without a periodic orbit" if result.about == "orbit" else ""
    return (f"{name}: {nx * ny} points ({nx} × {ny}), {100 * result.unstable_fraction:.1f}% "
            f"unstable{orbit}, {result.seconds:.1f} s {where} → {path}")


@main.command(short_help="Compute a chart on several meshes and compare the verdicts.")
@_grid_options("Directory for NAME_convergence.csv and NAME_convergence.png.")
@click.option("--elements", "elements_text", default="1,2,4,8", show_default=True,
              help="Elements per shaft of each mesh, comma-separated, ascending; the last is "
                   "the reference the others are compared with.")
def converge(config, out_dir, jobs, grid, force, elements_text, fmt, dpi):
    """Compute CONFIG's chart on several meshes and say where the verdicts change.

    Each mesh has the given number of quadratic elements in every shaft (both shafts, or
    each shaft of a chain), and is reduced
    where CONFIG asks for it ([model] modes, chosen again for each mesh if "auto"). Writes
    NAME_convergence.csv (elements, modes, unstable_share, disagreement, rho_change, seconds:
    disagreement is the share of points whose verdict differs from the finest mesh, rho_change
    the largest |Δ max|ρ|| against it) and NAME_convergence.png (the mesh from which on each
    point keeps the finest mesh's verdict). Fine full meshes are slow (p = q = 8: about
    0.5–1 s per point); give modes = "auto" in CONFIG to reduce them.

    Example: ujstab converge configs/damped.toml --elements 1,2,4 --grid 60x30
    """
    try:
        counts = [int(v) for v in elements_text.split(",")]
    except ValueError:
        raise InputError(f"option '--elements': must look like 1,2,4,8 (whole numbers), "
                         f"got {elements_text!r}") from None
    if len(counts) < 2 or min(counts) < 1 or counts != sorted(set(counts)):
        raise InputError(f"option '--elements': give at least two ascending whole numbers "
                         f"≥ 1, got {elements_text!r}")
    for count in counts:
        _check("elements", count, "--elements")
    from .convergence import run_convergence, with_elements, write_convergence_outputs
    from .sweep import check_grid

    fmt, dpi = _chart_format(fmt, dpi)
    conf, jobs = _sweep_config(config, jobs, grid, out_dir, force, warn=False)
    if conf.solver.about == "orbit":
        _refuse_reduced(conf, config)
    for count in counts:  # every mesh checked before the first is computed
        try:
            check_grid(with_elements(conf, count))
        except UjstabError as exc:
            raise InputError(f"option '--elements': {count} elements: {exc}") from None

    def progress(index, total, mesh):
        modes = "" if mesh.modes is None else ", modes " + mesh.modes_label
        click.echo(f"mesh {index + 1}/{total}: {mesh.elements} elements per shaft{modes}, "
                   f"{100 * mesh.result.unstable_fraction:.1f} % unstable, "
                   f"{mesh.result.seconds:.1f} s", err=True)

    meshes = run_convergence(conf, counts, jobs=2 if jobs is None else jobs, progress=progress)
    try:
        written = write_convergence_outputs(conf, meshes, out_dir, fmt, dpi)
    except OSError as exc:
        raise RunError(f"cannot write the outputs into {out_dir}: {exc}") from None
    from .convergence import table

    for row in table(meshes):
        click.echo(f"{row['elements']:>4} elements ({row['modes']}): unstable "
                   f"{100 * row['unstable_share']:5.1f} %, verdict differs from the finest at "
                   f"{100 * row['disagreement']:5.1f} %, max|Δ max|ρ|| {row['rho_change']:.3g}, "
                   f"{row['seconds']:.1f} s")
    click.echo(f"→ {written[0]}")


@main.command(short_help="Write a commented template config that runs as it is.")
@click.argument("path", required=False, default="ujstab.toml",
                type=click.Path(dir_okay=False))
@click.option("--physical", is_flag=True,
              help="A driveline in SI units ([physical]: steel tube shafts, speeds in rpm, "
                   "joint angles in degrees) instead of the dimensionless [model].")
@click.option("--force", is_flag=True, help="Overwrite PATH if it exists.")
def init(path, physical, force):
    """Write a commented template config to PATH that runs as it is.

    PATH is ujstab.toml unless given. Every key is listed with its unit and default; the
    file's name becomes the config's name. An existing PATH is left alone unless --force is
    given; the file appears complete or not at all.

    Example: ujstab init my_driveline.toml --physical
    """
    if path == "":
        raise InputError("argument 'PATH': empty path; give a file name such as ujstab.toml")
    try:
        written, name = write_template(path, physical=physical, force=force)
    except OutputExistsError as exc:
        raise InputError(str(exc)) from None
    except OSError as exc:
        raise InputError(f"{path}: cannot write into {Path(path).parent or '.'} "
                         f"({exc.strerror})") from None
    kind = "physical (SI units)" if physical else "dimensionless"
    click.echo(f"wrote {shell_quote(written)} ({kind} template, name = {json.dumps(name)}); "
               f"run: ujstab sweep {shell_quote(written)}")


from .cli_verify import simulate, verify  # noqa: E402  (they import helpers defined above)

main.add_command(verify)
main.add_command(simulate)
main.add_command(study)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
