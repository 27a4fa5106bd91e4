"""The axisymmetric (r, z) mechanics as the twin's mechanics block component (``[mechanics] model =
"axisymmetric"``; in process and in ColonMechanics, one rank): the interface of :class:`colontwin.twin.components.MechanicsComponent`
(:func:`colontwin.twin.components.mechanics_interface`), the solver :class:`colontwin.mechanics.axisymmetric.
AxisymmetricSolver` on the section of the twin's tube.

* ``u_s`` (the 3-D mesh's nodes, input order) -> the ring mean over 32 angles at each section node
  (:class:`colontwin.transfer.SectionInput`, :class:`~colontwin.transfer.SectionSampler`): the axisymmetric part of
  the EP field. With ``u_s_z`` (the axial EP, :mod:`colontwin.twin.axial`) u_s is given at those axial stations
  instead and read at each section node's Z by its P1 interpolant (exact for the axial EP's field).
* ``displacement`` (3 per 3-D node) <- (u_r, u_z) of the section at the node's (R, Z), revolved to its angle:
  (u_r cos(theta), u_r sin(theta), u_z) (:class:`colontwin.transfer.SectionRevolve`).
* ``p_sensor``, ``r_inner``, ``r_outer`` at the HRM sensors, ``r_profile`` at the lumen stations: the section's
  material points on the reference inner/outer radius (:class:`colontwin.manometry.sensors.AxisymmetricSensors`, the
  sensor interface of the 3-D rings: :mod:`colontwin.manometry.sensor_interface`).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from colontwin.fmi.component import BlockComponent
from colontwin.twin.components import MechanicsDelegate, mechanics_interface

#: cells through the wall of the section (square cells, n_z = L n_r / wall): docs/benchmarks/mechanics_axisymmetric.md
N_R = 4


class AxisymmetricMechanicsComponent(MechanicsDelegate, BlockComponent):
    """The mechanics block component on the (r, z) section of ``geometry``'s tube; arguments as
    :class:`colontwin.twin.components.MechanicsComponent` (``params``: mechanics and patch groups merged, the patch
    disabled); ``n_r``: cells through the wall (default: ``params['section_cells']``); ``u_s_z`` (cm): the axial
    stations of the ``u_s`` input (default: the 3-D mesh's nodes)."""

    def __init__(self, geometry, params: Mapping[str, Any], *, sensor_z: np.ndarray,
                 z_profile: np.ndarray | None = None, lumen_load: bool = False, n_r: int | None = None,
                 u_s_z: np.ndarray | None = None, buffers: Mapping[str, np.ndarray] | None = None):
        import dolfinx_solver  # noqa: F401

        from dolfinx import fem

        from colontwin.manometry.sensors import AxisymmetricSensors
        from colontwin.mechanics.axisymmetric import AxisymmetricSolver
        from colontwin.transfer import SectionInput, SectionRevolve, node_permutation

        z_profile = np.zeros(0) if z_profile is None else np.asarray(z_profile, dtype=float)
        if lumen_load and not z_profile.size:
            raise ValueError("parameter 'lumen_load' needs the lumen stations 'z_profile'")
        if n_r is None:  # the scene's mechanics.section_cells (default N_R)
            n_r = int(dict(params).get("section_cells", N_R))
        self.mech = AxisymmetricSolver.from_geometry(geometry, dict(params), n_r=n_r, lumen_load=bool(lumen_load))
        V3 = fem.functionspace(geometry.mesh, ("Lagrange", 1))
        n = V3.dofmap.index_map.size_local
        self.z_profile, self.lumen_load = z_profile, bool(lumen_load)
        n_u_s = None if u_s_z is None else len(u_s_z)
        super().__init__(mechanics_interface(n, z_profile.size, self.lumen_load,
                                             (geometry.inner_radius, geometry.outer_radius), n_u_s), buffers)
        self.perm = node_permutation(V3, n)
        self._u_s = SectionInput(V3, self.perm, self.mech.nodes(), u_s_z)
        self._revolve = SectionRevolve(self.mech.V_u, V3.tabulate_dof_coordinates()[:n])
        self.sensors = AxisymmetricSensors(self.mech, np.asarray(sensor_z, dtype=float))
        self.profile = AxisymmetricSensors(self.mech, z_profile) if z_profile.size else None
        self._publish()

    def equilibrium(self) -> None:
        """The section for the current inputs (u_s: its ring means; p_lumen_profile), published."""
        if self.lumen_load:
            self.mech.model.set_lumen_pressure(self.z_profile, self.blocks["p_lumen_profile"])
        report = self.mech.solve(self._u_s(self.blocks["u_s"]))
        self.scalars["newton_iterations"] = int(report.iterations)
        self.scalars["skipped"] = bool(report.skipped)
        self._publish()

    def _publish(self) -> None:
        self.blocks["displacement"].reshape(-1, 3)[self.perm] = self._revolve(self.mech.u)  # at the 3-D nodes
        self._publish_sensors()
