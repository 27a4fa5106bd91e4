"""A sweep's runs submitted to Dask, the manifest kept as they finish, the report at the end.

:func:`start` plans and validates every run (:mod:`colontwin.sweep.grid`) before it writes or submits anything,
then creates the sweep folder's manifest; :func:`resume` reads it back and runs what did not complete. Both hand the
runs to :func:`execute`: one Dask task per run (:func:`colontwin.sweep.task.run_task`), a progress bar over the
runs, the manifest rewritten as each is submitted and finishes, and ``sweep.md`` at the end
(:mod:`colontwin.sweep.report`). A failed run is reported and the others go on.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from pathlib import Path

from colontwin.sweep import grid, task
from colontwin.sweep.cluster import Cluster, ClusterOptions
from colontwin.sweep.errors import SweepError
from colontwin.sweep.manifest import NAME, Manifest

log = logging.getLogger(__name__)


def start(folder: str | Path, scene_args: list[str], axes: list[str], sets: list[str], *, preset: str, driver: str,
          opts: ClusterOptions, progress: bool = True, fmu_seed: str | None = None) -> tuple[Manifest, list]:
    """Plan, validate and run a new sweep into ``folder``; (manifest, results of this session)."""
    opts.check()
    specs = grid.plan(scene_args, axes, sets)
    if opts.ranks > 1:
        grid.check_ranks(specs, driver, opts.ranks, preset)
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise SweepError(f"--out {folder}: exists and is not a folder")
    if (folder / NAME).exists():
        raise SweepError(f"--out {folder}: holds a sweep already; continue it with colontwin sweep --resume {folder}, "
                         "or give another --out")
    busy = [s.name for s in specs if (folder / s.name).exists()]
    if busy:
        raise SweepError(f"--out {folder}: {busy[0]}/ exists already; give another --out")
    settings = {"scenes": list(scene_args), "grid": [[a.key, list(a.texts)] for a in map(grid.parse_axis, axes)],
                "sets": list(sets), "preset": preset, "driver": driver, "ranks": opts.ranks, "fmu_seed": fmu_seed,
                "command": " ".join(sys.argv[1:])}
    manifest = Manifest.create(folder, settings, specs)
    return manifest, execute(manifest, opts, progress)


def resume(folder: str | Path, opts: ClusterOptions, progress: bool = True) -> tuple[Manifest, list]:
    """Continue the sweep in ``folder``: its runs that did not complete, from their checkpoints where they have one."""
    manifest = Manifest.load(folder)
    for spec in manifest.specs():  # the scene files may have changed since: check again before submitting
        grid.validate(spec)
    opts = ClusterOptions(**{**opts.__dict__, "ranks": manifest.settings["ranks"]})
    opts.check()
    if opts.ranks > 1:
        grid.check_ranks(manifest.specs(), manifest.settings["driver"], opts.ranks, manifest.settings["preset"])
    return manifest, execute(manifest, opts, progress)


def _args(settings: dict, spec: grid.RunSpec) -> list[str]:
    out = ["--preset", settings["preset"], "--driver", settings["driver"]]
    for text in spec.sets:
        out += ["--set", text]
    return out


def _outcome(fut, spec: grid.RunSpec, folder: Path) -> task.Result:
    """The result of a run's future (a task that raised, or a run lost with its worker too often: failed), logged."""
    from distributed.scheduler import KilledWorker

    try:
        res = fut.result()
    except KilledWorker as exc:
        res = task.Result(spec.name, "failed", -1, float("nan"), task.attempts(folder / spec.name),
                          f"lost with its worker {exc.allowed_failures + 1} time(s) (Dask KilledWorker)")
    except Exception as exc:  # noqa: BLE001 - the task itself failed; the sweep goes on
        res = task.Result(spec.name, "failed", -1, float("nan"), task.attempts(folder / spec.name),
                          f"{type(exc).__name__}: {exc}")
    if res.status == "completed":
        log.info("%s: completed in %.1f s%s", res.name, res.wall_s,
                 f" (attempt {res.attempts})" if res.attempts > 1 else "")
    else:
        log.warning("%s: failed (exit %d): %s; see %s", res.name, res.returncode, res.error,
                    folder / res.name / "run.log")
    return res


def _run_all(cluster: Cluster, manifest: Manifest, todo: list[grid.RunSpec]):
    """Submit the runs, never more than the workers can start now (:meth:`Cluster.slots`: a run waiting behind
    another on a worker would count as lost with it); yield each result as it comes, the manifest updated."""
    from distributed import wait

    folder, settings = manifest.folder, manifest.settings
    waiting, running = list(todo), {}
    while waiting or running:
        while waiting and len(running) < cluster.slots():
            spec = waiting.pop(0)
            fut = cluster.submit(task.run_task, spec.name, str(folder / spec.name), spec.scene, _args(settings, spec),
                                 cluster.opts.ranks, settings.get("fmu_seed"), key=f"run-{spec.name}")
            running[fut] = spec
            manifest.update(spec.name, status="submitted")
        try:
            done = wait(list(running), timeout=2.0, return_when="FIRST_COMPLETED").done
        except TimeoutError:  # look again how many runs the workers hold (batch jobs start late)
            continue
        for fut in done:
            res = _outcome(fut, running.pop(fut), folder)
            fut.release()
            manifest.update(res.name, status=res.status, attempts=res.attempts, wall_s=res.wall_s,
                            returncode=res.returncode, error=res.error)
            yield res


def execute(manifest: Manifest, opts: ClusterOptions, progress: bool) -> list[task.Result]:
    """Run the manifest's runs that are not completed; rewrite the manifest and ``sweep.md``; this session's
    results in the manifest's order."""
    from tqdm import tqdm
    from tqdm.contrib.logging import logging_redirect_tqdm

    from colontwin.sweep.report import write_report

    folder, settings = manifest.folder, manifest.settings
    todo = [s for s in manifest.specs() if manifest.runs[s.name]["status"] != "completed"]
    n_done = len(manifest.runs) - len(todo)
    log.info("sweep of %d run(s)%s; outputs in %s/", len(todo),
             f" ({n_done} completed before, skipped)" if n_done else "", folder)
    t0 = time.perf_counter()
    results: dict[str, task.Result] = {}
    where = "nothing to run"
    if todo:
        with Cluster(opts, len(todo)) as cluster:
            where = f"Dask {cluster.where}"
            quiet = contextlib.nullcontext()
            with tqdm(total=len(todo), unit="run", desc="sweep", disable=not progress, file=sys.stderr) as bar, \
                    logging_redirect_tqdm([logging.getLogger("colontwin")]) if progress else quiet:
                for res in _run_all(cluster, manifest, todo):
                    results[res.name] = res
                    bar.update(1)
    summaries = {n: task.read_summary(folder / n) for n in manifest.runs}
    write_report(folder, settings, manifest.runs, summaries, time.perf_counter() - t0, where)
    return [results[s.name] for s in todo]
