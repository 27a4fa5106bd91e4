"""colontwin.scenes.plan: the run plan, resolved once, holds the answers every run reads.

A table of scenes x overrides x presets with the components, the run's mesh, the EP's own mesh, the lumen coupling
and stations, the links and the axial exchange written out (the section mechanics takes the EP's 3-D mesh; a layered
mechanics mesh keeps the EP on its tetrahedral preset; the displacement goes back only with the feedback); the
sensors and stations are the manometry's and the lumen's; the plan is frozen, takes the command line's t_end,
refuses an EP mesh an EP-only run has no use for, gives each FMU the scene's values and states the front's
configuration; the bare plan (no scene) is what ``build_fmus.py`` builds without ``--scene``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from colontwin import scenes
from colontwin.geometry_layered import LAYERED_PRESETS
from colontwin.lumen import cell_centres
from colontwin.manometry import sensor_z

EP, MECH, LUMEN = "ColonEP", "ColonMechanics", "ColonLumen"
U_S, DISP = (EP, "u_s", MECH, "u_s"), (MECH, "displacement", EP, "displacement")
R_PROF, P_PROF = (MECH, "r_profile", LUMEN, "r_profile"), (LUMEN, "p_profile", MECH, "p_lumen_profile")
TWIN = (EP, MECH, LUMEN)
#: a patch scene on the 3-D mechanics and a 3-D EP (the patch scenes default to the window on the axial EP)
FULL = {"mechanics": {"model": "full"}, "ep": {"mesh_preset": "same"}}

#: (scene, overrides, --preset) -> (components, run's mesh, EP's own mesh, lumen coupling, stations, links, u_s at the
#: axial EP's nodes)
CASES = [
    ("healthy", {}, "quick", TWIN, "quick", "axial", "one_way", 200, (U_S, R_PROF), True),
    ("healthy", {}, "default", TWIN, "default", "axial", "one_way", 200, (U_S, R_PROF), True),
    ("healthy", {"ep": {"mesh_preset": "fine"}}, "quick", TWIN, "fine", None, "one_way", 200, (U_S, R_PROF), False),
    ("healthy_3d", {}, "quick", TWIN, "quick", None, "one_way", 100, (U_S, R_PROF), False),
    ("healthy_3d", {"ep": {"mesh_preset": "axial"}}, "quick", TWIN, "quick", "axial", "one_way", 100, (U_S, R_PROF),
     False),
    ("healthy_3d", {"lumen": {"coupling": "off"}}, "default", (EP, MECH), "default", None, "off", 0, (U_S,), False),
    ("healthy_3d", {"lumen": {"coupling": "two_way", "n_profile": 40}}, "quick", TWIN, "quick", None, "two_way", 40,
     (U_S, R_PROF, P_PROF), False),
    ("healthy_3d", {"ep": {"mesh_preset": "default"}}, "quick", TWIN, "quick", "default", "one_way", 100,
     (U_S, R_PROF), False),
    ("healthy_3d", {"ep": {"mesh_preset": "quick"}}, "quick", TWIN, "quick", None, "one_way", 100, (U_S, R_PROF), False),
    ("healthy_3d", {"ep": {"mechano_electric_feedback": True}}, "quick", TWIN, "quick", None, "one_way", 100,
     (U_S, DISP, R_PROF), False),
    ("stiff_patch", {}, "default", TWIN, "default", "axial", "one_way", 200, (U_S, R_PROF), True),  # the window
    ("stiff_patch", FULL, "default", TWIN, "default", None, "one_way", 200, (U_S, R_PROF), False),
    ("stiff_patch", FULL, "layered", TWIN, "layered", "default", "one_way", 200, (U_S, R_PROF), False),
    ("stiff_patch", FULL, "layered_quick", TWIN, "layered_quick", "quick", "one_way", 200, (U_S, R_PROF), False),
    ("stiff_patch", {**FULL, "ep": {"mesh_preset": "fine"}}, "layered", TWIN, "layered", "fine", "one_way", 200,
     (U_S, R_PROF), False),
    ("entrainment", {}, "quick", (EP,), "quick", None, "off", 0, (), False),
    ("entrainment", {}, "layered", (EP,), "layered", None, "off", 0, (), False),
    ("conduction_velocity", {}, "quick", (), "quick", None, "off", 0, (), False),
]


@pytest.mark.parametrize(("name", "overrides", "preset", "components", "mesh", "ep_mesh", "coupling", "n_profile",
                          "links", "u_s_axial"), CASES, ids=[f"{c[0]}-{k}-{c[2]}" for k, c in enumerate(CASES)])
def test_the_plan_of_a_scene(name, overrides, preset, components, mesh, ep_mesh, coupling, n_profile, links,
                             u_s_axial):
    scene = scenes.load(name, overrides)
    plan = scenes.resolve_plan(scene, preset)
    assert plan.components == components and plan.preset == mesh and plan.ep_preset == ep_mesh
    assert plan.lumen_coupling == coupling and plan.n_profile == n_profile and plan.links == links
    assert plan.has_lumen == (coupling != "off") and plan.two_way == (coupling == "two_way")
    assert plan.u_s_axial == u_s_axial and plan.ep_axial_cells == (int(scene.ep.axial_cells) if ep_mesh == "axial"
                                                                    else 0)
    assert plan.ep_mesh == (ep_mesh or mesh) and plan.ep_mesh_preset == scene.ep.mesh_preset
    assert plan.mode == scene.run.mode and plan.ep_only == (components == (EP,)) and plan.is_study == (components == ())
    assert np.array_equal(plan.sensor_z, sensor_z(50.0))
    assert np.array_equal(plan.z_profile, cell_centres(50.0, n_profile) if n_profile else [])
    assert plan.readings == (("catheter", "lame") if LUMEN in components else ("lame",) if MECH in components else ())
    assert (plan.H, plan.t_end, plan.warmup, plan.ep_dt) == (scene.run.H, scene.run.t_end, scene.run.warmup,
                                                             scene.ep.dt)
    if plan.mode == "coupled":  # the front's configuration: the meshes as the run resolves them
        assert plan.configuration["preset"] == mesh and plan.configuration["ep_preset"] == (ep_mesh or mesh)
        assert len(plan.configuration["settings_key"]) == 16
    else:
        assert plan.configuration is None


def test_every_layered_preset_keeps_the_ep_on_its_tetrahedral_mesh():
    scene = scenes.load("healthy_3d")
    for name, spec in LAYERED_PRESETS.items():
        assert scenes.resolve_plan(scene, name).ep_preset == spec["ep"] and spec["ep"] in ("quick", "default")


def test_the_plan_is_frozen_and_takes_the_command_lines_t_end():
    scene = scenes.load("healthy")
    plan = scenes.resolve_plan(scene, "quick", t_end=1.2)
    assert plan.t_end == 1.2 and plan.preset == "quick" and plan.mechanics_model == "axisymmetric"
    assert plan.ep_preset == "axial"  # the axial EP: the 3-D mesh only carries the fields
    assert plan.components == ("ColonEP", "ColonMechanics", "ColonLumen") and plan.readings == ("catheter", "lame")
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.H = 0.2
    with pytest.raises(TypeError):
        plan.parameters["ColonEP"]["dt"] = 1.0
    assert scene.lumen is scene.section("lumen")  # the lumen is a section of the scene like the others


def test_an_ep_only_run_refuses_another_ep_mesh():
    only = scenes.load("healthy_3d", {"ep": {"mesh_preset": "default"}, "run": {"mode": "ep_only"}})
    with pytest.raises(scenes.SceneError, match="EP-only run has no mechanics mesh; run it with --preset default"):
        scenes.resolve_plan(only, "quick")
    assert scenes.resolve_plan(only, "default").ep_preset is None


def test_the_plan_gives_each_fmu_the_scenes_values():
    scene = scenes.load("healthy_3d", {"run": {"fmu_ranks": 2, "warmup": 16.0}})
    values = scenes.resolve_plan(scene, "quick").parameters
    assert values[EP]["ranks"] == values[MECH]["ranks"] == 2 and "ranks" not in values[LUMEN]
    assert values[EP]["warmup"] == 16.0 and values[EP]["patch_enabled"] == scene.patch.patch_enabled
    assert dict(values[LUMEN]) == scene.section("lumen").as_dict()
    assert "ranks" not in scenes.resolve_plan(scenes.load("healthy_3d")).parameters[MECH]  # 1: the FMUs' default


def test_the_bare_plan_and_the_length_check():
    bare = scenes.resolve_plan(None, "default")
    assert bare.scene is None and bare.components == (EP, MECH) and bare.links == (U_S, DISP)
    assert bare.preset == "default" and bare.t_end is None and bare.H == 0.4 and bare.n_profile == 0
    assert all(dict(v) == {} for v in bare.parameters.values())
    plan = scenes.resolve_plan(scenes.load("healthy_3d"), "quick")
    plan.check_length(50.0)
    with pytest.raises(ValueError, match="49 cm long, the run plan's tube 50 cm"):
        plan.check_length(49.0)
