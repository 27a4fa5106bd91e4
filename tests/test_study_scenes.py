"""The study scenes of the catalogue (``[run] mode`` names a study: Appendix A's CV, Appendix B's calibration tests).

* ``colontwin run conduction_velocity --quick`` (a subprocess, N = 50, 70, 100 over 600 s from rest): cv.csv,
  cv.png, summary.json with zero mechanics solves and the EP steps; the CV at N = 50 and 100 within 0.2 % of the
  800 s values of docs/benchmarks/ep.md (measured 0.05-0.1 % off: the wave at z = 20-30 cm has settled by 600 s),
  and falling with N.
* ``colontwin run calibration_uniaxial --quick --driver fmpy``: in process all the same (a note says so), no FMU built;
  FE equal to the semi-analytic stress within the tolerance of tests/test_mechanics_uniaxial.py (rtol 1e-7), zero EP
  steps, P(1.5) as in docs/benchmarks/mechanics.md.
* ``colontwin run calibration_inflation --quick`` (p0 = 0, 1, 2 kPa): the outer radius rises with p0, stays below the long
  tube's (the clamped ends stiffen it), and at p0 = 1 kPa equals the benchmark's 3.3817 cm (11 pressures) to 1e-4.
* In process, with the other kind's solver constructor and the FMU builder made to fail, each study completes.
* Bad input (study keys, N lists, run keys a study does not read, a study section in a coupled scene, --fields) is
  one line ``colontwin: error: ...`` and exit status 2, before anything runs; ``colontwin scenes`` shows only the
  study the scene runs and its output loads back as the same scene.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import colontwin
from colontwin import cli, scenes

SRC = Path(colontwin.__file__).resolve().parents[1]
# consistent mass, 600 s, dt = 0.1 s, the default EP scheme 'strang' (measured; docs/benchmarks/ep.md's CV table,
# 1.7850 / 1.6896 at N = 50 / 100, is the 'paper' scheme's, whose first-order time error slows the wave ~7 %)
CV_DOC = {50: 1.9161, 100: 1.8257}
UNIAXIAL_DOC = {("max", 90.0): 20.499, ("min", 90.0): 16.405, ("max", 0.0): 749.154, ("min", 0.0): 73.243}
R_O_AT_1KPA = 3.3817  # cm, docs/benchmarks/mechanics.md (clamped 3.5 cm tube, P2/P1, 11 pressures)


def _run(tmp_path, *argv):
    fmus = tmp_path / "fmus"
    fmus.mkdir(exist_ok=True)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
           "COLONTWIN_FMUS": str(fmus)}
    r = subprocess.run([sys.executable, "-m", "colontwin.cli", "run", *argv, "--no-progress"], env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert not list(fmus.iterdir())  # no FMU built
    return r


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path) as f:
        return list(csv.DictReader(f))


def test_conduction_velocity_quick(tmp_path):
    out = tmp_path / "cv"
    r = _run(tmp_path, "conduction_velocity", "--quick", "--out", str(out))
    rows = _rows(out / "cv.csv")
    assert list(rows[0]) == ["N", "nodes", "cv_cm_s", "wall_s"]
    ns, cv = [int(row["N"]) for row in rows], np.array([float(row["cv_cm_s"]) for row in rows])
    assert ns == [50, 70, 100] and [int(row["nodes"]) for row in rows] == [306, 568, 1111]
    assert np.allclose([cv[0], cv[2]], [CV_DOC[50], CV_DOC[100]], rtol=2e-3), cv
    assert np.all(np.diff(cv) < 0)  # consistent mass: the CV falls towards its converged value
    assert (out / "cv.png").stat().st_size > 10_000
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and s["mode"] == s["study"] == "conduction_velocity"
    assert s["steps"] == {"ep_steps": 3 * 6000, "mechanics_solves": 0}
    assert {"setup_s", "ep_s", "io_s"} <= set(s["timings"]) and "mechanics_s" not in s["timings"]
    assert s["settings"]["t_end"] == 600.0 and "CV 1.9" in r.stdout


def test_calibration_uniaxial_quick_under_the_fmpy_driver(tmp_path):
    out = tmp_path / "uni"
    r = _run(tmp_path, "calibration_uniaxial", "--quick", "--driver", "fmpy", "--out", str(out))
    assert "runs its solver in process (no FMU); --driver fmpy does not apply" in r.stderr
    fe = _rows(out / "uniaxial_fe.csv")
    assert len(fe) == 4 * 5
    P_fe, P_ex = (np.array([float(row[k]) for row in fe]) for k in ("P_fe_kPa", "P_analytic_kPa"))
    assert np.allclose(P_fe, P_ex, rtol=1e-7, atol=1e-9)
    at_max = {(row["set"], float(row["beta_deg"])): float(row["P_fe_kPa"]) for row in fe if row["stretch"] == "1.5"}
    assert at_max == pytest.approx(UNIAXIAL_DOC, abs=1e-3)
    assert len(_rows(out / "uniaxial_analytic.csv")) == 4 * 26
    assert (out / "uniaxial.png").stat().st_size > 10_000
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and s["steps"]["ep_steps"] == 0 and s["steps"]["mechanics_solves"] == 20
    assert s["steps"]["newton_iterations"] >= 20 and "mechanics_s" in s["timings"] and "ep_s" not in s["timings"]


def test_calibration_inflation_quick(tmp_path):
    out = tmp_path / "infl"
    _run(tmp_path, "calibration_inflation", "--quick", "--out", str(out))
    rows = _rows(out / "inflation.csv")
    p0, r_o, r_ps = (np.array([float(row[k]) for row in rows]) for k in ("p0_kPa", "r_o_fe_cm", "r_o_plane_strain_cm"))
    assert np.allclose(p0, [0.0, 1.0, 2.0]) and r_o[0] == pytest.approx(3.0, abs=1e-12)
    assert np.all(np.diff(r_o) > 0) and np.all(r_o[1:] < r_ps[1:])
    assert r_o[1] == pytest.approx(R_O_AT_1KPA, abs=1e-4)
    assert (out / "inflation.png").stat().st_size > 10_000
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and s["steps"]["ep_steps"] == 0 and s["steps"]["mechanics_solves"] == 3
    assert {"setup_s", "mechanics_s", "io_s"} <= set(s["timings"])


@pytest.mark.parametrize("argv, words", [
    (["conduction_velocity", "--set", "conduction_velocity.n=[50, 45]"], "N = 45 gives N/10 = 4.5 transverse cells"),
    (["conduction_velocity", "--set", "conduction_velocity.n=[]"], "'n' must be a non-empty list"),
    (["conduction_velocity", "--set", "conduction_velocity.quick_n=[50, 50]"], "an entry is given twice"),
    (["conduction_velocity", "--set", "conduction_velocity.n=[50, true]"], "entries must be numbers"),
    (["conduction_velocity", "--set", "conduction_velocity.nn=3"], "unknown key 'nn' in [conduction_velocity]"),
    (["conduction_velocity", "--set", "conduction_velocity.z_b=10"], "must lie downstream of conduction_velocity.z_a"),
    (["conduction_velocity", "--H", "0.2"], "run.H (--H 0.2) does not apply"),
    (["conduction_velocity", "--set", "ep.dt=0.3"], "is not a whole number of EP steps"),
    (["conduction_velocity", "--set", "mechanics.mu=3"], "mechanics.mu (--set mechanics.mu=3) does not apply"),
    (["calibration_uniaxial", "--t-end", "3"], "run.t_end (--t-end 3) does not apply"),
    (["calibration_uniaxial", "--set", "calibration_uniaxial.beta=[45]"], "entries must be among (90.0, 0.0)"),
    (["calibration_uniaxial", "--set", "calibration_uniaxial.sets=[\"mid\"]"], "entries must be among ('max', 'min')"),
    (["calibration_inflation", "--set", "mechanics.p0=1"], "ramps p0 from 0 to calibration_inflation.p_max"),
    (["healthy_3d", "--set", "calibration_inflation.p_max=1"], "runs only with run.mode = 'calibration_inflation'"),
    (["healthy_3d", "--set", "run.mode=calibration_uniaxial", "--set", "patch.mu_patch=5"], "does not apply"),
    (["calibration_uniaxial", "--fields"], "--fields: the calibration_uniaxial study writes no fields"),
])
def test_bad_study_input_is_one_line_and_exit_2(capsys, tmp_path, argv, words):
    assert cli.main(["run", *argv, "--out", str(tmp_path / "o")]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(err) == 1 and err[0].startswith("colontwin: error: ") and words in err[0], err
    assert not (tmp_path / "o").exists()


def test_describe_shows_the_study_and_loads_back(tmp_path):
    text = scenes.describe(scenes.load("conduction_velocity", [scenes.parse_set("conduction_velocity.n=[60, 70]")]))
    assert "[conduction_velocity]" in text and "[calibration_uniaxial]" not in text
    assert "n = [60, 70]  # * --set conduction_velocity.n=[60, 70]" in text
    assert "[conduction_velocity]" not in scenes.describe(scenes.load("healthy_3d"))
    copy = tmp_path / "copy.toml"
    copy.write_text(text)
    again = scenes.load(copy)
    assert again.study_settings() == {"n": [60, 70], "z_a": 20.0, "z_b": 30.0, "n_last": 3, "t_end": 800.0}


def test_quick_settings_and_an_explicit_t_end():
    s = scenes.load("conduction_velocity")
    assert s.study.kind == "ep" and s.study_settings()["n"][-1] == 450
    assert (s.study_settings("quick")["n"], s.study_settings("quick")["t_end"]) == ([50, 70, 100], 600.0)
    s = scenes.load("conduction_velocity", [scenes.parse_set("run.t_end=300", "--t-end 300")])
    assert s.study_settings("quick")["t_end"] == 300.0 == s.study_settings()["t_end"]
    assert scenes.load("calibration_inflation").study_settings("quick")["n_pressures"] == 3
    assert scenes.load("healthy_3d").study is None


def test_a_study_builds_no_solver_of_the_other_kind_and_no_fmu(monkeypatch, tmp_path):
    """In process, with the other solver's constructor and the FMU builder made to fail: both studies complete."""
    from colontwin.ep.solver import EPSolver
    from colontwin.fmi import build
    from colontwin.mechanics.solver import MechanicsSolver

    def refuse(*args, **kwargs):
        raise AssertionError("built")

    monkeypatch.setattr(build, "ensure_fmu", refuse)
    monkeypatch.setattr(EPSolver, "__init__", refuse)
    out = tmp_path / "uni"
    assert cli.main(["-q", "run", "calibration_uniaxial", "--set", "calibration_uniaxial.sets=[\"min\"]", "--set",
                     "calibration_uniaxial.n_fe=2", "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["steps"]["mechanics_solves"] == 2 * 2  # two angles, two stretches
    monkeypatch.undo()
    monkeypatch.setattr(build, "ensure_fmu", refuse)
    monkeypatch.setattr(MechanicsSolver, "__init__", refuse)
    out = tmp_path / "cv"
    assert cli.main(["-q", "run", "conduction_velocity", "--set", "conduction_velocity.n=[50]", "--t-end", "100",
                     "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["steps"] == {"ep_steps": 1000, "mechanics_solves": 0}


def test_run_scene_dispatches_a_study(tmp_path):
    """coupling.run_scene, the library's entry point, runs a study scene as the CLI does (not a coupled run)."""
    from colontwin import coupling

    scene = scenes.load("calibration_uniaxial", {"calibration_uniaxial": {"sets": ["min"], "n_fe": 2}})
    summary = coupling.run_scene(scene, tmp_path / "uni", preset="quick", progress=False)
    assert summary["study"] and summary["steps"]["mechanics_solves"] == 4 and summary["steps"]["ep_steps"] == 0
