"""An independent derivation of the linearized chain equations (docs/theory.md §13), for tests.

Imports nothing from ``ujstab``. It does not use the package's constraint matrices G, G', G''
or its T-terms at all: it writes the exact constrained equations of a chain of shafts in
absolute angles (the chain version of MODEL.md §9),

    R(X, X', X'', τ) = Jᵀ (Mf Y'' + Cf Y' + Kf Y) = 0,    J = ∂Y/∂X,

with Y the angles of every node (the first node of shaft j + 1 is ψ_j + F(X_end,j − ψ_j; α_j)),
and obtains M = ∂R/∂X'', C = ∂R/∂X', K = ∂R/∂X at the rigid kinematic motion by complex-step
differentiation (exact to round-off, no truncation error). The first-order expansion of R
about the kinematic motion is what the linearized equations are, so agreement with ujstab
checks its G-projection and T-terms by a second route. The monodromy of Z' = A Z,
A = [[0, I], [−M⁻¹K, −M⁻¹C]], comes from scipy's DOP853 at rtol = atol = 1e-12.

A chain is a dict: elements (S,), gamma, mu, theta (S − 1,: shafts 2..S relative to shaft 1),
nu (S,), lam, alpha, phase (S − 1,: one per joint), zeta.
"""

import numpy as np
import scipy.integrate

RTOL = ATOL = 1e-12
PERIOD = np.pi
_STEP = 1e-30  # complex step


def element_matrices():
    """Quadratic 3-node torsion element of a unit shaft with one element (MODEL.md §3)."""
    me = np.array([[4, 2, -1], [2, 16, 2], [-1, 2, 4]], dtype=float) / 30.0
    ke = np.array([[7, -8, 1], [-8, 16, -8], [1, -8, 7]], dtype=float) / 3.0
    return me, ke


def layout(chain):
    """Node bookkeeping: list of (shaft, node) of every full coordinate; the free ones."""
    nodes = [(s, i) for s, n in enumerate(chain["elements"]) for i in range(2 * n + 1)]
    free = [k for k, (s, i) in enumerate(nodes) if i > 0]
    return nodes, free


def full_matrices(chain):
    """Mf, Ω·Cf, Ω²·Kf assembled element by element, yokes added at both sides of joints."""
    me, ke = element_matrices()
    nodes, _ = layout(chain)
    size = len(nodes)
    index = {node: k for k, node in enumerate(nodes)}
    gamma = [1.0] + list(chain["gamma"])
    mu = [1.0] + list(chain["mu"])
    theta = [1.0] + list(chain["theta"])
    mass, damp, stiff = np.zeros((size, size)), np.zeros((size, size)), np.zeros((size, size))
    for s, n in enumerate(chain["elements"]):
        for e in range(n):
            for a in range(3):
                for b in range(3):
                    r, c = index[(s, 2 * e + a)], index[(s, 2 * e + b)]
                    m_ab = gamma[s] * me[a, b] / n  # shaft s has inertia γ_s over n elements
                    k_ab = mu[s] * ke[a, b] * n
                    mass[r, c] += m_ab
                    stiff[r, c] += k_ab
                    # Rayleigh: 2ζ ϑ_s μ_s (ν_s M_s + K_s) with unit-inertia M_s
                    damp[r, c] += 2.0 * chain["zeta"] * theta[s] * mu[s] * (
                        chain["nu"][s] * me[a, b] / n + ke[a, b] * n)
    for j, lam in enumerate(chain["lam"]):
        end = index[(j, 2 * chain["elements"][j])]
        start = index[(j + 1, 0)]
        mass[end, end] += lam
        mass[start, start] += lam
    return mass, damp, stiff


def joint(x, alpha):
    """F(x), F'(x), F''(x) for tan F = cos α tan x (continuous branch), written as
    η = 2 cos α / (1 + cos²α + sin²α cos 2x). Works for complex x (complex step)."""
    c, s2 = np.cos(alpha), np.sin(alpha) ** 2
    f = x + np.arctan((c - 1.0) * np.sin(x) * np.cos(x) / (np.cos(x) ** 2 + c * np.sin(x) ** 2))
    e = 1.0 + c * c + s2 * np.cos(2 * x)
    eta = 2.0 * c / e
    eta_x = 4.0 * c * s2 * np.sin(2 * x) / e**2
    return f, eta, eta_x


