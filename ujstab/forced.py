"""Periodic forced response of the linearized driveline (docs/theory.md §11).

The kinematic motion (θ = 0, φ = 0 in docs/theory.md §5's coordinates) is not a solution of the
exact equations of §9: linearized about it they read

    M(τ) x'' + C(τ) x' + K(τ) x = N(τ),
    N(τ) = −Gᵀ(τ) [η0'(τ) Mf 1₂ + Cf (1₁ + η0(τ) 1₂)],

with 1₁, 1₂ the indicator vectors of the nodes of shaft 1 and shaft 2 (full coordinates).
The first term is the inertia of shaft 2 (and of the output yoke) accelerated by the
non-uniform output speed, η0' = dη/dτ; the second is the drag of the mass-proportional
damping on the rigid rotation (stiffness-proportional damping does not see a rigid motion,
and Kf sees no twist along it). N is π-periodic, so wherever 1 is not a Floquet multiplier
the equations have exactly one π-periodic solution x_p: the forced response.

It comes from the same Magnus-6 propagation as the monodromy (:mod:`ujstab.floquet`): in the
canonical coordinates w = [x; p] the forcing enters as w' = A_w w + [0; N], which is linear
in the augmented state [w; 1]. Each step's propagator is the exponential of an augmented
Magnus generator [[Ω_k, v_k], [0, 0]] (the commutators keep that form), i.e. the step's matrix
E_k = exp(Ω_k), the same bits as the stability engine's, plus a vector c_k. One period gives
w(π) = Φ w(0) + c, and one linear solve (I − Φ) w0 = c the periodic initial state. Undamped
models are time-reversible also with the forcing (N is odd in τ), so half a period suffices,
as for the monodromy.

The maxima over a period of the twist and torque are located between the step points: the
two largest local maxima of the step values (:data:`PEAK_CANDIDATES`; undamped, those of the
half period, which the second half only mirrors) are each refined by quintic Hermite
interpolation of x (x, x', x'' at both ends of the two steps around it, x'' from the
equations of motion), evaluated on a fine sub-grid and sharpened by a parabola through the
best sub-grid point; the larger is the peak.

Quantities per point (all of the response, i.e. peak of the periodic solution):
    twist1 = max_τ |θ_2p − θ_0| [rad], twist2 = max_τ |φ_2q − φ_0| [rad] (φ_0 = η0 θ_2p),
    torque1 = max_τ |T1| [k1·rad] with T1 = k1 l1 ∂θ/∂s at the joint end of shaft 1: the
        strain of the last quadratic element there, T1/k1 = p (θ_2p−2 − 4 θ_2p−1 + 3 θ_2p).
A point is "resonant" (no numbers) where I − Φ is numerically singular (condition number
above :data:`CONDITION_LIMIT`) or the response exceeds :data:`TWIST_BOUND` in either twist.
"""

from dataclasses import dataclass

import numpy as np

from . import floquet
from . import model as mdl

TWIST_BOUND = 1.0
"""Largest forced twist [rad] reported as a number. Beyond it the response is "resonant": a
twist of a radian is far beyond the elastic range of any real shaft and beyond the small
deviations that the linearization about the kinematic motion assumes (docs/theory.md §10), so the
number would not describe the driveline."""
CONDITION_LIMIT = 1e12
"""Largest condition number of I − Φ accepted: beyond it a multiplier is at 1 to within
round-off (an undamped forced resonance) and the periodic solution is not determined."""
RESPONSES = ("finite", "resonant")
_REFINE = 16  # sub-grid points per step in the refinement of a peak
PEAK_CANDIDATES = 2
"""Local maxima of a signal's step values refined (docs/theory.md §11.3): a twist often has
two nearly equal extremes of opposite sign, and the largest step value alone can be the lower
one (its peak then up to about 4e-3 low where the two differ by less than the steps' sampling
error)."""
_BATCH_ENTRIES = floquet._MAX_BATCH
"""Matrix entries of step propagators held at once per chunk of points (10 MB, the product
tree's levels about as much again)."""
_PIECE_NODES = 768
"""Gauss nodes whose state matrix pieces are evaluated at once (:func:`_step_pieces`): small
enough that the model's temporaries stay in the cache, large enough to amortize its calls."""
_HELD_ENTRIES = 4 * _BATCH_ENTRIES
"""Matrix entries of product-tree levels held, over several meshes, before their periodic
starts and states are solved together (about 40 MB: a whole row of the seed's model)."""


# ---------------------------------------------------------------------------------------------
# The residual forcing

def coordinate_frame(model):
    """How the free coordinates x of ``model`` give the full coordinates y of docs/theory.md
    §3: y = Y0 x + η0(τ) x_k t. Returns (Y0 (N, n), t (N,), k).

    For the nodal model Y0 = G0 (G of §5 with its φ_0 entry zero), t = e_φ0 and k = 2p − 1
    (θ_2p among the free coordinates). For a reduced model (§12) Y0 = P0, t is shaft 2's
    rigid shape and k = 0 (ξ_0 is θ_2p). The forcing, the twists and the torque are read
    through it, so both kinds of model share one forced-response code.
    """
    if hasattr(model, "joint"):  # a reduced model (ujstab.reduction.ReducedModel)
        return model.shapes, model.joint, 0
    full = mdl.full_matrices(model)
    joint = np.zeros(full.mass.shape[0])
    joint[full.phi0] = 1.0
    return mdl.constraint_matrices(model, [0.0])[0], joint, full.theta_end - 1


def residual_forcing(model, alpha, tau, full=None):
    """N(τ) of docs/theory.md §11, split by power of 1/Ω: ``(N0, N1)``, N = N0 + N1/Ω.

    model : :class:`ujstab.model.Model` or a reduced model (§12); alpha : joint angle [rad];
    tau : times, shape (T,); full : the nodal model's :class:`ujstab.model.FullMatrices`.
    Returns two arrays of shape (T, n) in the model's free coordinates (those of
    docs/theory.md §5, or the reduced ones). N0 is the inertia of the non-uniform output
    speed, N1 the drag of mass-proportional damping.
    """
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    full = mdl.full_matrices(getattr(model, "full", model)) if full is None else full
    eta, eta1, _ = mdl.speed_ratio(tau, alpha)
    shaft2 = np.zeros(full.mass.shape[0])
    shaft2[full.shaft2] = 1.0
    # Yᵀ(η) v = Y0ᵀ v + η (t·v) e_k (coordinate_frame: η is the basis's only τ-dependent
    # part), and each bracket is a constant vector times a scalar of τ: no (T, n, N) arrays.
    shapes, joint, k = coordinate_frame(model)
    base = shapes.T  # (n, N)

    def projected(vector, scale):  # −Yᵀ(η) (scale ⊗ vector), (T, n)
        out = -np.outer(scale, base @ vector)
        out[:, k] -= eta * scale * (joint @ vector)
        return out

    mass2, drag1, drag2 = (full.mass @ shaft2, full.damping @ (1.0 - shaft2),
                           full.damping @ shaft2)
    inertial = projected(mass2, eta1)
    drag = projected(drag1, np.ones_like(eta)) + projected(drag2, eta)
    return inertial, drag


