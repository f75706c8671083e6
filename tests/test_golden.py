"""Regression: small versions of each figure's grid against golden CSVs in tests/data/.

The goldens are written by `make golden` (tests/make_golden.py); a change to them is reviewed
in the diff. max|ρ| must agree to 1e-8 (the solver's documented accuracy is 1e-8, and the same
code on another machine differs only by round-off); verdicts must agree except at points
within 1e-8 of the threshold.
"""

import csv
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from make_golden import DATA, FIGURES, golden_config  # noqa: E402

from ujstab.sweep import run_sweep  # noqa: E402


@pytest.mark.parametrize("name", FIGURES)
def test_grid_matches_golden(name):
    with open(DATA / f"{name}_grid.csv") as fh:
        golden = list(csv.DictReader(fh))
    result = run_sweep(golden_config(name), jobs=1)
    rho = result.rho_max.ravel()
    assert len(golden) == rho.size
    expected = np.array([float(r["rho_max"]) for r in golden])
    np.testing.assert_allclose(rho, expected, rtol=0, atol=1e-8)
    omega = np.array([float(r["omega"]) for r in golden])
    np.testing.assert_allclose(np.tile(result.omega, result.shape[0]), omega, rtol=1e-6)
    tol = result.tolerance
    clear = np.abs(expected - 1 - tol) > 1e-8
    flags = np.array([r["stable"] == "true" for r in golden])
    np.testing.assert_array_equal(result.stable.ravel()[clear], flags[clear])
    zones = np.array([r["zone"] for r in golden])
    np.testing.assert_array_equal(result.zone.ravel()[clear], zones[clear])
