"""Charts stay readable for any model (issue 12): resolved lines only, no overlapping labels,
ASCII labels in the CSV files."""

import csv
from pathlib import Path

import numpy as np
import pytest
from matplotlib.text import Annotation

from ujstab.config import load_config, with_grid
from ujstab.mesh import RESOLVED, frequency_errors
from ujstab.report import chart, drawn_lines, row_lines, write_sweep_outputs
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
