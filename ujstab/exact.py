"""Exact nonlinear driveline equations, periodic orbits by shooting, time simulation.

MODEL.md §9 gives the equations of motion with the exact joint kinematics F(Θ); §10 says how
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
8 tableau of scipy's DOP853) for the trajectory and its variational equation together, with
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

import numpy as np
from scipy.integrate import solve_ivp
from scipy.integrate._ivp import dop853_coefficients as _dop853

from . import floquet
from . import model as mdl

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

# Fixed-step 8th-order Runge–Kutta: the 12 stages of Dormand–Prince 8(5,3).
_RK_A = _dop853.A[:_dop853.N_STAGES, :_dop853.N_STAGES]
_RK_B = _dop853.B
_RK_C = _dop853.C[:_dop853.N_STAGES]

# Step-count rule for a monodromy error ≤ 1e-9 (relative to max(1, |Φ|)), measured against
# the same integrator at 3× the steps over Ω ∈ [0.15, 6], α ∈ [0, 1.25] rad (seed model):
# steps over one period = base + per_radian · phase^(9/8) + joint · (1/cos α − 1), where
# phase = π ω_max / Ω is the phase of the fastest mode over a period. The 9/8 power is the
# error of an 8th-order method accumulated over phase/(2π) oscillations.
_STEPS_BASE = 8.0
_STEPS_PER_RADIAN = 1.9
_STEPS_JOINT = 14.0

# Newton gives up when an iterate is this far from the starting guess in any component
# [rad, -] (the orbit would be on another branch, if any) or its residual grew this much.
_NEWTON_REACH = np.pi
_NEWTON_GROWTH = 1e3


@dataclass(frozen=True)
class ExactSystem:
    """The projections of Mf, Ω·Cf, Ω²·Kf (MODEL.md §3) that the equations of §9 need.

    With J = J0 + η e_φ0 e_kᵀ (k the free index of θ_2p), index sets ``free`` (full index of
    each free coordinate) and ``phi0``: blocks ``*_ff`` (free × free), ``*_f0`` (free, φ_0),
    ``*_0f`` (φ_0, free), scalars ``*_00``; ``drag_f``, ``drag_0`` are (Ω·Cf)·1, the torque of
    the mass-proportional damping at unit absolute speed (zero when ν1 = ν2 = 0).
    """

    model: mdl.Model
    n: int
    k: int
    mass_ff: np.ndarray
    mass_f0: np.ndarray
    mass_00: float
    damping_ff: np.ndarray
    damping_f0: np.ndarray
    damping_0f: np.ndarray
    damping_00: float
    stiffness_ff: np.ndarray
    stiffness_f0: np.ndarray
    stiffness_0f: np.ndarray
    stiffness_00: float
    drag_f: np.ndarray
    drag_0: float
    omega_max: float
    reversible: bool


def exact_system(model):
    """Precompute the pieces of MODEL.md §9 for ``model`` (an :class:`ujstab.model.Model`)."""
    from .resonance import natural_frequencies  # frequencies set the step count

    full = mdl.full_matrices(model)
    p, _ = model.elements
    size = model.n_free + 2
    free = np.r_[1 : 2 * p + 1, 2 * p + 2 : size]  # θ_1..θ_2p, Φ_1..Φ_2q; θ_0 is held
    phi0 = full.phi0

    def blocks(matrix):
        return (matrix[np.ix_(free, free)].copy(), matrix[free, phi0].copy(),
                matrix[phi0, free].copy(), float(matrix[phi0, phi0]))

    mass_ff, mass_f0, _, mass_00 = blocks(full.mass)
    damping = blocks(full.damping)
    stiffness = blocks(full.stiffness)
    drag = full.damping.sum(axis=1)
    return ExactSystem(model, model.n_free, 2 * p - 1, mass_ff, mass_f0, mass_00, *damping,
                       *stiffness, drag[free].copy(), float(drag[phi0]),
                       float(natural_frequencies(model)[-1]), not model.damped)


def _speed_ratio(theta, alpha):
    """η(Θ), η'(Θ), η''(Θ) of MODEL.md §4 for arrays of Θ and α of equal shape."""
    c, s2 = np.cos(alpha), np.sin(alpha) ** 2
    d = 1.0 - s2 * np.sin(theta) ** 2
    d1 = -s2 * np.sin(2.0 * theta)
    d2 = -2.0 * s2 * np.cos(2.0 * theta)
    eta = c / d
    return eta, -eta * d1 / d, eta * (2.0 * d1**2 / d**2 - d2 / d)


