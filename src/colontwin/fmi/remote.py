"""A block component run by an MPI worker group of its own: the FMU (and its host) stays a serial process.

:class:`RemoteComponent` is a :class:`~colontwin.fmi.component.BlockComponent` proxy: the same blocks, scalars,
``initialize``/``step``/``get_state``/``set_state``/``update_params``/``close``, but the component itself is built,
from its picklable :class:`~colontwin.fmi.blocks.ComponentFactory`, by every rank of a worker group started with
``mpiexec -n K python -m colontwin.fmi.worker ADDRESS`` (:class:`WorkerGroup`). Rank 0 of the group talks to the
proxy over a local channel (``multiprocessing.connection``, a Unix socket in a private folder, authenticated with
a random key passed in the environment) and broadcasts each command to the group; every rank holds the full global
blocks, and rank 0's outputs are sent back.

Lifecycle: the group starts in the constructor (an FMU: at exitInitializationMode), stops at :meth:`close` (an
FMU: terminate / freeInstance / the host's exit) and ends by itself when the channel closes (the host crashed or
was killed: rank 0 reads end-of-file and tells the others). A worker exception is raised again in the host, as
the same exception type when it unpickles (else :class:`RemoteError`), so a failed step is a failed step whether
the component runs here or there. Nothing here knows the colon.

Environment: ``COLONTWIN_MPIEXEC`` (the launcher, default the ``mpiexec`` beside the Python interpreter),
``COLONTWIN_WORKER_START_TIMEOUT`` (s, default 120: how long the group may take to connect).
"""

from __future__ import annotations

import logging
import os
import pickle
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import weakref
from multiprocessing.connection import Client, Listener
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from colontwin.fmi.blocks import Block, BlockComponent, ComponentFactory

log = logging.getLogger(__name__)

#: Environment variable carrying the channel's key (hex) to the worker group.
AUTHKEY_ENV = "COLONTWIN_WORKER_AUTHKEY"
#: Variables of an MPI launcher that must not leak from the host (when the host itself runs under mpiexec).
_LAUNCHER_ENV = ("PMI_", "PMIX_", "HYDI_", "HYDRA_", "MPI_LOCALNRANKS", "MPI_LOCALRANKID", "OMPI_COMM_WORLD_")


class RemoteError(RuntimeError):
    """The worker group failed (did not start, died, or raised an exception that could not be re-raised)."""


def _is_python(path: str) -> bool:
    return Path(path).name.startswith("python") and os.access(path, os.X_OK)


def find_launcher() -> tuple[list[str], str]:
    """(``mpiexec`` command, Python interpreter) for the worker group.

    The interpreter is ``sys.executable`` when it is one (a Python host), else ``<sys.prefix>/bin/python3`` (an
    embedded interpreter in a C/C++ host). The launcher: ``$COLONTWIN_MPIEXEC`` (split like a shell line, e.g.
    ``"srun --mpi=pmi2"``), else the ``mpiexec`` beside the interpreter (the MPI wheel's, the same MPI as mpi4py's),
    else the one of each ``site-packages`` on ``sys.path`` (``../../../bin``), else ``mpiexec`` on PATH."""
    python = sys.executable if sys.executable and _is_python(sys.executable) else \
        str(Path(sys.prefix) / "bin" / "python3")
    override = os.environ.get("COLONTWIN_MPIEXEC")
    if override:
        return shlex.split(override), python
    candidates = [Path(python).parent / "mpiexec", Path(sys.prefix) / "bin" / "mpiexec"]
    candidates += [Path(p).parents[2] / "bin" / "mpiexec" for p in sys.path
                   if p.endswith("site-packages") and len(Path(p).parents) > 2]
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return [str(c)], python
    found = shutil.which("mpiexec")
    if found is None:
        raise RemoteError("no mpiexec found (beside the Python interpreter, in site-packages/../../../bin or on "
                          "PATH); set COLONTWIN_MPIEXEC")
    return [found], python


def _package_root() -> str:
    """The folder holding the imported ``colontwin`` package: the worker runs the very code the host runs."""
    return str(Path(__file__).resolve().parents[2])


