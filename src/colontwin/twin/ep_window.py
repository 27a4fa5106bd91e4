"""The twin's EP with a patch that changes it (``[ep] mesh_preset = "window"``): the window EP
(:class:`colontwin.ep.window.WindowEP`) in ColonEP, and what ColonMechanics' window reads of it.

The window EP reaches from the mechanics' window's proximal end to ``[ep] window_distal`` past its distal end (at
most the tube's end: the patch's wake, docs/benchmarks/ep_window.md). The exchange (``u_s``): the section's input at
the axial EP's ``axial_cells + 1`` nodes (increasing z; :meth:`colontwin.ep.window.WindowEP.section_values`: the
axial EP's u_s, and inside the window EP its cross-section mean), followed by the window EP's P1 nodes in its
mesh's input node order (the gmsh node order of the baked ``ep_window.msh``, the same file in both FMUs, so the
order does not depend on the solver's dof numbering). The mechanics' window interpolates the second part at its
own nodes, and the mechanics' section reads the first part outside the window EP and, inside it, the ring mean of
gamma of the second (:class:`WindowInput`, :class:`colontwin.mechanics.activation.ActivationMean`).
``u_s_sensor`` and ``u_i_sensor`` are the first part's values at the sensors (the catheter's rings are read by the
mechanics; these two outputs are the EP's own record).

Serial. Units: cm, s.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Mapping

import numpy as np

from colontwin.fmi.component import BlockComponent
from colontwin.twin.components import EPDelegate, ep_interface

__all__ = ["WindowEPComponent", "WindowInput", "window_exchange_size", "ep_window_geometry", "ep_window_bounds"]


def ep_window_bounds(scene, length: float) -> tuple[float, float]:
    """[z_a, z_b] (cm) of the window EP of ``scene`` on a tube of ``length`` (cm): the mechanics' window
    (``[mechanics] window_margin`` around its patch) reaching ``[ep] window_distal`` further distally, at most to the
    tube's end."""
    from colontwin.mechanics.window import window_bounds

    z_a, z_b = window_bounds(scene.patch_spec(), float(scene.mechanics.window_margin), float(length))
    return z_a, min(z_b + float(scene.ep.window_distal), float(length))


def ep_window_geometry(scene, length: float, inner_radius: float, wall_thickness: float):
    """The window EP's mesh of ``scene`` on a tube of ``length`` (cm): ``[ep] window_mesh_size``,
    ``window_layers``, the mechanics' ``window_mirror`` (the same half), cached (``build_layered``)."""
    from colontwin.ep.window import window_geometry

    ep = scene.ep
    return window_geometry(scene.patch_spec(), ep_window_bounds(scene, length), inner_radius=inner_radius,
                           wall_thickness=wall_thickness, mesh_size=float(ep.window_mesh_size),
                           n_r=int(ep.window_layers), mirror=bool(scene.mechanics.window_mirror))


def window_exchange_size(axial_cells: int, window_nodes: int) -> int:
    """The length of ``u_s``: the axial EP's nodes and the window EP's."""
    return int(axial_cells) + 1 + int(window_nodes)


def exchange_kw(plan, scene, geometry) -> dict:
    """The mechanics component's keywords for the exchange of the run ``plan`` (resolved from ``scene``) on
    ``geometry``: with the window EP ``u_s_z`` (the axial EP's nodes) and ``u_s_window`` (the window EP's mesh, its
    z_a); with the axial EP and the section ``u_s_z``; else none."""
    from colontwin.twin.axial import axial_nodes, u_s_stations
    from colontwin.twin.names import WINDOW

    if plan.ep_preset == WINDOW:
        g = ep_window_geometry(scene, geometry.length, geometry.inner_radius, geometry.wall_thickness)
        return {"u_s_z": axial_nodes(geometry.length, plan.ep_axial_cells),
                "u_s_window": (g, ep_window_bounds(scene, geometry.length)[0])}
    axial = u_s_stations(plan, geometry.length)
    return {} if axial is None else {"u_s_z": axial}


