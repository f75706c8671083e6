"""docs/theory.md §5.4: the p = q = 1 matrices in the seed's printed normalization.

The table in §5.4 states, entry by entry, what the construction of §3–§5.3 gives where the
seed's printed Eqs. 19–24 are wrong, and which printed entries are right. This test evaluates
ujstab's matrices (``ujstab.model.coefficients``) at random parameters and times and compares
them with those closed-form entries, so the document cannot drift from the code. The forcing N,
which the code does not need for stability, is formed from the §5.3 definition
N = −Gᵀ (Mf y_nom″ + Cf y_nom′) with the code's full matrices.
"""

import numpy as np
import pytest

from ujstab import model as mdl


def _entries(g2, m2, lam, z, n1, n2, t2, w, eta, e1, e2):
    """Every nonzero entry of the printed normalization, as §5.4 states it (1-based)."""
    M = {(1, 1): 16, (1, 2): 2, (2, 1): 2,
         (2, 2): 4 + 4 * g2 * eta**2 + 30 * lam * (1 + eta**2),
         (2, 3): 2 * g2 * eta, (2, 4): -g2 * eta, (3, 2): 2 * eta, (4, 2): -eta,
         (3, 3): 16, (3, 4): 2, (4, 3): 2, (4, 4): 4}
    C = {(1, 1): 16 * n1 + 160, (1, 2): 2 * n1 - 80, (2, 1): 2 * n1 - 80,
         (2, 2): (4 * g2 * eta * e1 * w / z + 30 * lam * eta * e1 * w / z
                  + t2 * m2 * eta**2 * (4 * n2 + 70) + 4 * n1 + 70),
         (2, 3): (2 * n2 - 80) * t2 * m2 * eta, (2, 4): (10 - n2) * t2 * m2 * eta,
         (3, 2): 2 * (e1 * w / z + eta * t2 * m2 * (n2 - 40) / g2),
         (4, 2): -e1 * w / z + eta * t2 * m2 * (10 - n2) / g2,
         (3, 3): 16 * (n2 + 10) * t2 * m2 / g2, (3, 4): (2 * n2 - 80) * t2 * m2 / g2,
         (4, 3): (2 * n2 - 80) * t2 * m2 / g2, (4, 4): (4 * t2 * m2 * n2 + 70 * t2 * m2) / g2}
    K = {(1, 1): 16, (1, 2): -8, (2, 1): -8,
         (2, 2): (7 + 7 * m2 * eta**2
                  + w**2 * ((2 * g2 / 5 + 3 * lam) * eta * e2 + (g2 / 2 + 3 * lam) * e1**2)
                  + z * w * t2 * m2 * eta * e1 * (9 * n2 / 5 + 14)),
         (2, 3): -8 * m2 * eta, (2, 4): m2 * eta,
         (3, 2): -8 * m2 * eta / g2 + w**2 * e2 / 5 + z * w * t2 * m2 * e1 * (2 * n2 / 5 - 16) / g2,
         (4, 2): m2 * eta / g2 - w**2 * e2 / 10 + z * w * t2 * m2 * e1 * (2 - n2 / 5) / g2,
         (3, 3): 16 * m2 / g2, (3, 4): -8 * m2 / g2, (4, 3): -8 * m2 / g2, (4, 4): 7 * m2 / g2}
    N = [-8 * n1 * z / w,
         -2 * t2 * m2 * n2 * eta**2 * z / w - g2 * eta * e1 * (1 + 6 * lam / g2) - 2 * n1 * z / w,
         -4 * e1 - 8 * t2 * m2 * n2 * eta * z / (w * g2),
         -e1 - 2 * eta * t2 * m2 * n2 * z / (w * g2)]

    def dense(table):
        out = np.zeros((4, 4))
        for (i, j), value in table.items():
            out[i - 1, j - 1] = value
        return out

    return dense(M), dense(C), dense(K), np.array(N)


@pytest.mark.parametrize("seed", range(5))
def test_section_5_4_table_matches_the_built_matrices(seed):
    rng = np.random.default_rng(seed)
    g2, m2, lam, z, n1, n2, t2 = rng.uniform(0.2, 2.0, 7)
    z /= 2.0  # ζ within its accepted range [0, 1] (ujstab/ranges.py)
    w, alpha, tau = rng.uniform(0.3, 5.0), rng.uniform(0.05, 1.3), rng.uniform(0.0, np.pi)
    model = mdl.Model(gamma2=g2, mu2=m2, lam=lam, zeta=z, nu1=n1, nu2=n2, theta2=t2)
    co = mdl.coefficients(model, [tau], alpha)
    mass = co.mass[0]
    damping = co.damping_free[0] + co.damping[0] / w
    stiffness = co.stiffness0[0] + co.stiffness1[0] / w + co.stiffness2[0] / w**2

    full = mdl.full_matrices(model)
    eta, e1, e2 = (float(v[0]) for v in mdl.speed_ratio([tau], alpha))
    g = mdl.constraint_matrices(model, [eta])[0]
    accel = np.r_[0, 0, 0, e1, e1, e1]  # nominal: shaft 1 turns uniformly, shaft 2 with F(τ)
    speed = np.r_[1, 1, 1, eta, eta, eta]
    forcing = -g.T @ (full.mass @ accel + full.damping / w @ speed)

    rows = np.diag([1.0, 1.0, 1.0 / g2, 1.0 / g2])  # the seed divides shaft 2's rows by γ2
    printed = (30 * rows @ mass, 15 * w / z * rows @ damping, 3 * w**2 * rows @ stiffness,
               6 * rows @ forcing)
    stated = _entries(g2, m2, lam, z, n1, n2, t2, w, eta, e1, e2)
    for name, built, doc in zip("MCKN", printed, stated):
        np.testing.assert_allclose(built, doc, rtol=1e-12, atol=1e-12, err_msg=name)
