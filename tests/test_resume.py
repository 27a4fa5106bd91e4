"""Checkpoints and ``colontwin run --resume``: a resumed run's outputs equal an uninterrupted run's.

* The checkpoint file: written atomically, read back intact; a truncated or altered one is refused with an error
  naming it, and :func:`latest` falls back to the one before it; only the last two are kept.
* In process (direct driver): a 3-step run with a checkpoint every step, its outputs copied and its last
  checkpoint truncated on purpose: resuming refuses it (a warning naming it) and goes on from the step-2 checkpoint;
  the CSVs are cut to 2 rows and step 3 is run again; every CSV equals the uninterrupted run's.
* FMI master, for real: ``colontwin run`` in a subprocess, SIGKILLed as soon as its second checkpoint appears, then
  ``colontwin run --resume`` (another subprocess, exit 0) completes it; hrm.csv, hrm_lame.csv and radii.csv equal the
  uninterrupted (direct) run's: same times, values to 1e-4 of the peak: the solver tolerance (a resumed mechanics
  factorises its LU afresh where the uninterrupted one reuses a lagged LU, so their re-solves stop at different
  iterates within ||R|| < resolve_atol = 1e-3; measured 8e-6 of the peak; the stated criterion against 'paper' is
  1e-3, docs/model.md, mechanics; master and in-process loop agree to round-off, tests/test_coupled.py).

Quick mesh, P1/P1 mechanics and 16 s of (cached) EP warm-up, as tests/test_coupled.py: a slow wave is under way.
A checkpoint every step keeps this cheap (each coupled step costs seconds); every K steps and the pruning to the
last two are checked on a toy recording.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import colontwin
from colontwin import scenes
from colontwin.coupling import checkpoint
from colontwin.coupling.checkpoint import Checkpointer, CheckpointError, latest, read_file, write_file
from colontwin.coupling.recorder import Recorder
from colontwin.coupling.resume import resume_run
from colontwin.paths import repo_fmus_dir

SRC = Path(colontwin.__file__).resolve().parents[1]
H, STEPS = 0.4, 3
ARGS = ["--quick", "--t-end", f"{STEPS * H:g}", "--warmup", "16", "--set", "mechanics.element=P1P1",
        "--set", "run.checkpoint_every=1"]
OVERRIDES = {"run": {"t_end": STEPS * H, "warmup": 16.0, "checkpoint_every": 1}, "mechanics": {"element": "P1P1"}}
CSVS = ("hrm.csv", "hrm_lame.csv", "radii.csv", "profile.csv", "p_profile.csv")


def _read(path: Path, skip: int = 1):
    data = np.loadtxt(path, delimiter=",", skiprows=skip, ndmin=2)
    return data[:, 0], data[:, 1:]


# --- the file ------------------------------------------------------------------------------------------------------

def test_checkpoint_file_round_trip_and_damage(tmp_path):
    blobs = {"a": b"\x00\x01" * 1000, "b": b"", "c": os.urandom(333)}
    path = write_file(tmp_path / "checkpoints" / "step_000001.ckpt", {"step": 1, "t": 0.4}, blobs)
    assert [p.name for p in path.parent.iterdir()] == ["step_000001.ckpt"]  # no temporary file left
    meta, back = read_file(path)
    assert meta == {"step": 1, "t": 0.4} and back == blobs
    data = path.read_bytes()
    for name, damaged in (("cut", data[: len(data) // 2]), ("empty", b""), ("tail", data[:-1]),
                          ("flip", data[:100] + bytes([data[100] ^ 1]) + data[101:])):
        bad = tmp_path / f"{name}.ckpt"
        bad.write_bytes(damaged)
        with pytest.raises(CheckpointError, match="truncated or corrupt") as info:
            read_file(bad)
        assert str(bad) in str(info.value)


def test_latest_falls_back_and_only_two_are_kept(tmp_path, caplog):
    class Comp:
        def __init__(self, name):
            self.name = name

        def dump_state(self):
            return self.name.encode() * 10

    class Loop:
        components, t = [Comp("A"), Comp("B")], 0.0

    rec = Recorder(tmp_path, np.array([1.0, 2.0]), {"scene": "toy"})
    ck, loop = Checkpointer(tmp_path, 2, {"scene": "toy"}), Loop()
    on_step = ck.wrap(lambda t, h: rec.record(t, [t, -t], [1, 1], [2, 2]), loop, rec)
    for k in range(1, 8):
        loop.t = k * 0.5
        on_step(loop.t, 0.5)
    assert [p.name for p in checkpoint.checkpoint_paths(tmp_path)] == ["step_000004.ckpt", "step_000006.ckpt"]
    newest = latest(tmp_path)
    assert (newest.step, newest.t, newest.blobs["component:B"]) == (6, 3.0, b"B" * 10)
    state = newest.recorder_state()
    assert state["rows"] == 6 and np.allclose(state["t"], 0.5 * np.arange(1, 7))
    data = newest.path.read_bytes()
    newest.path.write_bytes(data[:-200])  # truncated on purpose
    with caplog.at_level("WARNING"):
        used = latest(tmp_path)
    assert used.step == 4
    assert "step_000006.ckpt is truncated or corrupt" in caplog.text
    rec.finish(plots=False)

    # resuming the recording cuts every CSV to the checkpoint's rows and appends from there
    again = Recorder(tmp_path, np.array([1.0, 2.0]), {"scene": "toy"}, resume=used.recorder_state())
    for k in (5, 6, 7):
        again.record(k * 0.5, [k * 0.5, -k * 0.5], [1, 1], [2, 2])
    again.finish(plots=False)
    t, p = _read(tmp_path / "hrm.csv")
    assert np.allclose(t, 0.5 * np.arange(1, 8)) and np.allclose(p[:, 0], t)
    assert json.loads((tmp_path / "summary.json").read_text())["rows"] == 7
    (tmp_path / "radii.csv").write_text("t\n")  # a file shorter than the checkpoint says: refused, nothing cut
    before = (tmp_path / "hrm.csv").read_bytes()
    with pytest.raises(ValueError, match="radii.csv: .* shorter than"):
        Recorder(tmp_path, np.array([1.0, 2.0]), {"scene": "toy"}, resume=used.recorder_state())
    assert (tmp_path / "hrm.csv").read_bytes() == before
    with pytest.raises(CheckpointError, match="no checkpoint in"):
        latest(tmp_path / "nowhere")


# --- the twin ------------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted run (direct driver, in process): its folder."""
    from colontwin.coupling import run_scene

    out = tmp_path_factory.mktemp("reference")
    summary = run_scene(scenes.load("healthy_3d", OVERRIDES), out, driver="direct", progress=False)
    assert summary["status"] == "completed" and summary["rows"] == STEPS
    assert summary["steps"]["mechanics_solves"] == STEPS and np.abs(_read(out / "hrm.csv")[1]).max() > 1e-2
    assert [p.name for p in checkpoint.checkpoint_paths(out)] == ["step_000002.ckpt", "step_000003.ckpt"]
    return out


