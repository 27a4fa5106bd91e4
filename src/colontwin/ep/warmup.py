"""The entrained initial state: EP alone from rest for ``t_entrain`` seconds (paper Appendix A: 550 s), cached.

The paper runs the electrophysiology alone until the ICC oscillations have locked to the proximal frequency before
coupling the mechanics. Computing that state takes thousands of steps, so it is cached on disk, keyed by everything
that determines it: the mesh and patch (:meth:`EPSolver.fingerprint`), every EP parameter that enters the dynamics,
the time step, the mass lumping and the warm-up length. The cache file holds the fields in the mesh's input node
order (:func:`colontwin.geometry.input_node_order`) and its key does not depend on the partition, so a state
entrained on one rank serves a run on K ranks and back (rank 0 writes it; every rank reads it).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path

import numpy as np

from colontwin import paths

log = logging.getLogger(__name__)

#: parameters that do not change the EP-only warm-up trajectory (the mesh itself is in the solver's fingerprint)
_NOT_IN_KEY = ("mechano_electric_feedback", "mesh_preset", "axial_cells", "window_mesh_size", "window_layers",
               "window_overlap", "window_distal")


def default_cache_dir() -> Path:
    """``$COLONTWIN_CACHE/ep`` (default ``~/.cache/colontwin/ep``, :mod:`colontwin.paths`): entrained states."""
    return paths.cache_dir("ep")


def _nodes(solver):
    """(perm, gather) of the solver's P1 space: local dof -> input node index, and the gather of owned values into
    the input order (:class:`colontwin.mpi.NodeGather`), built once per solver."""
    cached = getattr(solver, "_input_nodes", None)
    if cached is None:
        from colontwin.geometry import input_node_order
        from colontwin.mpi import NodeGather

        perm = np.asarray(input_node_order(solver.V), dtype=np.int64)
        cached = solver._input_nodes = (perm, NodeGather(solver.comm, perm[: solver.n_nodes]))
    return cached


def fingerprint(solver) -> str:
    """Digest of the node coordinates and patch fractions in the input node order and of the cells (as sorted
    input node indices, sorted): the same for any number of ranks (collective)."""
    perm, gather = _nodes(solver)
    n = solver.n_nodes
    h = hashlib.sha256()
    # rounded (the ranks' coordinates differ by ~1e-14), + 0.0 turns a -0.0 into 0.0 (same bytes)
    h.update((np.round(gather(solver.V.tabulate_dof_coordinates()[:n]), 9) + 0.0).tobytes())
    h.update((np.round(gather(solver.patch_fraction[:n]), 12) + 0.0).tobytes())
    tdim = solver.mesh.topology.dim
    cells = np.sort(perm[solver.V.dofmap.list[: solver.mesh.topology.index_map(tdim).size_local]], axis=1)
    if solver.comm.size > 1:
        cells = np.concatenate(solver.comm.allgather(cells))
    h.update(np.ascontiguousarray(cells[np.lexsort(cells.T[::-1])]).tobytes())
    return h.hexdigest()[:20]


def global_state(solver) -> dict:
    """:meth:`EPSolver.get_state` with every field gathered into the input node order (all nodes, every rank)."""
    _, gather = _nodes(solver)
    state = solver.get_state()
    for name in ("u_s", "v_s", "u_i", "v_i"):
        state[name] = gather(state[name])
    return state


def set_global_state(solver, state) -> None:
    """Restore a :func:`global_state` dict (fields in the input node order) on this rank's nodes."""
    perm, gather = _nodes(solver)
    local = dict(state)
    for name in ("u_s", "v_s", "u_i", "v_i"):
        arr = np.asarray(state[name], dtype=float)
        if arr.shape != (gather.n,):
            raise ValueError(f"state field {name} has shape {arr.shape}, expected ({gather.n},) nodes")
        local[name] = arr[perm[: solver.n_nodes]]
    solver.set_state(local)


def state_key(solver, t_warmup: float) -> str:
    """Cache key of the warm-up state of ``solver`` (mesh/patch fingerprint + dynamics parameters + t_warmup)."""
    from colontwin.ep.schemes import SCHEME_REVISION

    params = {k: v for k, v in solver.params.as_dict().items() if k not in _NOT_IN_KEY}
    key = {"mesh": solver.fingerprint(), "params": params, "t_warmup": float(t_warmup), "length": solver.length,
           "axis": solver.axis, "integrator": SCHEME_REVISION[params["scheme"]]}
    blob = json.dumps(key, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def entrained_state(solver, t_warmup: float = 550.0, cache_dir: str | os.PathLike | None = None,
                    use_cache: bool = True) -> dict:
    """State after running ``solver``'s EP alone from rest for ``t_warmup`` s (default: the paper's 550 s).

    Looks in ``cache_dir`` (default :func:`default_cache_dir`) first; otherwise runs the warm-up
    on ``solver`` (its current state is restored afterwards) and stores the result. The returned dict is a
    :meth:`EPSolver.get_state` with ``t = t_warmup``.
    """
    if solver.source is not None:
        raise ValueError("entrained_state: the warm-up is EP alone; build the solver without a source")
    t_warmup = float(t_warmup)
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache / f"ep_entrained_{state_key(solver, t_warmup)}.npz"
    from colontwin.mpi import root_first

    if use_cache and root_first(solver.comm, path.exists):  # rank 0 decides: the same branch on every rank
        state = type(solver).read_state(path)
        if state.pop("meta")["fingerprint"] == solver.fingerprint():
            log.info("EP warm-up of %g s: cached state %s", t_warmup, path.name)
            saved = solver.get_state()
            set_global_state(solver, state)
            state = solver.get_state()
            solver.set_state(saved)
            return state
    log.info("EP warm-up: %g s of EP alone from rest (cached afterwards in %s)", t_warmup, cache)
    saved = solver.get_state()
    solver.reset()
    solver.advance(t_warmup)
    state = solver.get_state()
    if use_cache:
        root_first(solver.comm, lambda: cache.mkdir(parents=True, exist_ok=True))
        tmp = path.with_name(path.stem + f".tmp{os.getpid()}.npz")
        solver.save(tmp)
        root_first(solver.comm, lambda: os.replace(tmp, path))
    solver.set_state(saved)
    return state
