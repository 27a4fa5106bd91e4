"""The EP in 3-D around a patch that changes it: the axial EP of the whole tube and a 3-D window EP (issue 20).

A patch whose diffusivity or reaction differs from the host's (``D_patch_factor``, ``reaction_patch_factor``: the
scenes ``non_cellularized``, ``conductivity``, ``combined`` ...) makes the slow wave depend on the angle and the
radius near it, so the axial EP (:mod:`colontwin.twin.axial`) is no longer the solution there. Far from the patch it
still is, as for the mechanics window (:mod:`colontwin.mechanics.window`). So the EP is solved twice a step:

1. the whole tube on its axis (:class:`colontwin.ep.EPSolver` on ``axial_cells`` P1 cells of [0, L], no patch);
2. the wall of the window z_a <= z <= z_b in 3-D (:func:`colontwin.geometry_layered.build_layered`: hexahedra
   layered through the wall, the patch's deep face a layer interface, ``mesh_size`` along z and ``aspect`` x
   ``mesh_size`` around), with the patch's factors in its cells, and eps_i(z) of the whole tube at the nodes'
   tube coordinate z (``EPSolver``'s ``z_offset``).

After every step the window's state (u_s, v_s, u_i, v_i) in the ``overlap`` at each end inside the tube (nodes
within ``overlap`` cm of such an end face; a window end at the tube's end keeps the tube's no-flux condition) is
overwritten by the axial state at the nodes' z (the P1 interpolant): the axial wave enters the window there,
one-way (what the patch does to the wave outside the window is not fed back; :meth:`WindowEP` users measure that
by growing the window). The window starts from the axial state at its nodes'
z (the healthy solution) and the patch acts from then on, or, with ``warmup``, both run from rest for ``warmup`` s
(the paper's entrainment run, Appendix A: inside a non-cellularized patch the reaction is 1e-3 times the host's,
so its state relaxes over hundreds of seconds and the warm-up must include it), cached on disk. ``mirror``: the half tube on one side of the plane
through the axis and the patch centre; the no-flux condition on its cut faces is the mirror-symmetric solution's.

Serial (the transfers act on whole arrays). Units: cm, s; potentials dimensionless.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Mapping

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

import numpy as np

from colontwin.ep.solver import FIELDS, EPSolver
from colontwin.geometry import TAGS
from colontwin.transfer import axial_interpolation

__all__ = ["CrossSectionMean", "RingSamples", "WindowEP", "angle_rule", "half_from", "window_geometry"]


def window_geometry(patch, window: tuple[float, float], *, inner_radius: float = 2.5, wall_thickness: float = 0.5,
                    mesh_size: float = 0.0625, n_r: int = 4, aspect: float = 1.0, mirror: bool = False,
                    cache_dir=None):
    """The window EP's mesh (:func:`colontwin.geometry_layered.build_layered`, hexahedra, cached) of the window
    [z_a, z_b] (cm) around ``patch`` (tube coordinates); the mesh is local (z - z_a)."""
    from colontwin.geometry_layered import build_layered

    z_a, z_b = (float(v) for v in window)
    local = None if patch is None else replace(patch, center_z=patch.center_z - z_a)
    return build_layered(length=z_b - z_a, inner_radius=float(inner_radius), wall_thickness=float(wall_thickness),
                         mesh_size=float(mesh_size), patch=local, n_r=int(n_r), aspect=float(aspect),
                         cell="hexahedron", mirror=bool(mirror), cache_dir=cache_dir)


def angle_rule(radius: float, spacing: float, half_from: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The trapezoidal rule in the angle (rad) with points ``spacing`` (cm) apart at ``radius`` (cm), at least 8:
    over the whole circle, or over the half [a, a + pi] from ``half_from`` = a (the mean of a field mirror-symmetric
    about the plane at a). Returns (theta, weights), the weights summing to 1."""
    span = 2.0 * np.pi if half_from is None else np.pi
    n = max(8, int(np.ceil(span * float(radius) / float(spacing))))
    if half_from is None:
        theta, w = 2.0 * np.pi * np.arange(n) / n, np.ones(n)
    else:
        theta, w = float(half_from) + np.pi * np.arange(n + 1) / n, np.ones(n + 1)
        w[[0, -1]] = 0.5
    return theta, w / w.sum()


def half_from(geometry, patch=None) -> float | None:
    """The start angle (rad) of :func:`angle_rule`'s half for the window mesh ``geometry``: the angle of ``patch``
    (default the mesh's own) when the mesh is the half on one side of the patch's mirror plane, else None."""
    if TAGS["mirror"] not in np.unique(geometry.facet_tags.values):
        return None
    patch = geometry.patch if patch is None else patch
    return float(np.radians(patch.center_angle)) if patch is not None else 0.0


