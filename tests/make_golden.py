"""Regenerate the golden grids in tests/data/ (run: `make golden`, then review `git diff`).

Each bundled figure config is swept on a small grid (GOLDEN_GRID) and its grid CSV written to
tests/data/<name>_grid.csv. test_golden.py recomputes the same grids and compares.
"""

import sys
from pathlib import Path

from ujstab.config import load_config, with_grid
from ujstab.report import write_grid_csv
from ujstab.sweep import run_sweep

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
FIGURES = ("fig2", "fig3a", "fig3b", "fig4a", "fig4b", "damped")
GOLDEN_GRID = (48, 16)


def golden_config(name):
    return with_grid(load_config(ROOT / "configs" / f"{name}.toml"), *GOLDEN_GRID)


def main():
    DATA.mkdir(exist_ok=True)
    for name in FIGURES:
        result = run_sweep(golden_config(name), jobs=2)
        write_grid_csv(result, DATA / f"{name}_grid.csv")
        print(f"wrote {DATA / f'{name}_grid.csv'}: {result.rho_max.size} points", file=sys.stderr)


if __name__ == "__main__":
    main()
