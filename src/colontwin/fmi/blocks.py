"""Block components: a solver behind named float64 blocks, the one shape both an FMU and the in-process loop drive.

A :class:`BlockComponent` declares its interface as :class:`Block` and :class:`Scalar` items (``interface``), holds
one buffer per block (``blocks[name]``: inputs read from it, outputs written to it in place) and implements
``step(t, H)``, ``get_state``/``set_state`` (copies of the solver's own fields) and ``close``; ``initialize()``
(optional) puts it into the start state consistent with the inputs its host set before the first step (the FMI
initialization mode). The buffers may be
handed in (``buffers=``): an FMU adapter passes the buffers of its FMI field blocks, so nothing is copied between
FMI and the solver. A :class:`ComponentFactory` names a component by picklable data (module, function, keyword
arguments), so that another process (an MPI worker group, :mod:`colontwin.fmi.remote`) can build the same one.

Plain Python and numpy: no FMI here (the FMU over a component is :class:`colontwin.fmi.component.ComponentSlave`).
Nothing here knows the colon.
"""

from __future__ import annotations

import importlib
import sys
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np


@dataclass(frozen=True)
class Block:
    """``name[1..size]`` of float64: ``causality`` 'input' or 'output', ``unit``, ``description``; ``start``: the
    value of every element until one is set (the FMI start value; an input's value when the host sets none)."""

    name: str
    size: int
    causality: str = "output"
    unit: str | None = None
    description: str | None = None
    start: float = 0.0


@dataclass(frozen=True)
class Scalar:
    """A scalar output reported after each step (``kind`` 'real', 'int', 'bool')."""

    name: str
    start: Any
    kind: str = "real"
    description: str | None = None


class BlockComponent(ABC):
    """A solver behind named blocks; see the module docstring."""

    def __init__(self, interface: list[Block | Scalar], buffers: Mapping[str, np.ndarray] | None = None):
        self.interface = list(interface)
        buffers = dict(buffers or {})
        self.blocks: dict[str, np.ndarray] = {}
        self.scalars: dict[str, Any] = {}
        for item in self.interface:
            if isinstance(item, Scalar):
                self.scalars[item.name] = item.start
                continue
            buf = buffers.get(item.name)
            if buf is None:
                buf = np.full(item.size, float(item.start))
            elif buf.shape != (item.size,) or buf.dtype != np.float64:
                raise ValueError(f"buffer of block {item.name!r} must be float64 of shape ({item.size},)")
            self.blocks[item.name] = buf

    @abstractmethod
    def step(self, t: float, H: float) -> None:
        """Advance from ``t`` by ``H`` (s), reading the input blocks and writing the outputs; raise on failure."""

    def initialize(self) -> None:
        """Enter the start time consistent with the current input blocks, without advancing time, and rewrite the
        outputs: called once, after the host set the inputs it has at the start (the outputs of the components
        before this one) and before the first step (FMI: at exitInitializationMode). Default: nothing (the state
        built is the start state)."""

    def get_state(self) -> dict:
        """Copies of the solver's own fields (the blocks are saved by whoever drives the component)."""
        return {}

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state`'s result and rewrite the output blocks from it."""

    def update_params(self, values: Mapping[str, Any]) -> None:
        """Tunable parameters changed between steps."""

    def close(self) -> None:
        """Release solver resources (PETSc objects)."""


@dataclass(frozen=True)
class ComponentFactory:
    """A block component named by picklable data: ``module.function(comm=, buffers=, **kwargs)`` builds it.

    ``comm``: the MPI communicator it runs on (None: serial, in process); ``buffers``: as for
    :class:`BlockComponent`. ``sys_path``: folders a worker process must put on ``sys.path`` to import ``module``."""

    module: str
    function: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    sys_path: tuple[str, ...] = ()

    def build(self, comm=None, buffers: Mapping[str, np.ndarray] | None = None) -> BlockComponent:
        for folder in reversed(self.sys_path):
            if folder not in sys.path:
                sys.path.insert(0, folder)
        try:
            make = getattr(importlib.import_module(self.module), self.function)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"component factory {self.module}.{self.function} not found: {exc}") from exc
        component = make(comm=comm, buffers=buffers, **dict(self.kwargs))
        if not isinstance(component, BlockComponent):
            raise TypeError(f"{self.module}.{self.function} returned {type(component).__name__}, "
                            "not a BlockComponent")
        return component
