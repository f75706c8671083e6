"""The linearized driveline model of docs/theory.md §3–5, in pure numpy.

Every matrix is built from its definition: unit element matrices are assembled into shaft
matrices, shafts into the full matrices ``Mf, Cf, Kf`` (§3), and the equations of the free
coordinates are projections with the constraint matrix ``G(τ)`` and its derivatives (§5).
Nothing here depends on how the equations are integrated.

Shapes: ``n = 2p + 2q`` free coordinates, ``N = n + 2`` full coordinates, ``d = 2n`` states.
"""

from dataclasses import dataclass

import numpy as np

from . import ranges
from .errors import ParameterError

# docs/theory.md §3: the 3-node quadratic torsion element of a unit shaft (before the 1/n, n
# scaling).
_ELEMENT_MASS = np.array([[4.0, 2.0, -1.0], [2.0, 16.0, 2.0], [-1.0, 2.0, 4.0]]) / 30.0
_ELEMENT_STIFFNESS = np.array([[7.0, -8.0, 1.0], [-8.0, 16.0, -8.0], [1.0, -8.0, 7.0]]) / 3.0

PERIOD = np.pi
"""Period of the coefficients in dimensionless time τ (the speed ratio has period π)."""


@dataclass(frozen=True)
class Model:
    """Dimensionless parameters of the two-shaft driveline (docs/theory.md §2).

    Attributes
    ----------
    elements : (p, q) — number of quadratic elements of shaft 1 and shaft 2. [-]
    gamma2 : J2/J1, inertia of shaft 2 relative to shaft 1. [-]
    mu2 : k2/k1, torsional stiffness of shaft 2 relative to shaft 1. [-]
    lam : λ = J_d/J1, inertia of each yoke relative to shaft 1. [-]
    zeta : ζ, stiffness-proportional damping ratio of shaft 1. [-]
    nu1, nu2 : ν1, ν2, mass- to stiffness-proportional damping ratios. [-]
    theta2 : ϑ2 = b2/b1, stiffness-proportional damping of shaft 2 relative to shaft 1. [-]

    The defaults are the seed's model (p = q = 1, equal shafts, massless yokes, no damping).
    """

    elements: tuple = (1, 1)
    gamma2: float = 1.0
    mu2: float = 1.0
    lam: float = 0.0
    zeta: float = 0.0
    nu1: float = 0.0
    nu2: float = 0.0
    theta2: float = 1.0

    def __post_init__(self):
        # The accepted ranges are those of ujstab/ranges.py (one table for config, CLI, API).
        if not (isinstance(self.elements, (tuple, list)) and len(self.elements) == 2):
            raise ParameterError(f"must be (p, q), two whole numbers, got {self.elements!r}",
                                 key="elements")
        for value in self.elements:
            ranges.check("model_elements", value, key="elements")
        for key, name in (("gamma2", "gamma2"), ("mu2", "mu2"), ("lam", "lambda"),
                          ("zeta", "zeta"), ("nu1", "nu1"), ("nu2", "nu2"),
                          ("theta2", "theta2")):
            ranges.check(name, getattr(self, key), key=key)

    @property
    def n_free(self):
        """Number of free coordinates n = 2p + 2q."""
        p, q = self.elements
        return 2 * p + 2 * q

    @property
    def damped(self):
        return self.zeta > 0


def shaft_matrices(n_elements):
    """Mass and stiffness matrices of a shaft of unit inertia and stiffness (docs/theory.md §3).

    Returns ``(M, K)``, each of shape ``(2 n + 1, 2 n + 1)``; the shaft's nodes in order.
    """
    size = 2 * n_elements + 1
    mass = np.zeros((size, size))
    stiffness = np.zeros((size, size))
    for e in range(n_elements):
        nodes = slice(2 * e, 2 * e + 3)
        mass[nodes, nodes] += _ELEMENT_MASS / n_elements
        stiffness[nodes, nodes] += _ELEMENT_STIFFNESS * n_elements
    return mass, stiffness


@dataclass(frozen=True)
class FullMatrices:
    """Full dimensionless matrices of docs/theory.md §3, split by their power of 1/Ω.

    ``Mf`` as defined; ``Cf = (1/Ω) damping`` and ``Kf = (1/Ω²) stiffness``.
    Index helpers: ``theta_end`` is θ_2p, ``phi0`` is φ_0, ``shaft2`` the columns of shaft 2.
    """

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    theta_end: int
    phi0: int
    shaft2: slice


