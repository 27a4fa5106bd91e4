"""The transfers between the twin's meshes and blocks, in one place (physics-level: no FMI, no twin).

Each transfer is one sparse matrix built once, so that a transfer per step is one sparse matrix-vector product; the
point evaluation underneath is :class:`colontwin.sampling.PointSampler` (cell location, curved cells' pull-back).

* **Node order** (:class:`NodeOrder`, :func:`node_permutation`): a P1 space's local dofs <-> the global blocks in the
  mesh's input node order (the exchanged order, :func:`colontwin.geometry.input_node_order`), on K ranks.
* **Node <-> node** (:class:`NodeTransfer`): a P1 field at the nodes of one mesh of the tube evaluated at the nodes
  of another (the EP on its own mesh <-> the mechanics mesh, ``[ep] mesh_preset``; docs/model/coupling.md).
* **3-D <-> section**: :class:`SectionSampler` (a 3-D P1 u_s -> the (r, z) section's nodes: the ring mean) and
  :class:`SectionRevolve` (the section's (u_r, u_z) -> the 3-D nodes' displacement, revolved to their angle);
  :class:`SectionInput` (the ``u_s`` block, at the 3-D nodes or at axial stations -> the section's nodes), and
  :class:`PointInput` (the same block -> any 3-D points: the 3-D window's nodes, ``colontwin.mechanics.window``).
* **Axial** (:func:`axial_interpolation`): the P1 interpolant in z of values at increasing axial nodes (the axial EP,
  ``[ep] mesh_preset = "axial"``, docs/model/coupling.md 'The axial EP').

Accuracy of :class:`NodeTransfer`: a field linear in the reference coordinates of the source cells is reproduced
exactly; a field linear in x up to the source cells' curvature (P1 on a quadratic geometry is linear in the reference
cell, not in x): at most |grad f| times the distance between a curved cell and its straight chord, h^2 / (8 R) for an
edge of length h on a circle of radius R (tests/test_ep_transfer.py states the measured values). NodeTransfer and the
section's transfers are serial. Units: cm.
"""

from __future__ import annotations

import numpy as np


def node_permutation(V, n_nodes: int) -> np.ndarray:
    """perm[dof] = global node index in the exchanged (input) order for every local (owned, then ghost) dof of the
    P1 space ``V``; checks the global bijection: the owned dofs of all ranks map one-to-one onto the ``n_nodes``
    nodes and every ghost has its owner's index (collective)."""
    return NodeOrder(V, n_nodes).perm


class NodeOrder:
    """The P1 space ``V``'s dofs in the global input order of its ``n_nodes`` nodes (collective).

    ``perm[dof]`` (local owned + ghost dofs): the node index (:func:`colontwin.geometry.input_node_order`);
    ``local(block)`` the local values (owned + ghost, shape (n_local,) or (n_local, bs)) of a global block
    ((n_nodes,) or (n_nodes * bs,)); ``gather(owned, out)`` writes the owned values of every rank into the global
    block ``out`` (the same on every rank). RuntimeError when the dofs do not map one-to-one onto the nodes."""

    def __init__(self, V, n_nodes: int):
        from colontwin.geometry import input_node_order
        from colontwin.mpi import NodeGather, global_all

        comm = V.mesh.comm
        imap = V.dofmap.index_map
        self.perm = np.asarray(input_node_order(V), dtype=np.int64)
        self.n_owned = int(imap.size_local)
        ok = imap.size_global == n_nodes and self.perm.size == imap.size_local + imap.num_ghosts
        try:
            self._gather = NodeGather(comm, self.perm[: self.n_owned]) if global_all(comm, ok) else None
        except ValueError:
            self._gather = None
        if self._gather is not None and comm.size > 1:  # a ghost carries its owner's index
            full = self._gather(self.perm[: self.n_owned].astype(float))
            ok = bool(np.array_equal(full[self.perm], self.perm.astype(float)))
        if not global_all(comm, ok and self._gather is not None):
            raise RuntimeError(f"P1 dofs ({imap.size_global} over {comm.size} rank(s)) do not map one-to-one onto "
                               f"the {n_nodes} mesh nodes")

    def local(self, block: np.ndarray, bs: int = 1) -> np.ndarray:
        """Local owned + ghost values of the global ``block`` (bs values per node)."""
        return block[self.perm] if bs == 1 else block.reshape(-1, bs)[self.perm]

    def gather(self, owned: np.ndarray, out: np.ndarray) -> None:
        """The owned values of every rank ((n_owned,) or (n_owned, bs)) into the global block ``out`` (in place)."""
        out.reshape(self._gather.n, -1)[:] = self._gather(owned).reshape(self._gather.n, -1)


def node_coordinates(V, perm: np.ndarray) -> np.ndarray:
    """Coordinates (n, 3) cm of the P1 nodes of ``V`` in the input order given by ``perm`` (perm[dof] = node)."""
    x = V.tabulate_dof_coordinates()[: perm.size]
    out = np.empty_like(x)
    out[perm] = x
    return out


