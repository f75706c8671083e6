"""ujstab as a library: a stability chart in your own figure, one operating point, frequencies.

Run from the repository root (writes quickstart.png beside you):

    python examples/quickstart.py

The chart is the seed's Fig. 2 (configs/fig2.toml) on a coarser grid than the config's
400 × 200, so that it takes a few seconds. tests/test_examples.py runs this file.
"""

from pathlib import Path

import matplotlib.pyplot as plt

import ujstab

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "fig2.toml"


def main(out="quickstart.png", grid=(160, 80), jobs=2):
    """Make the figure, print a point and the frequencies; returns what it computed."""
    config = ujstab.load_config(CONFIG)

    # The frequencies of the model at α = 0 (units of √(k1/J1)) and the Eq. 26 lines.
    frequencies = ujstab.natural_frequencies(config)
    lines = ujstab.resonance_lines(config, types=["harmonic", "sum"], orders=[1])
    print("natural frequencies ω_i:", " ".join(f"{w:.4f}" for w in frequencies))
    print("resonance speeds:", ", ".join(f"{line.label} Ω = {line.omega:.4f}" for line in lines))

    # One operating point: multipliers and verdict (Ω dimensionless, α in radians).
    point = ujstab.analyze_point(config, omega=2.4, alpha=0.6)
    verdict = "stable" if point.stable else f"unstable ({point.zone})"
    print(f"Ω = 2.4, α = 0.6 rad: max|ρ| = {point.rho_max:.6f}, {verdict}")

    # The chart over the config's ranges, on a grid of grid[0] speeds × grid[1] angles.
    sweep = config.sweep
    result = ujstab.sweep(config, omega=(sweep.omega.start, sweep.omega.stop, grid[0]),
                          alpha=(sweep.alpha.start, sweep.alpha.stop, grid[1]), jobs=jobs)

    # Your figure: the chart on top; below, max|ρ| along the row of the point, from the arrays.
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(11, 9), layout="constrained",
                                      height_ratios=[3, 1])
    result.plot(ax=top, title="The seed's Fig. 2 on a coarse grid; ★ the point above")
    top.plot(point.omega, point.alpha, "r*", markersize=12)
    row = abs(result.alpha - point.alpha).argmin()
    bottom.plot(result.omega, result.rho_max[row])
    bottom.set(xlabel="Ω", ylabel="max|ρ|", xlim=top.get_xlim(),
               title=f"max|ρ| along the row α = {result.alpha[row]:.3f} rad")
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"{result} → {out}")
    return frequencies, point, result


if __name__ == "__main__":
    main()
