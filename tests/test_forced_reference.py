"""The forced response (docs/theory.md §11) where the charts compute it, against oracles
that share none of its integration: the batched branch (≥ 8 Ω per step mesh, as a torque
chart computes its rows) against scipy's DOP853 on the linear forced equations, and the
torque formula against fields whose strain is known exactly.

tests/test_forced.py checks single points, which run the per-point branch of the affine
Magnus generators (fewer than 8 Ω per mesh); a slip in the batched branch's polynomial
commutators would move every torque chart and pass it.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_forced import _linear_rhs

from ujstab import floquet, forced
from ujstab.model import Model

DAMPED = Model(elements=(1, 2), gamma2=0.8, mu2=1.25, lam=0.05, zeta=0.02, nu1=0.1, nu2=0.2,
               theta2=0.5)
# (model, α, Ω axis of a row, index of the compared point): the points share their mesh with
# at least 7 others. Undamped runs the half-period (reversible) branch, damped the full one.
BATCHED = [(Model(), 0.6, (2.6, 3.4, 16), 0), (DAMPED, 0.6, (2.6, 3.4, 16), 15)]


@pytest.mark.parametrize("model, alpha, axis, index", BATCHED, ids=["undamped", "damped"])
def test_batched_forced_response_against_dop853(model, alpha, axis, index, monkeypatch):
    # the polynomial branch from 8 points per mesh for the damped model too (by cost it takes
    # it from 20, floquet.polynomial_min_points)
    monkeypatch.setattr(floquet, "_POLYNOMIAL_MIN_POINTS_DAMPED", floquet._POLYNOMIAL_MIN_POINTS)
    omegas = np.linspace(*axis)
    found = forced.forced_responses(model, omegas, alpha)
    shared = np.sum(found.steps == found.steps[index])
    assert shared >= floquet._POLYNOMIAL_MIN_POINTS, "not the batched branch"
    assert found.response[index] == "finite"
    z0 = found.initial_state[index]
    sol = solve_ivp(_linear_rhs(model, omegas[index], alpha), (0.0, np.pi), z0,
                    method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    # Periodic to 1e-8 of its size (measured 4.5e-9 undamped, 6.7e-10 damped), and peaks
    # within 1e-6 of 20001 dense samples of the reference (measured ≤ 1e-8), as for single
    # points in test_forced.py.
    assert np.max(np.abs(sol.y[:, -1] - z0)) <= 1e-8 * np.max(np.abs(z0))
    tau = np.linspace(0.0, np.pi, 20001)
    signals = forced.response_signals(model, alpha, tau, sol.sol(tau)[: model.n_free].T)
    ours = [found.twist1[index], found.twist2[index], found.torque1[index]]
    np.testing.assert_allclose(ours, np.abs(signals).max(axis=0), rtol=1e-6)


@pytest.mark.parametrize("p", [1, 2, 3])
def test_torque_is_the_end_strain_of_shaft_1(p):
    # T1/k1 = ∂θ/∂s at the joint end of shaft 1 (s ∈ [0, 1], node j at s = j/2p). The
    # quadratic element is exact for fields up to s²: θ = s has strain 1 there, θ = s² has 2,
    # and a rigid turn none (θ_0 = 0 is held, so only fields vanishing at s = 0 are free).
    model = Model(elements=(p, 2))
    s = np.arange(1, 2 * p + 1) / (2 * p)  # nodes 1..2p of shaft 1: free indices 0..2p−1
    c = forced.torque_vector(model)
    assert c.shape == (model.n_free,) and np.all(c[2 * p :] == 0)
    assert c[: 2 * p] @ s == pytest.approx(1.0, abs=1e-14)
    assert c[: 2 * p] @ s**2 == pytest.approx(2.0, abs=1e-14)
    assert c[: 2 * p] @ (3 * s**2 - s) == pytest.approx(5.0, abs=1e-13)


@pytest.mark.parametrize("model", [Model(), DAMPED], ids=["undamped", "damped"])
def test_solving_the_meshes_together_or_one_by_one_gives_the_same_bits(model, monkeypatch):
    # The periodic starts and the peak brackets of all the meshes of a row are found together
    # (forced._HELD_ENTRIES bounds how many product trees wait for that); solving each tree
    # alone must give the same bits, whichever meshes share a batch.
    omegas = np.linspace(0.4, 6.0, 60)
    together = forced.forced_responses(model, omegas, 0.6)
    assert len(np.unique(together.steps)) >= 8, "too few meshes to batch"
    monkeypatch.setattr(forced, "_HELD_ENTRIES", 1)
    alone = forced.forced_responses(model, omegas, 0.6)
    for key in ("twist1", "twist2", "torque1", "condition", "initial_state", "monodromy"):
        np.testing.assert_array_equal(getattr(alone, key), getattr(together, key), err_msg=key)


@pytest.mark.parametrize("model", [Model(), DAMPED], ids=["undamped", "damped"])
def test_chunks_and_slabs_do_not_change_the_response(model, monkeypatch):
    # Memory bounds (chunks of points, meshes longer than a slab done slab by slab in two
    # passes) must not change the numbers beyond round-off: tiny chunks and slabs of 5 steps
    # against the default single pass over each mesh.
    monkeypatch.setattr(floquet, "_POLYNOMIAL_MIN_POINTS_DAMPED", floquet._POLYNOMIAL_MIN_POINTS)
    omegas = np.linspace(2.9, 3.1, 12)
    whole = forced.forced_responses(model, omegas, 0.6)
    shared = np.unique(whole.steps, return_counts=True)[1]
    assert shared.max() >= floquet._POLYNOMIAL_MIN_POINTS, "not the batched branch"
    monkeypatch.setattr(forced, "_BATCH_ENTRIES", 1)
    monkeypatch.setattr(floquet, "slab_steps", lambda states: 5)
    sliced = forced.forced_responses(model, omegas, 0.6)
    assert np.all(whole.steps // (1 if model.damped else 2) > 5), "no mesh was split"
    np.testing.assert_allclose(sliced.monodromy, whole.monodromy, rtol=0, atol=1e-12)
    for key in ("twist1", "twist2", "torque1", "initial_state"):
        expected = getattr(whole, key)
        np.testing.assert_allclose(getattr(sliced, key), expected, rtol=1e-9,
                                   atol=1e-12 * np.abs(expected).max())