def right_hand_side(system, tau, state, omega, alpha, jacobian=False):
    """z' = g(τ, z) of MODEL.md §9 for a batch of states, optionally with ∂g/∂z.

    system : :class:`ExactSystem` of the model.
    tau : dimensionless time τ, shape (B,). [-]
    state : z = [θ, ψ, θ', ψ'] with ψ = Φ − τ, shape (B, 2n). [rad, -]
    omega, alpha : speed Ω [-] and joint angle α [rad] of each state, shape (B,).
    Returns g, shape (B, 2n), and with ``jacobian`` also ∂g/∂z, shape (B, 2n, 2n).

    With Θ = τ + θ_2p, c = 1 + θ_2p' and J = ∂Y/∂x, the equations are
    (Jᵀ Mf J) x'' = −Jᵀ (Mf a + Cf Y' + Kf Y) with a = η'(Θ) c² at Φ_0; K·1 = 0 lets Y be
    replaced by its deviation from τ·1, and Cf Y' = Cf (Y' − 1) + drag.
    """
    s = system
    n, k = s.n, s.k
    u, w = state[:, :n], state[:, n:]
    theta = tau + u[:, k]
    c = 1.0 + w[:, k]
    eta, eta1, eta2 = _speed_ratio(theta, alpha)
    inv_omega = 1.0 / omega
    inv_omega2 = inv_omega**2
    # Deviations of Φ_0 from τ: angle F(Θ) − τ and speed η c − 1.
    angle0 = mdl.output_angle(theta, alpha) - tau
    speed0 = eta * c - 1.0
    accel0 = eta1 * c**2  # a at Φ_0

    # f = Mf a + Cf Y' + Kf Y at the free rows and at Φ_0 (time τ, divided by J1 Ω0²).
    f_free = (s.mass_f0 * accel0[:, None]
              + inv_omega[:, None] * (w @ s.damping_ff.T + s.damping_f0 * speed0[:, None]
                                      + s.drag_f)
              + inv_omega2[:, None] * (u @ s.stiffness_ff.T + s.stiffness_f0 * angle0[:, None]))
    f_0 = (s.mass_00 * accel0
           + inv_omega * (w @ s.damping_0f + s.damping_00 * speed0 + s.drag_0)
           + inv_omega2 * (u @ s.stiffness_0f + s.stiffness_00 * angle0))
    rhs = -f_free
    rhs[:, k] -= eta * f_0  # −Jᵀ f

    # Jᵀ Mf J = M_ff + η (m e_kᵀ + e_k mᵀ) + η² m_00 e_k e_kᵀ, m = Mf[free, φ0].
    mass = np.broadcast_to(s.mass_ff, (len(tau), n, n)).copy()
    mass[:, :, k] += eta[:, None] * s.mass_f0
    mass[:, k, :] += eta[:, None] * s.mass_f0
    mass[:, k, k] += eta**2 * s.mass_00
    if not jacobian:
        accel = np.linalg.solve(mass, rhs[:, :, None])[:, :, 0]
        return np.concatenate([w, accel], axis=1)

    # ∂f/∂u and ∂f/∂w: constant blocks plus a column k from the Θ- and θ_2p'-dependence.
    col_u_free = (s.stiffness_f0 * (eta * inv_omega2)[:, None]
                  + s.damping_f0 * (eta1 * c * inv_omega)[:, None]
                  + s.mass_f0 * (eta2 * c**2)[:, None])
    col_u_0 = s.stiffness_00 * eta * inv_omega2 + s.damping_00 * eta1 * c * inv_omega \
        + s.mass_00 * eta2 * c**2
    col_w_free = s.damping_f0 * (eta * inv_omega)[:, None] + s.mass_f0 * (2.0 * eta1 * c)[:, None]
    col_w_0 = s.damping_00 * eta * inv_omega + s.mass_00 * 2.0 * eta1 * c

    d_u = -s.stiffness_ff * inv_omega2[:, None, None]  # ∂r/∂u, r = −Jᵀ f
    d_u[:, :, k] -= col_u_free
    d_u[:, k, :] -= eta[:, None] * s.stiffness_0f * inv_omega2[:, None]
    d_u[:, k, k] -= eta * col_u_0 + eta1 * f_0
    d_w = -s.damping_ff * inv_omega[:, None, None]  # ∂r/∂w
    d_w[:, :, k] -= col_w_free
    d_w[:, k, :] -= eta[:, None] * s.damping_0f * inv_omega[:, None]
    d_w[:, k, k] -= eta * col_w_0

    solved = np.linalg.solve(mass, np.concatenate([rhs[:, :, None], d_u, d_w], axis=2))
    accel = solved[:, :, 0]
    # ∂(M⁻¹ r)/∂θ_2p also has −M⁻¹ (∂M/∂θ_2p) x''.
    d_mass_accel = eta1[:, None] * s.mass_f0 * accel[:, k : k + 1]
    d_mass_accel[:, k] += eta1 * (accel @ s.mass_f0) + 2.0 * eta * eta1 * s.mass_00 * accel[:, k]
    correction = np.linalg.solve(mass, d_mass_accel[:, :, None])[:, :, 0]

    jac = np.zeros((len(tau), 2 * n, 2 * n))
    jac[:, :n, n:] = np.eye(n)
    jac[:, n:, :n] = solved[:, :, 1 : n + 1]
    jac[:, n:, k] -= correction
    jac[:, n:, n:] = solved[:, :, n + 1 :]
    return np.concatenate([w, accel], axis=1), jac


