"""colontwin.scenes.plan: the run plan resolved once agrees with what the twin and the coupling decide today.

For every catalogue scene (and variants that switch the lumen, the EP's mesh and the mechanics model) on the quick
and default presets, :func:`colontwin.scenes.resolve_plan` gives the components, the run's mesh, the EP's own
mesh, the lumen coupling and stations of ``colontwin.twin.specs``, and the sensors and stations the coupling
computes; the plan is frozen, and refuses what ``twin.specs.ep_preset`` refuses, with the same message.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from colontwin import scenes
from colontwin.lumen import cell_centres
from colontwin.manometry import sensor_z
from colontwin.twin import specs

VARIANTS = [{}, {"lumen": {"coupling": "off"}}, {"lumen": {"coupling": "two_way", "n_profile": 40}},
            {"ep": {"mesh_preset": "default"}}, {"mechanics": {"model": "axisymmetric"}, "patch": {"patch_enabled": False},
                                                 "ep": {"mesh_preset": "fine"}}]


def _cases():
    for name in scenes.catalogue():
        for k, over in enumerate(VARIANTS):
            yield pytest.param(name, over, id=f"{name}-{k}")


@pytest.mark.parametrize(("name", "overrides"), list(_cases()))
@pytest.mark.parametrize("preset", ["quick", "default"])
def test_the_plan_agrees_with_the_twins_decisions(name, overrides, preset):
    try:
        scene = scenes.load(name, overrides)
    except scenes.SceneError:
        pytest.skip("the variant is not a valid scene")
    try:
        expected_ep = specs.ep_preset(scene, specs.run_preset(scene, preset))
    except scenes.SceneError as exc:
        with pytest.raises(scenes.SceneError) as raised:
            scenes.resolve_plan(scene, preset)
        assert str(raised.value) == str(exc)
        return
    plan = scenes.resolve_plan(scene, preset)
    assert plan.components == specs.slaves(scene)
    assert plan.preset == specs.run_preset(scene, preset)
    assert plan.ep_preset == expected_ep
    assert plan.has_lumen == specs.has_lumen(scene) and plan.two_way == specs.two_way(scene)
    assert plan.n_profile == specs.n_profile(scene)
    assert plan.ep_only == specs.ep_only(scene) and plan.is_study == specs.study(scene)
    assert np.array_equal(plan.sensor_z, sensor_z(50.0))
    assert np.array_equal(plan.z_profile, cell_centres(50.0, plan.n_profile) if plan.has_lumen else [])
    assert plan.readings == (() if plan.ep_only or plan.is_study else
                             ("catheter", "lame") if plan.has_lumen else ("lame",))
    assert (plan.H, plan.t_end, plan.warmup) == (scene.run.H, scene.run.t_end, scene.run.warmup)


def test_the_plan_is_frozen_and_takes_the_command_lines_t_end():
    scene = scenes.load("healthy")
    plan = scenes.resolve_plan(scene, "quick", t_end=1.2)
    assert plan.t_end == 1.2 and plan.preset == "quick" and plan.mechanics_model == "axisymmetric"
    assert plan.ep_preset == "axial"  # the axial EP: the 3-D mesh only carries the fields
    assert plan.components == ("ColonEP", "ColonMechanics", "ColonLumen") and plan.readings == ("catheter", "lame")
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.H = 0.2
    assert scene.lumen is scene.section("lumen")  # the lumen is a section of the scene like the others
