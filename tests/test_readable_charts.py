"""Charts stay readable for any model (issue 12): resolved lines only, no overlapping labels,
ASCII labels in the CSV files."""

import csv
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.text import Annotation

from ujstab.config import load_config, with_grid
from ujstab.mesh import RESOLVED, frequency_errors
from ujstab.report import chart, drawn_lines, row_lines, write_sweep_outputs, zones
from ujstab.resonance import ResonanceLine, resonance_lines
from ujstab.sweep import run_sweep

CONFIGS = Path(__file__).parents[1] / "configs"


@pytest.fixture(scope="module")
def fig4b():
    conf = with_grid(load_config(CONFIGS / "fig4b.toml"), 40, 20)
    return conf, run_sweep(conf, jobs=1)


def _boxes(fig, kind):
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    texts = [t for t in ax.texts if isinstance(t, Annotation) == (kind == "zone")]
    return ax, [t.get_window_extent(renderer) for t in texts], texts


def test_zone_labels_stay_apart_and_inside_the_axes(fig4b):
    conf, result = fig4b
    fig = chart(conf, result, row_lines(conf, result), conf.title)
    fig.draw_without_rendering()
    ax, boxes, texts = _boxes(fig, "zone")
    assert len(texts) >= 5
    inside = ax.get_window_extent(fig.canvas.get_renderer())
    for k, box in enumerate(boxes):
        assert inside.x0 <= box.x0 and box.x1 <= inside.x1
        assert inside.y0 <= box.y0 and box.y1 <= inside.y1
        assert not any(box.overlaps(other) for other in boxes[k + 1 :]), texts[k].get_text()


def test_top_labels_never_overlap_for_a_fine_model(make_config):
    conf = make_config(name="p4", model={"elements": [4, 4]},
                       sweep={"omega": [0.1, 6.0, 3], "alpha": [0.0, 0.1, 2]})
    result = run_sweep(conf, jobs=1)
    lines = row_lines(conf, result)
    drawn = drawn_lines(conf, result, lines)
    errors = frequency_errors(conf.model.model())
    for i in drawn:  # only resolved modes, inside the range
        line = lines[0][i]
        assert all(errors[m - 1] <= RESOLVED for m in (line.i, line.j) if m)
        assert 0.1 <= line.omega <= 6.0
    assert len(drawn) < len([l for l in lines[0] if 0.1 <= l.omega <= 6.0])
    fig = chart(conf, result, lines)
    fig.draw_without_rendering()
    _, boxes, texts = _boxes(fig, "top")
    assert len(texts) >= 8
    for k, box in enumerate(boxes):
        assert not any(box.overlaps(other) for other in boxes[k + 1 :]), texts[k].get_text()


def test_csv_labels_use_an_ascii_hyphen(fig4b, tmp_path):
    conf, result = fig4b
    write_sweep_outputs(conf, result, tmp_path)
    for name in ("fig4b_zones.csv", "fig4b_resonances.csv"):
        text = (tmp_path / name).read_text(encoding="utf-8")
        assert "−" not in text
    with open(tmp_path / "fig4b_resonances.csv") as fh:
        labels = {r["label"] for r in csv.DictReader(fh)}
    assert "C12-1" in labels and "C12+1" in labels
    assert np.isfinite(result.rho_max).all()


def _one_row(omega, unstable, zone, peak):
    """A one-row chart result with the fields zones() reads."""
    omega = np.asarray(omega, dtype=float)
    rho = np.where(unstable, 1.01, 0.99)
    rho[peak] = 1.02
    return SimpleNamespace(omega=omega, alpha=np.array([1.0]), length_ratio=np.array([1.0]),
                           unstable=np.array([unstable]), zone=np.array([zone], dtype=object),
                           rho_max=np.array([rho]), shape=(1, len(omega)), phase=None,
                           twist1=None)


def _read_label(label):
    """(type letter, i, j, k) from a label: digits run together only where every number has
    one digit, else a dot separates them (the rule of ResonanceLine.label)."""
    kind, rest = label[0], label[1:]
    if kind == "C":
        cut = max(rest.rfind("+"), rest.rfind("−"))
        numbers, k = rest[:cut], rest[cut + 1 :]
        i, j = numbers.split(".") if "." in numbers else tuple(numbers)
        return kind, int(i), int(j), int(k)
    i, k = rest.split(".") if "." in rest else tuple(rest)
    return kind, int(i), 0, int(k)


def test_labels_of_two_digit_modes_read_back():
    # Twelve modes (fig2_converged's chart has 21): "C1012−1" could be modes 10 and 12 or
    # 1 and 012, "S111" mode 11 order 1 or mode 1 order 11.
    lines = resonance_lines(np.arange(1.0, 13.0), orders=(1, 2, 11))
    labels = [line.label for line in lines]
    assert len(set(labels)) == len(labels)
    for line, label in zip(lines, labels):
        assert _read_label(label) == (line.type[0].upper() if line.j == 0 else "C", line.i,
                                      line.j, line.k), label
    assert {"H11", "S92", "C12+1", "C89−2"} <= set(labels)  # the seed's style where it reads


def test_zone_labels_name_resolved_modes_only():
    # fig2_converged near Ω = 5.8, α ≈ 1.1: a harmonic zone over two grid points. H13,2 of the
    # reduced model's stiff mode 13 (18 % off) lies inside it, H8,1 (resolved) half a step out.
    omega = np.arange(5.55, 6.0, 0.075)
    unstable = [False, False, False, True, True, False]
    zone = ["", "", "", "harmonic", "harmonic", ""]
    result = _one_row(omega, unstable, zone, peak=3)
    lines = [[ResonanceLine("harmonic", 8, 0, 1, 5.898), ResonanceLine("harmonic", 13, 0, 2, 5.796),
              ResonanceLine("sum", 3, 5, 1, 5.498)]]
    resolved = frozenset(range(1, 12))
    assert [z.label for z in zones(result, lines)] == ["H13.2"]  # every mode counts as resolved
    (found,) = zones(result, lines, resolved)
    assert (found.label, found.line) == ("H81", "H81")
    # Only the unresolved line near the zone: its line is reported, the label says "unknown".
    (found,) = zones(result, [lines[0][1:]], resolved)
    assert (found.label, found.line) == ("H?", "H13.2")


def test_coinciding_lines_name_the_lowest_order():
    # On a converged uniform driveline ω_2 = 3 ω_1, so S11 and S22 are one line on the chart.
    omega = np.linspace(0.7, 0.9, 9)
    unstable = [False, False, True, True, True, False, False, False, False]
    result = _one_row(omega, unstable, [""] * 2 + ["subharmonic"] * 3 + [""] * 4, peak=3)
    w1 = np.pi / 4
    # S22 a hair nearer the peak (as rounding of ω_2 may put it): still S11.
    lines = [[ResonanceLine("subharmonic", 2, 0, 2, w1 - 1e-4),
              ResonanceLine("subharmonic", 1, 0, 1, w1)]]
    assert [z.label for z in zones(result, lines, frozenset({1, 2}))] == ["S11"]
