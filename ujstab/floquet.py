"""Monodromy matrices and Floquet multipliers (docs/theory.md §6).

The engine integrates the canonical form of the equations (see
:func:`ujstab.model.canonical_pieces`) with the sixth-order Magnus method on Gauss–Legendre
nodes. Each step is the exponential of a Hamiltonian matrix when ζ = 0, so the computed
monodromy is symplectic to round-off: multipliers of stable undamped points have |ρ| = 1 to
about 1e-13, and weak instabilities are neither hidden nor invented by numerical damping.

Step counts adapt to the point: the fast elastic oscillation needs a number of steps per radian
of the highest natural frequency over one period (π ω_max / Ω), and large joint angles need
steps where the speed ratio η peaks, which the mesh supplies by being uniform in τ + F(τ).
Undamped systems are also time-reversible (η0 is even in τ), so one half-period suffices.

Accuracy of the default (``method = "magnus6"``, ``resolution = 1``), measured against
scipy's DOP853 at rtol 1e-12 and recorded by the tests: max|ρ| within 1e-8 over
Ω ∈ [0.1, 8], α ∈ [0, 1.4] rad (the requirement is 1e-7). ``method = "dop853"`` integrates the
same equations with scipy's adaptive DOP853 at rtol 1e-12 (about 1e-10, 100–1000× slower): the
reference the fast method is checked against.
"""

from dataclasses import dataclass, field

import numpy as np

from . import model as mdl
from . import ranges
from .errors import ParameterError, UjstabError

DEFAULT_TOLERANCE = 1e-6
DEFAULT_RESOLUTION = 1.0
METHODS = ("magnus6", "dop853")

ZONES = ("harmonic", "subharmonic", "combination")
"""Zone types of an unstable point (docs/theory.md §6); "" marks a stable one."""

# Gauss–Legendre nodes on [0, 1] for the sixth-order Magnus method.
_GAUSS3 = np.array([0.5 - np.sqrt(15) / 10, 0.5, 0.5 + np.sqrt(15) / 10])

# Step-count rule, calibrated by benchmarks/calibrate_steps.py for |Δ max|ρ|| ≤ 1e-8:
# steps over one period = base + per_radian · (π ω_max / Ω) · (1 + phase_joint · sin²α)
#                         + joint · (1/cos α − 1)
#                         + damped · (π c_max / Ω)^(3/4) · (1 + joint_damped · sin α),
# where c_max is the largest damping rate of the model (docs/theory.md §14). The factor
# (1 + phase_joint · sin²α) covers reduced models at large α (docs/theory.md §6.4, §14.2);
# nodal models have phase_joint = 0 (:func:`phase_joint`).
_STEPS_BASE = 12
_STEPS_PER_RADIAN = 1.6
_STEPS_PHASE_JOINT = 1.1
_STEPS_JOINT = 40.0
_STEPS_DAMPED = 1.5
_STEPS_DAMPED_JOINT = 2.0
_DAMPED_POWER = 0.75
MAX_STEPS = 50000
"""Largest step count accepted for one point; beyond it :class:`SolverRangeError` is raised."""
_MAX_MESH_ENTRIES = MAX_STEPS * 64  # steps × d² of one slab of a mesh: bounds its memory
_MAX_BATCH = 20000 * 64  # matrix entries (matrices × d²) per vectorized chunk (10 MB)
_CACHE_ENTRIES = 256 * 484  # matrix entries per block of the engine's stages (1 MB: in the cache)
_PIECE_NODES = 768  # nodes per call of the model pieces (their n × n temporaries stay in cache)
_POLYNOMIAL_MIN_POINTS = 8  # below this many points per mesh, commutators per point are cheaper
_POLYNOMIAL_MIN_POINTS_DAMPED = 20  # ... for damped models (:func:`polynomial_min_points`)


class SolverRangeError(UjstabError, ValueError):
    """The point lies outside what the fast solver can resolve in a bounded number of steps."""


@dataclass(frozen=True)
class FloquetResult:
    """Floquet analysis of one operating point.

    multipliers : complex array (2n,) sorted by decreasing modulus. [-]
    rho_max : the largest modulus. [-]
    stable : ``rho_max <= 1 + tolerance``.
    zone : "harmonic", "subharmonic" or "combination" from the critical multiplier, or ""
        where stable (docs/theory.md §6).
    monodromy : the monodromy matrix Φ in the state z = [x; x'] of docs/theory.md §5, (2n, 2n).
    steps : Magnus steps over one period (0 for the dop853 method).
    """

    omega: float
    alpha: float
    multipliers: np.ndarray
    rho_max: float
    stable: bool
    zone: str
    tolerance: float
    steps: int
    monodromy: np.ndarray = field(repr=False)


