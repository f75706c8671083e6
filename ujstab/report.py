"""CSV tables and PNG charts from computed results. Consumes result objects; computes nothing
but derived tables (zone intervals, line positions). Uses matplotlib's Figure API only.

Every set of files is written through :class:`ujstab.outputs.OutputSet`: it appears complete or
not at all. The writers take either a directory or an open OutputSet (to write into the set of
a caller that holds it, e.g. a sweep that locked its name before computing).
"""

import csv
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np
import tomli_w
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap, LogNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.transforms import ScaledTranslation, blended_transform_factory

from ._version import version
from .outputs import OutputSet
from .resonance import RESONANCE_TYPES, natural_frequencies, resonance_lines

GRID_COLUMNS = ("omega", "alpha", "length_ratio", "rho_max", "stable", "zone")
"""The grid CSV's columns; physical charts append ``speed_rpm`` [rpm] and ``alpha_deg`` [°]."""
RESONANCE_COLUMNS = ("type", "i", "j", "k", "omega", "label")
ZONE_COLUMNS = ("alpha", "length_ratio", "omega_start", "omega_end", "omega_peak", "rho_peak",
                "zone", "line", "line_omega", "label")
"""The zones CSV's columns; physical charts append the speeds in rpm and α in degrees."""
ZONE_RPM_COLUMNS = ("speed_rpm_start", "speed_rpm_end", "speed_rpm_peak", "line_speed_rpm")
DPI = 150  # the default of --dpi (ujstab.api.CHART_DPI); the formats are ujstab.api.CHART_FORMATS
FAILED_COLOUR = "#f2a541"  # points without a periodic orbit (about = "orbit"): no verdict
_LABEL_MIN_ROWS = 3  # a zone label needs this many consecutive unstable rows
HANDFUL = 6
"""With [plot] orders = "auto", beyond this many modes with lines in range only order 1 is
drawn."""
_LABEL_GAP = 8.5  # [pt] between top-axis labels of one tier (6.5 pt text rotated by 90°)
_TIER_RISE = 26.0  # [pt] a second tier of top-axis labels sits this much higher
_AVERAGED_SAMPLES = 41  # rows at which time-averaged frequencies are computed, then interpolated

# Which Eq. 26 line types can explain a zone of each multiplier type (docs/theory.md §6–7).
_COMPATIBLE = {"harmonic": ("harmonic",), "subharmonic": ("subharmonic",),
               "combination": ("sum", "difference")}
_LINE_STYLE = {
    "harmonic": {"color": "tab:blue", "linestyle": ":"},
    "subharmonic": {"color": "tab:red", "linestyle": "-"},
    "sum": {"color": "tab:green", "linestyle": "--"},
    "difference": {"color": "tab:purple", "linestyle": "-."},
}


AtomicOutputs = OutputSet  # the former name, kept for callers written against it


def _output_set(target, name):
    """``target`` itself if it is an open :class:`OutputSet` (the caller commits it), else a
    new set for the directory ``target``, committed when the writer's ``with`` block ends."""
    return nullcontext(target) if isinstance(target, OutputSet) else OutputSet(target, name)


def _final_paths(out, filenames):
    return [out.directory / f for f in filenames]


def _fmt(x):
    """A CSV cell: the shortest text that reads back as the same float (repr), "" for no
    value. Distinct grid points therefore never print alike."""
    if x is None:
        return ""
    x = float(x)
    return "" if np.isnan(x) else repr(x)


def _sampled(frequencies_at, ys):
    """frequencies_at(y) for every y of ``ys``: exact for few rows, else interpolated from
    :data:`_AVERAGED_SAMPLES` rows (the averaged frequencies are smooth in α and l2/l1)."""
    ys = np.asarray(ys, dtype=float)
    if len(ys) <= _AVERAGED_SAMPLES:
        return np.array([frequencies_at(float(y)) for y in ys])
    grid = np.linspace(ys.min(), ys.max(), _AVERAGED_SAMPLES)
    table = np.array([frequencies_at(float(y)) for y in grid])
    return np.column_stack([np.interp(ys, grid, table[:, m]) for m in range(table.shape[1])])


def label_orders(config):
    """Orders of the Eq. 26 lines zones are matched with: [plot] orders, or (1, 2) for
    "auto" (which draws only order 1 beyond a handful of modes, :func:`drawn_lines`)."""
    orders = config.plot.orders
    return (1, 2) if orders == "auto" else tuple(orders)


def ascii_label(label):
    """A resonance label for CSV files: the typographic minus as an ASCII hyphen (C14-2)."""
    return label.replace("−", "-")


