"""One task of a sweep, run on a Dask worker: one ``colontwin run`` in its own process, its result.

The run is a subprocess (``sys.executable -m colontwin.cli run ...``, under ``mpiexec -n K`` for K ranks), so a
solver that aborts or a PETSc host that crashes takes down that run only, never the worker; its output goes to
``FOLDER/run.log``, one header line ``# attempt N: ...`` per attempt (the worker's pid and host: the attempts count
from these lines). The child is killed with the worker (Linux ``PR_SET_PDEATHSIG``), so a worker that is lost takes
its run along and the attempt Dask resubmits is the only one writing the folder. An attempt first looks at the
folder: a run that already completed (its ``summary.json``) is not run again, one with an intact checkpoint is
continued (``colontwin run --resume FOLDER``), anything else starts afresh. With the fmpy driver each run builds or
reuses its FMUs in ``FOLDER/fmus`` (seeded from the checkout's), so concurrent runs never rebuild one file.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

HEADER = "# attempt "


@dataclass
class Result:
    """A run's outcome: ``status`` ``completed`` or ``failed``, exit status, wall time of its last attempt (s),
    attempts, the one-line error and the run's ``summary.json``."""

    name: str
    status: str
    returncode: int
    wall_s: float
    attempts: int = 1
    error: str | None = None
    summary: dict[str, Any] | None = field(default=None, repr=False)


def _die_with_parent() -> None:
    """In the child before exec: SIGKILL when the worker thread that started it dies (Linux; elsewhere a no-op)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def read_summary(folder: Path) -> dict[str, Any] | None:
    try:
        return json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return None


def attempts(folder: Path) -> int:
    """How many attempts ``FOLDER/run.log`` records."""
    try:
        return sum(line.startswith(HEADER) for line in (folder / "run.log").read_text().splitlines())
    except OSError:
        return 0


def _resumable(folder: Path) -> bool:
    from colontwin.coupling import checkpoint

    try:
        checkpoint.latest(folder)
    except checkpoint.CheckpointError:
        return False
    return True


def _mpiexec() -> str:
    here = Path(sys.executable).with_name("mpiexec")  # the wheel's MPICH beside the interpreter
    return str(here) if here.is_file() else "mpiexec"


def _why(log_text: str, rc: int) -> str:
    """The run's one-line reason from its log (the last ``colontwin: ...error/failed/interrupted`` line)."""
    lines = [line for line in log_text.splitlines() if line.startswith("colontwin: ")]
    errors = [line for line in lines if "error" in line or "failed" in line or "interrupted" in line]
    return (errors or lines or [f"exit status {rc}"])[-1].removeprefix("colontwin: ").split("; outputs so far")[0]


def run_task(name: str, folder: str, scene: str, run_args: list[str], ranks: int = 1,
             fmu_seed: str | None = None) -> Result:
    """Run (or continue) ``colontwin run SCENE RUN_ARGS --out FOLDER``; never raises for a failed run."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    n = attempts(out) + 1
    done = read_summary(out)
    if done and done.get("status") == "completed":
        return Result(name, "completed", 0, float(done.get("wall_s") or 0.0), max(n - 1, 1), None, done)
    env = dict(os.environ)
    if fmu_seed is not None:
        fmus = out / "fmus"
        fmus.mkdir(exist_ok=True)
        for path in Path(fmu_seed).iterdir():
            if path.suffix in (".py", ".fmu") and not (fmus / path.name).exists():
                shutil.copy2(path, fmus / path.name)
        env["COLONTWIN_FMUS"] = str(fmus)
    cli = [sys.executable, "-m", "colontwin.cli", "run"]
    if _resumable(out):
        cmd = [*cli, "--resume", str(out), "--no-progress"]
    else:
        cmd = [*cli, scene, "--out", str(out), "--no-progress", *run_args]
    if ranks > 1:
        cmd = [_mpiexec(), "-n", str(ranks), *cmd]
    t0 = time.perf_counter()
    with open(out / "run.log", "a") as logf:
        logf.write(f"{HEADER}{n}: worker pid {os.getpid()} on {socket.gethostname()}: {' '.join(cmd)}\n")
        logf.flush()
        rc = subprocess.run(cmd, stdout=logf, stderr=subprocess.STDOUT, env=env,
                            preexec_fn=_die_with_parent).returncode
    wall = time.perf_counter() - t0
    summary = read_summary(out)
    if rc == 0:
        return Result(name, "completed", rc, wall, n, None, summary)
    text = (out / "run.log").read_text()
    return Result(name, "failed", rc, wall, n, _why(text[text.rfind(HEADER):], rc), summary)
