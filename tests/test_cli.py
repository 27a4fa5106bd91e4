"""The command line's face: ``--set`` overrides, validation before anything is built, exit statuses, logging.

``colontwin.coupling.run_scene`` is replaced by a stub that records its arguments, so nothing is built or run.
"""

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import colontwin
from colontwin import cli, coupling, parameters, scenes
from colontwin.parameters import Param

SRC = Path(colontwin.__file__).resolve().parents[1]
SUMMARY = {"rows": 3, "t_recorded_s": 1.2, "wall_s": 0.1, "peaks": {"p_max_kPa": 1.0, "p_max_z_cm": 25.0}}


@pytest.fixture
def calls(monkeypatch):
    """Replace run_scene by a recorder; the list gets (args, kwargs) of every call."""
    seen = []

    def stub(*args, **kwargs):
        seen.append((args, kwargs))
        return SUMMARY

    monkeypatch.setattr(coupling, "run_scene", stub)
    return seen


def _err_lines(capsys):
    return [line for line in capsys.readouterr().err.splitlines() if line]


def _file_message(tmp_path, toml_text):
    """The message of the same bad entry written in a scene file, without its 'path: ' prefix."""
    bad = tmp_path / "bad.toml"
    bad.write_text(toml_text)
    with pytest.raises(scenes.SceneError) as exc:
        scenes.load(bad)
    msg = str(exc.value)
    assert msg.startswith(f"{bad}: ")
    return msg[len(f"{bad}: "):]


@pytest.mark.parametrize("setting, toml_text, key", [
    ("meshes.x=1", "[meshes]\nx = 1\n", "meshes"),
    ("ep.D_sss=1.0", "[ep]\nD_sss = 1.0\n", "D_sss"),
    ("patch.mu_patch=-1.0", "[patch]\nmu_patch = -1.0\n", "mu_patch"),
    ("mechanics.activation=literally", '[mechanics]\nactivation = "literally"\n', "activation"),
    ("ep.mass_lumping=2", "[ep]\nmass_lumping = 2\n", "mass_lumping"),
    ("geometry.r_max=0", "[geometry]\nr_max = 0\n", "r_max"),
])
def test_set_rejects_bad_keys_and_values_like_a_scene_file(calls, capsys, tmp_path, setting, toml_text, key):
    assert cli.main(["run", "healthy_3d", "--set", setting]) == 2
    lines = _err_lines(capsys)
    assert len(lines) == 1, lines
    assert lines[0] == f"colontwin: error: --set {setting}: {_file_message(tmp_path, toml_text)}"
    assert key in lines[0]
    assert calls == []


def test_set_values_reach_the_scene(calls, capsys, tmp_path):
    out = tmp_path / "o"
    argv = ["run", "healthy_3d", "--quick", "--driver", "direct", "--out", str(out),
            "--set", "mechanics.p0=0.5", "--set", "ep.mass_lumping=true", "--set", "mechanics.activation=literal",
            "--set", 'mechanics.element="P1P1"', "--set", "patch.mu_patch=5", "--set", "geometry.r_max=2",
            "--t-end", "1.2", "--warmup", "16", "--H", "0.4"]
    assert cli.main(argv) == 0
    (scene, out_arg), kw = calls[0]
    assert (scene.mechanics.p0, scene.ep.mass_lumping, scene.mechanics.activation) == (0.5, True, "literal")
    assert (scene.mechanics.element, scene.patch.mu_patch, scene.geometry) == ("P1P1", 5.0, {"r_max": 2.0})
    assert (scene.run.t_end, scene.run.warmup, scene.run.H) == (1.2, 16.0, 0.4)
    assert scene.patch.patch_enabled is False  # the scene file's own value is kept
    assert scene.origin("mechanics", "p0") == "--set mechanics.p0=0.5"
    assert scene.origin("run", "t_end") == "--t-end 1.2"
    assert Path(out_arg) == out
    from colontwin.paths import repo_fmus_dir

    assert kw == {"preset": "quick", "driver": "direct", "t_end": 1.2, "progress": True, "log": False,
                  "fields": False, "fmu_dir": repo_fmus_dir()}
    stdout = capsys.readouterr().out
    assert stdout.startswith("healthy_3d: 3 steps to t = 1.2 s") and str(out) in stdout


def test_shorthands_and_set_in_order_last_wins(calls):
    assert cli.main(["run", "healthy_3d", "--t-end", "4", "--set", "run.t_end=8", "--no-progress"]) == 0
    assert calls[-1][0][0].run.t_end == 8.0
    assert calls[-1][1]["progress"] is False
    assert cli.main(["run", "healthy_3d", "--set", "run.t_end=8", "--t-end", "4"]) == 0
    assert calls[-1][0][0].run.t_end == 4.0


