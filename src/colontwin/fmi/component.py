"""ComponentSlave: the generic FMU over one block component (:mod:`colontwin.fmi.blocks`).

:class:`ComponentSlave` registers the component's interface as FMI variables at instantiation and builds the
component at exitInitializationMode (``make_component``, or the adapter's ``component_factory()``) and
initializes it there (``BlockComponent.initialize``) with the inputs the host set in initialization mode. An adapter that
calls :meth:`ComponentSlave.register_ranks` gets the parameters ``ranks`` and ``worker``: with ``ranks = 1`` (the
default) the component runs in process, with ``ranks = K > 1`` (or ``worker = true``) on an MPI worker group of its
own (:class:`colontwin.fmi.remote.RemoteComponent`, a proxy with the same blocks), so the FMI host stays serial.
Nothing here knows the colon. ``Block``, ``Scalar``, ``BlockComponent`` and ``ComponentFactory`` are re-exported
from :mod:`colontwin.fmi.blocks`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from colontwin.fmi.blocks import Block, BlockComponent, ComponentFactory, Scalar
from colontwin.fmi.fields import FieldSlave

__all__ = ["Block", "BlockComponent", "ComponentFactory", "ComponentSlave", "RANKS", "Scalar", "Setting"]


@dataclass(frozen=True)
class Setting:
    """An FMI parameter of the plumbing itself (a :class:`colontwin.fmi.variables.ParameterSpec`)."""

    name: str
    default: Any
    doc: str
    kind: str = "int"
    lo: float | None = None
    hi: float | None = None
    unit: str = "-"
    choices: tuple[str, ...] = ()

    def check(self, value: Any) -> Any:
        if self.kind == "bool":
            return bool(value)
        if self.kind == "real":
            return float(value)
        if isinstance(value, bool) or float(value) != int(value):
            raise ValueError(f"{self.name} must be an integer, got {value!r}")
        value = int(value)
        if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
            raise ValueError(f"{self.name} = {value} is out of range [{self.lo}, {self.hi}]")
        return value


#: The worker-group parameters :meth:`ComponentSlave.register_ranks` declares (group "fmi").
RANKS = {s.name: s for s in (
    Setting("ranks", 1, "MPI ranks of the solver: 1 runs it in the host process, K > 1 in its own worker group "
            "of K ranks (started at exitInitializationMode)", lo=1, hi=4096),
    Setting("worker", False, "run the solver in its own worker group even with ranks = 1", kind="bool"),
)}


class ComponentSlave(FieldSlave):
    """An FMU whose physics is one :class:`BlockComponent`. The adapter implements ``interface()`` (the blocks and
    scalars, known at instantiation) and either ``make_component(buffers)`` (called at exitInitializationMode, when
    the parameters are known) or ``component_factory()`` (the same component as picklable data; then
    :meth:`register_ranks` lets it run on an MPI worker group); everything else is here."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.component: BlockComponent | None = None

    def register_interface(self, interface: list[Block | Scalar]) -> None:
        """Declare the component's blocks and scalars as FMI variables."""
        for item in interface:
            if isinstance(item, Scalar):
                self.register_scalar(item.name, item.start, kind=item.kind, description=item.description)
            else:
                self.register_field(item.name, item.size, causality=item.causality, start=item.start,
                                    unit=item.unit, description=item.description)

    def register_ranks(self) -> None:
        """Declare the parameters ``ranks`` and ``worker`` (:data:`RANKS`); needs :meth:`component_factory`."""
        self.register_parameters(RANKS, group="fmi")

    def component_factory(self) -> ComponentFactory:
        """The component as picklable data (needed for a worker group)."""
        raise NotImplementedError(f"{type(self).__name__} names no component factory")

    def make_component(self, buffers: dict[str, np.ndarray]) -> BlockComponent:
        """Build the component in process on the FMI block buffers ``buffers`` (name -> float64 array)."""
        return self.component_factory().build(buffers=buffers)

    def remote_ranks(self) -> int:
        """Ranks of the worker group to start at setup (0: the component runs in process)."""
        if "ranks" not in self._params:
            return 0
        ranks = int(self.param("ranks"))
        return ranks if ranks > 1 or self.param("worker") else 0

    def setup(self) -> None:
        buffers = {name: block.values for name, block in self.blocks.items()}
        ranks = self.remote_ranks()
        if ranks:
            from colontwin.fmi.remote import RemoteComponent

            self.component = RemoteComponent(self.component_factory(), ranks, buffers=buffers)
        else:
            self.component = self.make_component(buffers)
        self.component.initialize()  # the start state for the inputs the host set in initialization mode
        self.scalars.update(self.component.scalars)

    def step(self, current_time: float, step_size: float) -> None:
        self.component.step(current_time, step_size)
        self.scalars.update(self.component.scalars)

    def parameters_changed(self, names: set[str]) -> None:
        self.component.update_params({n: self.param(n) for n in names})

    def solver_state(self) -> dict:
        return self.component.get_state() if self.component is not None else {}

    def set_solver_state(self, state: dict) -> None:
        if self.component is not None and state:
            self.component.set_state(state)

    def close(self) -> None:
        if self.component is not None:
            self.component.close()
            self.component = None
