"""An independent implementation of docs/theory.md §3–6 and §11, for the cross-check tests.

Written from the text of docs/theory.md alone; it imports nothing from ``ujstab`` (a
``ujstab.Model`` can still be passed in: :func:`params_of` reads its attributes by name). Everything
is built the plain way — one τ at a time, matrices assembled by index loops, η and its derivatives
from their closed forms — so that agreement with ujstab means the two implementations agree, not
that they share code. Monodromies come from scipy's adaptive DOP853 on Z' = A Z at rtol = atol =
1e-12.

Index conventions (docs/theory.md §3, §5): full coordinates y = [θ_0..θ_2p, φ_0..φ_2q]
(N = 2p+2q+2), free coordinates x = [θ_1..θ_2p, φ_1..φ_2q] (n = 2p+2q), state z = [x; x'] (d = 2n).
"""

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.optimize

PERIOD = np.pi  # the coefficients have period π in τ (docs/theory.md §5)
RTOL = 1e-12
ATOL = 1e-12


@dataclass(frozen=True)
class Params:
    """Dimensionless parameters of docs/theory.md §2 (p, q: elements of shaft 1 and 2)."""

    p: int = 1
    q: int = 1
    gamma2: float = 1.0
    mu2: float = 1.0
    lam: float = 0.0
    zeta: float = 0.0
    nu1: float = 0.0
    nu2: float = 0.0
    theta2: float = 1.0


def params_of(model):
    """:class:`Params` from a ``Params`` or any object with ujstab.Model's attribute names."""
    if isinstance(model, Params):
        return model
    p, q = model.elements
    return Params(int(p), int(q), model.gamma2, model.mu2, model.lam, model.zeta, model.nu1,
                  model.nu2, model.theta2)


# ---------------------------------------------------------------------------------------------
# §3 finite elements


def unit_shaft(n):
    """(M, K) of a unit-inertia, unit-stiffness shaft of n quadratic elements, size 2n+1."""
    me = np.array([[4, 2, -1], [2, 16, 2], [-1, 2, 4]], dtype=float) / 30.0 / n
    ke = np.array([[7, -8, 1], [-8, 16, -8], [1, -8, 7]], dtype=float) / 3.0 * n
    size = 2 * n + 1
    m = np.zeros((size, size))
    k = np.zeros((size, size))
    for e in range(n):
        for a in range(3):
            for b in range(3):
                m[2 * e + a, 2 * e + b] += me[a, b]
                k[2 * e + a, 2 * e + b] += ke[a, b]
    return m, k


def blkdiag(a, b):
    out = np.zeros((a.shape[0] + b.shape[0], a.shape[1] + b.shape[1]))
    out[: a.shape[0], : a.shape[1]] = a
    out[a.shape[0] :, a.shape[1] :] = b
    return out


def indices(par):
    """Full-coordinate indices of θ_2p and φ_0, and the full indices of shaft 2."""
    theta_end = 2 * par.p
    phi0 = 2 * par.p + 1
    shaft2 = list(range(phi0, phi0 + 2 * par.q + 1))
    return theta_end, phi0, shaft2


@lru_cache(maxsize=64)
def full_matrices(par, omega):
    """Mf, Cf, Kf of docs/theory.md §3 (dimensionless, time τ), each (N, N); cached, read-only."""
    m1, k1 = unit_shaft(par.p)
    m2, k2 = unit_shaft(par.q)
    theta_end, phi0, _ = indices(par)
    mf = blkdiag(m1, par.gamma2 * m2)
    mf[theta_end, theta_end] += par.lam
    mf[phi0, phi0] += par.lam
    cf = (2.0 * par.zeta / omega) * blkdiag(par.nu1 * m1 + k1,
                                             par.theta2 * par.mu2 * (par.nu2 * m2 + k2))
    kf = (1.0 / omega**2) * blkdiag(k1, par.mu2 * k2)
    for matrix in (mf, cf, kf):
        matrix.flags.writeable = False
    return mf, cf, kf


# ---------------------------------------------------------------------------------------------
# §4 U-joint kinematics