def model_rates(model):
    """(ω_max, c_max) of ``model`` at α = 0, the two rates that set the step count. [-]

    ω_max is the highest natural frequency and c_max the largest eigenvalue of M⁻¹(Ω·C), the
    damping rate of the most heavily damped mode (both in units of √(k1/J1)). In τ the state
    matrix then has eigenvalues of modulus up to about max(ω_max, c_max)/Ω: stiffness-
    proportional damping gives c ≈ 2ζ ω², so heavy damping of a stiff model is the fast rate.
    """
    import scipy.linalg

    from .resonance import natural_frequencies

    omega_max = float(natural_frequencies(model)[-1])
    if not model.damped:
        return omega_max, 0.0
    co = mdl.coefficients(model, [0.0], 0.0)
    rates = scipy.linalg.eigh(co.damping[0], co.mass[0], eigvals_only=True)
    return omega_max, float(max(rates.max(), 0.0))


def phase_joint(model):
    """The joint factor's coefficient in the step rule's phase term for ``model``
    (docs/theory.md §6.4): :data:`_STEPS_PHASE_JOINT` for a reduced model (two shafts or a
    chain), whose fastest mode is a static correction that the joint drives directly, 0 for
    a nodal model, which keeps the claim without it."""
    return _STEPS_PHASE_JOINT if getattr(model, "full", None) is not None else 0.0


def step_count(omega, alpha, omega_max, resolution=DEFAULT_RESOLUTION, damping_rate=0.0,
               states=8, phase_joint=0.0):
    """Magnus steps over one period for the point (Ω, α); a multiple of 8.

    omega : dimensionless input speed Ω, scalar or array. [-]
    alpha : joint angle. [rad]
    omega_max : highest natural frequency of the model at α = 0 (same unit as Ω). [-]
    resolution : multiplies the count; error falls roughly as resolution⁻⁶.
    damping_rate : c_max of :func:`model_rates` (0 without damping). [-]
    states : state size 2n of the model (named in the message).
    phase_joint : the joint factor's coefficient, :func:`phase_joint` of the model. [-]
    Raises :class:`SolverRangeError` where a point needs more than :data:`MAX_STEPS`.
    """
    omega = np.asarray(omega, dtype=float)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        phase = np.pi * omega_max / omega
        damped = (np.pi * damping_rate / omega) ** _DAMPED_POWER
        raw = resolution * (_STEPS_BASE
                            + _STEPS_PER_RADIAN * phase
                            * (1.0 + phase_joint * np.sin(alpha) ** 2)
                            + _STEPS_JOINT * (1.0 / np.cos(alpha) - 1.0)
                            + _STEPS_DAMPED * damped
                            * (1.0 + _STEPS_DAMPED_JOINT * np.sin(alpha)))
    limit = MAX_STEPS
    too_many = ~(raw <= limit)  # also catches inf/NaN from Ω → 0
    if np.any(too_many):
        worst = np.flatnonzero(np.broadcast_to(too_many, np.shape(raw)).ravel())[0]
        w = np.broadcast_to(omega, np.shape(raw)).ravel()[worst]
        raise SolverRangeError(
            f"Ω = {w:g} at α = {float(np.max(alpha)):g} rad needs more than {limit} Magnus "
            f"steps per period ({states} states): Ω is too small for this model's "
            "stiffness, damping or number of elements")
    # Round up to a ladder (multiples of 8 to 64, then quarter octaves) so that the points of a
    # row share few distinct meshes, whose per-mesh work is then amortized.
    ladder = 8 * np.ceil(2.0 ** (np.ceil(4 * np.log2(np.maximum(raw, 64) / 8)) / 4))
    return np.where(raw <= 64, 8 * np.ceil(raw / 8), ladder).astype(int)


