"""The DOP853 tableau kept in the package (ujstab/dop853_tableau.py) is an order-8 method.

Checks from theory, none of which uses scipy's copy of the coefficients: the closed forms of
the nodes, the row-sum condition, the quadrature conditions, all 200 order conditions of the
rooted trees up to order 8 (and that order 9 is not reached), and the observed convergence
order of fixed-step integrations: a scalar test equation with a small stepper written here, and
the package's own integrator of the exact equations on a problem with a closed-form answer.
A last test compares with scipy's private copy as a cross-check of the typing.
"""

import math

import numpy as np
import pytest
import scipy.linalg

from ujstab import dop853_tableau as tab
from ujstab import exact
from ujstab import model as mdl

A, B, C = tab.A, tab.B, tab.C


def test_shape_and_explicitness():
    assert A.shape == (12, 12) and B.shape == (12,) and C.shape == (12,)
    assert np.all(np.triu(A) == 0.0)  # explicit: a_ij = 0 for j ≥ i
    assert C[0] == 0.0 and C[-1] == 1.0
    assert np.all(B[1:5] == 0.0)


def test_nodes_have_their_closed_forms():
    root6 = math.sqrt(6.0)
    c4, c5 = (6 - root6) / 30, (6 + root6) / 30
    closed = [0, 2 * c4 / 3 * 2 / 3, 2 * c4 / 3, c4, c5, 1 / 3, 1 / 4, 4 / 13, 127 / 195, 3 / 5,
              6 / 7, 1]
    np.testing.assert_allclose(C, closed, rtol=0, atol=2e-16)
    # Rational couplings noted in the module: 1/27, 19/512, −9/512.
    assert A[5, 0] == pytest.approx(1 / 27, abs=1e-17)
    assert A[6, 0] == 19 / 512 and A[6, 5] == -9 / 512


def test_row_sums_are_the_nodes():
    # c_i = Σ_j a_ij: every stage is consistent with its time.
    np.testing.assert_allclose(A.sum(axis=1), C, rtol=0, atol=1e-14)


@pytest.mark.parametrize("k", range(1, 9))
def test_quadrature_conditions(k):
    # Σ b_i c_i^(k−1) = 1/k for k = 1 … 8 (the bushy trees).
    assert B @ C ** (k - 1) == pytest.approx(1.0 / k, abs=1e-14)


def rooted_trees(max_order):
    """All rooted trees up to ``max_order`` nodes: a list of (order, child indices).

    A tree is a root with a multiset of subtrees; listing the children by nonincreasing index
    into the list itself gives each multiset exactly once.
    """
    catalog = []

    def forests(size, highest):
        if size == 0:
            yield ()
            return
        for i in range(highest, -1, -1):
            if catalog[i][0] <= size:
                for rest in forests(size - catalog[i][0], i):
                    yield (i,) + rest

    for order in range(1, max_order + 1):
        catalog.extend([(order, f) for f in forests(order - 1, len(catalog) - 1)])
    return catalog


def order_condition_residuals(max_order):
    """(order, b·Φ(t) − 1/γ(t)) for every rooted tree t (Butcher's order conditions)."""
    weights, densities, out = [], [], []
    for order, children in rooted_trees(max_order):
        phi = np.ones(len(B))  # elementary weight vector: Π over children of A·Φ(child)
        gamma = float(order)  # density γ(t) = |t| Π γ(child)
        for child in children:
            phi = phi * (A @ weights[child])
            gamma *= densities[child]
        weights.append(phi)
        densities.append(gamma)
        out.append((order, B @ phi - 1.0 / gamma))
    return out


def test_tree_count_is_right():
    # Numbers of rooted trees with 1 … 9 nodes (OEIS A000081): 1, 1, 2, 4, 9, 20, 48, 115, 286.
    orders = [order for order, _ in rooted_trees(9)]
    assert [orders.count(n) for n in range(1, 10)] == [1, 1, 2, 4, 9, 20, 48, 115, 286]


def test_all_order_conditions_up_to_order_eight():
    residuals = order_condition_residuals(8)
    assert len(residuals) == 200
    worst = max(abs(r) for _, r in residuals)
    assert worst <= 1e-14, worst  # round-off of the constants in double precision (≈ 1e-15)


def test_order_nine_is_not_reached():
    # The method has order exactly 8: some order-9 condition fails clearly.
    ninth = [abs(r) for order, r in order_condition_residuals(9) if order == 9]
    assert max(ninth) > 1e-5


def rk_fixed(f, y0, t_end, steps):
    """Fixed-step explicit Runge–Kutta with the package's tableau (written independently)."""
    h = t_end / steps
    y, t = np.array(y0, dtype=float), 0.0
    for _ in range(steps):
        k = []
        for i in range(12):
            k.append(f(t + C[i] * h, y + h * sum(A[i, j] * k[j] for j in range(i))))
        y = y + h * sum(B[i] * k[i] for i in range(12))
        t += h
    return y


def observed_orders(errors):
    return np.log2(np.asarray(errors[:-1]) / np.asarray(errors[1:]))


def test_eighth_order_decay_on_growth_and_oscillation():
    # y' = y on [0, 2] (exact e²) and the harmonic oscillator over one period (exact: back to
    # the start); the step halves each time, so the error should fall by 2⁸ = 256. The step
    # counts stop before round-off (≈ 1e-15) takes over.
    growth = [abs(rk_fixed(lambda t, y: y, [1.0], 2.0, n)[0] - math.e**2) for n in (2, 4, 8, 16)]
    spring = [np.max(np.abs(rk_fixed(lambda t, y: np.array([y[1], -y[0]]), [1.0, 0.0],
                                     2 * math.pi, n) - [1.0, 0.0])) for n in (4, 8, 16, 32)]
    for errors in (growth, spring):
        orders = observed_orders(errors)
        assert np.all((orders > 7.6) & (orders < 9.5)), (errors, orders)


def test_package_integrator_has_eighth_order_on_a_linear_driveline():
    # At α = 0 without damping the rigid rotation is an exact orbit of the exact equations
    # (docs/theory.md §9), and their variational equation is the constant-coefficient system
    # z' = A z of §5.3: its one-period propagator is expm(π A) exactly.
    model = mdl.Model()
    omega = 1.0
    system = exact.exact_system(model)
    a = mdl.first_order_matrix(model, omega, 0.0, [0.0])[0]
    expected = scipy.linalg.expm(np.pi * a)
    d = 2 * model.n_free
    errors = []
    for steps in (16, 32, 64, 128):
        mesh = np.linspace(0.0, np.pi, steps + 1)[None]
        end, propagator, _ = exact._integrate(system, np.zeros((1, d)), np.array([omega]),
                                              np.array([0.0]), mesh, variational=True)
        assert np.max(np.abs(end)) == 0.0  # the orbit stays the rigid rotation
        errors.append(np.max(np.abs(propagator[0] - expected)))
    orders = observed_orders(errors)
    assert errors[-1] > 1e-12  # still above round-off, so the ratios measure truncation
    assert np.all((orders > 7.5) & (orders < 9.0)), (errors, orders)


def test_agrees_with_scipys_copy():
    # Cross-check of the typing only: scipy keeps the same published constants privately.
    coefficients = pytest.importorskip("scipy.integrate._ivp.dop853_coefficients")
    n = coefficients.N_STAGES
    np.testing.assert_allclose(A, coefficients.A[:n, :n], rtol=1e-15, atol=1e-16)
    np.testing.assert_allclose(B, coefficients.B, rtol=1e-15, atol=1e-16)
    np.testing.assert_allclose(C, coefficients.C[:n], rtol=1e-15, atol=1e-16)
