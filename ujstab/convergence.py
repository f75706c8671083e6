"""Mesh convergence of a stability chart (``ujstab converge``).

The same chart is computed with 1, 2, 4, … elements per shaft (reduced where the config asks
for it, docs/theory.md §12) and each mesh is compared with the finest: the share of points
whose verdict differs, and the largest change of max|ρ|. A chart is converged where further
refinement no longer changes the verdicts that matter (the wide tongues); an undamped chart
keeps gaining thin high-order tongues of higher modes with every refinement, so its unstable
share need not settle (README, "Is the chart converged?").
"""

import csv
from dataclasses import dataclass, replace

import numpy as np

from . import reduction
from .chain_config import ChainSpec, PhysicalChainSpec
from .physical import PhysicalSpec
from .sweep import run_sweep

CONVERGENCE_COLUMNS = ("elements", "modes", "unstable_share", "disagreement", "rho_change",
                       "seconds")
"""Columns of NAME_convergence.csv: elements per shaft, the modes kept per shaft ("full" for
the nodal model, else "m1 m2", or one count per shaft of a chain), the unstable share, the
share of points whose verdict differs from the finest mesh's, the largest |Δ max|ρ|| against
it, and the compute time [s]."""


@dataclass(frozen=True)
class MeshResult:
    """One mesh of a convergence study: its elements per shaft, modes and chart."""

    elements: int
    modes: tuple | None
    result: object  # a ujstab.sweep.SweepResult

    @property
    def modes_label(self):
        """The modes kept, as the CSV and the progress lines show them: "full", "m1 m2", or
        for ``modes = "auto"`` chosen speed by speed the smallest and largest basis,
        "m1 m2 to m1 m2" (docs/theory.md §12.3)."""
        if self.modes is None:
            return "full"
        if isinstance(self.modes[0], tuple):
            return " to ".join(dict.fromkeys(" ".join(map(str, m)) for m in self.modes))
        return " ".join(map(str, self.modes))


def with_elements(config, elements):
    """A copy of ``config`` with ``elements`` quadratic elements in each shaft (of a chain
    too, docs/theory.md §13)."""
    spec = config.model
    if isinstance(spec, PhysicalChainSpec):
        spec = replace(spec, shafts=tuple(
            replace(s, shaft=replace(s.shaft, elements=elements)) for s in spec.shafts))
    elif isinstance(spec, ChainSpec):
        spec = replace(spec, shafts=tuple(replace(s, elements=elements) for s in spec.shafts))
    elif isinstance(spec, PhysicalSpec):
        spec = replace(spec, shaft1=replace(spec.shaft1, elements=elements),
                       shaft2=replace(spec.shaft2, elements=elements))
    else:
        spec = replace(spec, elements=(elements, elements))
    return replace(config, model=spec)


def run_convergence(config, elements, jobs=2, progress=None):
    """Charts of ``config`` at each count in ``elements`` (ascending); a list of
    :class:`MeshResult`. ``progress(index, count, mesh_result)`` is called after each mesh."""
    out = []
    for index, count in enumerate(elements):
        conf = with_elements(config, count)
        model = conf.model.model(conf.sweep.length_ratio if conf.sweep.y_name == "alpha"
                                 else None)
        modes = getattr(model, "modes", None)
        if getattr(model, "per_speed", False):  # each speed its basis: the smallest, largest
            bases = reduction.speed_groups(model, conf.sweep.omega.values())
            modes = (bases[0][0].modes, bases[-1][0].modes)
        mesh = MeshResult(count, modes, run_sweep(conf, jobs=jobs))
        out.append(mesh)
        if progress is not None:
            progress(index, len(elements), mesh)
    return out


def table(meshes):
    """Rows of NAME_convergence.csv (dicts keyed by :data:`CONVERGENCE_COLUMNS`)."""
    finest = meshes[-1].result
    rows = []
    for mesh in meshes:
        r = mesh.result
        rows.append({
            "elements": mesh.elements,
            "modes": mesh.modes_label,
            "unstable_share": r.unstable_fraction,
            "disagreement": float(np.mean(r.unstable != finest.unstable)),
            "rho_change": float(np.max(np.abs(r.rho_max - finest.rho_max))),
            "seconds": r.seconds,
        })
    return rows


def settled_from(meshes):
    """(ny, nx) index of the coarsest mesh from which on every mesh has the finest verdict."""
    finest = meshes[-1].result.unstable
    settled = np.full(finest.shape, len(meshes) - 1)
    for index in range(len(meshes) - 2, -1, -1):
        agrees = meshes[index].result.unstable == finest
        settled = np.where(agrees & (settled == index + 1), index, settled)
    return settled


