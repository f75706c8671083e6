"""An independent derivation of the linearized chain equations (docs/theory.md §13), for tests.

Imports nothing from ``ujstab``. It does not use the package's constraint matrices G, G', G''
or its T-terms at all: it writes the exact constrained equations of a chain of shafts in
absolute angles (the chain version of docs/theory.md §9),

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
    """Quadratic 3-node torsion element of a unit shaft with one element (docs/theory.md §3)."""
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


# --- forced response (docs/theory.md §13.7) ---------------------------------------------------

def forcing(chain, mats, tau):
    """N(τ) = −R at the rigid kinematic motion (the residual the linearized equations are
    forced by): R of the exact equations with every free node on its shaft's nominal angle,
    speed and acceleration. Shape (n,)."""
    nodes, free = layout(chain)
    angle, speed, accel = nominal(chain, tau)
    shaft = np.array([nodes[k][0] for k in free])
    inputs = [np.asarray(b[shaft], dtype=complex)[None] for b in (angle, speed, accel)]
    return -np.real(residual(chain, mats, *inputs, tau))[0]


def full_deviation(chain, x, tau):
    """Deviations y of every node from its nominal angle, to first order in x (n,): the free
    nodes are x, the first node of shaft j + 1 is η_j x(end of shaft j), shaft 1's start 0."""
    nodes, free = layout(chain)
    position = {node: k for k, node in enumerate(nodes)}
    column = {k: c for c, k in enumerate(free)}
    y = np.zeros(len(nodes))
    for k in free:
        y[k] = x[column[k]]
    angle, _, _ = nominal(chain, tau)
    for j, alpha in enumerate(chain["alpha"]):
        end = position[(j, 2 * chain["elements"][j])]
        _, eta, _ = joint(angle[j] - chain["phase"][j], alpha)
        y[position[(j + 1, 0)]] = np.real(eta) * y[end]
    return y


def _twists_and_torques(chain, y, position):
    """[twist of each shaft, torque at each joint] from the node angles ``y`` (``position``:
    node → index): twist = end − start; T/k1 = μ_s n (y_a − 4 y_b + 3 y_c), the derivative of
    the quadratic shape functions at the input shaft's end."""
    mu = [1.0] + list(chain["mu"])
    twists, torques = [], []
    for s, n in enumerate(chain["elements"]):
        end = [y[position[(s, 2 * n - i)]] for i in (2, 1, 0)]
        twists.append(end[2] - y[position[(s, 0)]])
        if s < len(chain["alpha"]):
            torques.append(mu[s] * n * (end[0] - 4.0 * end[1] + 3.0 * end[2]))
    return np.array(twists + torques)


def signals(chain, x, tau):
    """Twist of each shaft (end minus start), then the torque each joint's input shaft carries
    at its end from its last element's strain, T/k1 = μ_s n (y_a − 4 y_b + 3 y_c) (the
    derivative of the quadratic shape functions at the element's end)."""
    nodes, _ = layout(chain)
    position = {node: k for k, node in enumerate(nodes)}
    y = full_deviation(chain, x, tau)
    return _twists_and_torques(chain, y, position)


def forced_response(chain, omega, samples=20001):
    """The π-periodic solution of M x'' + C x' + K x = N (DOP853, rtol 1e-12): its state z0 at
    τ = 0 and the peaks over a period of :func:`signals`, from ``samples`` dense samples."""
    mass, damp, stiff = full_matrices(chain)
    mats = (mass, damp / omega, stiff / omega**2)
    n = len(layout(chain)[1])
    d = 2 * n

    def field(tau):
        m, c, k = mck(chain, mats, tau)
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -np.linalg.solve(m, k)
        a[n:, n:] = -np.linalg.solve(m, c)
        f = np.zeros(2 * n)
        f[n:] = np.linalg.solve(m, forcing(chain, mats, tau))
        return a, f

    def rhs(tau, y):  # columns: the monodromy, then the response from rest
        a, f = field(tau)
        z = y.reshape(d, d + 1)
        out = a @ z
        out[:, d] += f
        return out.ravel()

    start = np.zeros((d, d + 1))
    start[:, :d] = np.eye(d)
    sol = scipy.integrate.solve_ivp(rhs, (0.0, PERIOD), start.ravel(), method="DOP853",
                                    rtol=RTOL, atol=ATOL)
    end = sol.y[:, -1].reshape(d, d + 1)
    z0 = np.linalg.solve(np.eye(d) - end[:, :d], end[:, d])

    def one(tau, z):
        a, f = field(tau)
        return a @ z + f

    path = scipy.integrate.solve_ivp(one, (0.0, PERIOD), z0, method="DOP853", rtol=RTOL,
                                     atol=ATOL, dense_output=True)
    tau = np.linspace(0.0, PERIOD, samples)
    states = path.sol(tau)
    values = np.array([signals(chain, states[:n, i], t) for i, t in enumerate(tau)])
    return z0, np.max(np.abs(values), axis=0), path.y[:, -1]


# --- the exact periodic orbit's peaks (docs/theory.md §13.5, §13.7) ---------------------------

def exact_acceleration(chain, mats, big_x, v, tau):
    """X″ of the exact equations R(X, X′, X″, τ) = 0 at one state (X, X′) (n,) each: R is
    linear in X″, so one complex step along every X″ direction gives both M = ∂R/∂X″ and
    R(X, X′, 0)."""
    n = len(big_x)
    probe = residual(chain, mats, np.repeat(big_x[None].astype(complex), n, axis=0),
                     np.repeat(v[None].astype(complex), n, axis=0), 1j * _STEP * np.eye(n), tau)
    mass = np.imag(probe).T / _STEP
    return -np.linalg.solve(mass, np.real(probe[0]))


def exact_signals(chain, big_x, tau):
    """Twist of each shaft and torque at each joint (as :func:`signals`) for the absolute
    angles X (n,) of the free nodes at τ: the first node of shaft j + 1 at ψ_j + F(X_end − ψ_j),
    shaft 1's start at τ."""
    nodes, free = layout(chain)
    position = {node: k for k, node in enumerate(nodes)}
    y = np.zeros(len(nodes))
    y[0] = tau
    y[free] = big_x
    for j, alpha in enumerate(chain["alpha"]):
        psi = chain["phase"][j]
        f, _, _ = joint(y[position[(j, 2 * chain["elements"][j])]] - psi, alpha)
        y[position[(j + 1, 0)]] = psi + np.real(f)
    return _twists_and_torques(chain, y, position)


def orbit_peaks(chain, omega, start, samples=20001):
    """Integrate the exact equations over one period from ``start`` = [X(0); X′(0)] (2n,)
    (DOP853, rtol 1e-12) and return (state at π, peaks of :func:`exact_signals` over
    ``samples`` dense samples). On a periodic orbit the state at π is start + [π; 0]."""
    mass, damp, stiff = full_matrices(chain)
    mats = (mass, damp / omega, stiff / omega**2)
    n = len(start) // 2

    def rhs(tau, z):
        return np.concatenate([z[n:], exact_acceleration(chain, mats, z[:n], z[n:], tau)])

    sol = scipy.integrate.solve_ivp(rhs, (0.0, PERIOD), start, method="DOP853", rtol=RTOL,
                                    atol=ATOL, dense_output=True)
    tau = np.linspace(0.0, PERIOD, samples)
    states = sol.sol(tau)
    values = np.array([exact_signals(chain, states[:n, i], t) for i, t in enumerate(tau)])
    return sol.y[:, -1], np.max(np.abs(values), axis=0)
