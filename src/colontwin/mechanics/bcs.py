"""Boundary conditions: roller or clamped ends, and the isostatic point constraints that remove rigid-body modes.

Roller ends (u . n = 0 on z = 0 and z = L, eq. 12a) leave three rigid-body modes free: translations in x and y and
the rotation about the tube axis z. They are removed by three scalar point constraints that are *isostatic*
(statically determinate): u_y = 0 at the nodes of largest and smallest x and u_x = 0 at the node of largest y, all
on the proximal end. Three supports for three modes: the constraint matrix on the modes is invertible, and because
every load in the problem is self-equilibrated in those modes (the follower pressure integrates to zero force in x,
y and zero moment about z over a surface whose boundary curves lie in the planes z = const; the roller reactions
are along z), the supports carry zero reaction: they fix the rigid placement without stiffening the response
(reaction checked in the tests). For an axisymmetric deformation the chosen points do not move in the constrained
directions, so the solution is also the centred one. A body free of any Dirichlet condition ("free") gets the
classical 3-2-1 set (6 constraints on 3 nodes) for the same reason.
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401

import dolfinx
import numpy as np
from dolfinx import fem

from colontwin.mpi import global_max, global_min


def _node_coordinates(V):
    n = V.dofmap.index_map.size_local
    return V.tabulate_dof_coordinates()[:n]


def _pick(comm, X: np.ndarray, candidates: np.ndarray, score: np.ndarray) -> tuple[np.ndarray, int | None]:
    """The node of smallest ``score`` among this rank's owned ``candidates`` and every other rank's (ties: the
    lexicographically smallest coordinates, so the choice does not depend on the partition): its coordinates (the
    same on every rank) and its local index on the rank owning it (None elsewhere). Collective."""
    if candidates.size:
        order = np.lexsort((X[candidates, 2], X[candidates, 1], X[candidates, 0], score))
        k = int(candidates[order[0]])
        mine = (float(score[order[0]]), *map(float, X[k]))
    else:
        k, mine = None, (np.inf, np.inf, np.inf, np.inf)
    best = min(comm.allgather(mine)) if comm.size > 1 else mine
    if not np.isfinite(best[0]):
        raise ValueError("could not find isostatic point constraints for the rigid-body modes of this mesh")
    return np.array(best[1:]), (k if mine == best else None)


def rigid_point_constraints(V, modes: str) -> list[tuple[int, int]]:
    """(node, component) pairs of V (vector, blocked) removing the rigid modes ``modes``:
    'roller_z' (x, y translation, rotation about z) or 'free' (all six). Raises if the set is singular.

    On K MPI ranks the nodes are chosen over the whole mesh (collective); each rank returns the pairs of the nodes
    it owns (local indices), so together the ranks hold the same isostatic set as one rank."""
    comm = V.mesh.comm
    X = _node_coordinates(V)
    lo = np.array([global_min(comm, X[:, i]) for i in range(3)])
    hi = np.array([global_max(comm, X[:, i]) for i in range(3)])
    ext = float(np.max(hi - lo))
    if modes == "roller_z":
        on_end = np.flatnonzero(np.abs(X[:, 2] - lo[2]) < 1e-8 * max(ext, 1.0))
        picks = [(_pick(comm, X, on_end, -X[on_end, 0]), 1), (_pick(comm, X, on_end, X[on_end, 0]), 1),
                 (_pick(comm, X, on_end, -X[on_end, 1]), 0)]
        free = [("t", 0), ("t", 1), ("w", 2)]
    elif modes == "free":
        every = np.arange(X.shape[0])

        def nearest(target):
            return _pick(comm, X, every, np.linalg.norm(X - target, axis=1))
        a = nearest(lo)
        b = nearest(np.array([hi[0], lo[1], lo[2]]))
        c = nearest(np.array([lo[0], hi[1], lo[2]]))
        picks = [(a, 0), (a, 1), (a, 2), (b, 1), (b, 2), (c, 2)]
        free = [("t", 0), ("t", 1), ("t", 2), ("w", 0), ("w", 1), ("w", 2)]
    else:
        raise ValueError(f"unknown rigid-mode set {modes!r}")
    # constraint matrix on the modes: e_c . (t + w x X) = t_c + w . (X x e_c)
    M = np.zeros((len(picks), len(free)))
    for i, ((x, _), comp) in enumerate(picks):
        e = np.eye(3)[comp]
        xe = np.cross(x, e)
        for j, (kind, k) in enumerate(free):
            M[i, j] = e[k] if kind == "t" else xe[k]
    if np.linalg.matrix_rank(M, tol=1e-8 * max(ext, 1.0)) < len(free):
        raise ValueError("could not find isostatic point constraints for the rigid-body modes of this mesh")
    return [(int(node), comp) for (_, node), comp in picks if node is not None]


def point_bcs(V, rows) -> list:
    """Homogeneous DirichletBCs on the (node, component) pairs (owned nodes) of the blocked vector space V; on K
    ranks the ghost copies of those dofs are constrained too (collective)."""
    comm = V.mesh.comm
    marker = fem.Function(V)
    flags = marker.x.array.reshape(-1, 3)
    for node, comp in rows:
        flags[node, comp] = 1.0
    marker.x.scatter_forward()
    bcs = []
    for comp in range(3):
        nodes = np.flatnonzero(flags[:, comp] > 0.5)
        if global_max(comm, [nodes.size]) > 0:
            bcs.append(fem.dirichletbc(0.0, (3 * nodes + comp).astype(np.int32), V.sub(comp)))
    return bcs


def end_facets(mesh, facet_tags, tags) -> tuple[np.ndarray, np.ndarray]:
    """Facets of the proximal (z = z_min) and distal (z = z_max) ends, from tags or geometrically."""
    fdim = mesh.topology.dim - 1
    if facet_tags is not None:
        prox, dist = facet_tags.find(tags["proximal"]), facet_tags.find(tags["distal"])
        # a collective decision: a rank may own no end facet (the geometric branch below is collective)
        if global_max(mesh.comm, [prox.size + dist.size]) > 0:
            return prox, dist
    z = mesh.geometry.x[:, 2]
    z0, z1 = global_min(mesh.comm, z), global_max(mesh.comm, z)
    tol = 1e-8 * max(z1 - z0, 1.0)
    prox = dolfinx.mesh.locate_entities_boundary(mesh, fdim, lambda x: np.abs(x[2] - z0) < tol)
    dist = dolfinx.mesh.locate_entities_boundary(mesh, fdim, lambda x: np.abs(x[2] - z1) < tol)
    return prox, dist


def end_bcs(V, facets: np.ndarray, kind: str) -> list:
    """'roller': u_z = 0 on ``facets``; 'clamped': u = 0."""
    fdim = V.mesh.topology.dim - 1
    if kind == "roller":
        dofs = fem.locate_dofs_topological(V.sub(2), fdim, facets)
        return [fem.dirichletbc(0.0, dofs, V.sub(2))]
    if kind == "clamped":
        dofs = fem.locate_dofs_topological(V, fdim, facets)
        return [fem.dirichletbc(np.zeros(3), dofs, V)]
    raise ValueError(f"unknown end condition {kind!r}")
