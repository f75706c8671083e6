"""The seed paper's claims about Figs. 3 and 4, checked on moderate grids.

(That the tongues start on the Table II lines is checked in test_sweep.py.)
"""

from dataclasses import replace
from pathlib import Path

import pytest

from ujstab.config import Axis, SweepSpec, load_config, with_grid
from ujstab.report import row_lines, zones
from ujstab.sweep import run_sweep

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def share(name, nx, ny):
    return run_sweep(with_grid(load_config(CONFIGS / f"{name}.toml"), nx, ny), jobs=2)


def test_fig3_longer_driven_shaft_lowers_the_tongues_and_stabilizes():
    short, long = share("fig3a", 120, 40), share("fig3b", 120, 40)
    assert long.unstable_fraction < short.unstable_fraction
    # Tongue positions from the Floquet results on one shared Ω window at α = 0.2 rad: the
    # strongest zone labeled S11 (resp. S21) of each chart.
    peaks = {}
    for name in ("fig3a", "fig3b"):
        conf = replace(load_config(CONFIGS / f"{name}.toml"),
                       sweep=SweepSpec(Axis(0.3, 3.0, 1351), Axis(0.15, 0.2, 2), None))
        result = run_sweep(conf, jobs=2)
        found = [z for z in zones(result, row_lines(conf, result)) if z.alpha == 0.2]
        for label in ("S11", "S21"):
            tongue = [z for z in found if z.label == label]
            assert tongue, f"{name}: no {label} zone at α = 0.2"
            peaks[name, label] = max(tongue, key=lambda z: z.rho_peak).omega_peak
    for label in ("S11", "S21"):
        assert peaks["fig3b", label] < peaks["fig3a", label] - 0.1, peaks


def test_fig4_zones_widen_with_the_joint_angle():
    assert share("fig4b", 100, 50).unstable_fraction > share("fig4a", 100, 50).unstable_fraction


@pytest.mark.parametrize("name", ["fig2", "fig3a", "fig3b", "fig4a", "fig4b", "damped"])
def test_bundled_configs_are_valid_and_high_resolution(name):
    sweep = load_config(CONFIGS / f"{name}.toml").sweep
    assert sweep.omega.num >= 400 and sweep.y_axis.num >= 200
