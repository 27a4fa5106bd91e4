"""The stress table's cheap rows (benchmarks/stress.py, issue 13; the rows in stress_rows.py, run and judged by
stress_runner.py) and the fixes they led to.

* The solvers' own limits are scene errors before anything is built: EP dt past the explicit-reaction limit
  dt* = 2 / (k_s (1 - a_s) + D_si) = 0.2062 s (0.1375 s with a patch reaction factor 1.5), and the literal eq. 4
  activation with alpha_c = 0.4 (alpha gamma_max >= 1: F_a singular; the error gives the limit 1 / 2.95 = 0.339).
* EP with mechano-electric feedback refuses a NaN displacement and one that inverts cells, unchanged (it used to
  take the NaN and write NaN potentials).
* The lumen's error on a bad r_profile names the block and where; a failed mechanics solve says how far it got
  (the p0 reached).
* The rows themselves, each a subprocess (``colontwin run`` or an fmpy host) with a timeout: exit status, one line,
  no traceback, no NaN in any output, the message naming the limit.
"""

from __future__ import annotations

import sys
from pathlib import Path

import dolfinx_solver  # noqa: F401

import dolfinx
import numpy as np
import pytest
from mpi4py import MPI

from colontwin import scenes
from colontwin.ep import EPSolver, max_stable_dt

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))  # the table's rows and runner (modules, not the benchmark script)
import stress_rows  # noqa: E402
import stress_runner as stress  # noqa: E402

ROWS = {r.key: r for r in stress_rows.ROWS}


# --- the fixes, in process --------------------------------------------------------------------------------------

def test_solver_limits_are_scene_errors():
    assert abs(max_stable_dt() - 2 * 2.785293563405282 / (10.0 * (1 - 0.06) + 0.3)) < 1e-12  # default: strang
    assert abs(max_stable_dt({"scheme": "paper"}) - 0.2062) < 5e-5
    with pytest.raises(scenes.SceneError, match=r"scene healthy_3d: EP dt = 0\.6 s exceeds the explicit-reaction "
                                                r"stability limit 0\.5743 s of scheme 'strang'"):
        scenes.load("healthy_3d", {"ep": {"dt": 0.6}, "run": {"H": 1.2, "max_halvings": 1}})
    with pytest.raises(scenes.SceneError, match=r"stability limit 0\.2062 s of scheme 'paper'"):
        scenes.load("healthy_3d", {"ep": {"dt": 0.25, "scheme": "paper"}, "run": {"H": 0.5, "max_halvings": 1}})
    patch = {"patch": {"patch_enabled": True}, "ep": {"dt": 0.4, "reaction_patch_factor": 1.5}, "run": {"H": 0.4}}
    with pytest.raises(scenes.SceneError, match=r"stability limit 0\.3829 s .*reaction_patch_factor 1\.5"):
        scenes.load("healthy_3d", patch)
    assert scenes.load("healthy_3d", {**patch, "patch": {"patch_enabled": False}}).ep.dt == 0.4  # factor not used
    with pytest.raises(scenes.SceneError, match=r"alpha_c = 0\.4 .*F_a is singular; the limit is "
                                                r"alpha_c < 1 / 2\.95 = 0\.339"):
        scenes.load("healthy_3d", {"mechanics": {"activation": "literal", "alpha_c": 0.4}})
    assert scenes.load("healthy_3d", {"mechanics": {"activation": "literal", "alpha_c": 0.33}}).mechanics.alpha_c == 0.33
    with pytest.raises(scenes.SceneError, match=r"'alpha_l' must be < 1, got 1\.0 \(F_a = I - gamma alpha n \(x\) n "
                                                r"is singular where 1 - gamma alpha = 0"):
        scenes.load("healthy_3d", {"mechanics": {"alpha_l": 1.0}})
    # EP alone builds no mechanics: its F_a limit does not apply
    assert scenes.load("entrainment", {"mechanics": {"activation": "literal", "alpha_c": 0.4}}).run.mode == "ep_only"