class WindowEPComponent(EPDelegate, BlockComponent):
    """ColonEP's component: :class:`colontwin.ep.window.WindowEP` of a tube of ``length`` (cm) on the window mesh
    ``geometry`` (loaded from ``ep_window.msh``; local z) placed at ``window`` = (z_a, z_b) (cm), around ``patch``
    (tube coordinates), ``cells`` axial cells, the end zones ``params['window_overlap']`` (cm); ``n_nodes``: the run mesh's node count (the
    ``displacement`` input, not read); ``warmup`` (s): both EPs from rest (cached)."""

    def __init__(self, geometry, params: Mapping[str, Any], *, window: tuple[float, float], length: float,
                 cells: int, n_nodes: int, warmup: float, sensor_z: np.ndarray, patch_enabled: bool = True,
                 buffers: Mapping[str, np.ndarray] | None = None):
        from colontwin.ep.window import WindowEP
        from colontwin.geometry import input_node_order
        from colontwin.transfer import axial_interpolation

        params = dict(params)
        if bool(params.get("mechano_electric_feedback", False)):
            raise ValueError("the window EP has no mechano-electric feedback")
        z_a = float(window[0])
        patch = replace(geometry.patch, center_z=geometry.patch.center_z + z_a)
        self.ep = WindowEP(params, patch, window=window, length=float(length), axial_cells=int(cells),
                           overlap=float(params.get("window_overlap", 0.5)), geometry=geometry,
                           warmup=float(warmup), patch_enabled=bool(patch_enabled))
        try:
            n_w = self.ep.window.n_nodes
            super().__init__(ep_interface(int(n_nodes), n_u_s=window_exchange_size(cells, n_w)), buffers)
            self._perm = np.asarray(input_node_order(self.ep.window.V), dtype=np.int64)[:n_w]
            self._n_ax = int(cells) + 1
            self._to_sensors = axial_interpolation(self.ep.z_axial, np.asarray(sensor_z, dtype=float))
        except BaseException:
            self.ep.close()
            raise
        self._publish()

    def _publish(self) -> None:
        u_s_section = self.ep.section_values("u_s")
        u = self.blocks["u_s"]
        u[:self._n_ax] = u_s_section
        u[self._n_ax + self._perm] = self.ep.window.u_s.x.array[:self._perm.size]
        self.blocks["u_s_sensor"][:] = self._to_sensors @ u_s_section
        self.blocks["u_i_sensor"][:] = self._to_sensors @ self.ep.section_values("u_i")


class WindowInput:
    """The mechanics' side of the exchange: ``u_s`` (the whole block) -> (u_s at the axial nodes, u_s at
    ``points``, (n, 3) tube coordinates in cm inside the window) by the window EP mesh's P1 interpolant.
    ``geometry``: the window EP's mesh (``ep_window.msh``, local z), ``z_a`` (cm) its place, ``cells`` the axial
    EP's cells. With the section's ``nodes`` ((n, 2): r, z in cm) and ``reduce`` (a
    :class:`colontwin.mechanics.activation.ActivationMean`), :meth:`section` gives the section's input from the
    window EP's rings through the nodes inside it."""

    def __init__(self, geometry, z_a: float, cells: int, points: np.ndarray, nodes: np.ndarray | None = None,
                 reduce=None):
        import dolfinx

        from colontwin.ep.window import RingSamples, half_from
        from colontwin.geometry import input_node_order
        from colontwin.sampling import PointSampler

        self.V = dolfinx.fem.functionspace(geometry.mesh, ("Lagrange", 1))
        n = self.V.dofmap.index_map.size_local
        self._perm = np.asarray(input_node_order(self.V), dtype=np.int64)[:n]
        self._f = dolfinx.fem.Function(self.V)
        self._n_ax = int(cells) + 1
        self.size = window_exchange_size(cells, n)
        self._sample = PointSampler(self.V, np.asarray(points, dtype=float) - np.array([0.0, 0.0, float(z_a)]))
        self._rings = None
        if nodes is not None:
            nodes = np.asarray(nodes, dtype=float)
            z = nodes[:, 1] - float(z_a)
            eps = 1e-9 * max(1.0, geometry.length)
            self.inside = np.flatnonzero((z >= -eps) & (z <= geometry.length + eps))  # the window EP's z range
            self._rings = RingSamples(self.V, nodes[self.inside], float(z_a), spacing=geometry.mesh_size,
                                      half_from=half_from(geometry))
            self._reduce = reduce

    def axial(self, u_s: np.ndarray) -> np.ndarray:
        return np.asarray(u_s)[:self._n_ax]

    def _field(self, u_s: np.ndarray):
        u_s = np.asarray(u_s)
        if u_s.size != self.size:
            raise ValueError(f"u_s has {u_s.size} values, the window exchange {self.size}")
        self._f.x.array[:self._perm.size] = u_s[self._n_ax + self._perm]
        return self._f

    def window(self, u_s: np.ndarray) -> np.ndarray:
        return np.asarray(self._sample(self._field(u_s))).ravel()

    def section(self, u_s: np.ndarray, values: np.ndarray) -> np.ndarray:
        """The section's input: ``values`` (at the section's nodes, from the axial part), and at the nodes inside the
        window EP ``reduce`` of its ring through each node (the activation-equivalent ring mean)."""
        out = np.array(values, dtype=float)
        out[self.inside] = self._reduce(self._rings(self._field(u_s)), self._rings.weights)
        return out
