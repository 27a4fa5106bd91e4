"""The worker group's entry point: ``mpiexec -n K python -m colontwin.fmi.worker ADDRESS``.

Rank 0 connects to the :class:`colontwin.fmi.remote.WorkerGroup` listening at ``ADDRESS`` (the key in
``$COLONTWIN_WORKER_AUTHKEY``), says hello (group size, pids), then serves commands until ``close`` or until the
channel closes: rank 0 sends each command to the other ranks (which poll for it with short sleeps: an idle rank
blocked in an MPI receive would spin a core), all ranks run it on their component, failures are summed without
blocking (then the errors are gathered) and rank 0 answers.

Commands: ``build`` (a :class:`~colontwin.fmi.blocks.ComponentFactory`, built on ``COMM_WORLD``), ``initialize``
(input blocks), ``step`` (t, H, input blocks), ``get_state`` (gathered: one per rank), ``set_state`` (scattered),
``update_params``, ``close``. Outputs are rank 0's blocks (every rank holds the full global blocks).
"""

from __future__ import annotations

import logging
import os
import pickle
import shutil
import sys
import time
import traceback
from multiprocessing.connection import Client
from pathlib import Path

import numpy as np

log = logging.getLogger("colontwin.fmi.worker")

_COMMAND = 7  # message tag of a command sent from rank 0 to the others
#: A waiting rank's sleeps between polls: (waited so far s, sleep s). Commands come in bursts (inputs, step,
#: state), so it polls every 0.1 ms at first and slows down to 10 ms when idle (~100 wake-ups/s, no spinning).
PAUSES = ((0.05, 1e-4), (1.0, 1e-3), (float("inf"), 1e-2))


def _wait(done, deadline_check=None) -> None:
    """Sleep-poll until ``done()``; ``deadline_check()`` is called between polls."""
    t0 = time.monotonic()
    while not done():
        if deadline_check is not None:
            deadline_check()
        waited = time.monotonic() - t0
        time.sleep(next(pause for limit, pause in PAUSES if waited < limit))

#: s a failed rank waits for the others before it takes the failure for its own and aborts the group
GRACE = float(os.environ.get("COLONTWIN_WORKER_GRACE", 30.0))


def _outputs(component) -> dict:
    return {"blocks": {i.name: component.blocks[i.name] for i in component.interface
                       if hasattr(i, "causality") and i.causality != "input"},
            "scalars": dict(component.scalars)}


def _error(exc: BaseException, rank: int) -> dict:
    try:
        pickled = pickle.dumps(exc)
        pickle.loads(pickled)
    except Exception:  # noqa: BLE001 - not every exception pickles
        pickled = None
    frames = traceback.extract_tb(exc.__traceback__)[-1:]
    at = f"{os.path.basename(frames[0].filename)}:{frames[0].lineno}" if frames else "?"
    return {"type": type(exc).__name__, "message": str(exc), "pickled": pickled, "rank": rank, "at": at,
            "traceback": "".join(traceback.format_exception(exc)[-6:])}



def _note(rank: int, message: str) -> None:
    """Write ``message`` to ``worker-rank<rank>.err`` in the group's folder (the workers' working directory), synced:
    an abort can cut mpiexec's forwarding of the last stderr lines, the host reads these files as well."""
    try:
        with open(f"worker-rank{rank}.err", "a") as f:
            f.write(f"colontwin worker: {message}\n")
            f.flush()
            os.fsync(f.fileno())
    except OSError:
        pass

