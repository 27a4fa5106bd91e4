"""The 3-D window: the wall around the patch in 3-D, the rest of the tube as the (r, z) section (issue 20).

The patch breaks the axisymmetry only near itself: St Venant's principle says a self-equilibrated disturbance of
the wall decays with the distance from it. So the tube is solved twice per evaluation:

1. the whole tube as the axisymmetric (r, z) section (:class:`colontwin.mechanics.axisymmetric.AxisymmetricSolver`,
   no patch): cheap, and it resolves the axial features of the hoop stress (0.125 cm cells at n_r = 4);
2. the window z_a <= z <= z_b around the patch in 3-D (a layered wall, :func:`colontwin.geometry_layered.build_layered`
   on a tube of length z_b - z_a, the patch in its middle: Q2/Q1 hexahedra or P2/P1 tetrahedra), with the section's
   displacement prescribed on both end faces (revolved to their angle, :class:`colontwin.transfer.SectionRevolve`):
   one-way, section -> window.

What the window misses is the patch's effect on the tube outside it; it is small when the window is longer than
the patch's decay length, which :func:`colontwin.mechanics.window` users measure by growing the window
(benchmarks/mech_window.py). The readings: the rings inside the window read the 3-D wall, the others the section.

The twin's mechanics model ``[mechanics] model = "window"`` is :class:`colontwin.twin.window.WindowMechanicsComponent`
on this class: its state (:meth:`SectionWindow.get_state`), parameter updates and the lumen's load act on both solvers.

Serial only: the transfers between the two solvers act on whole arrays (a ValueError on more than one rank).
Units: cm, kPa; z is the tube's axial coordinate (the window's mesh is local, z - z_a).
"""

from __future__ import annotations

from typing import Mapping

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

import numpy as np
from dolfinx import fem

from colontwin.manometry.sensor_interface import WallSensors

__all__ = ["SectionWindow", "WindowSensors", "mirror_plane", "window_bounds"]


class WindowSensors(WallSensors):
    """The wall's readings at ``z`` (cm, tube coordinates) of a :class:`SectionWindow` ``sw``: the window's rings
    (:class:`colontwin.manometry.sensors.RingSensors`) at the z strictly inside (z_a, z_b), the section's
    (:class:`colontwin.manometry.sensors.AxisymmetricSensors`) elsewhere; ``inside`` (bool per z). Built with both
    solvers at rest (the rest-state zeroing of :meth:`r_profile`)."""

    def __init__(self, sw: "SectionWindow", z: np.ndarray):
        from colontwin.manometry.sensors import AxisymmetricSensors, RingSensors

        self.z = np.asarray(z, dtype=float)
        self.r_ref = (sw.r_inner, sw.r_outer)
        self.inside = (self.z > sw.z_a) & (self.z < sw.z_b)
        self.section = AxisymmetricSensors(sw.section, self.z)
        self.window = (RingSensors(sw.window, self.z[self.inside] - sw.z_a, sw.r_inner, sw.r_outer,
                                   mirror=sw.mirror_normal) if self.inside.any() else None)
        self._zero()

    def _merge(self, outside: np.ndarray, inside) -> np.ndarray:
        out = np.array(outside, dtype=float)
        if self.window is not None:
            out[self.inside] = inside
        return out

    def radii(self) -> tuple[np.ndarray, np.ndarray]:
        ri, ro = self.section.radii()
        wi, wo = self.window.radii() if self.window is not None else (None, None)
        return self._merge(ri, wi), self._merge(ro, wo)

    def sigma_c(self) -> np.ndarray:
        return self._merge(self.section.sigma_c(), self.window.sigma_c() if self.window is not None else None)


def window_bounds(patch, margin: float, length: float) -> tuple[float, float]:
    """[z_a, z_b] (cm) of the window around ``patch`` (a :class:`colontwin.geometry.PatchSpec`): its axial extent
    center_z +- r_max plus ``margin`` on each side; ValueError when that leaves the tube (0, ``length``)."""
    z_a = float(patch.center_z) - float(patch.r_max) - float(margin)
    z_b = float(patch.center_z) + float(patch.r_max) + float(margin)
    if not 0.0 < z_a < z_b < float(length):
        raise ValueError(f"the window around the patch (z = {patch.center_z:g} +- {patch.r_max:g} cm, margin "
                         f"{margin:g} cm) is [{z_a:g}, {z_b:g}] cm, outside the tube (0, {length:g}): reduce "
                         "mechanics.window_margin or move the patch")
    return z_a, z_b


def mirror_plane(patch) -> tuple[np.ndarray, int]:
    """The mirror plane's normal of a half window around ``patch`` (None: the angle 0) and the displacement
    component along it; ValueError unless the normal is along x or y."""
    from colontwin.sampling import mirror_normal

    angle = 0.0 if patch is None else float(patch.center_angle)
    if abs(angle / 90.0 - round(angle / 90.0)) > 1e-9:
        raise ValueError(f"the half window (window_mirror) needs the patch's center_angle to be a multiple of 90 degrees (the cut "
                         f"faces' condition acts on one displacement component), got {angle:g}")
    n = mirror_normal(angle)
    n[np.abs(n) < 1e-12] = 0.0
    return n, int(np.argmax(np.abs(n)))