def full_matrices(model):
    """Assemble ``Mf``, ``Ω·Cf`` and ``Ω²·Kf`` of docs/theory.md §3 (all of shape (N, N))."""
    p, q = model.elements
    m1, k1 = shaft_matrices(p)
    m2, k2 = shaft_matrices(q)
    n1 = 2 * p + 1
    size = n1 + 2 * q + 1
    theta_end, phi0 = 2 * p, n1
    shaft1, shaft2 = slice(0, n1), slice(n1, size)

    mass = np.zeros((size, size))
    mass[shaft1, shaft1] = m1
    mass[shaft2, shaft2] = model.gamma2 * m2
    mass[theta_end, theta_end] += model.lam
    mass[phi0, phi0] += model.lam

    damping = np.zeros((size, size))
    damping[shaft1, shaft1] = 2 * model.zeta * (model.nu1 * m1 + k1)
    damping[shaft2, shaft2] = 2 * model.zeta * model.theta2 * model.mu2 * (model.nu2 * m2 + k2)

    stiffness = np.zeros((size, size))
    stiffness[shaft1, shaft1] = k1
    stiffness[shaft2, shaft2] = model.mu2 * k2
    return FullMatrices(mass, damping, stiffness, theta_end, phi0, shaft2)


def speed_ratio(tau, alpha):
    """The U-joint speed ratio η0 and its first two derivatives at Θ = τ (docs/theory.md §4).

    η = cos α / D with D = 1 − sin²α sin²τ. Returns three arrays shaped like ``tau``. [-]
    """
    tau = np.asarray(tau, dtype=float)
    c, s2 = np.cos(alpha), np.sin(alpha) ** 2
    d = 1.0 - s2 * np.sin(tau) ** 2
    d1 = -s2 * np.sin(2 * tau)
    d2 = -2.0 * s2 * np.cos(2 * tau)
    eta = c / d
    eta1 = -c * d1 / d**2
    eta2 = c * (2.0 * d1**2 / d**3 - d2 / d**2)
    return eta, eta1, eta2


def speed_ratio_only(tau, alpha):
    """η0 alone at Θ = τ, the same bits as :func:`speed_ratio`'s first array, for callers that
    need no derivatives (a third of the work). [-]"""
    tau = np.asarray(tau, dtype=float)
    return np.cos(alpha) / (1.0 - np.sin(alpha) ** 2 * np.sin(tau) ** 2)


def output_angle(theta, alpha):
    """Output-yoke angle F(Θ) [rad], tan F = cos α tan Θ, continuous in Θ (docs/theory.md §4)."""
    theta = np.asarray(theta, dtype=float)
    c = np.cos(alpha)
    sin, cos = np.sin(theta), np.cos(theta)
    return theta + np.arctan((c - 1.0) * sin * cos / (cos**2 + c * sin**2))


def constraint_matrices(model, eta):
    """``G`` with the φ_0 entry set to each value in ``eta``: shape (len(eta), N, n).

    Passing η0, η0', η0'' gives G, G', G'' of docs/theory.md §5, except that G' and G'' must not
    keep the identity part; use :func:`constraint_derivative` for those.
    """
    p, q = model.elements
    n = model.n_free
    base = np.zeros((n + 2, n))
    base[1 : 2 * p + 1, : 2 * p] = np.eye(2 * p)  # θ_1..θ_2p; the row of θ_0 stays zero
    base[2 * p + 2 :, 2 * p :] = np.eye(2 * q)  # φ_1..φ_2q
    out = np.repeat(base[None], len(eta), axis=0)
    out[:, 2 * p + 1, 2 * p - 1] = eta
    return out


def constraint_derivative(model, eta_derivative):
    """G' or G'': zeros except ``eta_derivative`` in the (φ_0, θ_2p) entry. Shape (T, N, n)."""
    p, _ = model.elements
    n = model.n_free
    out = np.zeros((len(eta_derivative), n + 2, n))
    out[:, 2 * p + 1, 2 * p - 1] = eta_derivative
    return out


@dataclass(frozen=True)
class Coefficients:
    """M(τ), C(τ), K(τ) of docs/theory.md §5 at a set of τ, split by powers of 1/Ω.

    ``C = damping_free + damping/Ω`` and ``K = stiffness0 + stiffness1/Ω + stiffness2/Ω²``;
    each array has shape (T, n, n). ``gyro`` is B = Gᵀ Mf G', ``gyro_sq`` is G'ᵀ Mf G',
    ``damping_shift`` is Gᵀ (Ω·Cf) G' and ``inertial_shift`` is Gᵀ Mf G'' — pieces the
    canonical form needs.
    """

    mass: np.ndarray
    damping_free: np.ndarray
    damping: np.ndarray
    stiffness0: np.ndarray
    stiffness1: np.ndarray
    stiffness2: np.ndarray
    gyro: np.ndarray
    gyro_sq: np.ndarray
    damping_shift: np.ndarray
    inertial_shift: np.ndarray


