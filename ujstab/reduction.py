"""Reduced models: Galerkin projection of the nodal model onto a fixed basis (docs/theory.md §12).

A fine mesh resolves the driveline's modes, but its Floquet analysis costs steps ∝ ω_max (the
highest, unphysical mesh frequency) times (2n)³ per step. The reduced model keeps the nodal
model of docs/theory.md §3–5 and restricts its free coordinates to a constant basis,

    x = V ξ,    V of shape (n, r), r ≪ n,

so that every matrix of §5 becomes Vᵀ X(τ) V: M_r = Vᵀ Gᵀ Mf G V, B_r = Vᵀ Gᵀ Mf G' V, and so
on. Because V is constant, the reduced equations keep the structure the Floquet engine relies
on (M_r' = B_r + B_rᵀ, C_r = 2 B_r + Vᵀ Gᵀ Cf G V, Hamiltonian when undamped, reversible), so
:mod:`ujstab.floquet` integrates them unchanged: :func:`ujstab.model.coefficients` asks the
model for its coefficients when the model can supply them.

The basis (Craig–Bampton-like, per shaft):

* θ_2p stays a physical coordinate: one column is shaft 1's static constraint shape (interior
  nodes at the static deflection for θ_2p = 1, θ_0 = 0), every other column is zero at θ_2p.
  φ_0 = η0(τ) θ_2p is not a free coordinate, so the constraint of §5, its derivatives G', G''
  and the parametric stiffness η0'·T·e eᵀ carry over exactly: Vᵀ e_θ2p = e_1.
* shaft 2's static shape for a unit φ_0 is its rigid rotation (a free end): one column of
  ones on φ_1..φ_2q.
* each shaft's lowest fixed-interface modes (shaft 1 clamped at θ_0 and θ_2p, shaft 2 at φ_0).
* one static-correction shape per shaft: the static deflection of the clamped shaft under the
  inertia load of its static shape's acceleration, made mass-orthogonal to the kept modes. It
  carries the quasi-static part of every omitted mode's response to the joint's motion.

With every mode kept, V is square and invertible and the reduced model has the multipliers of
the full one; in between, the projection converges to it as the modes grow.
"""

from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from . import model as mdl
from .errors import ConfigError
from .resonance import natural_frequencies

AUTO = "auto"
AUTO_MARGIN = 3.0
"""``modes = "auto"`` keeps each shaft's modes up to AUTO_MARGIN × 2 Ω at each speed Ω of a
chart (every mode an order-1 line at Ω involves has ω ≤ 2 Ω), see :func:`speed_groups`.
Measured on the damped fig2 range at p = q = 10, ζ = 0.005, α = 0.8 (docs/theory.md §12.3):
with 3.0 and the floor below, max|ρ| is within 4e-5 of the full model; 2.0 missed by 2.5e-3
near Ω = 3.1; the former rule, one basis up to 1.5 × 2 Ω_max for the whole chart, by 6.9e-4
near Ω = 5.8."""
AUTO_MIN_MODES = 4
"""... and at least this many per shaft from 0.8 Ω_d on, Ω_d the lowest speed of an order-1
difference-type line (:func:`difference_speed`). Low speeds need more than the cut-off alone:
at Ω = π/2 every pair of modes i, i + 2 of a uniform driveline sits on one difference-type line
(ω_{i+2} − ω_i = π), and with 3 + 3 modes max|ρ| missed by 1.7e-3 at Ω = 1.56 (α = 0.8,
ζ = 0.005, p = q = 10); with 4 + 4 by 1.8e-5 at most on Ω ∈ [0.05, 2]."""
AUTO_LOW_FLOORS = ((0.45, 1), (0.8, 2))
"""Below those speeds no difference-type line of order 1 exists, and fewer modes do for a
damped model: (Ω/Ω_d below, modes per shaft at least). Undamped models keep the floor of 4
everywhere (their thin high-order tongues of higher modes reach low speeds). Measured on the
damped fig2 range at p = q = 10 against 7 + 7 modes (docs/theory.md §12.3, ζ = 0.005 and
0.01): 1 + 1 modes below 0.45 Ω_d within 4.1e-8 of it at α ≤ 0.8 (4.3e-6 at α = 1.2), 2 + 2
below 0.8 Ω_d within 1.4e-8 (2.5e-5 at α = 1.2). Their corrections are slower (ω_max 11.1 and
17.8 instead of 31.2 for 4 + 4), so low speeds, which take the most steps, take far fewer."""