class SectionWindow:
    """The section of the whole tube and a 3-D window [z_a, z_b] (cm) around the patch, solved in turn.

    ``params``: mechanics and patch parameters (as :class:`colontwin.mechanics.MechanicsSolver`'s; the section
    drops the patch); ``patch``: the :class:`colontwin.geometry.PatchSpec` on the tube (its ``center_z`` in tube
    coordinates, inside the window); ``sensor_z``: the readings' axial positions (cm); ``mesh_size``, ``n_r``,
    ``aspect``, ``patch_mesh_size`` (default ``mesh_size``: no extra refinement at the patch): the window's layered
    mesh (``colontwin.geometry_layered.build_layered``; ``cell``: 'hexahedron' or 'tetrahedron');
    ``section_cells``: the section's cells through the wall (square cells along z). ``mirror``: the window is the
    half tube on one side of the mirror plane through the axis and the patch centre (the patch scenes' one
    symmetry, docs/model/mechanics.md), with u . n = 0 on its cut faces; the patch's angle must be a multiple of
    90 degrees (n along x or y: a one-component Dirichlet condition). ``solver_kw`` goes to both
    solvers (``solver``, ``quadrature_degree``, ...); ``lumen_load``: both carry the lumen's pressure profile
    (:meth:`set_lumen_pressure`)."""

    def __init__(self, params: Mapping, patch, *, window: tuple[float, float], sensor_z: np.ndarray,
                 length: float = 50.0, inner_radius: float = 2.5, wall_thickness: float = 0.5,
                 mesh_size: float = 0.125, n_r: int = 4, aspect: float = 4.0, patch_mesh_size: float | None = None,
                 section_cells: int = 4, cell: str = "tetrahedron", lumen_load: bool = False,
                 mirror: bool = False, cache_dir=None, **solver_kw):
        from dataclasses import replace

        from mpi4py import MPI

        from colontwin.geometry import TAGS
        from colontwin.geometry_layered import build_layered
        from colontwin.mechanics.axisymmetric import AxisymmetricSolver
        from colontwin.mechanics.solver import MechanicsSolver
        from colontwin.transfer import SectionRevolve

        if MPI.COMM_WORLD.size > 1:
            raise ValueError("SectionWindow is serial: run it on one rank")
        z_a, z_b = (float(v) for v in window)
        if not 0.0 < z_a < z_b < float(length):
            raise ValueError(f"the window must lie inside the tube, 0 < z_a < z_b < {length}, got {window}")
        if patch is not None and not z_a + patch.r_max < patch.center_z < z_b - patch.r_max:
            raise ValueError(f"the patch (z = {patch.center_z} +- {patch.r_max} cm) must lie inside the window {window}")
        self.z_a, self.z_b, self.length = z_a, z_b, float(length)
        self.mirror_normal, mirror_comp = mirror_plane(patch) if mirror else (None, None)
        ri, ro = float(inner_radius), float(inner_radius) + float(wall_thickness)
        self.r_inner, self.r_outer = ri, ro
        params = dict(params)
        solver_kw["lumen_load"] = bool(lumen_load)
        self.section = AxisymmetricSolver({**params, "patch_enabled": False}, r_inner=ri, r_outer=ro,
                                          length=self.length, n_r=int(section_cells), **solver_kw)
        local = None if patch is None else replace(patch, center_z=patch.center_z - z_a)
        self.geometry = build_layered(length=z_b - z_a, inner_radius=ri, wall_thickness=float(wall_thickness),
                                      mesh_size=float(mesh_size), patch=local, n_r=int(n_r), aspect=float(aspect),
                                      cell=cell, cache_dir=cache_dir, mirror=bool(mirror),
                                      patch_mesh_size=float(mesh_size if patch_mesh_size is None else patch_mesh_size))
        self._g = None  # the end faces' prescribed displacement (a Function on the window's V_u)

        def ends(V_u):
            self._g = fem.Function(V_u, name="u_ends")
            tdim = V_u.mesh.topology.dim
            facets = np.concatenate([self.geometry.facet_tags.find(TAGS[k]) for k in ("proximal", "distal")])
            dofs = fem.locate_dofs_topological(V_u, tdim - 1, facets)
            self._end_dofs = dofs
            bcs = [fem.dirichletbc(self._g, dofs)]
            if mirror_comp is not None:  # the cut faces: u . n = 0, n = +-e_x or +-e_y
                cut = fem.locate_dofs_topological(V_u.sub(mirror_comp), tdim - 1,
                                                  self.geometry.facet_tags.find(TAGS["mirror"]))
                bcs.append(fem.dirichletbc(0.0, cut, V_u.sub(mirror_comp)))
            return bcs

        self.window = MechanicsSolver.from_geometry(self.geometry, None, params, ends="none", dirichlet=ends,
                                                    **solver_kw)
        V_u = self.window.model.V_u
        bs = V_u.dofmap.index_map_bs
        x = V_u.tabulate_dof_coordinates()[self._end_dofs] + np.array([0.0, 0.0, z_a])
        self._revolve_ends = SectionRevolve(self.section.model.V_u, x)
        self._bs = bs
        # the window's start of each solve: its last state plus the section's change, revolved (the end faces'
        # new values, and the near-axisymmetric part of the interior's change; the first solve from rest starts
        # on the section's state, 0.4 cm of axial shift at the ends that Newton from u = 0 does not survive)
        offset = np.array([0.0, 0.0, z_a])
        self._revolve_all = SectionRevolve(self.section.model.V_u, V_u.tabulate_dof_coordinates() + offset)
        from colontwin.sampling import PointSampler

        Xq = self.window.model.Q.tabulate_dof_coordinates() + offset
        self._sample_p = PointSampler(self.section.model.Q, np.stack([np.hypot(Xq[:, 0], Xq[:, 1]), Xq[:, 2],
                                                                        np.zeros(len(Xq))], axis=-1))
        self._du = fem.Function(self.section.model.V_u)
        self._dp = fem.Function(self.section.model.Q)
        self._sec_u = self.section.model.u.x.array.copy()
        self._sec_p = self.section.model.p.x.array.copy()
        self.z_section = self.section.nodes()[:, 1]
        self.x_window = self.window.model.V_us.tabulate_dof_coordinates() + offset  # tube coordinates (cm)
        self.z_window = self.x_window[:, 2]
        self.sensor_z = np.asarray(sensor_z, dtype=float)
        self.sensors = WindowSensors(self, self.sensor_z)
        self.inside = self.sensors.inside
        self.section_sensors = self.sensors.section

    def solve(self, u_s_of_z, u_s_of_x=None) -> tuple:
        """Both solves for the SMC potential ``u_s_of_z`` (a callable of z in cm, vectorised; dimensionless):
        the section, then the window with the section's displacement on its ends. ``u_s_of_x`` (a callable of
        (n, 3) points in tube coordinates, cm): the window's own u_s where it is not axisymmetric (a 3-D EP
        around a patch); default ``u_s_of_z`` at the points' z. Returns both SolveReports."""
        return self.solve_values(u_s_of_z(self.z_section),
                                 u_s_of_z(self.z_window) if u_s_of_x is None else u_s_of_x(self.x_window))

    def solve_values(self, u_s_section: np.ndarray, u_s_window: np.ndarray) -> tuple:
        """:meth:`solve` for u_s given at the section's P1 nodes (``z_section``) and at the window's
        (``x_window``): the section, then the window. Returns both SolveReports. A Newton failure of either raises
        :class:`colontwin.mechanics.MechanicsSolveError` (restore a :meth:`get_state` to retry)."""
        first = self.section.solve(u_s_section)
        sec, win = self.section.model, self.window.model
        self._du.x.array[:] = sec.u.x.array - self._sec_u
        self._dp.x.array[:] = sec.p.x.array - self._sec_p
        self._sec_u, self._sec_p = sec.u.x.array.copy(), sec.p.x.array.copy()
        win.u.x.array[:] += self._revolve_all(self._du).ravel()
        win.p.x.array[:] += self._sample_p(self._dp).ravel()
        values = self._revolve_ends(sec.u)  # (n_end_dofs, 3)
        # locate_dofs_topological on a blocked space returns block indices: one row of 3 components each
        arr = self._g.x.array.reshape(-1, self._bs)
        arr[self._end_dofs] = values
        self._g.x.scatter_forward()
        second = self.window.solve(u_s_window)
        return first, second

    def measure(self) -> dict:
        """The readings at ``sensor_z``: the window's rings inside the window, the section outside (p_sensor kPa,
        r_inner, r_outer cm, sigma_c kPa), and ``inside`` (bool per sensor)."""
        return {**self.sensors.measure(), "inside": self.inside.copy()}

    def set_lumen_pressure(self, z_profile, p_profile) -> None:
        """The lumen's pressure ``p_profile`` (kPa) at the stations ``z_profile`` (cm, tube coordinates) on both
        solvers' inner surfaces (built with ``lumen_load``): linear in the reference z between the stations."""
        z = np.asarray(z_profile, dtype=float)
        self.section.model.set_lumen_pressure(z, p_profile)
        self.window.model.set_lumen_pressure(z - self.z_a, p_profile)

    def update_params(self, values: Mapping) -> None:
        """New parameter values on both solvers (the section keeps its patch disabled)."""
        self.section.update_params({**dict(values), "patch_enabled": False})
        self.window.update_params(dict(values))

    def get_state(self) -> dict:
        """Both solvers' states and the section's state the window's next start is measured from."""
        return {"section": self.section.get_state(), "window": self.window.get_state(),
                "sec_u": self._sec_u.copy(), "sec_p": self._sec_p.copy()}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (both solvers warm-start from it)."""
        self.section.set_state(state["section"])
        self.window.set_state(state["window"])
        self._sec_u, self._sec_p = (np.array(state[k], dtype=float) for k in ("sec_u", "sec_p"))

    def close(self) -> None:
        for s in (self.section, self.window):
            s.close()
