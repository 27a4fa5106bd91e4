"""The ``colontwin`` command line's parser: the commands, their options, ``--set`` and its shorthands.

The commands run in :mod:`colontwin.cli` (``COMMANDS``, by ``args.command``); nothing here builds or runs anything.
"""

from __future__ import annotations

import argparse
import logging

DESCRIPTION = "colontwin command line: check, mesh, scenes, run (--resume), sweep, compare"

#: --preset: the tetrahedral presets (colontwin.geometry.PRESETS) and the layered mechanics meshes
#: (colontwin.geometry_layered.LAYERED_PRESETS; not imported: the parser loads no dolfinx; tests/test_geometry_layered.py checks)
PRESET_NAMES = ["quick", "default", "fine", "layered_quick", "layered"]


class _Set(argparse.Action):
    """``--set SECTION.KEY=VALUE``, and the shorthands (``--t-end T`` is ``--set run.t_end=T``: ``const``) into one
    list ``(text, where)`` in command-line order, so the last one given wins."""

    def __call__(self, parser, namespace, values, option_string=None):
        items = list(getattr(namespace, self.dest, None) or [])
        if self.const:
            items.append((f"{self.const}={values}", f"{option_string} {values}"))
        else:
            items.append((values, f"--set {values}"))
        setattr(namespace, self.dest, items)


