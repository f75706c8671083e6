"""Exact nonlinear driveline equations, periodic orbits by shooting, time simulation.

docs/theory.md §9 gives the equations of motion with the exact joint kinematics F(Θ); §10 says how
to check the linearized analysis of §5 with them: find the true periodic orbit by shooting and
take the Floquet multipliers of the variational equation about it. This module does both, and
integrates the equations in time. Pure numerics: arrays in, result objects out; nothing raises
mid-computation (a Newton failure is reported in the result, with no verdict).

Coordinates. The free coordinates of §9 are x = [θ_1..θ_2p, Φ_1..Φ_2q], θ measured from the
rigid rotation τ, Φ absolute. Inside this module shaft 2 is measured from τ as well,
ψ = Φ − τ, so the periodic orbit is strictly π-periodic and the shift s of §10's
P(z0) = z(π) − s − z0 disappears. Public results give states in §9's coordinates at τ = 0,
where Φ = ψ and Φ' = ψ' + 1. Variations δz (and so monodromies) are the same in both.

Integrator. One fixed-step explicit Runge–Kutta method of order 8 (the 12-stage Dormand–Prince
tableau of DOP853, kept in :mod:`ujstab.dop853_tableau`) for the trajectory and its
variational equation together, with
the analytic Jacobian of the right-hand side. The monodromy is then the exact derivative of
the discrete one-period map, so Newton converges quadratically to its fixed point. Steps are
uniform in τ + F(τ) (as in :mod:`ujstab.floquet`), their number set by :func:`step_count`.
Every function works on a batch of operating points at once (arrays of Ω and α), which is
what a sweep needs: one Ω at a time, all joint angles of a column together, each row's orbit
the starting guess of the next.

Undamped models (ζ = 0) are reversible (η is even, F odd), so the orbit that continues the
kinematic motion is symmetric, x(−τ) = −x(τ): shooting then integrates half a period for
x'(0) alone with x(0) = 0, and the monodromy follows from the half-period one by
time reversal, as in :mod:`ujstab.floquet`.

``method = "dop853"`` shoots with scipy's adaptive DOP853 (rtol 1e-12) on the full period
instead, one point at a time: the slow reference the fast method is checked against.
"""

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp

from . import floquet
from . import model as mdl
from .dop853_tableau import A as _RK_A
from .dop853_tableau import B as _RK_B
from .dop853_tableau import C as _RK_C

MIN_GROWTH_PERIODS = 6
"""Fewest simulated periods from which a growth per period is estimated."""
DEFAULT_RESIDUAL = 1e-10
DEFAULT_MAX_ITERATIONS = 12
DEFAULT_RESOLUTION = 1.0
METHODS = ("rk8", "dop853")

# Status codes of OrbitResult.status (0 is success), with the reason they stand for.
CONVERGED, NOT_CONVERGED, DIVERGED, SINGULAR, BLEW_UP = 0, 1, 2, 3, 4
STATUS_MESSAGES = {
    CONVERGED: "converged",
    NOT_CONVERGED: "Newton did not converge",
    DIVERGED: "Newton diverged: no periodic orbit near the starting guess (typically inside "
              "a strong resonance of the forced response)",
    SINGULAR: "Φ − I is singular: a multiplier at +1 (harmonic resonance of the forced "
              "response), no isolated periodic orbit",
    BLEW_UP: "the trajectory left the range of the equations (non-finite values)",
}

# Step-count rule for a monodromy error ≤ 1e-9 (relative to max(1, |Φ|)), measured against
# the same integrator at 3× the steps over Ω ∈ [0.15, 6], α ∈ [0, 1.25] rad (seed model):
# steps over one period = base + per_radian · phase^(9/8) + joint · (1/cos α − 1), where
# phase = π ω_max / Ω is the phase of the fastest mode over a period. The 9/8 power is the
# error of an 8th-order method accumulated over phase/(2π) oscillations.
_STEPS_BASE = 8.0
_STEPS_PER_RADIAN = 1.9
_STEPS_JOINT = 14.0
# Heavy damping: an explicit method needs h·c_max below its stability limit (about 6 for this
# tableau, along the negative real axis) and well below for accuracy: one step per unit of
# π c_max / Ω (c_max from floquet.model_rates, docs/theory.md §14).
_STEPS_DAMPED = 1.0

# Newton gives up when an iterate is this far from the starting guess in any component
# [rad, -] (the orbit would be on another branch, if any) or its residual grew this much.
_NEWTON_REACH = np.pi
_NEWTON_GROWTH = 1e3
_BLOCK_POINTS = 512  # points shot together at most (docs/theory.md §11.6): a block's work
# arrays stay in the cache (a variational step of fig2's model: 15–18 µs per point in blocks of
# 256–1024, 20–27 µs in 2048–4096), and fig2's 20,000 points of a 200 × 100 chart in one
# batch took 3.2 GB


@dataclass(frozen=True)
class ExactSystem:
    """The pieces of Mf, Ω·Cf, Ω²·Kf (docs/theory.md §3) that the equations of §9 need.

    k : free index of θ_2p; J = ∂Y/∂x = J0 + η(Θ) e_Φ0 e_kᵀ.
    force : the force f = Mf a + Cf Y' + Kf Y is needed at the free rows and at Φ_0
        ("extended rows", n + 1 of them); ``force`` maps the inputs [u/Ω², (F(Θ) − τ)/Ω²,
        w/Ω, (Φ_0' − 1)/Ω, a_Φ0, 1/Ω] (length 2n + 4) to them, shape (2n + 4, n + 1). Its
        last row is the drag (Ω·Cf)·1 of the mass-proportional damping at unit absolute speed.
    elastic, viscous : [Kx, 0] and [0, Cx], the constant parts of ∂f/∂[u, w] at the extended
        rows, shape (n + 1, 2n); ``column_*`` (n + 1,) the columns of Φ_0 in Ω²Kf, ΩCf, Mf.
    mass_coupling : m = Mf[free, Φ_0]; Jᵀ Mf J = T0 + η (m e_kᵀ + e_k mᵀ) + η² m_00 e_k e_kᵀ.
    inverse_terms, inverse_constants : that rank-2 update of T0 inverts in closed form
        (Woodbury): (Jᵀ Mf J)⁻¹ = I0 + I1/Δ + I2 β/Δ with β = g01 + 1/η, Δ = a·d − β² for
        ``inverse_constants`` (g01, a, d); ``inverse_terms`` is (I0, I1, I2), (3, n, n).
    omega_max : highest natural frequency at α = 0 (sets the step count).
    damping_rate : largest damping rate c_max at α = 0 (floquet.model_rates; sets it too).
    inverse_terms_m : [I_j; mᵀ I_j] (3, n + 1, n), so that the same weights give M⁻¹ and
        mᵀ M⁻¹ together (:func:`_inverse_mass`).
    reversible : ζ = 0, so the equations are time-reversible.
    """

    model: mdl.Model
    n: int
    k: int
    force: np.ndarray
    elastic: np.ndarray
    viscous: np.ndarray
    column_stiffness: np.ndarray
    column_damping: np.ndarray
    column_mass: np.ndarray
    mass_coupling: np.ndarray
    mass_00: float
    inverse_terms: np.ndarray
    inverse_constants: tuple
    omega_max: float
    reversible: bool
    damping_rate: float = 0.0
    inverse_terms_m: np.ndarray = field(default=None, repr=False)  # [I_j; mᵀ I_j], (3, n + 1, n)