def _augmented_commutator(p, q):
    """[[A, f], [0, 0]] commuted with [[B, g], [0, 0]], given and returned by their top rows
    [A | f], [B | g] (..., d, d + 1): [AB − BA | A g − B f]. The first d columns of A [B | g]
    are the stability engine's A B (the same products, as in :func:`expm_augmented`), so the
    matrix part is its commutator's bits and the vector part rides along as a column."""
    d = p.shape[-2]
    ahead = p[..., :d] @ q  # [A B | A g]
    behind = q[..., :d] @ p  # [B A | B f]
    return ahead - behind


def _polynomial_commutator(p, q):
    """:func:`_augmented_commutator` of two polynomials in x with augmented coefficients
    (k, ..., d, d + 1) (:class:`ujstab.floquet._MatrixPolynomial`), term by term as the
    stability engine's :meth:`~ujstab.floquet._MatrixPolynomial.commutator`."""
    a, b = p.coef, q.coef
    out = np.zeros((len(a) + len(b) - 1,) + np.broadcast_shapes(a.shape[1:], b.shape[1:]))
    for i in range(len(a)):
        for j in range(len(b)):
            out[i + j] += _augmented_commutator(a[i], b[j])
    return floquet._MatrixPolynomial(out)


def _matvec(a, v):
    return np.einsum("...ij,...j->...i", a, v)


def _canonical_forcing(model, alpha, tau):
    """[0; N] split by powers of 1/Ω as the pieces of :func:`ujstab.model.canonical_pieces`:
    shape (3, T, 2n)."""
    n = model.n_free
    inertial, drag = residual_forcing(model, alpha, tau)
    out = np.zeros((3, len(np.atleast_1d(tau)), 2 * n))
    out[0, :, n:] = inertial
    out[1, :, n:] = drag
    return out


# ---------------------------------------------------------------------------------------------
# Results

@dataclass(frozen=True)
class ForcedResponse:
    """Periodic forced response of the linearized equations at a batch of points.

    omega : (B,) speeds Ω [-]; alpha : joint angle [rad].
    twist1, twist2 : (B,) peak |θ_2p − θ_0| and |φ_2q − φ_0| over a period; NaN where
        resonant. [rad]
    torque1 : (B,) peak torque of shaft 1 at the joint from its end element's strain; NaN
        where resonant. [k1·rad]
    resonant : (B,) True where the response does not exist or exceeds :data:`TWIST_BOUND`.
    condition : (B,) condition number of I − Φ (canonical coordinates). [-]
    initial_state : (B, 2n) z = [x; x'] of docs/theory.md §5 at τ = 0 on the periodic solution.
    monodromy : (B, 2n, 2n) Φ in z = [x; x'] (the same as :func:`ujstab.floquet.monodromies`).
    steps : (B,) Magnus steps per period.
    """

    omega: np.ndarray
    alpha: float
    twist1: np.ndarray
    twist2: np.ndarray
    torque1: np.ndarray
    resonant: np.ndarray
    condition: np.ndarray
    initial_state: np.ndarray
    monodromy: np.ndarray
    steps: np.ndarray

    @property
    def response(self):
        """(B,) "finite" or "resonant"."""
        return np.where(self.resonant, "resonant", "finite")


def signal_rows(model):
    """L (3, N): θ_2p − θ_0, φ_2q − φ_0 and T1/k1 as rows acting on the full coordinates y of
    docs/theory.md §3 (θ_0 = 0 is held; T1 the strain of shaft 1's last element at the
    joint). [rad, rad, k1·rad]"""
    p, _ = model.elements
    full = mdl.full_matrices(getattr(model, "full", model))
    rows = np.zeros((3, full.mass.shape[0]))
    rows[0, full.theta_end] = 1.0
    rows[1, -1], rows[1, full.phi0] = 1.0, -1.0
    for node, weight in ((2 * p - 2, 1.0), (2 * p - 1, -4.0), (2 * p, 3.0)):
        rows[2, node] = p * weight
    return rows


def signal_functionals(model):
    """(F, g, k): the signals of :func:`signal_rows` along x are x·F + η0 g x_k, with
    F (n, 3) = Y0ᵀ Lᵀ and g (3,) = L t in the frame of :func:`coordinate_frame`. Nodal:
    g = (0, −1, 0) (φ_0 = η0 θ_2p); reduced: g = 0 (t moves φ_0 and φ_2q alike)."""
    shapes, joint, k = coordinate_frame(model)
    rows = signal_rows(model)
    return shapes.T @ rows.T, rows @ joint, k


def torque_vector(model):
    """c with T1/k1 = c·x: the strain of shaft 1's last element at the joint, (n,). [-]"""
    return signal_functionals(model)[0][:, 2]


def response_signals(model, alpha, tau, x):
    """(θ_2p − θ_0, φ_2q − φ_0, T1/k1) along x of shape (..., T, n) at times tau (..., T).

    alpha broadcasts against the leading axes (shape (...,) or scalar). [rad, rad, k1·rad]
    """
    functionals, moving, k = signal_functionals(model)
    eta = mdl.speed_ratio_only(tau, np.asarray(alpha, dtype=float)[..., None])
    out = x @ functionals
    for j in np.flatnonzero(moving):
        out[..., j] += eta * moving[j] * x[..., k]
    return out


def _bracket_projections(model, candidates):
    """Two functionals per bracket that give its own signal: for x (…, n), q = x @ P has
    signal j of :func:`response_signals` as q0 − η q1, bracket c·3 + j (the rows of
    :func:`signal_functionals`: F_j, and −g_j on x_k). P is (3C, n, 2)."""
    functionals, moving, k = signal_functionals(model)
    rows = np.zeros((3, len(functionals), 2))
    rows[:, :, 0] = functionals.T
    rows[:, k, 1] = np.where(moving, -moving, 0.0)
    return np.tile(rows, (candidates, 1, 1))


def _projected_signals(tau, q, alpha):
    """Each bracket's own signal q0 − η q1 from projections q (B, 3C, m, 2) of
    :func:`_bracket_projections` at times tau (B, 3C, m); alpha (B,). (B, 3C, m)
    [rad, rad, k1·rad]"""
    eta = mdl.speed_ratio_only(tau, np.asarray(alpha, dtype=float)[:, None, None])
    return q[..., 0] - eta * q[..., 1]


