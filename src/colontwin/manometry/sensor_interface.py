"""One sensor interface for the twin's readings: the wall's (both mechanics models) and the lumen's catheter.

* :class:`Sensors` (protocol): sensors at axial positions ``z`` (cm) whose ``measure()`` gives a dict of arrays,
  each (len(z),), with at least ``p_sensor`` (kPa).
* :class:`WallSensors` (base): sensors on the wall's material points at the reference inner and outer radius
  ``r_ref`` (cm). A model implements ``radii()`` (deformed r_inner, r_outer, cm) and ``sigma_c()`` (the
  circumferential Cauchy stress at the inner wall, kPa); the base gives ``measure()`` (``p_sensor`` by Lame's p_i,
  eq. 26, ``r_inner``, ``r_outer``, ``sigma_c``) and ``r_profile()``, the inner radius zeroed like a catheter at the
  rest state (below). Implemented by :class:`colontwin.manometry.sensors.RingSensors` (3-D rings) and
  :class:`colontwin.manometry.sensors.AxisymmetricSensors` (the (r, z) section).
* :class:`Catheter`: the lumen's reading at the sensors, ``measure() -> {"p_sensor"}`` (kPa), the luminal pressure
  of the current lumen state (:meth:`colontwin.lumen.LubricationLumen.pressure_at`).

The rest-state zeroing (:meth:`WallSensors.r_profile`): the reading of the inner radius when the sensors are built
(the solver at rest: the twin's components build them before the first solve) is taken as the nominal inner radius
r_ref[0], so the 3-D curved cells' sampling offset (~1e-4 cm) does not enter the lumen's dA/dt as a spurious
first-step squeeze. On the section the rest reading is r_ref[0] exactly, and the zeroing returns the reading
itself bit for bit (r_i + ((r_i + u_r) - r_i) = r_i + u_r in floating point).
"""

from __future__ import annotations

from typing import Callable, Protocol, runtime_checkable

import numpy as np

from colontwin.manometry.lame import lame_pressure

#: the readings of the wall sensors that the mechanics component publishes at the HRM sensors
WALL_OUTPUTS = ("p_sensor", "r_inner", "r_outer")


@runtime_checkable
class Sensors(Protocol):
    """Sensors at axial positions ``z`` (cm): ``measure()`` -> {name: array (len(z),)}, with ``p_sensor`` (kPa)."""

    z: np.ndarray

    def measure(self) -> dict: ...


class WallSensors:
    """Base of the wall's sensors at ``z`` (cm) on the reference radii ``r_ref`` = (r_inner, r_outer) (cm).

    Subclasses set ``z`` and ``r_ref``, implement :meth:`radii` and :meth:`sigma_c`, and call :meth:`_zero` at the
    end of their constructor (the solver at rest)."""

    z: np.ndarray
    r_ref: tuple[float, float]
    _r_rest: np.ndarray

    def radii(self) -> tuple[np.ndarray, np.ndarray]:
        """(r_inner, r_outer) (cm), deformed, each (len(z),)."""
        raise NotImplementedError

    def sigma_c(self) -> np.ndarray:
        """Circumferential Cauchy stress at the inner wall (kPa), (len(z),)."""
        raise NotImplementedError

    def _zero(self) -> None:
        """Take the current inner-radius reading as the rest reading (:meth:`r_profile`)."""
        self._r_rest = self.radii()[0].copy()

    def measure(self) -> dict:
        """{"p_sensor" (kPa, Lame's p_i), "r_inner", "r_outer" (cm, deformed), "sigma_c" (kPa)}, each (len(z),)."""
        r_i, r_o = self.radii()
        s = self.sigma_c()
        return {"p_sensor": lame_pressure(s, r_i, r_o), "r_inner": r_i, "r_outer": r_o, "sigma_c": s}

    def r_profile(self) -> np.ndarray:
        """Deformed inner radius (cm) at ``z``, zeroed at the rest state: r_ref[0] + (r_inner - r_inner at rest)."""
        return self.r_ref[0] + (self.radii()[0] - self._r_rest)


class Catheter:
    """The catheter's reading at the sensors ``z`` (cm): ``pressure_at(z)`` (kPa) of the current lumen state (a
    callable, so that the reading follows a lumen the owner replaces, e.g. at the start)."""

    def __init__(self, z: np.ndarray, pressure_at: Callable[[np.ndarray], np.ndarray]):
        self.z = np.asarray(z, dtype=float)
        self._pressure_at = pressure_at

    def measure(self) -> dict:
        """{"p_sensor": the luminal pressure (kPa) at z}, (len(z),)."""
        return {"p_sensor": self._pressure_at(self.z)}
