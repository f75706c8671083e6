"""The golden grids of tests/data checked against the independent reference.

test_golden.py compares the engine with goldens that the engine itself wrote (`make golden`),
so a wrong engine followed by `make golden` would pass it. Here 24 points of each golden file
are compared with ``tests/reference.py`` + DOP853 at rtol 1e-12, precomputed by
`make reference` into tests/data/reference_golden.csv (coordinates derived there from the
config TOML files, independently of ujstab.config). Every coordinate column (omega, alpha,
length_ratio) and rho_max, stable and zone are checked; columns are read by name, extra
columns are allowed. Tolerances: coordinates to 1e-6 relative (the goldens' printed
precision), max|ρ| to 1e-8 (the engine's documented accuracy), verdicts wherever the
reference is more than 1e-8 from the threshold 1 + 1e-6.
"""

import csv
import sys
from collections import defaultdict
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import make_golden  # noqa: E402
import make_reference  # noqa: E402

DATA = Path(__file__).parent / "data"
TOLERANCE = 1e-6  # the verdict threshold of every bundled config ([solver] tolerance)


def load_reference():
    out = defaultdict(list)
    with open(make_reference.GOLDEN_CSV) as fh:
        for r in csv.DictReader(fh):
            out[r["figure"]].append(r)
    return out


REFERENCE = load_reference()


def test_reference_samples_every_golden_file_at_20_points():
    assert tuple(make_reference.GOLDEN_GRID) == tuple(make_golden.GOLDEN_GRID)
    assert set(REFERENCE) == set(make_golden.FIGURES)
    for name, points in REFERENCE.items():
        assert len(points) >= 20, name
        assert sum(r["zone"] != "" for r in points) >= 4, f"{name}: too few unstable samples"


@pytest.mark.parametrize("name", make_golden.FIGURES)
def test_golden_file_agrees_with_the_reference(name):
    with open(DATA / f"{name}_grid.csv") as fh:
        golden = list(csv.DictReader(fh))
    nx, ny = make_golden.GOLDEN_GRID
    assert len(golden) == nx * ny
    for ref in REFERENCE[name]:
        row = golden[int(ref["index"])]
        where = f"{name} point {ref['index']}"
        for column in ("omega", "alpha", "length_ratio"):
            assert float(row[column]) == pytest.approx(float(ref[column]), rel=1e-6,
                                                       abs=1e-12), f"{where}: {column}"
        rho = float(ref["rho_max"])
        assert abs(float(row["rho_max"]) - rho) <= 1e-8, f"{where}: rho_max"
        if abs(rho - 1.0 - TOLERANCE) > 1e-8:
            assert row["stable"] == ("true" if rho <= 1.0 + TOLERANCE else "false"), where
            if ref["zone"] != "?":
                assert row["zone"] == ref["zone"], f"{where}: zone"