def _row_models(config, result):
    """The nodal models of a few rows (first, middle, last) of a chart, for mesh checks."""
    if result.y_name == "alpha":
        return [config.model.model(config.sweep.length_ratio)]
    picks = sorted({0, len(result.y) // 2, len(result.y) - 1})
    if result.y_name == "phase":  # a chain's phase sweep: the phase does not move ω_i
        return [config.model.model(float(result.y[picks[0]]))]
    return [config.model.model(float(result.length_ratio[i])) for i in picks]


def drawn_lines(config, result, lines_per_row):
    """Indices into each row's line list of the Eq. 26 lines a chart draws.

    Only lines of resolved modes (estimated frequency error ≤ 1 %, :mod:`ujstab.mesh`, in
    every sampled row; any mode with ``[plot] resolved_only = false``) that fall inside the
    Ω range in some row; with ``[plot] orders = "auto"`` and more than :data:`HANDFUL` modes
    with such lines, order 1 only.
    """
    from .mesh import RESOLVED, frequency_errors

    errors = np.max([np.abs(frequency_errors(m)) for m in _row_models(config, result)], axis=0)
    x0, x1 = result.omega[0], result.omega[-1]
    keep = []
    for index, line in enumerate(lines_per_row[0]):
        modes = [m for m in (line.i, line.j) if m]
        if config.plot.resolved_only and any(m > len(errors) or errors[m - 1] > RESOLVED
                                             for m in modes):
            continue
        omega = np.array([row[index].omega for row in lines_per_row])
        if np.any((omega >= x0) & (omega <= x1)):
            keep.append(index)
    if config.plot.orders == "auto":
        lines = lines_per_row[0]
        modes = {m for i in keep for m in (lines[i].i, lines[i].j) if m}
        if len(modes) > HANDFUL:
            keep = [i for i in keep if lines[i].k == 1]
    return keep


def row_lines(config, result):
    """Eq. 26 lines of each row: a list (one per row) of ResonanceLine lists.

    With ``[plot] lines = "alpha0"`` they come from the frequencies at α = 0: every row of an α
    sweep has the same lines, those of an l2/l1 sweep move with the row. With ``"averaged"``
    they come from the time-averaged frequencies at each row's α (and l2/l1), so they bend.
    """
    kinds, orders = config.plot.resonances, label_orders(config)
    sweep = config.sweep
    averaged = config.plot.lines == "averaged"
    if result.y_name == "phase":  # a chain's phase sweep (docs/theory.md §13)
        if not averaged:  # at α = 0 no phase matters: the same lines in every row
            lines = resonance_lines(natural_frequencies(config.model.model()), kinds, orders)
            return [lines] * len(result.y)
        table = _sampled(lambda ph: natural_frequencies(config.model.model(ph), sweep.alpha),
                         result.phase)
        return [resonance_lines(w, kinds, orders) for w in table]
    if result.y_name == "alpha":
        model = config.model.model(sweep.length_ratio)
        if not averaged:
            lines = resonance_lines(natural_frequencies(model), kinds, orders)
            return [lines] * len(result.y)
        table = _sampled(lambda a: natural_frequencies(model, a), result.alpha)
    elif averaged:
        table = _sampled(lambda r: natural_frequencies(config.model.model(r), sweep.alpha),
                         result.length_ratio)
    else:
        table = [natural_frequencies(config.model.model(r)) for r in result.length_ratio]
    return [resonance_lines(w, kinds, orders) for w in table]


@dataclass(frozen=True)
class Zone:
    """One unstable Ω interval of a chart row and the Eq. 26 line that best explains it."""

    alpha: float
    length_ratio: float
    omega_start: float
    omega_end: float
    omega_peak: float
    rho_peak: float
    zone: str
    line: str
    line_omega: float
    label: str
    phase: float = float("nan")  # ψ of the swept joint in a chain's phase sweep [rad]
    twist1: float = float("nan")
    twist2: float = float("nan")
    torque1: float = float("nan")
    response: str = ""
    more: tuple = ()  # a chain's other peaks, in the order of chain_response_columns [rad, k1·rad]


RESPONSE_COLUMNS = ("twist1", "twist2", "torque1")
"""Forced-response columns appended to the grid CSV (docs/theory.md §11): peak twists [rad]
and peak torque of shaft 1 at the joint [k1·rad]; then ``torque1_Nm`` [N·m] for a physical
model and ``response`` ("finite" / "resonant", "" where no orbit was found)."""
ZONE_RESPONSE_COLUMNS = ("peak_twist1", "peak_twist2", "peak_torque1")
"""Zones CSV: largest forced response over the zone's points (then ``peak_torque1_Nm`` for a
physical model and ``response``: "resonant" if any point of the zone is, else "finite")."""


def chain_response_columns(result):
    """A chain's response beyond twist1, twist2 and torque1 (docs/theory.md §13.7): [(name,
    (ny, nx) values)] for twist3 … twistS [rad] and torque2 … torqueJ [k1·rad]; [] for a
    two-shaft model or without a forced response."""
    if result.twists is None or result.twist1 is None:
        return []
    return [(f"twist{s + 1}", result.twists[..., s]) for s in range(2, result.twists.shape[-1])] \
        + [(f"torque{j + 1}", result.torques[..., j]) for j in range(1, result.torques.shape[-1])]


def _peak(values):
    return float(np.nanmax(values)) if np.isfinite(values).any() else float("nan")


def _zone_response(result, row, segment):
    """Peak twist1, twist2, torque1 over a zone's points, its response word, and the peaks of
    a chain's other columns (:func:`chain_response_columns`)."""
    if result.twist1 is None:
        return float("nan"), float("nan"), float("nan"), "", ()
    peaks = [_peak(values[row, segment])
             for values in (result.twist1, result.twist2, result.torque1)]
    words = result.response[row, segment]
    word = "resonant" if np.any(words == "resonant") else ("finite" if np.any(
        words == "finite") else "")
    more = tuple(_peak(values[row, segment]) for _, values in chain_response_columns(result))
    return (*peaks, word, more)


def _explains(line, resolved):
    """Whether ``line`` involves only modes in ``resolved`` (always, when it is None)."""
    return resolved is None or all(m in resolved for m in (line.i, line.j) if m)


def resolved_modes(config, result):
    """Mode numbers (1-based) whose estimated frequency error is at most 1 % in every
    sampled row, or None with ``[plot] resolved_only = false``."""
    if not config.plot.resolved_only:
        return None
    from .mesh import RESOLVED, frequency_errors

    errors = np.max([np.abs(frequency_errors(m)) for m in _row_models(config, result)], axis=0)
    return frozenset(int(i) + 1 for i in np.flatnonzero(errors <= RESOLVED))


def zone_label(kind, line, compatible):
    """The resonance a zone belongs to: the nearest line's label (e.g. "S11", "C12+1") when its
    type fits the multiplier's phase, else the phase letter and "?" (e.g. "H?": a harmonic zone
    with no harmonic line selected in [plot] resonances, or only lines of modes the mesh does
    not resolve near it)."""
    return line.label if compatible and line is not None else f"{kind[0].upper()}?"


def _runs(unstable, zone):
    """(start, stop) of the maximal runs of unstable points of one zone type along a row."""
    out, start = [], None
    for i in range(len(unstable) + 1):
        boundary = i == len(unstable) or not unstable[i] or (
            start is not None and zone[i] != zone[start])
        if start is not None and boundary:
            out.append((start, i))
            start = None
        if i < len(unstable) and unstable[i] and start is None:
            start = i
    return out


def zones(result, lines_per_row, resolved=None):
    """Unstable intervals of each row: contiguous runs of unstable points of one zone type.

    The zone type is that of the point of largest max|ρ|; the line is the nearest Eq. 26 line
    of a compatible type (harmonic ↔ harmonic, subharmonic ↔ subharmonic, combination ↔ sum or
    difference), nearest meaning smallest distance from the line's Ω to the interval, then
    sum before difference type (difference types are not expected to destabilize,
    docs/theory.md §7), then distance to the peak. Lines within a tenth of a grid step of that
    one are the same line on the chart: among them the lowest order k, then the lowest modes,
    explains the zone. The label combines both (:func:`zone_label`).

    resolved : mode numbers (1-based) the mesh resolves (:func:`resolved_modes`), or None for
    every mode. A line of an unresolved mode sits where the mesh misplaces it: it counts as one
    grid step farther from the interval than it is, so a resolved line within a step of the
    zone explains it instead. A zone that only an unresolved line explains is labeled by its
    phase letter and "?" (e.g. "H?"); its ``line`` column still names that line. The chart of
    a fine or reduced model then names no misplaced top mode.
    """
    out = []
    unstable = result.unstable
    spacing = float(np.min(np.diff(result.omega))) if len(result.omega) > 1 else 1.0
    for row in range(result.shape[0]):
        for lo, hi in _runs(unstable[row], result.zone[row]):
            segment = slice(lo, hi)
            peak = lo + int(np.argmax(result.rho_max[row, segment]))
            kind = str(result.zone[row, peak])
            w0, w1, wp = result.omega[lo], result.omega[hi - 1], result.omega[peak]
            compatible = [l for l in lines_per_row[row] if l.type in _COMPATIBLE[kind]]
            candidates = compatible or lines_per_row[row]

            def rank(line, w0=w0, w1=w1, wp=wp):
                gap = max(w0 - line.omega, line.omega - w1, 0.0)
                if not _explains(line, resolved):
                    gap += spacing
                return gap, line.type == "difference", abs(line.omega - wp)

            best = min(candidates, key=rank, default=None)
            if best is not None:  # lines that coincide with it on the chart: the lowest order
                # (a converged uniform driveline has ω_i = (2i−1)π/4: S11 and S22 coincide)
                twins = [l for l in candidates if abs(l.omega - best.omega) <= 0.1 * spacing
                         and rank(l)[:2] == rank(best)[:2]]
                best = min(twins, key=lambda l: (l.k, max(l.i, l.j), rank(l)))
            label = zone_label(kind, best, bool(compatible) and best is not None
                               and _explains(best, resolved))
            out.append(Zone(float(result.alpha[row]), float(result.length_ratio[row]),
                            float(w0), float(w1), float(wp),
                            float(result.rho_max[row, peak]), kind,
                            best.label if best else "", float(best.omega) if best else float("nan"),
                            label,
                            float("nan") if result.phase is None else float(result.phase[row]),
                            *_zone_response(result, row, segment)))
    return out


def write_grid_csv(result, path):
    """One row per grid point: omega, alpha, length_ratio, rho_max, stable, zone; then
    speed_rpm [rpm] for a physical model, alpha_deg [°] where α is reported in degrees, and
    orbit (converged / failed / resonant) for an analysis about the exact orbit; then the
    forced response (:data:`RESPONSE_COLUMNS`, torque1_Nm for a physical model; for a chain
    of S shafts and J joints also twist3 … twistS, torque2 … torqueJ and their _Nm; then
    response). A point without an orbit has empty rho_max, stable and zone: it has no verdict.
    Where the response is "resonant" its numbers are empty."""
    rpm, degrees = result.speed_rpm, result.alpha_deg
    orbit = result.about == "orbit"
    phase = result.phase  # a chain's phase sweep: ψ [rad] and [°] of the swept joint
    forced = result.twist1 is not None
    newton = result.torque1_nm
    # a chain's other shafts and joints (docs/theory.md §13.7): (name, (ny, nx) values)
    more = chain_response_columns(result)
    if more and newton is not None:
        more += [(f"torque{j}_Nm", result.joint_torque(j))
                 for j in range(2, result.torques.shape[-1] + 1)]
    columns = GRID_COLUMNS + (() if rpm is None else ("speed_rpm",)) \
        + (() if degrees is None else ("alpha_deg",)) + (("orbit",) if orbit else ()) \
        + (() if phase is None else ("phase", "phase_deg")) \
        + ((RESPONSE_COLUMNS + (() if newton is None else ("torque1_Nm",))
            + tuple(name for name, _ in more) + ("response",)) if forced else ())
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        stable, failed = result.stable, result.failed
        for row in range(result.shape[0]):
            a, r = _fmt(result.alpha[row]), _fmt(result.length_ratio[row])
            extra_row = () if degrees is None else (_fmt(degrees[row]),)
            phase_row = () if phase is None else (_fmt(phase[row]),
                                                  _fmt(float(np.degrees(phase[row]))))
            for col, w in enumerate(result.omega):
                extra = () if rpm is None else (_fmt(rpm[col]),)
                if failed[row, col]:
                    verdict = ("", "", "")
                else:
                    verdict = (_fmt(result.rho_max[row, col]),
                               "true" if stable[row, col] else "false", result.zone[row, col])
                if orbit:
                    status = (str(result.orbit[row, col]) if result.orbit is not None else
                              ("failed" if failed[row, col] else "converged"),)
                else:
                    status = ()
                status += phase_row
                if forced:
                    status += (_fmt(result.twist1[row, col]), _fmt(result.twist2[row, col]),
                               _fmt(result.torque1[row, col]))
                    if newton is not None:
                        status += (_fmt(newton[row, col]),)
                    status += tuple(_fmt(values[row, col]) for _, values in more)
                    status += (str(result.response[row, col]),)
                writer.writerow((_fmt(w), a, r) + verdict + extra + extra_row + status)


def write_resonance_csv(lines, path, rpm_per_omega=None):
    """The Eq. 26 table: type, i, j, k, omega, label (the seed's Table II layout, long form);
    with ``rpm_per_omega`` [rpm at Ω = 1] also a speed_rpm column."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(RESONANCE_COLUMNS + (() if rpm_per_omega is None else ("speed_rpm",)))
        for l in lines:
            extra = () if rpm_per_omega is None else (_fmt(l.omega * rpm_per_omega),)
            writer.writerow((l.type, l.i, l.j, l.k, _fmt(l.omega), ascii_label(l.label)) + extra)


def write_frequency_tables(frequencies, lines, directory, rpm_per_omega=None):
    """table1.csv (mode, omega: the seed's Table I) and table2.csv (Eq. 26, the seed's Table
    II in long form) in ``directory``. With ``rpm_per_omega`` [rpm at Ω = 1] table1 also has
    the frequencies in Hz and table2 the critical speeds in rpm."""
    with _output_set(directory, "tables") as out:
        with open(out.path("table1.csv"), "w", newline="") as fh:
            writer = csv.writer(fh)
            if rpm_per_omega is None:
                writer.writerow(("mode", "omega"))
                writer.writerows((i + 1, _fmt(w)) for i, w in enumerate(frequencies))
            else:  # ω·√(k1/J1)/2π = ω·(rpm per unit Ω)/60
                writer.writerow(("mode", "omega", "hz"))
                writer.writerows((i + 1, _fmt(w), _fmt(w * rpm_per_omega / 60.0))
                                 for i, w in enumerate(frequencies))
        write_resonance_csv(lines, out.path("table2.csv"), rpm_per_omega)
    return _final_paths(out, ("table1.csv", "table2.csv"))


def write_zones_csv(zone_list, path, rpm_per_omega=None, degrees=False, phase=False,
                    torque_unit=None, response=True, more=()):
    """The zones table; with ``rpm_per_omega`` [rpm at Ω = 1] also the speeds in rpm, with
    ``degrees`` also α in degrees, with ``phase`` (a chain's phase sweep) ψ in rad and °; then,
    with ``response``, each zone's peak forced response (:data:`ZONE_RESPONSE_COLUMNS`, in
    N·m too with ``torque_unit`` = k1 [N·m/rad]; for a chain the peaks of ``more``, the names
    of :func:`chain_response_columns`, as peak_twist3 … and peak_torque2 … (and their _Nm); then
    the response word)."""
    torques = [i for i, name in enumerate(more) if name.startswith("torque")]
    more_columns = tuple(f"peak_{name}" for name in more) + (
        () if torque_unit is None else tuple(f"peak_{more[i]}_Nm" for i in torques))
    columns = ZONE_COLUMNS + (() if rpm_per_omega is None else ZONE_RPM_COLUMNS) \
        + (("alpha_deg",) if degrees else ()) + (("phase", "phase_deg") if phase else ()) \
        + ((ZONE_RESPONSE_COLUMNS + (() if torque_unit is None else ("peak_torque1_Nm",))
            + more_columns + ("response",)) if response else ())
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for z in zone_list:
            row = (_fmt(z.alpha), _fmt(z.length_ratio), _fmt(z.omega_start),
                   _fmt(z.omega_end), _fmt(z.omega_peak), _fmt(z.rho_peak),
                   z.zone, ascii_label(z.line), _fmt(z.line_omega), ascii_label(z.label))
            if rpm_per_omega is not None:
                row += tuple(_fmt(w * rpm_per_omega) for w in
                             (z.omega_start, z.omega_end, z.omega_peak, z.line_omega))
            if degrees:
                row += (_fmt(float(np.degrees(z.alpha))),)
            if phase:
                row += (_fmt(z.phase), _fmt(float(np.degrees(z.phase))))
            if response:
                row += (_fmt(z.twist1), _fmt(z.twist2), _fmt(z.torque1))
                if torque_unit is not None:
                    row += (_fmt(z.torque1 * torque_unit),)
                if more:
                    peaks = z.more or (float("nan"),) * len(more)
                    row += tuple(_fmt(v) for v in peaks)
                    if torque_unit is not None:
                        row += tuple(_fmt(peaks[i] * torque_unit) for i in torques)
                row += (z.response,)
            writer.writerow(row)


def write_config_toml(config, path):
    """The resolved config, headed by the version of ujstab that computed the outputs."""
    with open(path, "wb") as fh:
        tomli_w.dump({"ujstab_version": version(), **config.to_toml()}, fh)


def _edges(values):
    """Cell edges around grid values (for pcolormesh)."""
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[values[0] - (mid[0] - values[0])], mid,
                           [values[-1] + (values[-1] - mid[-1])]])


@dataclass(frozen=True)
class _Axes:
    """What the chart's main axes show: scale factors from Ω and from the row value (α [rad]
    or l2/l1) to the plotted units, the axis labels, and the secondary axes to add."""

    x_scale: float
    y_scale: float
    x_label: str
    y_label: str
    x_secondary: tuple | None  # (scale from the main x unit, label)
    y_secondary: tuple | None  # (scale from the main y unit, label)


_OMEGA_LABEL = "dimensionless input speed Ω = Ω0 √(J1/k1)"
_RPM_LABEL = "input speed Ω0 [rpm]"


def _chart_axes(config, result):
    """Physical units on the main axes where the sweep was given in them (docs/theory.md §2 on the
    secondary axes); a physical model also gets the physical twin of a dimensionless axis."""
    sweep, rpm = config.sweep, result.rpm_per_omega
    if sweep.speed_rpm is not None and rpm is not None:
        x_scale, x_label, x_secondary = rpm, _RPM_LABEL, (1.0 / rpm, "Ω [-]")
    else:
        x_scale, x_label = 1.0, _OMEGA_LABEL
        x_secondary = None if rpm is None else (rpm, "Ω0 [rpm]")
    chain = getattr(config.model, "joints", None) is not None  # docs/theory.md §13
    if chain and result.y_name != "length_ratio":
        y_scale, y_label, y_secondary = _chain_y_axis(config, result)
    elif result.y_name == "alpha" and sweep.alpha_deg is not None:
        y_scale, y_label, y_secondary = 180.0 / np.pi, "joint angle α [°]", \
            (np.pi / 180.0, "α [rad]")
    elif result.y_name == "alpha":
        y_scale, y_label = 1.0, "joint angle α [rad]"
        y_secondary = (180.0 / np.pi, "α [°]") if result.degrees else None
    elif chain:
        k = config.model.shaft
        first = config.model.shafts[0]
        y_scale, y_label = 1.0, f"length ratio l{k}/l1 of shaft {k}"
        y_secondary = (first.shaft.length, f"length of shaft {k} [m]") \
            if config.model.table == "physical" else None
    else:
        shaft1 = getattr(config.model, "shaft1", None)  # a physical model: l2 = r·l1
        y_scale, y_label = 1.0, "length ratio l2/l1"
        y_secondary = None if shaft1 is None else (shaft1.length, "driven shaft length l2 [m]")
    return _Axes(x_scale, y_scale, x_label, y_label, x_secondary, y_secondary)


RESONANT_COLOUR = "#7a0177"  # forced response resonant: no number (shade = "torque")


def _shade_torque(fig, ax, result, xs, ys, joint=1):
    """``shade = "torque"``: peak torque at joint ``joint`` (``[plot] torque_joint``; shaft 1's
    at the joint for two shafts) on a log colour scale (N·m for a physical model), resonant
    points in their own colour, unstable zones hatched and outlined over it (docs/theory.md
    §11, §13.7)."""
    torque = result.joint_torque(joint)
    unit = "k1·rad" if result.torque_unit is None else "N·m"
    values = np.ma.masked_invalid(torque)
    positive = values[values > 0]
    top = float(positive.max()) if positive.count() else 1.0
    low = max(top * 1e-4, float(positive.min())) if positive.count() else top / 10.0
    if not low < top:
        low = top / 10.0
    cmap = colormaps["viridis"].with_extremes(bad="white", under="#f0f0f0")
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), values, cmap=cmap, rasterized=True,
                         norm=LogNorm(vmin=low, vmax=top))
    resonant = result.response == "resonant"
    if resonant.any():
        ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_where(~resonant, resonant),
                      cmap=ListedColormap([RESONANT_COLOUR]), vmin=0, vmax=1, rasterized=True)
    unstable = result.unstable.astype(float)
    if unstable.any() and unstable.shape[0] > 1 and unstable.shape[1] > 1:
        ax.contourf(xs, ys, unstable, levels=[0.5, 1.5], colors="none", hatches=["////"])
        ax.contour(xs, ys, unstable, levels=[0.5], colors="white", linewidths=0.6)
    bar = fig.colorbar(mesh, ax=ax, location="bottom", shrink=0.6, aspect=40, pad=0.02,
                       extend="min")
    where = "of shaft 1 at the joint" if result.torques is None else \
        f"at joint {joint} (shaft {joint}'s end)"
    bar.set_label(f"peak dynamic torque {where} [{unit}]  (periodic forced response, "
                  f"docs/theory.md §{11 if result.torques is None else '13.7'})", fontsize=8)
    bar.ax.tick_params(labelsize=7)


def _chain_y_axis(config, result):
    """(scale, label, secondary) of a chain's α or ψ axis: which joint(s) the rows vary. A phase
    axis gets the phase error from the in-phase arrangement (ψ_k − ψ_{k−1} − 90°) beside it."""
    sweep, spec = config.sweep, config.model
    degrees = (sweep.phase_deg if result.y_name == "phase" else sweep.alpha_deg) is not None
    unit, scale, back = ("°", 180.0 / np.pi, np.pi / 180.0) if degrees else ("rad", 1.0, 1.0)
    if result.y_name == "alpha":
        which = "every joint" if sweep.joint is None else f"joint {sweep.joint}"
        other = ("α [rad]", back) if degrees else ("α [°]", 180.0 / np.pi)
        return scale, f"joint angle α of {which} [{unit}]", \
            (other[1], other[0]) if (degrees or result.degrees) else None
    k = spec.joint
    label = f"phase ψ{k} of joint {k} [{unit}] (input yoke vs joint 1's)"
    if k == 1:
        return scale, label, None
    # ψ_k − ψ_{k−1} − 90° is an offset, not a scale: show it as a second axis by its own ticks
    return scale, label, ("offset", np.degrees(spec.joints[k - 2].phase) + 90.0, degrees,
                          f"phase error ψ{k} − ψ{k - 1} − 90° [°]")


def _shade(fig, ax, config, result, xs, ys):
    """Unstable points in grey, or (``shade = "growth"``) by ln(max|ρ|)/π with a colour bar,
    or (``shade = "torque"``) the forced response's torque with unstable zones hatched."""
    unstable = result.unstable
    if result.failed.any():  # no periodic orbit found: no verdict, drawn in its own colour
        ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_where(~result.failed, result.failed),
                      cmap=ListedColormap([FAILED_COLOUR]), vmin=0, vmax=1, rasterized=True)
    if config.plot.shade == "torque" and result.torque1 is not None:
        _shade_torque(fig, ax, result, xs, ys, config.plot.torque_joint)
        return True
    if config.plot.shade == "binary" or not unstable.any():
        ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_where(~unstable, unstable),
                      cmap=ListedColormap(["0.35"]), vmin=0, vmax=1, rasterized=True)
        return False
    growth = np.ma.masked_where(~unstable, np.log(np.maximum(result.rho_max, 1.0)) / np.pi)
    top = float(growth.max())
    low = max(top * 1e-4, float(growth.min()))  # four decades: tongue tips to merged zones
    if not low < top:
        low = top / 10.0  # a single unstable growth value
    cmap = colormaps["Greys"].with_extremes(bad="white", under="0.85")
    mesh = ax.pcolormesh(_edges(xs), _edges(ys), growth, cmap=cmap, rasterized=True,
                         norm=LogNorm(vmin=low, vmax=top))
    bar = fig.colorbar(mesh, ax=ax, location="bottom", shrink=0.6, aspect=40, pad=0.02,
                       extend="min")
    bar.set_label("Floquet exponent ln(max|ρ|)/π  [growth per unit τ = Ω0 t]", fontsize=8)
    bar.ax.tick_params(labelsize=7)
    return True


