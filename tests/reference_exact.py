"""An independent implementation of the exact constrained equations (MODEL.md §9–10).

Shares nothing with ``ujstab`` nor with ``tests/reference.py``: written from the text of
MODEL.md, with its own element matrices (derived here from the quadratic shape functions by
Gauss quadrature, then checked against the printed ones of §3 by the tests), its own
assembly, its own kinematics (F, η, η' written in the double angle 2Θ) and its own
coordinates: §9's absolute angles Φ of shaft 2, with the shift s of §10 in the periodicity
condition. The variational equation uses the Jacobian of the right-hand side by complex-step
differentiation (∂g/∂z_j = Im g(z + i h e_j) / h, exact to round-off), not a hand-derived one.
Orbits are found by Newton on P(z0) = z(π) − s − z0 with the monodromy of the variational
equation as the Jacobian of P minus I; everything is integrated by scipy's DOP853 at
rtol = atol = 1e-12 over the whole period (no use of time reversal).

State z = [x; x'] with x = [θ_1..θ_2p, Φ_1..Φ_2q] (d = 2n, n = 2p + 2q).
"""

from dataclasses import dataclass

import numpy as np
import scipy.integrate

PERIOD = np.pi
RTOL = ATOL = 1e-12
_COMPLEX_STEP = 1e-30


@dataclass(frozen=True)
class Params:
    """MODEL.md §2 groups; p, q elements of shafts 1 and 2."""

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
    """:class:`Params` from itself or any object with ujstab.Model's attribute names."""
    if isinstance(model, Params):
        return model
    p, q = model.elements
    return Params(int(p), int(q), model.gamma2, model.mu2, model.lam, model.zeta, model.nu1,
                  model.nu2, model.theta2)


# --- §3 from the shape functions ---------------------------------------------------------

def element_matrices(length):
    """Consistent mass ∫ N Nᵀ dx and stiffness ∫ N' N'ᵀ dx of a 3-node element of length
    ``length`` (unit inertia and stiffness per unit length), by 3-point Gauss quadrature
    (exact for these degree-4 integrands). Nodes at ξ = −1, 0, 1."""
    xi, w = np.polynomial.legendre.leggauss(3)
    shape = np.array([xi * (xi - 1) / 2, 1 - xi**2, xi * (xi + 1) / 2])  # (3 nodes, 3 points)
    slope = np.array([xi - 0.5, -2 * xi, xi + 0.5])  # dN/dξ
    jac = length / 2  # dx/dξ
    mass = (shape * w) @ shape.T * jac
    stiffness = (slope * w) @ slope.T / jac
    return mass, stiffness


def shaft(elements):
    """Unit shaft of ``elements`` equal elements: (M, K), size 2·elements + 1."""
    me, ke = element_matrices(1.0 / elements)
    size = 2 * elements + 1
    m, k = np.zeros((size, size)), np.zeros((size, size))
    for e in range(elements):
        at = np.ix_(range(2 * e, 2 * e + 3), range(2 * e, 2 * e + 3))
        m[at] += me
        k[at] += ke
    return m, k


def system_matrices(par, omega):
    """Mf, Cf, Kf of MODEL.md §3 over Y = [θ_0..θ_2p, Φ_0..Φ_2q]."""
    m1, k1 = shaft(par.p)
    m2, k2 = shaft(par.q)
    a, b = 2 * par.p + 1, 2 * par.q + 1
    size = a + b

    def blocks(one, two):
        out = np.zeros((size, size))
        out[:a, :a], out[a:, a:] = one, two
        return out

    mf = blocks(m1, par.gamma2 * m2)
    mf[a - 1, a - 1] += par.lam  # input yoke on θ_2p
    mf[a, a] += par.lam  # output yoke on Φ_0
    cf = 2 * par.zeta / omega * blocks(par.nu1 * m1 + k1,
                                       par.theta2 * par.mu2 * (par.nu2 * m2 + k2))
    kf = blocks(k1, par.mu2 * k2) / omega**2
    return mf, cf, kf


# --- §4 in the double angle --------------------------------------------------------------

def joint(theta, alpha):
    """F(Θ), η(Θ) = F'(Θ), η'(Θ), from tan F = cos α tan Θ written with 2Θ:
    F = Θ + atan((c − 1) sin 2Θ / ((1 + c) + (1 − c) cos 2Θ)),
    η = 2c / ((1 + c²) + (1 − c²) cos 2Θ), η' = 4c (1 − c²) sin 2Θ / (…)²."""
    c = np.cos(alpha)
    s2, c2 = np.sin(2 * theta), np.cos(2 * theta)
    angle = theta + np.arctan((c - 1) * s2 / ((1 + c) + (1 - c) * c2))
    den = (1 + c * c) + (1 - c * c) * c2
    return angle, 2 * c / den, 4 * c * (1 - c * c) * s2 / den**2


# --- §9 -------------------------------------------------------------------------------------