class RingSamples:
    """A scalar P1 field on ``V`` (the window's space, local z; the window at ``z_a``) around the rings through the
    (r, z) ``nodes`` (n, 2; cm, tube coordinates), by :func:`angle_rule` (``spacing`` cm apart at each ring's
    radius, ``half_from`` as there): ``samples(f)`` -> (n, k), with ``weights`` (k,) the rule's. The rings' own
    angle counts differ with r, so each ring takes the count of the largest radius."""

    def __init__(self, V, nodes: np.ndarray, z_a: float, *, spacing: float, half_from: float | None = None):
        from colontwin.sampling import PointSampler

        nodes = np.asarray(nodes, dtype=float).reshape(-1, 2)
        theta, self.weights = angle_rule(nodes[:, 0].max(initial=1.0), spacing, half_from)
        pts = np.empty((len(nodes), theta.size, 3))
        pts[..., 0] = nodes[:, :1] * np.cos(theta)
        pts[..., 1] = nodes[:, :1] * np.sin(theta)
        pts[..., 2] = nodes[:, 1:2] - float(z_a)
        self._sample = PointSampler(V, pts)

    def __call__(self, f) -> np.ndarray:
        return np.asarray(self._sample(f))


class CrossSectionMean:
    """The wall's cross-section means of a scalar field on ``V`` (the window's P1 space, local z) at the stations
    ``z`` (cm, tube coordinates; the window at ``z_a``): the trapezoidal rule in the angle, ``spacing`` (cm) apart at
    mid-wall (over the half angle [a, a + pi] of a half tube from ``half_from`` = a (rad): the mean of the
    mirror-symmetric field; spectrally accurate for a smooth periodic one), and ``n_radial`` Gauss-Legendre points
    in the radius weighted by r (the wall's area element r dr dtheta) between ``r_i`` and ``r_o`` (cm).
    ``mean(f)`` -> (len(z),); ``samples(f)`` -> (len(z), angles, radii), the points the mean weighs by ``weights``."""

    def __init__(self, V, z: np.ndarray, z_a: float, r_i: float, r_o: float, *, spacing: float,
                 half_from: float | None = None, n_radial: int = 6):
        from colontwin.sampling import PointSampler

        self.z = np.asarray(z, dtype=float)
        theta, w_theta = angle_rule(0.5 * (r_i + r_o), spacing, half_from)
        x, w = np.polynomial.legendre.leggauss(int(n_radial))
        r = r_i + 0.5 * (x + 1.0) * (r_o - r_i)
        self.weights = np.outer(w_theta, w * r)
        self.weights /= self.weights.sum()
        pts = np.empty((self.z.size, theta.size, r.size, 3))
        pts[..., 0] = np.cos(theta)[None, :, None] * r[None, None, :]
        pts[..., 1] = np.sin(theta)[None, :, None] * r[None, None, :]
        pts[..., 2] = self.z[:, None, None] - float(z_a)
        self._sample = PointSampler(V, pts)

    def samples(self, f) -> np.ndarray:
        return np.asarray(self._sample(f))

    def __call__(self, f) -> np.ndarray:
        return np.einsum("zij,ij->z", self.samples(f), self.weights)


