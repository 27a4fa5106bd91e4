"""Strain energy (eqs. 7-9) on the elastic part F_e of F = F_e F_a, and the stresses (eq. 10).

    Psi(F_e) = mu (I1 - 3) + sum_{j in d1, d2, l, c} k1_j / (4 k2_j) [exp(k2_j (I4_j - 1)_+^2) - 1]
               - 2 mu ln J_e,

I1 = tr C_e, I4_j = n_j . C_e n_j, C_e = F_e^T F_e. Psi_iso is kept as printed, without the usual 1/2, so the
small-strain shear modulus of the matrix is 2 mu. The term -2 mu ln J_e vanishes on the
incompressibility constraint J = J_e = 1 (eq. 11b), so the model is the paper's; it shifts the Lagrange multiplier
p so that the stress-free reference state has p = 0 (without it, p = 2 mu at rest, and a continuous P1 pressure
could not represent the jump 2 mu -> 2 mu_p at the patch boundary: the discrete reference state would not be stress
free). (y)_+ = max(y, 0) exactly (fibres carry no load in compression):
the energy is C^1 with a Lipschitz derivative, the stress is continuous, and the tangent jumps by k1/2 (dI4)^2 across
I4 = 1 (UFL takes the compression branch at I4 = 1 exactly). Newton is then a semismooth Newton method and keeps
its fast local convergence (tested). ``Material.switch_width`` > 0 selects a smoothing that keeps the reference
state stress free (:func:`fibre_strain`; a model change, measured and not used by default: docs/model/mechanics.md).

In the patch the material is Neo-Hookean with mu_p and no fibres: ``chi_fib`` = 1 - chi_patch multiplies the
fibre terms and ``mu`` is the cell-wise stiffness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import ufl

from colontwin.mechanics.active_strain import unit


@dataclass
class Material:
    """UFL scalars (Constants or DG0 Functions) of the energy, kPa and dimensionless."""

    mu: object
    k1: dict  # family -> k1 (kPa), families "d1", "d2", "l", "c"
    k2: dict  # family -> k2 (-)
    chi_fib: object = 1.0  # 1 where fibres exist (host), 0 in the patch
    switch_width: float = 0.0  # eps of the smoothed tension-only switch (-, 0: exact (.)_+; :func:`fibre_strain`)


FAMILIES = ("d1", "d2", "l", "c")


def fibre_directions(fibres) -> dict:
    """Family -> unit reference direction (UFL) from an object with n_d1, n_d2, n_l, n_c."""
    return {"d1": unit(fibres.n_d1), "d2": unit(fibres.n_d2), "l": unit(fibres.n_l), "c": unit(fibres.n_c)}


def fibre_strain(y, eps: float = 0.0):
    """(s, ds/dy) of the tension-only switch s = (y)_+ of the fibre strain y = I4 - 1 (ds/dy None for the exact
    switch: its 0/1 is folded into s): exact for ``eps`` = 0, else
    the smoothed switch s = eps [ln(1 + exp(y / eps)) - ln 2] (a model change, docs/model/mechanics.md): C^inf,
    s(0) = 0 so the reference state stays stress free, s -> y - eps ln 2 in tension, a compressive fibre stress of at
    most ~0.17 k1 eps. ``eps`` is a Python float (it selects the form)."""
    if not eps:
        return ufl.max_value(y, 0.0), None
    x = y / eps
    # ln(1 + e^x) = max(x, 0) + ln(1 + e^-|x|): no overflow at large |x|
    s = eps * (ufl.max_value(x, 0.0) + ufl.ln(1.0 + ufl.exp(-abs(x))) - math.log(2.0))
    return s, 1.0 / (1.0 + ufl.exp(-x))


def fibre_energy(I4, k1, k2, eps: float = 0.0):
    """k1 / (4 k2) [exp(k2 s^2) - 1] (kPa), s = (I4 - 1)_+ (exact switch) or its smoothing (:func:`fibre_strain`)."""
    y = fibre_strain(I4 - 1.0, eps)[0]
    return k1 / (4.0 * k2) * (ufl.exp(k2 * y**2) - 1.0)


def strain_energy(F_e, directions: dict, mat: Material):
    """Psi(F_e) of eqs. (7)-(9) (kPa)."""
    C_e = F_e.T * F_e
    psi = mat.mu * (ufl.tr(C_e) - 3.0 - 2.0 * ufl.ln(ufl.det(F_e)))
    psi_fib = 0
    for j in FAMILIES:
        n = directions[j]
        psi_fib = psi_fib + fibre_energy(ufl.dot(n, C_e * n), mat.k1[j], mat.k2[j], mat.switch_width)
    return psi + mat.chi_fib * psi_fib


def first_piola_ad(F, F_a_inv, p, directions: dict, mat: Material):
    """P = dPsi(F F_a^{-1})/dF - p J F^{-T} (kPa) by UFL differentiation of :func:`strain_energy` (reference for
    :func:`first_piola`; its Jacobian kernel is several times slower to assemble)."""
    Fv = ufl.variable(F)
    psi = strain_energy(Fv * F_a_inv, directions, mat)
    return ufl.diff(psi, Fv) - p * ufl.det(F) * ufl.inv(F).T


def first_piola(F, F_a_inv, p, directions: dict, mat: Material):
    """P = dPsi(F F_a^{-1})/dF - p J F^{-T} (kPa), eq. (10) with det F_a = 1, in closed form:

        P = 2 mu F G - 2 mu F^{-T} + sum_j 2 psi_j'(I4_j) (F m_j) (x) m_j - p J F^{-T},

    G = F_a^{-1} F_a^{-T}, m_j = F_a^{-1} n_j, I4_j = |F m_j|^2 = n_j . C_e n_j, psi_j' = dpsi_j/dI4 =
    k1/2 s s' exp(k2 s^2), s = (I4 - 1)_+ (:func:`fibre_strain`). G and m_j do not depend on u, so the Jacobian stays small.
    """
    Finv_T = ufl.inv(F).T
    G = F_a_inv * F_a_inv.T
    P = 2.0 * mat.mu * (F * G - Finv_T)
    P_fib = 0
    for j in FAMILIES:
        m = F_a_inv * directions[j]
        Fm = F * m
        y, dy = fibre_strain(ufl.dot(Fm, Fm) - 1.0, mat.switch_width)
        dpsi = 0.5 * mat.k1[j] * y * ufl.exp(mat.k2[j] * y**2)
        if dy is not None:
            dpsi = dpsi * dy
        P_fib = P_fib + 2.0 * dpsi * ufl.outer(Fm, m)
    return P + mat.chi_fib * P_fib - p * ufl.det(F) * Finv_T


def cauchy(F, P):
    """sigma = P F^T / J (kPa)."""
    return P * F.T / ufl.det(F)
