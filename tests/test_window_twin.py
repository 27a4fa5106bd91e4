"""The 3-D window as the twin's mechanics model (``[mechanics] model = "window"``, colontwin.twin.window): the patch
scenes resolve to it with the axial EP; its lumen load is the follower pressure on both solvers (a uniform lumen
pressure q equals p0 + q); a restored state steps again to the same outputs; u_s reaches the window's nodes exactly
where it is linear. FMU equals component: tests/test_colon_fmus.py; the FMI master equals the in-process loop on the window EP, whose
ColonEP state rolls back exactly."""

from __future__ import annotations

from pathlib import Path

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from colontwin import scenes
from colontwin.errors import SceneError

#: the window's coarsest level: 2 layers, 0.5 cm along z, 1 cm around (the patch scenes default to 6, 0.125, 8), its
#: half of the mirror symmetry (the whole window under the FMI master: tests/test_colon_fmus.py)
COARSE = {"window_cells": 2, "window_mesh_size": 0.5, "window_aspect": 2.0, "window_mirror": True}
Q = 0.2  # kPa


@pytest.fixture(scope="module")
def component():
    from colontwin.geometry import build_preset
    from colontwin.lumen import cell_centres
    from colontwin.manometry import sensor_z
    from colontwin.twin.axial import axial_nodes
    from colontwin.twin.window import WindowMechanicsComponent

    scene = scenes.load("stiff_patch", {"mechanics": COARSE})
    geo = build_preset("quick", patch=scene.patch_spec())
    z_s = axial_nodes(geo.length, 400)
    comp = WindowMechanicsComponent(geo, scene.mechanics_params(), sensor_z=sensor_z(geo.length),
                                    z_profile=cell_centres(geo.length, 50), lumen_load=True, u_s_z=z_s)
    comp.initialize()
    yield comp, z_s, geo
    comp.close()


def _outputs(comp) -> dict:
    return {k: comp.blocks[k].copy() for k in ("p_sensor", "r_inner", "r_outer", "r_profile", "displacement")}


def test_uniform_lumen_pressure_is_p0(component):
    comp, z_s, _ = component
    comp.blocks["u_s"][:] = 0.0
    comp.blocks["p_lumen_profile"][:] = Q
    comp.step(0.0, 0.05)
    loaded = _outputs(comp)
    assert loaded["r_inner"].min() > 2.5 + 1e-3  # the pressure inflates the whole tube, the window's rings too
    comp.blocks["p_lumen_profile"][:] = 0.0
    p0 = float(comp.mech.window.p0)
    comp.update_params({"p0": p0 + Q})
    comp.step(0.05, 0.05)
    for name, value in _outputs(comp).items():
        assert np.abs(value - loaded[name]).max() <= 1e-7 * max(1.0, np.abs(value).max()), name
    comp.update_params({"p0": p0})


def test_restored_state_steps_to_the_same_outputs(component):
    comp, z_s, geo = component
    comp.blocks["p_lumen_profile"][:] = 0.0
    comp.blocks["u_s"][:] = 0.8 * np.exp(-((z_s - 24.0) / 3.0) ** 2)  # a contraction ring over the patch
    comp.step(0.1, 0.05)
    state, first = comp.get_state(), _outputs(comp)
    inside = comp.sensors.inside
    assert inside.sum() >= 5 and first["r_inner"][inside].min() < 2.4
    # the run mesh's nodes read the window inside [z_a, z_b] (its mesh is local, z - z_a) and the section outside:
    # within 1 cm of the window's ends, 2.5 cm from the patch, both carry the same displacement
    from colontwin.transfer import SectionRevolve

    x = comp._revolve_points
    section = SectionRevolve(comp.mech.section.V_u, x)(comp.mech.section.model.u).ravel()
    u = first["displacement"].reshape(-1, 3)[comp.perm].ravel()
    z_a, z_b = comp.mech.z_a, comp.mech.z_b
    ends = np.repeat(((x[:, 2] > z_a) & (x[:, 2] < z_a + 1.0)) | ((x[:, 2] < z_b) & (x[:, 2] > z_b - 1.0)), 3)
    assert ends.sum() > 30 and np.abs(u - section)[ends].max() < 0.005 * np.abs(u).max()
    patch = np.repeat(np.abs(x[:, 2] - 25.0) < 1.0, 3)  # over the stiff patch the window differs from the section
    assert np.abs(u - section)[patch].max() > 10 * np.abs(u - section)[ends].max()
    wave = 0.8 * np.exp(-((z_s - 27.0) / 3.0) ** 2)
    comp.blocks["u_s"][:] = wave
    comp.step(0.15, 0.05)
    moved = _outputs(comp)
    comp.set_state(state)
    assert all(np.array_equal(comp.blocks[k], v) for k, v in first.items())  # set_state republishes exactly
    comp.blocks["u_s"][:] = wave
    comp.step(0.15, 0.05)
    for name, value in _outputs(comp).items():
        assert np.abs(value - moved[name]).max() <= 1e-7 * max(1.0, np.abs(value).max()), name