def _hermite_basis(t):
    """Quintic Hermite basis on [0, 1] at t (m,): (6, m) for y0, h y0', h² y0'', y1, h y1',
    h² y1''."""
    t2, t3 = t * t, t**3
    t4, t5 = t3 * t, t3 * t2
    return np.array([1 - 10 * t3 + 15 * t4 - 6 * t5, t - 6 * t3 + 8 * t4 - 3 * t5,
                     0.5 * (t2 - 3 * t3 + 3 * t4 - t5), 10 * t3 - 15 * t4 + 6 * t5,
                     -4 * t3 + 7 * t4 - 3 * t5, 0.5 * (t3 - 2 * t4 + t5)])


def peak_brackets(tau, signals, candidates=None, half=False):
    """The step points around the ``candidates`` (default :data:`PEAK_CANDIDATES`) largest
    local maxima of |signal| and their two neighbours, for each point and signal.

    tau : (B, T + 1) step points of one period (the last is the first plus π); signals :
    (B, T + 1, K). Returns (nodes, times), each (B, C K, 3): bracket c K + k is around the
    c-th largest local maximum of signal k (the largest again where there are fewer), with
    the indices of the step points k − 1, k, k + 1 (modulo the period) and their times
    unwrapped across the period's end. :func:`refined_peaks` keeps the largest refined value
    of each signal's candidates.

    With ``half``, tau (B, T + 1) runs over half a period only, from 0 to π/2, of a signal
    that is odd about τ = π/2 (a reversible response, docs/theory.md §11.2): every extreme
    of its magnitude over the period is one of the half period's, so the maxima are searched
    among its inner points (no wrap), and the second candidate is a second extreme rather
    than the first one's mirror image at π − τ.
    """
    candidates = PEAK_CANDIDATES if candidates is None else int(candidates)
    count = tau.shape[1]
    if half:
        size = np.abs(signals)  # (B, T + 1, K)
        local = np.zeros(size.shape, bool)
        local[:, 1:-1] = (size[:, 1:-1] >= size[:, :-2]) & (size[:, 1:-1] >= size[:, 2:])
    else:
        size = np.abs(signals[:, :-1])  # (B, T, K); node T repeats node 0
        local = (size >= np.roll(size, 1, axis=1)) & (size >= np.roll(size, -1, axis=1))
    score = np.where(local, size, -np.inf)
    best = np.argsort(-score, axis=1, kind="stable")[:, :candidates]  # (B, C, K)
    best = np.where(np.isfinite(np.take_along_axis(score, best, axis=1)), best, best[:, :1])
    k = best.reshape(len(best), -1)  # (B, C K): bracket c K + k
    if half:  # inner points only: the neighbours are on the half period, nothing to unwrap
        k = np.clip(k, 1, count - 2)  # (no inner maximum only for a non-finite signal)
        nodes = np.stack([k - 1, k, k + 1], axis=-1)
        return nodes, np.take_along_axis(tau[:, None, :], nodes, axis=2)
    period = count - 1
    nodes = np.stack([(k - 1) % period, k, (k + 1) % period], axis=-1)
    times = np.take_along_axis(tau[:, None, :], nodes, axis=2)
    times[..., 0] -= np.where(k == 0, mdl.PERIOD, 0.0)
    times[..., 2] += np.where(nodes[..., 2] == 0, mdl.PERIOD, 0.0)
    return nodes, times


def refined_peaks(signals_at, times, x, dx, ddx, alpha, kinds=None):
    """Peaks of |signal| located between step points (docs/theory.md §11.3).

    times : (B, C K, 3) the step points around the C candidate maxima of each of the K
    signals (from :func:`peak_brackets`); x, dx, ddx : (B, C K, 3, n) the state and its first
    two τ-derivatives there. ``signals_at(tau, x, alpha)`` maps (B, C K, m), (B, C K, m, n)
    and α (B,) to the signals (B, C K, m, K); with ``kinds`` = K given, to each bracket's own
    signal only (B, C K, m) (bracket c K + k is signal k's). The two steps of each bracket
    are interpolated by quintic Hermite polynomials, sampled :data:`_REFINE` times per step,
    and the best sample is sharpened by the vertex of a parabola through it and its
    neighbours; each signal's peak is the largest over its candidates. Returns (B, K).
    """
    t = np.linspace(0.0, 1.0, _REFINE + 1)[1:]
    basis = _hermite_basis(t)  # (6, m)
    batch, brackets = x.shape[:2]
    h = (times[:, :, 1:] - times[:, :, :-1])[..., None]  # the two steps, (B, C K, 2, 1)
    coeffs = np.stack([x[:, :, :2], h * dx[:, :, :2], h * h * ddx[:, :, :2], x[:, :, 1:],
                       h * dx[:, :, 1:], h * h * ddx[:, :, 1:]], axis=3)  # (B, C K, 2, 6, n)
    # (m, 6) @ (6, n) per step: small products, which the BLAS runs on one thread.
    inner = (basis.T @ coeffs).reshape(batch, brackets, 2 * len(t), -1)
    xs = np.concatenate([x[:, :, :1], inner], axis=2)
    ts = np.concatenate([times[:, :, :1], (times[:, :, :2, None] + h * t).reshape(
        batch, brackets, -1)], axis=2)
    signals = signals_at(ts, xs, alpha)
    if kinds is None:
        kinds = signals.shape[-1]
        which = np.arange(brackets)
        values = np.moveaxis(np.abs(signals[:, which, :, which % kinds]), 0, 1)
    else:
        values = np.abs(signals)  # (B, C K, 2m + 1)
    j = np.clip(np.argmax(values, axis=-1), 1, values.shape[-1] - 2)[..., None]
    y0, y1, y2 = (np.take_along_axis(values, j + o, axis=-1)[..., 0] for o in (-1, 0, 1))
    curvature = y0 - 2.0 * y1 + y2
    top = values.max(axis=-1)
    with np.errstate(all="ignore"):
        vertex = y1 - 0.125 * (y2 - y0) ** 2 / curvature
    # A parabola through a peak curves down; elsewhere keep the best sample.
    peaks = np.where(curvature < 0, np.maximum(vertex, top), top)
    return peaks.reshape(len(peaks), -1, kinds).max(axis=1)


# ---------------------------------------------------------------------------------------------
# The periodic solution

