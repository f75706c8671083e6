"""Exact nonlinear equations of a chain of shafts and joints, and its periodic orbit
(docs/theory.md §13.5; the chain version of docs/theory.md §9–10).

Free coordinates are the absolute angles X of every node but the first of each shaft; inside
this module they are measured from τ, u = X − τ, so the periodic orbit is strictly π-periodic
(every shaft advances by π per period, as each joint's output does). The first node of shaft
j + 1 stands at Y = ψ_j + F(X_end,j − ψ_j; α_j), so with J = ∂Y/∂X (identity on the free rows,
η_j at the first node of shaft j + 1 and the column of the end node of shaft j)

    Y′ = J X′ + ∂Y/∂τ,   Y″ = J X″ + a,   a_j = η_Θ(X_end,j − ψ_j) X_end,j′² (joint rows)
    (Jᵀ Mf J) X″ = −Jᵀ (Mf a + Cf Y′ + Kf Y).

This is a reference implementation: plain numpy, one operating point at a time, the Jacobian
of the right-hand side by complex steps (exact to round-off), scipy's DOP853 at rtol = atol =
1e-12 for the trajectory and its variational equation together. Accurate (multipliers to about
1e-10) but slow, seconds per point: for ``ujstab verify``-style checks, not for charts.

Along the converged orbit the forced response about it (docs/theory.md §13.7) is read off:
the peak twist of every shaft and the peak torque at every joint, located between the
integrator's steps as docs/theory.md §11.3 locates the two-shaft peaks (the largest local
maxima of the step values and their neighbours, quintic Hermite interpolation with u″ from
the equations).
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from . import chain_forced, floquet, forced
from . import model as mdl
from .chain import nominal_motion

RTOL = ATOL = 1e-12
_STEP = 1e-30  # complex step
_MAX_ITERATIONS = 10
_RESIDUAL = 1e-10


@dataclass(frozen=True)
class ChainOrbit:
    """The periodic orbit of the exact chain equations at one point, and its multipliers.

    success, message : whether Newton converged, and how (or why not).
    initial_state : z(0) = [u; u′] with u = X − τ, shape (2n,). [rad, -]
    multipliers : (2n,) complex, sorted by decreasing modulus (NaN without an orbit). [-]
    rho_max, stable, zone : as :class:`ujstab.floquet.FloquetResult` (None/"" without orbit).
    residual : max |z(π) − z(0)| at the last iterate; iterations : integrations done.
    peak_twist : (S,) peak |X_end − X_start| of each shaft along the orbit. [rad]
    peak_torque : (J,) peak |T_j| at each joint along the orbit, T_j/k1 = μ_j n_j (Y_e−2 −
        4 Y_e−1 + 3 Y_e) from the strain of shaft j's last element (docs/theory.md §13.7).
        [k1·rad] Both peaks are located between the integrator's steps (module docstring).
    singular : True where Newton stopped because Φ − I is singular (a multiplier at +1).
    """

    omega: float
    alpha: float
    success: bool
    message: str
    initial_state: np.ndarray = field(repr=False)
    multipliers: np.ndarray = field(repr=False)
    rho_max: float = float("nan")
    stable: bool | None = None
    zone: str = ""
    residual: float = float("nan")
    iterations: int = 0
    peak_twist: tuple = ()
    monodromy: np.ndarray = field(default=None, repr=False)
    tolerance: float = floquet.DEFAULT_TOLERANCE
    peak_torque: tuple = ()
    singular: bool = False

    @property
    def steps(self):
        """Fixed steps per period: 0, the integrator is adaptive (DOP853)."""
        return 0


class ChainEquations:
    """The exact equations of ``chain`` at joint angles ``chain.angles(alpha)`` and speed Ω."""

    def __init__(self, chain, omega, alpha):
        full = chain.full_matrices()
        self.chain = chain
        self.omega = float(omega)
        self.alpha = float(alpha)
        self.angles = chain.angles(alpha)
        self.phases = np.array(chain.phase, dtype=float)
        self.n = chain.n_free
        self.free = full.free
        self.starts, self.ends = full.starts, full.ends
        self.mass = full.mass
        self.damping = full.damping / self.omega
        self.stiffness = full.stiffness / self.omega**2
        self.size = len(full.mass)
        self.signal_rows = chain_forced.signal_rows(chain)  # twists, then joint torques

    def _joints(self, u, tau):
        """(F, η, η_Θ) at each joint for states u (B, n): arrays (B, J), complex-safe."""
        out = []
        for j, (alpha, psi) in enumerate(zip(self.angles, self.phases)):
            x = tau + u[:, self.ends[j]] - psi
            c, s2 = np.cos(alpha), np.sin(alpha) ** 2
            d = 1.0 - s2 * np.sin(x) ** 2
            f = x + np.arctan((c - 1.0) * np.sin(x) * np.cos(x) / (np.cos(x) ** 2
                                                                   + c * np.sin(x) ** 2))
            out.append((psi + f - tau, c / d, c * s2 * np.sin(2.0 * x) / d**2))
        return out

    def rhs(self, tau, z):
        """z′ = g(τ, z) for a batch of states z = [u; u′] (B, 2n), real or complex."""
        n = self.n
        u, w = z[:, :n], z[:, n:]
        batch = len(z)
        dtype = z.dtype
        dev = np.zeros((batch, self.size), dtype=dtype)  # Y − τ
        speed = np.ones((batch, self.size), dtype=dtype)  # Y′
        accel = np.zeros((batch, self.size), dtype=dtype)  # a (the part of Y″ not J X″)
        jac = np.zeros((batch, self.size, n), dtype=dtype)
        dev[:, self.free] = u
        speed[:, self.free] = 1.0 + w
        jac[:, self.free, np.arange(n)] = 1.0
        for j, (angle, eta, eta_theta) in enumerate(self._joints(u, tau)):
            r, k = self.starts[j], self.ends[j]
            dev[:, r] = angle
            speed[:, r] = eta * (1.0 + w[:, k])
            accel[:, r] = eta_theta * (1.0 + w[:, k]) ** 2
            jac[:, r, k] = eta
        force = accel @ self.mass.T + speed @ self.damping.T + dev @ self.stiffness.T
        jt = np.swapaxes(jac, 1, 2)
        lhs = jt @ self.mass @ jac
        acc = np.linalg.solve(lhs, -(jt @ force[:, :, None]))[:, :, 0]
        return np.concatenate([w, acc], axis=1)

    def jacobian(self, tau, z):
        """∂g/∂z at one state z (2n,) by complex steps: (2n, 2n)."""
        d = 2 * self.n
        probe = z[None].astype(complex) + 1j * _STEP * np.eye(d)
        return np.imag(self.rhs(tau, probe)).T / _STEP

    def kinematic_state(self):
        """The rigid kinematic motion at τ = 0: u = Φ̄ − τ and u′ = c − 1 per shaft node."""
        motion = nominal_motion(np.zeros(1), self.angles, self.phases)
        shaft = np.searchsorted(self.chain.full_matrices().offsets, self.free, side="right") - 1
        angle = np.concatenate([[0.0], motion.outputs[:, 0]])[shaft]
        speed = motion.speed[:, 0][shaft]
        return np.concatenate([angle, speed - 1.0])

    def period_map(self, z0):
        """(z(π), Φ) for the start z0: the state after one period and the monodromy."""
        d = 2 * self.n

        def both(tau, y):
            z = y[:d]
            g = self.rhs(tau, z[None])[0]
            big = self.jacobian(tau, z) @ y[d:].reshape(d, d)
            return np.concatenate([g, big.ravel()])

        sol = solve_ivp(both, (0.0, mdl.PERIOD), np.concatenate([z0, np.eye(d).ravel()]),
                        method="DOP853", rtol=RTOL, atol=ATOL)
        end = sol.y[:, -1]
        return end[:d], end[d:].reshape(d, d), sol

    def signals(self, taus, u):
        """The S twists X_end − X_start and the J joint torques T_j/k1 (docs/theory.md §13.7)
        at times ``taus`` (T,) for coordinates u (T, n): shape (T, S + J). [rad, k1·rad]

        Both are linear in the node angles Y with weights summing to 0, so they are taken on
        Y − τ: u on the free nodes, ψ_j + F(τ + u_end,j − ψ_j) − τ on the first node of
        shaft j + 1, 0 on the driven one."""
        taus = np.asarray(taus, dtype=float)
        dev = np.zeros((len(u), self.size))
        dev[:, self.free] = u
        for j, (angle, _, _) in enumerate(self._joints(u, taus)):
            dev[:, self.starts[j]] = angle
        return dev @ self.signal_rows.T

    def twist(self, taus, states):
        """Twist X_end − X_start of each shaft at times ``taus`` (T,) for states (T, 2n):
        shape (T, S). [rad]"""
        return self.signals(taus, states[:, : self.n])[:, : self.chain.shafts]

    def peaks(self, taus, states):
        """Peaks over one period of |twist| of each shaft and |T_j| of each joint, for the
        states (T + 1, 2n) at the integrator's steps ``taus`` (T + 1,) from 0 to π: the
        largest local maxima of the step values are bracketed by their neighbours and
        located between them by quintic Hermite interpolation with u″ from the right-hand
        side (:func:`ujstab.forced.peak_brackets`, :func:`ujstab.forced.refined_peaks`, as
        docs/theory.md §11.3 does for two shafts). Shape (S + J,). [rad, k1·rad]"""
        n = self.n
        taus = np.asarray(taus, dtype=float)
        values = self.signals(taus, states[:, :n])
        kinds = values.shape[1]
        nodes, times = forced.peak_brackets(taus[None], values[None])
        around = states[nodes[0]].reshape(-1, 2 * n)  # (3 per bracket, 2n)
        accel = self.rhs(times.ravel(), around)[:, n:]
        shape = nodes.shape + (n,)

        def signals_at(t, u, _alpha):
            return self.signals(t.ravel(), u.reshape(-1, n)).reshape(t.shape + (kinds,))

        return forced.refined_peaks(signals_at, times, around[:, :n].reshape(shape),
                                    around[:, n:].reshape(shape), accel.reshape(shape),
                                    np.array([self.alpha]))[0]


def periodic_orbit(chain, omega, alpha, tolerance=floquet.DEFAULT_TOLERANCE, guess=None):
    """Newton shooting for the periodic orbit of the exact chain equations at (Ω, α).

    chain : :class:`ujstab.chain.Chain`; ``alpha`` sets its :attr:`axis` joints. [rad]
    guess : start state z(0) (default: the kinematic motion). Returns a :class:`ChainOrbit`.
    """
    eq = ChainEquations(chain, omega, alpha)
    d = 2 * eq.n
    z0 = eq.kinematic_state() if guess is None else np.asarray(guess, dtype=float)
    start = z0.copy()
    residual = np.inf
    for iteration in range(1, _MAX_ITERATIONS + 1):
        with np.errstate(all="ignore"):
            end, phi, sol = eq.period_map(z0)
        if not (sol.success and np.all(np.isfinite(end))):
            return _failed(eq, "the trajectory left the range of the equations", z0,
                           residual, iteration, tolerance)
        gap = end - z0
        residual = float(np.max(np.abs(gap)))
        if residual <= _RESIDUAL:
            rho = floquet.sorted_multipliers(phi)
            stable, zone = floquet.classify(rho, tolerance)
            peaks = eq.peaks(sol.t, sol.y[:d].T)
            shafts = chain.shafts
            return ChainOrbit(eq.omega, eq.alpha, True,
                              f"converged in {iteration - 1} Newton steps "
                              f"(residual {residual:.1e})", z0, rho, float(abs(rho[0])),
                              bool(stable), zone, residual, iteration,
                              tuple(float(t) for t in peaks[:shafts]), phi, float(tolerance),
                              tuple(float(t) for t in peaks[shafts:]))
        if np.linalg.cond(phi - np.eye(d)) > 1e13:
            return _failed(eq, "Φ − I is singular (a multiplier at +1)", z0, residual,
                           iteration, tolerance, singular=True)
        z0 = z0 - np.linalg.solve(phi - np.eye(d), gap)
        if np.max(np.abs(z0 - start)) > np.pi:
            return _failed(eq, "Newton diverged: no periodic orbit near the starting guess",
                           z0, residual, iteration, tolerance)
    return _failed(eq, f"Newton did not converge in {_MAX_ITERATIONS} integrations", z0,
                   residual, _MAX_ITERATIONS, tolerance)


def _failed(eq, message, z0, residual, iterations, tolerance, singular=False):
    d = 2 * eq.n
    return ChainOrbit(eq.omega, eq.alpha, False, message, z0,
                      np.full(d, np.nan + 1j * np.nan), residual=residual,
                      iterations=iterations, tolerance=float(tolerance), singular=singular)


@dataclass(frozen=True)
class ChainSimulation:
    """Time history of the exact chain equations from a perturbed start (docs/theory.md §13.5).

    tau : times, ``samples`` per period of π, shape (T,). [-]
    state : z = [u; u′] with u = X − τ, shape (T, 2n). [rad, -]
    twist : (T, S) twist X_end − X_start of each shaft. [rad]
    speed_fluctuation : (T,) speed of the last shaft's free end minus 1. [-]
    orbit : the :class:`ChainOrbit` at this point; orbit_twist, orbit_speed_fluctuation the
        same signals along it (NaN without an orbit); deviation : (T,) max-norm distance of z
        from the orbit (NaN without one).
    """

    omega: float
    alpha: float
    success: bool
    message: str
    samples: int
    tau: np.ndarray = field(repr=False)
    state: np.ndarray = field(repr=False)
    twist: np.ndarray = field(repr=False)
    speed_fluctuation: np.ndarray = field(repr=False)
    orbit: ChainOrbit = field(repr=False)
    orbit_twist: np.ndarray = field(repr=False)
    orbit_speed_fluctuation: np.ndarray = field(repr=False)
    deviation: np.ndarray = field(repr=False)

    @property
    def revolutions(self):
        """Revolutions of the input shaft, τ/(2π), shape (T,). [-]"""
        return self.tau / (2.0 * np.pi)

    def strobe_deviation(self):
        """Distance from the orbit at τ = kπ, shape (periods + 1,)."""
        return self.deviation[:: self.samples]

    def growth_per_period(self, skip=None):
        """exp of the least-squares slope of log(deviation) at τ = kπ over periods k ≥ ``skip``
        (default a third of them); compare with ``orbit.rho_max``. [-]"""
        strobe = self.strobe_deviation()
        k = np.arange(len(strobe))
        skip = len(strobe) // 3 if skip is None else skip
        use = (k >= skip) & np.isfinite(strobe) & (strobe > 0)
        if use.sum() < 2:
            return np.nan
        return float(np.exp(np.polyfit(k[use], np.log(strobe[use]), 1)[0]))


def simulate(chain, omega, alpha, periods=20, perturbation=1e-3, initial=None, orbit=None,
             samples=64):
    """Integrate the exact chain equations over ``periods`` periods of π (DOP853, rtol 1e-12).

    perturbation : added to every coordinate and speed of the start (a number), or an array
        (2n,) added as it is. initial : start state (default: the kinematic motion). orbit :
        the :class:`ChainOrbit` if known (else computed). Returns a :class:`ChainSimulation`.
    """
    if int(periods) != periods or periods < 1:
        raise ValueError(f"periods must be a whole number ≥ 1, got {periods}")
    periods = int(periods)
    eq = ChainEquations(chain, omega, alpha)
    if orbit is None:
        orbit = periodic_orbit(chain, omega, alpha)
    start = eq.kinematic_state() if initial is None else np.asarray(initial, dtype=float)
    start = start + np.broadcast_to(np.asarray(perturbation, dtype=float), start.shape)
    tau = np.linspace(0.0, periods * mdl.PERIOD, periods * samples + 1)
    states = [start] + ([orbit.initial_state] if orbit.success else [])
    histories = []
    success, message = True, f"integrated {periods} periods (DOP853, rtol {RTOL:g})"
    for z0 in states:
        with np.errstate(all="ignore"):
            sol = solve_ivp(lambda t, z: eq.rhs(t, z[None])[0], (0.0, tau[-1]), z0,
                            method="DOP853", rtol=RTOL, atol=ATOL, t_eval=tau)
        path = np.full((len(tau), len(z0)), np.nan)
        path[: sol.y.shape[1]] = sol.y.T
        if not sol.success or sol.y.shape[1] < len(tau):
            success = False
            message = f"the motion left the range of the equations near τ = {sol.t[-1]:.4g}"
        histories.append(path)
    n = eq.n
    twists = [eq.twist(tau, h) for h in histories]
    speeds = [h[:, 2 * n - 1] for h in histories]  # u′ of the last free node: X′ − 1
    nan = np.full(len(tau), np.nan)
    if orbit.success:
        orbit_twist, orbit_speed = twists[1], speeds[1]
        deviation = np.max(np.abs(histories[0] - histories[1]), axis=1)
    else:
        orbit_twist, orbit_speed = np.full_like(twists[0], np.nan), nan
        deviation = nan
    return ChainSimulation(eq.omega, eq.alpha, success, message, samples, tau, histories[0],
                           twists[0], speeds[0], orbit, orbit_twist, orbit_speed, deviation)
