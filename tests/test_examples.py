"""The examples run as they are shipped (examples/quickstart.py), on a coarse grid."""

import importlib.util
from pathlib import Path

import matplotlib
import numpy as np

from ujstab import config as cfg
from ujstab import floquet
from ujstab.resonance import natural_frequencies

matplotlib.use("Agg")

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_quickstart_runs_and_its_numbers_are_the_modules(tmp_path, capsys):
    out = tmp_path / "quickstart.png"
    frequencies, point, result = load("quickstart").main(out=out, grid=(24, 12), jobs=1)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    model = cfg.load_config(EXAMPLES.parent / "configs" / "fig2.toml").model.model()
    np.testing.assert_allclose(frequencies, natural_frequencies(model), rtol=1e-12)
    # the point lies in the S21 tongue of the seed's Fig. 2
    direct = floquet.analyze_point(model, 2.4, 0.6)
    assert point.rho_max == direct.rho_max > 1.05 and point.zone == "subharmonic"
    assert result.shape == (12, 24) and result.unstable.any() and result.stable.any()
    printed = capsys.readouterr().out
    assert "max|ρ| = 1.0543" in printed and "unstable (subharmonic)" in printed


def test_readme_python_api_gets_a_chart_into_your_figure_in_five_lines(monkeypatch):
    """The first Python block of README's "Python API" section, run as written (only the
    sweep's grid made coarse), puts the chart into the reader's own Axes in five lines."""
    import re

    import ujstab

    text = (EXAMPLES.parent / "README.md").read_text(encoding="utf-8")
    section = text.split("## Python API", 1)[1]
    block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    lines = [line for line in block.splitlines() if line.strip()]
    assert len(lines) == 5, block
    sweep = ujstab.sweep
    monkeypatch.setattr(ujstab, "sweep", lambda config, jobs: sweep(
        config, omega=(0.05, 6.0, 16), alpha=(0.0, 1.2, 8), jobs=1))
    scope = {}
    exec(compile(block, "README.md", "exec"), scope)
    ax, fig = scope["ax"], scope["fig"]
    assert ax.figure is fig and ax.collections and ax.get_legend() is not None
    assert scope["result"].shape == (8, 16) and scope["result"].name == "fig2"
    scope["plt"].close(fig)
