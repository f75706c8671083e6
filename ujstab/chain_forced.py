"""Periodic forced response of a chain of shafts and joints (docs/theory.md §13.7).

The kinematic motion of a chain (every shaft turning rigidly with its joint's output, shaft s
at the cumulative speed c_s of docs/theory.md §13.2) is not a solution of its exact equations:
inserted into them it leaves the residual forcing

    N(τ) = −Gᵀ(τ) [Mf a(τ) + Cf v(τ)],      a = Σ_s c_s' 1_s,   v = Σ_s c_s 1_s,

with 1_s the indicator of shaft s's nodes (full coordinates) and G(τ) the chain's constraint
matrix of §13.3 (Kf sees no twist along the rigid motion). The first term is the inertia of
every shaft accelerated by the non-uniform speed its joints give it, the second the drag of
mass-proportional damping on the rigid rotation. For two shafts it is docs/theory.md §11.1's
N. The periodic solution of M x'' + C x' + K x = N comes from the Magnus-6 propagation of
the augmented state [w; 1] exactly as in :mod:`ujstab.forced` (whose public pieces are used:
:func:`ujstab.forced.expm_affine`, :func:`~ujstab.forced.product_tree`,
:func:`~ujstab.forced.prefix_states`, :func:`~ujstab.forced.peak_brackets`,
:func:`~ujstab.forced.refined_peaks`): here the Magnus generator of the augmented matrix
[[A_w, f], [0, 0]] is formed by the stability engine's own formula on (2n + 1)-square
matrices, whose commutators keep that form.

A reduced chain (docs/theory.md §13.6) is handled alike with its basis P(τ) in place of G(τ):
y = P ξ, so N_r = −Pᵀ [Mf a + Cf v] and every quantity is read from y = P ξ.

Quantities per point (peaks over a period, located between the step points as in §11.3):
    twist[s] = max_τ |y(end of shaft s) − y(start of shaft s)| [rad], s = 1..S;
    torque[j] = max_τ |T_j| [k1·rad], T_j the torque shaft j carries at joint j from the
        strain of its last element, T_j/k1 = μ_j n_j (y_end−2 − 4 y_end−1 + 3 y_end).
twist[1], twist[2] and torque[1] are the two-shaft model's twist1, twist2 and torque1.
"""

from dataclasses import dataclass

import numpy as np

from . import chain as chn
from . import floquet, forced
from . import model as mdl


@dataclass(frozen=True)
class ChainForcedResponse:
    """Periodic forced response of a chain at a batch of points (arrays over B points).

    omega : (B,) speeds Ω [-]; alpha : the engine's α [rad] (the chain's ``axis`` applies).
    twist : (B, S) peak twist of each shaft over a period, NaN where resonant. [rad]
    torque : (B, J) peak torque each joint's input shaft carries there, NaN where resonant.
        [k1·rad]
    resonant : (B,) True where the response does not exist (cond(I − Φ) above
        :data:`ujstab.forced.CONDITION_LIMIT`) or a twist exceeds
        :data:`ujstab.forced.TWIST_BOUND`.
    condition : (B,) condition number of I − Φ (canonical coordinates). [-]
    initial_state : (B, 2n) z = [x; x'] at τ = 0 on the periodic solution.
    monodromy : (B, 2n, 2n) Φ in z = [x; x'] (the same, to round-off, as
        :func:`ujstab.floquet.monodromies`).
    steps : (B,) Magnus steps per period.
    """

    omega: np.ndarray
    alpha: float
    twist: np.ndarray
    torque: np.ndarray
    resonant: np.ndarray
    condition: np.ndarray
    initial_state: np.ndarray
    monodromy: np.ndarray
    steps: np.ndarray

    @property
    def twist1(self):
        return self.twist[:, 0]

    @property
    def twist2(self):
        return self.twist[:, 1]

    @property
    def torque1(self):
        return self.torque[:, 0]

    @property
    def response(self):
        """(B,) "finite" or "resonant"."""
        return np.where(self.resonant, "resonant", "finite")


@dataclass(frozen=True)
class _Layout:
    """How a system's coordinates x map to the full coordinates of a nodal chain: y = B(τ) x
    with B = base + Σ_j η_j(τ) shapes_j ⊗ e_{columns_j} (docs/theory.md §13.3 and §13.6).

    chain : the nodal :class:`ujstab.chain.Chain` whose kinematics and matrices apply.
    base : (N, n); shapes : (J, N); columns : (J,) the coordinate of each joint's input end.
    """

    chain: chn.Chain
    base: np.ndarray
    shapes: np.ndarray
    columns: tuple


