"""Reduced models of chains, shaft by shaft (docs/theory.md §12 and §13.6).

The reduction of :mod:`ujstab.reduction` carried over to a chain of S shafts: every shaft keeps
its lowest fixed-interface modes and static-correction shapes, and the joints stay exact. The
reduced coordinates ξ are, shaft by shaft,

* the end node of shaft s (s < S) as a physical coordinate ξ_b,s: its column is shaft s's static
  shape for a unit end angle with its start held (the interior nodes at the static deflection),
  plus η_s(τ) times t_s, the static shape of shaft s + 1 for a unit start angle (its end held;
  for the last shaft, whose end is free, a rigid rotation). The start node of shaft s + 1 is
  then η_s ξ_b,s, the constraint of §13.3, exactly;
* shaft s's lowest fixed-interface modes (clamped at both ends, the last shaft at its start
  only), then one static-correction shape per static shape of the shaft (the inertia load of
  that shape's acceleration, made mass-orthogonal to the kept modes).

So the full coordinates are y = P(τ) ξ with P(τ) = P0 + Σ_j η_j(τ) t_j v_jᵀ (v_j the unit vector
of ξ_b,j), and the matrices of §13.3 become M = Pᵀ Mf P, C = Pᵀ (2 Mf P′ + Cf P),
K = Pᵀ (Mf P″ + Cf P′ + Kf P) + Σ_j η_Θ,j T_j v_j v_jᵀ: P′ = Σ_j η_j′ t_j v_jᵀ, and the end node of
shaft j is ξ_b,j, so the parametric stiffness of each joint lands on v_j v_jᵀ as it lands on
e_j e_jᵀ in the nodal chain. For S = 2 this is the basis of :mod:`ujstab.reduction`. With every
mode kept P0 + Σ t_j v_jᵀ spans every configuration and the multipliers are the nodal chain's.
"""

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from . import chain as chn
from . import model as mdl
from .errors import ConfigError
from .reduction import AUTO, _clamped_modes, _with_correction


@dataclass(frozen=True, eq=False)
class ReducedChain:
    """A :class:`ujstab.chain.Chain` restricted to the shaft-by-shaft basis above.

    full : the nodal chain it reduces.
    modes : (m_1, …, m_S) fixed-interface modes kept per shaft.
    shapes : P0, shape (N, r): full-coordinate shapes of ξ with every joint's downstream start
        node held at 0 (N = full.n_free + S).
    joint_shapes : (J, N) t_j, the full-coordinate shape of a unit start angle of shaft j + 1.
    boundary : (J,) index in ξ of ξ_b,j, the end node of shaft j.
    Every other attribute (elements, joints, phase, step_mesh, …) is the nodal chain's.
    """

    full: chn.Chain
    modes: tuple
    shapes: np.ndarray = field(repr=False)
    joint_shapes: np.ndarray = field(repr=False)
    boundary: tuple

    def __getattr__(self, name):  # the physical parameters are those of the nodal chain
        if name in ("full", "modes", "shapes", "joint_shapes", "boundary"):
            raise AttributeError(name)
        return getattr(self.full, name)

    @property
    def n_free(self):
        """Number of reduced coordinates r."""
        return self.shapes.shape[1]

    def with_axis(self, axis):
        """The same reduction of the chain whose engine ``alpha`` sets the joints ``axis``."""
        return ReducedChain(self.full.with_axis(axis), self.modes, self.shapes,
                            self.joint_shapes, self.boundary)

    def configuration(self, eta):
        """P = P0 + Σ_j η_j t_j v_jᵀ at the speed ratios ``eta`` (J,): shape (N, r)."""
        out = self.shapes.copy()
        for j, b in enumerate(self.boundary):
            out[:, b] += eta[j] * self.joint_shapes[j]
        return out

    def coefficients(self, tau, alpha):
        """The :class:`ujstab.model.Coefficients` of the reduced chain (module docstring)."""
        return _projected_coefficients(self, tau, alpha)


def _projected_coefficients(reduced, tau, alpha):
    chain = reduced.full
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    full = chain.full_matrices()
    motion = chn.nominal_motion(tau, chain.angles(alpha), chain.phase)
    r = reduced.n_free
    v = np.eye(r)[list(reduced.boundary)]  # (J, r)
    # t_j v_jᵀ for every joint, (J, N, r); P and its τ-derivatives at each τ, (T, N, r)
    outer = reduced.joint_shapes[:, :, None] * v[:, None, :]
    p = reduced.shapes[None] + np.einsum("jt,jnr->tnr", motion.eta, outer)
    p1 = np.einsum("jt,jnr->tnr", motion.eta1, outer)
    p2 = np.einsum("jt,jnr->tnr", motion.eta2, outer)
    pt, p1t = np.swapaxes(p, 1, 2), np.swapaxes(p1, 1, 2)
    mf, cf, kf = full.mass, full.damping, full.stiffness

    mass = pt @ mf @ p
    gyro = pt @ mf @ p1
    damping = pt @ cf @ p
    damping_shift = pt @ cf @ p1
    inertial_shift = pt @ mf @ p2
    stiffness0 = inertial_shift.copy()
    stiffness1 = damping_shift.copy()
    for j, b in enumerate(reduced.boundary):  # T_j of §13.3 at the end node of shaft j = ξ_b,j
        stiffness0[:, b, b] += motion.eta_theta[j] * full.torque_mass[j] * motion.accel[j + 1]
        stiffness1[:, b, b] += motion.eta_theta[j] * full.torque_damping[j] * motion.speed[j + 1]
    return mdl.Coefficients(mass, 2.0 * gyro, damping, stiffness0, stiffness1, pt @ kf @ p,
                            gyro, p1t @ mf @ p1, damping_shift, inertial_shift)


