"""The in-process backend of the loop: block components (:class:`colontwin.fmi.component.BlockComponent`) driven
directly, without FMI. The same components are what the FMUs wrap, so both backends run the same code; this one
is the reference for the FMI master's overhead and for tests."""

from __future__ import annotations

from typing import Any

import numpy as np

from colontwin.coupling.loop import StepFailed
from colontwin.fmi.component import BlockComponent
from colontwin.fmi.state import copy_tree, dumps, loads


class ComponentStepper:
    """A :class:`~colontwin.coupling.loop.Stepper` over a block component named ``name``."""

    def __init__(self, name: str, component: BlockComponent, label: str | None = None):
        self.name = name
        self.label = label or name
        self.component = component

    def exit_initialization(self) -> None:
        try:
            self.component.initialize()
        except Exception as exc:  # noqa: BLE001 - as the FMU reports a failed exitInitializationMode
            raise RuntimeError(f"{self.name}: initialization failed: {type(exc).__name__}: {exc}") from exc

    def do_step(self, t: float, H: float) -> None:
        try:
            self.component.step(t, H)
        except Exception as exc:  # noqa: BLE001 - any solver failure is a failed step, rolled back by the loop
            raise StepFailed(f"{self.name}: step t = {t:.9g} s, h = {H:.6g} s failed: {type(exc).__name__}: "
                             f"{exc}") from exc

    def get_block(self, name: str) -> np.ndarray:
        return self.component.blocks[name].copy()

    def set_block(self, name: str, values: np.ndarray) -> None:
        self.component.blocks[name][:] = values

    def get_scalar(self, name: str) -> Any:
        return self.component.scalars[name]

    def save_state(self) -> dict:
        return {"blocks": copy_tree(self.component.blocks), "scalars": dict(self.component.scalars),
                "solver": copy_tree(self.component.get_state())}

    def restore_state(self, state: dict) -> None:
        for name, values in state["blocks"].items():
            self.component.blocks[name][:] = values
        self.component.scalars.update(state["scalars"])
        self.component.set_state(copy_tree(state["solver"]))

    def free_state(self, state: dict) -> None:
        pass

    def dump_state(self) -> bytes:
        """The checkpoint's state as bytes (the FMUs' serialized form, :func:`colontwin.fmi.state.dumps`: no
        pickle): the blocks, scalars and the partition-independent solver state
        (:func:`colontwin.twin.global_state.global_state`: restored on any number of MPI ranks; collective)."""
        from colontwin.twin.global_state import global_state

        return dumps({"blocks": copy_tree(self.component.blocks), "scalars": dict(self.component.scalars),
                      "global": global_state(self.component)})

    def load_state(self, data: bytes) -> None:
        """Restore :meth:`dump_state` bytes on this partition (collective); a state of the older local form
        (``solver``: one process's arrays) only on one process."""
        from colontwin.twin.global_state import comp_size, set_global_state

        state = loads(data)
        if "global" not in state:
            if comp_size(self.component) > 1:
                raise ValueError("the checkpoint holds one process's local state (written before checkpoints "
                                 "were partition-independent): resume it on one process")
            self.restore_state(state)
            return
        for name, values in state["blocks"].items():
            self.component.blocks[name][:] = values
        self.component.scalars.update(state["scalars"])
        set_global_state(self.component, state["global"])

    def close(self) -> None:
        self.component.close()