def _layout(system):
    """The :class:`_Layout` of a chain, a reduced chain, or a (reduced) two-shaft model, which
    is the chain of one joint (:meth:`ujstab.chain.Chain.from_model`): the same full
    coordinates, shaft 1's nodes then shaft 2's."""
    if hasattr(system, "joint_shapes"):  # ReducedChain (docs/theory.md §13.6)
        return _Layout(system.full, system.shapes, system.joint_shapes, tuple(system.boundary))
    if hasattr(system, "shapes"):  # ReducedModel (§12): ξ_0 is θ_2p, t the shape of φ_0
        return _Layout(chn.Chain.from_model(system.full), system.shapes, system.joint[None],
                       (0,))
    chain = system if isinstance(system, chn.Chain) else chn.Chain.from_model(system)
    full = chain.full_matrices()
    base = np.zeros((len(full.mass), chain.n_free))
    base[full.free, np.arange(chain.n_free)] = 1.0
    shapes = np.zeros((chain.joints, len(full.mass)))
    shapes[np.arange(chain.joints), full.starts] = 1.0
    return _Layout(chain, base, shapes, tuple(int(e) for e in full.ends))


def basis(system, eta):
    """y = B(τ) x: the chain's G(τ) (docs/theory.md §13.3) or a reduced model's P(τ) (§12,
    §13.6) at the speed ratios ``eta`` (J, T). Shape (T, N, n)."""
    layout = _layout(system)
    out = np.repeat(layout.base[None], eta.shape[1], axis=0)
    for j, column in enumerate(layout.columns):
        out[:, :, column] += eta[j][:, None] * layout.shapes[j][None, :]
    return out


def _motion(system, alpha, tau):
    chain = _layout(system).chain
    return chn.nominal_motion(tau, chain.angles(alpha), chain.phase)


def _shaft_of_nodes(chain):
    """(N,) the shaft (0-based) of every full coordinate."""
    return np.repeat(np.arange(chain.shafts), [2 * n + 1 for n in chain.elements])


def residual_forcing(system, alpha, tau):
    """N(τ) of the module docstring split by power of 1/Ω: ``(N0, N1)``, N = N0 + N1/Ω, each
    (T, n). N0 is the inertia of the non-uniform shaft speeds, N1 the drag of
    mass-proportional damping."""
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    chain = _layout(system).chain
    full = chain.full_matrices()
    motion = _motion(system, alpha, tau)
    owner = _shaft_of_nodes(chain)
    g = basis(system, motion.eta)
    inertial = -np.einsum("tik,it->tk", g, full.mass @ motion.accel[owner])
    drag = -np.einsum("tik,it->tk", g, full.damping @ motion.speed[owner])
    return inertial, drag


def signal_rows(system):
    """L (S + J, N): the twists of the shafts, then the joint torques, as rows acting on the
    full coordinates y. [rad, k1·rad]"""
    chain = _layout(system).chain
    full = chain.full_matrices()
    rows = np.zeros((chain.shafts + chain.joints, len(full.mass)))
    mu = (1.0,) + tuple(chain.mu)
    for s, n in enumerate(chain.elements):
        start = full.offsets[s]
        end = start + 2 * n
        rows[s, end] += 1.0
        rows[s, start] -= 1.0
        if s < chain.joints:
            for node, weight in ((end - 2, 1.0), (end - 1, -4.0), (end, 3.0)):
                rows[chain.shafts + s, node] += mu[s] * n * weight
    return rows


def response_signals(system, alpha, tau, x):
    """The S twists and J torques along x (..., T, n) at times tau (..., T): (..., T, S + J)."""
    tau = np.asarray(tau, dtype=float)
    motion = _motion(system, alpha, tau.ravel())
    functionals = signal_rows(system) @ basis(system, motion.eta)  # (T, K, n)
    functionals = functionals.reshape(tau.shape + functionals.shape[1:])
    return np.einsum("...kn,...n->...k", functionals, x)


