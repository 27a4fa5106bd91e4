"""Algorithm 1 end to end: the fmpy master over the two FMUs agrees with the in-process loop to round-off (from the
start-up equilibrium on), records what it ran, and a wall that cannot start is reported with the solver's reason."""

import json

import numpy as np
import pytest
from conftest import QUICK_HEALTHY_3D  # noqa: E402

from colontwin import scenes
from colontwin.coupling import CouplingError, run_scene

# A short, cheap but active run: 16 s of EP-only warm-up so a slow wave is under way, then 3 coupled steps on the
# quick mesh with the P1/P1 element (the P2/P1 default costs ~10x more per solve; the coupling is the same).
OVERRIDES = QUICK_HEALTHY_3D  # the shared in-process run (conftest.py) is this scene's


@pytest.fixture(scope="module")
def fmus(healthy_3d_fmus):
    return healthy_3d_fmus  # conftest.py: built once a session


def _read(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], data[:, 1:]


def test_master_matches_direct_loop(fmus, tmp_path, quick_healthy_3d_direct):
    direct, s_direct = quick_healthy_3d_direct
    scene = scenes.load("healthy_3d", OVERRIDES)
    s_master = run_scene(scene, tmp_path / "master", fmus=fmus, progress=False, fields=True)
    t_d, p_d = _read(direct / "hrm.csv")
    t_m, p_m = _read(tmp_path / "master" / "hrm.csv")
    assert np.allclose(t_d, [0.4, 0.8, 1.2]) and np.allclose(t_m, t_d)
    assert s_direct["steps"]["mechanics_solves"] == 3, "the warm-up must leave an active wave"
    assert np.abs(p_d).max() > 1e-3, "active contraction must load the sensors"
    assert np.max(np.abs(p_m - p_d)) <= 1e-9 * max(1.0, np.abs(p_d).max())
    _, lame_d = _read(direct / "hrm_lame.csv")  # the catalogue's scenes have a lumen: both readings
    _, lame_m = _read(tmp_path / "master" / "hrm_lame.csv")
    assert np.max(np.abs(lame_m - lame_d)) <= 1e-9 * max(1.0, np.abs(lame_d).max())
    for s in (s_direct, s_master):
        assert s["status"] == "completed" and s["rows"] == 3
    summary = json.loads((tmp_path / "master" / "summary.json").read_text())
    assert {"ep_s", "mechanics_s", "exchange_s", "io_s"} <= set(summary["timings"])
    assert summary["steps"]["ep_steps"] == 12
    # P1P1 at H = 0.4 s on quick is not on the stored front (its rows are the healthy section's): the run says so
    e = summary["expected_error"]
    assert e["variant"] is None and "not measured for this configuration" in e["note"] and "P1P1" in e["note"]
    assert (tmp_path / "master" / "hrm.png").stat().st_size > 10_000
    assert (tmp_path / "master" / "fields" / "displacement.bp").is_dir()  # asked for: ParaView fields


def test_master_matches_direct_loop_with_the_section(fmus, tmp_path):
    """mechanics.model = 'axisymmetric' under the fmpy master (ColonMechanics' parameter, the same FMUs) equals the
    in-process loop, and the summary names the configuration."""
    scene = scenes.load("healthy_3d", {**OVERRIDES, "mechanics": {"model": "axisymmetric"}})
    runs = {d: run_scene(scene, tmp_path / d, driver=d, progress=False, fmus=fmus) for d in ("direct", "fmpy")}
    for name in ("hrm.csv", "hrm_lame.csv"):
        _, p_d = _read(tmp_path / "direct" / name)
        _, p_m = _read(tmp_path / "fmpy" / name)
        assert np.abs(p_d).max() > 1e-3 and np.max(np.abs(p_m - p_d)) <= 1e-9 * np.abs(p_d).max(), name
    for s in runs.values():
        assert s["status"] == "completed" and s["rows"] == 3 and s["steps"]["mechanics_solves"] == 3
        assert s["configuration"]["model"] == "axisymmetric" and s["configuration"]["section_cells"] == 4


def test_failed_start_is_reported_with_the_solvers_reason(fmus, tmp_path):
    """p0 = -10^4 kPa: the wall's start-up equilibrium (at exitInitializationMode) cannot be solved; the run stops
    before its first step with the solver's reason (a failed step's rollback and halving: test_coupling_loop.py)."""
    scene = scenes.load("healthy_3d", {**OVERRIDES, "mechanics": {"element": "P1P1", "p0": -1e4}})
    with pytest.raises(CouplingError, match="start at t = 0 s failed: ColonMechanics") as info:
        run_scene(scene, tmp_path / "fail", fmus=fmus, progress=False)
    assert "DIVERGED" in str(info.value) or "INCOMPRESSIBILITY" in str(info.value) or "INVERTED" in str(info.value)
    summary = json.loads((tmp_path / "fail" / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["rows"] == 0 and "start at t = 0 s" in summary["error"]