@dataclass(frozen=True, eq=False)
class ReducedModel:
    """A :class:`ujstab.model.Model` restricted to a Craig–Bampton-like basis (theory §12).

    full : the nodal model it reduces.
    modes : (m1, m2) fixed-interface modes kept per shaft.
    shapes : P0, shape (N, r): full-coordinate shapes of the reduced coordinates ξ with φ_0
        held at 0; column 0 is θ_2p (shaft 1's static shape), N = full.n_free + 2.
    joint : t, shape (N,): the full-coordinate shape of a unit φ_0 (shaft 2's static shape).
    The full coordinates are y = (P0 + η0(τ) t e_0ᵀ) ξ: the constraint φ_0 = η0 θ_2p of
    docs/theory.md §5 with θ_2p = ξ_0. Every other attribute (elements, gamma2, zeta, …) is the
    full model's.
    """

    full: mdl.Model
    modes: tuple
    shapes: np.ndarray = field(repr=False)
    joint: np.ndarray = field(repr=False)
    per_speed: bool = False
    """True for ``modes = "auto"`` over a chart: this basis (chosen for the chart's highest
    Ω) serves its frequencies and lines, and each speed's multipliers come from the basis
    chosen for that speed (:func:`speed_groups`)."""

    def __getattr__(self, name):  # the physical parameters are those of the nodal model
        if name in ("full", "modes", "shapes", "joint", "per_speed"):
            raise AttributeError(name)
        return getattr(self.full, name)

    @property
    def n_free(self):
        """Number of reduced coordinates r."""
        return self.shapes.shape[1]

    def free_shapes(self, eta=1.0):
        """x = W ξ at a speed ratio η: the free coordinates of docs/theory.md §5, shape (n, r)."""
        y = self.shapes + eta * np.outer(self.joint, np.eye(self.n_free)[0])
        p = self.full.elements[0]
        return np.delete(y, [0, 2 * p + 1], axis=0)

    def coefficients(self, tau, alpha):
        """The :class:`ujstab.model.Coefficients` of the reduced equations."""
        return _projected_coefficients(self.full, self.shapes, self.joint, tau, alpha)


def _projected_coefficients(model, p0, t, tau, alpha):
    """M, C, K of docs/theory.md §5 with G(τ) replaced by P(τ) = P0 + η t vᵀ (v = e_0).

    P' = η' t vᵀ and P'' = η'' t vᵀ, so every piece is a polynomial in η, η', η'' with
    constant (r, r) coefficients: Pᵀ A P = A0 + η A1 + η² A2 and Pᵀ A P' = η'(A3 + η A2).
    T(τ) is the full model's (the torque at node φ_0 along the nominal motion, §5).
    """
    full = mdl.full_matrices(model)
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    eta, eta1, eta2 = mdl.speed_ratio(tau, alpha)
    v = np.eye(p0.shape[1])[0]
    vvt = np.outer(v, v)

    def sandwich(a):
        col = p0.T @ (a @ t)
        return p0.T @ a @ p0, np.outer(col, v) + np.outer(v, col), (t @ a @ t) * vvt, \
            np.outer(col, v)

    def quad(pieces, s):
        a0, a1, a2, _ = pieces
        return a0[None] + s[:, None, None] * a1 + (s**2)[:, None, None] * a2

    def shift(pieces, d, s):
        _, _, a2, a3 = pieces
        return d[:, None, None] * (a3[None] + s[:, None, None] * a2)

    m, c, k = sandwich(full.mass), sandwich(full.damping), sandwich(full.stiffness)
    gyro = shift(m, eta1, eta)
    inertial_shift = shift(m, eta2, eta)
    damping_shift = shift(c, eta1, eta)
    torque_mass = full.mass[full.phi0, full.shaft2].sum() * eta1
    torque_damping = full.damping[full.phi0, full.shaft2].sum() * eta
    stiffness0 = inertial_shift + (eta1 * torque_mass)[:, None, None] * vvt[None]
    stiffness1 = damping_shift + (eta1 * torque_damping)[:, None, None] * vvt[None]
    return mdl.Coefficients(quad(m, eta), 2.0 * gyro, quad(c, eta), stiffness0, stiffness1,
                            quad(k, eta), gyro, (eta1**2)[:, None, None] * m[2][None],
                            damping_shift, inertial_shift)


def _clamped_modes(mass, stiffness):
    """Fixed-interface modes (columns, mass-normalized) and frequencies of a clamped shaft."""
    import scipy.linalg  # here, not at the top: `ujstab --help` must not wait for it

    w2, vectors = scipy.linalg.eigh(stiffness, mass)
    return np.sqrt(np.maximum(w2, 0.0)), vectors


