"""Active-strain kinematics, eqs. (1)-(3): F = F_e F_a with

    F_a = I - gamma (alpha_c n_c (x) n_c + alpha_l n_l (x) n_l) + gamma_n n_n (x) n_n,   det F_a = 1,

n_n = n_c x n_l. The fibre fields may be interpolated (P1) vectors that are unit and orthogonal only at the nodes,
so the forms use the Gram-Schmidt frame (n_c, n_l' = normalised n_l - (n_l . n_c) n_c, n_n = n_c x n_l'); then
det F_a = 1 holds exactly at every quadrature point and F_a has the closed-form inverse used here.
"""

from __future__ import annotations

import ufl


def unit(v):
    """v / |v| (UFL)."""
    return v / ufl.sqrt(ufl.dot(v, v))


def orthonormal_frame(n_c, n_l):
    """(n_c, n_l, n_n): circumferential, longitudinal, normal unit vectors, orthonormal (Gram-Schmidt from n_c)."""
    c = unit(n_c)
    lv = n_l - ufl.dot(n_l, c) * c
    ll = unit(lv)
    return c, ll, ufl.cross(c, ll)


def gamma_n(g, alpha_c, alpha_l):
    """eq. (3): gamma_n such that det F_a = 1 (dimensionless)."""
    a = (1.0 - g * alpha_c) * (1.0 - g * alpha_l)
    return (1.0 - a) / a


def active_deformation_gradient(g, alpha_c, alpha_l, n_c, n_l):
    """(F_a, F_a^{-1}) of eq. (2) for activation ``g`` = gamma(V) and amplitudes ``alpha_c``, ``alpha_l`` (UFL).

    In the orthonormal frame F_a = (1 - g a_c) c(x)c + (1 - g a_l) l(x)l + (1 + gamma_n) n(x)n, so its inverse is the
    reciprocal of each eigenvalue; 1 + gamma_n = 1 / ((1 - g a_c)(1 - g a_l)).
    """
    c, ll, n = orthonormal_frame(n_c, n_l)
    lam_c = 1.0 - g * alpha_c
    lam_l = 1.0 - g * alpha_l
    lam_n = 1.0 + gamma_n(g, alpha_c, alpha_l)
    I = ufl.Identity(3)
    cc, lll, nn = ufl.outer(c, c), ufl.outer(ll, ll), ufl.outer(n, n)
    F_a = I - g * (alpha_c * cc + alpha_l * lll) + gamma_n(g, alpha_c, alpha_l) * nn
    F_a_inv = cc / lam_c + lll / lam_l + nn / lam_n
    return F_a, F_a_inv