class WorkerGroup:
    """K worker processes (``mpiexec -n K python -m colontwin.fmi.worker``) and the channel to their rank 0.

    ``launcher``: the command prefix before the interpreter (default ``[mpiexec, "-n", K]``, :func:`find_launcher`);
    ``start_timeout`` (s): how long rank 0 may take to connect; ``sys_path``: folders the workers import from
    (besides this package's). The workers' output goes to ``<workdir>/worker.log``, quoted when they fail."""

    def __init__(self, ranks: int, *, start_timeout: float | None = None, launcher: Sequence[str] | None = None,
                 sys_path: Sequence[str] = ()):
        if int(ranks) < 1:
            raise ValueError(f"a worker group needs at least one rank, got ranks = {ranks}")
        self.ranks = int(ranks)
        if start_timeout is None:
            start_timeout = float(os.environ.get("COLONTWIN_WORKER_START_TIMEOUT", 120.0))
        mpiexec, python = find_launcher()
        prefix = list(launcher) if launcher is not None else [*mpiexec, "-n", str(self.ranks)]
        self.workdir = Path(tempfile.mkdtemp(prefix="colontwin-worker-"))  # mode 0700: the socket is private
        self.address = str(self.workdir / "channel")
        authkey = os.urandom(32)
        env = {k: v for k, v in os.environ.items() if not k.startswith(_LAUNCHER_ENV)}
        env[AUTHKEY_ENV] = authkey.hex()
        env["PYTHONPATH"] = os.pathsep.join([*sys_path, _package_root(), *filter(None, [env.get("PYTHONPATH")])])
        env.setdefault("OMP_NUM_THREADS", "1")
        self.log_path = self.workdir / "worker.log"
        self.conn = None
        self.pids: list[int] = []
        self._dead: str | None = None
        self._authkey = authkey
        self._listener = Listener(self.address, family="AF_UNIX", authkey=authkey)
        self.command = [*prefix, python, "-m", "colontwin.fmi.worker", self.address]
        t0 = time.perf_counter()
        self._held: dict[str, Any] = {"listener": self._listener}
        try:
            with open(self.log_path, "wb") as out:
                self.proc = subprocess.Popen(self.command, env=env, stdin=subprocess.DEVNULL, stdout=out,
                                             stderr=subprocess.STDOUT, cwd=self.workdir, start_new_session=True)
        except OSError as exc:
            self._listener.close()
            shutil.rmtree(self.workdir, ignore_errors=True)
            raise RemoteError(f"cannot launch the worker group ({' '.join(self.command)}): {exc}") from exc
        # a group dropped without stop() (an FMU freed without terminate) is released when this object goes
        self._finalizer = weakref.finalize(self, _release, self.proc, self.workdir, self._held, 10.0)
        try:
            self._accept(start_timeout)
            self._held["conn"] = self.conn
            try:
                kind, hello = self.conn.recv()
            except (EOFError, OSError) as exc:
                raise RemoteError(f"worker group closed the channel before saying hello: {self.log_tail()}") from exc
            if kind != "hello" or hello.get("size") != self.ranks:
                raise RemoteError(f"worker group answered {kind!r} {hello!r}, expected {self.ranks} ranks")
            self.pids = list(hello["pids"])
        except BaseException:
            self.stop(kill=True)
            raise
        self.start_seconds = time.perf_counter() - t0
        log.info("worker group of %d rank(s) up in %.2f s (pids %s)", self.ranks, self.start_seconds, self.pids)

    def _accept(self, timeout: float) -> None:
        """Wait for rank 0 (accept in a thread: Listener.accept has no timeout) while watching the launcher."""
        result: dict[str, Any] = {}

        def accept() -> None:
            try:
                result["conn"] = self._listener.accept()
            except Exception as exc:  # noqa: BLE001 - reported below
                result["error"] = exc

        waiter = threading.Thread(target=accept, name="colontwin-worker-accept", daemon=True)
        waiter.start()
        deadline = time.monotonic() + timeout
        failure = None
        while waiter.is_alive() and failure is None:
            waiter.join(0.05)
            code = self.proc.poll()
            if waiter.is_alive() and code is not None:
                failure = (f"worker group exited with code {code} before connecting "
                           f"({' '.join(self.command[:4])} ...): {self.log_tail()}")
            elif waiter.is_alive() and time.monotonic() > deadline:
                failure = (f"worker group ({' '.join(self.command)}) did not connect within {timeout:g} s "
                           f"(COLONTWIN_WORKER_START_TIMEOUT); its output: {self.log_tail()}")
        if failure is not None:
            try:  # release the waiting accept
                Client(self.address, family="AF_UNIX", authkey=self._authkey).close()
            except OSError:
                pass
            waiter.join(5)
            if "conn" in result:
                result["conn"].close()
            raise RemoteError(failure)
        if "error" in result:
            raise RemoteError(f"worker group could not connect: {result['error']!r}; {self.log_tail()}")
        self.conn = result["conn"]

    def log_tail(self, n: int = 1500) -> str:
        """The end of the workers' output (for error messages)."""
        try:
            text = self.log_path.read_bytes()[-n:].decode(errors="replace").strip()
        except OSError:
            text = ""
        # what a rank that aborted the group wrote itself (colontwin.fmi.worker._note), if the log lacks it
        for path in sorted(self.workdir.glob("worker-rank*.err")):
            try:
                note = path.read_text(errors="replace").strip()
            except OSError:
                continue
            if note and note not in text:
                text = f"{text}\n{note}".strip()
        return text.replace("\n", " | ") or "(no output)"

    @property
    def alive(self) -> bool:
        return self._dead is None and self.conn is not None and self.proc.poll() is None

    def call(self, command: str, payload: Any = None) -> Any:
        """Send ``command`` to the group, wait for rank 0's answer; a worker exception is raised here."""
        if self._dead is not None:
            raise RemoteError(self._dead)
        try:
            self.conn.send((command, payload))
            status, value = self.conn.recv()
        except (EOFError, OSError) as exc:
            try:
                code = self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                code = None
            self._dead = (f"worker group is gone (during {command!r}, exit code {code}): {self.log_tail()}")
            raise RemoteError(self._dead) from exc
        if status == "error":
            if value.get("fatal"):
                self._dead = f"worker group aborted: {value['fatal']}"
            raise _reraise(value)
        return value

    def stop(self, kill: bool = False, timeout: float = 30.0) -> None:
        """Ask the group to close its component and exit; kill it after ``timeout`` s (or at once: ``kill``)."""
        if self.conn is not None and not kill and self._dead is None:
            try:
                self.call("close")
            except Exception as exc:  # noqa: BLE001 - stopping goes on
                log.warning("worker group close failed: %s", exc)
        self.conn = self._listener = None
        self._dead = self._dead or "worker group stopped"
        self._finalizer.detach()
        _release(self.proc, self.workdir, self._held, 0 if kill else timeout)


