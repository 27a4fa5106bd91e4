"""The expected HRM error a run states (colontwin.coupling.expected): looked up in the stored front."""

from __future__ import annotations

import json

from colontwin import scenes
from colontwin.coupling.expected import FRONT, configuration, expected_error, load_front


def test_stored_front_holds_the_catalogue_runs():
    """The stored front has the healthy scene's default configurations (the catalogue's, `make demo`'s) and
    was measured against the section reference."""
    front = load_front()
    assert front is not None and front["scene"] == "healthy"
    assert "benchmarks/reference/healthy_section" in front["reference"]
    from colontwin.twin.specs import run_preset

    healthy = scenes.load("healthy", {"ep": {"scheme": "paper"}})  # the scheme the stored front was measured with
    for preset in ("quick", "default"):  # `colontwin run healthy [--quick]`: the section on the EP's fine mesh
        e = expected_error(configuration(healthy, run_preset(healthy, preset)), front=front)
        assert e["variant"] == "f-ax-H0.1-chord", e
    # the EP scheme changes the maps: a run with another scheme than the front's is not measured
    strang = scenes.load("healthy", {"ep": {"scheme": "strang"}})
    e = expected_error(configuration(strang, run_preset(strang, "default")), front=front)
    assert e["variant"] is None and "ep_scheme = strang" in e["note"]
    for r in front["rows"]:
        assert 0.0 <= r["lame_rel_l2"] < 10 and 0.0 <= r["catheter_rel_l2"] < 10 and r["wall_s_per_sim_s"] > 0


def test_lookup_matches_the_whole_configuration():
    front = json.loads(FRONT.read_text())
    row = next(r for r in front["rows"] if r.get("model", "full") == "full" and r["preset"] == "quick"
               and r.get("ep_preset", "quick") == "quick" and r["element"] == "P2P1" and r["H"] == 0.4)
    run = {"preset": "quick", "element": "P2P1", "H": 0.4}
    e = expected_error(run, "healthy", front)
    assert e["variant"] == row["name"] and e["lame_rel_l2"] == row["lame_rel_l2"] and "note" not in e
    other = expected_error(run, "stiff_patch", front)
    assert other["variant"] == row["name"] and "healthy" in other["note"]
    miss = expected_error({**run, "H": 0.3}, "healthy", front)
    assert miss["variant"] is None and "H = 0.3" in miss["note"]
    # model, the section's cells and the EP step tell rows apart too
    ax = {"preset": "fine", "element": "P2P1", "H": 0.4, "model": "axisymmetric", "section_cells": 4}
    assert expected_error(ax, front=front)["variant"] == "f-ax-H0.4"
    assert expected_error({**ax, "section_cells": 5}, front=front)["variant"] is None
    assert expected_error({**ax, "ep_dt": 0.05}, front=front)["variant"] is None
    assert expected_error({**ax, "solver": "paper"}, front=front)["variant"] is None
    assert expected_error(run, front={"rows": [], "scene": "healthy", "reference": ""})["variant"] is None


def test_configuration_of_a_scene():
    c = configuration(scenes.load("healthy", {"mechanics": {"model": "full"}}), "quick")
    assert c["ep_preset"] == "quick" and c["model"] == "full" and c["section_cells"] is None
    c = configuration(scenes.load("healthy", {"mechanics": {"model": "axisymmetric", "section_cells": 6}}), "quick",
                      "fine")
    assert (c["ep_preset"], c["model"], c["section_cells"], c["ep_dt"]) == ("fine", "axisymmetric", 6, 0.1)
    assert c["solver"] == "chord"  # the catalogue's healthy
