"""Chains of elastic shafts linked by U-joints, with joint phasing (docs/theory.md §13).

S shafts (S ≥ 2) and S − 1 joints: joint j links the end of shaft j to the start of shaft
j + 1. Shaft 1 is driven at constant speed at its start; the last shaft's end is free. Each
shaft is built from quadratic elements as in docs/theory.md §3, with its own inertia, rigidity and
damping relative to shaft 1; each joint has an angle α_j, a phase ψ_j (the angle of its input
yoke relative to joint 1's, twists of the joint planes included) and a yoke inertia λ_j on each
side.

Kinematics. Joint j maps its input angle Θ to ψ_j + F(Θ − ψ_j; α_j), F as in docs/theory.md §4, with
speed ratio η(Θ − ψ_j; α_j). Along the nominal (rigid) motion the input of joint 1 is τ and the
input of joint j + 1 is the output of joint j, so shaft s turns at the cumulative speed
c_s = η_1 ⋯ η_{s−1}. The τ-derivatives of η_j follow by the chain rule,
η_j' = η_Θ c_j and η_j'' = η_ΘΘ c_j² + η_Θ c_j', with c_{j+1}' = η_j' c_j + η_j c_j'. All have
period π in τ (each η has period π in its argument and each F advances by π over it).

Linearized equations (docs/theory.md §5 with one constraint row and one T-term per joint): the first
node of shaft j + 1 follows the end node of shaft j with y = η_j(τ) y, so G(τ) has one η_j entry
per joint, and K gains η_Θ,j · T_j at the end node of shaft j, where T_j is the torque the
nominal motion needs at the first node of shaft j + 1. The engine of :mod:`ujstab.floquet`
consumes a :class:`Chain` exactly as it consumes a :class:`ujstab.model.Model`: through
:func:`coefficients`, which returns the same :class:`ujstab.model.Coefficients`, plus the step
mesh and reversibility hooks of :class:`Chain`. A two-shaft chain with ψ_1 = 0 is the two-shaft
model, to round-off.

The ``alpha`` argument of the engine (what a sweep varies) sets the angle of the joints named
by :attr:`Chain.axis`: every joint ("all", the default), one joint (its number, from 1), or none
("none": the chain's own angles are used and ``alpha`` only labels the result).
"""

import math
from dataclasses import dataclass, field, replace

import numpy as np

from . import model as mdl
from . import ranges
from .errors import ConfigError

PERIOD = mdl.PERIOD
_EVEN_TOLERANCE = 1e-13  # η_j(−τ) = η_j(τ) to this (relative): time-reversible when undamped
_EVEN_SAMPLES = np.array([0.1234, 0.4321, 0.8765, 1.2345, 1.5, 2.2222, 2.9])