def test_point_input_is_exact_for_a_linear_field(component):
    from dolfinx import fem

    from colontwin.transfer import PointInput, node_permutation

    comp, z_s, geo = component
    V3 = fem.functionspace(geo.mesh, ("Lagrange", 1))
    n = V3.dofmap.index_map.size_local
    perm = node_permutation(V3, n)
    x = V3.tabulate_dof_coordinates()[:n]
    block = np.empty(n)
    block[perm] = 0.02 * x[:, 2] + 0.1 * x[:, 0]  # linear in the reference coordinates
    points = comp.mech.x_window[::7]
    if geo.geometry_order == 1:
        got = PointInput(V3, perm, points)(block)
        assert np.abs(got - (0.02 * points[:, 2] + 0.1 * points[:, 0])).max() < 1e-10
    axial = PointInput(V3, perm, points, z_s)(0.02 * z_s)
    assert np.abs(axial - 0.02 * points[:, 2]).max() < 1e-12


def test_the_patch_scenes_resolve_to_the_window_on_the_axial_ep():
    for name in ("stiff_patch", "soft_patch", "stiff_patch_r2", "soft_patch_r2", "healthy_window"):
        plan = scenes.resolve_plan(scenes.load(name), "quick")
        assert (plan.mechanics_model, plan.ep_preset, plan.u_s_axial) == ("window", "axial", True), name
        assert plan.configuration["window_cells"] == 6 and plan.configuration["section_cells"] == 4
        assert plan.configuration["window_mirror"] is True, name  # the half window (the patch front's default)
    with pytest.raises(SceneError, match="multiple of 90 degrees"):  # the cut faces' condition is one component
        scenes.load("stiff_patch", {"geometry": {"center_angle": 45.0}})
    scenes.load("stiff_patch", {"geometry": {"center_angle": 45.0}, "mechanics": {"window_mirror": False}})
    with pytest.raises(SceneError, match="runs on one rank"):
        scenes.load("stiff_patch", {"run": {"fmu_ranks": 2}})
    with pytest.raises(SceneError, match="outside the tube"):
        scenes.load("stiff_patch", {"mechanics": {"window_margin": 30.0}})
    with pytest.raises(SceneError, match="depends on z alone"):  # a non-cellularized patch needs a 3-D EP
        scenes.resolve_plan(scenes.load("non_cellularized", {"mechanics": {"model": "window"},
                                                             "ep": {"mesh_preset": "axial"}}), "quick")
    plan = scenes.resolve_plan(scenes.load("non_cellularized"), "quick")  # ... the window EP around it
    assert (plan.mechanics_model, plan.ep_preset, plan.ep_axial_cells, plan.u_s_axial) == ("window", "window", 1600, False)
    with pytest.raises(SceneError, match="needs \\[mechanics\\] model = 'window'"):  # it shares the mechanics' window
        scenes.resolve_plan(scenes.load("non_cellularized", {"mechanics": {"model": "full"}}), "quick")
    # the window EP: the mechanics' window, reaching [ep] window_distal further distally, at most to the tube's end
    from colontwin.mechanics.window import window_bounds
    from colontwin.twin.ep_window import ep_window_bounds

    sc = scenes.load("non_cellularized")
    assert window_bounds(sc.patch_spec(), 2.5, 50.0) == (19.5, 30.5) and ep_window_bounds(sc, 50.0) == (19.5, 50.0)
    assert ep_window_bounds(scenes.load("non_cellularized", {"ep": {"window_distal": 5.0}}), 50.0) == (19.5, 35.5)
    assert ep_window_bounds(scenes.load("non_cellularized", {"ep": {"window_distal": 0.0}}), 50.0) == (19.5, 30.5)
    with pytest.raises(SceneError, match="window_distal"):
        scenes.load("non_cellularized", {"ep": {"window_distal": -1.0}})