def _assert_same_outputs(out: Path, ref: Path, names=CSVS, rel: float = 1e-4):
    for name in names:
        skip = 2 if name in ("profile.csv", "p_profile.csv") else 1
        (t, v), (t_ref, v_ref) = _read(out / name, skip), _read(ref / name, skip)
        assert np.array_equal(t, t_ref), name  # every row once, the same times
        scale = np.abs(v_ref).max()
        assert np.abs(v - v_ref).max() <= rel * scale, (name, np.abs(v - v_ref).max(), scale)


def test_direct_resume_equals_the_uninterrupted_run(reference, tmp_path, caplog):
    out = tmp_path / "resumed"
    shutil.copytree(reference, out)  # its last checkpoint damaged: step 3's row is cut and the step rerun
    last = out / "checkpoints" / "step_000003.ckpt"
    last.write_bytes(last.read_bytes()[:-1000])
    with caplog.at_level("WARNING"):
        summary = resume_run(out, progress=False)
    assert f"checkpoint {last} is truncated or corrupt" in caplog.text and "trying the checkpoint before it" in caplog.text
    assert summary["status"] == "completed" and summary["rows"] == STEPS
    assert summary["resumed_from"] == {"checkpoint": "step_000002.ckpt", "step": 2, "t_s": pytest.approx(2 * H)}
    ref = json.loads((reference / "summary.json").read_text())
    steps, ref_steps = summary["steps"], ref["steps"]  # counters carried over, not restarted
    assert (steps["ep_steps"], steps["mechanics_solves"]) == (ref_steps["ep_steps"], ref_steps["mechanics_solves"])
    # the restored mechanics has no Newton history (it is not part of the state): an iteration more or less
    assert abs(steps["newton_iterations"] - ref_steps["newton_iterations"]) <= 2
    _assert_same_outputs(out, reference)