@dataclass(frozen=True)
class Chain:
    """Dimensionless parameters of a chain of S shafts and S − 1 U-joints.

    elements : (n_1, …, n_S) quadratic elements of each shaft. [-]
    gamma : (γ_2, …, γ_S) inertia J_s/J_1 of shafts 2..S. [-]
    mu : (μ_2, …, μ_S) torsional stiffness k_s/k_1 of shafts 2..S. [-]
    lam : (λ_1, …, λ_{S−1}) yoke inertia J_d/J_1 on each side of each joint. [-]
    zeta : ζ, stiffness-proportional damping ratio of shaft 1 (docs/theory.md §2). [-]
    nu : (ν_1, …, ν_S) mass- to stiffness-proportional damping ratio of each shaft. [-]
    theta : (ϑ_2, …, ϑ_S) b_s/b_1 of shafts 2..S. [-]
    alpha : (α_1, …, α_{S−1}) joint angles, 0 ≤ α < π/2. [rad]
    phase : (ψ_1, …, ψ_{S−1}) input-yoke angles relative to joint 1's. [rad]
    axis : which joint angles the engine's ``alpha`` argument sets: "all", "none" or a joint
        number k (1 ≤ k ≤ S − 1).
    """

    elements: tuple = (1, 1, 1)
    gamma: tuple = (1.0, 1.0)
    mu: tuple = (1.0, 1.0)
    lam: tuple = (0.0, 0.0)
    zeta: float = 0.0
    nu: tuple = (0.0, 0.0, 0.0)
    theta: tuple = (1.0, 1.0)
    alpha: tuple = (0.0, 0.0)
    phase: tuple = (0.0, math.pi / 2)
    axis: str | int = "all"
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False,
                         hash=False)

    def __post_init__(self):
        for key in ("elements", "gamma", "mu", "lam", "nu", "theta", "alpha", "phase"):
            object.__setattr__(self, key, tuple(getattr(self, key)))
        shafts = len(self.elements)
        if shafts < 2:
            raise ConfigError(f"a chain needs at least 2 shafts, got {shafts}", key="elements")
        lengths = {"gamma": shafts - 1, "mu": shafts - 1, "theta": shafts - 1,
                   "nu": shafts, "lam": shafts - 1, "alpha": shafts - 1, "phase": shafts - 1}
        for key, size in lengths.items():
            if len(getattr(self, key)) != size:
                raise ConfigError(f"needs {size} values for {shafts} shafts, got "
                                  f"{len(getattr(self, key))}", key=key)
        # Accepted ranges: ujstab/ranges.py, the same table as the two-shaft Model's. Keys name
        # the shaft (s = 1..S) or joint (j = 1..S-1) as the [[model.*]] tables number them.
        ranges.check("shafts", shafts, key="elements")
        for s, n in enumerate(self.elements, start=1):
            ranges.check("model_elements", n, key=f"shaft[{s}].elements")
        for s in range(2, shafts + 1):
            ranges.check("gamma2", self.gamma[s - 2], key=f"shaft[{s}].gamma")
            ranges.check("mu2", self.mu[s - 2], key=f"shaft[{s}].mu")
            ranges.check("theta2", self.theta[s - 2], key=f"shaft[{s}].theta")
        for s, value in enumerate(self.nu, start=1):
            ranges.check("nu1", value, key=f"shaft[{s}].nu")
        ranges.check("zeta", self.zeta, key="zeta")
        for j in range(1, shafts):
            ranges.check("lambda", self.lam[j - 1], key=f"joint[{j}].lambda")
            ranges.check("alpha", self.alpha[j - 1], key=f"joint[{j}].alpha")
            ranges.check("phase", self.phase[j - 1], key=f"joint[{j}].phase")
        if not (self.axis in ("all", "none") or (isinstance(self.axis, int)
                                                  and not isinstance(self.axis, bool)
                                                  and 1 <= self.axis < shafts)):
            raise ConfigError(f"must be 'all', 'none' or a joint number 1..{shafts - 1}, got "
                              f"{self.axis!r}", key="axis")

    @classmethod
    def from_model(cls, model, alpha=0.0, phase=0.0):
        """The two-shaft :class:`ujstab.model.Model` as a chain (one joint at ``alpha``)."""
        return cls(tuple(model.elements), (model.gamma2,), (model.mu2,), (model.lam,),
                   model.zeta, (model.nu1, model.nu2), (model.theta2,), (alpha,), (phase,))

    @property
    def shafts(self):
        """Number of shafts S."""
        return len(self.elements)

    @property
    def joints(self):
        """Number of joints S − 1."""
        return len(self.elements) - 1

    @property
    def n_free(self):
        """Number of free coordinates n = Σ 2 n_s."""
        return 2 * sum(self.elements)

    @property
    def damped(self):
        return self.zeta > 0

    def with_axis(self, axis):
        """The same chain whose engine ``alpha`` sets the joints named by ``axis``."""
        return replace(self, axis=axis)

    def angles(self, alpha):
        """Joint angles (S − 1,) with the :attr:`axis` joints set to ``alpha``. [rad]"""
        if self.axis == "none":
            return np.array(self.alpha, dtype=float)
        alpha = ranges.check("alpha", alpha, key="alpha")
        if self.axis == "all":
            return np.full(self.joints, float(alpha))
        out = np.array(self.alpha, dtype=float)
        out[self.axis - 1] = alpha
        return out

    # -- hooks of the Floquet engine (ujstab.floquet) ---------------------------------------

    def coefficients(self, tau, alpha):
        """M, C, K of the linearized chain at each τ: a :class:`ujstab.model.Coefficients`."""
        return coefficients(self, tau, alpha)

    def step_alpha(self, alpha):
        """The single joint angle whose step count (floquet.step_count) suits the chain:
        1/cos α_eff − 1 = Σ_j (1/cos α_j − 1), α_j itself for one joint. [rad]"""
        excess = np.sum(1.0 / np.cos(self.angles(alpha)) - 1.0)
        return float(np.arccos(1.0 / (1.0 + excess)))

    def step_mesh(self, alpha, steps, stop):
        """``steps + 1`` times from 0 to ``stop``, uniform in s = τ + mean_j (Φ̄_j(τ) − Φ̄_j(0))
        (Φ̄_j the nominal output angle of joint j): dense where the shafts turn fast. For one
        joint it is :func:`ujstab.floquet.step_mesh`."""
        angles = self.angles(alpha)
        phases = np.array(self.phase)

        def s_and_slope(tau):
            motion = nominal_motion(tau, angles, phases)
            start = nominal_motion(np.zeros(1), angles, phases).outputs[:, :1]
            return (tau + np.mean(motion.outputs - start, axis=0),
                    1.0 + np.mean(motion.speed[1:], axis=0))

        stop_s = s_and_slope(np.array([stop]))[0][0]
        s = np.linspace(0.0, stop_s, steps + 1)
        tau = s * stop / stop_s
        for _ in range(50):
            value, slope = s_and_slope(tau)
            update = (value - s) / slope
            tau = np.clip(tau - update, 0.0, stop)
            if np.max(np.abs(update)) < 1e-15:
                break
        tau[0], tau[-1] = 0.0, stop
        return tau

    def reversible(self, alpha):
        """Whether the linearized equations are time-reversible about τ = 0: undamped, and every
        η_j even in τ (true for phases that are multiples of π/2 relative to ψ_1 = 0)."""
        if self.damped:
            return False
        angles = self.angles(alpha)
        plus = nominal_motion(_EVEN_SAMPLES, angles, np.array(self.phase)).eta
        minus = nominal_motion(-_EVEN_SAMPLES, angles, np.array(self.phase)).eta
        return bool(np.max(np.abs(plus - minus)) <= _EVEN_TOLERANCE * np.max(np.abs(plus)))

    def full_matrices(self):
        """The :class:`ChainMatrices` of this chain (cached)."""
        if "full" not in self._cache:
            self._cache["full"] = full_matrices(self)
        return self._cache["full"]


