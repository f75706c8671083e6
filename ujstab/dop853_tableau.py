"""Butcher tableau of the 12-stage, order-8 Runge–Kutta method of Dormand and Prince.

This is the propagating method of the code DOP853 ("Dormand–Prince 8(5,3)"): 12 stages, order
8, with nodes c, coupling coefficients a_ij (explicit: j < i) and weights b. ujstab uses it as a
fixed-step method for the exact orbits (:mod:`ujstab.exact`, docs/theory.md §10); the embedded
error estimators and the dense-output stages of the adaptive code are not needed and not kept.

Sources of the coefficients:

* J. R. Dormand and P. J. Prince, "A family of embedded Runge–Kutta formulae", Journal of
  Computational and Applied Mathematics 6 (1980) 19–26 (the construction principle), and
  P. J. Prince and J. R. Dormand, "High order embedded Runge–Kutta formulae", same journal,
  7 (1981) 67–75 (the order-8 formulae; the 8(5,3) pair of DOP853 refines them).
* E. Hairer, S. P. Nørsett and G. Wanner, *Solving Ordinary Differential Equations I: Nonstiff
  Problems*, 2nd ed., Springer (1993), Chapter II (method DOP853), and the published code
  ``dop853.f`` (E. Hairer and G. Wanner), whose 30-digit decimal constants are typed below
  under their names there (c2 … c11 with c12 = 1, a21 … a1211, b1 … b12; 1-based).

Where a constant has a short exact form it is noted beside it (√6 enters through c4, c5); the
tests check these, the row sums c_i = Σ_j a_ij, and all 200 order conditions up to order 8
(tests/test_dop853_tableau.py).
"""

import numpy as np

STAGES = 12
ORDER = 8

# Nodes c_i (c_1 = 0).
_NODES = {
    2: 0.526001519587677318785587544488e-01,  # c3 · 2/3
    3: 0.789002279381515978178381316732e-01,  # c4 · 2/3
    4: 0.118350341907227396726757197510e00,  # (6 − √6)/30
    5: 0.281649658092772603273242802490e00,  # (6 + √6)/30
    6: 0.333333333333333333333333333333e00,  # 1/3
    7: 0.25e00,  # 1/4
    8: 0.307692307692307692307692307692e00,  # 4/13
    9: 0.651282051282051282051282051282e00,  # 127/195
    10: 0.6e00,  # 3/5
    11: 0.857142857142857142857142857142e00,  # 6/7
    12: 1.0e00,
}

# Coupling coefficients a_ij (zero where not listed).
_COUPLING = {
    (2, 1): 5.26001519587677318785587544488e-2,
    (3, 1): 1.97250569845378994544595329183e-2,
    (3, 2): 5.91751709536136983633785987549e-2,
    (4, 1): 2.95875854768068491816892993775e-2,
    (4, 3): 8.87627564304205475450678981324e-2,
    (5, 1): 2.41365134159266685502369798665e-1,
    (5, 3): -8.84549479328286085344864962717e-1,
    (5, 4): 9.24834003261792003115737966543e-1,
    (6, 1): 3.7037037037037037037037037037e-2,  # 1/27
    (6, 4): 1.70828608729473871279604482173e-1,
    (6, 5): 1.25467687566822425016691814123e-1,
    (7, 1): 3.7109375e-2,  # 19/512
    (7, 4): 1.70252211019544039314978060272e-1,
    (7, 5): 6.02165389804559606850219397283e-2,
    (7, 6): -1.7578125e-2,  # −9/512
    (8, 1): 3.70920001185047927108779319836e-2,
    (8, 4): 1.70383925712239993810214054705e-1,
    (8, 5): 1.07262030446373284651809199168e-1,
    (8, 6): -1.53194377486244017527936158236e-2,
    (8, 7): 8.27378916381402288758473766002e-3,
    (9, 1): 6.24110958716075717114429577812e-1,
    (9, 4): -3.36089262944694129406857109825e0,
    (9, 5): -8.68219346841726006818189891453e-1,
    (9, 6): 2.75920996994467083049415600797e1,
    (9, 7): 2.01540675504778934086186788979e1,
    (9, 8): -4.34898841810699588477366255144e1,
    (10, 1): 4.77662536438264365890433908527e-1,
    (10, 4): -2.48811461997166764192642586468e0,
    (10, 5): -5.90290826836842996371446475743e-1,
    (10, 6): 2.12300514481811942347288949897e1,
    (10, 7): 1.52792336328824235832596922938e1,
    (10, 8): -3.32882109689848629194453265587e1,
    (10, 9): -2.03312017085086261358222928593e-2,
    (11, 1): -9.3714243008598732571704021658e-1,
    (11, 4): 5.18637242884406370830023853209e0,
    (11, 5): 1.09143734899672957818500254654e0,
    (11, 6): -8.14978701074692612513997267357e0,
    (11, 7): -1.85200656599969598641566180701e1,
    (11, 8): 2.27394870993505042818970056734e1,
    (11, 9): 2.49360555267965238987089396762e0,
    (11, 10): -3.0467644718982195003823669022e0,
    (12, 1): 2.27331014751653820792359768449e0,
    (12, 4): -1.05344954667372501984066689879e1,
    (12, 5): -2.00087205822486249909675718444e0,
    (12, 6): -1.79589318631187989172765950534e1,
    (12, 7): 2.79488845294199600508499808837e1,
    (12, 8): -2.85899827713502369474065508674e0,
    (12, 9): -8.87285693353062954433549289258e0,
    (12, 10): 1.23605671757943030647266201528e1,
    (12, 11): 6.43392746015763530355970484046e-1,
}

# Weights b_i of the order-8 solution (b_2 … b_5 are zero).
_WEIGHTS = {
    1: 5.42937341165687622380535766363e-2,
    6: 4.45031289275240888144113950566e0,
    7: 1.89151789931450038304281599044e0,
    8: -5.8012039600105847814672114227e0,
    9: 3.1116436695781989440891606237e-1,
    10: -1.52160949662516078556178806805e-1,
    11: 2.01365400804030348374776537501e-1,
    12: 4.47106157277725905176885569043e-2,
}


def _arrays():
    a = np.zeros((STAGES, STAGES))
    for (i, j), value in _COUPLING.items():
        a[i - 1, j - 1] = value
    b = np.zeros(STAGES)
    for i, value in _WEIGHTS.items():
        b[i - 1] = value
    c = np.zeros(STAGES)
    for i, value in _NODES.items():
        c[i - 1] = value
    for array in (a, b, c):
        array.setflags(write=False)
    return a, b, c


A, B, C = _arrays()
"""The tableau as read-only arrays: A (12, 12) strictly lower triangular, B (12,), C (12,)."""
