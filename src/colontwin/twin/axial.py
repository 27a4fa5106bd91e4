"""The EP on the tube's axis (``[ep] mesh_preset = "axial"``, ``axial_cells`` cells): exact where the EP does not
depend on the angle or the radius (docs/model/coupling.md, 'The axial EP').

On the healthy tube the two-layer model has no angular or radial source of variation: the diffusion is isotropic
(scalar D_s, D_i), eps_i depends on z only, the boundaries are no-flux and the start is the uniform rest state. So
the solution of the 3-D problem is a function of (z, t) alone, and it is the solution of the same equations on the
interval [0, L] (the no-flux ends are the tube's ends). :class:`AxialEPComponent` runs :class:`colontwin.ep.EPSolver`
on a uniform interval mesh of ``axial_cells`` P1 cells: its mesh and time refinement is nearly free, where the 3-D
mesh's costs a tetrahedral mesh of the wall. The run plan refuses it where the EP is not axisymmetric
(``colontwin.scenes.plan.check_axisymmetric_ep``): a patch that changes the EP (``D_patch_factor`` or
``reaction_patch_factor`` not 1), and the mechano-electric feedback (the deformation varies with the angle in 3-D).

The exchange (``u_s``): with the section mechanics (``[mechanics] model = "axisymmetric"``) u_s is exchanged at the
axial nodes themselves (:func:`u_s_stations`), and the section reads it at its nodes' Z by the same P1 interpolant:
no 3-D interpolation in between. With the 3-D mechanics u_s is the axial field at the 3-D mesh's nodes' z. The 3-D
mesh's ``displacement`` block stays as it is (ParaView); the EP does not read it.

Units: cm, s.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from colontwin.fmi.component import BlockComponent
from colontwin.transfer import axial_interpolation as interpolation  # the P1 interpolant in z (its old name here)
from colontwin.twin.components import EPDelegate


def axial_nodes(length: float, cells: int) -> np.ndarray:
    """The z (cm) of the ``cells + 1`` equispaced nodes of the axial EP mesh on [0, length]."""
    return np.linspace(0.0, float(length), int(cells) + 1)


def u_s_stations(plan, length: float) -> np.ndarray | None:
    """The z (cm) at which ``u_s`` is exchanged when it is not the 3-D mesh's nodes: the axial EP's nodes with the
    section mechanics (the run plan's ``u_s_axial``, ``ep_axial_cells``); None otherwise."""
    if plan.u_s_axial:
        return axial_nodes(length, plan.ep_axial_cells)
    return None


class AxialEPComponent(EPDelegate, BlockComponent):
    """ColonEP's component on the axis of a tube of ``length`` (cm): :class:`colontwin.ep.EPSolver` on ``cells``
    P1 cells of [0, length], publishing ``u_s`` at ``exchange_z`` (cm: the axial nodes with the section mechanics,
    the 3-D mesh's nodes' z in their input order with the 3-D mechanics) and ``u_s_sensor``/``u_i_sensor`` at
    ``sensor_z``. ``n_nodes``: the 3-D mesh's node count (the ``displacement`` input, not read). Other arguments as
    :class:`colontwin.twin.components.EPComponent`; serial (the 1-D mesh is on every rank)."""

    def __init__(self, length: float, params: Mapping[str, Any], *, cells: int, exchange_z: np.ndarray,
                 n_nodes: int, warmup: float, sensor_z: np.ndarray, buffers: Mapping[str, np.ndarray] | None = None):
        import dolfinx_solver  # noqa: F401

        import dolfinx
        from mpi4py import MPI

        from colontwin.ep import EPSolver
        from colontwin.twin.components import ep_interface

        params = dict(params)
        if bool(params.get("mechano_electric_feedback", False)):
            raise ValueError("the axial EP has no mechano-electric feedback (the deformation varies with the angle)")
        self.length, self.cells = float(length), int(cells)
        exchange_z = np.asarray(exchange_z, dtype=float)
        mesh = dolfinx.mesh.create_interval(MPI.COMM_SELF, self.cells, [0.0, self.length])
        self.ep = EPSolver(mesh, params, length=self.length, axis=0)
        try:
            super().__init__(ep_interface(int(n_nodes), n_u_s=exchange_z.size), buffers)
            z_dofs = self.ep.V.tabulate_dof_coordinates()[:, 0]
            order = np.argsort(z_dofs)
            #: values at the exchange points from the dof values: P1 interpolation in z (the dofs sorted by z)
            self._to_exchange = interpolation(z_dofs[order], exchange_z)[:, np.argsort(order)]
            self._to_sensors = interpolation(z_dofs[order], np.asarray(sensor_z, dtype=float))[:, np.argsort(order)]
            if warmup > 0:
                self.ep.warm_up(float(warmup))
        except BaseException:
            self.ep.close()
            raise
        self._publish()

    def _publish(self) -> None:
        self.blocks["u_s"][:] = self._to_exchange @ self.ep.u_s.x.array
        self.blocks["u_s_sensor"][:] = self._to_sensors @ self.ep.u_s.x.array
        self.blocks["u_i_sensor"][:] = self._to_sensors @ self.ep.u_i.x.array