@pytest.mark.slow  # builds the three FMUs when the checkout's are stale, two interpreters
def test_fmpy_run_killed_then_resumed(reference, tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
           "COLONTWIN_FMUS": str(tmp_path / "fmus")}
    shutil.copytree(repo_fmus_dir(), tmp_path / "fmus")  # up-to-date FMUs are reused, stale ones rebuilt there
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "colontwin.cli", "-q"]
    proc = subprocess.Popen([*cmd, "run", "healthy_3d", *ARGS, "--out", str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    second = out / "checkpoints" / "step_000002.ckpt"
    deadline = time.monotonic() + 300
    while proc.poll() is None and not second.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    _, err = proc.communicate()
    assert proc.returncode == -signal.SIGKILL, err.decode()[-2000:]
    rows = len(_read(out / "hrm.csv")[0])
    assert 2 <= rows < STEPS, "killed after its second checkpoint, before the end"
    assert json.loads((out / "summary.json").read_text())["status"] == "running"  # killed: nothing finished it

    r = subprocess.run([*cmd, "run", "--resume", str(out)], env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["driver"] == "fmpy-master"
    assert summary["resumed_from"]["checkpoint"] == "step_000002.ckpt" and summary["rows"] == STEPS
    _assert_same_outputs(out, reference, ("hrm.csv", "hrm_lame.csv", "radii.csv"))
    # a new run was not asked for: --resume refuses a scene or overrides
    r = subprocess.run([*cmd, "run", "healthy_3d", "--resume", str(out)], env=env, capture_output=True, text=True)
    assert r.returncode == 2 and "give no SCENE" in r.stderr


def test_resume_extends_a_finished_run(reference, tmp_path):
    """`--resume DIR --t-end T` continues a run past its end: the rows it had, then the new ones (the wave goes on),
    the summary's t_end and status say so; a T not beyond the checkpoint is a one-line error (exit 2)."""
    from colontwin import cli

    out = tmp_path / "longer"
    shutil.copytree(reference, out)
    summary = resume_run(out, progress=False, t_end=(STEPS + 2) * H)
    assert summary["status"] == "completed" and summary["rows"] == STEPS + 2
    assert summary["t_end_s"] == pytest.approx((STEPS + 2) * H)
    assert summary["resumed_from"]["step"] == STEPS
    t, p = _read(out / "hrm_lame.csv")
    t_ref, p_ref = _read(reference / "hrm_lame.csv")
    assert np.allclose(t, H * np.arange(1, STEPS + 3)) and np.array_equal(p[:STEPS], p_ref)
    assert np.all(np.isfinite(p)) and np.abs(p[STEPS:] - p[STEPS - 1]).max() > 1e-3  # new, moving rows
    assert cli.main(["run", "--resume", str(out), "--t-end", f"{H:g}"]) == 2  # not beyond the last checkpoint
    assert cli.main(["run", "--resume", str(out), "--set", "run.H=0.8"]) == 2  # other settings are refused