def kinematic_state(model, alpha):
    """The rigid kinematic motion at τ = 0 in §9's coordinates: θ = 0, Φ = F(0) = 0,
    θ' = 0, Φ' = η(0) = cos α. Shape (2n,) for scalar α, else (B, 2n)."""
    alpha = np.asarray(alpha, dtype=float)
    p, q = model.elements
    n = model.n_free
    out = np.zeros(alpha.shape + (2 * n,))
    out[..., n + 2 * p :] = np.cos(alpha)[..., None]
    return out


def _speed_offset(n_free, p):
    """§9 state minus the module's deviation state at τ = 0 (+1 on shaft 2's speeds)."""
    offset = np.zeros(2 * n_free)
    offset[n_free + 2 * p :] = 1.0
    return offset


def step_count(omega, alpha, omega_max, resolution=DEFAULT_RESOLUTION):
    """Runge–Kutta steps over one period for the points (Ω, α), on a coarse ladder.

    omega : dimensionless input speed Ω, scalar or array. [-]
    alpha : joint angle, same shape. [rad]
    omega_max : highest natural frequency of the model at α = 0. [-]
    resolution : multiplies the count; the error falls roughly as resolution⁻⁸.
    Returns whole numbers from the ladder 16, 20, 24, 28, 32, 40, 48, 56, 64, 80, … (four
    per octave, so a batch of points falls into few groups; all even, so half periods work).
    """
    phase = np.pi * omega_max / np.asarray(omega, dtype=float)
    raw = resolution * (_STEPS_BASE + _STEPS_PER_RADIAN * phase ** (9.0 / 8.0)
                        + _STEPS_JOINT * (1.0 / np.cos(alpha) - 1.0))
    raw = np.maximum(raw, 16.0)
    quantum = 2.0 ** (np.floor(np.log2(raw)) - 2.0)
    return (quantum * np.ceil(raw / quantum)).astype(int)


def _step_mesh(alpha, steps, stop):
    """Meshes uniform in τ + F(τ) from 0 to ``stop``: shape (B, steps + 1) for α of shape (B,).

    The same rule as :mod:`ujstab.floquet`: step density 1 + η, dense where η peaks.
    """
    alpha = np.asarray(alpha, dtype=float)[:, None]
    s = np.linspace(0.0, 1.0, steps + 1)[None] * (stop + mdl.output_angle(stop, alpha))
    tau = s * stop / s[:, -1:]
    for _ in range(50):
        eta, _, _ = _speed_ratio(tau, alpha)
        update = (tau + mdl.output_angle(tau, alpha) - s) / (1.0 + eta)
        tau = np.clip(tau - update, 0.0, stop)
        if np.max(np.abs(update)) < 1e-15:
            break
    tau[:, 0], tau[:, -1] = 0.0, stop
    return tau