def exact_system(model):
    """Precompute the pieces of docs/theory.md §9 for ``model`` (an :class:`ujstab.model.Model`)."""
    from .resonance import natural_frequencies  # frequencies set the step count

    full = mdl.full_matrices(model)
    p, _ = model.elements
    n = model.n_free
    k = 2 * p - 1
    phi0 = full.phi0
    free = np.r_[1 : 2 * p + 1, 2 * p + 2 : n + 2]  # θ_1..θ_2p, Φ_1..Φ_2q; θ_0 is held
    rows = np.r_[free, phi0]  # extended rows: the free ones, then Φ_0
    mass, damping, stiffness = full.mass, full.damping, full.stiffness
    force = np.vstack([stiffness[np.ix_(rows, free)].T, stiffness[rows, phi0],
                       damping[np.ix_(rows, free)].T, damping[rows, phi0],
                       mass[rows, phi0], damping[rows].sum(axis=1)])
    zeros = np.zeros((n + 1, n))

    # Woodbury: Jᵀ Mf J = T0 + U C Uᵀ, U = [m, e_k], C = [[0, η], [η, η² m_00]].
    m, m00 = mass[free, phi0], float(mass[phi0, phi0])
    t0_inv = np.linalg.inv(mass[np.ix_(free, free)])
    w0, w1 = t0_inv @ m, t0_inv[:, k]
    g00, g01, g11 = m @ w0, w0[k], w1[k]
    a = g00 - m00
    inverse_terms = np.array([t0_inv, -(g11 * np.outer(w0, w0) + a * np.outer(w1, w1)),
                              np.outer(w0, w1) + np.outer(w1, w0)])
    return ExactSystem(model, n, k, force,
                       np.hstack([stiffness[np.ix_(rows, free)], zeros]),
                       np.hstack([zeros, damping[np.ix_(rows, free)]]),
                       stiffness[rows, phi0], damping[rows, phi0], mass[rows, phi0],
                       m, m00, inverse_terms, (float(g01), float(a), float(g11)),
                       float(natural_frequencies(model)[-1]), not model.damped,
                       floquet.model_rates(model)[1],
                       np.concatenate([inverse_terms, (m @ inverse_terms)[:, None]], axis=1))


def _system_for(model, system):
    """``system`` if it was built for ``model``, else a new one."""
    if system is None:
        return exact_system(model)
    if system.model != model:
        raise ValueError("`system` was built for another model; pass exact_system(model)")
    return system


class _Batch:
    """Per-point constants of a batch of operating points, computed once per integration,
    and the work buffers of :func:`_slopes` (docs/theory.md §11.6: the right-hand side is
    a few calls of numpy on the whole batch, so its constant pieces are folded in here)."""

    _ARRAYS = ("alpha", "cos_alpha", "sin2_alpha", "four_sin2", "two_sin2", "one_minus_cos",
               "neg_forces", "terms", "inputs", "coef", "weights")

    def __init__(self, system, omega, alpha, variational=True):
        n, k = system.n, system.k
        self.system = system
        self.alpha = np.asarray(alpha, dtype=float)
        size = len(self.alpha)
        self.cos_alpha = np.cos(self.alpha)
        self.sin2_alpha = np.sin(self.alpha) ** 2
        self.four_sin2, self.two_sin2 = 4.0 * self.sin2_alpha, 2.0 * self.sin2_alpha
        self.one_minus_cos = 1.0 - self.cos_alpha
        io = 1.0 / np.asarray(omega, dtype=float)
        io2 = io**2
        ones = np.ones(size)
        # −f at the extended rows = inputs @ neg_forces, inputs = [u, w, Φ_0 − τ, Φ_0' − 1, a,
        # 1] (the 1/Ω, 1/Ω² of :class:`ExactSystem`'s ``force`` folded into its rows)
        rows = np.r_[0:n, n + 1 : 2 * n + 1, n, 2 * n + 1, 2 * n + 2, 2 * n + 3]
        scale = np.column_stack([np.repeat(io2[:, None], n, 1), np.repeat(io[:, None], n, 1),
                                 io2, io, ones, io])
        self.neg_forces = scale[:, :, None] * -system.force[rows]
        # ∂r/∂[u, w] (n, 2n) = Σ_i coef_i · terms_i, with coef = [1, η, η' c, η'' c², η²,
        # η η' c, η η'' c², η' x''_k, η' (f_Φ0 + m·x'' + 2 η m_00 x''_k)] (:func:`_slopes`)
        self.inputs = np.empty((size, 2 * n + 4))  # buffers: the inputs (last one 1), …
        self.inputs[:, -1] = 1.0
        self.weights = np.empty((size, 3))  # … M⁻¹ = [1, 1/Δ, β/Δ] @ inverse_terms, …
        self.weights[:, 0] = 1.0
        self._heads = {}
        if not variational:  # g alone (no terms, no coefficients)
            self.terms = self.coef = None
            return
        base = io2[:, None, None] * system.elastic + io[:, None, None] * system.viscous
        stiff = io2[:, None] * system.column_stiffness  # the column of θ_2p in Ω²Kf, ΩCf, Mf
        damp = io[:, None] * system.column_damping
        mass = np.broadcast_to(system.column_mass, (size, n + 1))
        terms = np.zeros((size, 9, n, 2 * n))
        terms[:, 0] = -base[:, :n]
        terms[:, 1, k] = -base[:, n]
        # ∂f/∂θ_2p = η stiff + η' c damp + η'' c² mass, ∂f/∂θ_2p' = η damp + 2 η' c mass,
        # and r = −Jᵀ f takes the free rows and η times the row of Φ_0 into row k
        for i, (col_k, col_nk) in enumerate([(stiff, damp), (damp, 2.0 * mass),
                                              (mass, 0.0 * mass)]):
            terms[:, 1 + i, :, k] -= col_k[:, :n]
            terms[:, 1 + i, :, n + k] -= col_nk[:, :n]
            terms[:, 4 + i, k, k] -= col_k[:, n]
            terms[:, 4 + i, k, n + k] -= col_nk[:, n]
        # −(∂M/∂θ_2p) x'' in column k: η' x''_k m, and η' (m·x'' + 2 η m_00 x''_k) in row k,
        # where η(Θ) in Jᵀ adds η' f_Φ0
        terms[:, 7, :, k] = -system.mass_coupling
        terms[:, 8, k, k] = -1.0
        self.terms = terms.reshape(size, 9, 2 * n * n)
        self.coef = np.empty((size, 9))  # … and the coefficients (first one 1)
        self.coef[:, 0] = 1.0

    def head(self, size):
        """The constants of the first ``size`` points (views; itself for the whole batch)."""
        if size == len(self.alpha):
            return self
        if size not in self._heads:
            part = object.__new__(_Batch)
            part.system = self.system
            for name in self._ARRAYS:
                value = getattr(self, name)
                setattr(part, name, None if value is None else value[:size])
            part._heads = {}
            self._heads[size] = part
        return self._heads[size]