def step_mesh(alpha, steps, stop):
    """Step mesh from τ = 0 to ``stop``, uniform in s = τ + F(τ) (step density 1 + η).

    alpha : joint angle, scalar or shape (B,). [rad]
    Returns ``steps + 1`` points, shape (steps + 1,) or (B, steps + 1). Dense where the speed
    ratio η peaks at large α; uniform at α = 0. Used by both the Magnus engine and the exact
    shooting of :mod:`ujstab.exact`.
    """
    alphas = np.asarray(alpha, dtype=float).reshape(-1, 1)
    s = np.linspace(0.0, stop + mdl.output_angle(stop, alphas)[:, 0], steps + 1, axis=-1)
    # s(τ) is increasing with slope 1 + η ≥ 1 + cos α: Newton from a linear guess converges fast.
    tau = s * stop / s[:, -1:]
    # Each row stops on its own update, never on the batch's largest: a row's mesh (and so
    # every orbit shot on it) is the same bits whatever rows share the call.
    active = np.arange(len(alphas))
    for _ in range(50):
        a, t = alphas[active], tau[active]
        eta = mdl.speed_ratio_only(t, a)
        update = (t + mdl.output_angle(t, a) - s[active]) / (1.0 + eta)
        tau[active] = np.clip(t - update, 0.0, stop)
        active = active[np.max(np.abs(update), axis=1) >= 1e-15]
        if len(active) == 0:
            break
    tau[:, 0], tau[:, -1] = 0.0, stop
    return tau[0] if np.ndim(alpha) == 0 else tau


def _commutator(a, b):
    return a @ b - b @ a


def magnus6_generators(a_nodes, h):
    """Sixth-order Magnus generators of each step.

    a_nodes : state matrix at the three Gauss nodes of each step, shape (..., S, 3, d, d).
    h : step lengths, shape (S,).
    Returns the step generators Ω_k, shape (..., S, d, d); the step propagator is exp(Ω_k).
    """
    nodes = [a_nodes[..., i, :, :] for i in range(3)]
    return _magnus6(*nodes, h[:, None, None], _commutator)


def _magnus6(a1, a2, a3, h, commutator):
    """The Magnus-6 formula on Gauss nodes (Blanes, Casas & Ros 2000), for any operands that
    support +, −, scalar × and the given commutator (arrays or :class:`_MatrixPolynomial`)."""
    b1 = a2 * h
    b2 = (a3 - a1) * ((np.sqrt(15.0) / 3.0) * h)
    b3 = (a3 - a2 * 2.0 + a1) * ((10.0 / 3.0) * h)
    c1 = commutator(b1, b2)
    c2 = commutator(b1, b3 * 2.0 + c1) * (-1.0 / 60.0)
    return b1 + b3 * (1.0 / 12.0) + commutator(c1 - b1 * 20.0 - b3, b2 + c2) * (1.0 / 240.0)


class _MatrixPolynomial:
    """Σ_k coef[k] xᵏ with matrix coefficients, coef of shape (degree + 1, ..., d, d).

    The state matrix is a polynomial in x = 1/Ω (or 1/Ω² when undamped), so every Magnus
    generator is too: computing its coefficients once per step mesh and evaluating them for
    each Ω replaces the commutators of every point by a few scaled additions.
    """

    def __init__(self, coef):
        self.coef = coef

    def __add__(self, other):
        a, b = self.coef, other.coef
        if len(a) < len(b):
            a, b = b, a
        out = a.copy()
        out[: len(b)] += b
        return _MatrixPolynomial(out)

    def __sub__(self, other):
        return self + other * -1.0

    def __mul__(self, scale):
        return _MatrixPolynomial(self.coef * scale)

    @staticmethod
    def commutator(p, q):
        a, b = p.coef, q.coef
        out = np.zeros((len(a) + len(b) - 1,) + np.broadcast_shapes(a.shape[1:], b.shape[1:]))
        for i in range(len(a)):
            for j in range(len(b)):
                out[i + j] += a[i] @ b[j] - b[j] @ a[i]
        return _MatrixPolynomial(out)

    def evaluate(self, x):
        """Values at each x, shape (len(x),) + coefficient shape (Horner's rule)."""
        x = np.asarray(x, dtype=float).reshape((-1,) + (1,) * (self.coef.ndim - 1))
        result = np.broadcast_to(self.coef[-1], (len(x),) + self.coef.shape[1:]).copy()
        for c in self.coef[-2::-1]:
            result *= x
            result += c
        return result