def _integrate(system, state, omega, alpha, mesh, variational=False, record=False):
    """March z (and Z with Z' = (∂g/∂z) Z, Z(0) = I) over ``mesh`` with the RK8 tableau.

    state : (B, 2n) deviation states at mesh[:, 0]; mesh : (B, S + 1) times τ.
    Returns ``(z_end, Z_end or None, path or None)``; path has shape (B, S + 1, 2n).
    """
    batch, d = state.shape
    stages = len(_RK_B)
    z = state.copy()
    big = np.eye(d)[None].repeat(batch, axis=0) if variational else None
    kz = np.empty((stages, batch, d))
    kbig = np.empty((stages, batch, d, d)) if variational else None
    path = np.empty((batch, mesh.shape[1], d)) if record else None
    if record:
        path[:, 0] = z
    for i in range(mesh.shape[1] - 1):
        t0 = mesh[:, i]
        h = mesh[:, i + 1] - t0
        for j in range(stages):
            zj = z if j == 0 else z + h[:, None] * np.tensordot(_RK_A[j, :j], kz[:j], axes=1)
            if variational:
                bigj = big if j == 0 else \
                    big + h[:, None, None] * np.tensordot(_RK_A[j, :j], kbig[:j], axes=1)
                kz[j], jac = right_hand_side(system, t0 + _RK_C[j] * h, zj, omega, alpha, True)
                kbig[j] = jac @ bigj
            else:
                kz[j] = right_hand_side(system, t0 + _RK_C[j] * h, zj, omega, alpha)
        z = z + h[:, None] * np.tensordot(_RK_B, kz, axes=1)
        if variational:
            big = big + h[:, None, None] * np.tensordot(_RK_B, kbig, axes=1)
        if record:
            path[:, i + 1] = z
    return z, big, path