def _inverse_mass(system, eta, weights=None, terms=None):
    """(Jᵀ Mf J)⁻¹ at each η, shape (B, n, n), in closed form (see :class:`ExactSystem`):
    I0 + I1/Δ + I2 β/Δ with β = g01 + 1/η, Δ = a·d − β², as [1, 1/Δ, β/Δ] @ (I0, I1, I2),
    one small product per point; ``weights`` (B, 3) is a buffer whose first column is 1.
    ``terms`` (3, r, n) other than (I0, I1, I2) gives the same sum of them instead (rows
    of other matrices linear in the I's, e.g. [I; mᵀ I] for [M⁻¹; mᵀ M⁻¹])."""
    g01, a, d = system.inverse_constants
    terms = system.inverse_terms if terms is None else terms
    if weights is None:
        weights = np.ones((len(eta), 3))
    beta = g01 + 1.0 / eta
    np.divide(1.0, a * d - beta * beta, out=weights[:, 1])
    np.multiply(beta, weights[:, 1], out=weights[:, 2])
    return np.matmul(weights[:, None, :], terms.reshape(3, -1)).reshape(
        (-1,) + terms.shape[1:])


def _each(rows, matrix):
    """rows @ matrix, one product per row: (B, K) @ (K, N) → (B, N).

    A single BLAS product over the whole batch rounds a row differently depending on where
    it falls in the batch (its kernels treat edge rows apart), so a point's orbit would
    depend on which points share its batch. One small product per row does not: every
    point's bits are its own, whatever its batch companions (docs/theory.md §10)."""
    return np.matmul(rows[:, None, :], matrix)[:, 0]


def _slopes(batch, tau, y, out):
    """[g | (∂g/∂z) Z] of docs/theory.md §9 for y = [z | Z], shape (B, 2n, 1 + m), into
    ``out`` (the same shape; m = 0: g alone).

    With Θ = τ + θ_2p, c = 1 + θ_2p', J = ∂Y/∂x = J0 + η e_Φ0 e_kᵀ, the equations are
    M x'' = r with M = Jᵀ Mf J, r = −Jᵀ (Mf a + Cf Y' + Kf Y), a = η'(Θ) c² at Φ_0.
    K·1 = 0 lets Y be replaced by its deviation from τ·1, and Cf Y' = Cf (Y' − 1) + drag.
    Every operation acts on each point alone (elementwise, or one small product per point),
    so a point's bits do not depend on its batch (docs/theory.md §11.6).
    """
    s = batch.system
    n, k = s.n, s.k
    variational = y.shape[2] > 1
    u_k = y[:, k, 0]
    c = 1.0 + y[:, n + k, 0]
    theta = tau + u_k
    sin, cos = np.sin(theta), np.cos(theta)
    # η(Θ) = cos α / D, D = 1 − sin²α sin²Θ (§4), and its derivatives
    sin_sin = sin * sin
    d = 1.0 - batch.sin2_alpha * sin_sin
    sin_cos = sin * cos
    e = batch.two_sin2 * sin_cos  # −D'
    eta = batch.cos_alpha / d
    ratio = e / d
    eta1 = eta * ratio
    # η'' = η (2 (D'/D)² − D''/D), D'' = −2 sin²α cos 2Θ = 4 sin²α sin²Θ − 2 sin²α
    eta2 = eta * (2.0 * ratio * ratio - (batch.four_sin2 * sin_sin - batch.two_sin2) / d)
    cc = c * c
    inputs = batch.inputs
    inputs[:, : 2 * n] = y[:, :, 0]
    # Φ_0 − τ = F(Θ) − τ (§4, continuous branch)
    inputs[:, 2 * n] = u_k + np.arctan(-batch.one_minus_cos * sin_cos
                                       / (1.0 - batch.one_minus_cos * sin_sin))
    inputs[:, 2 * n + 1] = eta * c - 1.0  # Φ_0' − 1
    np.multiply(eta1, cc, out=inputs[:, 2 * n + 2])  # a at Φ_0
    force = _each(inputs, batch.neg_forces)  # −f at the extended rows (free, then Φ_0)
    rhs = force[:, :n]
    rhs[:, k] += eta * force[:, n]  # r = −Jᵀ f
    # [M⁻¹; mᵀ M⁻¹] (n + 1, n), so that one product gives x'' and m·x''
    mass_inv = _inverse_mass(s, eta, batch.weights, s.inverse_terms_m)
    accel_m = np.matmul(mass_inv, rhs[:, :, None])[:, :, 0]
    accel = accel_m[:, :n]
    out[:, :n] = y[:, n:]
    out[:, n:, 0] = accel
    if not variational:
        return out

    # ∂r/∂[u, w] = −Jᵀ ∂f/∂[u, w] − η' f_Φ0 e_k e_kᵀ (from η(Θ) in Jᵀ), with ∂f/∂[u, w] its
    # constant part plus the columns of θ_2p and θ_2p'; and ∂(M⁻¹ r)/∂θ_2p also has
    # −M⁻¹ (∂M/∂θ_2p) x'', ∂M/∂θ_2p = η' (m e_kᵀ + e_k mᵀ + 2 η m_00 e_k e_kᵀ)
    coef = batch.coef
    coef[:, 1] = eta
    np.multiply(eta1, c, out=coef[:, 2])
    np.multiply(eta2, cc, out=coef[:, 3])
    np.multiply(coef[:, 1:4], eta[:, None], out=coef[:, 4:7])
    accel_k = accel[:, k]
    np.multiply(eta1, accel_k, out=coef[:, 7])
    np.multiply(eta1, accel_m[:, n] - force[:, n] + (2.0 * s.mass_00) * eta * accel_k,
                out=coef[:, 8])
    jacobian = np.matmul(coef[:, None, :], batch.terms).reshape(-1, n, 2 * n)
    out[:, n:, 1:] = (mass_inv[:, :n] @ jacobian) @ y[:, :, 1:]
    return out


def _derivatives(batch, tau, state, variations=None):
    """g(τ, z) of docs/theory.md §9 and, with ``variations`` Z (B, 2n, m), also (∂g/∂z) Z
    (:func:`_slopes`)."""
    y = state[:, :, None] if variations is None else \
        np.concatenate([state[:, :, None], variations], axis=2)
    out = _slopes(batch, tau, y, np.empty_like(y))
    return out[:, :, 0], (None if variations is None else out[:, :, 1:])