def expm_batch(x):
    """Matrix exponential of a stack of small matrices, shape (..., d, d).

    Scaling and squaring with a degree-16 Taylor polynomial (Paterson–Stockmeyer, 6 products)
    on matrices scaled to 1-norm ≤ 1: truncation error below 3e-15 relative, so the
    exponential of a Hamiltonian matrix is symplectic to round-off.
    """
    norm = np.max(np.sum(np.abs(x), axis=-2))
    squarings = max(0, int(np.ceil(np.log2(norm)))) if norm > 1.0 else 0
    if x.size <= _CACHE_ENTRIES:
        return _scaled_expm(x, squarings)
    d = x.shape[-1]
    flat = x.reshape(-1, d, d)
    # in blocks that fit in the cache (each matrix: the same arithmetic, so the same bits)
    out = np.empty_like(flat)
    for at in _step_blocks(1, len(flat), d):
        out[at] = _scaled_expm(flat[at], squarings)
    return out.reshape(x.shape)


def _scaled_expm(x, squarings):
    """exp(x) by the Taylor polynomial of :func:`expm_batch` on x / 2^squarings, squared back."""
    x = x / 2.0**squarings
    eye = np.eye(x.shape[-1])
    x2 = x @ x
    x3 = x2 @ x
    x4 = x2 @ x2
    coef = 1.0 / np.cumprod(np.concatenate([[1.0], np.arange(1.0, 17.0)]))

    def block(k):  # Σ_{i<4} coef[4k+i] x^i (in place: the same sums, fewer temporaries)
        out = coef[4 * k + 1] * x
        out += coef[4 * k] * eye
        out += coef[4 * k + 2] * x2
        out += coef[4 * k + 3] * x3
        return out

    result = block(3)
    result += coef[16] * x4
    for k in (2, 1, 0):
        result = x4 @ result
        result += block(k)
    for _ in range(squarings):
        result = result @ result
    return result


def chain_product(steps):
    """Product E_S ⋯ E_2 E_1 of step propagators, shape (..., S, d, d) → (..., d, d).

    Pairwise (tree) reduction: vectorized, and rounding errors grow with log S, not S.
    """
    while steps.shape[-3] > 1:
        if steps.shape[-3] % 2:
            eye = np.broadcast_to(np.eye(steps.shape[-1]),
                                  steps.shape[:-3] + (1,) + steps.shape[-2:])
            steps = np.concatenate([steps, eye], axis=-3)
        steps = steps[..., 1::2, :, :] @ steps[..., 0::2, :, :]
    return steps[..., 0, :, :]


def monodromy(state_matrix, period, steps):
    """Monodromy of z' = A(τ) z over one period for any state matrix, uniform Magnus-6 steps.

    state_matrix : callable mapping an array of τ (T,) to A(τ), shape (T, d, d).
    Used for systems other than the driveline (e.g. Mathieu's equation in the tests).
    """
    tau = np.linspace(0.0, period, steps + 1)
    h = np.diff(tau)
    nodes = tau[:-1, None] + _GAUSS3[None] * h[:, None]
    a = state_matrix(nodes.ravel())
    d = a.shape[-1]
    return chain_product(expm_batch(magnus6_generators(a.reshape(steps, 3, d, d), h)))


def reversal(n):
    """The involution R = diag(I, −I) of the canonical state under τ → −τ."""
    return np.diag(np.concatenate([np.ones(n), -np.ones(n)]))


def _canonical_monodromies(model, omegas, alpha, steps):
    """Monodromies in canonical coordinates for all ``omegas`` sharing one step count.

    The mesh is processed in slabs of at most :func:`slab_steps` steps (their propagators
    multiplied in order), so memory stays bounded however many steps a large model needs.
    Models of the seed's size never need more than one slab.
    """
    n = model.n_free
    d = 2 * n
    reversible = _reversible(model, alpha)
    stop = mdl.PERIOD / 2 if reversible else mdl.PERIOD
    mesh_steps = steps // 2 if reversible else steps
    tau = _mesh(model, alpha, mesh_steps, stop)
    omegas = np.asarray(omegas, dtype=float)
    # A = P0 + P1/Ω + P2/Ω²: a polynomial in 1/Ω, or in 1/Ω² when undamped (P1 = 0).
    x = 1.0 / omegas if model.damped else 1.0 / omegas**2
    slab = slab_steps(d)
    out = None
    for lo in range(0, mesh_steps, slab):
        part = _slab_propagators(model, alpha, tau[lo : lo + slab + 1], x)
        out = part if out is None else part @ out
    if reversible:
        # Φ(π) = Φ(π, π/2) Φ(π/2, 0) and Φ(π, π/2) = R Φ(π/2, 0)⁻¹ R (period + reversibility).
        r = reversal(n)
        out = r @ np.linalg.inv(out) @ r @ out
    return out


