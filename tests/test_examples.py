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
