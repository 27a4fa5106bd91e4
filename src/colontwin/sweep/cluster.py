"""Where a sweep's runs execute: a Dask ``LocalCluster``, a running scheduler, or a Slurm/PBS cluster.

* Local (default): ``W`` worker processes with one thread each, ``W`` = ``--workers`` or as many as fit the
  machine (``cpu_count // ranks``, at most one per run).
* ``--scheduler ADDRESS``: a running ``dask scheduler``; its workers are its own. For ``--ranks K > 1`` start them
  with ``--resources ranks=CORES`` (each task asks for ``ranks=K``).
* ``--slurm`` / ``--pbs``: dask-jobqueue's ``SLURMCluster`` / ``PBSCluster``, ``--jobs N`` batch jobs of one worker
  each with ``--cores`` (its threads, and ``ranks`` resources: it holds ``cores // K`` runs of K ranks),
  ``--memory``, ``--walltime`` and ``--queue``; the job's shell exports ``OMP_NUM_THREADS=1`` and, when set here,
  ``COLONTWIN_CACHE`` (the caches on a file system every node sees), ``COLONTWIN_FMUS`` and ``PYTHONPATH``.

A run lost with its worker (killed, node lost, a job's walltime) is resubmitted by the Dask scheduler itself, to
another worker, up to ``retries`` times (``distributed.scheduler.allowed-failures`` of the scheduler this sweep
starts; a running scheduler keeps its own setting); after that its future raises ``KilledWorker``.
"""

from __future__ import annotations

import importlib.util
import logging
import os
from dataclasses import dataclass

from colontwin.sweep.errors import SweepError

log = logging.getLogger(__name__)

KINDS = ("local", "slurm", "pbs")
EXPORTED = ("COLONTWIN_CACHE", "COLONTWIN_FMUS", "PYTHONPATH")  # into a batch job's shell, when set here


@dataclass(frozen=True)
class ClusterOptions:
    """The cluster of a sweep (the CLI's ``--scheduler``, ``--slurm``/``--pbs``, ``--workers``, ``--cores``,
    ``--memory``, ``--walltime``, ``--queue``, ``--jobs``, ``--ranks``, ``--retries``)."""

    kind: str = "local"
    scheduler: str | None = None
    workers: int | None = None
    cores: int = 1
    memory: str = "4GB"
    walltime: str | None = None
    queue: str | None = None
    jobs: int = 1
    ranks: int = 1
    retries: int = 2

    def check(self) -> None:
        """SweepError for options that cannot work together."""
        if self.kind not in KINDS:
            raise SweepError(f"cluster {self.kind!r}: one of {', '.join(KINDS)}")
        if self.scheduler and self.kind != "local":
            raise SweepError(f"--scheduler and --{self.kind}: give one")
        for what, v in (("--workers", self.workers), ("--cores", self.cores), ("--jobs", self.jobs),
                        ("--ranks", self.ranks)):
            if v is not None and v < 1:
                raise SweepError(f"{what} {v}: at least 1")
        if self.retries < 0:
            raise SweepError(f"--retries {self.retries}: at least 0")
        if self.kind != "local" and self.ranks > self.cores:
            raise SweepError(f"--ranks {self.ranks} > --cores {self.cores}: a run of K ranks needs a job of K cores")


def scheduler_config(opts: ClusterOptions) -> dict:
    """The Dask settings of a scheduler this sweep starts: a run lost with ``retries + 1`` workers fails."""
    return {"distributed.scheduler.allowed-failures": opts.retries}


def jobqueue_cluster(opts: ClusterOptions):
    """The dask-jobqueue cluster of ``opts`` (no job submitted yet: ``scale(jobs=...)`` does that)."""
    import dask
    from dask_jobqueue import PBSCluster, SLURMCluster

    prologue = ["export OMP_NUM_THREADS=1"]
    prologue += [f"export {var}={os.environ[var]}" for var in EXPORTED if os.environ.get(var)]
    cls = {"slurm": SLURMCluster, "pbs": PBSCluster}[opts.kind]
    with dask.config.set(scheduler_config(opts)):
        return cls(cores=opts.cores, processes=1, memory=opts.memory, walltime=opts.walltime, queue=opts.queue,
                   job_name="colontwin-sweep", job_script_prologue=prologue,
                   worker_extra_args=["--resources", f"ranks={opts.cores}"])


