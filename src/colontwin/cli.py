"""``colontwin`` command line: ``check``, ``mesh``, ``scenes``, ``run`` (``--resume``), ``sweep``, ``compare``.

Only argument parsing, dispatch and the exit status live here; each command's work is in the module it names.
Bad input (a missing scene, a bad key or value, run settings that cannot work) is one line
``colontwin: error: ...`` on stderr and exit status 2, found before anything is built; a run that fails once started
is ``colontwin: run failed: ...`` and exit status 1. ``--debug`` adds the traceback. Progress and diagnostics go
through :mod:`logging` (``-v``: debug, ``-q``: warnings only), the command's result to stdout.
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback
from pathlib import Path

from colontwin.cli_parser import build_parser

log = logging.getLogger("colontwin.cli")  # not __name__: "__main__" under python -m


class UsageError(Exception):
    """Bad command-line input found by the CLI itself (exit status 2)."""


class RunFailed(Exception):
    """A run that started and failed (exit status 1); ``out`` is the output folder."""

    def __init__(self, exc: BaseException, out: Path):
        self.out = out
        kept = any(out.iterdir()) if out.is_dir() else False
        where = f"outputs so far in {out}/" if kept else f"no outputs written in {out}/"
        super().__init__(f"{self._why(exc)}; {where}" if self._why(exc) else where)

    @staticmethod
    def _why(exc: BaseException) -> str:
        return str(exc) if isinstance(exc, RuntimeError) and str(exc) else f"{type(exc).__name__}: {exc}"


class RunInterrupted(RunFailed):
    """Ctrl-C during a run (exit status 130)."""

    @staticmethod
    def _why(exc: BaseException) -> str:
        return ""


def _check(args: argparse.Namespace) -> int:
    """Prove the stack (:func:`colontwin.check.prove_stack`): prints versions and one number."""
    from colontwin.check import prove_stack

    line, ok = prove_stack()
    print(line)
    return 0 if ok else 1


def _mesh(args: argparse.Namespace) -> int:
    if args.r_max is not None:
        from colontwin.scenes.schema import check_entry

        check_entry("geometry", "r_max", args.r_max, f"--r-max {args.r_max:g}")
    from colontwin.export import mesh_command

    return mesh_command(args) or 0


def _load(args: argparse.Namespace):
    """The scene of ``args.scene`` with the ``--set`` overrides (and shorthands) in command-line order."""
    from colontwin import scenes

    overrides = [scenes.parse_set(text, where) for text, where in args.sets]
    scene = scenes.load(args.scene, overrides)
    for o in overrides:
        log.debug("%s: %s.%s = %r", o.where, o.section, o.key, scene.section(o.section).values[o.key])
    return scene


def _scenes(args: argparse.Namespace) -> int:
    from colontwin import scenes

    if args.scene is None:
        if args.sets:
            raise UsageError("--set needs a scene: colontwin scenes NAME --set SECTION.KEY=VALUE")
        cat = scenes.catalogue()
        width = max(map(len, cat), default=0)
        for name, desc in cat.items():
            print(f"{name:{width}s}  {desc}")
        return 0
    print(scenes.describe(_load(args)), end="")
    return 0


def _resume(args: argparse.Namespace):
    """The run of ``--resume DIR`` from its newest intact checkpoint: (name, folder, summary)."""
    t_ends = [text for text, where in args.sets or [] if where.startswith("--t-end ")]
    if args.scene is not None or len(t_ends) != len(args.sets or []) or args.out is not None:
        raise UsageError("--resume DIR continues the run in DIR with the scene and settings it was started with; "
                         "give no SCENE, --set or --out (--t-end T: continue to T instead)")
    t_end = None
    if t_ends:
        try:
            t_end = float(t_ends[-1].split("=", 1)[1])
        except ValueError:
            raise UsageError(f"--t-end {t_ends[-1].split('=', 1)[1]}: not a number") from None
    from colontwin.coupling import checkpoint
    from colontwin.coupling.resume import resume_run
    from colontwin.paths import repo_fmus_dir

    out = Path(args.resume)
    if not out.is_dir():
        raise UsageError(f"--resume {out}: not a folder")
    try:
        ckpt = checkpoint.latest(out)
    except checkpoint.CheckpointError as exc:
        raise UsageError(f"--resume {out}: {exc}") from None
    log.info("%s: resuming from %s (t = %g s of %g s), preset %s, driver %s", ckpt.run["scene"], ckpt.path.name,
             ckpt.t, ckpt.run["t_end"] if t_end is None else t_end, ckpt.run["preset"], ckpt.run["driver"])
    try:
        summary = resume_run(out, ckpt, progress=_progress(args), log=args.log, fmu_dir=repo_fmus_dir(),
                             t_end=t_end)
    except ValueError as exc:
        raise UsageError(f"--resume {out}: {exc}") from None
    except KeyboardInterrupt as exc:
        raise RunInterrupted(exc, out) from None
    except Exception as exc:
        raise RunFailed(exc, out) from exc
    return ckpt.run["scene"], out, summary


def _progress(args: argparse.Namespace) -> bool:
    return not args.no_progress and log.getEffectiveLevel() <= logging.INFO


def _runners() -> dict:
    """The one dispatch table: ``[run] mode`` -> the function that runs such a scene (the twin's modes through
    :func:`colontwin.coupling.run_scene`, each study in process through
    :func:`colontwin.studies.run_study`)."""
    from colontwin import coupling
    from colontwin.scenes import STUDIES
    from colontwin.studies import run_study

    return {"coupled": coupling.run_scene, "ep_only": coupling.run_scene, **dict.fromkeys(STUDIES, run_study)}


def _run(args: argparse.Namespace) -> int:
    if args.resume is not None:
        name, out, summary = _resume(args)
        from colontwin.mpi import launcher_rank

        return _report(name, out, summary) if launcher_rank() == 0 else 0  # MPI: rank 0 reports the result
    if args.scene is None:
        raise UsageError("run needs a SCENE (or --resume DIR)")
    scene = _load(args)  # every check on the scene and its overrides happens here, before anything is built
    preset = "quick" if args.quick else args.preset
    out = Path(args.out or f"out/{scene.name}")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a folder")
    from colontwin.paths import repo_fmus_dir
    from colontwin.scenes import resolve_plan

    plan = resolve_plan(scene, preset)  # an EP mesh that is not built: a scene error (exit 2), before building
    kw = {"preset": preset, "progress": _progress(args), "log": args.log, "fields": args.fields}
    if plan.is_study:
        if args.fields:
            raise UsageError(f"--fields: the {plan.mode} study writes no fields")
        shown = ", ".join(f"{k} = {v}" for k, v in scene.study_settings(preset).items())
        log.info("%s: the %s study (%s), in process (no FMU), preset %s: %s; outputs in %s/", scene.name, plan.mode,
                 scene.study.doc, preset, shown, out)
        kw["driver"] = args.driver  # None or 'direct': in process; 'fmpy': in process with a note
    else:
        driver = args.driver or "fmpy"
        if plan.preset != preset:
            where = scene.origin("ep", "mesh_preset")
            log.info("%s: mechanics.model = 'axisymmetric' has no 3-D mesh of its own: the run's 3-D mesh is the EP's, "
                     "ep.mesh_preset = %r (%s), not %r", scene.name, plan.ep_mesh_preset,
                     "scene file" if where == scene.source else where or "default", preset)
            preset = kw["preset"] = plan.preset
        if driver == "direct" and plan.fmu_ranks > 1:
            raise UsageError(f"run.fmu_ranks = {plan.fmu_ranks} sets the FMUs' worker groups under the FMI master; "
                             "with --driver direct run on K ranks under mpiexec -n K")
        what = "EP alone" if plan.ep_only else "coupled"
        log.info("%s: preset %s, driver %s, %g s %s (H = %g s) after %g s EP warm-up; outputs in %s/", scene.name,
                 preset, driver, plan.t_end, what, plan.H, plan.warmup, out)
        kw.update(driver=driver, t_end=plan.t_end, fmu_dir=repo_fmus_dir())
    try:
        summary = _runners()[plan.mode](scene, str(out), **kw)
    except KeyboardInterrupt as exc:
        raise RunInterrupted(exc, out) from None
    except Exception as exc:
        raise RunFailed(exc, out) from exc
    from colontwin.mpi import launcher_rank

    return _report(scene.name, out, summary) if launcher_rank() == 0 else 0  # MPI: rank 0 reports the result


def _report(name: str, out: Path, summary: dict | None) -> int:
    summary = summary or {}
    peaks = summary.get("peaks", {})
    nan = float("nan")
    if summary.get("study"):
        from colontwin.studies import headline

        print(f"{name}: {headline(summary)}; outputs in {out}/ "
              f"({', '.join(sorted(p.name for p in out.iterdir() if p.suffix in ('.csv', '.png', '.json')))})")
        return 0
    head = (f"{name}: {summary.get('rows', '?')} steps to t = {summary.get('t_recorded_s', '?')} s in "
            f"{summary.get('wall_s', nan):.1f} s")
    if summary.get("mode") == "ep_only":
        e = summary.get("entrainment") or {}
        f, lock = e.get("f_proximal_cpm"), e.get("t_lock_s")
        print(f"{head}; EP alone: proximal ICC {f if f is not None else nan:.3g} cpm, "
              f"{'every z locked to it from t = %.0f s' % lock if lock is not None else 'not locked within the run'};"
              f" outputs in {out}/ (u_s.csv, u_i.csv, frequency.csv, entrainment_*.png, summary.json)")
        return 0
    print(f"{head}; p_i max {peaks.get('p_max_kPa', nan):.3g} kPa at z = {peaks.get('p_max_z_cm', nan):.3g} cm; "
          f"outputs in {out}/ (hrm.csv, hrm.png, traces.png, summary.json)")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from colontwin.compare import CompareError, compare_runs

    try:
        res = compare_runs(args.runs, reading=args.reading, out=args.out, t_min=args.t_min)
    except CompareError as exc:
        raise UsageError(str(exc)) from None
    print(f"compared {len(res['runs'])} run(s) on t in [{res['t_range_s'][0]:g}, {res['t_range_s'][1]:g}] s: "
          f"{args.out}/compare.md, {args.out}/compare.png")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    """A new sweep (every run validated first: exit 2 on any error) or ``--resume DIR``; exit 1 when a run failed."""
    from colontwin import sweep
    from colontwin.paths import repo_fmus_dir

    opts = sweep.ClusterOptions(kind=args.kind, scheduler=args.scheduler, workers=args.workers, cores=args.cores,
                                memory=args.memory, walltime=args.walltime, queue=args.queue, jobs=args.jobs,
                                ranks=args.ranks, retries=args.retries)
    out = Path(args.resume or args.out)
    try:
        if args.resume is not None:
            if args.scenes or args.grid or args.sets:
                raise UsageError("--resume DIR continues the sweep in DIR as it was planned; give no SCENE, --grid "
                                 "or --set")
            manifest, results = sweep.resume(out, opts, progress=_progress(args))
        else:
            if not args.scenes:
                raise UsageError("sweep needs a SCENE (or --resume DIR)")
            seed = str(repo_fmus_dir()) if args.driver == "fmpy" else None
            manifest, results = sweep.start(out, args.scenes, args.grid, [t for t, _ in args.sets],
                                            preset="quick" if args.quick else args.preset, driver=args.driver,
                                            opts=opts, progress=_progress(args), fmu_seed=seed)
    except sweep.SweepError as exc:
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt as exc:
        raise RunInterrupted(exc, out) from None
    for r in results:
        print(f"{r.name}: {r.status} in {r.wall_s:.1f} s" + (f" ({r.error})" if r.error else ""))
    runs = manifest.runs.values()
    print(f"sweep: {sum(r['status'] == 'completed' for r in runs)} of {len(runs)} completed; table in "
          f"{out / 'sweep.md'}")
    return 0 if all(r["status"] == "completed" for r in runs) else 1


class _Formatter(logging.Formatter):
    """``colontwin: message``; warnings and errors say so: ``colontwin: warning: message``."""

    def format(self, record: logging.LogRecord) -> str:
        msg = record.getMessage()
        if record.levelno >= logging.WARNING:
            msg = f"{record.levelname.lower()}: {msg}"
        if record.exc_info:
            msg += "\n" + self.formatException(record.exc_info)
        return f"colontwin: {msg}"


def configure_logging(level: int = logging.INFO) -> None:
    """One stderr handler on the ``colontwin`` logger (replaced, not added, when called again)."""
    root = logging.getLogger("colontwin")
    for h in list(root.handlers):
        if getattr(h, "_colontwin_cli", False):
            root.removeHandler(h)
    handler = logging.StreamHandler(sys.stderr)
    handler._colontwin_cli = True
    handler.setFormatter(_Formatter())
    root.addHandler(handler)
    from colontwin.mpi import launcher_rank

    root.setLevel(level if launcher_rank() == 0 else max(level, logging.WARNING))  # MPI: rank 0 reports progress
    root.propagate = False


def _fail(kind: str, exc: BaseException, debug: bool) -> None:
    if debug:
        traceback.print_exception(exc, file=sys.stderr)
    print(f"colontwin: {kind}: {' '.join(str(exc).split())}", file=sys.stderr)


#: the commands by name (colontwin.cli_parser.build_parser: ``args.command``)
COMMANDS = {"check": _check, "mesh": _mesh, "scenes": _scenes, "run": _run, "compare": _compare, "sweep": _sweep}


def main(argv: list[str] | None = None) -> int:
    from colontwin.scenes import SceneError

    parser = build_parser()
    args = parser.parse_args(argv)  # usage errors: argparse's message and exit status 2
    debug = getattr(args, "debug", False)
    configure_logging(getattr(args, "level", logging.INFO))
    try:
        return int(COMMANDS[args.command](args) or 0)
    except (SceneError, UsageError) as exc:
        _fail("error", exc, debug)
        return 2
    except RunInterrupted as exc:
        _fail("interrupted", exc, False)
        return 130
    except RunFailed as exc:
        _fail("run failed", exc, debug)
        return 1


if __name__ == "__main__":
    sys.exit(main())