_TYPE_PRIORITY = {"subharmonic": 0, "sum": 1, "harmonic": 2, "difference": 3}


def _draw_lines(ax, config, result, lines_per_row, axes, ys, drawn=None):
    """Eq. 26 lines (those of :func:`drawn_lines`, or the indices ``drawn``): vertical at α = 0
    positions for an α sweep with ``lines = "alpha0"``, else curves through each row's line
    positions. Returns the number of top-axis label tiers used (0–2)."""
    x0, x1 = result.omega[0], result.omega[-1]
    top = blended_transform_factory(ax.transData, ax.transAxes)
    straight = result.y_name in ("alpha", "phase") and config.plot.lines == "alpha0"
    drawn = drawn_lines(config, result, lines_per_row) if drawn is None else drawn
    labels = []
    for index in drawn:
        line = lines_per_row[0][index]
        style = _LINE_STYLE[line.type]
        width = 1.3 if line.k == 1 else 0.8
        if straight:
            last = line.omega
            if x0 <= last <= x1:
                ax.axvline(last * axes.x_scale, lw=width, alpha=0.85, **style)
        else:
            omega = np.array([row[index].omega for row in lines_per_row])
            ax.plot(omega * axes.x_scale, ys, lw=width, alpha=0.85, **style)
            last = omega[-1]
        if line.k == 1 and x0 <= last <= x1:
            labels.append((last, line, style["color"]))
    return _top_labels(ax, labels, x0, x1, axes, top)


