"""Recording of a coupled run: ``hrm.csv``, ``radii.csv`` (and with a lumen ``hrm_lame.csv``, ``profile.csv``,
``p_profile.csv``) streamed row by row, ``summary.json`` rewritten as the
run goes, the PNG maps at the end. A run that fails keeps everything recorded up to the failure.

One recorder serves both backends of the loop (:func:`colontwin.coupling.run_scene`); it is also the loop's
:class:`~colontwin.coupling.loop.Stats` (timings and counters).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from colontwin.coupling.loop import Stats


class _Csv:
    """A CSV file written row by row (line-buffered): ``t`` then the values. With ``resume_at`` (bytes) the file
    written before is cut to that length (its header and the rows a checkpoint recorded) and appended to."""

    def __init__(self, path: Path, header: list[str], first_line: str | None = None, digits: int = 6,
                 resume_at: tuple[int, int] | None = None):
        self.path = Path(path)
        self.fmt = f"{{:.{digits}g}}"
        self.header_lines = 2 if first_line is not None else 1
        if resume_at is not None:
            truncate_rows(self.path, *resume_at, header_lines=self.header_lines)
            self.f = open(path, "a", buffering=1)
            return
        self.f = open(path, "w", buffering=1)
        if first_line is not None:
            self.f.write(first_line + "\n")
        self.f.write("t," + ",".join(header) + "\n")

    def position(self) -> int:
        """Bytes written so far (everything is flushed: the file ends with the last row)."""
        self.f.flush()
        return self.f.tell()

    def sync(self) -> None:
        """Flush to the disk (a checkpoint's rows outlive a crash of the machine)."""
        self.f.flush()
        os.fsync(self.f.fileno())

    def row(self, t: float, values) -> None:
        self.f.write(f"{t:.6g}," + ",".join(map(self.fmt.format, np.asarray(values, dtype=float).ravel())) + "\n")

    def close(self) -> None:
        self.f.close()


def truncate_rows(path: Path, size: int, rows: int, header_lines: int = 1, check_only: bool = False) -> None:
    """Cut ``path`` to its first ``size`` bytes, which must be the header and ``rows`` complete rows (ValueError
    naming the file otherwise: a file shorter than that lost rows a checkpoint says were written)."""
    try:
        f = open(path, "rb" if check_only else "r+b")
    except OSError as exc:
        raise ValueError(f"{path}: cannot resume it: {exc}") from None
    with f:
        have = f.seek(0, 2)
        if have < size:
            raise ValueError(f"{path}: {have} bytes, shorter than the {size} bytes ({rows} rows) of the checkpoint")
        f.seek(0)
        head = f.read(size)
        if head.count(b"\n") != header_lines + rows or (size and not head.endswith(b"\n")):
            raise ValueError(f"{path}: its first {size} bytes are not the header and the {rows} rows of the checkpoint")
        if not check_only:
            f.truncate(size)


def _peaks(p: np.ndarray, z: np.ndarray) -> dict[str, Any]:
    if not p.size:
        return {}
    k = int(np.unravel_index(np.argmax(p), p.shape)[1])
    return {"p_max_kPa": float(p.max()), "p_min_kPa": float(p.min()), "p_max_sensor": k + 1,
            "p_max_z_cm": float(z[k]), "p_max_per_sensor_kPa": [float(v) for v in p.max(axis=0)]}


def _resume_files(resume: dict[str, Any], lumen: bool):
    """The CSVs a checkpoint recorded (name -> bytes), its rows, and each file's header lines."""
    files, rows = dict(resume["files"]), int(resume["rows"])
    expected = {"hrm.csv": 1, "radii.csv": 1}
    if lumen:
        expected.update({"hrm_lame.csv": 1, "profile.csv": 2, "p_profile.csv": 2})
    if set(files) != set(expected):
        raise ValueError(f"the checkpoint recorded {sorted(files)}, this run writes {sorted(expected)}")
    return files, rows, expected


class _Discard:
    """A CSV that is not written (the recorder of an MPI rank other than 0)."""

    def __init__(self, path: Path, *args, **kwargs):
        self.path = Path(path)

    def position(self) -> int:
        return 0

    def sync(self) -> None:
        pass

    def row(self, t: float, values) -> None:
        pass

    def close(self) -> None:
        pass


def colour_scale(p: np.ndarray) -> dict[str, float]:
    """vmin/vmax (kPa) of a run's map: its whole range, 0 included (every row: the run starts in equilibrium,
    with no start-up transient to leave out, docs/model/coupling.md, 'Start-up')."""
    body = np.asarray(p)
    lo = float(min(0.0, np.nanmin(body)))
    return {"vmin": lo, "vmax": float(max(np.nanmax(body), lo + 1e-3))}


class RunRecord(Stats):
    """What every run's recorder shares (the recorder protocol of :func:`colontwin.coupling.run.run_plan`): the
    metadata ``meta`` at the head of ``summary.json`` in ``out``, the status and error, the rows' times ``t`` (s), the
    wall time, and ``summary.json`` rewritten atomically (``write`` False: nothing written, an MPI rank other than
    0). Subclasses add their readings to :meth:`summary` and their files."""

    def __init__(self, out_dir: str | Path, meta: dict[str, Any], write: bool = True):
        super().__init__()
        self.out = Path(out_dir)
        self.write = bool(write)
        if self.write:
            self.out.mkdir(parents=True, exist_ok=True)
        self.meta = dict(meta)
        self.t: list[float] = []
        self._t0 = time.perf_counter()
        self.status = "running"
        self.error: str | None = None

    def _restore(self, resume: dict[str, Any]) -> None:
        """The times, counters, timings and wall time of the run up to its checkpoint."""
        self.t = [float(v) for v in resume["t"]]
        self.timings.update(resume["timings"])
        self.steps.update(resume["steps"])
        self._t0 -= float(resume["wall_s"])

    def _state(self) -> dict[str, Any]:
        """The part of :meth:`checkpoint_state` every recorder has (counters, timings, wall time)."""
        return {"timings": dict(self.timings), "steps": dict(self.steps), "wall_s": time.perf_counter() - self._t0}

    def summary(self) -> dict[str, Any]:
        return {**self.meta, "status": self.status, "error": self.error,
                "t_recorded_s": self.t[-1] if self.t else None, "rows": len(self.t),
                "wall_s": time.perf_counter() - self._t0, "timings": dict(self.timings), "steps": dict(self.steps)}

    def checkpoint_state(self) -> dict[str, Any]:
        """What a checkpoint needs to resume this recording (:mod:`colontwin.coupling.checkpoint`)."""
        raise NotImplementedError

    def finish(self, status: str = "completed", error: str | None = None, plots: bool = True) -> dict[str, Any]:
        """End the recording as ``status`` (with ``error``): close the files, write the final summary, return it."""
        raise NotImplementedError

    def write_summary(self) -> None:
        if not self.write:
            return
        tmp = self.out / "summary.json.tmp"
        tmp.write_text(json.dumps(self.summary(), indent=2))
        tmp.replace(self.out / "summary.json")


class Recorder(RunRecord):
    """Writes the outputs of one run into ``out_dir``.

    ``hrm.csv``: ``t`` (s) then ``p_1..p_n`` (kPa), one row per communication step: the catheter reading (the
    lumen's pressure at the sensors) when the run has a lumen (``z_profile`` given), else the Lame estimate.
    ``hrm_lame.csv`` (with a lumen): the Lame estimate. ``radii.csv``: ``t`` then ``r_inner_1..n``,
    ``r_outer_1..n`` (cm). With a lumen, ``profile.csv`` (first line ``z,<station z>``, then ``t`` and r_profile
    per row, cm, 10 digits) and ``p_profile.csv`` (``t`` and the lumen pressure at the stations, kPa). ``summary.json``: scene,
    preset, status, timings (s), step counts, peak pressures of each reading; rewritten every ``flush_every`` rows
    so a crash loses at most that much.

    ``resume``: a :meth:`checkpoint_state` to continue from (the CSVs are cut to its rows and appended to).
    ``write``: False keeps the rows and counters but writes no file (the MPI ranks other than 0 of a run on K
    ranks: every rank records the same rows, rank 0 writes them).
    """

    def __init__(self, out_dir: str | Path, z: np.ndarray, meta: dict[str, Any], flush_every: int = 10,
                 z_profile: np.ndarray | None = None, resume: dict[str, Any] | None = None, write: bool = True):
        super().__init__(out_dir, meta, write)
        csv = _Csv if self.write else _Discard
        self.z = np.asarray(z, dtype=float)
        self.p: list[np.ndarray] = []
        self.p_lame: list[np.ndarray] = []
        self.flush_every = flush_every
        n = self.z.size
        sensors = [f"p_{k + 1}" for k in range(n)]
        self.lumen = z_profile is not None
        at = self._resume_points(resume)
        self._hrm = csv(self.out / "hrm.csv", sensors, resume_at=at("hrm.csv"))
        self._radii = csv(self.out / "radii.csv", [f"r_inner_{k + 1}" for k in range(n)]
                           + [f"r_outer_{k + 1}" for k in range(n)], resume_at=at("radii.csv"))
        self._files = [self._hrm, self._radii]
        if self.lumen:
            m = len(z_profile)
            stations = "z," + ",".join(f"{v:.6g}" for v in z_profile)
            self._lame = csv(self.out / "hrm_lame.csv", sensors, resume_at=at("hrm_lame.csv"))
            # radii with 10 digits: a lumen recomputed from them sees dA/dt, a difference of nearby numbers
            self._profile = csv(self.out / "profile.csv", [f"r_{i + 1}" for i in range(m)], stations, digits=10,
                                 resume_at=at("profile.csv"))
            self._p_profile = csv(self.out / "p_profile.csv", [f"p_{i + 1}" for i in range(m)], stations,
                                   resume_at=at("p_profile.csv"))
            self._files += [self._lame, self._profile, self._p_profile]
        if resume is not None:  # the rows, counters and wall time of the run up to its checkpoint
            self._restore(resume)
            self.p = list(np.asarray(resume["p"], dtype=float).reshape(len(self.t), n))
            if self.lumen:
                self.p_lame = list(np.asarray(resume["p_lame"], dtype=float).reshape(len(self.t), n))
        self.write_summary()

    def record(self, t: float, p_sensor: np.ndarray, r_inner: np.ndarray, r_outer: np.ndarray, *,
               p_lame: np.ndarray | None = None, r_profile: np.ndarray | None = None,
               p_profile: np.ndarray | None = None) -> None:
        """One row: ``p_sensor`` (kPa) for hrm.csv, the radii (cm); with a lumen also the Lame estimate and the
        station profiles."""
        t0 = time.perf_counter()
        p = np.asarray(p_sensor, dtype=float)
        self.t.append(float(t))
        self.p.append(p.copy())
        self._hrm.row(t, p)
        self._radii.row(t, np.concatenate([r_inner, r_outer]))
        if self.lumen:
            self.p_lame.append(np.asarray(p_lame, dtype=float).copy())
            self._lame.row(t, p_lame)
            self._profile.row(t, r_profile)
            self._p_profile.row(t, p_profile)
        if len(self.t) % self.flush_every == 0:
            self.write_summary()
        self.timings["io_s"] += time.perf_counter() - t0

    def _resume_points(self, resume: dict[str, Any] | None):
        """name -> (bytes, rows) to cut each CSV to when resuming (None: a new run); every file is checked before
        any is cut."""
        if resume is None:
            return lambda name: None
        files, rows, header_lines = _resume_files(resume, self.lumen)
        for name, size in files.items():
            truncate_rows(self.out / name, int(size), rows, header_lines[name], check_only=True)
        return lambda name: (int(files[name]), rows)

    def checkpoint_state(self) -> dict[str, Any]:
        """What a checkpoint needs to resume this recording (:mod:`colontwin.coupling.checkpoint`): the rows so far
        (times, both readings), each CSV's length in bytes, the counters, timings and wall time."""
        n = self.z.size
        for f in self._files:
            f.sync()
        return {"rows": len(self.t), "files": {f.path.name: f.position() for f in self._files},
                "t": np.array(self.t, dtype=float), "p": np.array(self.p, dtype=float).reshape(-1, n),
                "p_lame": np.array(self.p_lame, dtype=float).reshape(-1, n), **self._state()}

    def summary(self) -> dict[str, Any]:
        p = np.array(self.p) if self.p else np.zeros((0, self.z.size))
        out = {**super().summary(), "peaks": _peaks(p, self.z),
               "reading": "catheter (lumen)" if self.lumen else "Lame (wall stress)",
               "sensor_z_cm": [float(v) for v in self.z]}
        if self.lumen:
            out["peaks_lame"] = _peaks(np.array(self.p_lame) if self.p_lame else np.zeros((0, self.z.size)), self.z)
        return out

    def finish(self, status: str = "completed", error: str | None = None, plots: bool = True) -> dict[str, Any]:
        """Close the CSV files, draw ``hrm.png`` and ``traces.png`` (with a lumen also ``hrm_lame.png`` and
        ``hrm_compare.png``, the two readings side by side) from what was recorded, write the summary."""
        self.status, self.error = status, error
        for f in self._files:
            f.close()
        if plots and self.write and len(self.t) >= 2:
            t0 = time.perf_counter()
            from colontwin.manometry.hrm import plot_hrm, plot_hrm_pair, plot_traces

            t, p = np.array(self.t), np.array(self.p)
            title = f"{self.meta.get('scene', '')} ({self.meta.get('preset', '')})"
            plot_hrm(self.out / "hrm.png", t, self.z, p, title=title, **colour_scale(p))
            plot_traces(self.out / "traces.png", t, self.z, p, title=title)
            if self.lumen:
                lame = np.array(self.p_lame)
                plot_hrm(self.out / "hrm_lame.png", t, self.z, lame, title=f"{title}, Lame estimate",
                         **colour_scale(lame))
                plot_hrm_pair(self.out / "hrm_compare.png", t, self.z,
                              {"catheter (lumen pressure)": p, "Lame estimate (wall hoop stress)": lame}, title,
                              scales=[colour_scale(p), colour_scale(lame)])
            self.timings["io_s"] += time.perf_counter() - t0
        self.write_summary()
        return self.summary()