def test_a_window_run_states_the_patch_front_error():
    from colontwin.coupling.expected import expected_error, load_front

    plan = scenes.resolve_plan(scenes.load("stiff_patch"), "quick")
    e = expected_error(plan.configuration, "stiff_patch")
    assert e["variant"] == "layers6-half" and "layers6-z" in e["against"] and "not H" in e["covers"]  # the half window
    assert 0 < e["lame_rel_l2"] < 0.05 and 0 < e["patch_effect_rel_l2"] < 0.05  # the front's 5 % target
    assert 0 < e["healthy"]["r_max_3"]["lame_rel_l2"] < 0.05  # the healthy twin against the converged section
    assert expected_error({**plan.configuration, "window_mirror": False}, "stiff_patch")["variant"] == "layers6"
    other = expected_error({**plan.configuration, "window_cells": 3}, "stiff_patch")
    assert other["variant"] is None and "not measured" in other["note"]
    assert load_front() is not None  # the healthy front is untouched


def test_a_window_ep_run_states_the_window_ep_front():
    """non_cellularized (the window EP) states the window EP front's row at its EP mesh and the section rule's
    measured error, besides the mechanics'."""
    import json

    from colontwin.coupling.expected import EP_WINDOW_FRONT, SECTION_RULE, expected_error

    plan = scenes.resolve_plan(scenes.load("non_cellularized"), "quick")
    assert plan.configuration["ep_window_mesh_size"] == 0.125 and plan.configuration["ep_window_layers"] == 4
    e = expected_error(plan.configuration, "non_cellularized")["ep_window"]
    rows = {r["level"]: r for r in json.loads(EP_WINDOW_FRONT.read_text())["rows"]}
    # the default window EP reaches the tube's distal end: its row, whose remaining cut is the proximal margin
    assert e["level"] == "h0.125-end" and e["reaches_end"] and "not the EP's dt" in e["covers"]
    assert 0 < e["proximal_margin_rel_l2"] < e["mesh_rel_l2"] == rows["h0.125"]["mesh_rel_l2"]
    # and its mesh's layers through the wall (4 against 8), the larger lever (measured: 13.4 %, the cells 1.0 %)
    assert e["layers_rel_l2"] == rows["h0.125"]["layers_rel_l2"] > 5 * e["mesh_rel_l2"]
    short = expected_error({**plan.configuration, "ep_window_distal": 0.0}, "non_cellularized")["ep_window"]
    assert short["level"] == "h0.125" and short["distal_end_rel_l2"] > 5 * short["mesh_rel_l2"]  # the cut-off wake
    assert expected_error({**plan.configuration, "ep_window_distal": 5.0}, "non_cellularized")["ep_window"]["level"] is None
    other = expected_error({**plan.configuration, "ep_window_layers": 3}, "non_cellularized")["ep_window"]
    assert other["level"] is None and "not measured" in other["note"]
    stiff = expected_error(scenes.resolve_plan(scenes.load("stiff_patch"), "quick").configuration, "stiff_patch")
    assert "ep_window" not in stiff and "section_rule" not in stiff  # the axial EP: no wave varying in the angle
    # the mechanics: non_cellularized's own row, its default against its stored patch reference
    mech = expected_error(plan.configuration, "non_cellularized")
    prov = json.loads((Path(__file__).parents[1] / "benchmarks" / "reference" / "non_cellularized_window"
                       / "provenance.json").read_text())
    assert mech["variant"] == "default" and "non_cellularized_window" in mech["against"] and "not H" in mech["covers"]
    assert mech["patch_effect_rel_l2"] == prov["relative_l2_against_the_reference"]["default"]["patch_effect"] > 0
    rule = expected_error(plan.configuration, "non_cellularized")["section_rule"]
    assert rule == json.loads(SECTION_RULE.read_text()) and "3-D window" in rule["covers"]
    # the stored measurement: the floor (a uniform u_s) below the rule's error, below the earlier rule's
    assert rule["floor"]["displacement_rel"][1] < rule["displacement_rel"][0] < rule["displacement_rel"][1] < 0.05
    assert rule["before"]["displacement_rel"][0] > 5 * rule["displacement_rel"][1]