def _augmented_pieces(system, alpha, nodes):
    """[[A_w, f], [0, 0]] at the times ``nodes``, split by powers of 1/Ω: (3, T, d + 1, d + 1)."""
    n = system.n_free
    d = 2 * n
    mat = mdl.canonical_pieces(system, alpha, nodes)
    inertial, drag = residual_forcing(system, alpha, nodes)
    out = np.zeros(mat.shape[:2] + (d + 1, d + 1))
    out[:, :, :d, :d] = mat
    out[0, :, n:d, d] = inertial
    out[1, :, n:d, d] = drag
    return out


def _affine_steps(system, alpha, mesh, x):
    """Step propagators (E_k, c_k) over ``mesh`` for the points of speed variable x (B,)."""
    d = 2 * system.n_free
    h = np.diff(mesh)
    steps = len(h)
    nodes = (mesh[:-1, None] + floquet._GAUSS3[None] * h[:, None]).ravel()
    pieces = _augmented_pieces(system, alpha, nodes).reshape(3, steps, 3, d + 1, d + 1)
    if not system.damped:  # a polynomial in 1/Ω² (the 1/Ω part is zero)
        pieces = pieces[[0, 2]]
    poly = floquet._MatrixPolynomial(pieces)
    mats = np.empty((len(x), steps, d, d))
    vecs = np.empty((len(x), steps, d))
    chunk = max(1, floquet._MAX_BATCH // (steps * (d + 1) ** 2))
    generator = None
    if len(x) >= floquet.polynomial_min_points(system):
        generator = floquet._magnus6(*[floquet._MatrixPolynomial(pieces[:, :, i])
                                       for i in range(3)], h[:, None, None],
                                     floquet._MatrixPolynomial.commutator)
    for lo in range(0, len(x), chunk):
        part = x[lo : lo + chunk]
        if generator is None:
            gen = floquet.magnus6_generators(poly.evaluate(part), h)
        else:
            gen = generator.evaluate(part)
        mats[lo : lo + chunk], vecs[lo : lo + chunk] = forced.expm_affine(gen[..., :d, :d],
                                                                          gen[..., :d, d])
    return mats, vecs


def _periodic_states(system, alpha, count, x):
    """The periodic solution at the points x (B,) sharing ``count`` steps: canonical Φ,
    cond(I − Φ), solvable mask, the mesh's step points (T + 1,) and the canonical states
    there (B, T + 1, 2n) (docs/theory.md §11.2, with the chain's mesh and reversibility). The
    mesh is half a period where the chain is reversible: there w(π − τ) = −R w(τ), so the
    second half only mirrors the first and is not formed."""
    n = system.n_free
    d = 2 * n
    reversible = floquet._reversible(system, alpha)
    stop = mdl.PERIOD / 2 if reversible else mdl.PERIOD
    mesh = floquet._mesh(system, alpha, count // 2 if reversible else count, stop)
    mats, vecs = _affine_steps(system, alpha, mesh, x)
    (phi, c), levels = forced.product_tree(mats, vecs)
    half = (phi, c)
    if reversible:  # Φ = R Φ_h⁻¹ R Φ_h, c = 2 R Φ_h⁻¹ [c_h,x; 0] (docs/theory.md §11.2)
        r = floquet.reversal(n)
        inverse = np.linalg.inv(phi)
        jump = np.zeros_like(c)
        jump[:, :n] = 2.0 * c[:, :n]
        c = np.einsum("ij,bjk,bk->bi", r, inverse, jump)
        phi = r @ inverse @ r @ phi
    system_matrix = np.eye(d) - phi
    inverse = np.full(system_matrix.shape, np.inf)
    for b, matrix in enumerate(system_matrix):
        try:
            inverse[b] = np.linalg.inv(matrix)
        except np.linalg.LinAlgError:
            pass
    condition = (np.abs(system_matrix).sum(axis=1).max(axis=1)
                 * np.abs(inverse).sum(axis=1).max(axis=1))
    solvable = np.isfinite(condition) & (condition < forced.CONDITION_LIMIT)
    w0 = np.zeros((len(x), d))
    w0[solvable] = np.einsum("bij,bj->bi", inverse[solvable], c[solvable])
    states = forced.prefix_states(levels, half, w0, mats.shape[1])
    return phi, condition, solvable, mesh, states


def _derivatives(system, alpha, omegas, tau, states):
    """x, x', x'' from canonical states (B, K, 3, 2n) at times tau (B, K, 3), for points of
    speed ``omegas`` (B,): x' = M⁻¹(p − B x), x'' = M⁻¹(N − C x' − K x)."""
    n = system.n_free
    shape = tau.shape
    co = mdl.coefficients(system, tau.ravel(), alpha)
    inertial, drag = residual_forcing(system, alpha, tau.ravel())
    w = np.repeat(1.0 / np.asarray(omegas, dtype=float), np.prod(shape[1:]))
    x = states[..., :n].reshape(-1, n)
    p = states[..., n:].reshape(-1, n)

    def mv(a, v):
        return np.einsum("tij,tj->ti", a, v)

    minv = np.linalg.inv(co.mass)
    dx = mv(minv, p - mv(co.gyro, x))
    damping = co.damping_free + co.damping * w[:, None, None]
    stiffness = co.stiffness0 + (co.stiffness1 + co.stiffness2 * w[:, None, None]) \
        * w[:, None, None]
    ddx = mv(minv, inertial + drag * w[:, None] - mv(damping, dx) - mv(stiffness, x))
    return tuple(v.reshape(shape + (n,)) for v in (x, dx, ddx))


def forced_responses(system, omegas, alpha, resolution=floquet.DEFAULT_RESOLUTION):
    """The periodic forced response of a chain (or reduced chain) at every Ω of ``omegas`` for
    the engine's α [rad] (the chain's ``axis`` says which joints it sets). Step counts and
    meshes are the stability engine's (``resolution`` as there). Returns a
    :class:`ChainForcedResponse`."""
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    size = len(omegas)
    chain = _layout(system).chain
    n = system.n_free
    d = 2 * n
    kinds = chain.shafts + chain.joints
    omega_max, damping_rate = floquet.model_rates(system)
    step_alpha = floquet.step_angle(system, alpha)
    steps = floquet.step_count(omegas, step_alpha, omega_max, resolution, damping_rate,
                               d, floquet.phase_joint(system)).copy()
    for count in np.unique(steps):
        where = np.flatnonzero(steps == count)
        if floquet._damping_dominated(omegas[where].min(), step_alpha, omega_max,
                                      damping_rate):
            # heavy damping: the engine's step-doubling self-check settles the count (it
            # looks at the group's lowest Ω only)
            low = omegas[where][[np.argmin(omegas[where])]]
            probe = floquet._canonical_monodromies(system, low, alpha, int(count))
            steps[where], _ = floquet._self_checked(system, low, alpha, int(count), probe, d,
                                                        resolution)
    x = 1.0 / omegas if system.damped else 1.0 / omegas**2
    canonical = np.empty((size, d, d))
    condition = np.empty(size)
    w0 = np.full((size, d), np.nan)
    peaks = np.full((size, kinds), np.nan)
    for count in np.unique(steps):
        where = np.flatnonzero(steps == count)
        phi, cond, solvable, tau, states = _periodic_states(system, alpha, int(count),
                                                            x[where])
        canonical[where], condition[where] = phi, cond
        if not solvable.any():
            continue
        index = where[solvable]
        states = states[solvable]
        w0[index] = states[:, 0]
        signals = response_signals(system, alpha, tau, states[..., :n])
        # reversible: x is odd about π/2, every extreme is on the half period (§11.3)
        nodes, times = forced.peak_brackets(np.broadcast_to(tau, states.shape[:2]), signals,
                                            half=floquet._reversible(system, alpha))
        around = np.take_along_axis(states[:, None], nodes[..., None], axis=2)
        xs, dxs, ddxs = _derivatives(system, alpha, omegas[index], times, around)
        peaks[index] = forced.refined_peaks(
            lambda t, xx, a: response_signals(system, alpha, t, xx), times, xs, dxs, ddxs,
            np.full(len(index), float(alpha)))
    s = mdl.canonical_transform(system, alpha, 0.0)
    monodromy = np.linalg.solve(s, canonical @ s)
    z0 = np.full((size, d), np.nan)
    known = np.all(np.isfinite(w0), axis=1)
    if known.any():
        z0[known] = np.linalg.solve(s, w0[known].T).T
    twist = peaks[:, : chain.shafts]
    with np.errstate(invalid="ignore"):
        resonant = ~np.all(np.isfinite(peaks), axis=1) | (np.max(
            np.where(np.isfinite(twist), twist, np.inf), axis=1) > forced.TWIST_BOUND)
    peaks[resonant] = np.nan
    return ChainForcedResponse(omegas, float(alpha), peaks[:, : chain.shafts],
                               peaks[:, chain.shafts :], resonant, condition, z0, monodromy,
                               steps)