def _with_correction(kept, stiffness, mass, load, drop=1e-8):
    """Kept modes plus the static-correction shape K⁻¹ load, mass-orthogonal to them; omitted
    when the kept modes already span it (every mode kept)."""
    if kept.shape[1] >= len(stiffness):
        return kept
    static = np.linalg.solve(stiffness, load)
    shape = static - kept @ (kept.T @ (mass @ static))  # the modes are mass-normalized
    size = np.sqrt(shape @ mass @ shape)
    if not size > drop * np.sqrt(static @ mass @ static):
        return kept
    return np.column_stack([kept, shape / size])


def reduce(model, modes, correction=True):
    """The :class:`ReducedModel` of ``model`` keeping ``modes = (m1, m2)`` modes per shaft.

    Counts above what a shaft has (2p − 1 for shaft 1, 2q for shaft 2) are capped; with both
    at their cap the reduced model has the multipliers of the full one. ``correction`` adds
    each shaft's static-correction shape (module docstring).
    """
    if isinstance(model, ReducedModel):
        raise ValueError("the model is already reduced")
    if len(modes) != 2 or any(isinstance(m, bool) or not isinstance(m, (int, np.integer))
                              or m < 0 for m in modes):
        raise ConfigError(f"must be two whole numbers ≥ 0, got {list(modes)}",
                          key="model.modes")
    p, q = model.elements
    kept = (min(int(modes[0]), 2 * p - 1), min(int(modes[1]), 2 * q))
    return _reduce_cached(model, kept, bool(correction))


@lru_cache(maxsize=256)
def _reduce_cached(model, kept, correction):
    full = mdl.full_matrices(model)
    p, q = model.elements
    mf, kf = full.mass, full.stiffness
    size = len(mf)
    columns = []
    # Shaft 1: interior θ_1..θ_{2p−1}; θ_0 held, θ_2p the boundary.
    inner, b = np.arange(1, 2 * p), full.theta_end
    static = np.zeros(size)
    static[b] = 1.0
    if len(inner):
        kii, mii = kf[np.ix_(inner, inner)], mf[np.ix_(inner, inner)]
        static[inner] = np.linalg.solve(kii, -kf[inner, b])
        _, modes1 = _clamped_modes(mii, kii)
        load = mf[inner] @ static  # inertia load of the static shape's acceleration
        cols = _with_correction(modes1[:, : kept[0]], kii, mii, load) if correction \
            else modes1[:, : kept[0]]
    else:
        cols = np.zeros((0, 0))
    columns.append(static)
    for c in cols.T:
        y = np.zeros(size)
        y[inner] = c
        columns.append(y)
    # Shaft 2: φ_1..φ_2q, clamped at φ_0; a unit φ_0 turns the shaft rigidly (free end).
    nodes = np.arange(full.phi0 + 1, size)
    joint = np.zeros(size)
    joint[full.phi0 :] = 1.0
    kii, mii = kf[np.ix_(nodes, nodes)], mf[np.ix_(nodes, nodes)]
    _, modes2 = _clamped_modes(mii, kii)
    load = mf[nodes] @ joint
    cols = _with_correction(modes2[:, : kept[1]], kii, mii, load) if correction \
        else modes2[:, : kept[1]]
    for c in cols.T:
        y = np.zeros(size)
        y[nodes] = c
        columns.append(y)
    return ReducedModel(model, kept, np.column_stack(columns), joint)


def auto_modes(model, omega_max, margin=AUTO_MARGIN):
    """Modes per shaft for speeds up to ``omega_max`` (``modes = "auto"``). [-]

    Every system mode that an order-1 Eq. 26 line at Ω involves has ω ≤ 2 Ω (harmonic
    ω_i/2, subharmonic ω_i, sum (ω_i + ω_j)/2). Each shaft keeps its fixed-interface modes up
    to ``margin`` × 2 Ω_max, at least :data:`AUTO_MIN_MODES` (or all it has; fewer below
    the lowest difference-type line, :data:`AUTO_LOW_FLOORS`), plus its static-correction
    shape, which carries the quasi-static response of the rest. Chosen at each speed of a
    chart (:func:`speed_groups`), this keeps max|ρ| within 4e-5 of the full model on the
    damped fig2 range at p = q = 10 (ζ ≥ 0.005, α ≤ 0.8; docs/theory.md §12.3,
    tests/test_reduction.py, benchmarks/bench.py).
    """
    if not (np.isfinite(omega_max) and omega_max > 0):
        raise ValueError(f"omega_max must be > 0, got {omega_max!r}")
    cutoff = 2.0 * margin * omega_max
    floor = AUTO_MIN_MODES
    if model.damped:  # the smallest floor whose speed range holds omega_max
        floor = next((modes for share, modes in AUTO_LOW_FLOORS
                      if omega_max < share * difference_speed(model)), AUTO_MIN_MODES)
    return tuple(min(len(w), max(floor, int(np.sum(w <= cutoff))))
                 for w in _clamped_frequencies(model))