def test_ep_feedback_refuses_nan_and_inverting_displacements():
    mesh = dolfinx.mesh.create_unit_cube(MPI.COMM_WORLD, 3, 3, 3)
    s = EPSolver(mesh, {"mechano_electric_feedback": True})
    X = s.V.tabulate_dof_coordinates()[: s.n_nodes]
    s.u_s.x.array[:] = 0.5
    A0 = s.diffusion.A["s"].copy()
    bad = np.zeros_like(X)
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"displacement contains NaN or infinite values \(at 1 of 64 nodes\)"):
        s.set_displacement(bad)
    with pytest.raises(ValueError, match=r"inverts cells: det\(I \+ grad d\) = -1 <= 0"):
        s.set_displacement(-2.0 * X)  # x = -X: F = -I, det F = -1
    assert np.all(s.displacement.x.array == 0.0) and (s.diffusion.A["s"] - A0).norm() == 0.0  # unchanged
    s.set_displacement(0.1 * X)  # a stretch is fine
    s.step()
    assert np.all(np.isfinite(s.u_s.x.array))
    s.close()


def test_lumen_and_mechanics_messages_say_where():
    from colontwin.lumen import LubricationLumen, cell_centres
    from colontwin.mechanics.continuation import _reached

    z = cell_centres(50.0, 10)
    lum = LubricationLumen(z, np.full(10, 2.5))
    r = np.full(10, 2.5)
    r[4:] = np.nan
    with pytest.raises(ValueError, match=r"'r_new' \(the wall's inner radii, block r_profile\) must be finite: "
                                         r"NaN/inf at 6 of 10 stations, the first at z = 22\.5 cm"):
        lum.step(r, 0.4)
    assert _reached(0.375, 0.0, -1.0) == ("converged up to 0.375 of the step's input change: p0 = -0.375 kPa of "
                                          "the -1 kPa asked")
    assert _reached(0.5, 0.2, 0.2) == "converged up to 0.5 of the step's input change"


# --- the cheap rows, through the face (subprocesses) ---------------------------------------------------------------

ERRORS = [k for k, r in ROWS.items() if r.cheap and r.kind == "run" and r.expect == ("error",)]


@pytest.mark.parametrize("key", ERRORS)
def test_bad_settings_are_one_line_errors_naming_the_limit(key, tmp_path):
    row = ROWS[key]
    res = stress.run_row(row, tmp_path)
    assert res["outcome"] == "error" and res["expected"], res
    assert res["defects"] == [], res
    assert res["message"].startswith("colontwin: error: ") and res["wall_s"] < 60
    assert not (tmp_path / key).exists() or not any((tmp_path / key).iterdir())  # nothing built or written


@pytest.fixture(scope="module")
def fmus():
    return stress.built_fmus()


def test_bad_input_blocks_into_each_fmu(fmus, tmp_path):
    rows = [r for r in stress_rows.ROWS if r.kind == "host"]
    assert {r.args[0] for r in rows} == {"ColonEP", "ColonMechanics", "ColonLumen"}
    results = stress.run_hosts(rows, tmp_path, fmus)
    for row in rows:
        res = results[row.key]
        assert res["defects"] == [] and res["expected"], res  # host exit 0, finite outputs, a good step after
        assert res["outcome"] == row.expect[0]
        if res["outcome"] == "refused":
            assert res["message"].startswith(f"{row.args[0]}: step t = 0 s, h = 0.4 s failed"), res


@pytest.mark.parametrize("key", ["mesh-missing", "mesh-corrupt"])
def test_broken_mesh_resource_is_a_clear_run_failure(fmus, key, tmp_path):
    res = stress.run_row(ROWS[key], tmp_path, fmus)
    assert res["outcome"] == "run failed", res
    assert res["defects"] == [], res  # incl. a summary.json saying the set-up failed
    name = ROWS[key].args[0]
    assert f"{name}: {name}.fmu failed to instantiate: " in res["message"], res["message"]
    assert "colon.msh" in res["message"]


def test_every_checkpoint_corrupt_is_an_error(tmp_path):
    res = stress.run_row(ROWS["ckpt-all"], tmp_path)
    assert res["outcome"] == "error" and res["defects"] == [], res
    assert "no usable checkpoint" in res["message"] and "step_000001.ckpt is truncated or corrupt" in res["message"]
    assert res["csv"]["hrm.csv"]["rows"] == 1  # the run's row is still there
