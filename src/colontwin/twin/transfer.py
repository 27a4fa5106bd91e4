"""EP on its own mesh: the EP component that runs on a finer geometry preset than the mechanics (``[ep]
mesh_preset``, docs/model/coupling.md, 'EP on its own mesh'), and :func:`ep_component`, the twin's EP for a scene.

The nodal P1 fields move between the two meshes of the same tube by :class:`colontwin.transfer.NodeTransfer` (the
transfers' one home, with its accuracy; ``NodeTransfer``, ``node_coordinates`` and ``p1_nodes`` are importable from
here too). Both sides are blocks in the meshes' input node order (:func:`colontwin.transfer.node_permutation`).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from colontwin.fmi.component import BlockComponent
from colontwin.transfer import NodeTransfer, node_coordinates, p1_nodes


class TransferredEP(BlockComponent):
    """The EP component (:class:`colontwin.twin.components.EPComponent`) on ``ep_geometry``, exchanging at the
    nodes of ``mech_geometry`` (the same tube and patch on another mesh): ColonEP's interface for the mechanics
    mesh's node count. ``u_s`` is the EP field interpolated to the mechanics nodes after every step; with
    mechano-electric feedback the ``displacement`` input (mechanics nodes, cm) is interpolated to the EP nodes before
    the step. ``u_s_sensor``/``u_i_sensor`` are sampled on the EP mesh itself. Other arguments: as EPComponent."""

    def __init__(self, ep_geometry, mech_geometry, params: Mapping[str, Any], *, patch_enabled: bool,
                 warmup: float, sensor_z: np.ndarray, buffers: Mapping[str, np.ndarray] | None = None):
        from colontwin.twin.components import EPComponent, ep_interface

        self.inner = EPComponent(ep_geometry, params, patch_enabled=patch_enabled, warmup=warmup, sensor_z=sensor_z)
        try:
            V_mech, perm_mech = p1_nodes(mech_geometry)
            super().__init__(ep_interface(perm_mech.size), buffers)
            ep = self.inner.ep
            self.to_mech = NodeTransfer(ep.V, self.inner.perm, V_mech, perm_mech)
            self.to_ep = (NodeTransfer(V_mech, perm_mech, ep.V, self.inner.perm) if ep.mechano_electric_feedback
                          else None)
        except BaseException:
            self.inner.close()
            raise
        self._publish()

    @property
    def dt(self) -> float:
        """EP time step (s)."""
        return self.inner.dt

    @property
    def ep(self):
        """The EP solver (:class:`colontwin.ep.EPSolver`, on the EP mesh)."""
        return self.inner.ep

    def step(self, t: float, H: float) -> None:
        if self.to_ep is not None:
            self.inner.blocks["displacement"][:] = self.to_ep.vector(self.blocks["displacement"])
        self.inner.step(t, H)
        self._publish()

    def _publish(self) -> None:
        self.blocks["u_s"][:] = self.to_mech(self.inner.blocks["u_s"])
        for name in ("u_s_sensor", "u_i_sensor"):
            self.blocks[name][:] = self.inner.blocks[name]

    def get_state(self) -> dict:
        return self.inner.get_state()

    def set_state(self, state: dict) -> None:
        self.inner.set_state(state)
        self._publish()

    def close(self) -> None:
        self.inner.close()


def ep_component(plan, scene, geometry, **kw) -> BlockComponent:
    """The twin's EP component for the run ``plan`` (resolved from ``scene``, whose EP parameters and patch shape it
    reads) with the mechanics on ``geometry`` (the plan's ``preset``): EPComponent on ``geometry`` or, when the
    plan's ``ep_preset`` names another preset, :class:`TransferredEP` on that preset's mesh of the same tube and
    patch ('axial': :class:`colontwin.twin.axial.AxialEPComponent`). ``kw``: EPComponent's keywords
    (patch_enabled, warmup, sensor_z)."""
    from colontwin.geometry import build_preset
    from colontwin.twin.components import EPComponent
    from colontwin.twin.names import AXIAL, WINDOW

    name = plan.ep_preset
    if name == AXIAL:  # the EP on the tube's axis: colontwin.twin.axial
        from colontwin.twin.axial import AxialEPComponent, u_s_stations

        V, perm = p1_nodes(geometry)
        stations = u_s_stations(plan, geometry.length)
        exchange = stations if stations is not None else node_coordinates(V, perm)[:, 2]
        return AxialEPComponent(geometry.length, scene.ep.as_dict(), cells=plan.ep_axial_cells,
                                exchange_z=exchange, n_nodes=perm.size, warmup=kw["warmup"], sensor_z=kw["sensor_z"])
    if name == WINDOW:  # the axial EP and the window EP around the patch: colontwin.twin.ep_window
        from colontwin.twin.ep_window import WindowEPComponent, ep_window_bounds, ep_window_geometry

        g = ep_window_geometry(scene, geometry.length, geometry.inner_radius, geometry.wall_thickness)
        V, perm = p1_nodes(geometry)
        return WindowEPComponent(g, scene.ep.as_dict(), window=ep_window_bounds(scene, geometry.length),
                                 length=geometry.length, cells=plan.ep_axial_cells, n_nodes=perm.size,
                                 warmup=kw["warmup"], sensor_z=kw["sensor_z"], patch_enabled=kw["patch_enabled"])
    if name is None:
        return EPComponent(geometry, scene.ep.as_dict(), **kw)
    return TransferredEP(build_preset(name, patch=scene.patch_spec()), geometry, scene.ep.as_dict(), **kw)