def eta_derivatives(theta, alpha):
    """η(Θ), η'(Θ), η''(Θ) in closed form, η = cos α / D, D = 1 − sin²α sin²Θ (scalars)."""
    c = np.cos(alpha)
    s = np.sin(alpha) ** 2
    d = 1.0 - s * np.sin(theta) ** 2
    eta = c / d
    # D' = −s sin 2Θ, so η' = c s sin 2Θ / D² and η'' = c s (2 cos 2Θ / D² + 2 s sin² 2Θ / D³).
    eta1 = c * s * np.sin(2 * theta) / d**2
    eta2 = c * s * (2.0 * np.cos(2 * theta) / d**2 + 2.0 * s * np.sin(2 * theta) ** 2 / d**3)
    return eta, eta1, eta2


def output_angle(theta, alpha):
    """F(Θ) with tan F = cos α tan Θ, continuous (docs/theory.md §4)."""
    c = np.cos(alpha)
    s, co = np.sin(theta), np.cos(theta)
    return theta + np.arctan((c - 1.0) * s * co / (co**2 + c * s**2))


# ---------------------------------------------------------------------------------------------
# §5 linearized equations


def selector(par, value):
    """G with ``value`` in the (φ_0, θ_2p) entry; the identity part of G is included."""
    n = 2 * par.p + 2 * par.q
    g = np.zeros((n + 2, n))
    for i in range(1, 2 * par.p + 1):  # θ_i → x[i−1]; row θ_0 stays zero
        g[i, i - 1] = 1.0
    for j in range(1, 2 * par.q + 1):  # φ_j → x[2p + j − 1]
        g[2 * par.p + 1 + j, 2 * par.p + j - 1] = 1.0
    g[2 * par.p + 1, 2 * par.p - 1] = value
    return g


def derivative_selector(par, value):
    """G' or G'': only the (φ_0, θ_2p) entry, equal to ``value``."""
    n = 2 * par.p + 2 * par.q
    g = np.zeros((n + 2, n))
    g[2 * par.p + 1, 2 * par.p - 1] = value
    return g


def mck(par, omega, alpha, tau, shift=0.0, basis=None):
    """M(τ), C(τ), K(τ) of docs/theory.md §5, each (n, n). ``shift`` evaluates η at Θ = τ + shift.

    ``basis = (P0, t)`` gives the Galerkin projection of a reduced model (docs/theory.md §12)
    instead: full coordinates y = P(τ) ξ with P = P0 + η t e_0ᵀ (ξ_0 = θ_2p; t the full shape
    of a unit φ_0), so G, G', G'' become P, η' t e_0ᵀ, η'' t e_0ᵀ and e_θ2p becomes e_0.
    """
    mf, cf, kf = full_matrices(par, float(omega))
    _, phi0, shaft2 = indices(par)
    eta, eta1, eta2 = eta_derivatives(tau + shift, alpha)
    if basis is None:
        g = selector(par, eta)
        g1 = derivative_selector(par, eta1)
        g2 = derivative_selector(par, eta2)
        e = np.zeros(2 * par.p + 2 * par.q)
        e[2 * par.p - 1] = 1.0  # θ_2p in free coordinates
    else:
        p0, t = (np.asarray(b, dtype=float) for b in basis)
        e = np.zeros(p0.shape[1])
        e[0] = 1.0  # ξ_0 = θ_2p
        g = p0 + eta * np.outer(t, e)
        g1 = eta1 * np.outer(t, e)
        g2 = eta2 * np.outer(t, e)
    m = g.T @ mf @ g
    c = g.T @ (2.0 * mf @ g1 + cf @ g)
    torque = sum(mf[phi0, j] for j in shaft2) * eta1 + sum(cf[phi0, j] for j in shaft2) * eta
    k = g.T @ (mf @ g2 + cf @ g1 + kf @ g) + eta1 * torque * np.outer(e, e)
    return m, c, k


def state_matrix(par, omega, alpha, tau, shift=0.0, basis=None):
    """A(τ) = [[0, I], [−M⁻¹K, −M⁻¹C]] for z = [x; x'], shape (2n, 2n)."""
    m, c, k = mck(par, omega, alpha, tau, shift, basis)
    n = m.shape[0]
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -np.linalg.solve(m, k)
    a[n:, n:] = -np.linalg.solve(m, c)
    return a


