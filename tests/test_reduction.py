"""Reduced models (ujstab/reduction.py, docs/theory.md §12): a Galerkin projection of the
nodal model that is exact with every mode kept and converges to it as the modes grow."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from ujstab import floquet, reduction
from ujstab.cli import main
from ujstab.config import parse_config
from ujstab.model import Model, coefficients
from ujstab.resonance import natural_frequencies
from ujstab.sweep import compute_row

GENERAL = Model((3, 2), gamma2=1.3, mu2=0.8, lam=0.1, zeta=0.01, nu1=0.2, nu2=0.1, theta2=1.2)


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def rho(model, omega, alpha):
    return floquet.analyze_point(model, omega, alpha).rho_max


def test_every_mode_kept_gives_the_full_multipliers():
    reduced = reduction.reduce(GENERAL, (99, 99))
    assert reduced.modes == (5, 4) and reduced.n_free == GENERAL.n_free
    for omega, alpha in ((0.8, 0.3), (2.4, 0.9), (5.0, 0.6)):
        full = floquet.analyze_point(GENERAL, omega, alpha).multipliers
        mine = floquet.analyze_point(reduced, omega, alpha).multipliers
        assert np.max(np.abs(np.sort_complex(full) - np.sort_complex(mine))) < 1e-9


def test_reduced_matrices_are_the_projection_of_the_full_ones():
    """x = W(τ) ξ with W = S P(τ): M_r = Wᵀ M W and the elastic stiffness likewise."""
    reduced = reduction.reduce(GENERAL, (2, 1))
    tau = np.array([0.0, 0.4, 1.3])
    alpha = 0.7
    full, mine = coefficients(GENERAL, tau, alpha), coefficients(reduced, tau, alpha)
    from ujstab.model import speed_ratio

    for k, eta in enumerate(speed_ratio(tau, alpha)[0]):
        w = reduced.free_shapes(eta)
        assert np.allclose(w.T @ full.mass[k] @ w, mine.mass[k], atol=1e-13)
        assert np.allclose(w.T @ full.stiffness2[k] @ w, mine.stiffness2[k], atol=1e-12)
    assert np.allclose(reduced.free_shapes()[2 * 3 - 1], np.eye(reduced.n_free)[0])  # θ_2p


def test_projection_converges_as_the_modes_grow():
    model = Model((6, 6), zeta=0.01)
    points = [(2.9, 0.8), (5.6, 0.8), (1.6, 0.5)]
    full = np.array([rho(model, w, a) for w, a in points])
    errors = []
    for m in (2, 4, 6, 11):  # (from m = 1 to 2 the error at these points happens to grow)
        reduced = reduction.reduce(model, (m, m))
        errors.append(np.max(np.abs([rho(reduced, w, a) for w, a in points] - full)))
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 1e-9  # (11, 11) keeps every mode of shaft 1 and 11 of shaft 2's 12


def _chart_row(model, omegas, alpha):
    """max|ρ| of a chart row of ``model`` over Ω ∈ [0.05, 6] with modes = "auto", as a sweep
    computes it (each speed its own basis), and the bases used."""
    config = parse_config({"name": "r", "model": {"elements": list(model.elements),
                                                 "zeta": model.zeta, "modes": "auto"},
                           "sweep": {"omega": [0.05, 6.0, 80], "alpha": [0.0, 1.2, 3]}})
    rho, _, _ = compute_row(config.model, config.solver, np.asarray(omegas), alpha, None)
    chart = config.model.model()
    return np.abs(rho[:, 0]), [reduction.auto_modes(model, w) for w in omegas], chart


@pytest.mark.parametrize("zeta", [0.005, 0.01])
def test_auto_meets_the_accuracy_of_the_issue_on_a_fine_mesh(zeta):
    """max|ρ| within 5e-4 of the full p = q = 10 model (ζ ≥ 0.005, α ≤ 0.8) at the points
    where the reduction erred most: Ω = 1.56 (a floor of 3 + 3 modes missed by 1.7e-3 on the
    difference-type bundle at π/2), 3.12 (where a cut-off of 2 × 2 Ω missed by 2.5e-3), 5.8
    (where one basis up to 1.5 × 2 Ω_max for the whole chart missed by 6.9e-4) and 6.0, at
    α = 0.8."""
    model = Model((10, 10), zeta=zeta)
    omegas = [1.56, 3.12, 5.8, 6.0]
    chart_rho, bases, chart = _chart_row(model, omegas, 0.8)
    # each speed its own basis, up to 3 × 2 Ω (at least 4): shaft 1 clamped ≈ kπ, shaft 2
    # ≈ (2k − 1)π/2
    assert bases == [(4, 4), (5, 6), (10, 10), (10, 11)]
    assert chart.per_speed and chart.modes == (10, 11)  # Ω_max's basis gives the frequencies
    full = [rho(model, w, 0.8) for w in omegas]
    assert np.max(np.abs(chart_rho - full)) < 3e-4, np.abs(chart_rho - full)
    # a chart's point has the basis of `ujstab point` there
    point = reduction.reduced_model(model, "auto", (3.12, 3.12))
    assert point.modes == (5, 6) and not point.per_speed
    assert abs(rho(point, 3.12, 0.8) - chart_rho[1]) < 1e-12
    # a point's own low Ω (C12+1 at α = 0.6) gets the floor of 4 modes per shaft
    point = reduction.reduced_model(model, "auto", (1.6, 1.6))
    assert point.modes == (4, 4)
    assert abs(rho(point, 1.6, 0.6) - rho(model, 1.6, 0.6)) < 5e-4


def test_frequencies_of_a_reduced_model_are_the_full_ones_below_the_cutoff():
    model = Model((8, 8))
    reduced = reduction.reduced_model(model, "auto", (0.05, 3.0))
    assert reduced.modes == (5, 6)  # up to 3 × 2 Ω_max = 18: kπ and (2k − 1)π/2
    w, w_full = natural_frequencies(reduced), natural_frequencies(model)
    below = w_full <= 6.0  # 2 Ω_max
    assert np.max(np.abs(w[: below.sum()] / w_full[below] - 1)) < 2e-4
    assert reduced.n_free < model.n_free / 2


def test_config_modes_key(tmp_path):
    config = tmp_path / "r.toml"
    config.write_text('name = "r"\n[model]\nelements = [4, 4]\nzeta = 0.01\nmodes = "auto"\n'
                      "[sweep]\nomega = [1.5, 1.7, 3]\nalpha = [0.2, 0.4, 2]\n")
    result = run("sweep", config, "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    resolved = (tmp_path / "out" / "r.toml").read_text()
    assert 'modes = "auto"' in resolved
    out = json.loads(run("point", config, "--omega", 1.6, "--alpha", 0.3, "--json").stdout)
    m1, m2 = reduction.auto_modes(Model((4, 4)), 1.6)  # chosen for the point's Ω
    assert (m1, m2) == (4, 4)  # 2 · 3 · 1.6 keeps 3 + 3 modes, the floor makes it 4 + 4
    assert len(out["multipliers"]) == 2 * (1 + m1 + 1 + m2 + 1)  # θ_2p, modes, corrections
    for bad in ("[1]", "[-1, 2]", '"all"', "[1.5, 2]"):
        config.write_text(f"[model]\nmodes = {bad}\n")
        result = run("frequencies", config)
        assert result.exit_code == 2 and "key 'model.modes'" in result.output
        assert len(result.output.strip().splitlines()) == 1


def test_auto_without_a_range_and_exact_analyses_refuse(tmp_path):
    config = tmp_path / "r.toml"
    config.write_text('name = "r"\n[model]\nelements = [2, 2]\nmodes = "auto"\n')
    result = run("frequencies", config)
    assert result.exit_code == 2 and "model.modes" in result.output and "Ω range" in result.output
    for args in (("point", config, "--omega", 1.0, "--alpha", 0.3, "--about", "orbit"),
                 ("verify", config, "--omega", 1.0, "--alpha", 0.3),
                 ("simulate", config, "--omega", 1.0, "--alpha", 0.3, "--out", tmp_path)):
        result = run(*args)
        assert result.exit_code == 2, args
        assert "reduced model" in result.output and "docs/theory.md §9" in result.output
        assert len(result.output.strip().splitlines()) == 1


def test_physical_config_with_modes(tmp_path):
    from pathlib import Path

    text = (Path(__file__).parents[1] / "configs" / "truck_driveshaft.toml").read_text()
    text = text.replace("b2 = 4e-6\n", "b2 = 4e-6\nmodes = [2, 2]\n").replace(
        "elements = 1", "elements = 4")
    config = tmp_path / "truck.toml"
    config.write_text(text)
    out = json.loads(run("point", config, "--rpm", 15000, "--alpha-deg", 20, "--json").stdout)
    assert len(out["multipliers"]) == 2 * (1 + 2 + 1 + 2 + 1)
    assert out["model"]["modes"] == [2, 2]


# Reduced models without damping at large α, where the step rule of docs/theory.md §6.4 used
# to miss the 1e-8 claim (its phase term had no joint factor): the auto basis of p = q = 10
# at the worst points of the scan of §14.2 (errors of the former rule 7.1e-8, 1.2e-7,
# 5.6e-8). The reference is the same engine at resolution 4, (1/4)⁶ of the error; against
# DOP853 at rtol 1e-12 (floquet.dop853_monodromy) it agreed to ≤ 3e-11 at these points.
# Errors of the current rule measured with `.venv/bin/python tests/test_reduction.py`.
STEEP_REDUCED = {(0.38626, 1.1): 3.0e-09, (0.41022, 1.3): 1.9e-09, (0.3153, 1.4): 8.7e-10}


def _steep_reduced_error(omega, alpha):
    part = reduction.reduced_model(Model((10, 10)), "auto", (omega, omega))
    assert not part.damped and part.modes == (4, 4)
    found = floquet.analyze_point(part, omega, alpha)
    fine = floquet.analyze_point(part, omega, alpha, resolution=4)
    assert fine.steps >= 3.9 * found.steps  # 4× up to the ladder's rounding
    return abs(found.rho_max - fine.rho_max)


@pytest.mark.parametrize("omega, alpha", list(STEEP_REDUCED))
def test_undamped_reduced_model_at_large_joint_angle_within_the_claim(omega, alpha):
    error = _steep_reduced_error(omega, alpha)
    assert error < 1e-8, f"{error:.2e}"
    assert error <= 1.5 * STEEP_REDUCED[omega, alpha] + 1e-11, f"{error:.2e}"


if __name__ == "__main__":  # print the STEEP_REDUCED table above
    print("STEEP_REDUCED = {" + ", ".join(
        f"({w}, {a}): {_steep_reduced_error(w, a):.1e}" for w, a in STEEP_REDUCED) + "}")


# The smaller floors of modes = "auto" below the lowest difference-type line (damped models
# only; reduction.AUTO_LOW_FLOORS, docs/theory.md §12.3). The oracle is the same model with
# 7 + 7 modes, whose multipliers are within 1e-8 of the full one's at these speeds.
LOW_FLOOR_POINTS = [(0.2, 0.8, (1, 1)), (0.33, 1.2, (1, 1)), (0.5, 0.8, (2, 2)),
                    (0.6, 1.2, (2, 2))]


@pytest.mark.parametrize("omega, alpha, kept", LOW_FLOOR_POINTS)
def test_damped_auto_basis_below_the_difference_lines_is_small_and_accurate(omega, alpha,
                                                                               kept):
    model = Model((10, 10), zeta=0.005)
    assert reduction.difference_speed(model) == pytest.approx(np.pi / 4, rel=1e-5)
    part = reduction.reduced_model(model, "auto", (omega, omega))
    assert part.modes == kept
    reference = rho(reduction.reduce(model, (7, 7)), omega, alpha)
    # measured: 4.1e-8 at most for 1 + 1 below 0.45 Ω_d at α ≤ 0.8 (4.3e-6 at α = 1.2), 1.4e-8
    # for 2 + 2 below 0.8 Ω_d at α ≤ 0.8 (2.5e-5 at α = 1.2)
    bound = 1e-6 if alpha <= 0.8 else 1e-4
    assert abs(rho(part, omega, alpha) - reference) < bound
    # the small basis is what makes these speeds cheap: its fastest rate is far lower
    assert floquet.model_rates(part)[0] < 0.6 * floquet.model_rates(
        reduction.reduce(model, (4, 4)))[0]


def test_auto_floor_is_four_from_the_difference_lines_on_and_for_undamped_models():
    damped, undamped = Model((10, 10), zeta=0.01), Model((10, 10))
    edge = reduction.difference_speed(damped)
    assert reduction.auto_modes(damped, 0.44 * edge) == (1, 1)
    assert reduction.auto_modes(damped, 0.46 * edge) == (2, 2)
    assert reduction.auto_modes(damped, 0.79 * edge) == (2, 2)
    assert reduction.auto_modes(damped, 0.81 * edge) == (4, 4)
    for omega in (0.05, 0.3, 0.6, 1.0):
        assert reduction.auto_modes(undamped, omega) == (4, 4)
