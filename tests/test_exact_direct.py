"""The exact equations of MODEL.md §9 transcribed literally, one state at a time, against
ujstab.exact.right_hand_side (which is vectorized and written for speed).

Full coordinates Y = [τ, τ+θ_1..τ+θ_2p, F(Θ), Φ_1..Φ_2q] with Θ = τ + θ_2p; shaft 2 is held
in deviations ψ = Φ − τ as in exact.py's state z = [θ, ψ, θ', ψ']. Then
(Jᵀ Mf J) x'' = −Jᵀ (Mf a + Cf Y' + Kf Y), with a = η'(Θ)(1 + θ_2p')² in the row of Φ_0.
The damped model exercises the mass-proportional drag on absolute speed.
"""

import numpy as np
import pytest

from ujstab import exact
from ujstab import model as mdl
from ujstab.model import Model

MODELS = [
    Model(),
    Model(elements=(2, 1), gamma2=1.3, mu2=0.7, lam=0.1, zeta=0.02, nu1=1.0, nu2=0.3,
          theta2=0.5),
    Model(elements=(1, 2), zeta=0.01, nu1=0.2, nu2=0.2),
]


def direct(model, tau, z, omega, alpha):
    full = mdl.full_matrices(model)
    mf, cf, kf = full.mass, full.damping / omega, full.stiffness / omega**2
    p, _ = model.elements
    n = model.n_free
    th, psi, thd, psid = z[: 2 * p], z[2 * p : n], z[n : n + 2 * p], z[n + 2 * p :]
    big_theta = tau + th[-1]
    eta, eta1, _ = mdl.speed_ratio(big_theta, alpha)
    y = np.r_[tau, tau + th, mdl.output_angle(big_theta, alpha), tau + psi]
    yd = np.r_[1.0, 1 + thd, eta * (1 + thd[-1]), 1 + psid]
    a = np.zeros(len(y))
    a[2 * p + 1] = eta1 * (1 + thd[-1]) ** 2
    jac = np.zeros((len(y), n))
    free = np.r_[1 : 2 * p + 1, 2 * p + 2 : n + 2]
    jac[free, np.arange(n)] = 1.0
    jac[2 * p + 1, 2 * p - 1] = eta
    xdd = np.linalg.solve(jac.T @ mf @ jac, -jac.T @ (mf @ a + cf @ yd + kf @ y))
    return np.r_[thd, psid, xdd]


@pytest.mark.parametrize("model", MODELS, ids=["seed", "odd", "damped"])
def test_right_hand_side_is_model_section_9(model):
    rng = np.random.default_rng(9)
    system = exact.exact_system(model)
    for _ in range(20):
        z = 0.3 * rng.normal(size=2 * model.n_free)
        tau, omega, alpha = rng.uniform(0, 3), rng.uniform(0.3, 4), rng.uniform(0, 1.3)
        fast = exact.right_hand_side(system, np.array([tau]), z[None], np.array([omega]),
                                     np.array([alpha]))[0]
        slow = direct(model, tau, z, omega, alpha)
        assert np.max(np.abs(fast - slow)) <= 1e-11 * max(1.0, np.max(np.abs(slow)))
