"""How well the finite-element mesh resolves the modes a chart depends on.

The natural frequencies of docs/theory.md §3's quadratic elements converge to the continuum's from
above, their error falling as h⁴ (h the element length) once a mode is resolved. The error of
each mode is estimated against the same model on a mesh :data:`REFINEMENT` times finer,

    error_i ≈ ω_i / ω_i(fine) − 1,

whose own error is 1/REFINEMENT⁴ (1/256) of the coarse one in the h⁴ regime, so the estimate
is accurate to a few tenths of a percent of itself for resolved modes, and still of the right
size for modes the coarse mesh barely carries (the seed's mode 4: estimated 28.0 %, true
28.2 %; tests/test_mesh.py checks this against the exact fixed–free bar, docs/theory.md §8). A
reduced model's modes are compared with the refined nodal model, so the estimate includes the
reduction's error.

A chart is affected by a mode when its Ω range reaches an order-1 subharmonic (ω_i) or
sum-type ((ω_i + ω_j)/2) Eq. 26 line of that mode: those are the wide tongues.
"""

from dataclasses import dataclass, replace

import numpy as np

from .chain import Chain
from .model import Model
from .reduction import nodal
from .resonance import natural_frequencies

REFINEMENT = 4
"""The reference mesh has this many times the elements of each shaft."""
RESOLVED = 0.01
"""A mode is resolved when its estimated relative frequency error is at most this."""
POINT_WINDOW = 0.1
"""A single point at Ω "reaches" the lines within Ω·(1 ± POINT_WINDOW)."""
_MAX_SCALE = 64  # search limit for the element counts that resolve a mode


def refined(model, factor=REFINEMENT):
    """The nodal model (or chain) behind ``model`` with ``factor`` times the elements per
    shaft."""
    base = nodal(model)
    if isinstance(base, Chain):
        return replace(base, elements=tuple(factor * n for n in base.elements))
    p, q = base.elements
    return Model((factor * p, factor * q), base.gamma2, base.mu2, base.lam, base.zeta,
                 base.nu1, base.nu2, base.theta2)


def _at_zero(model):
    """``model`` whose α = 0 straightens every joint (a chain may keep its own angles)."""
    return model.with_axis("all") if hasattr(model, "with_axis") else model


def frequency_errors(model):
    """Estimated relative discretization error of each natural frequency of ``model`` at
    α = 0, in the order of :func:`ujstab.resonance.natural_frequencies`, shape (n,). [-]"""
    model = _at_zero(model)
    coarse = natural_frequencies(model)
    fine = natural_frequencies(refined(model))
    return coarse / fine[: len(coarse)] - 1.0


def resolving_elements(model, modes, tolerance=RESOLVED):
    """Smallest (s·p, s·q) (for a chain s·n_1, …, s·n_S), s = 2, 3, …, whose nodal mesh
    resolves every mode in ``modes`` (1-based) to ``tolerance``; None if s would exceed 64."""
    base = nodal(model)
    worst = max(modes)
    for s in range(2, _MAX_SCALE + 1):
        candidate = refined(base, s)
        if candidate.n_free < worst:
            continue
        if np.max(np.abs(frequency_errors(candidate)[np.array(modes) - 1])) <= tolerance:
            return candidate.elements
    return None


@dataclass(frozen=True)
class MeshCheck:
    """Modes reached by an Ω range whose frequencies are not resolved.

    modes : 1-based mode numbers (ascending). errors : their estimated relative errors. [-]
    elements : elements per shaft ((p, q), or one per shaft of a chain) that would resolve
        them, or None beyond 64× the elements. current : the elements per shaft now.
    """

    modes: tuple
    errors: tuple
    elements: tuple | None
    current: tuple
    omega_range: tuple

    def message(self):
        """The text of the one-line ``ujstab: warning:`` the chart commands print on stderr."""
        lo, hi = self.omega_range
        where = f"Ω = {lo:g}" if lo == hi else f"Ω ∈ [{lo:g}, {hi:g}]"
        listed = ", ".join(f"{m} ({100 * abs(e):.2g} %)" for m, e in zip(self.modes, self.errors))
        fix = (f"elements = {_listed(self.elements)} would resolve them to "
               f"{100 * RESOLVED:g} %" if self.elements
               else "no mesh up to 64× finer resolves them")
        return (f"{where} reaches order-1 subharmonic or sum-type lines of modes "
                f"{listed} whose frequency error with elements = {_listed(self.current)} "
                f"exceeds {100 * RESOLVED:g} %; {fix}")


def _listed(elements):
    """[p, q] or [n_1, …, n_S], as a config writes them."""
    return "[" + ", ".join(str(n) for n in elements) + "]"


def reached_modes(frequencies, omega_min, omega_max):
    """1-based modes with an order-1 subharmonic (ω_i) or sum-type ((ω_i + ω_j)/2) line in
    [omega_min, omega_max]; ``frequencies`` may be several rows, shape (..., n)."""
    w = np.atleast_2d(frequencies)
    found = set()
    for row in w:
        inside = (row >= omega_min) & (row <= omega_max)
        found.update(np.flatnonzero(inside) + 1)
        pair = 0.5 * (row[:, None] + row[None, :])
        i, j = np.nonzero((pair >= omega_min) & (pair <= omega_max))
        found.update(int(a) + 1 for a, b in zip(i, j) if a < b)
        found.update(int(b) + 1 for a, b in zip(i, j) if a < b)
    return sorted(int(m) for m in found)


def check(models, omega_min, omega_max, point=False):
    """A :class:`MeshCheck` for the models of a chart's rows (or one point), or None when
    every mode the range reaches is resolved.

    A mode counts as reached when its line lies in the range at the model's frequency or at
    the refined mesh's (the line a resolved mesh would draw). For a point, the range is
    Ω·(1 ± :data:`POINT_WINDOW`).
    """
    models = list(models)
    lo, hi = (omega_min * (1 - POINT_WINDOW), omega_max * (1 + POINT_WINDOW)) if point \
        else (omega_min, omega_max)
    bad = {}
    for model in map(_at_zero, models):
        coarse = natural_frequencies(model)
        fine = natural_frequencies(refined(model))[: len(coarse)]
        errors = coarse / fine - 1.0
        for m in reached_modes(np.vstack([coarse, fine]), lo, hi):
            if abs(errors[m - 1]) > RESOLVED:
                bad[m] = max(bad.get(m, 0.0), abs(float(errors[m - 1])))
    if not bad:
        return None
    modes = tuple(sorted(bad))
    worst = max(models, key=lambda m: nodal(m).n_free)
    return MeshCheck(modes, tuple(bad[m] for m in modes), resolving_elements(worst, modes),
                     tuple(nodal(worst).elements), (omega_min, omega_max))
