"""The HRM error a run can expect, looked up in the last measured work-precision front
(``benchmarks/front_healthy.py``).

The front runs the healthy scene on several configurations and measures each against the reference
(``benchmarks/reference/healthy_section``) on the reference's 10 Hz grid (:mod:`colontwin.manometry.map_error`); it
stores the compact table next to this module (``front.json``). A row matches a run only when every setting that
changes the maps is the same: :func:`settings_key`, a digest of the resolved scene (every section, H, the warm-up)
and the meshes the EP and the mechanics run on; only what merely sets the window or the bookkeeping (t_end,
checkpoints, ranks, halvings, the description) is left out. A run states the errors of the matching row in
``summary.json`` (``expected_error``), or "not measured for this configuration". Errors of another scene are the
healthy scene's when its maps-relevant settings are (said so in ``measured_on``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping

from colontwin.scenes.configuration import NOT_IN_KEY, WINDOW_KEYS, configuration, settings_key  # noqa: F401

#: The compact front table written by ``benchmarks/front_healthy.py`` (one row per variant).
FRONT = Path(__file__).with_name("front.json")

#: What a run's configuration and a front row must agree on, and the value a row without the key has (rows measured
#: before the EP had a choice of scheme were measured with 'paper').
KEYS = {"preset": None, "ep_preset": None, "element": "P2P1", "model": "full", "section_cells": None, "H": None,
        "ep_dt": 0.1, "ep_scheme": "paper", "solver": "default"}


#: the error numbers a row carries (relative L2 and peak error of each reading; on the 10 Hz grid, in absolute time
#: and after the best global shift)
ERROR_KEYS = ("lame_rel_l2", "lame_peak", "lame_rel_l2_aligned", "lame_shift", "catheter_rel_l2", "catheter_peak",
              "catheter_rel_l2_aligned", "catheter_shift")


#: The 3-D window's front written by ``benchmarks/patch_window.py --only report`` (``[mechanics] model = 'window'``):
#: each mechanical patch scene's window levels against its patch reference, each healthy twin against the section.
WINDOW_FRONT = Path(__file__).with_name("window_front.json")


#: The window EP's front written by ``benchmarks/ep_window.py --only report`` (``[ep] mesh_preset = 'window'``): its
#: levels around the non-cellularized patch against the finest, and the margins' cuts.
EP_WINDOW_FRONT = Path(__file__).with_name("ep_window_front.json")


#: What the section reads of a u_s that varies around the tube (the ring mean of gamma), measured by
#: ``benchmarks/section_input.py``: the section against a long 3-D window's ring mean on an idealised activated tube.
SECTION_RULE = Path(__file__).with_name("section_rule.json")


def section_rule_expected_error(path: Path = SECTION_RULE) -> dict[str, Any]:
    """The section rule's measured error (``displacement_rel``: [min, max] of the inner wall's inward displacement,
    ``lame_rel``: the Lame reading's by case, ``floor``: the control of a uniform u_s, the discretisation's), for a
    run whose section reads a 3-D EP (the window EP's wake)."""
    if not path.exists():
        return {"note": "not measured (benchmarks/section_input.py writes it)"}
    return json.loads(path.read_text())


def ep_window_expected_error(config: Mapping[str, Any], path: Path = EP_WINDOW_FRONT) -> dict[str, Any]:
    """The window EP front's row at ``config``'s ``ep_window_mesh_size``, ``ep_window_layers`` and
    ``ep_window_distal`` (a row whose window reaches the tube's end matches every run reaching at least as far; the
    front's tube) (relative L2 of u_s at the front's probes against its finest level, and against longer margins);
    ``level`` None where there is no such row."""
    front = json.loads(path.read_text()) if path.exists() else None
    if front is None:
        return {"level": None, "note": "no window EP front stored (benchmarks/ep_window.py --only report writes it)"}
    distal = float(config.get("ep_window_distal", 0.0))
    rows = [r for r in front["rows"] if _same(r["mesh_size"], config.get("ep_window_mesh_size"))
            and _same(r["layers"], config.get("ep_window_layers"))
            and _same(r.get("window_distal", 0.0), min(distal, r["window_distal"]) if r.get("reaches_end") else distal)]
    if not rows:
        return {"level": None, "note": f"not measured for window_mesh_size = {config.get('ep_window_mesh_size')}, "
                                       f"window_layers = {config.get('ep_window_layers')}, window_distal = {distal:g} "
                                       "(docs/benchmarks/ep_window.md)"}
    return {**rows[0], "covers": front["covers"]}


def window_expected_error(config: Mapping[str, Any], scene: str, path: Path = WINDOW_FRONT) -> dict[str, Any]:
    """The window front's errors for a run with ``config`` (:func:`configuration`, ``model = 'window'``): the row of
    ``scene`` at the same window parameters and section cells (relative L2 over the front's samples x 36 sensors of
    the Lame and the catheter map, of the patch's effect on the Lame map, of the p ratio at the patch centre,
    against the scene's patch reference), and ``healthy``: the healthy twin at those parameters against the
    converged section. ``variant`` None where the front has no such row (``note`` says so)."""
    out = _window_front_error(config, scene, path)
    if "ep_window_mesh_size" in config:  # the window EP's own front, and what the section reads of its wake
        out["ep_window"] = ep_window_expected_error(config)
        out["section_rule"] = section_rule_expected_error()
    return out


def _window_front_error(config: Mapping[str, Any], scene: str, path: Path) -> dict[str, Any]:
    front = json.loads(path.read_text()) if path.exists() else None
    if front is None:
        return {"variant": None, "note": "no window front stored (benchmarks/patch_window.py --only report writes it)"}
    keys = (*WINDOW_KEYS, "section_cells")
    same = [r for r in front["rows"] if all(_same(r.get(k), config.get(k)) for k in keys)]
    twin = [h for h in front["healthy"] if all(_same(h.get(k), config.get(k)) for k in keys)]
    rows = [r for r in same if r["scene"] == scene]
    shown = ", ".join(f"{k} = {config.get(k)}" for k in keys)
    if not rows and not twin:
        return {"variant": None, "note": f"not measured for this window ({shown}; docs/benchmarks/patch_window.md)"}
    out = {"variant": (rows or same or twin)[0]["level"], "against": front["reference"], "grid": front["grid"],
           "covers": front["covers"], "largest_error_left": front.get("largest_error_left")}
    if rows:
        out.update({k: rows[0][k] for k in ("lame_rel_l2", "catheter_rel_l2", "patch_effect_rel_l2",
                                              "p_centre_ratio_rel")})
        if rows[0].get("against"):  # an EP patch scene's row: its own reference (and what that does not refine)
            out["against"], out["covers"] = rows[0]["against"], rows[0]["covers"]
    else:
        out["note"] = (f"the patch front has no row of {scene}; its scenes at this window: "
                       f"{sorted({r['scene'] for r in same}) or 'none'}")
    if twin:
        out["healthy"] = {"against": front["healthy_reference"],
                          **{f"r_max_{h['r_max']:g}": {"lame_rel_l2": h["lame_rel_l2"],
                                                         "catheter_rel_l2": h["catheter_rel_l2"]} for h in twin}}
    return out


def load_front(path: Path = FRONT) -> dict[str, Any] | None:
    """The stored front (``reference``: its provenance, ``rows``: the variants), None if there is none."""
    return json.loads(path.read_text()) if path.exists() else None


def _value(row: Mapping[str, Any], key: str) -> Any:
    if key == "ep_preset":
        return row.get(key, row["preset"])
    return row.get(key, KEYS[key])


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return a is not None and b is not None and math.isclose(float(a), float(b), rel_tol=1e-9)
    return a == b


def expected_error(config: Mapping[str, Any], scene: str = "healthy",
                   front: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The front's errors (relative L2 over sensors x time, peak) of the Lame and the catheter reading for a run
    with ``config`` (:func:`configuration`; missing keys take :data:`KEYS`' values); ``variant`` None when no
    variant of the front matches (then ``note`` says which configuration is unmeasured)."""
    if config.get("model") == "window":  # the patch scenes' model: its own front
        return window_expected_error(config, scene)
    front = load_front() if front is None else front
    if front is None:
        return {"variant": None, "note": "no front stored (benchmarks/front_healthy.py writes it)"}
    config = dict(config)
    if "settings_key" in config:  # a run's whole configuration: the row with its settings, or none
        rows = [r for r in front["rows"] if r.get("settings_key") == config["settings_key"]]
    else:  # a configuration given by its headline keys (KEYS) only
        config = {**{k: v for k, v in KEYS.items() if v is not None}, **config}
        config.setdefault("ep_preset", config.get("preset"))
        rows = [r for r in front["rows"] if all(_same(_value(r, k), config.get(k)) for k in KEYS)]
    if rows:
        row = rows[0]
        out = {"variant": row["name"], **{k: row[k] for k in ERROR_KEYS if k in row},
               "against": front["reference"], "measured_on": front["scene"],
               "grid": front.get("grid", "the variant's own samples")}
        if scene != front["scene"]:
            out["note"] = f"measured on the {front['scene']} scene, not on {scene}"
        return out
    shown = ", ".join(f"{k} = {config.get(k)}" for k in KEYS if config.get(k) is not None)
    return {"variant": None, "note": f"not measured for this configuration ({shown}; docs/benchmarks.md, the front)"}