def right_hand_side(system, tau, state, omega, alpha, jacobian=False):
    """z' = g(τ, z) of docs/theory.md §9 for a batch of states, optionally with ∂g/∂z.

    system : :class:`ExactSystem` of the model.
    tau : dimensionless time τ, shape (B,). [-]
    state : z = [θ, ψ, θ', ψ'] with ψ = Φ − τ, shape (B, 2n). [rad, -]
    omega, alpha : speed Ω [-] and joint angle α [rad] of each state, shape (B,).
    Returns g, shape (B, 2n), and with ``jacobian`` also ∂g/∂z, shape (B, 2n, 2n).
    """
    batch = _Batch(system, omega, alpha)
    tau = np.broadcast_to(np.asarray(tau, dtype=float), batch.alpha.shape)
    d = 2 * system.n
    eye = np.broadcast_to(np.eye(d), (len(tau), d, d)) if jacobian else None
    g, jac = _derivatives(batch, tau, np.asarray(state, dtype=float), eye)
    return (g, jac) if jacobian else g


def kinematic_state(model, alpha):
    """The rigid kinematic motion at τ = 0 in §9's coordinates: θ = 0, Φ = F(0) = 0,
    θ' = 0, Φ' = η(0) = cos α. Shape (2n,) for scalar α, else (B, 2n)."""
    alpha = np.asarray(alpha, dtype=float)
    p, _ = model.elements
    n = model.n_free
    out = np.zeros(alpha.shape + (2 * n,))
    out[..., n + 2 * p :] = np.cos(alpha)[..., None]
    return out


def _speed_offset(n_free, p):
    """§9 state minus the module's deviation state at τ = 0 (+1 on shaft 2's speeds)."""
    offset = np.zeros(2 * n_free)
    offset[n_free + 2 * p :] = 1.0
    return offset


def step_count(omega, alpha, omega_max, resolution=DEFAULT_RESOLUTION, damping_rate=0.0):
    """Runge–Kutta steps over one period for the points (Ω, α), on a coarse ladder.

    omega : dimensionless input speed Ω, scalar or array. [-]
    alpha : joint angle, same shape. [rad]
    omega_max : highest natural frequency of the model at α = 0. [-]
    resolution : multiplies the count; the error falls roughly as resolution⁻⁸.
    damping_rate : c_max of :func:`ujstab.floquet.model_rates` (0 without damping). [-]
    Returns whole numbers from the ladder 16, 20, 24, 28, 32, 40, 48, 56, 64, 80, … (four
    per octave, so a batch of points falls into few groups; all even, so half periods work).
    """
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        phase = np.pi * omega_max / np.asarray(omega, dtype=float)
        raw = resolution * (_STEPS_BASE + _STEPS_PER_RADIAN * phase ** (9.0 / 8.0)
                            + _STEPS_JOINT * (1.0 / np.cos(alpha) - 1.0)
                            + _STEPS_DAMPED * np.pi * damping_rate / np.asarray(omega, float))
    if np.any(~(raw <= floquet.MAX_STEPS)):  # also catches inf/NaN from Ω → 0
        raise floquet.SolverRangeError(
            f"Ω = {float(np.min(omega)):g} at α = {float(np.max(alpha)):g} rad needs more than "
            f"{floquet.MAX_STEPS} Runge–Kutta steps per period for the exact orbit: Ω is too "
            "small, or α too close to π/2, for this model")
    raw = np.maximum(raw, 16.0)
    quantum = 2.0 ** (np.floor(np.log2(raw)) - 2.0)
    return (quantum * np.ceil(raw / quantum)).astype(int)


def _integrate(system, state, omega, alpha, mesh, variational=False, record=False,
               steps=None):
    """March z (and Z with Z' = (∂g/∂z) Z, Z(0) = I) over ``mesh`` with the RK8 tableau.

    state : (B, 2n) deviation states at mesh[:, 0]; mesh : (B, S + 1) times τ.
    steps : (B,) steps of each point's own mesh, mesh[b, :steps[b] + 1] (default S for all;
        the entries after a point's own end are never read). Points of different step
        counts march together, so the numpy calls of a step are shared by all the points
        that still have one to go (docs/theory.md §11.6).
    Returns ``(z_end, Z_end or None, path or None)``; path has shape (B, S + 1, 2n), a
    point's entries after its own end unset.
    """
    size, d = state.shape
    total = mesh.shape[1] - 1
    steps = np.full(size, total) if steps is None else np.asarray(steps)
    # The points march in decreasing step count, so those with a step to go are a leading
    # slice of the batch (views, no copies); the order is undone at the end.
    order = np.argsort(-steps, kind="stable")
    ordered = np.all(order == np.arange(size))
    if not ordered:
        state, omega, alpha = state[order], np.asarray(omega)[order], np.asarray(alpha)[order]
        mesh, steps = mesh[order], steps[order]
    going = np.searchsorted(-steps, -np.arange(total), side="left")  # points with step i to go
    batch = _Batch(system, omega, alpha, variational)
    width = 1 + d if variational else 1  # columns [z, Z] marched together
    y = np.zeros((size, d, width))
    y[:, :, 0] = state
    if variational:
        y[:, :, 1:] = np.eye(d)
    stages = len(_RK_B)
    # slopes[b, j] is stage j's slope of point b: the stages of a point are combined by one
    # product per point (as in _each), so its bits do not depend on the batch
    slopes = np.empty((size, stages, d, width))
    flat = slopes.reshape(size, stages, d * width)  # a view: the products below read it
    path = np.empty((size, total + 1, d)) if record else None
    if record:
        path[:, 0] = state
    marching = -1
    for i in range(total):
        if going[i] != marching:
            marching = int(going[i])
            part = batch.head(marching)
            y_part, slopes_part, flat_part = y[:marching], slopes[:marching], flat[:marching]
        t0 = mesh[:marching, i]
        h = mesh[:marching, i + 1] - t0
        times = t0[:, None] + h[:, None] * _RK_C
        weights = h[:, None, None] * _RK_A  # the stages' weights h·a_jl of each point
        for j in range(stages):
            yj = y_part if j == 0 else y_part + np.matmul(
                weights[:, j : j + 1, :j], flat_part[:, :j]).reshape(y_part.shape)
            _slopes(part, times[:, j], yj, slopes_part[:, j])
        y_part += np.matmul((h[:, None] * _RK_B)[:, None], flat_part).reshape(y_part.shape)
        if record:
            path[:marching, i + 1] = y_part[:, :, 0]
    if not ordered:
        back = np.argsort(order)
        y = y[back]
        path = path[back] if record else None
    return y[:, :, 0], (y[:, :, 1:] if variational else None), path