def residual(chain, mats, big_x, v, acc, tau):
    """R = Jᵀ (Mf Y'' + Cf Y'/Ω + Kf Y/Ω²) of the exact equations; inputs (B, n), returns
    (B, n). ``mats`` = (Mf, Cf/Ω, Kf/Ω²) at the Ω of interest."""
    mass, damp, stiff = mats
    nodes, free = layout(chain)
    batch = big_x.shape[0]
    y = np.zeros((batch, len(nodes)), dtype=complex)
    dy = np.zeros_like(y)
    ddy = np.zeros_like(y)
    jac = np.zeros((batch, len(nodes), len(free)), dtype=complex)
    column = {k: c for c, k in enumerate(free)}
    y[:, 0], dy[:, 0] = tau, 1.0  # the driven end turns at constant speed
    for k in free:
        y[:, k], dy[:, k], ddy[:, k] = big_x[:, column[k]], v[:, column[k]], acc[:, column[k]]
        jac[:, k, column[k]] = 1.0
    position = {node: k for k, node in enumerate(nodes)}
    for j in range(len(chain["alpha"])):
        end = position[(j, 2 * chain["elements"][j])]
        start = position[(j + 1, 0)]
        ce = column[end]
        psi = chain["phase"][j]
        f, eta, eta_x = joint(big_x[:, ce] - psi, chain["alpha"][j])
        y[:, start] = psi + f
        dy[:, start] = eta * v[:, ce]
        ddy[:, start] = eta_x * v[:, ce] ** 2 + eta * acc[:, ce]
        jac[:, start, ce] = eta
    force = ddy @ mass.T + dy @ damp.T + y @ stiff.T
    return np.einsum("bnk,bn->bk", jac, force)


def nominal(chain, tau):
    """Rigid kinematic motion: angle, speed and acceleration of each shaft (S,) at τ."""
    angle, speed, accel = [tau], [1.0], [0.0]
    for alpha, psi in zip(chain["alpha"], chain["phase"]):
        f, eta, eta_x = joint(angle[-1] - psi, alpha)
        angle.append(psi + f)
        accel.append(eta_x * speed[-1] ** 2 + eta * accel[-1])
        speed.append(eta * speed[-1])
    return np.real(angle), np.real(speed), np.real(accel)


def mck(chain, mats, tau):
    """M, C, K (n, n) at τ by complex steps of R about the kinematic motion."""
    nodes, free = layout(chain)
    n = len(free)
    angle, speed, accel = nominal(chain, tau)
    shaft = np.array([nodes[k][0] for k in free])
    base = [angle[shaft], speed[shaft], accel[shaft]]
    out = []
    for which in range(3):
        inputs = [np.repeat(b[None].astype(complex), n, axis=0) for b in base]
        inputs[which] = inputs[which] + 1j * _STEP * np.eye(n)
        out.append(np.imag(residual(chain, mats, *inputs, tau)).T / _STEP)
    stiffness, damping, mass = out
    return mass, damping, stiffness


def state_matrix(chain, mats, tau):
    mass, damping, stiffness = mck(chain, mats, tau)
    n = len(mass)
    minv = np.linalg.inv(mass)
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -minv @ stiffness
    a[n:, n:] = -minv @ damping
    return a


def monodromy(chain, omega):
    """Monodromy over one period π of z = [x; x'] (x: deviations), DOP853 rtol 1e-12."""
    mass, damp, stiff = full_matrices(chain)
    mats = (mass, damp / omega, stiff / omega**2)
    d = 2 * len(layout(chain)[1])

    def rhs(tau, y):
        return (state_matrix(chain, mats, tau) @ y.reshape(d, d)).ravel()

    sol = scipy.integrate.solve_ivp(rhs, (0.0, PERIOD), np.eye(d).ravel(), method="DOP853",
                                    rtol=RTOL, atol=ATOL)
    return sol.y[:, -1].reshape(d, d)


def multipliers(chain, omega):
    """Eigenvalues of the monodromy, sorted by decreasing modulus."""
    rho = np.linalg.eigvals(monodromy(chain, omega))
    return rho[np.argsort(-np.abs(rho), kind="stable")]
