"""EP on its own mesh: nodal P1 fields moved between two meshes of the same tube, and the EP component that runs
on a finer geometry preset than the mechanics (``[ep] mesh_preset``, docs/model/coupling.md, 'EP on its own mesh').

:class:`NodeTransfer` evaluates a P1 field of the source mesh at the target mesh's P1 nodes: one sparse matrix,
built once by :class:`colontwin.sampling.PointSampler` (cell location, the curved cells' pull-back, the basis), so a
transfer is one sparse matrix-vector product. Both sides are blocks in the meshes' input node order (the exchanged
order, :func:`colontwin.twin.components.node_permutation`). Target nodes just outside the source's curved cells
(both meshes approximate the same cylinders) are extrapolated from their closest cell. Serial, like the sampler.

Accuracy: a field linear in the reference coordinates of the source cells is reproduced exactly; a field linear in
x is reproduced up to the source cells' curvature (P1 on a quadratic geometry is linear in the reference cell, not
in x): at most |grad f| times the distance between a curved cell and its straight chord, h^2 / (8 R) for an edge of
length h on a circle of radius R (tests/test_ep_transfer.py states the measured values).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from colontwin.fmi.component import BlockComponent


def node_coordinates(V, perm: np.ndarray) -> np.ndarray:
    """Coordinates (n, 3) cm of the P1 nodes of ``V`` in the input order given by ``perm`` (perm[dof] = node)."""
    x = V.tabulate_dof_coordinates()[: perm.size]
    out = np.empty_like(x)
    out[perm] = x
    return out


class NodeTransfer:
    """Values at the P1 nodes of ``V_to`` (input order ``perm_to``) of a P1 field of ``V_from`` given at its nodes in
    input order ``perm_from``: ``transfer(values)`` for a scalar block (n_from,), :meth:`vector` for (3 n_from,)."""

    def __init__(self, V_from, perm_from: np.ndarray, V_to, perm_to: np.ndarray):
        import scipy.sparse as sp

        from colontwin.sampling import PointSampler

        perm_from, perm_to = np.asarray(perm_from), np.asarray(perm_to)
        sampler = PointSampler(V_from, node_coordinates(V_to, perm_to))
        n_from = perm_from.size
        if sampler.matrix[:, n_from:].nnz:
            raise NotImplementedError("NodeTransfer is serial: the source has ghost nodes")
        # values at the targets = M @ dof_values, dof_values = block[perm_from]: columns into the input order
        inverse = np.argsort(perm_from)
        self.matrix = sp.csr_matrix(sampler.matrix[:, :n_from][:, inverse])
        self.n_from, self.n_to = n_from, perm_to.size

    def __call__(self, values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        if values.shape != (self.n_from,):
            raise ValueError(f"NodeTransfer: expected {self.n_from} nodal values, got shape {values.shape}")
        return self.matrix @ values

    def vector(self, values: np.ndarray) -> np.ndarray:
        """A nodal vector field (x y z per node, flat (3 n_from,)) at the target nodes, flat (3 n_to,)."""
        values = np.asarray(values, dtype=float)
        if values.size != 3 * self.n_from:
            raise ValueError(f"NodeTransfer: expected {3 * self.n_from} values (3 per node), got {values.size}")
        return (self.matrix @ values.reshape(-1, 3)).ravel()


def p1_nodes(geometry):
    """(P1 space, perm) of ``geometry``'s mesh: the space the exchanged node blocks live on."""
    import dolfinx

    from colontwin.twin.components import node_permutation

    V = dolfinx.fem.functionspace(geometry.mesh, ("Lagrange", 1))
    n = V.dofmap.index_map.size_local
    return V, node_permutation(V, n)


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


def ep_component(scene, geometry, preset: str, **kw) -> BlockComponent:
    """The twin's EP component for ``scene`` with the mechanics on ``geometry`` (preset ``preset``): EPComponent on
    ``geometry`` or, when ``[ep] mesh_preset`` names another preset, :class:`TransferredEP` on that preset's mesh of
    the same tube and patch. ``kw``: EPComponent's keywords (patch_enabled, warmup, sensor_z)."""
    from colontwin.geometry import build_preset
    from colontwin.twin.components import EPComponent
    from colontwin.twin.specs import ep_preset

    name = ep_preset(scene, preset)
    if name == "axial":  # the EP on the tube's axis: colontwin.twin.axial
        from colontwin.twin.axial import AxialEPComponent, check_axisymmetric_ep, u_s_stations

        check_axisymmetric_ep(scene)
        V, perm = p1_nodes(geometry)
        stations = u_s_stations(scene, geometry.length)
        exchange = stations if stations is not None else node_coordinates(V, perm)[:, 2]
        return AxialEPComponent(geometry.length, scene.ep.as_dict(), cells=int(scene.ep.axial_cells),
                                exchange_z=exchange, n_nodes=perm.size, warmup=kw["warmup"], sensor_z=kw["sensor_z"])
    if name is None:
        return EPComponent(geometry, scene.ep.as_dict(), **kw)
    return TransferredEP(build_preset(name, patch=scene.patch_spec()), geometry, scene.ep.as_dict(), **kw)