@lru_cache(maxsize=64)
def difference_speed(model):
    """Ω_d: the lowest speed of an order-1 difference-type line (ω_j − ω_i)/2 among the system
    modes that the floor's bases represent (the lowest 2 × :data:`AUTO_MIN_MODES`; π/4 for
    the uniform driveline of fig2). [-]"""
    w = np.sort(natural_frequencies(model))[: 2 * AUTO_MIN_MODES]
    return float(np.min(np.diff(w)) / 2.0) if len(w) > 1 else np.inf


@lru_cache(maxsize=64)
def _clamped_frequencies(model):
    """Each shaft's fixed-interface frequencies (shaft 1 clamped at θ_0 and θ_2p, shaft 2 at
    φ_0), ascending. [-]"""
    full = mdl.full_matrices(model)
    p, q = model.elements
    out = []
    for nodes in (np.arange(1, 2 * p), np.arange(full.phi0 + 1, full.phi0 + 1 + 2 * q)):
        out.append(_clamped_modes(full.mass[np.ix_(nodes, nodes)],
                                  full.stiffness[np.ix_(nodes, nodes)])[0] if len(nodes)
                   else np.zeros(0))
    return tuple(out)


def speed_groups(model, omegas):
    """The models that give the multipliers at the speeds ``omegas``: a list of
    ``(model, indices)``, the indices into ``omegas`` in ascending order.

    ``model`` itself for every speed, unless it is the reduced model of ``modes = "auto"``
    over a chart (``per_speed``): then each speed gets the basis :func:`auto_modes` chooses
    for it, as ``ujstab point`` does, so a chart's point and the point alone have the same
    basis. Low speeds, where the step count is highest, get the smallest bases.
    """
    if not getattr(model, "per_speed", False):
        return [(model, np.arange(len(omegas)))]
    chosen = [auto_modes(model.full, float(w)) for w in omegas]
    return [(reduce(model.full, kept), np.array([i for i, c in enumerate(chosen) if c == kept]))
            for kept in sorted(set(chosen))]


def parse_modes(value):
    """The ``modes`` key of [model] / [physical]: None, (m1, m2) or "auto"; raises
    :class:`ConfigError` (without a key: the reader adds it) for anything else."""
    if value is None or value == AUTO:
        return value
    if isinstance(value, list) and len(value) == 2 and all(
            isinstance(m, int) and not isinstance(m, bool) and m >= 0 for m in value):
        return tuple(value)
    raise ConfigError(f"must be [m1, m2] (fixed-interface modes kept per shaft, whole numbers "
                      f"≥ 0) or \"auto\", got {value!r}")


def reduced_model(model, modes, omega_range=None):
    """``model`` itself (modes None), or its reduction with ``modes`` = (m1, m2) or "auto".

    omega_range : (Ω_min, Ω_max) the model will be analysed over; "auto" needs it. [-]
    """
    if modes is None:
        return model
    if modes == AUTO:
        if omega_range is None:
            raise ConfigError("\"auto\" chooses the modes from the Ω range of [sweep] or of "
                              "the point; there is none here: give modes = [m1, m2]",
                              key="model.modes")
        chart = min(omega_range) < max(omega_range)  # a chart's range, not one point's
        reduced = reduce(model, auto_modes(model, max(omega_range)))
        return replace(reduced, per_speed=True) if chart else reduced
    return reduce(model, modes)


def nodal(model):
    """The nodal model behind ``model`` (itself unless it is a :class:`ReducedModel` or a
    reduced chain, :class:`ujstab.chain_reduction.ReducedChain`)."""
    from .chain_reduction import ReducedChain  # it builds on this module

    return model.full if isinstance(model, (ReducedModel, ReducedChain)) else model


EXACT_REFUSAL = ("a reduced model (modes) cannot be analysed exactly: the exact equations of "
                 "docs/theory.md §9 (--about orbit, compare, verify, simulate) are solved on the "
                 "nodal mesh only; remove modes to use the full mesh")
"""Why the exact analyses refuse a reduced model (one line, for the CLI's error)."""