class WindowEP:
    """The axial EP of a tube of ``length`` (cm) and the 3-D EP of its window [z_a, z_b] (cm) around ``patch``
    (a :class:`colontwin.geometry.PatchSpec` in tube coordinates, inside the window), stepped together.

    ``params``: EP parameters (the patch factors act in the window's patch cells only); ``axial_cells``: the axial
    mesh; ``mesh_size``, ``n_r``, ``aspect``, ``mirror``: the window's layered hexahedral mesh
    (``build_layered``); ``overlap`` (cm): the end zones the axial state is imposed in. Raises ValueError on a
    window outside the tube, a patch outside the window or an overlap that leaves no interior or reaches the patch.

    ``warmup`` (s): both EPs run from rest for this long (the window with its ends imposed), the state cached in
    ``cache_dir`` (default :func:`colontwin.ep.warmup.default_cache_dir`) under a key of both meshes, the EP
    parameters, the window, the overlap and ``warmup``; 0: the window starts from the (un-warmed) axial state.
    ``geometry``: the window's mesh when it is built already (:func:`window_geometry`; the mesh keywords are then
    not used). ``patch_enabled`` False: the patch's EP factors do not act (its cells are the host's).
    """

    def __init__(self, params: Mapping, patch, *, window: tuple[float, float], length: float = 50.0,
                 inner_radius: float = 2.5, wall_thickness: float = 0.5, axial_cells: int = 1600,
                 mesh_size: float = 0.0625, n_r: int = 4, aspect: float = 1.0, overlap: float = 0.5,
                 mirror: bool = False, warmup: float = 0.0, cache_dir=None, mesh_cache_dir=None, geometry=None,
                 patch_enabled: bool = True):
        import dolfinx
        from mpi4py import MPI

        from colontwin.geometry import patch_cells

        if MPI.COMM_WORLD.size > 1:
            raise ValueError("WindowEP is serial: run it on one rank")
        z_a, z_b = (float(v) for v in window)
        if not 0.0 <= z_a < z_b <= float(length):
            raise ValueError(f"the EP window must lie inside the tube, 0 <= z_a < z_b <= {length}, got {window}")
        if patch is not None and not z_a + patch.r_max < patch.center_z < z_b - patch.r_max:
            raise ValueError(f"the patch (z = {patch.center_z} +- {patch.r_max} cm) must lie inside the EP window "
                             f"{window}")
        #: the window's ends inside the tube (an end at the tube's own end keeps the tube's no-flux condition)
        self.inner_ends = (z_a > 0.0, z_b < float(length))
        o_a, o_b = (float(overlap) if e else 0.0 for e in self.inner_ends)
        if not (0.0 < float(overlap) and o_a + o_b < z_b - z_a):
            raise ValueError(f"parameter 'overlap' must be positive and leave an interior in the window of "
                             f"{z_b - z_a:g} cm, got {overlap}")
        if patch is not None and not (z_a + o_a < patch.center_z - patch.r_max
                                      and patch.center_z + patch.r_max < z_b - o_b):
            raise ValueError(f"the overlap ({overlap:g} cm at each end) must not reach the patch")
        self.z_a, self.z_b, self.length, self.overlap = z_a, z_b, float(length), float(overlap)
        #: the window's interior (cm): where it is not the axial state
        self.interior = (z_a + o_a, z_b - o_b)
        params = dict(params)
        axial_mesh = dolfinx.mesh.create_interval(MPI.COMM_SELF, int(axial_cells), [0.0, self.length])
        self.axial = EPSolver(axial_mesh, params, length=self.length, axis=0, cache_dir=cache_dir)
        self.geometry = geometry if geometry is not None else window_geometry(
            patch, window, inner_radius=inner_radius, wall_thickness=wall_thickness, mesh_size=mesh_size, n_r=n_r,
            aspect=aspect, mirror=mirror, cache_dir=mesh_cache_dir)
        self.window = EPSolver(self.geometry.mesh, params, length=self.length, z_offset=z_a,
                               patch_cells=patch_cells(self.geometry) if patch is not None and patch_enabled else None,
                               cache_dir=cache_dir)
        z_ax = self.axial.V.tabulate_dof_coordinates()[:, 0]
        order = np.argsort(z_ax)
        self.z_axial = z_ax[order]
        #: the window's nodes' tube coordinates (cm) and the end zones' nodes
        self.x = self.window.V.tabulate_dof_coordinates() + np.array([0.0, 0.0, z_a])
        z = self.x[:, 2]
        self.ends = np.flatnonzero((self.inner_ends[0] & (z <= self.interior[0] + 1e-12))
                                   | (self.inner_ends[1] & (z >= self.interior[1] - 1e-12)))
        self._to_ends = axial_interpolation(self.z_axial, z[self.ends])[:, np.argsort(order)]
        self._to_all = axial_interpolation(self.z_axial, z)[:, np.argsort(order)]
        self._sort = order
        self.cache_dir = cache_dir
        self._patch = patch
        self._mean = None
        if warmup > 0:
            self.warm_up(float(warmup))
        else:
            self.start()

    # --- stepping ---------------------------------------------------------------------------------------------------
    def start(self) -> None:
        """The window's state := the axial state at its nodes' z, its clock the axial's."""
        for name in FIELDS:
            getattr(self.window, name).x.array[:] = self._to_all @ getattr(self.axial, name).x.array
        state = self.window.get_state()
        state.update(t=self.axial.t, n_steps=0, t0=self.axial.t)
        self.window.set_state(state)

    def _key(self, duration: float) -> str:
        import hashlib
        import json

        from colontwin.ep.warmup import state_key

        blob = json.dumps({"axial": state_key(self.axial, duration), "window": state_key(self.window, duration),
                           "bounds": [self.z_a, self.z_b], "overlap": self.overlap}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    def warm_up(self, duration: float, use_cache: bool = True) -> None:
        """Both EPs from rest for ``duration`` s (the window with the axial state in its end zones), or the cached
        result; afterwards t = ``duration``."""
        import logging
        import os
        from pathlib import Path

        from colontwin.ep.warmup import default_cache_dir

        log = logging.getLogger(__name__)
        cache = Path(self.cache_dir) if self.cache_dir is not None else default_cache_dir()
        path = cache / f"ep_window_{self._key(duration)}.npz"
        if use_cache and path.exists():
            with np.load(path) as f:
                self.set_state({k: {name: f[f"{k}_{name}"] for name in (*FIELDS, "t", "n_steps", "t0")}
                                for k in ("axial", "window")})
            log.info("window EP warm-up of %g s: cached state %s", duration, path.name)
            return
        log.info("window EP warm-up: %g s of the axial and the window EP from rest (%d window nodes; cached "
                 "afterwards in %s)", duration, self.window.n_nodes, cache)
        for s in (self.axial, self.window):
            s.reset()
        import time

        start = time.perf_counter()
        for k in range(1, 11):  # progress every tenth (a 94k-node window at dt = 0.025 s: about an hour alone)
            self.advance(duration * k / 10.0)
            log.info("window EP warm-up: %g of %g s (%.0f s of wall time)", self.t, duration, time.perf_counter() - start)
        if use_cache:
            cache.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f"{path.stem}.tmp{os.getpid()}.npz")
            np.savez(tmp, **{f"{k}_{name}": v for k, st in self.get_state().items() for name, v in st.items()})
            os.replace(tmp, path)

    def _impose(self) -> None:
        for name in FIELDS:
            getattr(self.window, name).x.array[self.ends] = self._to_ends @ getattr(self.axial, name).x.array

    def step(self) -> None:
        """One EP step of both, then the axial state in the window's end zones."""
        self.axial.step()
        self.window.step()
        self._impose()

    def advance(self, t_end: float) -> int:
        """Step until t >= ``t_end`` - dt/2 (s); returns the number of steps."""
        n = 0
        while self.t < float(t_end) - 0.5 * self.dt:
            self.step()
            n += 1
        return n

    dt = property(lambda self: self.axial.dt, doc="the EP time step (s)")
    t = property(lambda self: self.axial.t, doc="the EP clock (s)")

    # --- readings ---------------------------------------------------------------------------------------------------
    def axial_values(self, name: str = "u_s") -> np.ndarray:
        """The axial EP's field ``name`` (one of FIELDS) at its nodes ``z_axial`` (increasing z)."""
        return getattr(self.axial, name).x.array[self._sort]

    def section_values(self, name: str = "u_s") -> np.ndarray:
        """The field ``name`` (one of FIELDS) at the axial nodes ``z_axial`` as the section reads it: the axial EP's,
        and in the window's ``interior`` the window's cross-section mean at the node's z (:class:`CrossSectionMean`
        at stations ``mesh_size`` / 2 apart, linear in between), so the section sees the ring mean of the patch's
        wake where the window EP has one."""
        mean = self.cross_section_mean
        vals = self.axial_values(name).copy()
        vals[self._mean_nodes] = np.interp(self.z_axial[self._mean_nodes], mean.z, mean(getattr(self.window, name)))
        return vals

    @property
    def cross_section_mean(self) -> CrossSectionMean:
        """The :class:`CrossSectionMean` :meth:`section_values` takes over the window's ``interior`` (built once)."""
        if self._mean is None:
            g = self.geometry
            lo, hi = self.interior
            z = np.linspace(lo, hi, int(np.ceil((hi - lo) / (0.5 * g.mesh_size))) + 1)
            self._mean = CrossSectionMean(self.window.V, z, self.z_a, g.inner_radius, g.inner_radius + g.wall_thickness,
                                          spacing=g.mesh_size, half_from=half_from(g, self._patch))
            self._mean_nodes = np.flatnonzero((self.z_axial >= lo) & (self.z_axial <= hi))
        return self._mean

    def u_s_axial(self, z: np.ndarray) -> np.ndarray:
        """The axial EP's u_s at the tube coordinates ``z`` (cm) (the healthy wave; the section reads
        :meth:`section_values`)."""
        return axial_interpolation(self.z_axial, np.asarray(z, dtype=float)) @ self.axial_values()

    def sampler(self, points: np.ndarray):
        """A :class:`colontwin.sampling.PointSampler` of the window's P1 fields at ``points`` (n, 3; tube
        coordinates, cm; inside the window): ``sampler(ep.window.u_s)``."""
        from colontwin.sampling import PointSampler

        return PointSampler(self.window.V, np.asarray(points, dtype=float) - np.array([0.0, 0.0, self.z_a]))

    def get_state(self) -> dict:
        """Both solvers' states (restart)."""
        return {"axial": self.axial.get_state(), "window": self.window.get_state()}

    def set_state(self, state: Mapping) -> None:
        self.axial.set_state(state["axial"])
        self.window.set_state(state["window"])

    def close(self) -> None:
        for s in (self.axial, self.window):
            s.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
