"""The axisymmetric (r, z) mechanics as the twin's mechanics block component (``[mechanics] model =
"axisymmetric"``; in process and in ColonMechanics, one rank): the interface of :class:`colontwin.twin.components.MechanicsComponent`
(:func:`colontwin.twin.components.mechanics_interface`), the solver :class:`colontwin.mechanics.axisymmetric.
AxisymmetricSolver` on the section of the twin's tube.

* ``u_s`` (the 3-D mesh's nodes, input order) -> the ring mean over 32 angles at each section node
  (:class:`~colontwin.mechanics.axisymmetric.SectionSampler`): the axisymmetric part of the EP field. With
  ``u_s_z`` (the axial EP, :mod:`colontwin.twin.axial`) u_s is given at those axial stations instead and read at
  each section node's Z by its P1 interpolant (exact for the axial EP's field).
* ``displacement`` (3 per 3-D node) <- (u_r, u_z) of the section at the node's (R, Z), revolved to its angle:
  (u_r cos(theta), u_r sin(theta), u_z).
* ``p_sensor``, ``r_inner``, ``r_outer`` at the HRM sensors, ``r_profile`` at the lumen stations: the section's
  material points on the reference inner/outer radius (:class:`~colontwin.mechanics.axisymmetric.
  AxisymmetricSensors`).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from colontwin.fmi.component import BlockComponent
from colontwin.twin.components import MechanicsDelegate, mechanics_interface, node_permutation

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

        from colontwin.mechanics.axisymmetric import AxisymmetricSensors, AxisymmetricSolver, SectionSampler
        from colontwin.sampling import PointSampler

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
        if u_s_z is None:
            self._u_s = SectionSampler(V3, self.mech.nodes(), "ring")
            self._us3 = np.zeros(V3.dofmap.index_map.size_local + V3.dofmap.index_map.num_ghosts)
        else:
            from colontwin.twin.axial import interpolation

            self._u_s, self._us3 = interpolation(u_s_z, self.mech.nodes()[:, 1]), None
        X = V3.tabulate_dof_coordinates()[:n]
        R = np.hypot(X[:, 0], X[:, 1])
        self._cos, self._sin = X[:, 0] / R, X[:, 1] / R
        self._revolve = PointSampler(self.mech.V_u, np.stack([R, X[:, 2], np.zeros(n)], axis=-1))
        self.sensors = AxisymmetricSensors(self.mech, np.asarray(sensor_z, dtype=float))
        self.profile = AxisymmetricSensors(self.mech, z_profile) if z_profile.size else None
        self._publish()

    def equilibrium(self) -> None:
        """The section for the current inputs (u_s: its ring means; p_lumen_profile), published."""
        if self.lumen_load:
            self.mech.model.set_lumen_pressure(self.z_profile, self.blocks["p_lumen_profile"])
        if self._us3 is None:  # u_s at the axial stations
            u_s = self._u_s @ self.blocks["u_s"]
        else:
            self._us3[: self.perm.size] = self.blocks["u_s"][self.perm]
            u_s = self._u_s(self._us3)
        report = self.mech.solve(u_s)
        self.scalars["newton_iterations"] = int(report.iterations)
        self.scalars["skipped"] = bool(report.skipped)
        self._publish()

    def _publish(self) -> None:
        u = self._revolve(self.mech.u)  # (n, 2): u_r, u_z at the 3-D nodes' (R, Z)
        d = self.blocks["displacement"].reshape(-1, 3)
        d[self.perm, 0], d[self.perm, 1], d[self.perm, 2] = u[:, 0] * self._cos, u[:, 0] * self._sin, u[:, 1]
        m = self.sensors.measure()
        for name in ("p_sensor", "r_inner", "r_outer"):
            self.blocks[name][:] = m[name]
        if self.profile is not None:
            self.blocks["r_profile"][:] = self.profile.r_profile()

