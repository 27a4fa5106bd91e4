"""The excitation function gamma(V) of eq. (4): from the SMC potential u_s (dimensionless, 0..1) to the active
strain amplitude (dimensionless).

Two forms, selected by the ``activation`` parameter:

``"literal"``
    eq. (4) as printed, gamma = (1 - e^{1 - beta1 x})(1 - e^{1 - beta2 x}) H(x), x = V - V_th. It jumps from 0 to
    (1 - e)^2 ~ 2.95 at V = V_th, falls to 0 at x = 1/beta and rises again towards 1: not an activation.
``"smooth"`` (default)
    gamma = (1 - e^{-beta1 x_+})(1 - e^{-beta2 x_+}), x_+ = max(V - V_th, 0): eq. (4) without the offset "1 -" in
    the exponents. It is 0 below threshold, rises monotonically, stays in [0, 1), and behaves like
    beta1 beta2 x^2 at threshold, so it is C^1 there (value and slope zero): Newton's tangent is continuous in V.
    It keeps eq. (4)'s structure (the bi-exponential product of Patel et al. 2022, the paper's source for eq. 4,
    with rate constants beta1, beta2 and threshold V_th); only the offsets are dropped, so gamma(V_th) = 0.

The same expression serves NumPy arrays and UFL expressions: the elementary operations are passed in (``ops``), so
the formula is written once.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Mapping

import numpy as np

NUMPY_OPS = SimpleNamespace(exp=np.exp, pos=lambda x: np.maximum(x, 0.0), heaviside=lambda x: np.where(x >= 0, 1.0, 0.0))


def ufl_ops():
    """The UFL counterparts of :data:`NUMPY_OPS` (exact switches as UFL conditionals)."""
    import ufl

    return SimpleNamespace(exp=ufl.exp, pos=lambda x: ufl.max_value(x, 0.0),
                           heaviside=lambda x: ufl.conditional(ufl.ge(x, 0.0), 1.0, 0.0))


def gamma(V, beta1: float, beta2: float, V_th: float, kind: str = "smooth", ops=NUMPY_OPS):
    """gamma(V) (dimensionless) for potential ``V`` (dimensionless, array or UFL expression); see the module doc."""
    x = V - V_th
    if kind == "smooth":
        xp = ops.pos(x)
        return (1.0 - ops.exp(-beta1 * xp)) * (1.0 - ops.exp(-beta2 * xp))
    if kind == "literal":
        return (1.0 - ops.exp(1.0 - beta1 * x)) * (1.0 - ops.exp(1.0 - beta2 * x)) * ops.heaviside(x)
    raise ValueError(f"activation must be 'smooth' or 'literal', got {kind!r}")


def gamma_max(beta1: float, beta2: float, V_th: float, kind: str = "smooth", V_max: float = 1.0) -> float:
    """Supremum of gamma over V (dimensionless): 1 for 'smooth' (bound, not attained), and for 'literal' the
    largest of the jump (1 - e)^2 at V_th+ and the values on (V_th, V_max] (it is below 1 there once x > 1/beta).
    Used to check alpha * gamma < 1 (F_a invertible) before any solve."""
    if kind == "smooth":
        return 1.0
    if kind != "literal":
        raise ValueError(f"activation must be 'smooth' or 'literal', got {kind!r}")
    x = np.linspace(0.0, max(V_max - V_th, 0.0), 2001)
    vals = (1.0 - np.exp(1.0 - beta1 * x)) * (1.0 - np.exp(1.0 - beta2 * x))
    return float(max(vals.max(), (1.0 - math.e) ** 2))


#: the parameters of gamma(V) (the mechanics group)
ACTIVATION_KEYS = ("beta1", "beta2", "V_th", "activation")


def gamma_inverse(g, beta1: float, beta2: float, V_th: float, kind: str = "smooth") -> np.ndarray:
    """The potential V >= V_th (dimensionless) with gamma(V) = ``g`` for 0 <= g < 1 (V_th where g = 0): 'smooth'
    only, strictly increasing above V_th (bisection in V - V_th, 64 halvings: to round-off). ValueError for
    'literal' (not monotone: eq. 4 as printed has no inverse) or g outside [0, 1)."""
    if kind != "smooth":
        raise ValueError(f"gamma_inverse needs the monotone activation 'smooth', got {kind!r}")
    g = np.asarray(g, dtype=float)
    if g.size and (g.min() < 0.0 or g.max() >= 1.0):
        raise ValueError(f"gamma_inverse: g must lie in [0, 1), got [{g.min()}, {g.max()}]")
    lo = np.zeros_like(g)
    hi = -np.log1p(-np.sqrt(g)) / min(beta1, beta2)  # gamma(V_th + hi) >= (1 - e^{-min(beta) hi})^2 = g
    for _ in range(64):
        mid = 0.5 * (lo + hi)
        below = gamma(V_th + mid, beta1, beta2, V_th) < g
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return V_th + 0.5 * (lo + hi)


class ActivationMean:
    """What an axisymmetric section reads of a u_s that varies around the tube: the potential whose gamma is the
    weighted mean of gamma over ``samples`` (n, k) around each ring (``weights`` (k,), summing to 1), i.e. the
    ring mean of the active strain amplitude, not gamma of the ring mean of u_s. Where u_s does not vary around
    the ring the two agree; where it does, gamma's threshold makes them differ at leading order (a ring half at
    rest and half active has a mean u_s at V_th: no activation at all). To first order in the strain the section
    carries the active strain's n = 0 Fourier mode exactly (docs/model/coupling.md, 'What the section reads').
    With the 'literal' activation (no inverse) it is the plain mean of u_s. ``params``: the mechanics parameters
    (:data:`ACTIVATION_KEYS` read; :meth:`update` on a parameter change)."""

    def __init__(self, params: Mapping):
        self.update(params)

    def update(self, params: Mapping) -> None:
        for k in ACTIVATION_KEYS:
            if k in params:
                setattr(self, k, float(params[k]) if k != "activation" else str(params[k]))

    def __call__(self, samples: np.ndarray, weights: np.ndarray) -> np.ndarray:
        samples, weights = np.asarray(samples, dtype=float), np.asarray(weights, dtype=float)
        mean_u = samples @ weights
        if self.activation != "smooth":
            return mean_u
        g = gamma(samples, self.beta1, self.beta2, self.V_th) @ weights
        on = g > 0.0  # else every sample is at or below V_th: gamma is 0 either way
        mean_u[on] = gamma_inverse(np.minimum(g[on], np.nextafter(1.0, 0.0)), self.beta1, self.beta2, self.V_th)
        return mean_u