@dataclass(frozen=True)
class OrbitResult:
    """The periodic orbit of docs/theory.md §9 at one operating point and its Floquet multipliers.

    omega, alpha : the point (Ω [-], α [rad]).
    success : True where Newton converged (``residual <= residual_tolerance``).
    status : 0 converged, 1 not converged in ``max_iterations``, 2 diverged, 3 Φ − I singular,
        4 non-finite trajectory (see :data:`STATUS_MESSAGES`).
    message : one line saying what happened, and why where it failed.
    residual : max |P(z0)| at the last iterate, P(z0) = z(π) − s − z0 (§10); for undamped
        models from the half-period map by time reversal, exact to first order. [rad, -]
    iterations : integrations of the period done (Newton steps + 1); half periods for
        undamped models, which shoot for the time-symmetric orbit.
    initial_state : z0 = [x; x'] in §9's coordinates at τ = 0, shape (2n,); the last iterate
        where it failed (a usable guess for a neighbouring point only if ``success``).
    multipliers : complex (2n,) sorted by decreasing modulus; NaN where failed. [-]
    rho_max : largest modulus, NaN where failed. [-]
    stable : ``rho_max <= 1 + tolerance``; None where failed (no verdict).
    zone : "harmonic", "subharmonic", "combination" or "" (as :func:`ujstab.floquet.classify`).
    peak_twist : (shaft 1, shaft 2) peak of |θ_2p − θ_0| and |Φ_2q − Φ_0| over the orbit,
        located between the integrator's steps (docs/theory.md §11). [rad]
    peak_speed_fluctuation : peak |Φ_2q' − 1| of the free end of shaft 2 over the orbit. [-]
    monodromy : Φ of the variational equation about the orbit, (2n, 2n); NaN where failed.
    tolerance : the verdict's tolerance on max|ρ| − 1. [-]
    steps : Runge–Kutta steps per period (0 for the dop853 method).
    torque1 : peak torque of shaft 1 at the joint over the orbit, from the strain of its last
        element there (docs/theory.md §11); NaN where failed. [k1·rad]
    """

    omega: float
    alpha: float
    success: bool
    status: int
    message: str
    residual: float
    iterations: int
    initial_state: np.ndarray = field(repr=False)
    multipliers: np.ndarray = field(repr=False)
    rho_max: float
    stable: bool | None
    zone: str
    peak_twist: tuple
    peak_speed_fluctuation: float
    tolerance: float
    steps: int
    monodromy: np.ndarray = field(repr=False)
    torque1: float = float("nan")


def orbit_signals(model, alpha, tau, x):
    """(θ_2p − θ_0, Φ_2q − Φ_0, T1/k1) along deviation coordinates x (..., T, n) (ψ = Φ − τ)
    at times tau (..., T); alpha broadcasts against the leading axes. [rad, rad, k1·rad]"""
    from .forced import torque_vector

    p, _ = model.elements
    k = 2 * p - 1
    angle0 = mdl.output_angle(tau + x[..., k], np.asarray(alpha, dtype=float)[..., None]) - tau
    return np.stack([x[..., k], x[..., -1] - angle0, x @ torque_vector(model)], axis=-1)


