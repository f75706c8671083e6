"""A study's summary table (NAME_study.csv) and small-multiples chart (NAME_study.png).

Consumes the :class:`ujstab.sweep.SweepResult` of every variant of a
:class:`ujstab.study.Study`; computes nothing but derived numbers (shares, lowest unstable
α of each probed tongue, lowest unstable Ω).
"""

import csv
import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .report import (
    _LINE_STYLE,
    DPI,
    FAILED_COLOUR,
    _chart_axes,
    _edges,
    _fmt,
    drawn_lines,
    label_orders,
    resolved_modes,
    row_lines,
    write_chart,
    zones,
)
from .resonance import natural_frequencies, resonance_lines
from .study import symbol, value_text

_DEFAULT_PROBES = 4  # tongues reported by default: the lowest k = 1 subharmonic / sum lines
_PROBE_TYPES = ("subharmonic", "sum")  # the types that destabilize (docs/theory.md §7)


def probe_labels(study):
    """The Eq. 26 line labels whose tongues the summary reports, checked against the lines
    the charts draw: the study's ``probes``, else the lowest few k = 1 subharmonic and
    sum-type lines of the base model inside the Ω range. Raises ValueError for an unknown
    label (a message naming the labels there are)."""
    conf = study.base
    ratio = conf.sweep.length_ratio if conf.sweep.y_name == "alpha" else None
    lines = resonance_lines(natural_frequencies(conf.model.model(ratio)), conf.plot.resonances,
                            label_orders(conf))
    labels = [line.label for line in lines]
    if study.probes is not None:
        for label in study.probes:
            if label not in labels:
                raise ValueError(f"no Eq. 26 line {label!r} among the chart's lines "
                                 f"({', '.join(labels)})")
        return tuple(study.probes)
    if conf.sweep.y_name != "alpha":
        return ()
    omega = conf.sweep.omega
    inside = sorted((line for line in lines if line.k == 1 and line.type in _PROBE_TYPES
                     and omega.start <= line.omega <= omega.stop), key=lambda line: line.omega)
    return tuple(line.label for line in inside[:_DEFAULT_PROBES])


def summarize(study, results, probes):
    """One dict per variant: the varied values, shares, lowest unstable Ω and, for charts over
    α, each probed tongue's line position and lowest unstable α (None where it does not open
    inside the chart)."""
    rows = []
    for variant, result in zip(study.variants, results):
        row = dict(zip(study.keys, variant.values))
        row["unstable_share"] = result.unstable_fraction
        if result.about == "orbit":
            row["no_verdict_share"] = float(np.mean(result.failed))
        unstable = result.unstable
        columns = np.flatnonzero(unstable.any(axis=0))
        row["omega_min"] = float(result.omega[columns[0]]) if len(columns) else None
        if result.rpm_per_omega is not None:
            row["speed_rpm_min"] = None if row["omega_min"] is None else \
                row["omega_min"] * result.rpm_per_omega
        if result.y_name == "length_ratio":
            row["length_ratio_at_omega_min"] = None if not len(columns) else \
                float(result.length_ratio[np.flatnonzero(unstable[:, columns[0]])[0]])
        lines = row_lines(variant.config, result)
        found = zones(result, lines, resolved_modes(variant.config, result))
        for label in probes:
            line = next((x for x in lines[0] if x.label == label), None)
            row[f"{label}_omega"] = None if line is None else float(line.omega)
            if result.y_name == "alpha":
                alphas = [z.alpha for z in found if z.label == label]
                row[f"{label}_alpha_min"] = min(alphas) if alphas else None
                if result.degrees:
                    row[f"{label}_alpha_min_deg"] = None if not alphas else \
                        math.degrees(min(alphas))
        row["folder"] = f"{study.name}/{variant.label}"
        rows.append(row)
    return rows


