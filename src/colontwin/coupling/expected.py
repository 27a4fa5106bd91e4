"""The HRM error a run can expect, looked up in the last measured work-precision front
(``benchmarks/front_section.py``).

The front runs the healthy scene on several configurations (preset, the EP's mesh and step, mechanics model and
element and solver, communication step H) and measures each against the converged-as-far-as-it-goes reference
(``benchmarks/reference/healthy_section``); it stores the compact table next to this module (``front.json``). A run
states the errors of the front's variant with its configuration in ``summary.json`` (``expected_error``), or that
its configuration is not on the front. Errors of another scene are the healthy scene's (said so in
``measured_on``): the front measures one scene.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping

#: The compact front table written by ``benchmarks/front_section.py`` (one row per variant).
FRONT = Path(__file__).with_name("front.json")

#: What a run's configuration and a front row must agree on, and the value a row without the key has (rows measured
#: before the EP had a choice of scheme were measured with 'paper').
KEYS = {"preset": None, "ep_preset": None, "element": "P2P1", "model": "full", "section_cells": None, "H": None,
        "ep_dt": 0.1, "ep_scheme": "paper", "solver": "default"}


def load_front(path: Path = FRONT) -> dict[str, Any] | None:
    """The stored front (``reference``: its provenance, ``rows``: the variants), None if there is none."""
    return json.loads(path.read_text()) if path.exists() else None


def configuration(scene, preset: str, ep_preset: str | None = None) -> dict[str, Any]:
    """The configuration of ``scene`` run on ``preset`` (the EP on ``ep_preset``, default the same) that the front
    tells apart (:data:`KEYS`): what a run states in its summary."""
    m = scene.mechanics.as_dict()
    return {"preset": preset, "ep_preset": preset if ep_preset is None else ep_preset, "element": m["element"],
            "model": m["model"], "section_cells": int(m["section_cells"]) if m["model"] == "axisymmetric" else None,
            "H": float(scene.run.H), "ep_dt": float(scene.ep.dt), "ep_scheme": scene.ep.scheme, "solver": m["solver"]}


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
    front = load_front() if front is None else front
    if front is None:
        return {"variant": None, "note": "no front stored (benchmarks/front_section.py writes it)"}
    config = {**{k: v for k, v in KEYS.items() if v is not None}, **dict(config)}
    config.setdefault("ep_preset", config.get("preset"))
    for row in front["rows"]:
        if all(_same(_value(row, k), config.get(k)) for k in KEYS):
            out = {"variant": row["name"], **{k: row[k] for k in
                                              ("lame_rel_l2", "lame_peak", "catheter_rel_l2", "catheter_peak")},
                   "against": front["reference"], "measured_on": front["scene"]}
            if scene != front["scene"]:
                out["note"] = f"measured on the {front['scene']} scene, not on {scene}"
            return out
    shown = ", ".join(f"{k} = {config.get(k)}" for k in KEYS if config.get(k) is not None)
    return {"variant": None, "note": f"no front variant with {shown}: unmeasured (docs/benchmarks.md, the front)"}
