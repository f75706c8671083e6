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
    # tongue positions near α → 0: peaks of the first subharmonic and sum-type zones
    for label in ("S11", "C12+1", "S21"):
        peaks = []
        for name in ("fig3a", "fig3b"):
            conf = load_config(CONFIGS / f"{name}.toml")
            line = next(l for l in row_lines(conf, share(name, 2, 2))[0] if l.label == label)
            strip = SweepSpec(Axis(line.omega - 0.05, line.omega + 0.05, 201),
                              Axis(0.15, 0.2, 2), None)
            conf = replace(conf, sweep=strip)
            result = run_sweep(conf, jobs=1)
            found = [z for z in zones(result, row_lines(conf, result)) if z.line == label]
            assert found, f"{name}: no {label} zone"
            peaks.append(max(found, key=lambda z: z.rho_peak).omega_peak)
        assert peaks[1] < peaks[0], f"{label}: l2 = 1.5 l1 tongue not below l2 = 0.7 l1"


def test_fig4_zones_widen_with_the_joint_angle():
    assert share("fig4b", 100, 50).unstable_fraction > share("fig4a", 100, 50).unstable_fraction


@pytest.mark.parametrize("name", ["fig2", "fig3a", "fig3b", "fig4a", "fig4b", "damped"])
def test_bundled_configs_are_valid_and_high_resolution(name):
    sweep = load_config(CONFIGS / f"{name}.toml").sweep
    assert sweep.omega.num >= 400 and sweep.y_axis.num >= 200
