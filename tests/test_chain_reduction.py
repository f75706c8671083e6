"""Reduced chains (ujstab/chain_reduction.py, docs/theory.md §13.6), the mesh check and
``converge`` for chains.

Oracles: the two-shaft reduction of ujstab/reduction.py (a two-shaft chain reduced shaft by
shaft is that reduction), the nodal chain (every mode kept), convergence as the modes grow,
and the mesh-error estimate of ujstab/mesh.py on a chain whose second joint is straight (the
two-shaft model with shafts 2 and 3 merged, docs/theory.md §13.3).
"""

import csv
import math

import numpy as np
import pytest
from click.testing import CliRunner

from ujstab import chain as ch
from ujstab import floquet, mesh, reduction
from ujstab.chain_reduction import ReducedChain, auto_chain_modes, reduce_chain
from ujstab.cli import main
from ujstab.config import load_config
from ujstab.errors import ConfigError
from ujstab.model import Model

GENERAL = Model((3, 2), gamma2=1.3, mu2=0.8, lam=0.1, zeta=0.01, nu1=0.2, nu2=0.1, theta2=1.2)
THREE = ch.Chain((2, 3, 2), (1.2, 0.7), (0.9, 1.4), (0.05, 0.1), 0.01, (0.1, 0.0, 0.2),
                 (1.0, 1.3), (0.3, 0.4), (0.0, 1.2))
POINTS = ((0.9, 0.35), (2.5, 0.35), (1.7, 0.6))


def sorted_distance(a, b):
    return float(np.max(np.abs(np.sort_complex(a) - np.sort_complex(b))))


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.mark.parametrize("modes", [(1, 1), (2, 0), (0, 3), (99, 99)])
def test_two_shaft_chain_reduces_like_the_two_shaft_model(modes):
    mine = reduce_chain(ch.Chain.from_model(GENERAL), modes)
    theirs = reduction.reduce(GENERAL, modes)
    assert mine.modes == theirs.modes and mine.n_free == theirs.n_free
    for omega, alpha in ((0.8, 0.3), (2.4, 0.9)):
        a = floquet.analyze_point(mine, omega, alpha).multipliers
        b = floquet.analyze_point(theirs, omega, alpha).multipliers
        assert sorted_distance(a, b) <= 1e-12  # measured 4e-15


def test_every_mode_kept_gives_the_nodal_chain():
    reduced = reduce_chain(THREE, (99, 99, 99))
    assert reduced.modes == (3, 5, 4) and reduced.n_free == THREE.n_free
    for omega, alpha in POINTS:
        full = floquet.analyze_point(THREE, omega, alpha).multipliers
        mine = floquet.analyze_point(reduced, omega, alpha).multipliers
        assert sorted_distance(full, mine) <= 1e-9  # measured 8e-12 (basis conditioning)


def test_reduced_chain_converges_as_the_modes_grow():
    full = np.array([floquet.analyze_point(THREE, w, a).rho_max for w, a in POINTS])
    errors = []
    for m in (0, 1, 2):
        reduced = reduce_chain(THREE, (m, m, m))
        errors.append(np.max(np.abs([floquet.analyze_point(reduced, w, a).rho_max
                                     for w, a in POINTS] - full)))
    assert errors[2] < errors[1] < errors[0], errors  # measured 1.9e-2, 2.5e-4, 2.0e-6
    assert errors[-1] <= 1e-5, errors


def test_reduced_chain_keeps_the_joint_constraints_exact():
    # y = P(τ) ξ: the first node of shaft j + 1 is η_j times the end node of shaft j, which is
    # the reduced coordinate ξ_b,j itself.
    reduced = reduce_chain(THREE, (1, 2, 1))
    full = THREE.full_matrices()
    eta = np.array([0.83, 1.21])
    p = reduced.configuration(eta)
    for j, b in enumerate(reduced.boundary):
        end = full.offsets[j] + 2 * THREE.elements[j]
        assert np.allclose(p[end], np.eye(reduced.n_free)[b], atol=1e-14)
        assert np.allclose(p[full.starts[j]], eta[j] * p[end], atol=1e-14)
    assert np.allclose(p[full.offsets[0]], 0.0)  # shaft 1's start is driven


def test_auto_modes_follow_the_speed_range_and_axis_survives_reduction():
    low, high = auto_chain_modes(THREE, 0.5), auto_chain_modes(THREE, 4.0)
    assert all(a <= b for a, b in zip(low, high)) and sum(high) > sum(low)
    reduced = reduce_chain(THREE, (1, 1, 1)).with_axis(2)
    assert isinstance(reduced, ReducedChain) and reduced.axis == 2
    with pytest.raises(ConfigError, match="3 whole numbers"):
        reduce_chain(THREE, (1, 1))


