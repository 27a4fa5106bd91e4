"""Checkpoints of a run and resuming from them: ``colontwin run --resume OUT``.

Every ``run.checkpoint_every`` communication steps (0: never) a run writes ``OUT/checkpoints/step_<n>.ckpt``: a
temporary file in that folder, synced, then renamed over the final name (``os.replace``, atomic), so a run killed
at any moment leaves only complete checkpoints; the last :data:`KEEP` are kept. One checkpoint holds

* every component's serialized state: an FMU's ``fmi2SerializeFMUstate`` bytes (fmpy master, the FMU declares
  ``canSerializeFMUstate``), or in process a block component's blocks, scalars and partition-independent solver
  state (:func:`colontwin.twin.global_state.global_state`) in the same byte form (:func:`colontwin.fmi.state.dumps`);
  on K MPI ranks every rank gathers, rank 0 writes (:meth:`Checkpointer.write`), and the checkpoint resumes on any
  number of ranks;
* the loop time and the step count;
* the recorder's state: the rows so far (times and readings, for the summary and the maps), each CSV's length in
  bytes, counters, timings and wall time;
* the run: the scene file's text, the overrides (``--set``), the resolved values of every section, preset, driver,
  t_end and whether fields are written.

File layout: ``MAGIC``, 8 bytes (little endian) header length, the header (JSON: ``meta`` and the blobs' names,
sizes and SHA-256), the blobs, and the trailer ``sha256 <hex of everything after MAGIC>\\n``: a truncated or
altered file fails :func:`read_file` with a :class:`CheckpointError` naming it, and :func:`latest` then falls back to
the checkpoint before it.

Resuming (:func:`colontwin.coupling.resume.resume_run`) rebuilds the scene from the checkpoint (the resolved values must equal the stored
ones), builds the components as a new run does, sets their states, cuts the CSVs to the checkpoint's rows and goes on
from the checkpoint's time: the outputs equal an uninterrupted run's (no row lost or written twice); the mechanics'
Newton history is not part of its state, so its values agree to the solver tolerance, not bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from colontwin.fmi import state as byte_state

log = logging.getLogger(__name__)

MAGIC = b"colontwin-checkpoint-1\n"
KEEP = 2
FOLDER = "checkpoints"
_TRAILER = len(b"sha256 ") + 64 + 1
_NAME = re.compile(r"^step_(\d+)\.ckpt$")


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read or does not fit the run (the message names the file)."""


# --- the file ------------------------------------------------------------------------------------------------------

