"""The twin's components' solver states in a partition-independent form: what a checkpoint holds, so that a run
checkpointed on K MPI ranks resumes on K, on another number of ranks or on one (:mod:`colontwin.coupling.checkpoint`).

``get_state``/``set_state`` of a component are this rank's local arrays (the loop's rollback, in memory, on the same
partition). :func:`global_state` gathers them into global arrays (the same on every rank): the EP's four fields in
the mesh's input node order (as :meth:`colontwin.ep.EPSolver.save`), the mechanics' displacement ``u`` and pressure
``p`` in the :class:`~colontwin.twin.dof_order.DofOrder` of their spaces (P2 or P1 nodes keyed by the input indices
of their entity's vertices) and its last converged input ``u_s`` in the input node order; the lumen (1-D, the same
on every rank) as it is. :func:`set_global_state` takes such a state on any partition of the same mesh. Both are
collective (every rank of the component's mesh, in the same order).
"""

from __future__ import annotations

import numpy as np

_EP_FIELDS = ("u_s", "v_s", "u_i", "v_i")


def _mesh_orders(comp) -> dict:
    """The mechanics' DofOrders (u, p), built once per component (collective)."""
    from colontwin.twin.dof_order import DofOrder

    orders = getattr(comp, "_dof_orders", None)
    if orders is None:
        orders = comp._dof_orders = {"u": DofOrder(comp.mech.V_u), "p": DofOrder(comp.mech.Q)}
    return orders


def global_state(comp) -> dict:
    """The partition-independent solver state of the block component ``comp`` (collective)."""
    from colontwin.twin.components import EPComponent, LumenComponent, MechanicsComponent

    state = comp.get_state()
    if isinstance(comp, EPComponent):
        for name in _EP_FIELDS:
            out = np.zeros(comp.blocks["u_s"].size)  # N nodes
            comp.nodes.gather(state[name], out)
            state[name] = out
        return {"kind": "ep", **state}
    if isinstance(comp, MechanicsComponent):
        orders = _mesh_orders(comp)
        us = np.zeros(comp.blocks["u_s"].size)
        comp.nodes.gather(state["u_s"][: comp.nodes.n_owned], us)
        return {"kind": "mechanics", "u": orders["u"].gather(state["u"]), "p": orders["p"].gather(state["p"]),
                "u_s": us, "p0": state["p0"], "element": state["element"]}
    if isinstance(comp, LumenComponent):
        return {"kind": "lumen", **state}
    if comp_size(comp) == 1:  # a component with no mesh of its own on one process: its local state is global
        return {"kind": "local", **state}
    raise NotImplementedError(f"{type(comp).__name__} has no partition-independent state (K > 1 MPI ranks)")


def set_global_state(comp, state: dict) -> None:
    """Restore a :func:`global_state` dict on this partition (collective)."""
    state = dict(state)
    kind = state.pop("kind")
    if kind == "ep":
        for name in _EP_FIELDS:
            values = np.asarray(state[name], dtype=float)
            if values.shape != comp.blocks["u_s"].shape:
                raise ValueError(f"EP state field {name}: {values.size} nodes, the mesh has {comp.blocks['u_s'].size}")
            state[name] = values[comp.nodes.perm[: comp.nodes.n_owned]]
    elif kind == "mechanics":
        orders = _mesh_orders(comp)
        state["u"], state["p"] = orders["u"].local(state["u"]), orders["p"].local(state["p"])
        us = np.asarray(state["u_s"], dtype=float)
        if us.shape != comp.blocks["u_s"].shape:
            raise ValueError(f"mechanics state u_s: {us.size} nodes, the mesh has {comp.blocks['u_s'].size}")
        state["u_s"] = comp.nodes.local(us)
    comp.set_state(state)


def comp_size(comp) -> int:
    """The number of MPI ranks ``comp`` runs on (1 without a mesh communicator)."""
    for solver in ("ep", "mech"):
        mesh = getattr(getattr(comp, solver, None), "mesh", None)
        if mesh is not None:
            return mesh.comm.size
    return 1