CHAIN_TEXT = """name = "chain"
[model]
zeta = 0.01
{modes}
[[model.shaft]]
elements = {n}
[[model.shaft]]
elements = {n}
length_ratio = 0.8
[[model.shaft]]
elements = {n}
length_ratio = 1.1
[[model.joint]]
alpha = 0.4
lambda = 0.05
[[model.joint]]
alpha = 0.4
phase_deg = 90
lambda = 0.05
[sweep]
omega = [{lo}, {hi}, 8]
alpha = [0.1, 0.6, 3]
"""


def write(tmp_path, modes="", n=2, lo=0.5, hi=3.0):
    path = tmp_path / "chain.toml"
    path.write_text(CHAIN_TEXT.format(modes=modes, n=n, lo=lo, hi=hi))
    return path


def test_modes_key_of_a_chain_config(tmp_path):
    reduced = load_config(write(tmp_path, "modes = [1, 2, 1]")).model.model()
    assert isinstance(reduced, ReducedChain) and reduced.modes == (1, 2, 1)
    auto = load_config(write(tmp_path, 'modes = "auto"')).model.model()
    assert auto.modes == auto_chain_modes(auto.full, 3.0)
    again = load_config(write(tmp_path, "modes = [1, 2, 1]"))
    from ujstab.config import parse_config

    assert parse_config(again.to_toml()).model.modes == (1, 2, 1)
    result = run("point", write(tmp_path, "modes = [1, 2]"), "--omega", 1.0)
    assert result.exit_code == 2
    assert "model.modes" in result.output and "[m1, …, m3]" in result.output
    assert "Traceback" not in result.output
    refused = run("point", write(tmp_path, "modes = [1, 1, 1]"), "--omega", 1.0,
                  "--about", "orbit")
    assert refused.exit_code == 2 and "nodal mesh only" in refused.output


def test_point_on_a_reduced_chain_is_close_to_the_nodal_one(tmp_path):
    import json

    def rho(modes):
        out = run("point", write(tmp_path, modes, n=3), "--omega", 2.2, "--json")
        assert out.exit_code == 0, out.output
        return json.loads(out.stdout)["rho_max"]

    assert abs(rho("modes = [3, 3, 3]") - rho("")) <= 1e-4  # measured 1e-6


def test_mesh_check_of_a_chain_estimates_the_merged_model_error():
    # α_2 = 0 with shafts 2 and 3 of equal element length is the two-shaft model (1, 2)
    # with those shafts merged: same frequencies, so the same mesh-error estimate.
    chain = ch.Chain((1, 1, 1), (1.0, 1.0), (1.0, 1.0), (0.0, 0.0), alpha=(0.0, 0.0),
                     phase=(0.0, 0.0))
    merged = Model((1, 2), gamma2=2.0, mu2=0.5)
    a, b = mesh.frequency_errors(chain), mesh.frequency_errors(merged)
    assert np.allclose(a, b, rtol=1e-6, atol=1e-12)
    found = mesh.check([chain], 1.0, 6.0)
    assert found is not None and found.current == (1, 1, 1)
    assert "elements = [1, 1, 1]" in found.message()
    assert len(found.elements) == 3 and found.elements[0] >= 2


def test_chain_sweep_warns_about_an_unresolved_mesh(tmp_path):
    coarse = run("sweep", write(tmp_path, n=1, lo=1.0, hi=4.0), "--grid", "3x2", "--jobs", 1,
                 "--out", tmp_path)
    assert coarse.exit_code == 0, coarse.output
    assert "warning:" in coarse.stderr and "elements = [1, 1, 1]" in coarse.stderr
    from ujstab.cli import _chart_models

    fine = load_config(write(tmp_path, n=2, lo=0.3, hi=0.6))
    assert mesh.check(_chart_models(fine), 0.3, 0.6) is None


def test_converge_takes_a_chain(tmp_path):
    path = write(tmp_path, lo=0.5, hi=2.0)
    result = run("converge", path, "--elements", "1,2", "--grid", "3x2", "--jobs", 1,
                 "--out", tmp_path)
    assert result.exit_code == 0, result.output
    with open(tmp_path / "chain_convergence.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["elements"] for r in rows] == ["1", "2"] and rows[-1]["disagreement"] == "0.000000"
    assert (tmp_path / "chain_convergence.png").stat().st_size > 0
    assert math.isfinite(float(rows[0]["rho_change"]))
    # modes = "auto" is chosen again on each mesh, one count per shaft
    from ujstab.config import with_grid
    from ujstab.convergence import run_convergence, table, with_elements

    reduced = with_grid(load_config(write(tmp_path, 'modes = "auto"', lo=0.5, hi=4.0)), 3, 2)
    modes = [row["modes"] for row in table(run_convergence(reduced, [1, 3], jobs=1))]
    nodal = [with_elements(reduced, n).model.model().full for n in (1, 3)]
    assert modes == [" ".join(map(str, auto_chain_modes(c, 4.0))) for c in nodal], modes
    assert modes[0] == "1 1 2" and modes[0] != modes[1]  # capped on the coarse mesh