def p1_nodes(geometry):
    """(P1 space, perm) of ``geometry``'s mesh: the space the exchanged node blocks live on."""
    import dolfinx

    V = dolfinx.fem.functionspace(geometry.mesh, ("Lagrange", 1))
    n = V.dofmap.index_map.size_local
    return V, node_permutation(V, n)


class NodeTransfer:
    """Values at the P1 nodes of ``V_to`` (input order ``perm_to``) of a P1 field of ``V_from`` given at its nodes in
    input order ``perm_from``: ``transfer(values)`` for a scalar block (n_from,), :meth:`vector` for (3 n_from,).
    Target nodes just outside the source's curved cells (both meshes approximate the same cylinders) are
    extrapolated from their closest cell. Serial."""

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


def axial_interpolation(z_nodes: np.ndarray, z: np.ndarray):
    """Sparse matrix (len(z) x len(z_nodes)) evaluating the P1 interpolant of nodal values at increasing ``z_nodes``
    at the points ``z`` (cm; clipped to the interval)."""
    import scipy.sparse as sp

    z_nodes, z = np.asarray(z_nodes, dtype=float), np.clip(np.asarray(z, dtype=float), z_nodes[0], z_nodes[-1])
    k = np.clip(np.searchsorted(z_nodes, z, side="right") - 1, 0, z_nodes.size - 2)
    w = (z - z_nodes[k]) / (z_nodes[k + 1] - z_nodes[k])
    rows = np.repeat(np.arange(z.size), 2)
    cols = np.stack([k, k + 1], axis=1).ravel()
    vals = np.stack([1.0 - w, w], axis=1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(z.size, z_nodes.size))


def sample_u_s(V_us3d, u_s3d, nodes: np.ndarray, mode: str = "ring", n_theta: int = 32) -> np.ndarray:
    """u_s (dimensionless) of a 3-D field (``u_s3d``: a Function or local array on the P1 space ``V_us3d`` of a tube
    around the z axis) at the section's ``nodes`` (R, Z) (cm; :meth:`colontwin.mechanics.axisymmetric.
    AxisymmetricSolver.nodes`): the ring mean over ``n_theta`` equispaced angles (``mode`` 'ring') or the value at
    theta = 0 ('theta0'). Builds the sampling matrix each call; keep a :class:`SectionSampler` for repeated use."""
    return SectionSampler(V_us3d, nodes, mode, n_theta)(u_s3d)


class SectionSampler:
    """:func:`sample_u_s` as one sparse matrix (section nodes x 3-D P1 dofs), built once.

    The P1 field is evaluated linearly in the straight tetrahedron on each cell's vertices (its dofs): on curved
    cells this differs from the curved-cell interpolant by the geometry's O(h^2), and it is ~50x cheaper to locate
    (colontwin.sampling.PointSampler pulls every point back through the curved map: 40 s for the quick mesh's
    ~10^5 ring points). Each point takes the candidate cell (the 12 nearest cell centroids) it lies in, or the one
    it is least outside of (points on the true cylinder just outside the faceted wall): extrapolated linearly."""

    def __init__(self, V_us3d, nodes: np.ndarray, mode: str = "ring", n_theta: int = 32, candidates: int = 12):
        from scipy.sparse import csr_matrix
        from scipy.spatial import cKDTree

        if mode not in ("ring", "theta0"):
            raise ValueError(f"mode must be 'ring' or 'theta0', got {mode!r}")
        if V_us3d.mesh.comm.size != 1:
            raise NotImplementedError("SectionSampler is serial")
        nodes = np.asarray(nodes, dtype=float)
        n_th = n_theta if mode == "ring" else 1
        th = 2.0 * np.pi * np.arange(n_th) / n_theta
        R, Z = nodes[:, 0:1], nodes[:, 1:2]
        pts = np.stack([R * np.cos(th), R * np.sin(th), np.broadcast_to(Z, (len(nodes), n_th))], axis=-1)
        pts = pts.reshape(-1, 3)
        cell_dofs = V_us3d.dofmap.list  # (n_cells, 4): the P1 dofs are the vertices
        Xc = V_us3d.tabulate_dof_coordinates()[cell_dofs]  # (n_cells, 4, 3)
        T = np.transpose(Xc[:, 1:] - Xc[:, :1], (0, 2, 1))  # (n_cells, 3, 3)
        Tinv = np.linalg.inv(T)
        k = min(candidates, len(Xc))
        _, cand = cKDTree(Xc.mean(axis=1)).query(pts, k=k)
        cand = cand.reshape(len(pts), k)
        lam = np.einsum("pkij,pkj->pki", Tinv[cand], pts[:, None, :] - Xc[cand, 0])  # (npts, k, 3)
        bary = np.concatenate([1.0 - lam.sum(axis=-1, keepdims=True), lam], axis=-1)  # (npts, k, 4)
        best = np.argmax(bary.min(axis=-1), axis=1)  # inside: min >= 0; else the least outside
        w = bary[np.arange(len(pts)), best]  # (npts, 4)
        cols = cell_dofs[cand[np.arange(len(pts)), best]]
        rows = np.repeat(np.arange(len(nodes)), n_th * 4)
        n_dofs = V_us3d.dofmap.index_map.size_local + V_us3d.dofmap.index_map.num_ghosts
        self.matrix = csr_matrix((w.ravel() / n_th, (rows, cols.ravel())), shape=(len(nodes), n_dofs))
        #: the ring's points one by one (node-major), for a mean of a function of u_s (:meth:`samples`)
        self.points = csr_matrix((w.ravel(), (np.repeat(np.arange(len(pts)), 4), cols.ravel())),
                                 shape=(len(pts), n_dofs))
        self.shape, self.weights = (len(nodes), n_th), np.full(n_th, 1.0 / n_th)

    def __call__(self, u_s3d) -> np.ndarray:
        arr = u_s3d.x.array if hasattr(u_s3d, "x") else np.asarray(u_s3d, dtype=float)
        return self.matrix @ arr

    def samples(self, u_s3d) -> np.ndarray:
        """The field at each node's ring points, (n_nodes, n_theta) (the ring mean is ``samples @ weights``)."""
        arr = u_s3d.x.array if hasattr(u_s3d, "x") else np.asarray(u_s3d, dtype=float)
        return (self.points @ arr).reshape(self.shape)


