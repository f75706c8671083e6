"""Sweeps: tongues on the Eq. 26 lines, atomic outputs, invariance to chunking."""

import numpy as np
import pytest

from ujstab.report import AtomicOutputs, row_lines, zones
from ujstab.sweep import compute_row, run_sweep


def test_tongues_start_on_the_eq26_lines(make_config):
    """Near α → 0 every unstable interval sits on a line, and the first S and C+ lines have one.

    Theory (docs/theory.md §7): subharmonic tongues start at Ω = ω_i, sum-type ones at
    (ω_i + ω_j)/2; the check is within the Ω grid spacing.
    """
    conf = make_config(name="strip", sweep={"omega": [0.70, 2.65, 3901],
                                            "alpha": [0.06, 0.10, 3]})
    result = run_sweep(conf, jobs=1)
    spacing = result.omega[1] - result.omega[0]
    lines = row_lines(conf, result)
    found = zones(result, lines)
    assert found, "no unstable zone near α → 0"
    for z in found:
        gap = min(max(z.omega_start - l.omega, l.omega - z.omega_end, 0.0) for l in lines[0])
        assert gap <= spacing, f"zone {z} is off every Eq. 26 line"
    for label in ("S11", "C12+1", "S21", "C13+1"):
        line = next(l for l in lines[0] if l.label == label)
        hits = [z for z in found if z.line == label
                and z.omega_start - spacing <= line.omega <= z.omega_end + spacing]
        assert len(hits) == 3, f"{label}: expected a zone in each of the 3 rows, got {hits}"
        assert {z.zone for z in hits} == {"subharmonic" if label[0] == "S" else "combination"}


def test_row_is_independent_of_its_neighbours(make_config):
    """A row computed alone equals the same row inside a sweep (results independent of jobs)."""
    conf = make_config(name="r", model={"zeta": 0.01},
                       sweep={"omega": [0.3, 5.0, 40], "alpha": [0.2, 0.8, 3]})
    result = run_sweep(conf, jobs=2)
    rho, zone, _ = compute_row(conf.model, conf.solver, conf.sweep.omega.values(), 0.5, None)
    np.testing.assert_array_equal(result.multipliers[1], rho)
    np.testing.assert_array_equal(result.zone[1], zone)


def test_length_ratio_sweep_lines_move_with_the_row(make_config):
    conf = make_config(name="l", sweep={"omega": [0.5, 3.0, 10], "alpha": 0.4,
                                        "length_ratio": [0.5, 2.0, 4]})
    result = run_sweep(conf, jobs=1)
    assert result.y_name == "length_ratio"
    np.testing.assert_allclose(result.length_ratio, [0.5, 1.0, 1.5, 2.0])
    lines = row_lines(conf, result)
    s11 = [next(l.omega for l in row if l.label == "S11") for row in lines]
    assert np.all(np.diff(s11) < 0), "a longer driven shaft lowers the first frequency"


def test_interrupted_outputs_leave_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with AtomicOutputs(tmp_path) as out:
            out.path("a.csv").write_text("partial")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
