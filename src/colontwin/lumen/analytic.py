"""Reference solutions of the lubrication equations (independent of the finite-volume solver's discretisation).

* ``quadrature_pressure``: for given r(z) and dA/dt(z) at one instant, continuity integrates exactly to
  Q(z) = Q(0) - int_0^z dA/dt dz', and p(z) = p(0) - int_0^z R(r) sign(Q) |Q|^n dz'; Q(0) follows from the two
  reservoir pressures (open ends). The integrals are evaluated by composite Simpson on a fine grid.
* ``shapiro_pressure_rise`` / ``shapiro_free_flow``: Shapiro, Jaffrin & Weinberg (1969, J. Fluid Mech. 37) for an
  infinite axisymmetric tube with the wall h = a + b sin(2 pi (z - c t) / lambda), Newtonian, long wavelength,
  zero Reynolds number. In the wave frame the flow is steady with a uniform flux q; the lab-frame time-mean flow
  is Qbar = q + c pi a^2 (1 + phi^2 / 2) (phi = b / a), and the pressure rise per wavelength is

      dp_lambda = -(8 eta lambda / pi) [q I4 / a^4 + c pi I2 / a^2],
      I2 = (1 - phi^2)^(-3/2),  I4 = (1 + 3 phi^2 / 2) (1 - phi^2)^(-7/2)

  (the wavelength means of (1 + phi sin)^-2 and ^-4). Units: cm, s, kPa, viscosity in Pa s.
* ``two_way_gain``: the amplification of plain Gauss-Seidel (wall, then lumen) on the slowest pressure mode of a
  tube with open ends, g = 16 eta L^2 / (pi^2 r^3 H k), with the thick-wall stiffness ``thick_wall_stiffness``
  (docs/model/coupling.md, 'Two-way coupling'); ``tube_two_way_gain`` for the twin's tube, its wall as soft as
  ``softest_wall_modulus`` says (what the two-way coupling policy, ``colontwin.lumen.two_way``, reads).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from scipy.integrate import cumulative_simpson
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from colontwin.lumen.conductance import PA_S_TO_KPA_S, Rheology


def quadrature_pressure(z_eval, r: Callable, dAdt: Callable, length: float, rheology: Rheology, *,
                        p_proximal: float = 0.0, p_distal: float = 0.0, n_fine: int = 20001) -> dict:
    """Semi-analytic p (kPa) and Q (cm^3/s) at ``z_eval`` (cm) in [0, length] with open ends.

    r(z) (cm) and dAdt(z) (cm^2/s) are vectorised callables of the instant considered. Returns a dict with
    ``p``, ``q`` at z_eval and ``q0`` (cm^3/s, the flux entering at z = 0)."""
    zf = np.linspace(0.0, float(length), int(n_fine) | 1)
    S = cumulative_simpson(np.asarray(dAdt(zf), float), x=zf, initial=0.0)
    R = rheology.resistance(np.asarray(r(zf), float))
    n = rheology.flow_index
    dp_total = p_proximal - p_distal

    def integral(q0):  # p(0) - p(L) for the entry flux q0
        q = q0 - S
        return float(cumulative_simpson(np.sign(q) * R * np.abs(q) ** n, x=zf, initial=0.0)[-1])

    if n == 1.0:
        i1 = float(cumulative_simpson(R, x=zf, initial=0.0)[-1])
        q0 = (dp_total + float(cumulative_simpson(R * S, x=zf, initial=0.0)[-1])) / i1
    else:
        scale = max(np.abs(S).max(), 1e-300) + (abs(dp_total) / np.trapezoid(R, zf)) ** (1 / n)
        lo, hi = S.min() - scale, S.max() + scale
        q0 = brentq(lambda q: integral(q) - dp_total, lo, hi, xtol=1e-15 * scale, rtol=1e-15)
    q = q0 - S
    p = p_proximal - cumulative_simpson(np.sign(q) * R * np.abs(q) ** n, x=zf, initial=0.0)
    z_eval = np.asarray(z_eval, float)
    return {"p": CubicSpline(zf, p)(z_eval), "q": np.interp(z_eval, zf, q), "q0": q0}


def _means(phi: float) -> tuple[float, float]:
    if not 0 <= phi < 1:
        raise ValueError(f"parameter 'b' must satisfy 0 <= b < a (phi = b / a = {phi})")
    return (1 - phi**2) ** -1.5, (1 + 1.5 * phi**2) * (1 - phi**2) ** -3.5


def shapiro_pressure_rise(mean_flow: float, a: float, b: float, wavelength: float, speed: float,
                          viscosity: float) -> float:
    """Pressure rise per wavelength (kPa) against the time-mean flow ``mean_flow`` (cm^3/s) for the wall
    a + b sin(2 pi (z - speed t) / wavelength) (a, b, wavelength in cm, speed in cm/s, viscosity in Pa s)."""
    i2, i4 = _means(b / a)
    eta = viscosity * PA_S_TO_KPA_S
    q = mean_flow - speed * math.pi * a**2 * (1 + 0.5 * (b / a) ** 2)
    return -(8 * eta * wavelength / math.pi) * (q * i4 / a**4 + speed * math.pi * i2 / a**2)


def shapiro_free_flow(a: float, b: float, speed: float) -> float:
    """Time-mean flow (cm^3/s) pumped against no pressure rise (independent of viscosity and wavelength)."""
    phi = b / a
    i2, i4 = _means(phi)
    return speed * math.pi * a**2 * ((1 + 0.5 * phi**2) - i2 / i4)


def thick_wall_stiffness(mu: float, r_inner: float, r_outer: float) -> float:
    """Tube-law stiffness k = dp/dr_i (kPa/cm) of a thick incompressible neo-Hookean tube, Psi = mu (I1 - 3) (shear
    modulus 2 mu), in plane strain, linearised at rest: k = 4 mu (1 - r_i^2 / r_o^2) / r_i. Fibres and activation
    stiffen the colon's wall (on the structured test tube dp/dr_i is about 1.4x this), so k is a lower bound and
    the gain below an upper one."""
    return 4.0 * float(mu) * (1.0 - (r_inner / r_outer) ** 2) / float(r_inner)


def two_way_gain(viscosity: float, H: float, length: float, radius: float, stiffness: float) -> float:
    """Gauss-Seidel amplification g = 16 eta L^2 / (pi^2 r^3 H k) of the slowest mode sin(pi z / L) of the lumen
    pressure (open ends) for a tube law r = r_0 + p / k: viscosity in Pa s, H in s, length and radius in cm,
    stiffness k in kPa/cm. Plain iteration converges only for g < 1."""
    eta = float(viscosity) * PA_S_TO_KPA_S
    return 16.0 * eta * length**2 / (math.pi**2 * radius**3 * H * stiffness)


def softest_wall_modulus(mechanics: Mapping[str, Any]) -> float:
    """The matrix stiffness mu (kPa) of the wall's softest material, from the merged mechanics and patch parameters
    (``mu``, ``mu_patch``, ``patch_enabled``): the patch's ``mu_patch`` where the patch has its own properties and
    is softer, else the host's ``mu``. The softest wall gives the largest two-way gain (an upper bound)."""
    return min(mechanics["mu"], mechanics["mu_patch"]) if mechanics["patch_enabled"] else mechanics["mu"]


def tube_two_way_gain(viscosity: float, H: float, length: float, inner_radius: float, wall_thickness: float,
                      mu: float) -> float:
    """:func:`two_way_gain` of a thick tube of ``length``, ``inner_radius`` and ``wall_thickness`` (cm) with matrix
    stiffness ``mu`` (kPa): the stiffness k = :func:`thick_wall_stiffness` (mu, r_i, r_i + wall); viscosity in
    Pa s, H in s."""
    k = thick_wall_stiffness(mu, inner_radius, inner_radius + wall_thickness)
    return two_way_gain(viscosity, H, length, inner_radius, k)
