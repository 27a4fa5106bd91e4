"""The twin's FMUs for a run plan, built or reused, as one fmpy system from the run's ``ColonTwin.ssp``."""

from __future__ import annotations

from pathlib import Path


def colon_system(plan, scene, out_dir: Path, fmu_dir, fmus, log: bool):
    """The components of the run ``plan`` (a :class:`colontwin.scenes.RunPlan`, resolved from ``scene``) from
    ``fmus`` (paths) or built in ``fmu_dir``, written to ``out_dir/ColonTwin.ssp`` and loaded to stop at the plan's
    t_end; returns (system, {name: FMU path})."""
    from colontwin.coupling.fmpy_backend import load_system
    from colontwin.fmi.build import build_lock
    from colontwin.twin.names import LABELS
    from colontwin.twin.specs import colon_ssp, ensure_fmus

    if fmus is None:
        if fmu_dir is None:
            raise ValueError("the fmpy driver needs fmu_dir (where the adapters and FMUs live) or fmus (paths)")
        with build_lock(fmu_dir):  # built and packed before another run may rebuild them
            fmus = ensure_fmus(plan, scene, fmu_dir)
            ssp = colon_ssp(fmus, Path(out_dir) / "ColonTwin.ssp", plan)
    else:
        ssp = colon_ssp(fmus, Path(out_dir) / "ColonTwin.ssp", plan)
    return load_system(ssp, labels=LABELS, stop_time=plan.t_end, log=log), {k: str(v) for k, v in fmus.items()}
