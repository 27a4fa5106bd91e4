"""High-resolution manometry from the mechanics state: 36 ring sensors, Lame's p_i, HRM maps and traces.

``Manometry(mechanics, z, inner_radius, outer_radius).measure()`` gives per sensor the intraluminal pressure
p_sensor = sigma_c (r_o^2 - r_i^2)/(r_o^2 + r_i^2) (kPa) from the ring-averaged circumferential Cauchy stress at the
inner wall and the deformed ring-averaged radii (cm). Sensor positions: :func:`sensor_z` (``N_SENSORS`` = 36 rings).
The one sensor interface of the wall (3-D rings, the section) and the catheter: :mod:`.sensor_interface`.
"""

from __future__ import annotations

import numpy as np

from colontwin.manometry.lame import lame_pressure, lame_sigma_c
from colontwin.manometry.sensor_interface import WALL_OUTPUTS, Catheter, Sensors, WallSensors
from colontwin.manometry.sensors import N_SENSORS, AxisymmetricSensors, RingSensors, ring_radius, sensor_z


class Manometry:
    """The HRM catheter: ring sensors at ``z`` (cm) on a :class:`colontwin.mechanics.MechanicsSolver`."""

    def __init__(self, mechanics, z: np.ndarray, inner_radius: float, outer_radius: float, n_theta: int = 32):
        self.z = np.asarray(z, dtype=float)
        self.sensors = RingSensors(mechanics, self.z, inner_radius, outer_radius, n_theta)

    def measure(self) -> dict:
        """{"p_sensor" (kPa), "r_inner", "r_outer" (cm, deformed, ring-averaged), "sigma_c" (kPa)}, each (len(z),)."""
        return self.sensors.measure()


__all__ = ["WALL_OUTPUTS", "AxisymmetricSensors", "Catheter", "Manometry", "N_SENSORS", "RingSensors", "Sensors",
           "WallSensors", "lame_pressure", "lame_sigma_c", "ring_radius", "sensor_z"]