def local_cluster(opts: ClusterOptions, n_runs: int):
    import dask
    from distributed import LocalCluster

    n = opts.workers or max(1, min(n_runs, (os.cpu_count() or 1) // opts.ranks))
    with dask.config.set(scheduler_config(opts)):
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, resources={"ranks": opts.ranks})


def _as_warning(record: logging.LogRecord) -> bool:
    """Dask's errors are warnings here: a sweep's errors are its own (``colontwin: error:`` is bad input)."""
    if record.levelno > logging.WARNING:
        record.levelno, record.levelname = logging.WARNING, "WARNING"
    return True


def _dask_logs_as_ours() -> None:
    """Dask's messages in this process (the scheduler's and the nannies': a worker lost and restarted, a run lost too
    often) in the ``colontwin`` logger's format (the CLI's ``colontwin: warning: ...``), warnings and up; handlers
    of their own (``LocalCluster`` sets the level of the handlers it finds on ``distributed``)."""
    ours = [h for h in logging.getLogger("colontwin").handlers if isinstance(h, logging.StreamHandler)]
    if not ours:
        return
    dask_log = logging.getLogger("distributed")
    for h in list(dask_log.handlers):
        dask_log.removeHandler(h)
    for h in ours:
        mine = logging.StreamHandler(h.stream)
        mine.setFormatter(h.formatter)
        mine.addFilter(_as_warning)
        dask_log.addHandler(mine)
    dask_log.setLevel(max(logging.WARNING, logging.getLogger("colontwin").getEffectiveLevel()))
    dask_log.propagate = False


class Cluster:
    """A Dask client on the cluster of ``opts`` (a context manager: closes what it started)."""

    def __init__(self, opts: ClusterOptions, n_runs: int):
        from distributed import Client

        opts.check()
        _dask_logs_as_ours()
        self.opts, self.cluster = opts, None
        if opts.scheduler:
            self.client = Client(opts.scheduler)
            where = f"scheduler {opts.scheduler}"
        elif opts.kind == "local":
            self.cluster = local_cluster(opts, n_runs)
            where = f"LocalCluster of {len(self.cluster.workers)} worker(s)"
        else:
            self.cluster = jobqueue_cluster(opts)
            self.cluster.scale(jobs=opts.jobs)
            where = (f"{opts.kind} cluster: {opts.jobs} job(s) of {opts.cores} core(s), {opts.memory}"
                     + (f", walltime {opts.walltime}" if opts.walltime else "")
                     + (f", queue {opts.queue}" if opts.queue else ""))
        if self.cluster is not None:
            self.client = Client(self.cluster)
        self.where = where
        served = importlib.util.find_spec("bokeh") is not None
        log.info("Dask %s; dashboard %s%s", where, self.client.dashboard_link,
                 "" if served else " (install bokeh to serve it)")

    def slots(self) -> int:
        """Runs the workers can hold at once now (at least 1): per worker its ``ranks`` resources (else its threads)
        // ranks per run."""
        workers = self.client.scheduler_info()["workers"].values()
        k = self.opts.ranks
        return max(1, sum(int(w.get("resources", {}).get("ranks", w.get("nthreads", 1))) // k for w in workers))

    def submit(self, fn, *args, key: str, **kwargs):
        """``fn(*args, **kwargs)`` on a worker, a run of ``ranks`` ranks holding that many ``ranks`` resources."""
        res = {"ranks": self.opts.ranks} if self.opts.ranks > 1 else None
        return self.client.submit(fn, *args, key=key, pure=False, resources=res, **kwargs)

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def __enter__(self) -> Cluster:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
