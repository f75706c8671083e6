"""ujstab.exact.right_hand_side (vectorized, written for speed) against the independent
transcription of MODEL.md §9 in tests/reference_exact.py (its own matrices from the shape
functions, its own kinematics, absolute angles Φ for shaft 2), one state at a time.

exact.py holds shaft 2 in deviations ψ = Φ − τ, z = [θ, ψ, θ', ψ']; the reference uses
z = [θ, Φ, θ', Φ'], so Φ = ψ + τ, Φ' = ψ' + 1 and Φ'' = ψ''. The damped model exercises the
mass-proportional drag on absolute speed.
"""

import numpy as np
import pytest
import reference_exact as rx

from ujstab import exact
from ujstab.model import Model

MODELS = [
    Model(),
    Model(elements=(2, 1), gamma2=1.3, mu2=0.7, lam=0.1, zeta=0.02, nu1=1.0, nu2=0.3,
          theta2=0.5),
    Model(elements=(1, 2), zeta=0.01, nu1=0.2, nu2=0.2),
    Model(elements=(3, 2), gamma2=0.6, mu2=1.7, lam=0.3, zeta=0.05, nu1=0.1, nu2=0.8,
          theta2=2.0),
]


@pytest.mark.parametrize("model", MODELS, ids=["seed", "odd", "damped", "fine"])
def test_right_hand_side_is_model_section_9(model):
    rng = np.random.default_rng(9)
    system = exact.exact_system(model)
    p, _ = model.elements
    n = model.n_free
    shaft2 = np.r_[2 * p : n]
    for _ in range(20):
        z = 0.3 * rng.normal(size=2 * n)
        tau, omega, alpha = rng.uniform(0, 3), rng.uniform(0.3, 4), rng.uniform(0, 1.3)
        fast = exact.right_hand_side(system, np.array([tau]), z[None], np.array([omega]),
                                     np.array([alpha]))[0]
        absolute = z.copy()
        absolute[shaft2] += tau
        absolute[n + shaft2] += 1.0
        slow = rx.Equations(model, omega, alpha)(tau, absolute[None])[0]
        slow[shaft2] -= 1.0  # ψ' = Φ' − 1
        assert np.max(np.abs(fast - slow)) <= 1e-11 * max(1.0, np.max(np.abs(slow)))
