"""Point evaluation of finite-element fields as a sparse matrix, built once.

Sensors (HRM rings, EP probes) sample fields at fixed points of the reference configuration thousands of times per
run; locating the points and tabulating the basis is done once in :class:`PointSampler`, after which every sample is
one sparse matrix-vector product over the Function's local array.

Simplex or hexahedral meshes with straight (degree-1) or curved (degree-2) cells and Lagrange spaces without dof
transformations (P1, P2, Q1, Q2) are supported, which is what the colon solvers use; anything else raises
``NotImplementedError``. On curved and hexahedral cells the reference coordinates come from the coordinate element's Newton pull-back, once per point.

A point inside several cells (on a shared facet or edge, within the collision tolerance) reads the mean of those
cells' values: for a continuous field the same value, for a discontinuous (DG) one the facet average, which does not
depend on the cell numbering (docs/model/manometry.md: the inner-ring sigma_c points). A point in no cell (just
outside the faceted or curved mesh) is extrapolated from its closest cell.

On K MPI ranks each rank evaluates its owned cells' share (the mean's weights count the cells of all ranks; the
closest cell of an outside point is the globally closest, ties to the smallest original cell index), and a sample
sums the shares over the ranks (collective): every rank gets all values, the same as on one rank.
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401  (must precede dolfinx/petsc4py)

import dolfinx
import dolfinx.geometry
import numpy as np
import scipy.sparse as sp


def ring_points(z: np.ndarray, radius: float, n_theta: int = 32, theta0: float = 0.0) -> np.ndarray:
    """Points of rings of ``radius`` (cm) around the z axis at axial positions ``z`` (cm).

    Returns an array (len(z), n_theta, 3); angles start at ``theta0`` (rad) and are equispaced, so a ring mean is a
    trapezoidal (spectrally accurate) average in the angle.
    """
    z = np.atleast_1d(np.asarray(z, dtype=float))
    if radius <= 0 or n_theta < 1:
        raise ValueError(f"ring_points needs radius > 0 and n_theta >= 1, got radius={radius}, n_theta={n_theta}")
    th = theta0 + 2 * np.pi * np.arange(n_theta) / n_theta
    pts = np.empty((z.size, n_theta, 3))
    pts[..., 0] = radius * np.cos(th)[None, :]
    pts[..., 1] = radius * np.sin(th)[None, :]
    pts[..., 2] = z[:, None]
    return pts


def _locate(mesh: dolfinx.mesh.Mesh, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(point, cell, weight) triples of this rank: the owned local cells that evaluate each point (collective).

    A point inside several cells (on a shared facet or edge, within the collision tolerance) is evaluated in each of
    them with weight 1 / (their number over all ranks): the mean of the cells' values, which for a discontinuous (DG)
    field is the facet average and does not depend on the partition or the cell numbering. A point in no cell
    (just outside the faceted or curved mesh) takes the closest cell (ties: smallest original cell index), weight 1."""
    from mpi4py import MPI

    tdim = mesh.topology.dim
    comm = mesh.comm
    num = mesh.topology.index_map(tdim).size_local
    owned = np.arange(num, dtype=np.int32)
    tree = dolfinx.geometry.bb_tree(mesh, tdim, padding=1e-10, entities=owned)
    cand = dolfinx.geometry.compute_collisions_points(tree, x)
    coll = dolfinx.geometry.compute_colliding_cells(mesh, cand, x)
    found = [coll.links(i)[coll.links(i) < num] for i in range(x.shape[0])]
    count = np.array([f.size for f in found], dtype=np.int64)
    total = count.copy()
    if comm.size > 1:
        comm.Allreduce(count, total, op=MPI.SUM)
    pts = [np.full(f.size, i) for i, f in enumerate(found)]
    cells = list(found)
    weights = [np.full(f.size, 1.0 / max(total[i], 1)) for i, f in enumerate(found)]
    missing = np.flatnonzero(total == 0)
    if missing.size:
        original = np.asarray(mesh.topology.original_cell_index, dtype=np.int64)
        mesh.topology.create_connectivity(tdim, tdim)
        mid_tree = dolfinx.geometry.create_midpoint_tree(mesh, tdim, owned)
        near = dolfinx.geometry.compute_closest_entity(tree, mid_tree, mesh, x[missing]).astype(np.int32)
        ok = near >= 0
        d2 = np.full(missing.size, np.inf)
        if np.any(ok):
            d2[ok] = dolfinx.geometry.squared_distance(mesh, tdim, near[ok], x[missing[ok]])
        if comm.size > 1:
            orig = np.where(ok, original[np.maximum(near, 0)], np.iinfo(np.int64).max)
            all_d2, all_orig = np.array(comm.allgather(d2)), np.array(comm.allgather(orig))
            if not np.all(np.isfinite(all_d2.min(axis=0))):
                raise ValueError("some sampling points could not be located in the mesh")
            won = np.lexsort((all_orig, all_d2), axis=0)[0] == comm.rank
        else:
            if not np.all(ok):
                raise ValueError("some sampling points could not be located in the mesh")
            won = ok
        pts.append(missing[won])
        cells.append(near[won])
        weights.append(np.ones(int(won.sum())))
    return (np.concatenate(pts).astype(np.int64), np.concatenate(cells).astype(np.int32),
            np.concatenate(weights))


