"""CSV tables and PNG charts from computed results. Consumes result objects; computes nothing
but derived tables (zone intervals, line positions). Uses matplotlib's Figure API only.

Every file is written under a temporary name and renamed only when all of a job's files are
complete (:class:`AtomicOutputs`), so an interrupted run leaves nothing half-written.
"""

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.transforms import blended_transform_factory

from .resonance import RESONANCE_TYPES, natural_frequencies, resonance_lines

GRID_COLUMNS = ("omega", "alpha", "length_ratio", "rho_max", "stable", "zone")
RESONANCE_COLUMNS = ("type", "i", "j", "k", "omega", "label")
ZONE_COLUMNS = ("alpha", "length_ratio", "omega_start", "omega_end", "omega_peak", "rho_peak",
                "zone", "line", "line_omega")
DPI = 150

# Which Eq. 26 line types can explain a zone of each multiplier type (MODEL.md §6–7).
_COMPATIBLE = {"harmonic": ("harmonic",), "subharmonic": ("subharmonic",),
               "combination": ("sum", "difference")}
_LINE_STYLE = {
    "harmonic": {"color": "tab:blue", "linestyle": ":"},
    "subharmonic": {"color": "tab:red", "linestyle": "-"},
    "sum": {"color": "tab:green", "linestyle": "--"},
    "difference": {"color": "tab:purple", "linestyle": "-."},
}


class AtomicOutputs:
    """Collects files written under temporary names; renames them all on success.

    Use as a context manager: ``with AtomicOutputs(dir) as out: write(out.path("a.csv"))``.
    On any exception (KeyboardInterrupt included) the temporary files are removed.
    """

    def __init__(self, directory):
        self.directory = Path(directory)
        self._pending = []

    def path(self, filename):
        final = self.directory / filename
        temp = self.directory / f".{filename}.tmp{os.getpid()}"
        self._pending.append((temp, final))
        return temp

    def __enter__(self):
        self.directory.mkdir(parents=True, exist_ok=True)
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            for temp, final in self._pending:
                os.replace(temp, final)
            self.written = [final for _, final in self._pending]
        else:
            for temp, _ in self._pending:
                temp.unlink(missing_ok=True)
        return False


def _fmt(x, digits=7):
    return "" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{x:.{digits}g}"


def row_lines(config, result):
    """Eq. 26 lines of each row at α = 0: a list (one per row) of ResonanceLine lists.

    For an α sweep every row has the same lines; for an l2/l1 sweep they move with the row.
    """
    kinds, orders = config.plot.resonances, config.plot.orders
    if result.y_name == "alpha":
        lines = resonance_lines(natural_frequencies(config.model.model()), kinds, orders)
        return [lines] * len(result.y)
    return [resonance_lines(natural_frequencies(config.model.model(r)), kinds, orders)
            for r in result.length_ratio]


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


def zones(result, lines_per_row):
    """Unstable intervals of each row: contiguous runs of unstable points along Ω.

    The zone type is that of the point of largest max|ρ|; the line is the nearest Eq. 26 line
    of a compatible type (harmonic ↔ harmonic, subharmonic ↔ subharmonic, combination ↔ sum or
    difference), nearest meaning smallest distance from the line's Ω to the interval.
    """
    out = []
    unstable = ~result.stable
    for row in range(result.shape[0]):
        flags = np.concatenate([[False], unstable[row], [False]])
        edges = np.flatnonzero(np.diff(flags.astype(int)))
        for lo, hi in zip(edges[::2], edges[1::2]):
            segment = slice(lo, hi)
            peak = lo + int(np.argmax(result.rho_max[row, segment]))
            kind = str(result.zone[row, peak])
            w0, w1 = result.omega[lo], result.omega[hi - 1]
            candidates = [l for l in lines_per_row[row] if l.type in _COMPATIBLE[kind]] \
                or lines_per_row[row]
            best = min(candidates, key=lambda l: (max(w0 - l.omega, l.omega - w1, 0.0),
                                                  abs(l.omega - result.omega[peak])),
                       default=None)
            out.append(Zone(float(result.alpha[row]), float(result.length_ratio[row]),
                            float(w0), float(w1), float(result.omega[peak]),
                            float(result.rho_max[row, peak]), kind,
                            best.label if best else "", float(best.omega) if best else float("nan")))
    return out


