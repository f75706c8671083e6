"""The forced response of reduced two-shaft models (docs/theory.md §11 through the basis of §12).

Oracles:
* with every mode kept the reduced model is a periodic change of variables of the nodal model
  (docs/theory.md §12.3), so its response in physical quantities (twists, torque) must be the
  nodal model's, which tests/test_forced_reference.py checks against DOP853;
* ujstab/chain_forced.py reads a reduced model through its own layout code (a two-shaft model
  is the chain of one joint), written separately from forced.py's frame;
* on a fine mesh, a few modes per shaft converge to the nodal model's response;
* the multipliers must be the stability engine's bits, so that a chart's verdicts and
  ``ujstab point``'s cannot differ, also where the heavy-damping self-check doubles a mesh.
"""

import json

import numpy as np
import pytest
from cli_runs import run
from click.testing import CliRunner

import ujstab
from ujstab import chain_forced, floquet, forced, reduction
from ujstab.cli import main
from ujstab.model import Model

QUANTITIES = ("twist1", "twist2", "torque1")
SMALL = [Model((3, 4), gamma2=0.7, mu2=1.3, lam=0.2, zeta=0.02, nu1=1.0, theta2=0.5),
         Model((3, 4), gamma2=0.7, mu2=1.3, lam=0.2)]


def relative(a, b):
    return np.max(np.abs(a / b - 1.0))


@pytest.mark.parametrize("model", SMALL, ids=["damped", "undamped"])
def test_every_mode_kept_gives_the_nodal_response(model):
    omegas = np.linspace(0.3, 6.0, 24)
    nodal = forced.forced_responses(model, omegas, 0.5)
    whole = reduction.reduce(model, (2 * 3 - 1, 2 * 4))
    found = forced.forced_responses(whole, omegas, 0.5)
    assert np.array_equal(found.resonant, nodal.resonant)
    finite = ~nodal.resonant
    assert finite.sum() >= 20
    for key in QUANTITIES:
        # the two take different step counts (the joint factor of docs/theory.md §6.4 is the
        # reduced model's only), so they agree to the engine's accuracy: 2.0e-9 measured
        # damped; undamped, near a forced resonance the twists are ill-conditioned: 2.5e-8
        bound = 1e-8 if model.damped else 1e-7
        assert relative(getattr(found, key)[finite], getattr(nodal, key)[finite]) < bound, key
    assert np.allclose(np.abs(floquet.sorted_multipliers(found.monodromy)),
                       np.abs(floquet.sorted_multipliers(nodal.monodromy)), atol=1e-9)


@pytest.mark.parametrize("zeta", [0.01, 0.0])
def test_auto_bases_agree_with_chain_forced_and_with_the_nodal_model(zeta):
    fine = Model((6, 6), zeta=zeta)
    chart = reduction.reduced_model(fine, "auto", (0.5, 4.0))
    omegas = np.linspace(0.5, 4.0, 7)
    nodal = forced.forced_responses(fine, omegas, 0.4)
    groups = reduction.speed_groups(chart, omegas)
    assert len(groups) > 1
    compared = 0
    for part, where in groups:
        found = forced.forced_responses(part, omegas[where], 0.4)
        other = chain_forced.forced_responses(part, omegas[where], 0.4)
        assert np.array_equal(found.resonant, other.resonant)
        finite = ~found.resonant & ~nodal.resonant[where]
        compared += finite.sum()
        if not finite.any():
            continue
        for key in QUANTITIES:
            mine, theirs = getattr(found, key)[finite], getattr(other, key)[finite]
            assert relative(mine, theirs) < 1e-9, key
        if not zeta:  # undamped, the nodal model has forced resonances of every mode,
            continue  # the reduced model only of its own (docs/theory.md §12.5)
        # the reduction's own error (auto's bases of a 12-element mesh), against each
        # quantity's largest value (a small response near an antiresonance has a larger
        # relative error): measured 3.4e-6 to 1.3e-5, 3.4e-6 to 1.2e-4 and 1.9e-5 to 8.6e-4
        for key, bound in (("twist1", 1e-4), ("twist2", 1e-3), ("torque1", 5e-3)):
            mine, nodal_value = getattr(found, key)[finite], getattr(nodal, key)[where][finite]
            assert np.max(np.abs(mine - nodal_value)) < bound * np.max(nodal_value), key
    assert compared >= 5


@pytest.mark.parametrize("model, omegas, alpha", [
    (reduction.reduce(Model((6, 6), zeta=0.01), (4, 4)), np.linspace(0.05, 3.0, 40), 0.9),
    (reduction.reduce(Model((6, 6)), (4, 4)), np.linspace(0.05, 3.0, 40), 0.9),
    (reduction.reduce(Model((6, 6), zeta=0.01), (4, 4)), np.array([0.07, 0.9]), 0.3),
    # ζ = 1, α = 1.2: the self-check doubles the mesh of Ω = 6 (tests/test_heavy_damping.py)
    (Model((2, 2), zeta=1.0), np.array([6.0, 6.05, 8.0]), 1.2),
    (reduction.reduce(Model((2, 2), zeta=1.0), (2, 2)), np.array([6.0, 6.05, 8.0]), 1.2),
])
def test_multipliers_and_steps_are_the_stability_engines(model, omegas, alpha):
    found = forced.forced_responses(model, omegas, alpha)
    phi, steps = floquet.monodromies(model, omegas, alpha)
    assert np.array_equal(found.steps, steps)
    assert np.array_equal(found.monodromy, phi)


def test_the_self_check_doubles_where_the_test_above_needs_it():
    model = Model((2, 2), zeta=1.0)
    omega_max, damping_rate = floquet.model_rates(model)
    rule = floquet.step_count(np.array([6.0]), 1.2, omega_max, 1.0, damping_rate)
    assert forced.forced_responses(model, [6.0], 1.2).steps[0] == 2 * rule[0]


def test_a_reduced_chart_has_response_columns_and_point_agrees(tmp_path):
    config = tmp_path / "reduced.toml"
    config.write_text('name = "reduced"\n[model]\nelements = [6, 6]\nmodes = "auto"\n'
                      'zeta = 0.01\n[sweep]\nomega = [0.5, 4.0, 6]\nalpha = [0.2, 0.6, 2]\n')
    result = run("sweep", config, "--out", tmp_path, "--jobs", 1)
    assert result.exit_code == 0, result.output
    lines = (tmp_path / "reduced_grid.csv").read_text().splitlines()
    header = lines[0].split(",")
    for key in ("twist1", "twist2", "torque1", "response"):
        assert key in header
    rows = [dict(zip(header, line.split(","))) for line in lines[1:]]
    assert len(rows) == 12 and all(r["response"] == "finite" for r in rows)
    pick = rows[7]
    omega, alpha = float(pick["omega"]), float(pick["alpha"])
    point = CliRunner().invoke(main, ["point", str(config), "--omega", repr(omega), "--alpha",
                                      repr(alpha), "--json"])
    assert point.exit_code == 0, point.output
    out = json.loads(point.output)
    for key in ("twist1", "twist2", "torque1"):
        assert out[key] == pytest.approx(float(pick[key]), rel=1e-9), key
    api = ujstab.forced_response(ujstab.load_config(config), omega, alpha)
    assert api.twist1[0] == pytest.approx(out["twist1"], rel=1e-12)