def test_quoted_and_bare_strings_are_the_same(calls):
    for value in ("literal", '"literal"', "'literal'"):
        assert cli.main(["run", "healthy_3d", "--set", f"mechanics.activation={value}"]) == 0
        assert calls[-1][0][0].mechanics.activation == "literal"


@pytest.mark.parametrize("argv, words", [
    (["--set", "run.H=0.25"], ["run.H = 0.25", "ep.dt = 0.1", "not a multiple"]),
    (["--H", "0.3", "--set", "ep.dt=0.2"], ["run.H = 0.3", "--H 0.3", "ep.dt = 0.2", "--set ep.dt=0.2"]),
    (["--H", "0.05"], ["run.H = 0.05", "ep.dt = 0.1"]),
    (["--t-end", "0.2"], ["run.t_end = 0.2", "shorter than one communication step"]),
    (["--set", "run.H"], ["--set run.H", "SECTION.KEY=VALUE"]),
    (["--t-end", "soon"], ["'t_end'", "must be a number", "'soon'"]),
    (["--set", "mechanics.p0=true"], ["'p0'", "must be a number"]),
])
def test_run_settings_fail_before_run_scene(calls, capsys, argv, words):
    assert cli.main(["run", "healthy_3d", *argv]) == 2
    lines = _err_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("colontwin: error: "), lines
    for w in words:
        assert w in lines[0]
    assert calls == []