def _top_labels(ax, labels, x0, x1, axes, transform):
    """Top-axis labels that never overlap: in priority order (subharmonic, sum, harmonic,
    difference) each goes into the lower tier, else a second tier above it, else is left out
    (its line is still drawn and listed in NAME_resonances.csv)."""
    fig = ax.figure
    width = fig.get_figwidth() * 72.0 * 0.72  # the axes' share of the figure width [pt]
    per_omega = width / (x1 - x0)
    tiers = [[], []]
    for omega, line, colour in sorted(labels, key=lambda t: (_TYPE_PRIORITY[t[1].type], t[0])):
        x = omega * per_omega
        for tier, taken in enumerate(tiers):
            if all(abs(x - other) >= _LABEL_GAP for other in taken):
                taken.append(x)
                text = ax.text(omega * axes.x_scale, 1.005, line.label, transform=transform,
                               rotation=90, fontsize=6.5, ha="center", va="bottom",
                               color=colour)
                if tier:
                    text.set_transform(transform + _points_up(fig, _TIER_RISE))
                break
    return 2 if tiers[1] else (1 if tiers[0] else 0)


def _points_up(fig, points):
    from matplotlib.transforms import ScaledTranslation

    return ScaledTranslation(0.0, points / 72.0, fig.dpi_scale_trans)