def write_grid_csv(result, path):
    """One row per grid point: omega, alpha, length_ratio, rho_max, stable, zone."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(GRID_COLUMNS)
        stable = result.stable
        for row in range(result.shape[0]):
            a, r = _fmt(result.alpha[row]), _fmt(result.length_ratio[row])
            for col, w in enumerate(result.omega):
                writer.writerow((_fmt(w), a, r, f"{result.rho_max[row, col]:.10g}",
                                 "true" if stable[row, col] else "false",
                                 result.zone[row, col]))


def write_resonance_csv(lines, path):
    """The Eq. 26 table: type, i, j, k, omega, label (the seed's Table II layout, long form)."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(RESONANCE_COLUMNS)
        for l in lines:
            writer.writerow((l.type, l.i, l.j, l.k, _fmt(l.omega), l.label))


def write_frequency_tables(frequencies, lines, directory):
    """table1.csv (mode, omega: the seed's Table I) and table2.csv (Eq. 26, the seed's Table
    II in long form) in ``directory``."""
    with AtomicOutputs(directory) as out:
        with open(out.path("table1.csv"), "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(("mode", "omega"))
            writer.writerows((i + 1, _fmt(w)) for i, w in enumerate(frequencies))
        write_resonance_csv(lines, out.path("table2.csv"))
    return out.written


def write_zones_csv(zone_list, path):
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(ZONE_COLUMNS)
        for z in zone_list:
            writer.writerow((_fmt(z.alpha), _fmt(z.length_ratio), _fmt(z.omega_start),
                             _fmt(z.omega_end), _fmt(z.omega_peak), f"{z.rho_peak:.10g}",
                             z.zone, z.line, _fmt(z.line_omega)))


def write_config_toml(config, path):
    with open(path, "wb") as fh:
        tomli_w.dump(config.to_toml(), fh)


def _edges(values):
    """Cell edges around grid values (for pcolormesh)."""
    mid = 0.5 * (values[1:] + values[:-1])
    return np.concatenate([[values[0] - (mid[0] - values[0])], mid,
                           [values[-1] + (values[-1] - mid[-1])]])


def chart(config, result, lines_per_row, title=None):
    """The stability chart as a matplotlib Figure (Ω on x; α or l2/l1 on y)."""
    fig = Figure(figsize=(11, 6.5), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.pcolormesh(_edges(result.omega), _edges(result.y), (~result.stable).astype(float),
                  cmap=ListedColormap(["white", "0.35"]), vmin=0, vmax=1, rasterized=True)
    x0, x1 = result.omega[0], result.omega[-1]
    top = blended_transform_factory(ax.transData, ax.transAxes)
    if result.y_name == "alpha":
        for line in lines_per_row[0]:
            if x0 <= line.omega <= x1:
                style = _LINE_STYLE[line.type]
                ax.axvline(line.omega, lw=1.3 if line.k == 1 else 0.8, alpha=0.85, **style)
                if line.k == 1:
                    ax.text(line.omega, 1.005, line.label, transform=top, rotation=90,
                            fontsize=6.5, ha="center", va="bottom", color=style["color"])
    else:
        count = len(lines_per_row[0])
        for index in range(count):
            line = lines_per_row[0][index]
            omega = np.array([row[index].omega for row in lines_per_row])
            style = _LINE_STYLE[line.type]
            ax.plot(omega, result.y, lw=1.3 if line.k == 1 else 0.8, alpha=0.85, **style)
            last = omega[-1]
            if line.k == 1 and x0 <= last <= x1:
                ax.text(last, 1.005, line.label, transform=top, rotation=90, fontsize=6.5,
                        ha="center", va="bottom", color=style["color"])
    ax.set_xlim(x0, x1)
    ax.set_ylim(result.y[0], result.y[-1])
    ax.set_xlabel("dimensionless input speed Ω = Ω0 √(J1/k1)")
    ax.set_ylabel("joint angle α [rad]" if result.y_name == "alpha" else "length ratio l2/l1")
    handles = [Patch(facecolor="0.35", label=f"unstable (max|ρ| > 1 + {result.tolerance:g})")]
    used = {l.type for l in lines_per_row[0]}
    names = {"harmonic": "harmonic ω_i/2k", "subharmonic": "subharmonic ω_i/(2k−1)",
             "sum": "sum (ω_i+ω_j)/2k", "difference": "difference (ω_j−ω_i)/2k"}
    handles += [Line2D([], [], lw=1.3, label=names[t], **_LINE_STYLE[t])
                for t in RESONANCE_TYPES if t in used]
    fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False,
               title="Eq. 26 lines\n(thick k = 1, thin k ≥ 2)", title_fontsize=8,
               alignment="left")
    if title:
        ax.set_title(title, pad=28)
    return fig


def write_chart(fig, path):
    fig.savefig(path, format="png", dpi=DPI)


def write_sweep_outputs(config, result, directory):
    """Write the five outputs of a sweep into ``directory``; returns the final paths."""
    name = config.name
    lines = row_lines(config, result)
    table = resonance_lines(natural_frequencies(config.model.model()), RESONANCE_TYPES,
                            config.plot.orders)
    with AtomicOutputs(directory) as out:
        write_chart(chart(config, result, lines, config.title), out.path(f"{name}.png"))
        write_grid_csv(result, out.path(f"{name}_grid.csv"))
        write_resonance_csv(table, out.path(f"{name}_resonances.csv"))
        write_zones_csv(zones(result, lines), out.path(f"{name}_zones.csv"))
        write_config_toml(config, out.path(f"{name}.toml"))
    return out.written