def _orbit_peaks(system, omega, alpha, tau, path, half=False):
    """Peaks of |twist1|, |twist2| and |torque1| over one period of orbits (omega, alpha (B,),
    tau (B, T + 1), path (B, T + 1, 2n) in deviation coordinates), located between steps by
    quintic Hermite interpolation with x'' from the equations of motion
    (:func:`ujstab.forced.refined_peaks`); (B, 3). Each orbit's peaks are its own bits,
    whatever orbits share the call. With ``half`` the paths are symmetric orbits', whose
    second half mirrors the first (x odd about π/2, docs/theory.md §10.2): the extremes are
    searched over the first half only, so that the second candidate is not the first one's
    mirror image."""
    from . import forced

    n = system.n
    model = system.model
    omega, alpha = np.asarray(omega, dtype=float), np.asarray(alpha, dtype=float)
    if half:
        tau, path = tau[:, : (tau.shape[1] + 1) // 2], path[:, : (tau.shape[1] + 1) // 2]
    nodes, times = forced.peak_brackets(tau, orbit_signals(model, alpha, tau, path[..., :n]),
                                        half=half)
    size = len(alpha)
    states = path[np.arange(size)[:, None, None], nodes].reshape(-1, 2 * n)
    each = nodes[0].size  # bracket points per orbit
    batch = _Batch(system, np.repeat(omega, each), np.repeat(alpha, each), variational=False)
    g, _ = _derivatives(batch, times.ravel(), states)
    shape = nodes.shape + (n,)
    return forced.refined_peaks(
        lambda t, x, a: orbit_signals(model, a[:, None], t, x), times,
        states[:, :n].reshape(shape), states[:, n:].reshape(shape), g[:, n:].reshape(shape),
        alpha)


def _twists(model, alpha, tau, path):
    """Twist of shaft 1 (θ_2p), of shaft 2 (Φ_2q − Φ_0) and output speed fluctuation Φ_2q' − 1
    along deviation-state paths of shape (..., T, 2n) at times ``tau`` (..., T)."""
    p, _ = model.elements
    n = model.n_free
    theta_end = path[..., 2 * p - 1]
    angle0 = mdl.output_angle(tau + theta_end, np.asarray(alpha)[..., None]) - tau
    return theta_end, path[..., n - 1] - angle0, path[..., 2 * n - 1]


class _Shot(NamedTuple):
    """What shooting at one point produced (deviation coordinates; path None where failed)."""

    start: np.ndarray  # last iterate z0
    status: int
    residual: float
    iterations: int
    monodromy: np.ndarray | None
    tau: np.ndarray | None  # the orbit over one period: times (T,) and states (T, 2n)
    path: np.ndarray | None
    restarted: bool = False  # the given guess failed; this is the kinematic start's outcome
    symmetric: bool = False  # the path's second half mirrors its first (undamped, §10.2)


class _Newton:
    """Bookkeeping of a batch of Newton iterations (one row per operating point)."""

    def __init__(self, batch, d):
        self.status = np.full(batch, -1)  # −1: still iterating
        self.residual = np.full(batch, np.inf)
        self.first_residual = np.full(batch, np.inf)
        self.iterations = np.zeros(batch, dtype=int)
        self.monodromy = np.full((batch, d, d), np.nan)
        self.path = [None] * batch
        self.path_tau = [None] * batch


def periodic_orbits(model, omegas, alphas, guesses=None, tolerance=floquet.DEFAULT_TOLERANCE,
                    residual_tolerance=DEFAULT_RESIDUAL, max_iterations=DEFAULT_MAX_ITERATIONS,
                    resolution=DEFAULT_RESOLUTION, method="rk8", system=None, fallback=True):
    """Shoot for the periodic orbits of docs/theory.md §9 at a batch of points (§10).

    model : :class:`ujstab.model.Model`.
    omegas, alphas : speeds Ω [-] and joint angles α [rad], broadcast to a common shape (B,).
    guesses : starting states z0 in §9's coordinates at τ = 0, shape (B, 2n), e.g. the
        ``initial_state`` of converged orbits at the previous Ω; rows of NaN (or None for
        all) start from the kinematic motion.
    tolerance : unstable where max|ρ| > 1 + tolerance. [-]
    residual_tolerance : Newton stops once max |P(z0)| is at most this. [rad, -]
    max_iterations : Newton steps before giving up, one for all points or one per point
        (shape (B,)).
    resolution : multiplies the step count of :func:`step_count`.
    method : "rk8" (fixed steps, batched) or "dop853" (adaptive reference, one point at a time).
    system : a precomputed :func:`exact_system` of ``model`` (saves work across calls).
    fallback : where Newton fails from a given guess, try again from the kinematic motion
        (``iterations`` then counts both attempts).
    Returns a list of :class:`OrbitResult`, one per point, in order.
    """
    omegas, alphas = np.broadcast_arrays(np.atleast_1d(np.asarray(omegas, dtype=float)),
                                         np.atleast_1d(np.asarray(alphas, dtype=float)))
    omegas, alphas = omegas.ravel().copy(), alphas.ravel().copy()
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if np.any(~(omegas > 0)) or np.any(~((alphas >= 0) & (alphas < np.pi / 2))):
        raise ValueError("every Ω must be > 0 and every α must satisfy 0 ≤ α < π/2")
    system = _system_for(model, system)
    n = model.n_free
    p, _ = model.elements
    offset = _speed_offset(n, p)
    kinematic = kinematic_state(model, alphas) - offset  # deviation coordinates
    start = kinematic.copy()
    usable = np.zeros(len(omegas), dtype=bool)
    if guesses is not None:
        guesses = np.asarray(guesses, dtype=float).reshape(len(omegas), 2 * n)
        usable = np.all(np.isfinite(guesses), axis=1)
        start[usable] = guesses[usable] - offset

    limits = np.broadcast_to(np.asarray(max_iterations, dtype=int), omegas.shape)

    def shoot(where, starts):
        if method == "dop853":
            return [_shoot_dop853(system, starts[i], omegas[i], alphas[i], residual_tolerance,
                                  int(limits[i])) for i in where], np.zeros(len(where), int)
        return _shoot_rk8(system, starts[where], omegas[where], alphas[where],
                          residual_tolerance, limits[where], resolution)

    found, steps = shoot(np.arange(len(omegas)), start)
    retry = np.flatnonzero(usable & np.array([f.status != CONVERGED for f in found]))
    if fallback and len(retry):
        again, _ = shoot(retry, kinematic)
        for i, shot in zip(retry, again):
            found[i] = shot._replace(iterations=shot.iterations + found[i].iterations,
                                     restarted=True)
    # the peaks of the converged orbits, those of equal path lengths in one call
    peaks = [None] * len(found)
    lengths = {}
    for i, shot in enumerate(found):
        if shot.status == CONVERGED:
            lengths.setdefault((len(shot.tau), shot.symmetric), []).append(i)
    for (_, symmetric), where in lengths.items():
        values = _orbit_peaks(system, omegas[where], alphas[where],
                              np.array([found[i].tau for i in where]),
                              np.array([found[i].path for i in where]), half=symmetric)
        for i, value in zip(where, values):
            peaks[i] = value
    return [_result(system, omegas[i], alphas[i], shot.start + offset, shot, tolerance,
                    int(steps[i]), peaks[i]) for i, shot in enumerate(found)]


def periodic_orbit(model, omega, alpha, guess=None, **options):
    """The periodic orbit at one point (Ω [-], α [rad]): an :class:`OrbitResult`.

    ``guess`` is a starting state in §9's coordinates at τ = 0 (default: kinematic motion);
    other options as :func:`periodic_orbits`.
    """
    guesses = None if guess is None else np.asarray(guess, dtype=float)[None]
    return periodic_orbits(model, [omega], [alpha], guesses, **options)[0]


def _result(system, omega, alpha, z0, shot, tolerance, steps, peaks=None):
    """The OrbitResult of a shot; ``peaks`` (twist1, twist2, torque1) where it converged
    (:func:`_orbit_peaks`)."""
    model = system.model
    status, residual, iterations, monodromy = shot.status, shot.residual, shot.iterations, \
        shot.monodromy
    d = 2 * model.n_free
    success = status == CONVERGED
    message = STATUS_MESSAGES[status]
    steps_done = f"{iterations - 1} Newton steps" if not shot.restarted else \
        f"{iterations} integrations, restarted from the kinematic motion after the guess failed"
    if status == NOT_CONVERGED:
        message += f" in {steps_done} (residual {residual:.1e})"
    if success:
        rho = floquet.sorted_multipliers(monodromy)
        stable, zone = floquet.classify(rho, tolerance)
        stable = bool(stable)
        _, _, speed = _twists(model, alpha, shot.tau, shot.path)
        twist1, twist2, torque1 = peaks
        peaks = (float(twist1), float(twist2))
        peak_speed = float(np.max(np.abs(speed)))
        message += f" in {steps_done} (residual {residual:.1e})"
    else:
        rho = np.full(d, np.nan + 1j * np.nan)
        stable, zone, peaks, peak_speed, torque1 = None, "", (np.nan, np.nan), np.nan, np.nan
        monodromy = np.full((d, d), np.nan)
    return OrbitResult(float(omega), float(alpha), bool(success), int(status), message,
                       float(residual), int(iterations), z0, rho,
                       float(abs(rho[0])) if success else np.nan, stable, zone, peaks,
                       peak_speed, float(tolerance), steps, monodromy, float(torque1))


def _newton_step(matrix, residual):
    """Solve matrix Δ = −residual for a batch; NaN rows where the matrix is singular."""
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(matrix)
        ok = np.isfinite(cond) & (cond < 1e13)
        delta = np.full(residual.shape, np.nan)
        if np.any(ok):
            delta[ok] = -np.linalg.solve(matrix[ok], residual[ok][:, :, None])[:, :, 0]
    return delta, ok


def _shoot_rk8(system, start, omegas, alphas, residual_tolerance, limits, resolution):
    """Batched Newton with the fixed-step integrator, at most ``limits`` (B,) Newton steps
    per point; returns ([_Shot], steps per period)."""
    n = system.n
    d = 2 * n
    batch = len(omegas)
    steps = step_count(omegas, alphas, system.omega_max, resolution, system.damping_rate)
    symmetric = system.reversible
    z0 = start.copy()
    if symmetric:
        z0[:, :n] = 0.0  # symmetric orbits have x(0) = 0
        start = z0.copy()
    book = _Newton(batch, d)
    # In blocks of at most _BLOCK_POINTS points of neighbouring step counts: a point's bits
    # are its own in any batch, and a block's work arrays stay within the cache
    order = np.argsort(-steps, kind="stable")
    for first in range(0, batch, _BLOCK_POINTS):
        block = order[first : first + _BLOCK_POINTS]
        part = _Newton(len(block), d)
        z_part = z0[block]
        _newton_group(system, z_part, omegas[block], alphas[block], steps[block], symmetric,
                      start[block], part, residual_tolerance, limits[block])
        z0[block] = z_part
        for name in ("status", "residual", "iterations", "monodromy"):
            getattr(book, name)[block] = getattr(part, name)
        for j, i in enumerate(block):
            book.path[i], book.path_tau[i] = part.path[j], part.path_tau[j]
    found = [_Shot(z0[i], int(book.status[i]), float(book.residual[i]), int(book.iterations[i]),
                   book.monodromy[i], book.path_tau[i], book.path[i], symmetric=symmetric)
             for i in range(batch)]
    return found, steps


def _newton_group(system, z0, omegas, alphas, steps, symmetric, start, book,
                  residual_tolerance, limits):
    """Newton iterations for all points, whatever their step counts ``steps`` (per period),
    at most ``limits`` (B,) Newton steps each: they march together, in decreasing step count
    (updates z0, book)."""
    n = system.n
    d = 2 * n
    stop = mdl.PERIOD / 2 if symmetric else mdl.PERIOD
    own = steps // 2 if symmetric else steps  # steps of each point's mesh
    group = np.argsort(-own, kind="stable")
    mesh_all = np.full((len(group), int(own.max()) + 1), np.nan)
    for count in np.unique(own):
        where = np.flatnonzero(own[group] == count)
        mesh_all[where, : count + 1] = floquet.step_mesh(alphas[group[where]], int(count), stop)
    active = np.arange(len(group))
    eye = np.eye(d)
    r = floquet.reversal(n)  # the same R = diag(I, −I) for the variational equation
    for iteration in range(int(limits.max()) + 1):
        idx = group[active]
        mesh = mesh_all[active]
        counts = own[idx]
        mesh = mesh[:, : counts[0] + 1]
        with np.errstate(all="ignore"):
            z_end, big, path = _integrate(system, z0[idx], omegas[idx], alphas[idx], mesh,
                                          variational=True, record=True, steps=counts)
        book.iterations[idx] += 1
        finite = np.all(np.isfinite(z_end), axis=1) & np.all(np.isfinite(big), axis=(1, 2))
        if symmetric:
            # Unknowns x'(0); conditions x(π/2) = 0. Full-period residual to first order in
            # x(π/2): z(π) = −R φ_h⁻¹(−R z(π/2)), so P = 2 R Z_h⁻¹ [x(π/2); 0].
            with np.errstate(all="ignore"):
                half = np.where(finite[:, None, None], big, eye)
                inverse = np.linalg.inv(half)
                jump = np.zeros_like(z_end)
                jump[:, :n] = np.where(finite[:, None], z_end[:, :n], 0.0)
                residual_vec = 2.0 * np.diagonal(r) * (inverse @ jump[:, :, None])[:, :, 0]
                monodromy = r @ inverse @ r @ half
            newton_matrix = big[:, :n, n:]
            newton_residual = z_end[:, :n]
        else:
            residual_vec = z_end - z0[idx]
            monodromy = big
            newton_matrix = big - eye
            newton_residual = residual_vec
        residual = np.where(finite, np.max(np.abs(residual_vec), axis=1), np.inf)
        book.residual[idx] = residual

        if iteration == 0:
            book.first_residual[idx] = residual
        done = finite & (residual <= residual_tolerance)
        for a in np.flatnonzero(done):
            i = idx[a]
            book.status[i] = CONVERGED
            book.monodromy[i] = monodromy[a]
            end = counts[a] + 1
            book.path_tau[i], book.path[i] = _full_period_path(mesh[a, :end], path[a, :end],
                                                               symmetric, n)
        book.status[idx[~finite]] = BLEW_UP
        growing = finite & (residual > _NEWTON_GROWTH * book.first_residual[idx])
        book.status[idx[growing]] = DIVERGED
        keep = finite & ~done & ~growing
        last = keep & (limits[idx] <= iteration)
        book.status[idx[last]] = NOT_CONVERGED
        keep &= ~last
        if not keep.any():
            return
        moving = idx[keep]
        delta, ok = _newton_step(newton_matrix[keep], newton_residual[keep])
        book.status[moving[~ok]] = SINGULAR
        new = z0[moving].copy()
        if symmetric:
            new[:, n:] += np.where(ok[:, None], delta, 0.0)
        else:
            new += np.where(ok[:, None], delta, 0.0)
        far = ok & (np.max(np.abs(new - start[moving]), axis=1) > _NEWTON_REACH)
        book.status[moving[far]] = DIVERGED
        step = ok & ~far
        z0[moving[step]] = new[step]
        active = active[keep][step]
        if len(active) == 0:
            return


def _full_period_path(mesh, path, symmetric, n):
    """The orbit over one whole period from its recorded half (x odd, x' even in τ)."""
    if not symmetric:
        return mesh, path
    # By periodicity and symmetry x(π − τ) = x(−τ) = −x(τ) and x'(π − τ) = x'(τ).
    mirrored = path[-2::-1].copy()
    mirrored[:, :n] *= -1.0
    return np.concatenate([mesh, mdl.PERIOD - mesh[-2::-1]]), np.concatenate([path, mirrored])


def _shoot_dop853(system, start, omega, alpha, residual_tolerance, max_iterations):
    """Reference shooting on the full period with scipy's DOP853 (rtol = atol = 1e-12)."""
    n = system.n
    d = 2 * n
    om, al = np.array([omega]), np.array([alpha])

    def rhs(tau, y):
        g, jac = right_hand_side(system, np.array([tau]), y[None, :d], om, al, True)
        return np.concatenate([g[0], (jac[0] @ y[d:].reshape(d, d)).ravel()])

    z0 = start.copy()
    status, residual = NOT_CONVERGED, np.inf
    for iteration in range(max_iterations + 1):
        with np.errstate(all="ignore"):
            sol = solve_ivp(rhs, (0.0, mdl.PERIOD), np.concatenate([z0, np.eye(d).ravel()]),
                            method="DOP853", rtol=1e-12, atol=1e-12, dense_output=False)
        if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
            status = BLEW_UP
            break
        monodromy = sol.y[d:, -1].reshape(d, d)
        residual_vec = sol.y[:d, -1] - z0
        residual = float(np.max(np.abs(residual_vec)))
        if residual <= residual_tolerance:
            return _Shot(z0, CONVERGED, residual, iteration + 1, monodromy, sol.t, sol.y[:d].T)
        if iteration == max_iterations:
            break
        if iteration == 0:
            first_residual = residual
        elif residual > _NEWTON_GROWTH * first_residual:
            status = DIVERGED
            break
        delta, ok = _newton_step((monodromy - np.eye(d))[None], residual_vec[None])
        if not ok[0]:
            status = SINGULAR
            break
        if np.max(np.abs(z0 + delta[0] - start)) > _NEWTON_REACH:
            status = DIVERGED
            break
        z0 = z0 + delta[0]
    return _Shot(z0, status, residual, iteration + 1, None, None, None)


@dataclass(frozen=True)
class Simulation:
    """Time history of the exact equations (docs/theory.md §9) from a perturbed start.

    omega, alpha : the point (Ω [-], α [rad]).
    success, message : False with the reason where the motion left the range of the
        equations (non-finite values), the history then stops there.
    tau : times, shape (T,), ``steps`` per period of π. [-]
    state : z = [x; x'] in §9's coordinates (Φ absolute), shape (T, 2n). [rad, -]
    twist : (T, 2) twist of shaft 1 (θ_2p − θ_0) and of shaft 2 (Φ_2q − Φ_0). [rad]
    speed_fluctuation : (T,) Φ_2q' − 1, the free end of shaft 2 relative to the input. [-]
    orbit : the :class:`OrbitResult` at this point (its multipliers predict the growth).
    orbit_twist, orbit_speed_fluctuation : the same signals along the periodic orbit at the
        same times (NaN where no orbit was found).
    deviation : max-norm distance of z(τ) from the orbit, shape (T,); NaN without an orbit.
    """

    omega: float
    alpha: float
    success: bool
    message: str
    steps: int
    tau: np.ndarray = field(repr=False)
    state: np.ndarray = field(repr=False)
    twist: np.ndarray = field(repr=False)
    speed_fluctuation: np.ndarray = field(repr=False)
    orbit: OrbitResult = field(repr=False)
    orbit_twist: np.ndarray = field(repr=False)
    orbit_speed_fluctuation: np.ndarray = field(repr=False)
    deviation: np.ndarray = field(repr=False)

    @property
    def revolutions(self):
        """Revolutions of the input shaft, τ/(2π), shape (T,). [-]"""
        return self.tau / (2.0 * np.pi)

    def strobe_deviation(self):
        """Distance from the orbit at the end of each period (τ = kπ), shape (periods + 1,)."""
        return self.deviation[:: self.steps]

    def growth_per_period(self, skip=None):
        """Measured growth of the distance from the orbit per period: exp of the least-squares
        slope of log(deviation) at τ = kπ over periods k ≥ ``skip`` (default: a third of them,
        once the dominant Floquet mode has taken over). Compare with ``orbit.rho_max``. NaN
        with fewer than :data:`MIN_GROWTH_PERIODS` periods: the transient of the other Floquet
        modes then dominates (1 period of the seed at Ω = 2.55, α = 0.8 gives 2.08 against
        the exact 1.181). [-]"""
        return self.growth_estimate(skip)[0]

    def growth_estimate(self, skip=None):
        """(growth, spread): :meth:`growth_per_period` and the factor exp(s) of one standard
        error s of the fitted slope (growth ÷ spread … growth × spread is a ±1σ band; 1.0
        where the fit is exact, NaN where no estimate is possible). [-]"""
        strobe = self.strobe_deviation()
        k = np.arange(len(strobe))
        skip = len(strobe) // 3 if skip is None else skip
        use = (k >= skip) & np.isfinite(strobe) & (strobe > 0)
        if len(strobe) - 1 < MIN_GROWTH_PERIODS or use.sum() < 3:
            return np.nan, np.nan
        x, y = k[use], np.log(strobe[use])
        slope, intercept = np.polyfit(x, y, 1)
        residual = y - (slope * x + intercept)
        se = np.sqrt(np.sum(residual**2) / (len(x) - 2) / np.sum((x - x.mean()) ** 2))
        return float(np.exp(slope)), float(np.exp(se))


def simulate(model, omega, alpha, periods=30, perturbation=1e-3, initial=None, orbit=None,
             resolution=DEFAULT_RESOLUTION, system=None):
    """Integrate the exact equations of docs/theory.md §9 over ``periods`` periods of π.

    model : :class:`ujstab.model.Model`; omega : Ω [-]; alpha : α [rad].
    periods : number of periods π of τ (two per revolution of the input shaft).
    perturbation : added to the start state: a number is added to every free angle [rad] and
        speed [-]; an array of shape (2n,) is added as it is (e.g. a Floquet eigenvector).
    initial : start state in §9's coordinates at τ = 0 (default: the kinematic motion).
    orbit : the :class:`OrbitResult` at this point if already known (else it is computed).
    resolution : multiplies the step count of :func:`step_count` (the same steps as the orbit).
    Returns a :class:`Simulation`; its ``deviation`` from the orbit is what grows as
    max|ρ|^(τ/π) inside a tongue.
    """
    if not (np.isfinite(omega) and omega > 0 and np.isfinite(alpha) and 0 <= alpha < np.pi / 2):
        raise ValueError("Ω must be > 0 and α must satisfy 0 ≤ α < π/2")
    if int(periods) != periods or periods < 1:
        raise ValueError(f"periods must be a whole number ≥ 1, got {periods}")
    periods = int(periods)
    system = _system_for(model, system)
    n = model.n_free
    p, _ = model.elements
    offset = _speed_offset(n, p)
    if orbit is None:
        orbit = periodic_orbit(model, omega, alpha, resolution=resolution, system=system)
    start = kinematic_state(model, alpha) if initial is None else np.asarray(initial, float)
    start = start + np.broadcast_to(np.asarray(perturbation, dtype=float), start.shape) - offset
    steps = int(step_count(omega, alpha, system.omega_max, resolution, system.damping_rate))
    mesh = floquet.step_mesh(np.array([alpha]), steps, mdl.PERIOD)[0]

    # March the perturbed start and the orbit together, one period at a time.
    states = start[None] if not orbit.success else np.stack([start, orbit.initial_state - offset])
    batch = len(states)
    tau = np.concatenate([k * mdl.PERIOD + mesh[:-1] for k in range(periods)]
                         + [[periods * mdl.PERIOD]])
    history = np.full((batch, len(tau), 2 * n), np.nan)
    history[:, 0] = states
    success = True
    message = f"integrated {periods} period{'s' if periods != 1 else ''} with {steps} steps each"
    for k in range(periods):
        with np.errstate(all="ignore"):
            states, _, path = _integrate(system, states, np.full(batch, float(omega)),
                                         np.full(batch, float(alpha)), mesh[None].repeat(batch, 0),
                                         record=True)
        if not np.all(np.isfinite(path)):
            success = False
            message = f"the motion left the range of the equations in period {k + 1}"
            break
        history[:, k * steps + 1 : (k + 1) * steps + 1] = path[:, 1:]

    twist1, twist2, speed = _twists(model, alpha, tau % mdl.PERIOD, history)
    twist = np.stack([twist1, twist2], axis=-1)
    absolute = history[0] + offset
    absolute[:, 2 * p : n] += tau[:, None]  # ψ = Φ − τ → Φ
    nan = np.full(len(tau), np.nan)
    if orbit.success:
        orbit_twist, orbit_speed = twist[1], speed[1]
        deviation = np.max(np.abs(history[0] - history[1]), axis=1)
    else:
        orbit_twist, orbit_speed, deviation = np.stack([nan, nan], axis=-1), nan, nan
    return Simulation(float(omega), float(alpha), success, message, steps, tau, absolute,
                      twist[0], speed[0], orbit, orbit_twist, orbit_speed, deviation)