def _label_zones(ax, zone_list, axes, result):
    """Each resonance's label once, beside its zone near the tip of the longest run of
    consecutive rows in which it appears (a third of the way up, where tongues have not
    merged). Runs shorter than :data:`_LABEL_MIN_ROWS` (or 4% of the rows) are fragments, not
    labeled. A placement pass (call after the layout is final) keeps labels inside the axes and
    apart: larger zones first, each tries the right and the left end of its zone on several
    rows of its run, and a label with no free place is left out (NAME_zones.csv lists it)."""
    index = {float(y): i for i, y in enumerate(result.y)}
    by_label = {}
    for z in zone_list:
        if z.label:
            y = {"alpha": z.alpha, "phase": z.phase}.get(result.y_name, z.length_ratio)
            by_label.setdefault(z.label, {}).setdefault(index[y], []).append(z)
    shortest = max(_LABEL_MIN_ROWS, len(result.y) // 25)
    wanted = []
    for label, rows in by_label.items():
        ordered = sorted(rows)
        runs = np.split(ordered, np.flatnonzero(np.diff(ordered) > 1) + 1)
        run = max(runs, key=len)  # the first of the longest runs: the lowest
        if len(run) >= shortest:
            wanted.append((len(run), label, [int(r) for r in run], rows))
    fig = ax.figure
    fig.draw_without_rendering()  # final layout, so that extents are those of the PNG
    # a caller's Figure may have no Agg canvas (no get_renderer): ask the figure for one
    canvas = fig.canvas
    renderer = canvas.get_renderer() if hasattr(canvas, "get_renderer") else fig._get_renderer()
    inside = ax.get_window_extent(renderer)
    placed = []
    for _, label, run, rows in sorted(wanted, key=lambda w: -w[0]):
        tries = [run[int(f * (len(run) - 1))] for f in (1 / 3, 1 / 2, 2 / 3, 1 / 6, 5 / 6, 0, 1)]
        for row in dict.fromkeys(tries):
            z = max(rows[row], key=lambda z: z.rho_peak)
            y = result.y[row] * axes.y_scale
            for x, dx, ha in ((z.omega_end, 3, "left"), (z.omega_start, -3, "right")):
                text = ax.annotate(label, (x * axes.x_scale, y), xytext=(dx, 0),
                                   textcoords="offset points", fontsize=7, fontweight="bold",
                                   ha=ha, va="center", color="black", annotation_clip=False,
                                   bbox={"boxstyle": "round,pad=0.12", "facecolor": "white",
                                         "alpha": 0.7, "linewidth": 0})
                text.set_in_layout(False)
                box = text.get_window_extent(renderer).expanded(1.06, 1.1)
                fits = (box.x0 >= inside.x0 and box.x1 <= inside.x1 and box.y0 >= inside.y0
                        and box.y1 <= inside.y1)
                if fits and not any(box.overlaps(other) for other in placed):
                    placed.append(box)
                    break
                text.remove()
            else:
                continue
            break


def _scaling(scale):
    """(forward, inverse) functions of a secondary axis that is the main one times ``scale``."""
    return (lambda v: v * scale), (lambda v: v / scale)


def _twist_bound():
    from .forced import TWIST_BOUND

    return TWIST_BOUND


def _secondary_x(ax, scale, own):
    """The secondary speed axis below the main one: at a fixed fraction of the chart's own
    figure; in a caller's axes of any height, a fixed 42 points lower (matplotlib ≥ 3.9)."""
    if not own:
        try:
            below = ax.transAxes + ScaledTranslation(0, -42 / 72, ax.figure.dpi_scale_trans)
            return ax.secondary_xaxis(0, functions=_scaling(scale), transform=below)
        except TypeError:  # matplotlib < 3.9: no transform argument
            pass
    return ax.secondary_xaxis(-0.13, functions=_scaling(scale))


def chart(config, result, lines_per_row, title=None, zone_list=None, ax=None):
    """The stability chart as a matplotlib Figure: speed on x; α or l2/l1 on y.

    Physical sweeps (speed_rpm, alpha_deg) are drawn in rpm and degrees with Ω and α [rad] on
    secondary axes. Each unstable zone's resonance label (:func:`zone_label`) is written at the
    peak of its strongest zone.

    ax : a matplotlib Axes of the caller's figure to draw into (the legend then sits beside
    it, to its right); by default a new Figure of its own. Returns the Figure drawn on.
    """
    if ax is None:
        fig = Figure(figsize=(11, 6.5), dpi=DPI, layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
        own = True
    else:
        fig, own = ax.figure, False
    axes = _chart_axes(config, result)
    xs, ys = result.omega * axes.x_scale, result.y * axes.y_scale
    growth = _shade(fig, ax, config, result, xs, ys)
    ax.set_xlim(xs[0], xs[-1])
    drawn = drawn_lines(config, result, lines_per_row)
    tiers = _draw_lines(ax, config, result, lines_per_row, axes, ys, drawn)
    found = zones(result, lines_per_row, resolved_modes(config, result)) if zone_list is None \
        else zone_list
    ax.set_ylim(ys[0], ys[-1])
    ax.set_xlabel(axes.x_label)
    ax.set_ylabel(axes.y_label)
    if axes.x_secondary is not None:
        scale, label = axes.x_secondary
        second = _secondary_x(ax, scale, own)
        second.set_xlabel(label, fontsize=9)
        second.tick_params(labelsize=8)
    if axes.y_secondary is not None and axes.y_secondary[0] == "offset":
        _, offset, degrees, label = axes.y_secondary  # a chain's phase error axis
        to_deg = 1.0 if degrees else 180.0 / np.pi
        second = ax.secondary_yaxis("right", functions=(lambda v: v * to_deg - offset,
                                                        lambda v: (v + offset) / to_deg))
        second.set_ylabel(label, fontsize=9)
    elif axes.y_secondary is not None:
        scale, label = axes.y_secondary
        second = ax.secondary_yaxis("right", functions=_scaling(scale))
        second.set_ylabel(label, fontsize=9)
    about = " about the exact orbit" if result.about == "orbit" else ""
    handles = [] if growth else \
        [Patch(facecolor="0.35", label=f"unstable{about} (max|ρ| > 1 + {result.tolerance:g})")]
    if config.plot.shade == "torque" and result.torque1 is not None:
        handles = [Patch(facecolor="white", edgecolor="0.2", hatch="////",
                         label=f"unstable{about}\n(max|ρ| > 1 + {result.tolerance:g})")]
        if (result.response == "resonant").any():
            handles.append(Patch(facecolor=RESONANT_COLOUR,
                                 label=f"forced response resonant\n(none, or twist > "
                                       f"{_twist_bound():g} rad)"))
    if result.failed.any():
        handles.append(Patch(facecolor=FAILED_COLOUR,
                             label=f"no periodic orbit found ({result.failed.sum()} points)"))
    used = {lines_per_row[0][i].type for i in drawn}
    names = {"harmonic": "harmonic ω_i/2k", "subharmonic": "subharmonic ω_i/(2k−1)",
             "sum": "sum (ω_i+ω_j)/2k", "difference": "difference (ω_j−ω_i)/2k"}
    handles += [Line2D([], [], lw=1.3, label=names[t], **_LINE_STYLE[t])
                for t in RESONANCE_TYPES if t in used]
    kind = "time-averaged, following α" if config.plot.lines == "averaged" else "at α = 0"
    if result.y_name != "alpha" and config.plot.lines == "averaged":
        kind = f"time-averaged at α = {result.alpha[0]:.4g} rad"
    orders = sorted({lines_per_row[0][i].k for i in drawn})
    resolved = "; resolved\nmodes only, mesh error ≤ 1 %" if config.plot.resolved_only else ""
    which = "thick k = 1, thin k ≥ 2" if len(orders) > 1 else \
        ("order k = 1 only" if orders == [1] else "orders " + ", ".join(map(str, orders)))
    legend = {"handles": handles, "fontsize": 8, "frameon": False, "title_fontsize": 8,
              "alignment": "left",
              "title": f"Eq. 26 lines, {kind}\n({which}{resolved})\n"
                       "zone labels: H/S = harmonic/\nsubharmonic of mode i, order k;\n"
                       "Cij±k = sum/difference type"}
    if own:
        fig.legend(loc="outside right upper", **legend)
    else:  # beside the caller's axes, clear of a secondary y axis on the right
        ax.legend(loc="upper left", bbox_to_anchor=(1.12 if axes.y_secondary else 1.02, 1.0),
                  borderaxespad=0.0, **legend)
    if title:
        ax.set_title(title, pad=28 if tiers < 2 else 28 + _TIER_RISE, parse_math=False)
    _label_zones(ax, found, axes, result)
    return fig


def write_chart(fig, path, fmt="png", dpi=DPI):
    """Save ``fig`` as ``fmt`` (png, svg or pdf) at ``dpi`` dots per inch."""
    fig.savefig(path, format=fmt, dpi=dpi)


def write_sweep_outputs(config, result, directory, fmt="png", dpi=DPI):
    """Write the five outputs of a sweep into ``directory`` (a path or an open OutputSet);
    returns the final paths.

    The chart is NAME.``fmt`` (png, svg or pdf) at ``dpi``; the tables do not depend on either.
    """
    name = config.name
    lines = row_lines(config, result)
    ratio = config.sweep.length_ratio if result.y_name == "alpha" else None
    table = resonance_lines(natural_frequencies(config.model.model(ratio)), RESONANCE_TYPES,
                            label_orders(config))
    found = zones(result, lines, resolved_modes(config, result))
    files = (f"{name}.{fmt}", f"{name}_grid.csv", f"{name}_resonances.csv",
             f"{name}_zones.csv", f"{name}.toml")
    with _output_set(directory, name) as out:
        write_chart(chart(config, result, lines, config.title, found),
                    out.path(f"{name}.{fmt}"), fmt, dpi)
        write_grid_csv(result, out.path(f"{name}_grid.csv"))
        write_resonance_csv(table, out.path(f"{name}_resonances.csv"), result.rpm_per_omega)
        write_zones_csv(found, out.path(f"{name}_zones.csv"),
                        result.rpm_per_omega, result.degrees, result.phase is not None,
                        result.torque_unit, result.twist1 is not None,
                        tuple(name for name, _ in chain_response_columns(result)))
        write_config_toml(config, out.path(f"{name}.toml"))
    return _final_paths(out, files)


COMPARE_CLASSES = ("stable in both", "unstable in both", "unstable only kinematic",
                   "unstable only orbit", "no periodic orbit")
"""Classes of a comparison chart, in the order of their codes 0–4."""
_COMPARE_COLOURS = ("white", "0.35", "#4e79a7", "#e15759", FAILED_COLOUR)
COMPARE_COLUMNS = ("omega", "alpha", "length_ratio", "rho_kinematic", "rho_orbit", "class")


def compare_classes(kinematic, orbit):
    """(ny, nx) class codes (indices into :data:`COMPARE_CLASSES`) of two analyses of one grid,
    and the share of points with a verdict in both where the verdicts differ."""
    codes = np.where(kinematic.unstable, 1, 0)
    codes = np.where(kinematic.unstable != orbit.unstable,
                     np.where(kinematic.unstable, 2, 3), codes)
    codes = np.where(orbit.failed, 4, codes)
    judged = ~orbit.failed
    disagree = float(np.mean(np.isin(codes[judged], (2, 3)))) if judged.any() else 0.0
    return codes, disagree


def compare_chart(config, kinematic, orbit, codes, disagree):
    """One chart with the classes of :func:`compare_classes` and the Eq. 26 lines."""
    fig = Figure(figsize=(11, 6.5), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    axes = _chart_axes(config, kinematic)
    xs, ys = kinematic.omega * axes.x_scale, kinematic.y * axes.y_scale
    ax.pcolormesh(_edges(xs), _edges(ys), codes, cmap=ListedColormap(_COMPARE_COLOURS),
                  vmin=-0.5, vmax=len(COMPARE_CLASSES) - 0.5, rasterized=True)
    ax.set_xlim(xs[0], xs[-1])
    tiers = _draw_lines(ax, config, kinematic, row_lines(config, kinematic), axes, ys)
    ax.set_ylim(ys[0], ys[-1])
    ax.set_xlabel(axes.x_label)
    ax.set_ylabel(axes.y_label)
    handles = [Patch(facecolor=c, edgecolor="0.6", label=f"{name} ({np.sum(codes == k)})")
               for k, (name, c) in enumerate(zip(COMPARE_CLASSES, _COMPARE_COLOURS))]
    fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False,
               title=f"kinematic (docs/theory.md §5) vs exact orbit (§10)\nverdicts differ at "
                     f"{100 * disagree:.1f}% of points\nwith an orbit; tolerance "
                     f"{kinematic.tolerance:g}", title_fontsize=8, alignment="left")
    ax.set_title(f"{config.name}: stability about the kinematic motion vs the exact orbit",
                 pad=28 if tiers < 2 else 28 + _TIER_RISE, parse_math=False)
    return fig


def write_compare_outputs(config, kinematic, orbit, directory, fmt="png", dpi=DPI):
    """``<name>_compare.<fmt>`` and ``<name>_compare.csv`` into ``directory`` (a path or an
    open OutputSet); returns (paths, disagreement)."""
    codes, disagree = compare_classes(kinematic, orbit)
    files = (f"{config.name}_compare.{fmt}", f"{config.name}_compare.csv")
    with _output_set(directory, f"{config.name}_compare") as out:
        write_chart(compare_chart(config, kinematic, orbit, codes, disagree),
                    out.path(f"{config.name}_compare.{fmt}"), fmt, dpi)
        with open(out.path(f"{config.name}_compare.csv"), "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(COMPARE_COLUMNS)
            for row in range(codes.shape[0]):
                a, r = _fmt(kinematic.alpha[row]), _fmt(kinematic.length_ratio[row])
                for col, w in enumerate(kinematic.omega):
                    rho = orbit.rho_max[row, col]
                    writer.writerow((_fmt(w), a, r, _fmt(kinematic.rho_max[row, col]),
                                     _fmt(rho),
                                     COMPARE_CLASSES[codes[row, col]]))
    return _final_paths(out, files), disagree
