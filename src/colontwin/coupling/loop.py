"""Algorithm 1, written once: the staggered (Gauss-Seidel) co-simulation loop over any number of components.

**Start** (:meth:`CoupledLoop.initialize`, once, before the first step; FMI: the initialization mode): the
components leave their initialization in their order; before a component does, each of its input blocks linked to
a component before it receives that component's start value (so a quasi-static component enters the first step in
equilibrium with the others' start state, not from its rest state); inputs from later components keep their start
values. A resumed run initializes without this exchange (its states come from the checkpoint next). Timing:
``initialization_s``.

Per communication step H:

1. every component's state is saved (for a rollback);
2. the components step in their order; before a component steps, each of its input blocks receives the current
   value of the output block connected to it (so an input from a component earlier in the order is of step n + 1,
   one from a later component, e.g. mechanics' displacement back to EP, of step n: Algorithm 1);
3. ``on_step(t + H, H)`` records what the caller wants (the HRM rows, counters, fields).

A step in which any component fails is rolled back (every state restored) and retried with H/2, at most
``max_halvings`` times; then :class:`CouplingError` carries the components' reasons. Timings (``<label>_s`` per
component, ``exchange_s``, ``state_s``) and counters (``rollbacks``) go to ``stats``.

**Strongly coupled group** (``strong=``, :class:`StrongGroup`): consecutive components closed by a backward link
(e.g. the lumen's pressure back to the wall) are iterated to a fixed point within the step instead of staggered.
With x the value of the closing link (its destination's input), one evaluation x -> H(x) restores the members to
the start of the step (from the second evaluation on), sets their inputs (x on the closing link), steps them in
order and reads H(x) at the link's source; an accelerator (:mod:`.acceleration`: IQN-ILS, Aitken or plain
relaxation) proposes the next x from the start value (the source's value of the last step) until
||H(x) - x|| <= max(atol, tol ||H(x)||). A group that does not converge within its accelerator's ``max_iter``, or
diverges (non-finite or growing residual), fails the step like a failing component: rollback and H/2. Counters:
``coupling_iterations`` (evaluations of accepted steps), ``coupling_steps``, ``coupling_iterations_max``,
``coupling_failures``; ``stats.coupling_history`` lists (t, H, iterations) of the accepted steps.

The loop knows nothing of FMI or of the colon: a backend (:mod:`.fmpy_backend`, :mod:`.inprocess`) provides the
components as objects with the :class:`Stepper` methods.
"""

from __future__ import annotations

import logging
import time
from collections import defaultdict
from dataclasses import dataclass
from typing import Any, Callable, Protocol, Sequence

import numpy as np

from colontwin.coupling.acceleration import NotConverged

log = logging.getLogger(__name__)


class StepFailed(RuntimeError):
    """A component could not complete a step (its state is then undefined until restored)."""


class CouplingError(RuntimeError):
    """A communication step could not be completed, even after rollback and step halving."""


class Stepper(Protocol):
    """What the loop needs of a component; ``label`` names its timing (``<label>_s``)."""

    name: str
    label: str

    def exit_initialization(self) -> None: ...                 # the start state for the inputs set so far
    def do_step(self, t: float, H: float) -> None: ...          # raises StepFailed
    def get_block(self, name: str) -> np.ndarray: ...
    def set_block(self, name: str, values: np.ndarray) -> None: ...
    def get_scalar(self, name: str) -> Any: ...
    def save_state(self) -> Any: ...
    def restore_state(self, state: Any) -> None: ...
    def free_state(self, state: Any) -> None: ...


@dataclass(frozen=True)
class Link:
    """Output block ``src.src_block`` feeds input block ``dst.dst_block`` (same size)."""

    src: str
    src_block: str
    dst: str
    dst_block: str


