"""The expected HRM error a run states (colontwin.coupling.expected): the stored front's row with the run's settings.

A row matches a run only when every setting that changes the maps is the same (``settings_key``): the EP scheme,
its step, H, the section's cells, a physics parameter, the meshes; not the window's length or the bookkeeping.
"""

from __future__ import annotations

from colontwin import scenes
from colontwin.coupling.expected import configuration, expected_error, load_front, settings_key


def _config(scene, preset="default"):
    return dict(scenes.resolve_plan(scene, preset).configuration)  # as the run states it


def test_the_catalogue_healthy_run_is_on_the_front():
    front = load_front()
    assert front is not None and front["scene"] == "healthy" and "10 Hz" in front["grid"]
    assert "benchmarks/reference/healthy_section" in front["reference"]
    healthy = scenes.load("healthy", {"run": {"t_end": 20.0, "checkpoint_every": 0}})  # window and bookkeeping
    for preset in ("quick", "default"):  # `colontwin run healthy [--quick]`: the section and the axial EP
        e = expected_error(_config(healthy, preset), front=front)
        assert e["variant"] == "default", e
        assert {"lame_rel_l2", "catheter_rel_l2", "lame_rel_l2_aligned", "catheter_shift"} <= set(e)


def test_every_setting_that_changes_the_maps_tells_rows_apart():
    front = load_front()
    base = {"run": {"t_end": 20.0}}
    for change in ({"ep": {"scheme": "paper"}}, {"ep": {"dt": 0.05}}, {"run": {"H": 0.2, "t_end": 20.0}},
                   {"mechanics": {"section_cells": 6}}, {"mechanics": {"mu": 2.6}}, {"lumen": {"viscosity": 2.0}},
                   {"mechanics": {"quadrature_degree": 5}}, {"run": {"warmup": 500.0, "t_end": 20.0}}):
        scene = scenes.load("healthy", {**base, **change})
        e = expected_error(_config(scene), front=front)
        assert e["variant"] is None and "not measured for this configuration" in e["note"], (change, e)
    # the EP's mesh too, and the axial EP's cells; with the axial EP the section's 3-D mesh (fields only) is not
    scene = scenes.load("healthy", {**base, "ep": {"mesh_preset": "quick"}})
    assert settings_key(scene, "quick") != settings_key(scenes.load("healthy"), "fine")
    assert settings_key(scenes.load("healthy", {"ep": {"axial_cells": 800}}), "quick") != \
        settings_key(scenes.load("healthy"), "quick") == settings_key(scenes.load("healthy"), "fine")


def test_headline_lookup_and_no_front():
    front = load_front()
    row = next(r for r in front["rows"] if r["name"] == "default")
    keys = {k: row[k] for k in ("preset", "ep_preset", "element", "model", "section_cells", "H", "ep_dt",
                                "ep_scheme", "solver")}
    assert expected_error(keys, front=front)["variant"] in {r["name"] for r in front["rows"]}
    assert expected_error(keys, front={"rows": [], "scene": "healthy", "reference": ""})["variant"] is None


def test_configuration_of_a_scene():
    c = configuration(scenes.load("healthy_3d"), "quick")
    assert c["ep_preset"] == "quick" and c["model"] == "full" and c["section_cells"] is None
    assert configuration(scenes.load("healthy"), "quick")["ep_preset"] == "axial"
    c = configuration(scenes.load("healthy", {"mechanics": {"model": "axisymmetric", "section_cells": 6}}), "quick",
                      "fine")
    assert (c["ep_preset"], c["model"], c["section_cells"], c["ep_dt"], c["ep_scheme"]) == \
        ("fine", "axisymmetric", 6, 0.025, "strang")
    assert c["solver"] == "chord" and len(c["settings_key"]) == 16  # the catalogue's healthy