def write_file(path: str | Path, meta: dict[str, Any], blobs: dict[str, bytes]) -> Path:
    """Write ``meta`` (JSON-able) and the named byte ``blobs`` to ``path`` atomically (temporary file in the same
    folder, fsync, ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    index = [[name, len(data), hashlib.sha256(data).hexdigest()] for name, data in blobs.items()]
    header = json.dumps({"meta": meta, "blobs": index}).encode()
    body = len(header).to_bytes(8, "little") + header + b"".join(bytes(b) for b in blobs.values())
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(MAGIC)
            f.write(body)
            f.write(b"sha256 " + hashlib.sha256(body).hexdigest().encode() + b"\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    try:  # the rename itself durable
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:
        pass
    return path


def read_file(path: str | Path) -> tuple[dict[str, Any], dict[str, bytes]]:
    """(meta, blobs) of a checkpoint file; :class:`CheckpointError` naming ``path`` when it is truncated or corrupt."""
    path = Path(path)

    def bad(why: str) -> CheckpointError:
        return CheckpointError(f"checkpoint {path} is truncated or corrupt: {why}")

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"checkpoint {path} cannot be read: {exc}") from None
    if not data.startswith(MAGIC):
        raise bad("it does not start with the colontwin checkpoint header")
    if len(data) < len(MAGIC) + 8 + _TRAILER:
        raise bad(f"{len(data)} bytes")
    body, trailer = data[len(MAGIC):-_TRAILER], data[-_TRAILER:]
    if not (trailer.startswith(b"sha256 ") and trailer.endswith(b"\n")):
        raise bad(f"no checksum trailer at its end ({len(data)} bytes)")
    if hashlib.sha256(body).hexdigest().encode() != trailer[7:-1]:
        raise bad(f"the SHA-256 of its {len(data)} bytes does not match the one it was written with")
    n = int.from_bytes(body[:8], "little")
    try:
        header = json.loads(body[8:8 + n].decode())
        meta, index = header["meta"], header["blobs"]
    except (UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
        raise bad(f"unreadable header ({exc})") from None
    blobs, pos = {}, 8 + n
    for name, size, digest in index:
        chunk = body[pos:pos + size]
        if len(chunk) != size or hashlib.sha256(chunk).hexdigest() != digest:
            raise bad(f"blob {name!r} is damaged")
        blobs[name] = chunk
        pos += size
    if pos != len(body):
        raise bad(f"{len(body) - pos} bytes after the last blob")
    return meta, blobs


# --- checkpoints of a run ------------------------------------------------------------------------------------------

@dataclass
class Checkpoint:
    """A checkpoint read back: ``meta`` (step, t, run, components) and the state blobs."""

    path: Path
    meta: dict[str, Any]
    blobs: dict[str, bytes]

    @property
    def step(self) -> int:
        return int(self.meta["step"])

    @property
    def t(self) -> float:
        return float(self.meta["t"])

    @property
    def run(self) -> dict[str, Any]:
        return self.meta["run"]

    def recorder_state(self) -> dict[str, Any]:
        return byte_state.loads(self.blobs["recorder"])

    def restore(self, loop) -> None:
        """Set every component's state and the loop's time (the components must be the ones checkpointed)."""
        names = [c.name for c in loop.components]
        if names != list(self.meta["components"]):
            raise CheckpointError(f"checkpoint {self.path} holds the components {self.meta['components']}, the "
                                  f"run has {names}")
        for comp in loop.components:
            try:
                comp.load_state(self.blobs[f"component:{comp.name}"])
            except Exception as exc:
                raise CheckpointError(f"checkpoint {self.path}: {comp.name} refused its state: {exc}") from exc
        loop.t = self.t


def checkpoint_paths(out_dir: str | Path) -> list[Path]:
    """The checkpoint files of ``out_dir``, oldest first (by step)."""
    folder = Path(out_dir) / FOLDER
    found = [(int(m.group(1)), p) for p in folder.glob("step_*.ckpt") if (m := _NAME.match(p.name))]
    return [p for _, p in sorted(found)]


def latest(out_dir: str | Path) -> Checkpoint:
    """The newest checkpoint of ``out_dir`` that reads back intact; a damaged one is reported (warning naming the
    file and why) and the one before it is used. :class:`CheckpointError` when there is none."""
    paths = checkpoint_paths(out_dir)
    if not paths:
        raise CheckpointError(f"no checkpoint in {Path(out_dir) / FOLDER}/ (was the run started with "
                              "run.checkpoint_every > 0, and did it reach that many steps?)")
    errors = []
    for path in reversed(paths):
        try:
            meta, blobs = read_file(path)
        except CheckpointError as exc:
            errors.append(str(exc))
            log.warning("%s; trying the checkpoint before it", exc)
            continue
        return Checkpoint(path, meta, blobs)
    raise CheckpointError("no usable checkpoint: " + "; ".join(errors))


class Checkpointer:
    """Writes a checkpoint of ``loop`` and ``rec`` every ``every`` communication steps into ``out_dir/checkpoints``
    (``every`` 0: never); ``run``: what ``resume_run`` needs to rebuild the run (:func:`run_info`);
    ``step``: the steps already taken (a resumed run's checkpoint step)."""

    def __init__(self, out_dir: str | Path, every: int, run: dict[str, Any], step: int = 0, keep: int = KEEP,
                 comm=None):
        self.folder = Path(out_dir) / FOLDER
        self.every, self.run, self.step, self.keep = int(every), run, int(step), int(keep)
        self.comm = comm

    def wrap(self, on_step: Callable[[float, float], None], loop, rec) -> Callable[[float, float], None]:
        """``on_step`` followed by the checkpoint when one is due."""
        def after(t: float, H: float) -> None:
            on_step(t, H)
            self.step += 1
            if self.every and self.step % self.every == 0:
                t0 = time.perf_counter()
                self.write(loop, rec)
                rec.add_time("checkpoint_s", time.perf_counter() - t0)

        return after

    def write(self, loop, rec) -> Path:
        """Write the checkpoint of this step. On K MPI ranks (``comm``) it is collective: every rank gathers the
        components' partition-independent states, rank 0 alone writes the file (atomically) and prunes, and every
        rank returns its path or raises its error (no rank waits for one that failed)."""
        from colontwin.mpi import root_first

        blobs = {f"component:{c.name}": c.dump_state() for c in loop.components}  # collective gathers
        meta = {"step": self.step, "t": loop.t, "components": [c.name for c in loop.components], "run": self.run,
                "ranks": 1 if self.comm is None else int(self.comm.size), "state": "global",
                "written": time.strftime("%Y-%m-%dT%H:%M:%S")}

        def on_root() -> Path:
            blobs["recorder"] = byte_state.dumps(rec.checkpoint_state())
            path = write_file(self.folder / f"step_{self.step:06d}.ckpt", meta, blobs)
            for old in checkpoint_paths(self.folder.parent)[:-self.keep]:
                old.unlink(missing_ok=True)
            for stale in self.folder.glob(".step_*.ckpt.tmp*"):  # left by a run killed while writing one
                stale.unlink(missing_ok=True)
            return path

        path = on_root() if self.comm is None else root_first(self.comm, on_root)
        log.debug("checkpoint %s (t = %g s)", path, loop.t)
        return path


# --- the run a checkpoint belongs to -------------------------------------------------------------------------------

def run_info(scene, preset: str, driver: str, t_end: float, fields: bool) -> dict[str, Any]:
    """What rebuilds the run: the scene file's text and name, the overrides (every value whose origin is not the
    file), the resolved values, preset, driver, t_end, fields."""
    overrides = [[section, key, scene.section(section).values[key], where]
                 for section, keys in scene.origins.items() for key, where in keys.items() if where != scene.source]
    return {"scene": scene.name, "source": scene.source, "scene_text": Path(scene.source).read_text(),
            "overrides": overrides, "resolved": {name: dict(ps.values) for name, ps in scene.sections.items()},
            "preset": preset, "driver": driver, "t_end": float(t_end), "fields": bool(fields)}


def scene_of(checkpoint: Checkpoint, out_dir: str | Path):
    """The checkpoint's scene, loaded from its stored text (``out_dir/checkpoints/scene/<name>.toml``) with its
    overrides; CheckpointError when the resolved values differ from the stored ones (a parameter default changed
    since the checkpoint)."""
    from colontwin import scenes

    run = checkpoint.run
    path = Path(out_dir) / FOLDER / "scene" / f"{run['scene']}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")  # atomic: the MPI ranks of a resume all write it
    tmp.write_text(run["scene_text"])
    os.replace(tmp, path)
    scene = scenes.load(path, [scenes.Override(*o) for o in run["overrides"]])
    now = {name: dict(ps.values) for name, ps in scene.sections.items()}
    stored = json.loads(json.dumps(run["resolved"]))
    if json.loads(json.dumps(now)) != stored:
        diff = sorted(f"{s}.{k}: {stored.get(s, {}).get(k)!r} -> {now.get(s, {}).get(k)!r}"
                      for s in set(now) | set(stored) for k in set(now.get(s, {})) | set(stored.get(s, {}))
                      if now.get(s, {}).get(k) != stored.get(s, {}).get(k))
        raise CheckpointError(f"checkpoint {checkpoint.path}: the scene no longer resolves to the values it was run "
                              f"with ({'; '.join(diff)})")
    return scene