def _step_pieces(model, alpha, starts, h):
    """The augmented state matrix at the Gauss nodes of the steps that start at ``starts``
    (S,) with lengths ``h`` (S,), by its top rows [A_w | f]: pieces (k, S, 3, d, d + 1) split
    by powers of x = 1/Ω (1/Ω² undamped: k = 2, else 3), the state matrix's the stability
    engine's bits.

    Everything here is pointwise in the steps, so the steps of several meshes can be
    evaluated together: one evaluation of the model for the meshes of a slab instead of one
    per mesh (a row meets 10–20 step counts)."""
    d = 2 * model.n_free
    nodes = (starts[:, None] + floquet._GAUSS3[None] * h[:, None]).ravel()
    pieces = np.empty((3, len(h) * 3, d, d + 1))
    for lo in range(0, len(nodes), _PIECE_NODES):  # in small batches: temporaries stay cached
        at = slice(lo, lo + _PIECE_NODES)
        mdl.canonical_pieces(model, alpha, nodes[at], out=pieces[:, at, :, :d])
    pieces[:, :, :, d] = _canonical_forcing(model, alpha, nodes)
    pieces = pieces.reshape(3, len(h), 3, d, d + 1)
    if not model.damped:  # A = P0 + P2/Ω²: a polynomial in 1/Ω² (P1 = 0); a view, no copy
        pieces = pieces[::2]
    return pieces


def _slab_steps(model, alpha, meshes, batched):
    """For each mesh of ``meshes`` (points (S_g + 1,), steps in all at most a slab), a
    function x ↦ the augmented step propagators [E_k | c_k] (B, S_g, d, d + 1) of that
    mesh for speed variables x (B,).

    The Ω-independent pieces of all the meshes are evaluated once here, and so, for the
    meshes flagged in ``batched`` (enough points on them), are the polynomial coefficients
    of their generators, as the stability engine does per mesh
    (:func:`ujstab.floquet._slab_propagators`).
    """
    bounds = np.cumsum([0] + [len(t) - 1 for t in meshes])
    h = np.concatenate([np.diff(t) for t in meshes])
    pieces = _step_pieces(model, alpha, np.concatenate([t[:-1] for t in meshes]), h)
    big = [g for g in range(len(meshes)) if batched[g]]
    generator = None
    if big:
        index = (slice(None) if len(big) == len(meshes) else
                 np.concatenate([np.arange(bounds[g], bounds[g + 1]) for g in big]))
        # one polynomial of the augmented generators' top rows [Ω_k | v_k], (k', S, d, d + 1),
        # formed in blocks of steps that fit in the cache (the same bits)
        chosen, lengths = pieces[:, index], h[index]
        for at in floquet._step_blocks(len(pieces) ** 2, len(lengths), pieces.shape[-2]):
            block = _generator_polynomial(chosen[:, at], lengths[at]).coef
            if generator is None:
                generator = np.empty((len(block), len(lengths)) + block.shape[2:])
            generator[:, at] = block
        first = dict(zip(big, np.cumsum([0] + [bounds[g + 1] - bounds[g] for g in big])))

    def steps_of(g):
        lo, hi = bounds[g], bounds[g + 1]
        part = None
        if batched[g]:
            part = floquet._MatrixPolynomial(generator[:, first[g] : first[g] + hi - lo])
        return lambda x: _affine_steps(x, pieces[:, lo:hi], h[lo:hi], part)

    return [steps_of(g) for g in range(len(meshes))]


def _speed_variable(model, omegas):
    """x = 1/Ω, or 1/Ω² undamped: the variable of the state matrix's polynomial."""
    omegas = np.asarray(omegas, dtype=float)
    return 1.0 / omegas if model.damped else 1.0 / omegas**2


def _generator_polynomial(pieces, h):
    """Augmented Magnus-6 generators [[Ω_k, v_k], [0, 0]] of all steps as one polynomial in x
    of their top rows [Ω_k | v_k] (coefficients (k', S, d, d + 1)), from the pieces of
    :func:`_step_pieces` (k, S, 3, d, d + 1)."""
    nodes3 = [floquet._MatrixPolynomial(pieces[:, :, i]) for i in range(3)]
    return floquet._magnus6(*nodes3, h[:, None, None], _polynomial_commutator)