@dataclass(frozen=True)
class OrbitResult:
    """The periodic orbit of MODEL.md §9 at one operating point and its Floquet multipliers.

    omega, alpha : the point (Ω [-], α [rad]).
    success : True where Newton converged (``residual <= residual_tolerance``).
    status : 0 converged, 1 not converged in ``max_iterations``, 2 diverged, 3 Φ − I singular,
        4 non-finite trajectory (see :data:`STATUS_MESSAGES`).
    message : one line saying what happened, and why where it failed.
    residual : max |P(z0)| at the last iterate, P(z0) = z(π) − s − z0 (§10). [rad, -]
    iterations : one-period integrations done (Newton steps + 1).
    initial_state : z0 = [x; x'] in §9's coordinates at τ = 0, shape (2n,); the last iterate
        where it failed (a usable guess for a neighbouring point only if ``success``).
    multipliers : complex (2n,) sorted by decreasing modulus; NaN where failed. [-]
    rho_max : largest modulus, NaN where failed. [-]
    stable : ``rho_max <= 1 + tolerance``; None where failed (no verdict).
    zone : "harmonic", "subharmonic", "combination" or "" (as :func:`ujstab.floquet.classify`).
    peak_twist : (shaft 1, shaft 2) peak of |θ_2p − θ_0| and |Φ_2q − Φ_0| over the orbit. [rad]
    peak_speed_fluctuation : peak |Φ_2q' − 1| of the free end of shaft 2 over the orbit. [-]
    monodromy : Φ of the variational equation about the orbit, (2n, 2n); NaN where failed.
    steps : Runge–Kutta steps per period (0 for the dop853 method).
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


def _twists(model, alpha, tau, path):
    """Twist of shaft 1 (θ_2p), of shaft 2 (Φ_2q − Φ_0) and output speed fluctuation Φ_2q' − 1
    along deviation-state paths of shape (..., T, 2n) at times ``tau`` (..., T)."""
    p, _ = model.elements
    n = model.n_free
    theta_end = path[..., 2 * p - 1]
    angle0 = mdl.output_angle(tau + theta_end, np.asarray(alpha)[..., None]) - tau
    return theta_end, path[..., n - 1] - angle0, path[..., 2 * n - 1]


class _Newton:
    """Bookkeeping of a batch of Newton iterations (one row per operating point)."""

    def __init__(self, batch, d):
        self.status = np.full(batch, -1)  # −1: still iterating
        self.residual = np.full(batch, np.inf)
        self.iterations = np.zeros(batch, dtype=int)
        self.monodromy = np.full((batch, d, d), np.nan)
        self.path = [None] * batch
        self.path_tau = [None] * batch


def periodic_orbits(model, omegas, alphas, guesses=None, tolerance=floquet.DEFAULT_TOLERANCE,
                    residual_tolerance=DEFAULT_RESIDUAL, max_iterations=DEFAULT_MAX_ITERATIONS,
                    resolution=DEFAULT_RESOLUTION, method="rk8", system=None):
    """Shoot for the periodic orbits of MODEL.md §9 at a batch of points (§10).

    model : :class:`ujstab.model.Model`.
    omegas, alphas : speeds Ω [-] and joint angles α [rad], broadcast to a common shape (B,).
    guesses : starting states z0 in §9's coordinates at τ = 0, shape (B, 2n), e.g. the
        ``initial_state`` of converged orbits at the previous Ω; rows of NaN (or None for
        all) start from the kinematic motion.
    tolerance : unstable where max|ρ| > 1 + tolerance. [-]
    residual_tolerance : Newton stops once max |P(z0)| is at most this. [rad, -]
    max_iterations : Newton steps before giving up.
    resolution : multiplies the step count of :func:`step_count`.
    method : "rk8" (fixed steps, batched) or "dop853" (adaptive reference, one point at a time).
    system : a precomputed :func:`exact_system` of ``model`` (saves work across calls).
    Returns a list of :class:`OrbitResult`, one per point, in order.
    """
    omegas, alphas = np.broadcast_arrays(np.atleast_1d(np.asarray(omegas, dtype=float)),
                                         np.atleast_1d(np.asarray(alphas, dtype=float)))
    omegas, alphas = omegas.ravel().copy(), alphas.ravel().copy()
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if np.any(~(omegas > 0)) or np.any(~((alphas >= 0) & (alphas < np.pi / 2))):
        raise ValueError("every Ω must be > 0 and every α must satisfy 0 ≤ α < π/2")
    system = exact_system(model) if system is None else system
    n = model.n_free
    p, _ = model.elements
    offset = _speed_offset(n, p)
    start = kinematic_state(model, alphas)
    if guesses is not None:
        guesses = np.asarray(guesses, dtype=float).reshape(len(omegas), 2 * n)
        usable = np.all(np.isfinite(guesses), axis=1)
        start[usable] = guesses[usable]
    start = start - offset  # deviation coordinates

    if method == "dop853":
        found = [_shoot_dop853(system, start[i], omegas[i], alphas[i], residual_tolerance,
                               max_iterations) for i in range(len(omegas))]
        steps = np.zeros(len(omegas), dtype=int)
    else:
        found, steps = _shoot_rk8(system, start, omegas, alphas, residual_tolerance,
                                  max_iterations, resolution)
    out = []
    for i, (z0, state) in enumerate(found):
        out.append(_result(model, omegas[i], alphas[i], z0 + offset, state, tolerance,
                           int(steps[i])))
    return out


def periodic_orbit(model, omega, alpha, guess=None, **options):
    """The periodic orbit at one point (Ω [-], α [rad]): an :class:`OrbitResult`.

    ``guess`` is a starting state in §9's coordinates at τ = 0 (default: kinematic motion);
    other options as :func:`periodic_orbits`.
    """
    guesses = None if guess is None else np.asarray(guess, dtype=float)[None]
    return periodic_orbits(model, [omega], [alpha], guesses, **options)[0]


def _result(model, omega, alpha, z0, state, tolerance, steps):
    status, residual, iterations, monodromy, tau, path = state
    d = 2 * model.n_free
    success = status == CONVERGED
    message = STATUS_MESSAGES[status]
    if status == NOT_CONVERGED:
        message += f" in {iterations - 1} iterations (residual {residual:.1e})"
    if success:
        rho = floquet.sorted_multipliers(monodromy)
        stable, zone = floquet.classify(rho, tolerance)
        stable = bool(stable)
        twist1, twist2, speed = _twists(model, alpha, tau, path)
        peaks = (float(np.max(np.abs(twist1))), float(np.max(np.abs(twist2))))
        peak_speed = float(np.max(np.abs(speed)))
        message += f" in {iterations - 1} Newton steps (residual {residual:.1e})"
    else:
        rho = np.full(d, np.nan + 1j * np.nan)
        stable, zone, peaks, peak_speed = None, "", (np.nan, np.nan), np.nan
        monodromy = np.full((d, d), np.nan)
    return OrbitResult(float(omega), float(alpha), bool(success), int(status), message,
                       float(residual), int(iterations), z0, rho,
                       float(abs(rho[0])) if success else np.nan, stable, zone, peaks,
                       peak_speed, float(tolerance), steps, monodromy)


def _reversal(n):
    """R = diag(I, −I): under τ → −τ a symmetric orbit's variations map by δz ↦ R δz (up to
    sign), so Φ(π) = R Φ(π/2)⁻¹ R Φ(π/2) for the variational equation about it."""
    return np.diag(np.concatenate([np.ones(n), -np.ones(n)]))


def _newton_step(matrix, residual):
    """Solve matrix Δ = −residual for a batch; NaN rows where the matrix is singular."""
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(matrix)
        ok = np.isfinite(cond) & (cond < 1e13)
        delta = np.full(residual.shape, np.nan)
        if np.any(ok):
            delta[ok] = -np.linalg.solve(matrix[ok], residual[ok][:, :, None])[:, :, 0]
    return delta, ok


def _shoot_rk8(system, start, omegas, alphas, residual_tolerance, max_iterations, resolution):
    """Batched Newton with the fixed-step integrator; returns ([(z0, state)], steps)."""
    n = system.n
    d = 2 * n
    batch = len(omegas)
    steps = step_count(omegas, alphas, system.omega_max, resolution)
    symmetric = system.reversible
    z0 = start.copy()
    if symmetric:
        z0[:, :n] = 0.0  # symmetric orbits have x(0) = 0
        start = z0.copy()
    book = _Newton(batch, d)
    for count in np.unique(steps):
        group = np.flatnonzero(steps == count)
        _newton_group(system, z0, omegas, alphas, group, int(count), symmetric, start, book,
                      residual_tolerance, max_iterations)
    found = [(z0[i], (int(book.status[i]), float(book.residual[i]), int(book.iterations[i]),
                      book.monodromy[i], book.path_tau[i], book.path[i])) for i in range(batch)]
    return found, steps


def _newton_group(system, z0, omegas, alphas, group, steps, symmetric, start, book,
                  residual_tolerance, max_iterations):
    """Newton iterations for the points ``group`` sharing one step count (updates z0, book)."""
    n = system.n
    d = 2 * n
    stop = mdl.PERIOD / 2 if symmetric else mdl.PERIOD
    mesh_all = _step_mesh(alphas[group], steps // 2 if symmetric else steps, stop)
    active = np.arange(len(group))
    eye = np.eye(d)
    r = _reversal(n)
    for iteration in range(max_iterations + 1):
        idx = group[active]
        mesh = mesh_all[active]
        with np.errstate(all="ignore"):
            z_end, big, path = _integrate(system, z0[idx], omegas[idx], alphas[idx], mesh,
                                          variational=True, record=True)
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
                residual_vec = 2.0 * np.einsum("ij,bjk,bk->bi", r, inverse, jump)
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

        done = finite & (residual <= residual_tolerance)
        for a in np.flatnonzero(done):
            i = idx[a]
            book.status[i] = CONVERGED
            book.monodromy[i] = monodromy[a]
            book.path_tau[i], book.path[i] = _full_period_path(mesh[a], path[a], symmetric, n)
        book.status[idx[~finite]] = BLEW_UP
        keep = finite & ~done
        if iteration == max_iterations:
            book.status[idx[keep]] = NOT_CONVERGED
            return
        if not np.any(keep):
            return
        delta, ok = _newton_step(newton_matrix[keep], newton_residual[keep])
        moving = idx[keep]
        book.status[moving[~ok]] = SINGULAR
        if symmetric:
            z0[moving[ok], n:] += delta[ok]
        else:
            z0[moving[ok]] += delta[ok]
        far = np.max(np.abs(z0[moving] - start[moving]), axis=1) > _NEWTON_REACH
        book.status[moving[ok & far]] = DIVERGED
        active = active[keep][ok & ~far]
        if len(active) == 0:
            return


def _full_period_path(mesh, path, symmetric, n):
    """The orbit over one whole period from its recorded half (x odd, x' even in τ)."""
    if not symmetric:
        return mesh, path
    mirrored = path[-2::-1].copy()
    mirrored[:, :n] *= -1.0
    # x(π − τ) = −x(τ − π) ... by periodicity x(π − τ) = x(−τ) = −x(τ), x'(π − τ) = x'(τ).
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
            status = CONVERGED
            return z0, (status, residual, iteration + 1, monodromy, sol.t, sol.y[:d].T)
        if iteration == max_iterations:
            break
        delta, ok = _newton_step((monodromy - np.eye(d))[None], residual_vec[None])
        if not ok[0]:
            status = SINGULAR
            break
        z0 = z0 + delta[0]
        if np.max(np.abs(z0 - start)) > _NEWTON_REACH:
            status = DIVERGED
            break
    return z0, (status, residual, iteration + 1, None, None, None)