def polynomial_min_points(model):
    """Fewest points on one mesh for which the generators' polynomial in x (one set of
    coefficient commutators per mesh) is cheaper than commutators per point.

    Magnus-6 takes 3 commutators per step and point. Its polynomial in x takes 22 coefficient
    commutators per step when the state matrix is of degree 1 in x (undamped: x = 1/Ω²) and 59
    when it is of degree 2 (damped: x = 1/Ω), so the polynomial pays from about 22/3 and 59/3
    points: :data:`_POLYNOMIAL_MIN_POINTS` and :data:`_POLYNOMIAL_MIN_POINTS_DAMPED`. (On rows
    of configs/damped_converged.toml, many of whose meshes hold 9 points, 8 for damped models
    too cost 5–30 % more CPU than per-point commutators.)
    """
    return _POLYNOMIAL_MIN_POINTS_DAMPED if model.damped else _POLYNOMIAL_MIN_POINTS


def slab_steps(states):
    """Most Magnus steps whose pieces are held in memory at once for ``states`` = 2n states
    (about 1 GB at the peak): 50000 for the seed's 8 states."""
    return max(1, _MAX_MESH_ENTRIES // states**2)


def _slab_propagators(model, alpha, tau, x):
    """Product of the step propagators over the mesh points ``tau`` for every x = 1/Ω (or
    1/Ω²): shape (len(x), d, d).

    Every stage works through the steps in blocks whose matrices fit in the cache
    (:func:`_step_blocks`): the work is a few small products and many elementwise passes per
    step, and passes over whole meshes (tens of MB) ran at memory speed, about half the speed
    of the same passes on blocks (docs/theory.md §12.4). Each matrix gets the same arithmetic
    either way, so the blocks change no bit.
    """
    d = 2 * model.n_free
    mesh_steps = len(tau) - 1
    h = np.diff(tau)
    nodes = (tau[:-1, None] + _GAUSS3[None] * h[:, None]).ravel()
    pieces = np.empty((3, 3 * mesh_steps, d, d))
    for lo in range(0, 3 * mesh_steps, _PIECE_NODES):
        at = slice(lo, lo + _PIECE_NODES)
        mdl.canonical_pieces(model, alpha, nodes[at], out=pieces[:, at])
    pieces = pieces.reshape(3, mesh_steps, 3, d, d)
    a = _MatrixPolynomial(pieces if model.damped else pieces[[0, 2]])
    out = np.empty((len(x), d, d))
    chunk = max(1, _MAX_BATCH // (mesh_steps * d * d))
    if len(x) < polynomial_min_points(model):  # too few points to amortize the coefficients
        def generators_at(at, part):
            return magnus6_generators(_MatrixPolynomial(a.coef[:, at]).evaluate(part), h[at])
    else:
        generator = None
        for at in _step_blocks(len(a.coef) ** 2, mesh_steps, d):
            step = [_MatrixPolynomial(a.coef[:, at, i]) for i in range(3)]
            block = _magnus6(*step, h[at, None, None], _MatrixPolynomial.commutator).coef
            if generator is None:
                generator = np.empty((len(block), mesh_steps, d, d))
            generator[:, at] = block

        def generators_at(at, part):
            return _MatrixPolynomial(generator[:, at]).evaluate(part)
    for lo in range(0, len(x), chunk):
        part = x[lo : lo + chunk]
        generators = np.empty((len(part), mesh_steps, d, d))
        for at in _step_blocks(len(part), mesh_steps, d):
            generators[:, at] = generators_at(at, part)
        out[lo : lo + chunk] = chain_product(expm_batch(generators))
    return out


def _step_blocks(matrices_per_step, steps, d):
    """Slices of ``steps`` steps, each small enough that a block's matrices
    (``matrices_per_step`` of size d × d per step) fill about :data:`_CACHE_ENTRIES`."""
    size = max(1, _CACHE_ENTRIES // (matrices_per_step * d * d))
    return [slice(lo, lo + size) for lo in range(0, steps, size)]


def _reversible(model, alpha):
    """Undamped two-shaft models are time-reversible; a chain (:mod:`ujstab.chain`) says."""
    return model.reversible(alpha) if hasattr(model, "reversible") else not model.damped


def _mesh(model, alpha, steps, stop):
    """:func:`step_mesh`, or the chain's own mesh (docs/theory.md §13)."""
    if hasattr(model, "step_mesh"):
        return model.step_mesh(alpha, steps, stop)
    return step_mesh(alpha, steps, stop)


def step_angle(model, alpha):
    """The joint angle that sets the step count: α, or a chain's equivalent angle."""
    return model.step_alpha(alpha) if hasattr(model, "step_alpha") else alpha


def _to_state_coordinates(model, alpha, canonical):
    """Φ_z = S(0)⁻¹ Φ_w S(0): same multipliers, expressed for z = [x; x'] of docs/theory.md §5."""
    s = mdl.canonical_transform(model, alpha, 0.0)
    return np.linalg.solve(s, canonical @ s)


def dop853_monodromy(model, omega, alpha, rtol=1e-12):
    """Reference monodromy with scipy's DOP853 on the state form of docs/theory.md §5.

    Adaptive, so accurate to about ``rtol``, but 100–1000 times slower than Magnus-6.
    """
    from scipy.integrate import solve_ivp  # only the reference needs it (slow to import)

    d = 2 * model.n_free
    full = None if hasattr(model, "coefficients") else mdl.full_matrices(model)

    def rhs(tau, y):
        a = mdl.first_order_matrix(model, omega, alpha, [tau], full)[0]
        return (a @ y.reshape(d, d)).ravel()

    sol = solve_ivp(rhs, (0.0, mdl.PERIOD), np.eye(d).ravel(), method="DOP853",
                    rtol=rtol, atol=rtol)
    return sol.y[:, -1].reshape(d, d)


def monodromies(model, omegas, alpha, resolution=DEFAULT_RESOLUTION, method="magnus6"):
    """Monodromy matrices at every Ω in ``omegas`` for one joint angle.

    Returns ``(phi, steps)``: phi has shape (len(omegas), 2n, 2n) in the state z = [x; x'],
    steps the Magnus steps used per point. Points with equal step counts are batched.
    """
    _check_model(model)
    omegas = np.atleast_1d(ranges.check_array("omega", omegas, key="omegas"))
    alpha = ranges.check("alpha", alpha, key="alpha")
    resolution = ranges.check("resolution", resolution, key="resolution")
    ranges.check_choice(method, METHODS, "method")
    d = 2 * model.n_free
    if method == "dop853":
        phi = np.array([dop853_monodromy(model, w, alpha) for w in omegas]).reshape(-1, d, d)
        return phi, np.zeros(len(omegas), dtype=int)
    omega_max, damping_rate = model_rates(model)
    step_alpha = step_angle(model, alpha)
    steps = step_count(omegas, step_alpha, omega_max, resolution, damping_rate, d,
                       phase_joint(model))
    canonical = np.empty((len(omegas), d, d))
    steps = steps.copy()
    for count in np.unique(steps):
        where = np.flatnonzero(steps == count)
        group = omegas[where]
        phi = _canonical_monodromies(model, group, alpha, int(count))
        if _damping_dominated(group.min(), step_alpha, omega_max, damping_rate):
            count, phi = _self_checked(model, group, alpha, int(count), phi, d, resolution)
        canonical[where] = phi
        steps[where] = count
    return _to_state_coordinates(model, alpha, canonical), steps


_SELF_CHECK_SHARE = 0.25  # check by step doubling where damping sets this share of the steps
_SELF_CHECK_AGREEMENT = 1e-9  # |Δ max|ρ|| between S and 2S steps accepted (error ≈ Δ/63) at
# resolution 1; at a resolution r < 1 the claim grows as r⁻⁶ (docs/theory.md §14.2), and so
# does the agreement asked for
_RICHARDSON = 63.0  # 2⁶ − 1: for a sixth-order method, ρ(S/2) − ρ(S) ≈ 63 × (ρ(S) − ρ)


def _damping_dominated(omega, alpha, omega_max, damping_rate):
    """Whether the damping term of the step rule is at least :data:`_SELF_CHECK_SHARE` of it:
    the heavy-damping regime, where the rule is an empirical fit (docs/theory.md §14)."""
    if damping_rate <= 0:
        return False
    damped = _STEPS_DAMPED * (np.pi * damping_rate / omega) ** _DAMPED_POWER \
        * (1.0 + _STEPS_DAMPED_JOINT * np.sin(alpha))
    rest = _STEPS_BASE + _STEPS_PER_RADIAN * np.pi * omega_max / omega \
        + _STEPS_JOINT * (1.0 / np.cos(alpha) - 1.0)
    return damped >= _SELF_CHECK_SHARE * (damped + rest)


def _self_checked(model, omegas, alpha, steps, phi, states, resolution=DEFAULT_RESOLUTION):
    """The step count of a damping-dominated mesh group, checked on its hardest point (lowest
    Ω). First the cheap check: where max|ρ| with half the steps differs from the group's by at
    most :data:`_RICHARDSON` × the agreement (so the error of S steps is within the
    agreement, by Richardson's estimate), S stands. Otherwise step doubling: while max|ρ| with
    twice the steps differs by more than the agreement, the whole group is recomputed with
    twice the steps. The agreement is :data:`_SELF_CHECK_AGREEMENT`, times resolution⁻⁶ below
    resolution 1. Returns (steps, monodromies); raises SolverRangeError if the agreement
    needs more than MAX_STEPS."""
    def rho_max(monodromy):
        return np.max(np.abs(np.linalg.eigvals(monodromy)))

    probe = int(np.argmin(omegas))
    agreement = _SELF_CHECK_AGREEMENT / min(1.0, resolution) ** 6
    rho = rho_max(phi[probe])  # the probe's, at the group's S steps
    half = 8 * (steps // 16)
    if half >= 8:
        coarse_rho = rho_max(_canonical_monodromies(model, omegas[probe : probe + 1], alpha,
                                                    half)[0])
        if abs(rho - coarse_rho) <= _RICHARDSON * agreement * max(1.0, rho):
            return steps, phi
    while True:
        if 2 * steps > MAX_STEPS:
            raise SolverRangeError(
                f"Ω = {omegas[probe]:g} at α = {alpha:g} rad: the step-doubling check of this "
                f"heavily damped model does not agree within {MAX_STEPS} steps ({states} "
                "states); the damping is too heavy for this speed")
        fine_rho = rho_max(_canonical_monodromies(model, omegas[probe : probe + 1], alpha,
                                                  2 * steps)[0])
        if abs(fine_rho - rho) <= agreement * max(1.0, fine_rho):
            return steps, phi
        steps *= 2
        phi = _canonical_monodromies(model, omegas, alpha, steps)
        rho = rho_max(phi[probe])


def _check_model(model):
    if not (isinstance(model, mdl.Model) or hasattr(model, "coefficients")):
        raise ParameterError(f"must be a ujstab.model.Model, got {type(model).__name__}",
                             key="model")


def classify(multipliers, tolerance=DEFAULT_TOLERANCE):
    """Verdict and zone type from multipliers sorted by decreasing modulus (docs/theory.md §6).

    The critical multiplier is real and positive for a harmonic zone (period-π response), real
    and negative for a subharmonic zone (period 2π), and complex for a combination zone.
    Returns ``(stable, zone)`` with zone "" where stable.
    """
    critical = multipliers[0]
    if abs(critical) <= 1.0 + tolerance:
        return True, ""
    if abs(critical.imag) <= 1e-7 * abs(critical):
        return False, "harmonic" if critical.real > 0 else "subharmonic"
    return False, "combination"


def sorted_multipliers(phi):
    """Eigenvalues of each monodromy, sorted by decreasing modulus: (..., d) complex."""
    rho = np.linalg.eigvals(phi)
    order = np.argsort(-np.abs(rho), axis=-1, kind="stable")
    return np.take_along_axis(rho, order, axis=-1)


def analyze_point(model, omega, alpha, tolerance=DEFAULT_TOLERANCE,
                  resolution=DEFAULT_RESOLUTION, method="magnus6"):
    """Floquet analysis of one operating point (Ω, α); returns a :class:`FloquetResult`.

    Every argument is checked against ujstab/ranges.py first (a :class:`ParameterError`
    names the argument): Ω in (0, 1000], 0 ≤ α < π/2, ….
    """
    omega = ranges.check("omega", omega, key="omega")
    tolerance = ranges.check("tolerance", tolerance, key="tolerance")
    phi, steps = monodromies(model, [omega], alpha, resolution, method)
    rho = sorted_multipliers(phi[0])
    stable, zone = classify(rho, tolerance)
    return FloquetResult(float(omega), float(alpha), rho, float(abs(rho[0])), stable, zone,
                         tolerance, int(steps[0]), phi[0])