def _release(proc: subprocess.Popen, workdir: Path, held: dict, timeout: float) -> None:
    """Close the channel and the listener, wait ``timeout`` s for the group to exit, kill it, remove its folder."""
    for key in ("conn", "listener"):
        if held.get(key) is not None:
            held.pop(key).close()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        pass
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()
    shutil.rmtree(workdir, ignore_errors=True)


def _reraise(info: Mapping[str, Any]) -> BaseException:
    """The worker's exception (same type when it unpickles here), noting the rank and the worker traceback."""
    exc = None
    if info.get("pickled") is not None:
        try:
            exc = pickle.loads(info["pickled"])
        except Exception:  # noqa: BLE001 - fall back to the message
            exc = None
    if not isinstance(exc, Exception):
        exc = RemoteError(f"{info['type']}: {info['message']}")
    exc.add_note(f"raised on worker rank {info['rank']}:\n{info['traceback']}")
    exc.remote_at = f"{info.get('at', '?')} on worker rank {info['rank']}"  # FieldSlave's error location
    return exc


class RemoteComponent(BlockComponent):
    """The component ``factory`` builds, run on a :class:`WorkerGroup` of ``ranks`` MPI ranks; see the module
    docstring. ``buffers``: the host-side block buffers (an FMU's field blocks), as for :class:`BlockComponent`.

    State: with one rank the component's own state (interchangeable with an in-process one), else
    ``{"worker_ranks": K, "per_rank": [state of rank 0, ...]}`` (each rank's part; set on a group of as many
    ranks). ``start_seconds``: how long the group took to start."""

    def __init__(self, factory: ComponentFactory, ranks: int = 1, buffers: Mapping[str, np.ndarray] | None = None,
                 *, start_timeout: float | None = None, launcher: Sequence[str] | None = None):
        self.group = WorkerGroup(ranks, start_timeout=start_timeout, launcher=launcher, sys_path=factory.sys_path)
        self.ranks = self.group.ranks
        try:
            reply = self.group.call("build", factory)
            super().__init__(reply["interface"], buffers)
            self._receive(reply)
        except BaseException:
            self.group.stop()
            raise
        self._inputs = [i.name for i in self.interface if isinstance(i, Block) and i.causality == "input"]

    @property
    def start_seconds(self) -> float:
        return self.group.start_seconds

    def _receive(self, reply: Mapping[str, Any]) -> None:
        for name, values in reply["blocks"].items():
            self.blocks[name][:] = values
        self.scalars.update(reply["scalars"])

    def step(self, t: float, H: float) -> None:
        self._receive(self.group.call("step", (float(t), float(H), {n: self.blocks[n] for n in self._inputs})))

    def initialize(self) -> None:
        self._receive(self.group.call("initialize", {n: self.blocks[n] for n in self._inputs}))

    def get_state(self) -> dict:
        per_rank = self.group.call("get_state")
        return per_rank[0] if self.ranks == 1 else {"worker_ranks": self.ranks, "per_rank": per_rank}

    def set_state(self, state: dict) -> None:
        held = int(state.get("worker_ranks", 1)) if isinstance(state, dict) else 1
        if held != self.ranks:
            raise ValueError(f"the state is of a component on {held} rank(s); this one runs on {self.ranks}")
        per_rank = [state] if self.ranks == 1 else list(state["per_rank"])
        self._receive(self.group.call("set_state", per_rank))

    def update_params(self, values: Mapping[str, Any]) -> None:
        self.group.call("update_params", dict(values))

    def close(self) -> None:
        if self.group is not None:
            self.group.stop()
            self.group = None