def write_study_csv(study, rows, path):
    """The summary rows as CSV, one line per variant (an empty cell: no such value, e.g. a
    tongue that does not open inside the chart)."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(list(rows[0]))
        for row in rows:
            writer.writerow([value_text(v) if c in study.keys else
                             "" if v is None else _fmt(v) if isinstance(v, float) else v
                             for c, v in row.items()])


def _grid_shape(study):
    if len(study.keys) == 2:
        return len(study.values[0]), len(study.values[1])
    n = len(study.variants)
    cols = min(n, 4 if n != 5 and n != 6 else 3)
    return -(-n // cols), cols


def study_chart(study, results, rows):
    """Small multiples: one panel per variant, all on the same axes (the base chart's), the
    unstable points shaded and the k = 1 Eq. 26 lines drawn. Two varied keys: the first
    down the rows, the second across the columns."""
    nrows, ncols = _grid_shape(study)
    fig = Figure(figsize=(2.9 * ncols + 1.6, 2.35 * nrows + 1.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)
    first = results[0]
    chart_axes = _chart_axes(study.base, first)
    failed_any = False
    for k, (variant, result, row) in enumerate(zip(study.variants, results, rows)):
        ax = axes[k // ncols, k % ncols]
        xs, ys = result.omega * chart_axes.x_scale, result.y * chart_axes.y_scale
        if result.failed.any():
            failed_any = True
            ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_where(~result.failed, result.failed),
                          cmap=ListedColormap([FAILED_COLOUR]), vmin=0, vmax=1, rasterized=True)
        ax.pcolormesh(_edges(xs), _edges(ys),
                      np.ma.masked_where(~result.unstable, result.unstable),
                      cmap=ListedColormap(["0.35"]), vmin=0, vmax=1, rasterized=True)
        lines = row_lines(variant.config, result)
        for index in drawn_lines(variant.config, result, lines):  # as the chart itself draws
            line = lines[0][index]
            if line.k != 1:
                continue
            style = _LINE_STYLE[line.type]
            if result.y_name == "alpha" and variant.config.plot.lines == "alpha0":
                if result.omega[0] <= line.omega <= result.omega[-1]:
                    ax.axvline(line.omega * chart_axes.x_scale, lw=0.7, alpha=0.8, **style)
            else:
                omega = np.array([r[index].omega for r in lines])
                ax.plot(omega * chart_axes.x_scale, ys, lw=0.7, alpha=0.8, **style)
        ax.set_xlim(xs[0], xs[-1])
        ax.set_ylim(ys[0], ys[-1])
        text = ", ".join(f"{symbol(key)} = {value_text(v)}"
                         for key, v in zip(study.keys, variant.values))
        ax.set_title(f"{text}: {100 * row['unstable_share']:.1f} % unstable", fontsize=8.5,
                     parse_math=False)
        ax.tick_params(labelsize=7)
    spare = list(range(len(study.variants), nrows * ncols))
    for k in spare:
        axes[k // ncols, k % ncols].axis("off")
        above = axes[k // ncols - 1, k % ncols]
        above.tick_params(labelbottom=True)  # the panel above ends its column
    fig.supxlabel(chart_axes.x_label, fontsize=9)
    fig.supylabel(chart_axes.y_label, fontsize=9)
    handles = [Patch(facecolor="0.35", label=f"unstable (max|ρ| > 1 + {first.tolerance:g})")]
    if failed_any:
        handles.append(Patch(facecolor=FAILED_COLOUR, label="no periodic orbit found"))
    used = {x.type for x in row_lines(study.variants[0].config, first)[0] if x.k == 1}
    handles += [Line2D([], [], lw=1.0, label=f"Eq. 26 {t}, k = 1", **_LINE_STYLE[t])
                for t in _LINE_STYLE if t in used]
    if spare:  # the legend fills the empty panels
        axes[spare[0] // ncols, spare[0] % ncols].legend(handles=handles, loc="center",
                                                         fontsize=8, frameon=False)
    else:
        fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False)
    fig.suptitle(study.title or f"study {study.name}", fontsize=11)
    return fig


def write_study_outputs(study, results, probes, out, fmt="png", dpi=DPI):
    """NAME_study.csv, NAME_study.png (or .svg, .pdf: ``fmt``, at ``dpi``) and
    NAME_study.toml (the resolved study) through the output set ``out`` (an
    :class:`ujstab.report.AtomicOutputs`); returns the summary rows."""
    import tomli_w

    rows = summarize(study, results, probes)
    write_study_csv(study, rows, out.path(f"{study.name}_study.csv"))
    write_chart(study_chart(study, results, rows), out.path(f"{study.name}_study.{fmt}"), fmt,
                dpi)
    with open(out.path(f"{study.name}_study.toml"), "wb") as fh:
        tomli_w.dump(study.to_toml(), fh)
    return rows