class Equations:
    """g(τ, z) of MODEL.md §9 at one (Ω, α), for real or complex batches of states."""

    def __init__(self, model, omega, alpha):
        self.par = par = params_of(model)
        self.omega, self.alpha = float(omega), float(alpha)
        self.mf, self.cf, self.kf = system_matrices(par, self.omega)
        self.n = 2 * par.p + 2 * par.q
        self.end = 2 * par.p  # Y index of θ_2p
        self.out = 2 * par.p + 1  # Y index of Φ_0
        # Y index of each free coordinate: θ_1..θ_2p then Φ_1..Φ_2q
        self.free = np.r_[1 : 2 * par.p + 1, 2 * par.p + 2 : self.n + 2]

    def __call__(self, tau, states):
        """states (B, 2n) → z' (B, 2n)."""
        n, end, out, free = self.n, self.end, self.out, self.free
        x, v = states[:, :n], states[:, n:]
        k = end - 1  # free index of θ_2p
        big = tau + x[:, k]
        angle, eta, eta1 = joint(big, self.alpha)
        batch = len(states)
        y = np.zeros((batch, n + 2), dtype=states.dtype)
        dy = np.zeros_like(y)
        y[:, 0], dy[:, 0] = tau, 1.0  # θ_0 held on the rigid rotation
        y[:, free], dy[:, free] = x, v
        y[:, 1 : end + 1] += tau  # θ are deviations from τ
        dy[:, 1 : end + 1] += 1.0
        y[:, out] = angle
        dy[:, out] = eta * (1 + v[:, k])
        acc = np.zeros_like(y)
        acc[:, out] = eta1 * (1 + v[:, k]) ** 2
        jac = np.zeros((batch, n + 2, n), dtype=states.dtype)
        jac[:, free, np.arange(n)] = 1.0
        jac[:, out, k] = eta
        force = acc @ self.mf.T + dy @ self.cf.T + y @ self.kf.T
        mass = np.einsum("bim,ij,bjn->bmn", jac, self.mf, jac)
        rhs = -np.einsum("bim,bi->bm", jac, force)
        return np.concatenate([v, np.linalg.solve(mass, rhs[:, :, None])[:, :, 0]], axis=1)

    def with_jacobian(self, tau, state):
        """g(τ, z) and ∂g/∂z (complex step), for one real state (2n,)."""
        d = 2 * self.n
        probe = np.repeat(state[None].astype(complex), d + 1, axis=0)
        probe[1:] += 1j * _COMPLEX_STEP * np.eye(d)
        g = self(tau, probe)
        return g[0].real, (g[1:].imag / _COMPLEX_STEP).T

    def shift(self):
        """s of MODEL.md §10: π on shaft 2's angles."""
        s = np.zeros(2 * self.n)
        s[2 * self.par.p : self.n] = np.pi
        return s

    def kinematic(self):
        """The rigid kinematic motion at τ = 0: θ = 0, Φ = 0, θ' = 0, Φ' = η(0) = cos α."""
        z = np.zeros(2 * self.n)
        z[self.n + 2 * self.par.p :] = np.cos(self.alpha)
        return z


def flow(eq, z0, variational=True, span=(0.0, PERIOD)):
    """z(π) and, with ``variational``, the monodromy ∂z(π)/∂z0, by DOP853."""
    d = 2 * eq.n
    if variational:
        def rhs(tau, y):
            g, jac = eq.with_jacobian(tau, y[:d])
            return np.concatenate([g, (jac @ y[d:].reshape(d, d)).ravel()])
        start = np.concatenate([z0, np.eye(d).ravel()])
    else:
        def rhs(tau, y):
            return eq(tau, y[None])[0]
        start = z0
    sol = scipy.integrate.solve_ivp(rhs, span, start, method="DOP853", rtol=RTOL, atol=ATOL)
    assert sol.success, sol.message
    end = sol.y[:, -1]
    return (end[:d], end[d:].reshape(d, d)) if variational else end


@dataclass(frozen=True)
class Orbit:
    initial_state: np.ndarray  # z0 in §9's coordinates
    residual: float  # max |z(π) − s − z0|
    iterations: int
    monodromy: np.ndarray
    multipliers: np.ndarray  # sorted by decreasing modulus

    @property
    def rho_max(self):
        return float(abs(self.multipliers[0]))


def periodic_orbit(model, omega, alpha, guess=None, residual=1e-11, max_iterations=12):
    """The periodic orbit by Newton shooting from ``guess`` (default the kinematic motion)."""
    eq = Equations(model, omega, alpha)
    z0 = eq.kinematic() if guess is None else np.asarray(guess, dtype=float).copy()
    s = eq.shift()
    for iteration in range(1, max_iterations + 1):
        end, phi = flow(eq, z0)
        miss = end - s - z0
        if np.max(np.abs(miss)) <= residual:
            rho = np.linalg.eigvals(phi)
            rho = rho[np.argsort(-np.abs(rho), kind="stable")]
            return Orbit(z0, float(np.max(np.abs(miss))), iteration, phi, rho)
        z0 = z0 - np.linalg.solve(phi - np.eye(len(z0)), miss)
    raise RuntimeError(f"no orbit at Ω = {omega}, α = {alpha}: residual {np.abs(miss).max()}")
