"""The seed paper's claims about Figs. 2–4, checked on moderate grids of the bundled configs.

(That the tongues start on the Table II lines is checked in test_sweep.py.) Each claim is
quoted from the seed's §IV; the measured values at the stated grids are in the comments.
"""

from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from ujstab.config import Axis, SweepSpec, load_config, with_grid
from ujstab.report import row_lines, zones
from ujstab.sweep import run_sweep

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


GRIDS = {"fig2": (96, 30), "damped": (96, 30), "fig3a": (120, 40), "fig3b": (120, 40),
         "fig4a": (100, 50), "fig4b": (100, 50)}


@cache
def share(name, nx, ny):
    return run_sweep(with_grid(load_config(CONFIGS / f"{name}.toml"), nx, ny), jobs=1)


def chart(name):
    return share(name, *GRIDS[name])


def test_fig3_longer_driven_shaft_lowers_the_tongues_and_stabilizes():
    short, long = chart("fig3a"), chart("fig3b")
    assert long.unstable_fraction < short.unstable_fraction
    # Tongue positions from the Floquet results on one shared Ω window at α = 0.2 rad: the
    # strongest zone labeled S11 (resp. S21) of each chart.
    peaks = {}
    for name in ("fig3a", "fig3b"):
        conf = replace(load_config(CONFIGS / f"{name}.toml"),
                       sweep=SweepSpec(Axis(0.3, 3.0, 1351), Axis(0.15, 0.2, 2), None))
        result = run_sweep(conf, jobs=1)
        found = [z for z in zones(result, row_lines(conf, result)) if z.alpha == 0.2]
        for label in ("S11", "S21"):
            tongue = [z for z in found if z.label == label]
            assert tongue, f"{name}: no {label} zone at α = 0.2"
            peaks[name, label] = max(tongue, key=lambda z: z.rho_peak).omega_peak
    for label in ("S11", "S21"):
        assert peaks["fig3b", label] < peaks["fig3a", label] - 0.1, peaks


def test_fig4_zones_widen_with_the_joint_angle():
    # "by increasing the joint angle, the shaded zones will become wider" (4a: α = 0.4 rad,
    # 4b: 0.8 rad). Measured shares 0.058 and 0.243.
    assert chart("fig4b").unstable_fraction > 2 * chart("fig4a").unstable_fraction


@pytest.mark.parametrize("name", ["fig2", "fig3a", "fig3b", "damped"])
def test_zones_appear_with_the_joint_angle_and_widen(name):
    # "by increasing the angle from zero (where no excitation exists), the unstable zones
    # extend and become wider": none at α = 0, and the unstable share grows from the lowest to
    # the highest third of the α range (measured: fig2 0.01 < 0.14 < 0.46, fig3a 0.02 < 0.16
    # < 0.44, fig3b 0.02 < 0.11 < 0.39, damped 0.00 < 0.07 < 0.41).
    grid = chart(name)
    assert grid.alpha[0] == 0.0 and not grid.unstable[0].any()
    ny = grid.shape[0]
    thirds = [grid.unstable[i * ny // 3 : (i + 1) * ny // 3].mean() for i in range(3)]
    assert thirds[0] < thirds[1] < thirds[2], thirds
    assert thirds[2] > 2 * thirds[1], thirds


def test_fig3_shorter_driven_shaft_resonates_over_a_wider_speed_range():
    # "by decreasing l2, unstable regions will be in a wider range of velocity and even at
    # higher velocities, there are several resonance conditions": the unstable share at Ω > 4
    # is larger for l2 = 0.7 l1 than for 1.5 l1 (measured 0.29 vs 0.17).
    short, long = chart("fig3a"), chart("fig3b")
    fast = short.omega > 4.0
    assert short.unstable[:, fast].mean() > 1.3 * long.unstable[:, fast].mean()


@pytest.mark.parametrize("name", ["fig4a", "fig4b"])
def test_fig4_tongues_shift_left_and_settle_as_the_length_ratio_grows(name):
    # "this parameter variation leads to changes in the natural frequencies (because the zones
    # are not parallel to the vertical axis), that shift the peaks of resonance zones toward
    # the left" and "the displacement of unstable areas is gradually decreased by increasing
    # the length ratio": the ω1 tongue's peak (S11) moves to lower Ω row by row, fast at
    # small l2/l1 and slowly at large (4a: Ω 1.25 at 0.24 → 0.59 at 1.71).
    conf = with_grid(load_config(CONFIGS / f"{name}.toml"), *GRIDS[name])
    grid = chart(name)
    peaks = {}
    for z in zones(grid, row_lines(conf, grid)):
        if z.label == "S11" and z.rho_peak > peaks.get(z.length_ratio, (0, 0))[1]:
            peaks[z.length_ratio] = (z.omega_peak, z.rho_peak)
    ratios = np.array(sorted(peaks))
    # (the tongue is narrow at α = 0.4: found in 24 of 50 rows of 4a at 100 Ω points)
    assert len(ratios) >= 0.4 * grid.shape[0], f"S11 found in {len(ratios)} rows only"
    omega = np.array([peaks[r][0] for r in ratios])
    spacing = grid.omega[1] - grid.omega[0]
    assert np.all(np.diff(omega) <= spacing + 1e-12), "S11 moves right somewhere"
    quarter = len(ratios) // 4
    early = (omega[0] - omega[quarter]) / (ratios[quarter] - ratios[0])
    late = (omega[-quarter - 1] - omega[-1]) / (ratios[-1] - ratios[-quarter - 1])
    assert early > 3 * late > 0, (early, late)


def test_damping_lifts_the_tongues_off_the_alpha_axis():
    # configs/damped.toml's claim (beyond the paper): with ζ = 0.01 a tongue needs a finite
    # joint angle before the parametric excitation beats the dissipation: far fewer unstable
    # points at small angles (measured share below α = 0.5 rad: 0.0072 damped vs 0.0200,
    # below 0.6 rad: 0.013 vs 0.031).
    undamped, damped = chart("fig2"), chart("damped")
    for below in (0.5, 0.6):
        small = undamped.alpha < below
        assert damped.unstable[small].mean() < 0.6 * undamped.unstable[small].mean()
    assert damped.unstable_fraction < undamped.unstable_fraction