def _shaft_nodes(chain, full, s):
    """(start, end, clamped) full indices of shaft s (0-based): the clamped set is the
    interior, or for the last shaft everything after its start (its end is free)."""
    start = int(full.offsets[s])
    end = start + 2 * chain.elements[s]
    last = s == chain.shafts - 1
    return start, end, np.arange(start + 1, end + 1 if last else end)


def capacity(chain):
    """The most fixed-interface modes each shaft has: 2 n_s − 1, and 2 n_S for the last."""
    return tuple(2 * n - 1 for n in chain.elements[:-1]) + (2 * chain.elements[-1],)


def check_modes(chain, modes):
    """``modes`` as a tuple of S whole numbers ≥ 0, or :class:`ConfigError` (key model.modes)."""
    if len(modes) != chain.shafts or any(
            isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 0 for m in modes):
        raise ConfigError(f"must be {chain.shafts} whole numbers ≥ 0 (one per shaft), got "
                          f"{list(modes)}", key="model.modes")
    return tuple(int(m) for m in modes)


def reduce_chain(chain, modes, correction=True):
    """The :class:`ReducedChain` of ``chain`` keeping ``modes`` = (m_1, …, m_S) per shaft.

    Counts above what a shaft has (:func:`capacity`) are capped; with every count at its cap the
    reduced chain has the multipliers of the nodal one. ``correction`` adds the
    static-correction shapes.
    """
    if isinstance(chain, ReducedChain):
        raise ValueError("the chain is already reduced")
    kept = tuple(min(m, c) for m, c in zip(check_modes(chain, modes), capacity(chain)))
    return _reduce_cached(chain, kept, bool(correction))


@lru_cache(maxsize=256)
def _reduce_cached(chain, kept, correction):
    full = chain.full_matrices()
    mf, kf = full.mass, full.stiffness
    size = len(mf)
    columns, joint_shapes, boundary = [], [], []

    def static_shape(nodes, node):
        """Unit angle at ``node``, the ``nodes`` at their static deflection, all else 0."""
        y = np.zeros(size)
        y[node] = 1.0
        y[nodes] = np.linalg.solve(kf[np.ix_(nodes, nodes)], -kf[nodes, node])
        return y

    for s in range(chain.shafts):
        start, end, nodes = _shaft_nodes(chain, full, s)
        loads = []
        if s > 0:  # the start shape t_{s−1}: it joins the column of ξ_b,{s−1}
            t = static_shape(nodes, start)
            joint_shapes.append(t)
            loads.append(mf[nodes] @ t)
        if s < chain.shafts - 1:
            b = static_shape(nodes, end)
            boundary.append(len(columns))
            columns.append(b)
            loads.append(mf[nodes] @ b)
        mii, kii = mf[np.ix_(nodes, nodes)], kf[np.ix_(nodes, nodes)]
        _, vectors = _clamped_modes(mii, kii)
        cols = vectors[:, : kept[s]]
        if correction:
            for load in loads:  # inertia load of each static shape's acceleration
                cols = _with_correction(cols, kii, mii, load)
        for c in cols.T:
            y = np.zeros(size)
            y[nodes] = c
            columns.append(y)
    return ReducedChain(chain, kept, np.column_stack(columns), np.array(joint_shapes),
                        tuple(boundary))


CHAIN_AUTO_MARGIN = 1.5
"""A chain's ``modes = "auto"`` keeps one basis for the whole chart, each shaft's modes up to
CHAIN_AUTO_MARGIN × 2 Ω_max: the two-shaft model's bases chosen speed by speed
(:func:`ujstab.reduction.speed_groups`, docs/theory.md §12.3) are not done for chains."""


def auto_chain_modes(chain, omega_max, margin=CHAIN_AUTO_MARGIN):
    """Modes per shaft for an Ω range up to ``omega_max`` (``modes = "auto"``): each shaft
    keeps its fixed-interface modes up to ``margin`` × 2 Ω_max (:data:`CHAIN_AUTO_MARGIN`).
    [-]"""
    if not (np.isfinite(omega_max) and omega_max > 0):
        raise ValueError(f"omega_max must be > 0, got {omega_max!r}")
    full = chain.full_matrices()
    cutoff = 2.0 * margin * omega_max
    counts = []
    for s in range(chain.shafts):
        nodes = _shaft_nodes(chain, full, s)[2]
        w, _ = _clamped_modes(full.mass[np.ix_(nodes, nodes)],
                              full.stiffness[np.ix_(nodes, nodes)])
        counts.append(int(np.sum(w <= cutoff)))
    return tuple(counts)


def reduced_chain(chain, modes, omega_range=None):
    """``chain`` itself (modes None), or its reduction with ``modes`` (S counts) or "auto"."""
    if modes is None:
        return chain
    if modes == AUTO:
        if omega_range is None:
            raise ConfigError("\"auto\" chooses the modes from the Ω range of [sweep] or of "
                              "the point; there is none here: give modes = [m1, …, mS]",
                              key="model.modes")
        modes = auto_chain_modes(chain, max(omega_range))
    return reduce_chain(chain, modes)
