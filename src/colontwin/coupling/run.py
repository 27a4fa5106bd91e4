"""One run pipeline for every run through the loop, coupled or EP alone: plan -> system (components) -> backend ->
loop -> recorder -> summary.

A :class:`Plan` says what differs between runs: the metadata, the components on the chosen backend
(:meth:`Plan.build`, a :class:`System`), the recorder, the strongly coupled group, what is recorded after each
communication step. :func:`run_plan` is the skeleton they share: ``summary.json`` (a failure during the set-up
writes one that says so, before any step), the checkpointer, the recorder's life cycle (every failure after the
set-up ends the recording as 'failed' with the error, everything recorded so far stays on disk), the timings
(``setup_s``), closing the components and whatever the plan opened on every path. The recorder is a
:class:`~colontwin.coupling.recorder.RunRecord` (the loop's stats, ``checkpoint_state``, ``finish``). Implementations:
:class:`colontwin.coupling.scene.TwinPlan` (the coupled twin) and :class:`colontwin.coupling.ep_scene.EPPlan`
(ColonEP alone).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol

from colontwin.coupling.loop import CoupledLoop, Link, StrongGroup
from colontwin.coupling.recorder import RunRecord


@dataclass
class System:
    """The components of a run in stepping order, their ``links``, ``close`` (frees them all), and what the plan
    reads off the tube: its ``length``, ``inner_radius``, ``wall_thickness`` (cm), the mesh file ``msh``."""

    components: list
    links: list[Link]
    close: Callable[[], None]
    length: float
    inner_radius: float | None = None
    wall_thickness: float | None = None
    msh: Path | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def closing(components: list) -> Callable[[], None]:
    """``close`` of in-process components: closes each (the FMI backend's system has its own)."""

    def close() -> None:
        for comp in components:
            comp.close()

    return close


class Plan(Protocol):
    """What one kind of run contributes to :func:`run_plan`; ``meta`` is the start of its summary, ``label`` the
    progress line's name."""

    meta: dict[str, Any]
    label: str

    def build(self) -> System:
        """The components on the run's backend (adds what it learns, e.g. the FMUs' paths, to ``meta``)."""

    def recorder(self, system: System, resume: dict[str, Any] | None) -> RunRecord:
        """The recorder, continuing ``resume`` (a recorder state of a checkpoint) when given."""

    def open(self, system: System) -> list:
        """Writers the run keeps open beside the recorder (each with ``close``), closed however the run ends."""

    def strong(self, system: System) -> StrongGroup | None:
        """The loop's strongly coupled group, if any."""

    def started(self, loop: CoupledLoop, rec: RunRecord) -> None:
        """What to record after the loop's start of a new (not resumed) run."""

    def on_step(self, loop: CoupledLoop, rec: RunRecord, opened: list) -> Callable[[float, float], None]:
        """What to record after each communication step (t, H in s)."""


def run_plan(plan: Plan, out_dir: str | Path, *, checkpoint_every: int, run_info: dict[str, Any], t_end: float,
             H: float, max_halvings: int, resume=None, comm=None, progress: bool = True) -> dict:
    """Run ``plan`` to ``t_end`` (s) in communication steps ``H`` (s, halved at most ``max_halvings`` times) into
    ``out_dir``: a checkpoint every ``checkpoint_every`` steps (``run_info`` says how to resume it), from
    ``resume`` (a :class:`~colontwin.coupling.checkpoint.Checkpoint`) if given, on the ranks of ``comm`` (rank 0
    writes; None: one process). Returns the final summary; on failure the summary says what failed and the error
    propagates."""
    from colontwin.coupling.checkpoint import Checkpointer

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    root = comm is None or comm.rank == 0
    t_setup = time.perf_counter()
    meta = plan.meta
    if resume is not None:
        meta["resumed_from"] = {"checkpoint": resume.path.name, "step": resume.step, "t_s": resume.t}
    checkpoints = Checkpointer(out_dir, checkpoint_every, run_info, step=0 if resume is None else resume.step,
                               comm=comm)
    try:
        system = plan.build()
    except Exception as exc:  # nothing lost on failure: the summary says what failed, before any step
        if root and resume is None:  # (a resumed run keeps the summary it had)
            failed = {**meta, "status": "failed", "error": f"{type(exc).__name__}: {exc}", "rows": 0,
                      "failed_during": "setup", "setup_s": time.perf_counter() - t_setup}
            (out_dir / "summary.json").write_text(json.dumps(failed, indent=2, default=str) + "\n")
        raise
    try:
        rec = plan.recorder(system, None if resume is None else resume.recorder_state())
    except BaseException:
        system.close()
        raise
    rec.add_time("setup_s", time.perf_counter() - t_setup)
    opened: list = []
    try:
        opened = plan.open(system)
        loop = CoupledLoop(system.components, system.links, max_halvings=max_halvings, stats=rec,
                           strong=plan.strong(system))
        # a new run starts from the components' consistent initial state (the wall in equilibrium with the warmed-up
        # EP, the lumen at rest in it); a resumed run takes its states from the checkpoint instead
        loop.initialize(exchange=resume is None)
        if resume is not None:
            resume.restore(loop)
        else:
            plan.started(loop, rec)
        on_step = checkpoints.wrap(plan.on_step(loop, rec, opened), loop, rec)
        loop.run(t_end, H, on_step, progress=plan.label if progress and root else None)
    except BaseException as exc:
        rec.finish("failed", f"{type(exc).__name__}: {exc}")
        raise
    finally:
        for writer in opened:
            writer.close()
        system.close()
    return rec.finish("completed")


__all__ = ["Plan", "System", "closing", "run_plan"]