@dataclass(frozen=True)
class StrongGroup:
    """Components iterated to a fixed point per communication step (see the module docstring).

    ``members``: names, consecutive in the stepping order; ``link``: the backward link from a later member to an
    earlier one whose value is the iterate; ``accelerator``: a factory (called once per loop, so an accelerator may
    keep information across steps) of an object with the :class:`~colontwin.coupling.acceleration.Relaxation`
    interface (``start``, ``update``, ``converged``, ``iterations``); ``describe(H, reason)``: the text of a failed
    iteration (what to change, the documented limit), default the accelerator's reason."""

    members: tuple[str, ...]
    link: Link
    accelerator: Callable[[], Any]
    describe: Callable[[float, str], str] | None = None


class Stats:
    """Accumulated wall times (s) and counters of a run."""

    def __init__(self):
        self.timings: dict[str, float] = defaultdict(float)
        self.steps: dict[str, int] = defaultdict(int)
        self.coupling_history: list[tuple[float, float, int]] = []

    def add_time(self, key: str, seconds: float) -> None:
        self.timings[key] += seconds

    def count(self, key: str, n: int = 1) -> None:
        self.steps[key] += n


class CoupledLoop:
    """The components (in stepping order) and their links; :meth:`run` advances them to ``t_end``."""

    def __init__(self, components: Sequence[Stepper], links: Sequence[Link], *, max_halvings: int = 2,
                 stats: Stats | None = None, strong: StrongGroup | None = None):
        self.components = list(components)
        self.by_name = {c.name: c for c in self.components}
        if len(self.by_name) != len(self.components):
            raise ValueError("component names must be unique")
        for link in links:
            for name in (link.src, link.dst):
                if name not in self.by_name:
                    raise ValueError(f"link {link} names an unknown component {name!r}")
        self.inputs = {c.name: [lk for lk in links if lk.dst == c.name] for c in self.components}
        self.max_halvings = int(max_halvings)
        self.stats = stats if stats is not None else Stats()
        self.t = 0.0
        self.initialized = False
        self.strong = strong
        self._accelerator = None
        if strong is not None:
            names = [c.name for c in self.components]
            members = list(strong.members)
            if len(members) < 2 or any(m not in self.by_name for m in members):
                raise ValueError(f"strong group {members}: needs two or more of the components {names}")
            first = names.index(members[0])
            if names[first:first + len(members)] != members:
                raise ValueError(f"strong group {members} must be consecutive in the stepping order {names}")
            lk = strong.link
            if lk.src not in members or lk.dst not in members or members.index(lk.src) <= members.index(lk.dst):
                raise ValueError(f"strong group link {lk} must run backwards between two members of {members}")
            self._accelerator = strong.accelerator()

    def initialize(self, exchange: bool = True) -> None:
        """Leave the initialization of every component in the stepping order (see the module docstring), each after
        its inputs from the components before it were set to their start values (``exchange=False``: not set, e.g.
        a resumed run, whose states are restored next). Once; a run that was not initialized is at its first step.
        :class:`CouplingError` with the component's reason when a component cannot start."""
        if self.initialized:
            return
        t0 = time.perf_counter()
        done: set[str] = set()
        for comp in self.components:
            if exchange:
                for lk in self.inputs[comp.name]:
                    if lk.src in done:
                        comp.set_block(lk.dst_block, self.by_name[lk.src].get_block(lk.src_block))
            try:
                comp.exit_initialization()
            except RuntimeError as exc:  # the component's start state: no rollback, nothing to halve
                raise CouplingError(f"the start at t = {self.t:.4g} s failed: {exc}") from exc
            done.add(comp.name)
        self.initialized = True
        self.stats.add_time("initialization_s", time.perf_counter() - t0)

    def _step_component(self, comp: Stepper, t: float, H: float, iterate: np.ndarray | None = None) -> None:
        """Inputs from the links (the strong link's destination takes ``iterate`` instead), then the step."""
        t0 = time.perf_counter()
        for lk in self.inputs[comp.name]:
            if iterate is not None and lk == self.strong.link:
                comp.set_block(lk.dst_block, iterate)
            else:
                comp.set_block(lk.dst_block, self.by_name[lk.src].get_block(lk.src_block))
        t1 = time.perf_counter()
        self.stats.add_time("exchange_s", t1 - t0)
        try:
            comp.do_step(t, H)
        finally:  # a failed step's time counts too
            self.stats.add_time(f"{comp.label}_s", time.perf_counter() - t1)

    def _attempt(self, t: float, H: float, states: dict[str, Any]) -> None:
        k = 0
        while k < len(self.components):
            comp = self.components[k]
            if self.strong is not None and comp.name == self.strong.members[0]:
                self._iterate(t, H, states)
                k += len(self.strong.members)
                continue
            self._step_component(comp, t, H)
            k += 1

    def _iterate(self, t: float, H: float, states: dict[str, Any]) -> None:
        """The strong group's fixed point for the step from t (s) by H (s); ``states``: the start-of-step states."""
        group, acc = self.strong, self._accelerator
        members = [self.by_name[name] for name in group.members]
        src = self.by_name[group.link.src]
        x = acc.start(src.get_block(group.link.src_block))
        while True:
            if acc.iterations:  # back to the start of the step (the first evaluation starts there)
                t0 = time.perf_counter()
                for comp in members:
                    comp.restore_state(states[comp.name])
                self.stats.add_time("state_s", time.perf_counter() - t0)
            for comp in members:
                try:
                    self._step_component(comp, t, H, iterate=x)
                except StepFailed as exc:
                    if not acc.iterations:  # the step's start value: a failure of the component itself
                        raise
                    self.stats.count("coupling_failures")
                    reason = f"iteration {acc.iterations + 1}: {exc}"
                    raise StepFailed(group.describe(H, reason) if group.describe is not None else reason) from exc
            hx = src.get_block(group.link.src_block)
            try:
                x = acc.update(x, hx)
            except NotConverged as exc:
                self.stats.count("coupling_failures")
                reason = str(exc)
                raise StepFailed(group.describe(H, reason) if group.describe is not None else reason) from exc
            if acc.converged:
                break
        n = int(acc.iterations)
        self.stats.count("coupling_iterations", n)
        self.stats.count("coupling_steps")
        self.stats.steps["coupling_iterations_max"] = max(self.stats.steps["coupling_iterations_max"], n)
        self.stats.coupling_history.append((t + H, H, n))
        log.debug("strong group %s: %d iteration(s) at t = %.4g s (H = %.4g s)", group.members, n, t + H, H)

    def step(self, H: float) -> float:
        """One communication step from ``self.t`` (halved on failure); returns the step taken (s)."""
        self.initialize()
        for halving in range(self.max_halvings + 1):
            t0 = time.perf_counter()
            states = {c.name: c.save_state() for c in self.components}
            self.stats.add_time("state_s", time.perf_counter() - t0)
            try:
                self._attempt(self.t, H, states)
            except StepFailed as exc:
                for comp in self.components:
                    comp.restore_state(states[comp.name])
                    comp.free_state(states[comp.name])
                self.stats.count("rollbacks")
                if halving == self.max_halvings:
                    raise CouplingError(f"step at t = {self.t:.4g} s failed after {halving} halvings of H: "
                                        f"{exc}") from exc
                log.warning("step at t = %.4g s with H = %.4g s failed (%s); retrying with H/2", self.t, H, exc)
                H /= 2
                continue
            t0 = time.perf_counter()
            for comp in self.components:
                comp.free_state(states[comp.name])
            self.stats.add_time("state_s", time.perf_counter() - t0)
            self.t += H
            return H
        raise AssertionError("unreachable")

    def run(self, t_end: float, H: float, on_step: Callable[[float, float], None] | None = None,
            progress: str | None = None) -> None:
        """Advance to ``t_end`` (s) in steps of ``H`` (the last one shortened to land on t_end); ``on_step(t, H)``
        after each; ``progress``: the description of a progress bar (None: no bar)."""
        from tqdm import tqdm

        bar = tqdm(total=t_end, unit="s", desc=progress, disable=progress is None,
                   bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s sim [{elapsed}<{remaining}]")
        try:
            while self.t < t_end - 1e-9 * H:
                taken = self.step(min(H, t_end - self.t))
                if on_step is not None:
                    on_step(self.t, taken)
                bar.update(taken)
        finally:
            bar.close()