def coefficients(model, tau, alpha, full=None):
    """Evaluate the Ω-independent pieces of M, C, K (docs/theory.md §5) at each τ in ``tau``.

    ``full`` may pass precomputed :func:`full_matrices` (for callers evaluating many times).
    A reduced model (docs/theory.md §12, :mod:`ujstab.reduction`) supplies its own projected
    coefficients, so every consumer of these pieces works on it unchanged.
    """
    if hasattr(model, "coefficients"):  # a reduced model (§12) or a chain (§13)
        return model.coefficients(tau, alpha)
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    full = full_matrices(model) if full is None else full
    eta, eta1, eta2 = speed_ratio(tau, alpha)
    g = constraint_matrices(model, eta)
    g1 = constraint_derivative(model, eta1)
    g2 = constraint_derivative(model, eta2)
    gt = np.swapaxes(g, 1, 2)
    mf, cf, kf = full.mass, full.damping, full.stiffness

    mass = gt @ mf @ g
    gyro = gt @ mf @ g1
    damping_free = 2.0 * gyro
    damping = gt @ cf @ g
    damping_shift = gt @ cf @ g1

    # T(τ): torque the cross delivers to the output side along the nominal motion (§5);
    # only the mass part is Ω-free, the damping part carries 1/Ω.
    torque_mass = mf[full.phi0, full.shaft2].sum() * eta1
    torque_damping = cf[full.phi0, full.shaft2].sum() * eta
    e = np.zeros(model.n_free)
    e[full.theta_end - 1] = 1.0  # θ_2p in free coordinates
    eet = np.outer(e, e)

    inertial_shift = gt @ mf @ g2
    stiffness0 = inertial_shift + (eta1 * torque_mass)[:, None, None] * eet
    stiffness1 = damping_shift + (eta1 * torque_damping)[:, None, None] * eet
    stiffness2 = gt @ kf @ g
    return Coefficients(mass, damping_free, damping, stiffness0, stiffness1, stiffness2, gyro,
                        np.swapaxes(g1, 1, 2) @ mf @ g1, damping_shift, inertial_shift)


def first_order_matrix(model, omega, alpha, tau, full=None):
    """A(τ) of docs/theory.md §5 for the state z = [x; x'], shape (T, 2n, 2n).

    This is the form the specification states; the Floquet engine integrates the equivalent
    canonical form of :func:`canonical_pieces` instead.
    """
    co = coefficients(model, tau, alpha, full)
    damp = co.damping_free + co.damping / omega
    stiff = co.stiffness0 + co.stiffness1 / omega + co.stiffness2 / omega**2
    minv = np.linalg.inv(co.mass)
    n = model.n_free
    out = np.zeros((len(co.mass), 2 * n, 2 * n))
    out[:, :n, n:] = np.eye(n)
    out[:, n:, :n] = -minv @ stiff
    out[:, n:, n:] = -minv @ damp
    return out


def canonical_pieces(model, alpha, tau, out=None):
    """State matrix in canonical coordinates w = [x; p], p = M x' + B x, split by powers of 1/Ω.

    With B = Gᵀ Mf G' the undamped equations of §5 are Hamiltonian in (x, p), so their state
    matrix is Hamiltonian and exponentials of it are exactly symplectic. Returns an array of
    shape (3, T, 2n, 2n): ``A_w(τ) = P[0] + P[1]/Ω + P[2]/Ω²``. With ζ = 0, P[1] is zero.
    ``out``, an array of that shape (a view of a larger one, say), receives the same values
    instead of a new array.

    Derivation: x' = M⁻¹(p − B x); with C = 2B + C_d and M' = B + Bᵀ,
    p' = (Bᵀ − C_d) M⁻¹ (p − B x) + (G'ᵀ Mf G' − Gᵀ Cf G' − K_s) x, where K_s is K without
    its Gᵀ Mf G'' and Gᵀ Cf G' terms.
    """
    co = coefficients(model, tau, alpha)
    n = model.n_free
    minv = np.linalg.inv(co.mass)
    b = co.gyro
    bt = np.swapaxes(b, 1, 2)
    # K_s: stiffness minus the G'' and Cf G' projections, split by power of 1/Ω.
    ks0 = co.stiffness0 - co.inertial_shift
    ks1 = co.stiffness1 - co.damping_shift
    ks2 = co.stiffness2

    if out is None:
        pieces = np.zeros((3, len(tau), 2 * n, 2 * n))
    else:
        pieces = out
        pieces[1:, :, :n] = 0.0
        pieces[2, :, n:, n:] = 0.0
    minv_b = minv @ b
    # Ω⁰ part
    pieces[0, :, :n, :n] = -minv_b
    pieces[0, :, :n, n:] = minv
    pieces[0, :, n:, :n] = -bt @ minv_b + co.gyro_sq - ks0
    pieces[0, :, n:, n:] = bt @ minv
    # 1/Ω part (damping)
    cd = co.damping
    pieces[1, :, n:, :n] = cd @ minv_b - co.damping_shift - ks1
    pieces[1, :, n:, n:] = -cd @ minv
    # 1/Ω² part (elastic stiffness)
    pieces[2, :, n:, :n] = -ks2
    return pieces


def canonical_transform(model, alpha, tau=0.0):
    """S(τ) with w = S z, z = [x; x'], w = [x; p] (p = M x' + B x). Shape (2n, 2n)."""
    co = coefficients(model, [tau], alpha)
    n = model.n_free
    s = np.eye(2 * n)
    s[n:, :n] = co.gyro[0]
    s[n:, n:] = co.mass[0]
    return s