class _BlockInput:
    """The ``u_s`` block -> values at fixed points: given at the 3-D P1 space ``V3``'s nodes (input order ``perm``),
    ``sampler`` of its local (owned + ghost) values; given at the increasing axial stations ``u_s_z`` (cm), the P1
    interpolant in z at the points' ``z`` (exact for the axial EP's field)."""

    def __init__(self, V3, perm: np.ndarray, z: np.ndarray, u_s_z: np.ndarray | None, sampler):
        self.perm = np.asarray(perm)
        if u_s_z is None:
            self._sample = sampler()
            self._local = np.zeros(V3.dofmap.index_map.size_local + V3.dofmap.index_map.num_ghosts)
        else:
            self._sample, self._axial = None, axial_interpolation(u_s_z, np.asarray(z, dtype=float))

    def __call__(self, block: np.ndarray) -> np.ndarray:
        if self._sample is None:  # u_s at the axial stations
            return self._axial @ block
        self._local[: self.perm.size] = block[self.perm]
        return self._sample(self._local)


class SectionInput(_BlockInput):
    """The ``u_s`` block -> the section's P1 ``nodes`` (R, Z) (cm): given at the 3-D P1 space ``V3``'s nodes (input
    order ``perm``), its ring mean (:class:`SectionSampler`), or with ``reduce`` (``reduce(samples, weights)``, e.g.
    :class:`colontwin.mechanics.activation.ActivationMean`) that of the ring's samples; given at the increasing axial
    stations ``u_s_z`` (cm), its P1 interpolant in z at the nodes' Z (:func:`axial_interpolation`: exact for the
    axial EP's field)."""

    def __init__(self, V3, perm: np.ndarray, nodes: np.ndarray, u_s_z: np.ndarray | None = None, reduce=None):
        nodes = np.asarray(nodes)

        def sampler():
            ring = SectionSampler(V3, nodes, "ring")
            return ring if reduce is None else (lambda arr: reduce(ring.samples(arr), ring.weights))

        super().__init__(V3, perm, nodes[:, 1], u_s_z, sampler)


class PointInput(_BlockInput):
    """The ``u_s`` block -> the 3-D ``points`` ((n, 3), cm): given at the 3-D P1 space ``V3``'s nodes (input order
    ``perm``), its P1 interpolant at the points (:class:`colontwin.sampling.PointSampler`); given at the increasing
    axial stations ``u_s_z`` (cm), its P1 interpolant in z at the points' z (exact for the axial EP's field)."""

    def __init__(self, V3, perm: np.ndarray, points: np.ndarray, u_s_z: np.ndarray | None = None):
        from colontwin.sampling import PointSampler

        points = np.asarray(points, dtype=float)
        super().__init__(V3, perm, points[:, 2], u_s_z, lambda: PointSampler(V3, points))


class SectionRevolve:
    """The section's displacement (u_r, u_z) (cm, a Function on its vector space ``V_u``) at the 3-D points ``x``
    ((n, 3), cm, off the axis): sampled at their (R, Z) and revolved to their angle, (u_r cos(theta),
    u_r sin(theta), u_z) per point, (n, 3)."""

    def __init__(self, V_u, x: np.ndarray):
        from colontwin.sampling import PointSampler

        x = np.asarray(x, dtype=float)
        R = np.hypot(x[:, 0], x[:, 1])
        self._cos, self._sin = x[:, 0] / R, x[:, 1] / R
        self._sample = PointSampler(V_u, np.stack([R, x[:, 2], np.zeros(len(x))], axis=-1))

    def __call__(self, u) -> np.ndarray:
        v = self._sample(u)  # (n, 2): u_r, u_z at the points' (R, Z)
        return np.stack([v[:, 0] * self._cos, v[:, 0] * self._sin, v[:, 1]], axis=-1)
