"""``colontwin run --resume OUT``: a run continued from its newest intact checkpoint (:mod:`.checkpoint`)."""

from __future__ import annotations

import logging
from pathlib import Path

from colontwin.coupling.checkpoint import Checkpoint, latest, scene_of

_log = logging.getLogger(__name__)


def resume_run(out_dir: str | Path, checkpoint: Checkpoint | None = None, *, progress: bool = True,
               log: bool = False, fmu_dir: str | Path | None = None,
               fmus: dict[str, str | Path] | None = None, t_end: float | None = None) -> dict:
    """Continue the run in ``out_dir`` from ``checkpoint`` (default: its newest intact one, :func:`latest`) to its
    t_end, or to ``t_end`` (s) if given (longer or shorter than the run's, beyond the checkpoint: ValueError
    otherwise), with its scene, overrides, preset and driver; returns the summary as
    :func:`colontwin.coupling.run_scene` does."""
    from colontwin.coupling.scene import run_scene

    ckpt = latest(out_dir) if checkpoint is None else checkpoint
    run = ckpt.run
    scene = scene_of(ckpt, out_dir)
    t_end = float(run["t_end"]) if t_end is None else float(t_end)
    if t_end <= ckpt.t + 1e-9 * max(1.0, abs(ckpt.t)):
        raise ValueError(f"t_end = {t_end:g} s is not beyond the checkpoint {ckpt.path.name} at t = {ckpt.t:g} s")
    _log.info("resuming %s from %s (step %d, t = %g s of %g s)", scene.name, ckpt.path, ckpt.step, ckpt.t, t_end)
    return run_scene(scene, out_dir, run["preset"], driver=run["driver"], t_end=t_end, progress=progress,
                     log=log, fields=run["fields"], fmu_dir=fmu_dir, fmus=fmus, resume=ckpt)