#: non_cellularized on the window EP's coarsest mesh (0.5 cm, 2 layers) and the mechanics' COARSE window, 16 s of warm-up,
#: 4 steps of 0.1 s (the FMI path is that of every level)
WINDOW_EP_SMALL = {"ep": {"window_mesh_size": 0.5, "window_layers": 2, "dt": 0.1, "axial_cells": 200},
                   "mechanics": {**COARSE, "section_cells": 2}, "run": {"warmup": 16.0, "t_end": 0.4, "H": 0.1}}


def test_fmi_master_equals_the_inprocess_loop_with_the_window_ep(tmp_path):
    """`colontwin run non_cellularized` on the window EP through the FMUs (a subprocess: the FMI master, which also
    rolls ColonEP's state back once and steps again to the same blocks) and in process: the same maps to round-off."""
    import subprocess
    import sys

    from colontwin.coupling.scene import run_scene

    code = ("import sys; from pathlib import Path; import numpy as np; from colontwin import scenes; "
            "from colontwin.coupling.scene import run_scene; from colontwin.coupling.fmpy_backend import FmuStepper; "
            "from colontwin.paths import repo_fmus_dir; from colontwin.twin.specs import ensure_fmus; "
            f"scene = scenes.load('non_cellularized', {WINDOW_EP_SMALL!r}); "
            "fmus = ensure_fmus(scenes.resolve_plan(scene, 'quick'), scene, sys.argv[2], repo_fmus_dir()); "
            "run_scene(scene, sys.argv[1], 'quick', driver='fmpy', progress=False, fmus=fmus); "
            "ep = FmuStepper(fmus['ColonEP'], 'ep', Path(sys.argv[2])); "
            "ep.initialize({**scene.ep.as_dict(), 'patch_enabled': True, 'warmup': 16.0}); "
            "before = ep.get_block('u_s'); state = ep.slave.getFMUstate(); ep.slave.doStep(0.0, 0.1); "
            "first = ep.get_block('u_s'); assert np.abs(first - before).max() > 1e-3; "
            "ep.slave.setFMUstate(state); ep.slave.doStep(0.0, 0.1); "
            "assert np.array_equal(ep.get_block('u_s'), first) and ep.get('last_error') == ''; "
            "ep.slave.freeFMUstate(state); ep.close()")
    fmu = subprocess.run([sys.executable, "-c", code, str(tmp_path / "fmu"), str(tmp_path / "fmus")],
                         capture_output=True, text=True)
    assert fmu.returncode == 0, fmu.stderr[-3000:]
    run_scene(scenes.load("non_cellularized", WINDOW_EP_SMALL), tmp_path / "direct", "quick", driver="direct",
              progress=False)
    for name in ("hrm.csv", "hrm_lame.csv"):
        a = np.loadtxt(tmp_path / "fmu" / name, delimiter=",", skiprows=1)
        b = np.loadtxt(tmp_path / "direct" / name, delimiter=",", skiprows=1)
        assert a.shape == b.shape == (4, 37)
        assert np.abs(b[:, 1:]).max() > 1e-4  # the wall moves: not a comparison of zeros
        assert np.allclose(a, b, rtol=1e-10, atol=1e-12), name