# ---------------------------------------------------------------------------------------------
# §6–7 Floquet and natural frequencies


def monodromy(par, omega, alpha, shift=0.0, basis=None):
    """Φ = Z(π), Z' = A(τ) Z, Z(0) = I, by DOP853 at rtol = atol = 1e-12. Shape (d, d).
    ``basis``: a reduced model's (P0, t), see :func:`mck`."""
    par = params_of(par)
    d = 4 * (par.p + par.q) if basis is None else 2 * np.shape(basis[0])[1]

    def rhs(tau, y):
        return (state_matrix(par, omega, alpha, tau, shift, basis) @ y.reshape(d, d)).ravel()

    sol = scipy.integrate.solve_ivp(rhs, (0.0, PERIOD), np.eye(d).ravel(), method="DOP853",
                                    rtol=RTOL, atol=ATOL)
    assert sol.success, sol.message
    return sol.y[:, -1].reshape(d, d)


def multipliers(phi):
    """Eigenvalues of Φ sorted by decreasing modulus."""
    rho = np.linalg.eigvals(phi)
    return rho[np.argsort(-np.abs(rho), kind="stable")]


def rho_max(par, omega, alpha):
    """max |ρ| of the DOP853 monodromy."""
    return float(np.max(np.abs(np.linalg.eigvals(monodromy(par, omega, alpha)))))


def damping_trace_integral(par, omega, alpha):
    """∫₀^π tr(M⁻¹C) dτ by adaptive Gauss–Kronrod quadrature (scipy.integrate.quad)."""
    par = params_of(par)

    def trace(tau):
        m, c, _ = mck(par, omega, alpha, tau)
        return np.trace(np.linalg.solve(m, c))

    value, _ = scipy.integrate.quad(trace, 0.0, PERIOD, epsabs=0.0, epsrel=1e-13, limit=500)
    return value


def natural_frequencies(par):
    """ω_i at α = 0: sqrt of the generalized eigenvalues of (Gᵀ K̂ G, Gᵀ Mf G), K̂ = Ω² Kf."""
    par = params_of(par)
    mf, _, khat = full_matrices(par, 1.0)  # at Ω = 1, Kf is K̂
    g = selector(par, 1.0)
    return np.sqrt(scipy.linalg.eigh(g.T @ khat @ g, g.T @ mf @ g, eigvals_only=True))


# ---------------------------------------------------------------------------------------------
# §11 forced response about the kinematic motion


def forcing(par, omega, alpha, tau):
    """N(τ) = −Gᵀ [η' Mf 1₂ + Cf (1₁ + η 1₂)] of docs/theory.md §11.1, shape (n,): what the
    rigid kinematic motion (shaft 1 at unit speed, shaft 2 at speed η) leaves unbalanced."""
    mf, cf, _ = full_matrices(par, float(omega))
    _, phi0, shaft2 = indices(par)
    eta, eta1, _ = eta_derivatives(tau, alpha)
    ones1 = np.zeros(mf.shape[0])
    ones1[:phi0] = 1.0  # θ_0..θ_2p
    ones2 = np.zeros(mf.shape[0])
    ones2[shaft2] = 1.0  # φ_0..φ_2q
    return -selector(par, eta).T @ (eta1 * (mf @ ones2) + cf @ (ones1 + eta * ones2))


def forced_rhs(par, omega, alpha):
    """z' = A(τ) z + [0; M⁻¹ N(τ)] for z = [x; x'], for scipy."""
    n = 2 * par.p + 2 * par.q

    def rhs(tau, z):
        m, c, k = mck(par, omega, alpha, tau)
        out = np.empty(2 * n)
        out[:n] = z[n:]
        out[n:] = np.linalg.solve(m, forcing(par, omega, alpha, tau) - k @ z[:n] - c @ z[n:])
        return out

    return rhs