class PointSampler:
    """Sample a Function on ``V`` at fixed ``points`` (shape (..., 3), reference configuration, cm).

    ``sampler(f)`` returns the values with shape ``points.shape[:-1]`` for scalar spaces and
    ``points.shape[:-1] + (bs,)`` for blocked (vector) spaces. Points slightly outside the mesh (e.g. on the true
    outer cylinder, outside its faceted approximation) are extrapolated from their closest cell.
    """

    def __init__(self, V: dolfinx.fem.FunctionSpace, points: np.ndarray):
        mesh = V.mesh
        self.comm = mesh.comm
        cmap = mesh.geometry.cmaps[0]
        if cmap.degree > 2:
            raise NotImplementedError("PointSampler supports straight or quadratic (curved) cells")
        if V.element.needs_dof_transformations:
            raise NotImplementedError("PointSampler supports Lagrange spaces without dof transformations (P1, P2)")
        points = np.asarray(points, dtype=float)
        if points.shape[-1] != 3:
            raise ValueError(f"points must have a last axis of size 3, got shape {points.shape}")
        self.shape = points.shape[:-1]
        self.bs = V.dofmap.index_map_bs
        x_all = points.reshape(-1, 3)
        self.n_points = x_all.shape[0]
        point, cells, weight = _locate(mesh, x_all)  # this rank's share of the evaluations
        x = x_all[point]
        gdofs = mesh.geometry.dofmaps[0][cells]  # (nevals, ngeom)
        X = mesh.geometry.x[gdofs]  # (nevals, ngeom, 3)
        tdim = mesh.topology.dim
        if cmap.degree == 1 and mesh.topology.cell_type.name in ("triangle", "tetrahedron"):  # affine: invert it
            J = np.transpose(X[:, 1:tdim + 1, :tdim] - X[:, :1, :tdim], (0, 2, 1))  # (nevals, gdim, tdim)
            ref = np.linalg.solve(J, (x[:, :tdim] - X[:, 0, :tdim])[..., None])[..., 0]
        else:
            ref = np.concatenate([cmap.pull_back(x[i:i + 1, :tdim], X[i, :, :tdim], tol=1e-12, maxit=30)
                                  for i in range(x.shape[0])]) if x.shape[0] else np.zeros((0, tdim))
        basix_el = V.ufl_element().basix_element if self.bs == 1 else V.ufl_element().sub_elements[0].basix_element
        phi = np.empty((x.shape[0], basix_el.dim))
        for i in range(x.shape[0]):  # one-off set-up cost
            phi[i] = basix_el.tabulate(0, ref[i:i + 1])[0, 0, :, 0]
        cell_dofs = V.dofmap.list[cells]  # (nevals, ndofs_cell), block indices
        rows = np.repeat(point, cell_dofs.shape[1])
        n_blocks = V.dofmap.index_map.size_local + V.dofmap.index_map.num_ghosts
        self.matrix = sp.csr_matrix(((weight[:, None] * phi).ravel(), (rows, cell_dofs.ravel())),
                                    shape=(self.n_points, n_blocks))
        self.points, self.cells = point, cells  # the (point, cell) evaluations of this rank

    def __call__(self, f: dolfinx.fem.Function | np.ndarray) -> np.ndarray:
        """The values at all points (collective on K ranks: every rank gets them all)."""
        from colontwin.mpi import global_sum

        arr = f.x.array if isinstance(f, dolfinx.fem.Function) else np.asarray(f)
        vals = self.matrix @ (arr if self.bs == 1 else arr.reshape(-1, self.bs))
        if self.comm.size > 1:
            vals = global_sum(self.comm, vals)
        return vals.reshape(self.shape if self.bs == 1 else self.shape + (self.bs,))


def mirror_normal(angle_deg: float) -> np.ndarray:
    """The unit normal (-sin theta_p, cos theta_p, 0) of the mirror plane that holds the z axis and the direction
    at ``angle_deg`` (theta_p, degrees from +x towards +y): the half tube theta_p <= phi <= theta_p + pi is the
    side x . n >= 0."""
    t = np.radians(float(angle_deg))
    return np.array([-np.sin(t), np.cos(t), 0.0])


class MirroredSampler:
    """A :class:`PointSampler` on a half-tube mesh (the side x . ``normal`` >= 0 of a mirror plane through the z
    axis) at ``points`` anywhere around the tube: a point on the other side reads the field at its mirror image
    x - 2 (x . n) n, a vector field reflected back (v - 2 (v . n) n), as the symmetric whole-tube field would read
    there. Same call and shapes as :class:`PointSampler`."""

    def __init__(self, V: dolfinx.fem.FunctionSpace, points: np.ndarray, normal: np.ndarray):
        points = np.asarray(points, dtype=float)
        n = np.asarray(normal, dtype=float)
        n = n / np.linalg.norm(n)
        self.reflect = np.eye(3) - 2.0 * np.outer(n, n)  # symmetric and its own inverse
        d = points @ n
        self.outside = d < -1e-12 * np.maximum(1.0, np.linalg.norm(points, axis=-1))
        image = np.where(self.outside[..., None], points @ self.reflect, points)
        self.sampler = PointSampler(V, image)
        self.shape, self.bs = self.sampler.shape, self.sampler.bs

    def __call__(self, f) -> np.ndarray:
        vals = self.sampler(f)
        if self.bs == 3:
            vals[self.outside] = vals[self.outside] @ self.reflect
        return vals


def sampler_for(V: dolfinx.fem.FunctionSpace, points: np.ndarray, normal: np.ndarray | None = None):
    """:class:`PointSampler`, or :class:`MirroredSampler` when ``normal`` (a half tube's mirror plane) is given."""
    return PointSampler(V, points) if normal is None else MirroredSampler(V, points, normal)
