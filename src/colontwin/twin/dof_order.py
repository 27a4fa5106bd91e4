"""A Lagrange space's dofs in an order that does not depend on the partition: what makes a checkpoint written on K
MPI ranks readable on any other number of ranks (:mod:`colontwin.twin.global_state`).

Every node (blocked dof) of a Lagrange space of degree <= 2 sits on one mesh entity (vertex, edge, face or cell
interior, one node per entity), and that entity is named exactly, on every partition, by the sorted input indices
of its vertices (``mesh.geometry.input_global_indices``: the .msh file's node order). The canonical order of the
nodes is the order of those keys; it is computed from integers only (no coordinates, no rounding).
"""

from __future__ import annotations

import numpy as np


def _width(adj) -> int:
    """Links per node of a uniform dolfinx adjacency list."""
    return int(adj.offsets[1] - adj.offsets[0])


def _vertex_input_index(mesh) -> np.ndarray:
    """Input (file) index of every local vertex (owned and ghost) of ``mesh``."""
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim, 0)
    c2v = mesh.topology.connectivity(tdim, 0)
    imap = mesh.topology.index_map(tdim)
    num_cells = imap.size_local + imap.num_ghosts
    nv = _width(c2v)
    cells_v = c2v.array.reshape(-1, nv)[:num_cells]
    # Lagrange geometry dofs list the cell's vertices first, in the topology's vertex order
    nodes = mesh.geometry.dofmaps[0][:num_cells, :nv]
    vmap = mesh.topology.index_map(0)
    out = np.full(vmap.size_local + vmap.num_ghosts, -1, dtype=np.int64)
    out[cells_v.ravel()] = np.asarray(mesh.geometry.input_global_indices, dtype=np.int64)[nodes.ravel()]
    return out


def _node_keys(V) -> np.ndarray:
    """(n_local_nodes, width) int64: the sorted input indices of the vertices of each local node's entity, padded
    with -1 (width: the vertices of a cell)."""
    mesh = V.mesh
    topo = mesh.topology
    tdim = topo.dim
    vertex = _vertex_input_index(mesh)
    imap = topo.index_map(tdim)
    num_cells = imap.size_local + imap.num_ghosts
    cell_nodes = V.dofmap.list[:num_cells]
    layout = V.dofmap.dof_layout
    width = _width(topo.connectivity(tdim, 0))
    nodes_map = V.dofmap.index_map
    keys = np.full((nodes_map.size_local + nodes_map.num_ghosts, width), -2, dtype=np.int64)
    for d in range(tdim + 1):
        if d == 0:
            ents = topo.connectivity(tdim, 0).array.reshape(-1, width)[:num_cells]
        else:
            topo.create_connectivity(tdim, d)
            topo.create_connectivity(d, 0)
            c2e = topo.connectivity(tdim, d)
            ents = c2e.array.reshape(-1, _width(c2e))[:num_cells]
        for i in range(ents.shape[1]):
            local = layout.entity_dofs(d, i)
            if not local:
                continue
            if len(local) > 1:
                raise NotImplementedError(f"a Lagrange space with {len(local)} nodes on one entity (degree > 2): "
                                          "its in-entity order depends on the partition")
            if d == 0:
                verts = ents[:, i: i + 1]
            else:
                e2v = topo.connectivity(d, 0)
                verts = e2v.array.reshape(-1, _width(e2v))[ents[:, i]]
            k = np.sort(vertex[verts], axis=1)
            keys[cell_nodes[:, local[0]], : k.shape[1]] = k
            keys[cell_nodes[:, local[0]], k.shape[1]:] = -1
    if (keys == -2).any():
        raise RuntimeError("DofOrder: a node of the space sits on no entity of a local cell")
    return keys


def _as_records(keys: np.ndarray) -> np.ndarray:
    """Rows of ``keys`` as structured records (sorted and searched lexicographically)."""
    dtype = np.dtype([(f"k{j}", np.int64) for j in range(keys.shape[1])])
    return np.ascontiguousarray(keys).view(dtype).ravel()


class DofOrder:
    """The nodes of the Lagrange space ``V`` (degree <= 2, scalar or blocked) in the partition-independent order
    (collective: build it on every rank of ``V.mesh.comm``).

    ``index[node]``: the canonical index of every local node (owned, then ghost); :meth:`gather` gives the global
    (n_global_nodes * bs,) array of a local ``x.array`` in that order (the same on every rank), :meth:`local` the
    local ``x.array`` (owned and ghost values) of such a global array. RuntimeError when the keys are not a
    bijection onto the space's nodes."""

    def __init__(self, V):
        from colontwin.mpi import NodeGather

        comm = V.mesh.comm
        imap = V.dofmap.index_map
        self.bs = int(V.dofmap.index_map_bs)
        self.n_owned = int(imap.size_local)
        keys = _node_keys(V)
        owned = keys[: self.n_owned]
        every = np.concatenate(comm.allgather(owned)) if comm.size > 1 else owned
        table = np.unique(_as_records(every))
        if table.size != imap.size_global:
            raise RuntimeError(f"DofOrder: {table.size} distinct node keys for {imap.size_global} nodes")
        self.index = np.searchsorted(table, _as_records(keys)).astype(np.int64)
        self._gather = NodeGather(comm, self.index[: self.n_owned])
        self.n = self._gather.n

    def gather(self, x: np.ndarray) -> np.ndarray:
        """The global array (n * bs,) of this rank's ``x.array`` (local owned + ghost values; only the owned are
        read), in the canonical order (collective)."""
        owned = np.asarray(x, dtype=np.float64).reshape(-1, self.bs)[: self.n_owned]
        return self._gather(owned).ravel()

    def local(self, values: np.ndarray) -> np.ndarray:
        """This rank's ``x.array`` (owned and ghost values) of the global array ``values`` (n * bs,)."""
        values = np.asarray(values, dtype=np.float64)
        if values.size != self.n * self.bs:
            raise ValueError(f"DofOrder: {values.size} values for {self.n} nodes x {self.bs}")
        return values.reshape(self.n, self.bs)[self.index].ravel()