# -- kinematics (docs/theory.md §13) --------------------------------------------------------


def joint_output(theta, alpha, phase):
    """Output angle ψ + F(Θ − ψ; α) of a joint with input angle Θ (continuous). [rad]"""
    theta = np.asarray(theta, dtype=float)
    return phase + mdl.output_angle(theta - phase, alpha)


@dataclass(frozen=True)
class NominalMotion:
    """The rigid kinematic motion of a chain at a set of τ (T of them), J joints, S = J + 1.

    inputs, outputs : (J, T) absolute input angle Θ̄_j and output angle Φ̄_j of each joint.
        [rad]
    eta, eta1, eta2 : (J, T) speed ratio η_j and its first two τ-derivatives. [-]
    eta_theta : (J, T) ∂η_j/∂Θ at the nominal input (the slope the T-term needs). [-]
    speed, accel : (S, T) nominal speed c_s = dΦ̄_{s−1}/dτ of shaft s and its τ-derivative
        (c_1 = 1, c_1' = 0). [-]
    """

    inputs: np.ndarray
    outputs: np.ndarray
    eta: np.ndarray
    eta1: np.ndarray
    eta2: np.ndarray
    eta_theta: np.ndarray
    speed: np.ndarray
    accel: np.ndarray


def nominal_motion(tau, alphas, phases):
    """The :class:`NominalMotion` at each τ for joint angles ``alphas`` and phases ``phases``.

    Joint by joint: Θ̄_1 = τ, Θ̄_{j+1} = Φ̄_j = ψ_j + F(Θ̄_j − ψ_j; α_j); the τ-derivatives by
    the chain rule, exact (closed-form η, η_Θ, η_ΘΘ of docs/theory.md §4 at Θ̄_j − ψ_j).
    """
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    theta = tau
    speed, accel = np.ones_like(tau), np.zeros_like(tau)
    rows = {key: [] for key in ("inputs", "outputs", "eta", "eta1", "eta2", "eta_theta")}
    speeds, accels = [speed], [accel]
    for alpha, phase in zip(alphas, phases):
        x = theta - phase
        eta, eta_x, eta_xx = mdl.speed_ratio(x, alpha)
        eta1 = eta_x * speed
        eta2 = eta_xx * speed**2 + eta_x * accel
        output = phase + mdl.output_angle(x, alpha)
        for key, value in (("inputs", theta), ("outputs", output), ("eta", eta),
                           ("eta1", eta1), ("eta2", eta2), ("eta_theta", eta_x)):
            rows[key].append(value)
        speed, accel = eta * speed, eta1 * speeds[-1] + eta * accel
        speeds.append(speed)
        accels.append(accel)
        theta = output
    return NominalMotion(**{k: np.array(v) for k, v in rows.items()},
                         speed=np.array(speeds), accel=np.array(accels))


def output_angle(chain, tau, alpha):
    """Nominal angle of the last shaft, Φ̄_{S−1}(τ), for the chain at ``alpha``. [rad]"""
    return nominal_motion(tau, chain.angles(alpha), chain.phase).outputs[-1]


# -- matrices (docs/theory.md §3, one block per shaft) ---------------------------------------------


@dataclass(frozen=True)
class ChainMatrices:
    """Full dimensionless matrices of a chain (docs/theory.md §3 generalized), all (N, N).

    mass : Mf; damping : Ω·Cf; stiffness : Ω²·Kf.
    offsets : (S,) full index of the first node of each shaft.
    free : (n,) full indices of the free coordinates, in order (all but the first node of
        every shaft).
    starts : (J,) full index of the first node of shaft j + 1 (the row of η_j in G).
    ends : (J,) free index of the end node of shaft j (the column of η_j in G).
    torque_mass, torque_damping : (J,) row sums of Mf and Ω·Cf at the first node of shaft
        j + 1 over that shaft: T_j = torque_mass_j c_{j+1}' + torque_damping_j c_{j+1} / Ω.
    """

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    offsets: np.ndarray
    free: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    torque_mass: np.ndarray
    torque_damping: np.ndarray