def write_convergence_outputs(config, meshes, directory, fmt="png", dpi=None):
    """NAME_convergence.csv and NAME_convergence.png (.svg, .pdf: ``fmt``, at ``dpi``) in
    ``directory``; returns the paths."""
    from .outputs import OutputSet
    from .report import DPI, write_chart

    rows = table(meshes)
    with OutputSet(directory, f"{config.name}_convergence") as out:
        with open(out.path(f"{config.name}_convergence.csv"), "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(CONVERGENCE_COLUMNS)
            for row in rows:
                writer.writerow((row["elements"], row["modes"], f"{row['unstable_share']:.6f}",
                                 f"{row['disagreement']:.6f}", f"{row['rho_change']:.6g}",
                                 f"{row['seconds']:.2f}"))
        write_chart(convergence_chart(config, meshes, rows),
                    out.path(f"{config.name}_convergence.{fmt}"), fmt, DPI if dpi is None else dpi)
    return out.written


def convergence_chart(config, meshes, rows):
    """Left: where the verdicts settle (the coarsest mesh from which on each point has the
    finest mesh's verdict), with the finest mesh's unstable zones outlined. Right: unstable
    share and disagreement against the elements per shaft."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from .report import DPI, _chart_axes, _edges

    finest = meshes[-1].result
    fig = Figure(figsize=(13, 6.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1, 2, width_ratios=(3, 1))
    ax = fig.add_subplot(grid[0])
    axes = _chart_axes(config, finest)
    xs, ys = finest.omega * axes.x_scale, finest.y * axes.y_scale
    settled = settled_from(meshes)
    # code 0: stable on every mesh; 1: unstable on every mesh; k + 1: settles at mesh k ≥ 1
    codes = np.where(settled == 0, finest.unstable.astype(int), settled + 1)
    shades = ["#fdd49e", "#fc8d59", "#d7301f", "#7f0000", "#3f007d", "#000000", "#00441b"]
    colours = ["white", "0.8"] + shades[: len(meshes) - 1]
    ax.pcolormesh(_edges(xs), _edges(ys), codes, cmap=ListedColormap(colours),
                  vmin=-0.5, vmax=len(colours) - 0.5, rasterized=True)
    if finest.unstable.any() and not finest.unstable.all():
        ax.contour(xs, ys, finest.unstable.astype(float), levels=[0.5], colors="0.15",
                   linewidths=0.6)
    ax.set_xlim(xs[0], xs[-1])
    ax.set_ylim(ys[0], ys[-1])
    ax.set_xlabel(axes.x_label)
    ax.set_ylabel(axes.y_label)
    first = meshes[0].elements
    labels = [f"stable on every mesh ({100 * np.mean(codes == 0):.1f} %)",
              f"unstable on every mesh ({100 * np.mean(codes == 1):.1f} %)"] + [
        f"verdict settles at {m.elements} elements ({100 * np.mean(settled == i):.1f} %)"
        for i, m in enumerate(meshes[1:], start=1)]
    labels[0] += f" from {first} element{'s' if first > 1 else ''}"
    handles = [Patch(facecolor=c, edgecolor="0.6", label=text) for c, text in zip(colours, labels)]
    handles.append(Patch(facecolor="none", edgecolor="0.15",
                         label=f"outline: unstable with {meshes[-1].elements} elements"))
    # below the map, not on it: inside, it covered the map's top-left corner
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3,
              fontsize=7, frameon=False)
    ax.set_title(f"{config.name}: where the stability verdict changes with the mesh",
                 parse_math=False)

    side = fig.add_subplot(grid[1])
    counts = [r["elements"] for r in rows]
    side.plot(counts, [100 * r["unstable_share"] for r in rows], "o-", color="0.2",
              label="unstable share")
    side.plot(counts, [100 * r["disagreement"] for r in rows], "s--", color="#d7301f",
              label=f"verdict differs from {counts[-1]} elements")
    side.set_xscale("log", base=2)
    side.set_xlim(counts[0] / 1.3, counts[-1] * 1.6)
    side.set_xticks(counts, [str(c) for c in counts])
    side.set_xlabel("elements per shaft")
    side.set_ylabel("share of the grid's points [%]")
    side.grid(alpha=0.3)
    side.legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 1.01), borderaxespad=0.0)
    # (above the axes: inside, it covered the finest mesh's note at the bottom right)
    for r in rows:  # the finest mesh's note to the left of its point, inside the axes
        modes = "" if r["modes"] == "full" else f"\nmodes {r['modes']}"
        last = r is rows[-1]
        side.annotate(f"{r['seconds']:.0f} s{modes}", (r["elements"], 100 * r["disagreement"]),
                      xytext=(-4 if last else 4, 6), textcoords="offset points",
                      ha="right" if last else "left", fontsize=6.5, color="0.3")
    return fig
