"""The EP-only scene ``entrainment`` (``[run] mode = 'ep_only'``): ColonEP alone, no mechanics built or solved.

* ``colontwin run entrainment --quick --t-end 30`` through the FMI master in a subprocess (exit 0), with the FMUs
  built into an empty folder: only ColonEP.fmu is built, the SSP package lists ColonEP alone, summary.json reports
  zero mechanics solves and the coupled run's timings, and the CSVs, frequency.csv and both figures are written.
* In process: a checkpointed EP-only run resumed from its second-to-last checkpoint gives the same u_s.csv/u_i.csv
  bit for bit (EP's state is all of it).
* The schema: ``mode`` is validated, and EP alone cannot read a displacement (mechano-electric feedback refused).
* One pipeline with the coupled twin: a failure while the components are built leaves the failed summary (both).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import colontwin
from colontwin import scenes
from colontwin.paths import repo_fmus_dir

SRC = Path(colontwin.__file__).resolve().parents[1]
T_END = 30.0  # s from rest: three slow waves, enough for frequencies and the maps


def test_entrainment_scene_through_the_master_builds_only_ep(tmp_path):
    fmus = tmp_path / "fmus"
    fmus.mkdir()
    for adapter in repo_fmus_dir().glob("*.py"):
        shutil.copy(adapter, fmus)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
           "COLONTWIN_FMUS": str(fmus)}
    out = tmp_path / "entrainment"
    r = subprocess.run([sys.executable, "-m", "colontwin.cli", "run", "entrainment", "--quick", "--t-end", f"{T_END:g}",
                        "--out", str(out), "--no-progress"], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "EP alone: proximal ICC" in r.stdout and "not locked within the run" in r.stdout
    assert sorted(p.name for p in fmus.glob("*.fmu")) == ["ColonEP.fmu"]  # no mechanics (nor lumen) FMU built
    with zipfile.ZipFile(out / "ColonTwin.ssp") as z:
        assert sorted(n for n in z.namelist() if n.endswith(".fmu")) == ["resources/ColonEP.fmu"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["mode"] == "ep_only" and summary["driver"] == "fmpy-master"
    assert summary["steps"] == {"mechanics_solves": 0, "ep_steps": round(T_END / 0.1)}
    assert {"setup_s", "ep_s", "exchange_s", "state_s", "io_s"} <= set(summary["timings"])
    assert "mechanics_s" not in summary["timings"] and summary["rows"] == round(T_END / 0.1)
    e = summary["entrainment"]
    assert 4.0 < e["f_proximal_cpm"] < 8.0 and e["t_lock_s"] is None  # 30 s from rest: not entrained yet
    assert e["f_last_cpm"][0] > e["f_last_cpm"][2]  # the frequency gradient, proximal faster
    for name in ("u_s.csv", "u_i.csv"):
        data = np.loadtxt(out / name, delimiter=",", skiprows=1)
        assert data.shape == (summary["rows"], 37) and np.isclose(data[-1, 0], T_END)
    freq = np.loadtxt(out / "frequency.csv", delimiter=",", skiprows=1)
    assert freq.shape[1] == 3 and np.all((freq[:, 2] > 4) & (freq[:, 2] < 8))
    for png in ("entrainment_frequency.png", "entrainment_spacetime.png"):
        assert (out / png).stat().st_size > 10_000
    assert not (out / "hrm.csv").exists()


def test_ep_only_resume_is_bit_for_bit(tmp_path):
    from colontwin.coupling import checkpoint, run_scene
    from colontwin.coupling.resume import resume_run

    scene = scenes.load("entrainment", {"run": {"t_end": 10.0, "checkpoint_every": 40}})
    ref = tmp_path / "ref"
    s = run_scene(scene, ref, driver="direct", progress=False)
    assert s["rows"] == 100 and s["steps"]["mechanics_solves"] == 0
    assert [p.name for p in checkpoint.checkpoint_paths(ref)] == ["step_000040.ckpt", "step_000080.ckpt"]
    out = tmp_path / "resumed"
    shutil.copytree(ref, out)
    (out / "checkpoints" / "step_000080.ckpt").unlink()
    s = resume_run(out, progress=False)
    assert s["resumed_from"]["step"] == 40 and s["rows"] == 100 and s["steps"]["ep_steps"] == 100
    for name in ("u_s.csv", "u_i.csv", "frequency.csv"):
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name


def test_mode_is_validated():
    assert scenes.load("entrainment").run.mode == "ep_only" and scenes.load("healthy_3d").run.mode == "coupled"
    with pytest.raises(scenes.SceneError, match="must be one of"):
        scenes.load("healthy_3d", {"run": {"mode": "ep"}})
    with pytest.raises(scenes.SceneError, match="mechano_electric_feedback = true"):
        scenes.load("entrainment", {"ep": {"mechano_electric_feedback": True}})


@pytest.mark.parametrize("name", ["entrainment", "healthy"])
def test_a_setup_failure_writes_the_failed_summary_through_the_one_pipeline(tmp_path, name):
    """EP alone and the coupled twin share one pipeline (:func:`colontwin.coupling.run.run_plan`): a failure while
    the components are built (here: the FMI master with no FMU folder) leaves a summary saying so, before any
    step, with the plan's metadata."""
    from colontwin.coupling import run_scene

    scene = scenes.load(name)
    with pytest.raises(ValueError, match="fmu_dir"):
        run_scene(scene, tmp_path, "quick", driver="fmpy", t_end=1.0, progress=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["failed_during"] == "setup" and summary["rows"] == 0
    assert summary["scene"] == name and "fmu_dir" in summary["error"] and summary["driver"] == "fmpy-master"
    assert ("mode" in summary) == (name == "entrainment") and ("configuration" in summary) == (name == "healthy")