def response_signals(par, alpha, tau, x):
    """θ_2p − θ_0, φ_2q − φ_0 (φ_0 = η θ_2p) and T1/k1 = p (θ_2p−2 − 4 θ_2p−1 + 3 θ_2p) of
    docs/theory.md §11.3 along x of shape (T, n) (free coordinates, θ_0 = 0), shape (T, 3)."""
    p = par.p

    def theta(j):  # free index of θ_j is j − 1; θ_0 is held at 0
        return x[:, j - 1] if j >= 1 else np.zeros(len(x))

    eta, _, _ = eta_derivatives(np.asarray(tau), alpha)
    twist1 = theta(2 * p)
    twist2 = x[:, -1] - eta * theta(2 * p)
    torque1 = p * (theta(2 * p - 2) - 4.0 * theta(2 * p - 1) + 3.0 * theta(2 * p))
    return np.stack([twist1, twist2, torque1], axis=1)


def forced_response(par, omega, alpha, samples=4001):
    """The π-periodic forced response of docs/theory.md §11: (z0, peaks, drift).

    The one-period map z(π) = Φ z(0) + c comes from DOP853 (rtol = atol = 1e-12) on the
    monodromy and on the forced equations from z = 0; the periodic state solves (I − Φ) z0 = c.
    The peaks max_τ |twist1|, |twist2|, |torque1| are located on ``samples`` points of the
    dense output over one period and each sharpened by a bounded scalar search around its best
    sample. ``drift`` is |z(π) − z0| / |z0| of the integration from z0 (its own accuracy)."""
    par = params_of(par)
    n = 2 * par.p + 2 * par.q
    rhs = forced_rhs(par, omega, alpha)
    phi = monodromy(par, omega, alpha)
    run = scipy.integrate.solve_ivp(rhs, (0.0, PERIOD), np.zeros(2 * n), method="DOP853",
                                    rtol=RTOL, atol=ATOL)
    assert run.success, run.message
    z0 = np.linalg.solve(np.eye(2 * n) - phi, run.y[:, -1])
    # One period and a little more, so that a peak near τ = 0 ≡ π has both neighbours.
    tail = 4 * PERIOD / (samples - 1)
    sol = scipy.integrate.solve_ivp(rhs, (0.0, PERIOD + tail), z0, method="DOP853",
                                    rtol=RTOL, atol=ATOL, dense_output=True)
    assert sol.success, sol.message
    drift = float(np.max(np.abs(sol.sol(PERIOD) - z0)) / np.max(np.abs(z0)))
    tau = np.linspace(0.0, PERIOD, samples)
    signals = np.abs(response_signals(par, alpha, tau, sol.sol(tau)[:n].T))
    step = tau[1] - tau[0]
    peaks = []
    for k in range(3):
        best = int(np.argmax(signals[:, k]))
        centre = tau[best] if best > 0 else PERIOD

        def minus(t, k=k):
            return -abs(response_signals(par, alpha, [t], sol.sol(t)[:n][None])[0, k])

        found = scipy.optimize.minimize_scalar(minus, bounds=(centre - step, centre + step),
                                               method="bounded",
                                               options={"xatol": 1e-12 * PERIOD})
        peaks.append(max(-found.fun, signals[best, k]))
    return z0, np.array(peaks), drift


# ---------------------------------------------------------------------------------------------
# Mathieu's equation (docs/theory.md §8)


def mathieu_state(a, q, c=0.0):
    """State matrix of y'' + c y' + (a − 2q cos 2τ) y = 0, vectorized: τ (T,) → (T, 2, 2)."""

    def matrix(tau):
        tau = np.asarray(tau, dtype=float)
        out = np.zeros(tau.shape + (2, 2))
        out[..., 0, 1] = 1.0
        out[..., 1, 0] = -(a - 2.0 * q * np.cos(2.0 * tau))
        out[..., 1, 1] = -c
        return out

    return matrix


def match_sets(expected, computed):
    """Largest distance from each expected value to its nearest computed value, and back."""
    expected = np.asarray(expected)
    computed = np.asarray(computed)
    dist = np.abs(expected[:, None] - computed[None, :])
    return max(dist.min(axis=1).max(), dist.min(axis=0).max())