class Worker:
    """One rank's loop; see the module docstring."""

    def __init__(self, comm, conn=None):
        self.comm, self.conn, self.rank = comm, conn, comm.rank
        self.component = None
        self.orphaned = False  # the host went away without stopping the group

    def _share(self, message):
        """Rank 0's ``message`` on every rank (the others sleep-poll for it, :data:`PAUSES`)."""
        comm = self.comm
        if self.rank == 0:
            for r in range(1, comm.size):
                comm.send(message, dest=r, tag=_COMMAND)
            return message
        _wait(lambda: comm.Iprobe(source=0, tag=_COMMAND))
        return comm.recv(source=0, tag=_COMMAND)

    def _run(self, command: str, payload):
        """This rank's part of ``command``: (local result, error or None)."""
        try:
            if command == "build":
                self.component = payload.build(comm=self.comm)
                return {"interface": self.component.interface, **_outputs(self.component)}, None
            if command in ("initialize", "step"):
                inputs = payload if command == "initialize" else payload[2]
                for name, values in inputs.items():
                    self.component.blocks[name][:] = values
                if command == "step":
                    self.component.step(*payload[:2])
                else:
                    self.component.initialize()
                return _outputs(self.component), None
            if command == "get_state":
                return self.component.get_state(), None
            if command == "set_state":
                self.component.set_state(payload)
                return _outputs(self.component), None
            if command == "update_params":
                self.component.update_params(payload)
                return None, None
            if command == "close":
                self._close()
                return None, None
            raise ValueError(f"unknown worker command {command!r}")
        except Exception as exc:  # noqa: BLE001 - sent to the host
            return None, _error(exc, self.rank)

    def _close(self) -> None:
        if self.component is not None:
            component, self.component = self.component, None
            component.close()

    def _settle(self, command: str, error: dict | None) -> bool:
        """Whether any rank failed ``command``, once all are done with it (a non-blocking sum of failure flags,
        polled with sleeps). A rank that failed alone leaves the others waiting inside a collective operation of the
        component: when they have not arrived ``GRACE`` s after its failure, it reports the error (rank 0 to the
        host, the others to the log) and aborts the group, so the host reads a clear failure instead of waiting
        for ever."""
        if self.comm.size == 1:
            return error is not None
        from mpi4py import MPI

        flag, total = np.array([int(error is not None)], dtype=np.int32), np.zeros(1, dtype=np.int32)
        request = self.comm.Iallreduce(flag, total, op=MPI.SUM)
        deadline = time.monotonic() + GRACE

        def check() -> None:
            if error is None or time.monotonic() < deadline:
                return
            message = (f"rank {self.rank} failed alone in {command!r} ({error['type']}: {error['message']}); "
                       f"the other ranks did not finish within {GRACE:g} s: aborting the worker group")
            print(f"colontwin worker: {message}\n{error['traceback']}", file=sys.stderr, flush=True)
            _note(self.rank, message)
            if self.conn is not None:
                try:
                    self.conn.send(("error", {**error, "fatal": message}))
                except (EOFError, OSError):
                    pass
            self.comm.Abort(1)

        _wait(request.Test, check)
        return bool(total[0])

    def serve(self) -> None:
        comm = self.comm
        while True:
            message = None
            if self.rank == 0:
                try:
                    message = self.conn.recv()
                except (EOFError, OSError):
                    message = ("quit", None)
                    self.orphaned = True
            command, payload = self._share(message)
            if command == "quit":
                break
            if command == "set_state":
                payload = comm.scatter(payload if self.rank == 0 else None, root=0)
            result, error = self._run(command, payload)
            failed = self._settle(command, error)
            errors = comm.gather(error, root=0) if failed else []
            results = comm.gather(result, root=0) if command == "get_state" and not failed else None
            if self.rank == 0:
                failed = [e for e in errors if e is not None]
                reply = ("error", failed[0]) if failed else ("ok", results if results is not None else result)
                try:
                    self.conn.send(reply)
                except (EOFError, OSError):
                    log.warning("the host is gone; stopping")
            if command == "close":
                break
        self._close()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m colontwin.fmi.worker ADDRESS (started by colontwin.fmi.remote)", file=sys.stderr)
        return 2
    authkey = bytes.fromhex(os.environ.pop("COLONTWIN_WORKER_AUTHKEY", ""))
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    logging.basicConfig(level=logging.WARNING if comm.rank else logging.INFO,
                        format=f"worker {comm.rank}/{comm.size}: %(name)s: %(message)s")
    conn = Client(argv[0], family="AF_UNIX", authkey=authkey) if comm.rank == 0 else None
    pids = comm.gather(os.getpid(), root=0)
    if comm.rank == 0:
        conn.send(("hello", {"size": comm.size, "pids": pids}))
    worker = Worker(comm, conn)
    worker.serve()
    if conn is not None:
        conn.close()
    folder = Path(argv[0]).parent
    if worker.orphaned and folder.name.startswith("colontwin-worker-"):  # nobody else will remove it
        shutil.rmtree(folder, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
