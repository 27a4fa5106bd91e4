"""The two-way coupling policy of the lumen (docs/model/coupling.md, 'Two-way coupling'): how the strongly coupled
(wall, lumen) pair is iterated, from the lumen parameters and the tube.

:func:`two_way_settings` estimates the Gauss-Seidel gain g of the tube (:func:`colontwin.lumen.analytic.tube_two_way_gain`,
the wall as soft as :func:`colontwin.lumen.analytic.softest_wall_modulus` says when the mechanics parameters are given),
and from it the first relaxation factor omega0 = 1 / (1 + g) of every step (at most the accelerator's default); the
tolerances come from the ``lumen`` parameter group. The coupling turns these settings into its strongly coupled group
(``colontwin.coupling.scene.two_way_group``); nothing here knows of the loop. Units: cm, s, kPa, viscosity in Pa s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from colontwin.lumen.analytic import softest_wall_modulus, tube_two_way_gain

#: The documented convergence limit of the two-way iteration (docs/model/coupling.md, 'Two-way coupling'),
#: quoted by the error of a step that does not converge.
TWO_WAY_LIMIT = ("Documented limit (docs/model.md, Coupling, 'Two-way coupling'): with the estimated Gauss-Seidel "
                 "gain g = 16 eta L^2 / (pi^2 r_i^3 H k), IQN-ILS and Aitken converge up to g ~ 50 and fail from "
                 "g ~ 100 (50 cm colon: eta / H up to ~250 Pa, e.g. 100 Pa s at H = 0.4 s), plain Gauss-Seidel "
                 "('none') only for g < 1 (eta / H < 4.7 Pa). Halving H raises g: lower the viscosity, or raise H.")

#: The first relaxation factor of each accelerator (``[lumen] acceleration``) without the gain's bound.
OMEGA_DEFAULT = {"iqn-ils": 0.1, "aitken": 0.5, "none": 1.0}


@dataclass(frozen=True)
class TwoWaySettings:
    """How the (wall, lumen) pair is iterated: ``acceleration`` ('iqn-ils', 'aitken', 'none'), the first relaxation
    factor ``omega0`` of a step, ``tol`` (relative), ``atol`` (kPa, the Euclidean norm over the stations, i.e.
    ``coupling_atol`` RMS times sqrt(n_profile)), ``max_iter`` evaluations, the estimated gain ``gain`` at the step
    ``H`` (s); the tube (cm) and wall stiffness ``mu`` (kPa) for :meth:`gain_at`."""

    acceleration: str
    omega0: float
    tol: float
    atol: float
    max_iter: int
    H: float
    gain: float
    viscosity: float
    length: float
    inner_radius: float
    wall_thickness: float
    mu: float

    def gain_at(self, H: float) -> float:
        """The estimated Gauss-Seidel gain at the communication step ``H`` (s)."""
        return tube_two_way_gain(self.viscosity, H, self.length, self.inner_radius, self.wall_thickness, self.mu)

    def describe(self, H: float, reason: str) -> str:
        """The error text of a step of ``H`` (s) whose iteration did not converge for ``reason``."""
        return (f"two-way lumen coupling ({self.acceleration}) did not converge at viscosity = {self.viscosity:g} "
                f"Pa s, H = {H:g} s (estimated gain g = {self.gain_at(H):.3g}) within coupling_max_iter = "
                f"{self.max_iter} ({reason}). {TWO_WAY_LIMIT}")


def two_way_settings(lumen: Mapping[str, Any] | None, *, H: float, length: float, inner_radius: float,
                     wall_thickness: float, mu: float | None = None,
                     mechanics: Mapping[str, Any] | None = None) -> TwoWaySettings:
    """The settings of the two-way iteration: ``lumen`` the lumen parameters (mapping, defaults for the missing
    ones), ``H`` the communication step (s), a tube of ``length``, ``inner_radius`` and ``wall_thickness`` (cm); the
    wall's matrix stiffness ``mu`` (kPa), or from the merged ``mechanics`` and patch parameters the softest wall
    (:func:`~colontwin.lumen.analytic.softest_wall_modulus`: the largest gain, an upper bound). omega0 = 1 / (1 + g),
    at most the accelerator's default (IQN-ILS 0.1, Aitken 0.5; 'none' is plain Gauss-Seidel, omega = 1): a first
    IQN-ILS update of 0.1 overshoots into an inadmissible wall when g is large (eta = 100 Pa s, H = 0.4 s)."""
    from colontwin.parameters import resolve

    if (mu is None) == (mechanics is None):
        raise ValueError("give the wall's stiffness as exactly one of 'mu' (kPa) and 'mechanics' (parameters)")
    lum = resolve("lumen", lumen)
    mu = softest_wall_modulus(mechanics) if mu is None else float(mu)
    gain = tube_two_way_gain(lum.viscosity, H, length, inner_radius, wall_thickness, mu)
    omega_default = OMEGA_DEFAULT[lum.acceleration]
    omega0 = omega_default if lum.acceleration == "none" else min(omega_default, 1.0 / (1.0 + gain))
    return TwoWaySettings(acceleration=lum.acceleration, omega0=omega0, tol=float(lum.coupling_tol),
                          atol=float(lum.coupling_atol) * math.sqrt(int(lum.n_profile)),
                          max_iter=int(lum.coupling_max_iter), H=float(H), gain=gain, viscosity=lum.viscosity,
                          length=float(length), inner_radius=float(inner_radius),
                          wall_thickness=float(wall_thickness), mu=mu)