def _affine_steps(x, pieces, h, generator=None):
    """Step propagators w ← E_k w + c_k over one mesh for the points of speed variable x
    (B,), as augmented steps [E_k | c_k] (B, S, d, d + 1).

    The augmented state matrix [[A_w, f], [0, 0]] is, like A_w, a polynomial in x, so the
    stability engine's Magnus-6 generator polynomial applies to it, on the top rows
    [A_w | f] (``pieces`` (k, S, 3, d, d + 1) of :func:`_step_pieces`): its matrix part is
    the engine's (same operations), its vector part rides along as a last column
    (:func:`_augmented_commutator`); the exponential is taken by :func:`expm_augmented`. With
    ``generator`` (this mesh's slice of :func:`_generator_polynomial`) the generators are
    evaluated from it; without, they are formed per point from the evaluated state matrix
    (cheaper for a few points, as the stability engine does).
    """
    steps, d = pieces.shape[1], pieces.shape[-2]
    chunk = max(1, floquet._MAX_BATCH // (steps * d * d))
    out = np.empty((len(x), steps, d, d + 1))
    for lo in range(0, len(x), chunk):
        part = x[lo : lo + chunk]
        gen = np.empty((len(part), steps, d, d + 1))
        # in blocks of steps that fit in the cache, as the stability engine (the same bits)
        for at in floquet._step_blocks(len(part), steps, d):
            if generator is None:
                nodes = floquet._MatrixPolynomial(pieces[:, at]).evaluate(part)
                gen[:, at] = floquet._magnus6(*[nodes[..., i, :, :] for i in range(3)],
                                              h[at, None, None], _augmented_commutator)
            else:
                gen[:, at] = floquet._MatrixPolynomial(generator.coef[:, at]).evaluate(part)
        out[lo : lo + chunk] = expm_augmented(gen)
    return out


def expm_affine(x, v):
    """exp([[x, v], [0, 0]]) = [[E, c], [0, 1]] for stacks x (..., d, d) and v (..., d).

    Returns (E, c): views of :func:`expm_augmented` applied to [x | v].
    """
    augmented = expm_augmented(np.concatenate([x, v[..., None]], axis=-1))
    return augmented[..., :-1], augmented[..., -1]


def expm_augmented(generator):
    """exp of [[x, v], [0, 0]] given by its top rows [x | v] (..., d, d + 1): the top rows
    [E | c] of [[E, c], [0, 1]], (..., d, d + 1).

    E is computed as :func:`ujstab.floquet.expm_batch` does (the same scaling by the 1-norm of
    x, degree-16 Taylor polynomial and squarings, with the same products), so it agrees with
    it to round-off (bit for bit where the BLAS forms the first d columns of a d × (d + 1)
    product as it forms a d × d one, as it does for the seed's sizes). c = φ1(x) v with
    φ1(x) = Σ_j x^j/(j + 1)! rides along as the last column of every product: the
    Paterson–Stockmeyer powers [x^i | x^(i−1) v], the Horner steps x⁴ [E | c] and the
    squarings E [E | c] + [0 | c]. So the particular solution costs one column more per
    product instead of separate matrix–vector passes. The truncation error of c relative to
    |v| is that of E (below 3e-15), whatever the size of v.
    """
    d = generator.shape[-2]
    norm = np.max(np.sum(np.abs(generator[..., :d]), axis=-2))
    squarings = max(0, int(np.ceil(np.log2(norm)))) if norm > 1.0 else 0
    if generator.size <= floquet._CACHE_ENTRIES:
        return _scaled_augmented(generator, squarings)
    # in blocks that fit in the cache, as expm_batch (each matrix: the same arithmetic)
    flat = generator.reshape(-1, d, d + 1)
    out = np.empty_like(flat)
    for at in floquet._step_blocks(1, len(flat), d):
        out[at] = _scaled_augmented(flat[at], squarings)
    return out.reshape(generator.shape)


def _scaled_augmented(generator, squarings):
    """:func:`expm_augmented` of [x | v] (..., d, d + 1) scaled by 2^-squarings, squared
    back."""
    d = generator.shape[-2]
    p1 = generator / 2.0**squarings if squarings else generator  # [x | v]
    p2 = p1[..., :d] @ p1  # [x² | x v]
    p3 = p2[..., :d] @ p1  # [x³ | x² v]
    p4 = p2[..., :d] @ p2  # [x⁴ | x³ v]
    p0 = np.zeros(d + 1)[None].repeat(d, axis=0)
    p0[:, :d] = np.eye(d)  # [I | 0]
    coef = _TAYLOR
    # E = Σ_{j≤16} x^j/j! and c = Σ_{j≤15} x^j v/(j + 1)!, in blocks of four powers; the
    # vector column of block k needs one term more (x³ v/(4k + 4)!, the last column of p4)
    # than the columns [x^i | x^(i−1) v] give. The sums and products are those of
    # expm_batch, into four buffers reused throughout (fewer large temporaries).
    result, spare, summed, term = (np.empty_like(p2) for _ in range(4))

    def block(k):  # [Σ_{i<4} coef[4k+i] x^i | Σ_{i<4} coef[4k+i+1] x^i v] into ``summed``
        out = np.multiply(p1, coef[4 * k + 1], out=summed)
        out += coef[4 * k] * p0
        out += np.multiply(p2, coef[4 * k + 2], out=term)
        out += np.multiply(p3, coef[4 * k + 3], out=term)
        return out

    x4 = p4[..., :d]
    np.copyto(result, block(3))
    result += np.multiply(p4, coef[16], out=term)
    for k in (2, 1, 0):
        result, spare = np.matmul(x4, result, out=spare), result
        result += block(k)
        result[..., d] += coef[4 * k + 4] * p4[..., d]
    for _ in range(squarings):
        result, spare = np.matmul(result[..., :d], result, out=spare), result
        result[..., d] += spare[..., d]
    return result


_TAYLOR = 1.0 / np.cumprod(np.concatenate([[1.0], np.arange(1.0, 17.0)]))  # 1/k!, k ≤ 16


def _identity_steps(count, d, lead):
    """``count`` identity steps [I | 0] with leading shape (lead, count, d, d + 1)."""
    eye = np.zeros((d, d + 1))
    eye[:, :d] = np.eye(d)
    return np.broadcast_to(eye, (lead, count, d, d + 1))


def product_tree(mats, vecs):
    """Compose affine steps w ← E_k w + c_k along the step axis, (B, S, d, d) and (B, S, d),
    by pairwise reduction (as :func:`ujstab.floquet.chain_product` for the matrices).

    Returns ((Φ, c), levels): the one-period map w(S) = Φ w(0) + c and the tree's levels,
    which :func:`prefix_states` walks back down.
    """
    total, levels = _augmented_tree(np.concatenate([mats, vecs[..., None]], axis=-1))
    return (total[:, :, :-1], total[:, :, -1]), levels


def _augmented_tree(steps):
    """:func:`product_tree` on augmented steps [E_k | c_k] (B, S, d, d + 1): one product
    E' [E | c] + [0 | c'] per pair. Returns ([Φ | c] (B, d, d + 1), levels)."""
    d = steps.shape[-2]
    levels = []
    while steps.shape[1] > 1:
        if steps.shape[1] % 2:
            steps = np.concatenate([steps, _identity_steps(1, d, len(steps))], axis=1)
        levels.append(steps)
        later = steps[:, 1::2]
        pair = later[..., :d] @ steps[:, 0::2]
        pair[..., d] += later[..., d]
        steps = pair
    return steps[:, 0], levels


def prefix_states(levels, total, start, count):
    """States at all ``count`` + 1 step points from ``start`` (B, d): a down-sweep of the
    product tree (log S batched products instead of S sequential ones). (B, S + 1, d).
    ``total`` is (Φ, c) of the whole tree.

    The states are carried as [w; 1] (a column), so that each left child's step [E | c]
    applies to them in one product, E w + c."""
    d = start.shape[-1]
    batch = len(start)
    states = np.ones((batch, 1, d + 1, 1))  # [w; 1] at the starts of the current level's blocks
    states[:, 0, :d, 0] = start
    for steps in reversed(levels):
        half = steps.shape[1] // 2
        both = np.empty((batch, half, 2, d + 1, 1))  # each block's start, after its left child
        both[:, :, 0] = states[:, :half]  # (the states of padding blocks dropped)
        both[:, :, 1, d] = 1.0
        np.matmul(steps[:, 0::2], both[:, :, 0], out=both[:, :, 1, :d])
        states = both.reshape(batch, -1, d + 1, 1)
    last = _matvec(total[0], start) + total[1]
    return np.concatenate([states[:, :count, :d, 0], last[:, None]], axis=1)


def _safe_inverse(matrix):
    try:
        return np.linalg.inv(matrix)
    except np.linalg.LinAlgError:
        return np.full(matrix.shape, np.inf)


def _compose(later, earlier):
    """[E' | c'] after [E | c]: [E' E | E' c + c'], for stacks (..., d, d + 1)."""
    d = later.shape[-2]
    out = later[..., :d] @ earlier
    out[..., d] += later[..., d]
    return out


def _periodic_start(model, total):
    """The periodic solution's start from the map [Φ | c] over the mesh (B, d, d + 1); the
    mesh is half a period for undamped models. Returns the canonical one-period Φ (B, d, d),
    cond(I − Φ) (B,), the solvable mask (B,) and w0 (B, d) (zero where not solvable)."""
    n = model.n_free
    d = 2 * n
    phi, c = total[..., :d], total[..., d]
    if not model.damped:
        # Φ(π) = R Φ_h⁻¹ R Φ_h and c(π) = R Φ_h⁻¹ (R + I) c_h (reversibility, theory §11).
        r = floquet.reversal(n)
        inverse = np.linalg.inv(phi)
        jump = np.zeros_like(c)
        jump[:, :n] = 2.0 * c[:, :n]
        c = np.einsum("ij,bjk,bk->bi", r, inverse, jump)
        phi = r @ inverse @ r @ phi
    system = np.eye(d) - phi
    w0 = np.zeros((len(total), d))
    try:
        inverse = np.linalg.inv(system)
    except np.linalg.LinAlgError:  # an exactly singular one among them: one at a time
        inverse = np.array([_safe_inverse(m) for m in system])
    # 1-norm condition number from the inverse that also gives the solution.
    condition = np.abs(system).sum(axis=1).max(axis=1) * np.abs(inverse).sum(axis=1).max(axis=1)
    solvable = np.isfinite(condition) & (condition < CONDITION_LIMIT)
    w0[solvable] = _matvec(inverse[solvable], c[solvable])
    return phi, condition, solvable, w0


def _chunk_points(count, d):
    """Points per chunk on a mesh of ``count`` steps: about :data:`_BATCH_ENTRIES` matrix
    entries of step propagators at once."""
    return max(1, _BATCH_ENTRIES // (count * d * d))


def _mesh_trees(model, x, count, steps_of):
    """The product trees of the points of speed variables x (B,) that share one step mesh of
    ``count`` steps, whose augmented step propagators ``steps_of(x)`` gives
    (:func:`_slab_steps`), in chunks of points: yields (first, [Φ | c], levels) per chunk,
    ``first`` the chunk's first index into x. A chunk holds about :data:`_BATCH_ENTRIES`
    matrix entries of step propagators (and the product tree's levels over them)."""
    chunk = _chunk_points(count, 2 * model.n_free)
    for lo in range(0, len(x), chunk):
        total, levels = _augmented_tree(steps_of(x[lo : lo + chunk]))
        yield lo, total, levels


def _solved_trees(model, trees):
    """The periodic solutions of a batch of product trees of several meshes at once: ``trees``
    is a list of (points, mesh, [Φ | c], levels) from :func:`_mesh_trees`. One periodic start
    for all their points (:func:`_periodic_start`), then each tree's down-sweep. Yields
    (points, mesh, Φ, cond, solvable, states) per tree, states the canonical states at the
    mesh points (b, S + 1, 2n)."""
    d = 2 * model.n_free
    phi, condition, solvable, w0 = _periodic_start(
        model, np.concatenate([total for _, _, total, _ in trees]))
    lo = 0
    for points, mesh, total, levels in trees:
        hi = lo + len(total)
        states = prefix_states(levels, (total[..., :d], total[..., d]), w0[lo:hi], len(mesh) - 1)
        yield points, mesh, phi[lo:hi], condition[lo:hi], solvable[lo:hi], states
        lo = hi


def _long_mesh_responses(model, alpha, x, tau, batched):
    """:func:`_mesh_responses` for a mesh ``tau`` longer than a slab
    (:func:`ujstab.floquet.slab_steps`; only large models need such meshes), slab by slab so
    that memory stays bounded: the slabs' maps first (each slab's pieces evaluated once for
    all points), then, from the periodic start, the states slab by slab (the steps computed
    a second time). Yields one chunk of all points."""
    d = 2 * model.n_free
    count = len(tau) - 1
    slab = floquet.slab_steps(d)
    chunk = _chunk_points(slab, d)
    starts = range(0, len(x), chunk)
    bounds = list(range(0, count, slab)) + [count]
    total = None
    for a, b in zip(bounds[:-1], bounds[1:]):
        (steps_of,) = _slab_steps(model, alpha, [tau[a : b + 1]], [batched])
        part = np.concatenate([_augmented_tree(steps_of(x[lo : lo + chunk]))[0] for lo in starts])
        total = part if total is None else _compose(part, total)
    phi, condition, solvable, w0 = _periodic_start(model, total)
    states = np.empty((len(x), count + 1, d))
    states[:, 0] = w0
    for a, b in zip(bounds[:-1], bounds[1:]):
        (steps_of,) = _slab_steps(model, alpha, [tau[a : b + 1]], [batched])
        for lo in starts:
            part, levels = _augmented_tree(steps_of(x[lo : lo + chunk]))
            states[lo : lo + chunk, a : b + 1] = prefix_states(
                levels, (part[..., :d], part[..., d]), states[lo : lo + chunk, a], b - a)
    yield 0, phi, condition, solvable, states


def _slab_batches(counts, meshes, slab):
    """The step counts in groups whose meshes have at most ``slab`` steps together (a mesh
    longer than a slab alone), so that their pieces are evaluated together."""
    batches, current, total = [], [], 0
    for count, mesh in zip(counts, meshes):
        steps = len(mesh) - 1
        if current and total + steps > slab:
            batches.append(current)
            current, total = [], 0
        current.append(count)
        total += steps
    return batches + ([current] if current else [])


def _state_brackets(model, alpha, solved):
    """:func:`response_signals` and :func:`peak_brackets` along the periodic solutions of
    several meshes at once. ``solved`` is a list of (tau (T_g + 1,), states (b_g, T_g + 1,
    2n)) on the meshes: a whole period for damped models (the last point repeats the first),
    half a period for undamped ones. There w(π − τ) = −R w(τ) (docs/theory.md §11.2): x is odd
    about τ = π/2 and vanishes at 0 and π/2, and so do the three signals, so their extremes
    over a period are those of the half period's inner points, each mirrored once more in the
    second half, which is therefore never formed (and the second candidate is a second
    extreme, not the mirror image of the first). The signals of all the points' states are
    formed in a few calls for all meshes, their :data:`PEAK_CANDIDATES` largest local maxima
    by an argmax per mesh (ties to the earlier step point, as in :func:`peak_brackets`).
    Returns (nodes, times, around): the bracketing step points (P, C K, 3) (indices into each
    point's own mesh), their times unwrapped across the period's end (P, C K, 3) and the
    states there (P, C K, 3, 2n)."""
    n = model.n_free
    cyclic = model.damped
    lengths = np.array([len(tau) for tau, _ in solved])
    counts = np.array([len(states) for _, states in solved])
    flat = np.concatenate([states.reshape(-1, 2 * n) for _, states in solved])
    # θ_2p − θ_0, φ_2q − φ_0 and T1/k1 (:func:`signal_functionals`), per state (η once per
    # mesh); each a sum over the coordinates it uses (one for a nodal model's twists).
    eta = np.concatenate([np.tile(mdl.speed_ratio_only(tau, alpha), len(states))
                          for tau, states in solved])
    functionals, moving, k = signal_functionals(model)
    size = np.empty((len(flat), 3))
    for j in range(3):
        size[:, j] = sum(functionals[i, j] * flat[:, i]
                         for i in np.flatnonzero(functionals[:, j]))
        if moving[j]:
            size[:, j] += eta * moving[j] * flat[:, k]
    np.abs(size, out=size)
    # Local maxima: not below either neighbour. Over each period's T step points cyclically
    # (its last point repeats the first and is dropped); over the inner points of each half
    # period (its ends dropped).
    per = np.repeat(lengths, counts)  # states of each point, end to end
    starts = np.cumsum(per) - per  # each point's first state
    ends = starts + per - 1
    before, after = np.empty(size.shape, bool), np.empty(size.shape, bool)
    before[1:] = size[1:] >= size[:-1]
    after[:-1] = size[:-1] >= size[1:]
    if cyclic:
        before[starts] = size[starts] >= size[ends - 1]
        after[ends - 1] = size[ends - 1] >= size[starts]
    score = np.where(before & after, size, -np.inf)
    score[ends] = -np.inf
    if not cyclic:
        score[starts] = -np.inf
    # The largest maxima of each point's signals, earliest among equals: one mesh at a time,
    # whose points' states are (b, T + 1) blocks.
    k, lo = [], 0
    for length, count in zip(lengths, counts):
        block = score[lo : lo + length * count].reshape(count, length, 3)
        lo += length * count
        rows, signal = np.arange(count)[:, None], np.arange(3)[None]
        picks = []
        for _ in range(PEAK_CANDIDATES):
            pick = np.argmax(block, axis=1)  # (b, K)
            none = ~np.isfinite(block[rows, pick, signal])
            picks.append(np.where(none, picks[0] if picks else int(not cyclic), pick))
            block[rows, picks[-1], signal] = -np.inf
        k.append(np.concatenate(picks, axis=1))  # (b, C K): bracket c K + k
    k = np.concatenate(k)
    nodes = np.stack([k - 1, k, k + 1], axis=-1)
    if cyclic:
        nodes %= np.repeat(lengths - 1, counts)[:, None, None]
    index = starts[:, None, None] + nodes
    times = np.concatenate([np.tile(tau, len(states)) for tau, states in solved])[index]
    if cyclic:
        times[..., 0] -= np.where(k == 0, mdl.PERIOD, 0.0)
        times[..., 2] += np.where(nodes[..., 2] == 0, mdl.PERIOD, 0.0)
    return nodes, times, flat[index]


def _mesh_derivatives(model, alpha, tau):
    """The τ-dependent pieces of x' = M⁻¹(p − B x) and x'' = M⁻¹(N − C x' − K x) at the
    step points ``tau`` (T,) of all meshes: they do not depend on Ω, so they are evaluated
    once per row and gathered at each point's peak brackets (:func:`_bracket_derivatives`)."""
    co = mdl.coefficients(model, tau, alpha)
    inertial, drag = residual_forcing(model, alpha, tau)
    return (np.linalg.inv(co.mass), co.gyro, co.damping_free, co.damping, co.stiffness0,
            co.stiffness1, co.stiffness2, inertial, drag)


def _bracket_derivatives(model, omegas, pieces, nodes, around):
    """x, x', x'' from the canonical states ``around`` (B, K, 3, 2n) at the step points
    ``nodes`` (B, K, 3) (indices into the times of the pieces of :func:`_mesh_derivatives`),
    for points of speed ``omegas`` (B,) (docs/theory.md §5 with the forcing). Each (B, K, 3, n)."""
    n = model.n_free
    minv, gyro, damping_free, damping, k0, k1, k2, inertial, drag = (
        piece[nodes] for piece in pieces)
    w = (1.0 / np.asarray(omegas, dtype=float))[:, None, None, None]  # against (B, K, 3, n)
    wm = w[..., None]  # against (B, K, 3, n, n)
    x, p = around[..., :n], around[..., n:]
    dx = _matvec(minv, p - _matvec(gyro, x))
    rhs = (inertial + drag * w - _matvec(damping_free + damping * wm, dx)
           - _matvec(k0 + (k1 + k2 * wm) * wm, x))
    return x, dx, _matvec(minv, rhs)


def _periodic_responses(model, omegas, alpha, steps):
    """The periodic solutions of :func:`forced_responses` at ``omegas`` (B,) with the step
    counts ``steps`` (B,): canonical Φ (B, 2n, 2n), cond(I − Φ) (B,), the canonical start
    w0 (B, 2n; NaN where not solvable) and the three peaks (B, 3; NaN there)."""
    size = len(omegas)
    n = model.n_free
    d = 2 * n
    canonical = np.empty((size, d, d))
    condition = np.empty(size)
    w0 = np.full((size, d), np.nan)
    x = _speed_variable(model, omegas)
    reversible = not model.damped
    stop = mdl.PERIOD / 2 if reversible else mdl.PERIOD
    # Per mesh, in chunks of points: the periodic solution and the brackets of its peaks;
    # the peaks are then refined for all points at once, from pieces evaluated once on the
    # step points that bracket a peak.
    index, brackets, around, times, periods = [], [], [], [], []
    offset = 0
    counts = [int(c) for c in np.unique(steps)]
    meshes = {c: floquet.step_mesh(alpha, c // 2 if reversible else c, stop) for c in counts}
    members = {c: np.flatnonzero(steps == c) for c in counts}
    batched = {c: len(members[c]) >= floquet.polynomial_min_points(model) for c in counts}
    slab = floquet.slab_steps(d)
    trees, tree_offsets, held = [], [], 0

    def take(found, mesh_offsets):
        # found: (points, mesh, Φ, cond, solvable, states) per chunk; mesh_offsets: where each
        # chunk's mesh starts in the concatenated periods
        solved, solved_offsets = [], []
        for (part, mesh, phi, cond, solvable, states), at in zip(found, mesh_offsets):
            canonical[part], condition[part] = phi, cond
            if solvable.any():
                states = states[solvable]
                w0[part[solvable]] = states[:, 0]
                index.append(part[solvable])
                solved.append((mesh, states))
                solved_offsets.append(np.full(len(states), at))
        if solved:
            nodes, bracket_times, states = _state_brackets(model, alpha, solved)
            around.append(states)
            brackets.append(nodes + np.concatenate(solved_offsets)[:, None, None])
            times.append(bracket_times)

    for batch in _slab_batches(counts, [meshes[c] for c in counts], slab):
        long = len(meshes[batch[0]]) - 1 > slab
        if not long:
            steps_of = _slab_steps(model, alpha, [meshes[c] for c in batch],
                                   [batched[c] for c in batch])
        for g, count in enumerate(batch):
            where, mesh = members[count], meshes[count]
            at = offset
            periods.append(mesh)
            offset += len(periods[-1])
            if long:
                found = [(where, mesh) + chunk[1:] for chunk in
                         _long_mesh_responses(model, alpha, x[where], mesh, batched[count])]
                take(found, [at] * len(found))
                continue
            for first, total, levels in _mesh_trees(model, x[where], len(mesh) - 1, steps_of[g]):
                trees.append((where[first : first + len(total)], mesh, total, levels))
                tree_offsets.append(at)
                held += sum(level.size for level in levels)
                if held > _HELD_ENTRIES:  # bounded memory: solve the trees held so far
                    take(_solved_trees(model, trees), tree_offsets)
                    trees, tree_offsets, held = [], [], 0
    if trees:
        take(_solved_trees(model, trees), tree_offsets)
    peaks = np.full((size, 3), np.nan)
    if index:
        index = np.concatenate(index)
        # The pieces only at the step points that bracket a peak candidate (27 per point at
        # most).
        used, nodes = np.unique(np.concatenate(brackets), return_inverse=True)
        pieces = _mesh_derivatives(model, alpha, np.concatenate(periods)[used])
        # x′, x″ once per point and step point (the candidates' brackets share many)
        nodes = nodes.reshape(len(index), -1, 3)
        key = np.arange(len(index))[:, None, None] * len(used) + nodes
        _, first, again = np.unique(key, return_index=True, return_inverse=True)
        point = first // nodes[0].size
        x, dx, ddx = (v[:, 0, 0][again.reshape(nodes.shape)] for v in _bracket_derivatives(
            model, omegas[index][point], pieces, nodes.reshape(-1)[first][:, None, None],
            np.concatenate(around).reshape(-1, 2 * n)[first][:, None, None]))
        # each bracket's signal is a functional of x (and τ): interpolate only its two rows
        rows = _bracket_projections(model, PEAK_CANDIDATES)  # (3C, n, 2)
        peaks[index] = refined_peaks(
            _projected_signals, np.concatenate(times), x @ rows, dx @ rows, ddx @ rows,
            np.full(len(index), float(alpha)), kinds=3)
    return canonical, condition, w0, peaks


def forced_responses(model, omegas, alpha, resolution=floquet.DEFAULT_RESOLUTION):
    """The periodic forced response at every Ω of ``omegas`` for one joint angle α [rad].

    ``model`` is a :class:`ujstab.model.Model` or a reduced model (docs/theory.md §12: the
    response is read through its basis, :func:`coordinate_frame`). Uses the stability
    engine's step counts and meshes (``resolution`` as there). Returns a
    :class:`ForcedResponse`; its monodromies are :func:`ujstab.floquet.monodromies`' (the
    top-left block of the same augmented products, the same bits).
    """
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    size = len(omegas)
    n = model.n_free
    d = 2 * n
    # The stability engine's step rule, damping term included (docs/theory.md §14.1).
    omega_max, damping_rate = floquet.model_rates(model)
    steps = floquet.step_count(omegas, alpha, omega_max, resolution, damping_rate, d,
                               floquet.phase_joint(model)).copy()
    canonical, condition, w0, peaks = _periodic_responses(model, omegas, alpha, steps)
    first_counts = steps.copy()
    for count in np.unique(first_counts):
        where = np.flatnonzero(first_counts == count)
        if not floquet._damping_dominated(omegas[where].min(), alpha, omega_max, damping_rate):
            continue
        # heavy damping: the engine's step-doubling self-check on the mesh's lowest Ω, from
        # the monodromy just propagated (the engine's own bits); a mesh whose count it
        # doubles is propagated again, alone, as the engine does
        low = where[[np.argmin(omegas[where])]]
        settled, _ = floquet._self_checked(model, omegas[low], alpha, int(count),
                                           canonical[low], d, resolution)
        if settled != count:
            steps[where] = settled
            again = _periodic_responses(model, omegas[where], alpha, steps[where])
            for whole, part in zip((canonical, condition, w0, peaks), again):
                whole[where] = part
    s = mdl.canonical_transform(model, alpha, 0.0)
    monodromy = np.linalg.solve(s, canonical @ s)
    z0 = np.full((size, d), np.nan)
    known = np.all(np.isfinite(w0), axis=1)
    if known.any():
        # one solve per point: a point's start does not depend on the points beside it
        z0[known] = np.linalg.solve(s, w0[known][:, :, None])[:, :, 0]
    with np.errstate(invalid="ignore"):
        resonant = ~np.all(np.isfinite(peaks), axis=1) | (np.max(
            np.where(np.isfinite(peaks[:, :2]), peaks[:, :2], np.inf), axis=1) > TWIST_BOUND)
    peaks[resonant] = np.nan
    return ForcedResponse(omegas, float(alpha), peaks[:, 0], peaks[:, 1], peaks[:, 2],
                          resonant, condition, z0, monodromy, steps)


def joined(parts, size):
    """One :class:`ForcedResponse` of ``size`` points from ``parts``, a list of
    (ForcedResponse, indices) that cover them: the responses of the speed groups of a
    reduced model under ``modes = "auto"`` (:func:`ujstab.reduction.speed_groups`), each with
    its own basis. ``initial_state`` and ``monodromy`` are those of the largest basis's size,
    NaN beyond a point's own basis (whose coordinates they are)."""
    d = max(found.monodromy.shape[-1] for found, _ in parts)
    omega, twist1, twist2, torque1, condition = (np.empty(size) for _ in range(5))
    resonant = np.empty(size, bool)
    steps = np.empty(size, int)
    initial_state = np.full((size, d), np.nan)
    monodromy = np.full((size, d, d), np.nan)
    for found, where in parts:
        k = found.monodromy.shape[-1]
        for whole, part in ((omega, found.omega), (twist1, found.twist1),
                            (twist2, found.twist2), (torque1, found.torque1),
                            (condition, found.condition), (resonant, found.resonant),
                            (steps, found.steps)):
            whole[where] = part
        initial_state[where, :k] = found.initial_state
        monodromy[where, :k, :k] = found.monodromy
    return ForcedResponse(omega, parts[0][0].alpha, twist1, twist2, torque1, resonant,
                          condition, initial_state, monodromy, steps)


def forced_response(model, omega, alpha, resolution=floquet.DEFAULT_RESOLUTION):
    """The forced response at one point (Ω [-], α [rad]): a :class:`ForcedResponse` of one."""
    return forced_responses(model, [omega], alpha, resolution)