def test_halving_below_dt_is_a_warning_and_quiet_keeps_only_warnings(calls, capsys):
    assert cli.main(["run", "healthy_3d", "--H", "0.2"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("colontwin: warning: scene healthy_3d: H / 2**max_halvings = 0.2 / 2**2 = 0.05 s")
    assert err[1].startswith("colontwin: healthy_3d: preset default, driver fmpy, 60 s coupled (H = 0.2 s)")
    assert cli.main(["-q", "run", "healthy_3d", "--H", "0.2"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("colontwin: warning: ")
    assert cli.main(["run", "healthy_3d", "--H", "0.8", "-q"]) == 0
    assert capsys.readouterr().err == ""
    assert calls[-1][1]["progress"] is False  # -q: no progress bar either


def test_verbose_logs_each_override(calls, capsys):
    assert cli.main(["run", "healthy_3d", "-v", "--set", "ep.dt=0.05"]) == 0
    assert "colontwin: --set ep.dt=0.05: ep.dt = 0.05" in capsys.readouterr().err


def test_missing_scene_and_bad_out(calls, capsys, tmp_path):
    assert cli.main(["run", "no_such_scene"]) == 2
    (line,) = _err_lines(capsys)
    assert line.startswith("colontwin: error: no scene 'no_such_scene': not a file and not in the catalogue")
    assert cli.main(["run", "helthy"]) == 2
    (line,) = _err_lines(capsys)
    assert line.startswith("colontwin: error: no scene 'helthy' (did you mean 'healthy'?)")
    f = tmp_path / "file"
    f.write_text("")
    assert cli.main(["run", "healthy_3d", "--out", str(f)]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert calls == []


def test_debug_shows_the_traceback(calls, capsys):
    assert cli.main(["run", "healthy_3d", "--set", "ep.D_sss=1", "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "SceneError" in err
    assert err.splitlines()[-1].startswith("colontwin: error: --set ep.D_sss=1: unknown key 'D_sss'")
    assert cli.main(["--debug", "run", "healthy_3d", "--set", "ep.D_sss=1"]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_a_failing_run_exits_1(monkeypatch, capsys, tmp_path):
    out = tmp_path / "run"

    def stub(scene, out_dir, preset, **kw):
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        (Path(out_dir) / "hrm.csv").write_text("t\n")
        raise RuntimeError("step at t = 0.8 s failed after 2 halvings of H: Newton diverged")

    monkeypatch.setattr(coupling, "run_scene", stub)
    assert cli.main(["run", "healthy_3d", "--out", str(out)]) == 1
    *info, line = _err_lines(capsys)
    assert len(info) == 1 and info[0].startswith("colontwin: healthy_3d: preset default")  # the INFO line
    assert line == (f"colontwin: run failed: step at t = 0.8 s failed after 2 halvings of H: Newton diverged; "
                    f"outputs so far in {out}/")
    assert cli.main(["run", "healthy_3d", "--out", str(out), "--debug"]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "Newton diverged" in err and err.splitlines()[-1].startswith("colontwin: run failed")

    def early(scene, out_dir, preset, **kw):
        raise KeyError("ColonEP")

    monkeypatch.setattr(coupling, "run_scene", early)
    assert cli.main(["-q", "run", "healthy_3d", "--out", str(tmp_path / "none")]) == 1
    assert _err_lines(capsys) == [f"colontwin: run failed: KeyError: 'ColonEP'; no outputs written in {tmp_path}/none/"]


def test_ctrl_c_during_a_run_exits_130(monkeypatch, capsys, tmp_path):
    def stub(scene, out_dir, preset, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(coupling, "run_scene", stub)
    assert cli.main(["-q", "run", "healthy_3d", "--out", str(tmp_path / "x")]) == 130
    assert _err_lines(capsys) == [f"colontwin: interrupted: no outputs written in {tmp_path}/x/"]


def test_scenes_lists_and_shows_the_resolved_scene(capsys, tmp_path):
    assert cli.main(["scenes"]) == 0
    listing = capsys.readouterr().out.splitlines()
    assert any(line.startswith("stiff_patch ") and "mu_p = 2 mu_t" in line for line in listing)
    assert cli.main(["scenes", "stiff_patch", "--set", "run.t_end=12"]) == 0
    text = capsys.readouterr().out
    for section in scenes.sections():
        assert (f"\n[{section}]\n" in text) is (section not in scenes.STUDIES)  # a study's section: only its own
    assert "\nmu_patch = 5.0  # * scene, default 2.5;" in text
    assert "\nt_end = 12.0  # * --set run.t_end=12, default 60.0;" in text
    assert "\nmu = 2.5  # kPa;" in text  # a default: no mark
    # the output is a scene file that resolves to the same values
    saved = tmp_path / "saved.toml"
    saved.write_text(text)
    tomllib.loads(text)
    again, orig = scenes.load(saved), scenes.load("stiff_patch", {"run": {"t_end": 12}})
    assert {k: v.values for k, v in again.sections.items()} == {k: v.values for k, v in orig.sections.items()}
    assert cli.main(["scenes", "--set", "run.t_end=1"]) == 2


def test_a_new_parameter_group_is_a_section(monkeypatch, calls, capsys):
    monkeypatch.setitem(parameters.GROUPS, "bolus", {"p_bolus": Param("p_bolus", 0.0, "kPa", "bolus pressure",
                                                                      lo=0)})
    assert cli.main(["run", "healthy_3d", "--set", "bolus.p_bolus=1.5"]) == 0
    scene = calls[-1][0][0]
    assert scene.section("bolus").p_bolus == scene.bolus.p_bolus == 1.5
    assert cli.main(["run", "healthy_3d", "--set", "bolus.p_bolus=-1"]) == 2
    assert "'p_bolus'" in capsys.readouterr().err
    assert cli.main(["scenes", "healthy_3d"]) == 0
    assert "\n[bolus]\np_bolus = 0.0  # kPa; bolus pressure\n" in capsys.readouterr().out


def _cli(*argv):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "colontwin.cli", *argv], capture_output=True, text=True, env=env,
                          timeout=120)


def test_subprocess_exit_status_and_one_line():
    r = _cli("run", "healthy_3d", "--set", "run.H=0.25")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.splitlines() == [r.stderr.strip()] and r.stderr.startswith("colontwin: error: scene healthy_3d: ")
    assert "Traceback" not in r.stderr
    r = _cli("run", "healthy_3d", "--set", "ep.D_sss=1", "--debug")
    assert r.returncode == 2 and "Traceback" in r.stderr
    r = _cli("run", "healthy_3d", "--preset", "huge")  # argparse's own usage error: exit 2 as well
    assert r.returncode == 2 and "invalid choice" in r.stderr


def test_healthy_runs_the_fronts_default_on_the_eps_mesh(calls, capsys):
    """`colontwin run healthy`: the section mechanics with the axial EP; the 3-D mesh (which only carries the fields)
    is --preset's. With a 3-D EP mesh (`--set ep.mesh_preset=fine`) the run's 3-D mesh is the EP's (said in one
    line); `--set ep.mesh_preset=same` runs the EP on --preset's mesh."""
    for argv, preset in ((["run", "healthy"], "default"), (["run", "healthy", "--quick"], "quick")):
        assert cli.main(argv) == 0
        err = _err_lines(capsys)
        assert calls[-1][1]["preset"] == preset, argv
        assert err[-1].startswith(f"colontwin: healthy: preset {preset}, driver fmpy, 60 s coupled (H = 0.05 s)")
    assert cli.main(["run", "healthy", "--quick", "--set", "ep.mesh_preset=fine"]) == 0
    err = _err_lines(capsys)
    assert calls[-1][1]["preset"] == "fine"
    assert any("has no 3-D mesh of its own: the run's 3-D mesh is the EP's, ep.mesh_preset = 'fine'" in e
               for e in err), err
    assert cli.main(["run", "healthy", "--quick", "--set", "ep.mesh_preset=same"]) == 0
    assert calls[-1][1]["preset"] == "quick"
