"""The 3-D window as the twin's mechanics block component (``[mechanics] model = "window"``; in process and in
ColonMechanics, one rank): the interface of :class:`colontwin.twin.components.MechanicsComponent`
(:func:`colontwin.twin.components.mechanics_interface`), the solver :class:`colontwin.mechanics.window.SectionWindow`:
the whole tube as the (r, z) section and the wall around the patch in 3-D, layered through its thickness.

* The window: the patch's axial extent (``geometry.patch``: center_z +- r_max) plus ``window_margin`` cm on each
  side, ``window_cells`` P2/P1 tetrahedral layers through the wall, ``window_mesh_size`` cm along z and
  ``window_aspect`` times that around, and with ``window_mirror`` only its half on one side of the patch's mirror
  plane; the section: ``section_cells`` through the wall (square cells).
  docs/benchmarks/patch_window.md measures these levels against the patch reference.
* ``u_s`` (at the 3-D mesh's nodes, input order; or at the axial EP's stations ``u_s_z``) -> the section's nodes
  (:class:`colontwin.transfer.SectionInput`: the activation-equivalent ring mean,
  :class:`colontwin.mechanics.activation.ActivationMean`, or the axial interpolant) and the window's P1 nodes
  (:class:`colontwin.transfer.PointInput`: the 3-D field where the EP is 3-D, e.g. around a non-cellularized patch).
* ``displacement`` (3 per node of the run's 3-D mesh, which carries the fields for ParaView and a 3-D EP): the
  section revolved to each node's angle, the window's own displacement at the nodes inside [z_a, z_b].
* ``p_sensor``, ``r_inner``, ``r_outer`` at the HRM sensors and ``r_profile`` at the lumen stations: the window's
  rings inside the window, the section's outside (:class:`colontwin.mechanics.window.WindowSensors`).
* ``p_lumen_profile`` (two-way): the follower load on both solvers' inner surfaces.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from colontwin.fmi.component import BlockComponent
from colontwin.parameters import WINDOW_KEYS
from colontwin.twin.components import MechanicsDelegate, mechanics_interface


class WindowMechanicsComponent(MechanicsDelegate, BlockComponent):
    """The mechanics block component of the 3-D window on ``geometry``'s tube around its patch; arguments as
    :class:`colontwin.twin.section.AxisymmetricMechanicsComponent` (``params``: mechanics and patch groups merged,
    with :data:`WINDOW_KEYS` and ``section_cells``; ``u_s_z`` (cm): the axial stations of the ``u_s`` input, default
    the 3-D mesh's nodes). ``u_s_window``: (the window EP's mesh, its z_a in cm) when ``u_s`` is the window EP's
    exchange (:mod:`colontwin.twin.ep_window`: the axial EP's nodes ``u_s_z``, then the window EP's nodes; the
    window reads the second part). ``solver_kw``: further keywords of both solvers (e.g. ``petsc_options``)."""

    def __init__(self, geometry, params: Mapping[str, Any], *, sensor_z: np.ndarray,
                 z_profile: np.ndarray | None = None, lumen_load: bool = False, u_s_z: np.ndarray | None = None,
                 u_s_window=None, buffers: Mapping[str, np.ndarray] | None = None, **solver_kw):
        import dolfinx_solver  # noqa: F401

        from dolfinx import fem

        from colontwin.mechanics.activation import ACTIVATION_KEYS, ActivationMean
        from colontwin.mechanics.window import SectionWindow, WindowSensors, window_bounds
        from colontwin.parameters import resolve
        from colontwin.sampling import sampler_for
        from colontwin.transfer import PointInput, SectionInput, SectionRevolve, node_permutation

        z_profile = np.zeros(0) if z_profile is None else np.asarray(z_profile, dtype=float)
        if lumen_load and not z_profile.size:
            raise ValueError("parameter 'lumen_load' needs the lumen stations 'z_profile'")
        if geometry.patch is None:
            raise ValueError("mechanics.model = 'window' needs a mesh with a patch: the window is placed around it")
        params = dict(params)
        self.activation_mean = ActivationMean(resolve("mechanics", {k: params[k] for k in ACTIVATION_KEYS
                                                                    if k in params}).as_dict())
        m = resolve("mechanics", {k: v for k, v in params.items() if k in WINDOW_KEYS + ("section_cells",)})
        self.mech = SectionWindow(params, geometry.patch, window=window_bounds(geometry.patch, m.window_margin,
                                                                              geometry.length), sensor_z=np.asarray(sensor_z, float),
                                  length=geometry.length, inner_radius=geometry.inner_radius,
                                  wall_thickness=geometry.wall_thickness, mesh_size=float(m.window_mesh_size),
                                  n_r=int(m.window_cells), aspect=float(m.window_aspect),
                                  section_cells=int(m.section_cells), lumen_load=bool(lumen_load),
                                  mirror=bool(m.window_mirror), **solver_kw)
        try:
            V3 = fem.functionspace(geometry.mesh, ("Lagrange", 1))
            n = V3.dofmap.index_map.size_local
            self.z_profile, self.lumen_load = z_profile, bool(lumen_load)
            u_s_z = None if u_s_z is None else np.asarray(u_s_z, dtype=float)
            self._ep_window = None
            n_u_s = None if u_s_z is None else u_s_z.size
            if u_s_window is not None:
                from colontwin.twin.ep_window import WindowInput

                if u_s_z is None:
                    raise ValueError("u_s_window needs the axial EP's nodes u_s_z")
                self._ep_window = WindowInput(u_s_window[0], float(u_s_window[1]), u_s_z.size - 1, self.mech.x_window,
                                              nodes=self.mech.section.nodes(), reduce=self.activation_mean)
                n_u_s = self._ep_window.size
            super().__init__(mechanics_interface(n, z_profile.size, self.lumen_load,
                                                 (geometry.inner_radius, geometry.outer_radius), n_u_s), buffers)
            self.perm = node_permutation(V3, n)
            sec = self.mech.section
            # a 3-D u_s: the section reads the ring mean of gamma (ActivationMean), not gamma of the ring mean
            self._u_s_section = SectionInput(V3, self.perm, sec.nodes(), u_s_z, reduce=self.activation_mean)
            self._u_s_window = PointInput(V3, self.perm, self.mech.x_window, u_s_z)
            x = self._revolve_points = V3.tabulate_dof_coordinates()[:n]
            self._revolve = SectionRevolve(sec.V_u, x)
            #: the run mesh's nodes inside the window read the window's displacement (its mesh is local: z - z_a)
            self._in = np.flatnonzero((x[:, 2] >= self.mech.z_a) & (x[:, 2] <= self.mech.z_b))
            self._sample = sampler_for(self.mech.window.model.V_u, x[self._in] - np.array([0.0, 0.0, self.mech.z_a]),
                                       self.mech.mirror_normal)  # a half window: the other side by reflection
            self.sensors = self.mech.sensors
            self.profile = WindowSensors(self.mech, z_profile) if z_profile.size else None
        except BaseException:
            self.mech.close()
            raise
        self._publish()

    def equilibrium(self) -> None:
        """The section and then the window for the current inputs (u_s; p_lumen_profile), published."""
        if self.lumen_load:
            self.mech.set_lumen_pressure(self.z_profile, self.blocks["p_lumen_profile"])
        u_s = self.blocks["u_s"]
        if self._ep_window is not None:  # the window EP's exchange: the section reads the axial part, and the
            # window EP's rings where it has them (the activation-equivalent ring mean, ActivationMean)
            sec = self._ep_window.section(u_s, self._u_s_section(self._ep_window.axial(u_s)))
            first, second = self.mech.solve_values(sec, self._ep_window.window(u_s))
        else:
            first, second = self.mech.solve_values(self._u_s_section(u_s), self._u_s_window(u_s))
        self.scalars["newton_iterations"] = int(first.iterations) + int(second.iterations)
        self.scalars["skipped"] = bool(first.skipped and second.skipped)
        self._publish()

    def _publish(self) -> None:
        u = self._revolve(self.mech.section.model.u)
        u[self._in] = self._sample(self.mech.window.model.u)
        self.blocks["displacement"].reshape(-1, 3)[self.perm] = u
        self._publish_sensors()
