"""ColonLumen in the twin: the catheter reading of a coupled run is the lubrication pressure of the wall motion the
run recorded, and the FMU alone equals its block component.

* One-way coupling (quick mesh, P1/P1, 3 steps after a 16 s warm-up): hrm.csv (the catheter) equals a fresh
  :class:`colontwin.lumen.LubricationLumen` fed the r_profile rows of profile.csv (from the first row on: the run's
  lumen starts in the wall's start-up equilibrium, which profile.csv does not hold), to the CSV's 6 digits; the
  Lame estimate is in hrm_lame.csv; a contracting ring raises the catheter pressure (the reading is positive).
* The Lame map equals the committed reference of the same run (regression).
* ColonLumen.fmu under fmpy in a foreign host, with a prescribed squeeze: p_sensor equals the component's.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
from conftest import QUICK_HEALTHY_3D  # noqa: E402
from toy import run_host  # noqa: E402

from colontwin import scenes  # noqa: E402

OVERRIDES = QUICK_HEALTHY_3D  # the shared in-process run (conftest.py) is this scene's


def _csv(path, skip=1):
    return np.loadtxt(path, delimiter=",", skiprows=skip, ndmin=2)


@pytest.fixture(scope="module")
def run(quick_healthy_3d_direct):
    """The in-process run of OVERRIDES (shared with tests/test_coupled.py: conftest.py)."""
    return quick_healthy_3d_direct


def test_catheter_map_is_the_lubrication_pressure_of_the_recorded_wall(run):
    from colontwin.lumen import lumen_from_parameters
    from colontwin.manometry import sensor_z

    out, summary = run
    assert summary["reading"] == "catheter (lumen)" and summary["lumen"]["coupling"] == "one_way"
    z_profile = np.array((out / "profile.csv").read_text().splitlines()[0].split(",")[1:], dtype=float)
    profile, catheter, lame = _csv(out / "profile.csv", 2), _csv(out / "hrm.csv"), _csv(out / "hrm_lame.csv")
    assert profile.shape[1] - 1 == z_profile.size == summary["lumen"]["n_profile"]
    # the run's lumen starts at rest in the wall's start-up equilibrium (not recorded): replay from the first row
    lumen = lumen_from_parameters(profile[0, 1:], summary["lumen"], length=50.0)
    assert np.allclose(lumen.z, z_profile, atol=1e-4)
    t_prev, z = profile[0, 0], sensor_z(50.0)
    for row, p_row in zip(profile[1:], catheter[1:]):
        lumen.step(row[1:], row[0] - t_prev)
        t_prev = row[0]
        # hrm.csv holds 6 digits: the recomputed catheter reading agrees to that
        assert np.abs(lumen.pressure_at(z) - p_row[1:]).max() <= 1e-5 * np.abs(p_row[1:]).max()
    assert np.abs(profile[:, 1:] - 2.5).max() > 1e-3, "the wall must move"
    assert catheter[:, 1:].max() > 0.1, "a contracting ring pressurises the content"
    assert not np.allclose(catheter[:, 1:], lame[:, 1:])
    assert summary["timings"]["lumen_s"] < 0.01 * summary["timings"]["mechanics_s"]


def test_lame_map_unchanged_against_the_committed_reference(run):
    """Regression: the Lame map of this run against tests/data/lame_regression_quick_p1.csv (written by this very
    run at commit 52c5b6e, solver 'default' with re-solves to 1e-6; 6 digits; rewritten on branch mpi, still with
    re-solves to 1e-6, when a sensor point on a facet shared by cells began to read their mean: 1.8e-2 kPa at most,
    docs/model/manometry.md; rewritten once more when the EP's default scheme became the second-order 'strang',
    whose warmed-up state differs from eq. 18's: up to 0.1 kPa at t = 0.8 s, docs/model/ep.md). gmsh 4.15.2 meshes the
    quick preset in one of two ways depending on the machine (docs/model/geometry.md, 'Meshes differ between
    machines'): 3637 vertices here (tests/data/lame_regression_quick_p1_3637.csv, byte-equal to the map recorded
    before the pin), another on the machine that recorded lame_regression_quick_p1.csv (0.031 kPa apart). The
    reference is the one recorded on this run's mesh. Tolerance 2e-4 of
    the peak: the re-solve tolerance 1e-3 costs ~1e-4 of the peak (docs/model.md, mechanics) plus the CSV rounding;
    a change of the model or of the mesh shows as >1e-2."""
    from colontwin.geometry import build_preset

    out, _ = run
    vertices = build_preset("quick").mesh.topology.index_map(0).size_global  # cached by the run
    data = Path(__file__).parent / "data"
    recorded = data / f"lame_regression_quick_p1_{vertices}.csv"
    ref = _csv(recorded if recorded.exists() else data / "lame_regression_quick_p1.csv")
    lame = _csv(out / "hrm_lame.csv")
    assert lame.shape == ref.shape and np.allclose(lame[:, 0], ref[:, 0])
    assert np.abs(lame[:, 1:] - ref[:, 1:]).max() <= 2e-4 * np.abs(ref[:, 1:]).max()


def test_lumen_fmu_alone_equals_its_component(tmp_path):
    from colontwin.lumen import cell_centres
    from colontwin.manometry import sensor_z
    from colontwin.paths import repo_fmus_dir
    from colontwin.twin.components import LumenComponent
    from colontwin.twin.specs import ensure_fmus

    scene = scenes.load("healthy_3d", {"lumen": {"n_profile": 40, "viscosity": 3.0}})
    fmu = ensure_fmus(scenes.resolve_plan(scene, "quick"), scene, tmp_path, repo_fmus_dir())["ColonLumen"]
    z = cell_centres(50.0, 40)
    steps = [2.5 - 0.4 * np.exp(-(((z - 10.0 - 5.0 * k) / 3.0) ** 2)) for k in range(1, 6)]
    np.save(tmp_path / "r.npy", np.array(steps))
    out = tmp_path / "lumen.npy"
    proc = run_host("host_lumen_fmu.py", fmu, tmp_path / "r.npy", 0.4, 3.0, out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    comp = LumenComponent(50.0, 2.5, scene.section("lumen").as_dict(), sensor_z=sensor_z(50.0))
    ref = []
    for r in steps:
        comp.blocks["r_profile"][:] = r
        comp.step(0.0, 0.4)
        ref.append(comp.blocks["p_sensor"].copy())
    assert np.array_equal(np.load(out), np.array(ref))
    assert np.array(ref).max() > 0.05  # a travelling ring pressurises the content ahead of it
