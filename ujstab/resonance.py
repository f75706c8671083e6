"""Natural frequencies and the parametric resonance lines of the seed's Eq. 26
(docs/theory.md §7)."""

from dataclasses import dataclass

import numpy as np

from . import model as mdl

RESONANCE_TYPES = ("harmonic", "subharmonic", "sum", "difference")
_AVERAGING_ENTRIES = 4_000_000  # matrix entries evaluated at once while averaging
_AVERAGING_POINTS = 4096  # periodic trapezoid rule over one period; η is smooth for α < π/2


def natural_frequencies(model, alpha=0.0):
    """Natural frequencies ω_i in units of sqrt(k1/J1), ascending, shape (n,). [-]

    At α = 0 these are exact for the FE model; for α > 0 they are those of the time-averaged
    undamped system, from ⟨Gᵀ Mf G⟩ and ⟨Gᵀ K̂ G⟩ over one period.
    """
    if alpha == 0.0:
        tau = np.zeros(1)
    else:
        tau = np.linspace(0.0, mdl.PERIOD, _AVERAGING_POINTS, endpoint=False)
    import scipy.linalg  # here, not at the top: `ujstab --help` must not wait for it

    n = model.n_free
    chunk = max(1, _AVERAGING_ENTRIES // (n * n))  # bounds memory on fine meshes
    mass = stiffness = 0.0
    for lo in range(0, len(tau), chunk):
        co = mdl.coefficients(model, tau[lo : lo + chunk], alpha)
        mass = mass + co.mass.sum(axis=0)
        stiffness = stiffness + co.stiffness2.sum(axis=0)
    mass, stiffness = mass / len(tau), stiffness / len(tau)
    return np.sqrt(scipy.linalg.eigh(stiffness, mass, eigvals_only=True))


@dataclass(frozen=True)
class ResonanceLine:
    """One Eq. 26 line: type, mode indices i (and j for combinations, else 0), order k, Ω."""

    type: str
    i: int
    j: int
    k: int
    omega: float

    @property
    def label(self):
        """Short label: H11, S21 for single modes (mode, then order); C12+1, C12−1 for
        sum/difference types (modes, sign, order). Where a number has two digits a dot
        separates the numbers that would run together: H13.2 (mode 13, order 2), C10.12−1
        (modes 10 and 12), not H132 and C1012−1."""
        if self.type in ("harmonic", "subharmonic"):
            dot = "." if max(self.i, self.k) > 9 else ""
            return f"{self.type[0].upper()}{self.i}{dot}{self.k}"
        sign = "+" if self.type == "sum" else "−"
        dot = "." if max(self.i, self.j) > 9 else ""
        return f"C{self.i}{dot}{self.j}{sign}{self.k}"


def resonance_lines(frequencies, types=RESONANCE_TYPES, orders=(1, 2)):
    """Eq. 26 of the seed for the given frequencies (1-based mode numbers), all j > i.

    harmonic ω_i/(2k), subharmonic ω_i/(2k−1), sum (ω_i+ω_j)/(2k), difference (ω_j−ω_i)/(2k).
    Lines are listed by type, then k, then i, j.
    """
    w = np.asarray(frequencies, dtype=float)
    out = []
    for kind in types:
        if kind not in RESONANCE_TYPES:
            raise ValueError(f"resonance type must be one of {', '.join(RESONANCE_TYPES)}, "
                             f"got {kind!r}")
        for k in orders:
            for i in range(len(w)):
                if kind == "harmonic":
                    out.append(ResonanceLine(kind, i + 1, 0, k, w[i] / (2 * k)))
                elif kind == "subharmonic":
                    out.append(ResonanceLine(kind, i + 1, 0, k, w[i] / (2 * k - 1)))
                else:
                    for j in range(i + 1, len(w)):
                        value = w[i] + w[j] if kind == "sum" else w[j] - w[i]
                        out.append(ResonanceLine(kind, i + 1, j + 1, k, value / (2 * k)))
    return out