def _common() -> argparse.ArgumentParser:
    """-v/-q/--debug, accepted before and after the command (SUPPRESS: a later parser does not reset them)."""
    c = argparse.ArgumentParser(add_help=False)
    g = c.add_mutually_exclusive_group()
    g.add_argument("-v", "--verbose", dest="level", action="store_const", const=logging.DEBUG,
                   default=argparse.SUPPRESS, help="debug messages")
    g.add_argument("-q", "--quiet", dest="level", action="store_const", const=logging.WARNING,
                   default=argparse.SUPPRESS, help="warnings and errors only (no progress bar)")
    c.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show the traceback of an error")
    return c


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="sets", action=_Set, default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene key (repeatable); VALUE is a TOML scalar: 0.5, true, literal or \"literal\"")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command; ``args.command`` names the one given (``colontwin.cli.COMMANDS`` runs it)."""
    common = _common()
    p = argparse.ArgumentParser(prog="colontwin", description=DESCRIPTION, parents=[common])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("check", parents=[common], help="prove the installed stack works")
    m = sub.add_parser("mesh", parents=[common], help="build the colon mesh and fibres, write them for ParaView")
    m.add_argument("--quick", action="store_true", help="the quick preset (same as --preset quick)")
    m.add_argument("--preset", default=None, choices=PRESET_NAMES)
    m.add_argument("--r-max", dest="r_max", type=float, default=None, help="patch axial semi-axis (cm)")
    m.add_argument("--no-patch", dest="no_patch", action="store_true", help="a tube without the patch")
    m.add_argument("--out", default="out/mesh", help="output folder")
    s = sub.add_parser("scenes", parents=[common], help="list the scene catalogue, or show one scene resolved",
                       description="Without SCENE: the catalogue (name, description). With SCENE: every section and "
                       "value that would run, as TOML; '# *' marks what the scene or a --set changed.")
    s.add_argument("scene", nargs="?", default=None, metavar="SCENE", help="catalogue name or TOML file")
    _add_set(s)
    r = sub.add_parser("run", parents=[common],
                       help="run a scene (catalogue name or TOML file) and write the HRM outputs",
                       description="Runs a scene: the twin (run.mode 'coupled', or 'ep_only': EP alone) through the "
                       "FMI master or in process, or a study of the paper's appendices (run.mode "
                       "'conduction_velocity', 'calibration_uniaxial', 'calibration_inflation'), which runs its "
                       "solver in process without any FMU (--driver does not apply; --quick takes the study's "
                       "quick_* settings) and writes CSVs, figures and summary.json.")
    r.add_argument("scene", nargs="?", default=None, metavar="SCENE", help="catalogue name or TOML file")
    r.add_argument("--resume", default=None, metavar="DIR",
                   help="continue the run in DIR from its newest intact checkpoint, with the scene, overrides, "
                   "preset and driver it was started with (no SCENE, --set or --out)")
    r.add_argument("--quick", action="store_true", help="the quick preset (same as --preset quick)")
    r.add_argument("--preset", default="default", choices=PRESET_NAMES)
    _add_set(r)
    for flag, key, metavar, what in (("--t-end", "t_end", "T", "simulated time after warm-up (s)"),
                                     ("--H", "H", "H", "communication step (s)"),
                                     ("--warmup", "warmup", "W", "EP-only warm-up before coupling (s)")):
        r.add_argument(flag, dest="sets", action=_Set, const=f"run.{key}", metavar=metavar,
                       help=f"{what}; same as --set run.{key}={metavar}")
    r.add_argument("--out", default=None, help="output folder (default out/SCENE)")
    r.add_argument("--driver", default=None, choices=["fmpy", "direct"],
                   help="fmpy: the FMI master (default); direct: the same loop in process; a study always runs in "
                   "process (fmpy: with a note)")
    r.add_argument("--log", action="store_true", help="FMU logging on")
    r.add_argument("--fields", action="store_true",
                   help="also write u_s and the displacement for ParaView (out/fields/*.bp, ADIOS2 VTX)")
    r.add_argument("--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    cm = sub.add_parser("compare", parents=[common], help="HRM metrics and maps of runs side by side",
                       description="Events, amplitude, duration, velocity (and a patch's effect against the first "
                       "run) of each run in OUT/compare.md; maps and differences to the first run in OUT/compare.png.")
    cm.add_argument("runs", nargs="+", metavar="SCENE_OR_DIR", help="run folder, or scene name (its folder out/SCENE)")
    cm.add_argument("--reading", default="catheter", choices=["catheter", "lame"],
                   help="catheter: hrm.csv of a run with a lumen (default); lame: the Lame estimate")
    cm.add_argument("--out", default="out/compare", help="output folder (default out/compare)")
    cm.add_argument("--t-min", dest="t_min", type=float, default=None,
                   help="analyse t >= T_MIN s (default: all rows but the first, the start-up transient)")
    _add_sweep(sub, common)
    return p


def _add_sweep(sub, common: argparse.ArgumentParser) -> None:
    w = sub.add_parser("sweep", parents=[common], help="parameter grids of runs on Dask (a laptop or a cluster); "
                       "DIR/sweep.md tabulates them",
                       description="Each SCENE at every point of the grid (the Cartesian product of the --grid axes) "
                       "runs as 'colontwin run SCENE --set KEY=VALUE... --out DIR/RUN' with the same preset, driver "
                       "and --set overrides, one Dask task each, on a LocalCluster (default), a running scheduler "
                       "(--scheduler) or Slurm/PBS (--slurm, --pbs). Every run is checked before anything is "
                       "submitted; a failed run is reported and the others go on (exit status 1 when any failed). "
                       "--resume DIR runs what did not complete.")
    w.add_argument("scenes", nargs="*", metavar="SCENE", help="catalogue names or TOML files (none with --resume)")
    w.add_argument("--grid", dest="grid", action="append", default=[], metavar="SECTION.KEY=V1,V2,...",
                   help="one axis of the parameter grid (repeatable: the runs are the Cartesian product)")
    w.add_argument("--resume", default=None, metavar="DIR",
                   help="continue the sweep in DIR: its runs that did not complete, from their checkpoints")
    w.add_argument("--quick", action="store_true", help="the quick preset (same as --preset quick)")
    w.add_argument("--preset", default="default", choices=PRESET_NAMES)
    w.add_argument("--driver", default="fmpy", choices=["fmpy", "direct"])
    _add_set(w)
    for flag, key, metavar in (("--t-end", "t_end", "T"), ("--H", "H", "H"), ("--warmup", "warmup", "W")):
        w.add_argument(flag, dest="sets", action=_Set, const=f"run.{key}", metavar=metavar,
                       help=f"same as --set run.{key}={metavar}, for every run")
    w.add_argument("--out", default="out/sweep", metavar="DIR", help="output folder (default out/sweep)")
    w.add_argument("--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    c = w.add_argument_group("where the runs execute (Dask)")
    c.add_argument("--workers", type=int, default=None, metavar="W",
                   help="LocalCluster: worker processes of one thread (default: as many as runs, at most the CPU "
                   "count / ranks)")
    c.add_argument("--scheduler", default=None, metavar="ADDRESS", help="attach to a running Dask scheduler "
                   "(tcp://host:8786) instead of starting a LocalCluster")
    kind = c.add_mutually_exclusive_group()
    kind.add_argument("--slurm", dest="kind", action="store_const", const="slurm", default="local",
                      help="start a Slurm cluster (dask-jobqueue) of --jobs batch jobs")
    kind.add_argument("--pbs", dest="kind", action="store_const", const="pbs", help="the same with PBS")
    c.add_argument("--cores", type=int, default=1, help="--slurm/--pbs: cores of each job (default 1)")
    c.add_argument("--memory", default="4GB", help="--slurm/--pbs: memory of each job (default 4GB)")
    c.add_argument("--walltime", default=None, metavar="HH:MM:SS", help="--slurm/--pbs: each job's time limit")
    c.add_argument("--queue", default=None, help="--slurm/--pbs: partition or queue")
    c.add_argument("--jobs", type=int, default=1, metavar="N", help="--slurm/--pbs: batch jobs (workers) to start")
    c.add_argument("--ranks", type=int, default=1, metavar="K",
                   help="MPI ranks of each run (mpiexec -n K; --driver direct); a worker holds as many runs as its "
                   "cores / K")
    c.add_argument("--retries", type=int, default=2, metavar="N",
                   help="resubmit a run lost with its worker up to N times (default 2), then report it failed")