def full_matrices(chain):
    """Assemble :class:`ChainMatrices`: blkdiag(γ_s M_s) + yokes, 2ζ blkdiag(ϑ_s μ_s (ν_s M_s +
    K_s)), blkdiag(μ_s K_s), with γ_1 = μ_1 = ϑ_1 = 1."""
    sizes = [2 * n + 1 for n in chain.elements]
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
    size = int(sum(sizes))
    gamma = (1.0,) + chain.gamma
    mu = (1.0,) + chain.mu
    theta = (1.0,) + chain.theta
    mass, damping, stiffness = (np.zeros((size, size)) for _ in range(3))
    for s, n in enumerate(chain.elements):
        m, k = mdl.shaft_matrices(n)
        block = slice(offsets[s], offsets[s] + sizes[s])
        mass[block, block] = gamma[s] * m
        damping[block, block] = 2 * chain.zeta * theta[s] * mu[s] * (chain.nu[s] * m + k)
        stiffness[block, block] = mu[s] * k
    ends_full = offsets[:-1] + 2 * np.array(chain.elements[:-1])
    starts = offsets[1:]
    for j, lam in enumerate(chain.lam):
        mass[ends_full[j], ends_full[j]] += lam
        mass[starts[j], starts[j]] += lam
    free = np.setdiff1d(np.arange(size), offsets)
    position = {int(i): f for f, i in enumerate(free)}
    ends = np.array([position[int(i)] for i in ends_full])
    shaft_of = [slice(offsets[s], offsets[s] + sizes[s]) for s in range(1, chain.shafts)]
    torque_mass = np.array([mass[starts[j], shaft_of[j]].sum() for j in range(chain.joints)])
    torque_damping = np.array([damping[starts[j], shaft_of[j]].sum()
                               for j in range(chain.joints)])
    return ChainMatrices(mass, damping, stiffness, offsets, free, starts, ends, torque_mass,
                         torque_damping)


def _constraint(full, n, values, identity):
    """G (``identity``) or G', G'' (not): η_j-like ``values`` (J, T) at (start_j, end_j)."""
    count = values.shape[1]
    out = np.zeros((count, len(full.mass), n))
    if identity:
        out[:, full.free, np.arange(n)] = 1.0
    for j in range(len(full.starts)):
        out[:, full.starts[j], full.ends[j]] = values[j]
    return out


def coefficients(chain, tau, alpha):
    """The Ω-independent pieces of M, C, K of the linearized chain (docs/theory.md §13).

    Same form as :func:`ujstab.model.coefficients` (docs/theory.md §5): M = Gᵀ Mf G,
    C = Gᵀ (2 Mf G' + Cf G), K = Gᵀ (Mf G'' + Cf G' + Kf G) + Σ_j η_Θ,j T_j e_j e_jᵀ, with one
    η_j entry per joint in G and e_j the end node of shaft j.
    """
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    full = chain.full_matrices()
    motion = nominal_motion(tau, chain.angles(alpha), chain.phase)
    n = chain.n_free
    g = _constraint(full, n, motion.eta, True)
    g1 = _constraint(full, n, motion.eta1, False)
    g2 = _constraint(full, n, motion.eta2, False)
    gt = np.swapaxes(g, 1, 2)
    mf, cf, kf = full.mass, full.damping, full.stiffness

    mass = gt @ mf @ g
    gyro = gt @ mf @ g1
    damping = gt @ cf @ g
    damping_shift = gt @ cf @ g1
    inertial_shift = gt @ mf @ g2
    stiffness0 = inertial_shift.copy()
    stiffness1 = damping_shift.copy()
    for j in range(chain.joints):
        # T_j: torque at the first node of shaft j + 1 along the nominal motion; its mass part
        # is Ω-free, its damping part carries 1/Ω. Times η_Θ,j at the end node of shaft j.
        k = full.ends[j]
        torque_mass = full.torque_mass[j] * motion.accel[j + 1]
        torque_damping = full.torque_damping[j] * motion.speed[j + 1]
        stiffness0[:, k, k] += motion.eta_theta[j] * torque_mass
        stiffness1[:, k, k] += motion.eta_theta[j] * torque_damping
    stiffness2 = gt @ kf @ g
    return mdl.Coefficients(mass, 2.0 * gyro, damping, stiffness0, stiffness1, stiffness2, gyro,
                            np.swapaxes(g1, 1, 2) @ mf @ g1, damping_shift, inertial_shift)
