"""The configuration of a run that the work-precision front tells apart (``colontwin.coupling.expected`` looks the
run's expected HRM error up by it): :func:`configuration`, with :func:`settings_key`, a digest of the resolved scene
(every section, H, the warm-up) and the meshes the EP and the mechanics run on; only what merely sets the window or
the bookkeeping (t_end, checkpoints, ranks, halvings, the description) is left out. Resolved once per run into the
run plan (:func:`colontwin.scenes.resolve_plan`, ``RunPlan.configuration``).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from colontwin.parameters import SECTION_MODELS, WINDOW_KEYS
from colontwin.scenes.studies import STUDIES

#: scene settings that do not change the maps of the window a front compares (bookkeeping, the window's length)
#: (the EP's mesh is in the key as the resolved ``meshes``, not as the scene's ``mesh_preset`` spelling)
#: (with the axial EP, ``meshes.ep`` is 'axial/<axial_cells>'; ``axial_cells`` changes nothing on a 3-D EP mesh;
#: with the window EP it is 'window/<axial_cells>/<window_mesh_size>/<window_layers>/<window_overlap>/<window_distal>')
WINDOW_EP_KEYS = ("window_mesh_size", "window_layers", "window_overlap", "window_distal")
NOT_IN_KEY = {"run": ("t_end", "checkpoint_every", "fmu_ranks", "max_halvings", "mode"),
              "ep": ("mesh_preset", "axial_cells", *WINDOW_EP_KEYS)}


def _ep_mesh(scene, preset: str, ep_preset: str | None) -> str:
    """The EP's mesh: ``ep_preset``, else 'axial' for the axial EP, else the mechanics' ``preset``."""
    if ep_preset is not None:
        return ep_preset
    return "axial" if str(scene.ep.mesh_preset) == "axial" else preset


def settings_key(scene, preset: str, ep_preset: str | None = None) -> str:
    """Digest (16 hex) of every setting of ``scene`` that changes the maps, with the mechanics mesh ``preset`` and
    the EP's ``ep_preset`` (default the same): what a front row and a run must share for the row's errors to be the
    run's. The scene's name is not in it: the healthy and healthy_3d scenes with the same settings are one
    configuration."""
    data = {}
    for name, section in sorted(scene.sections.items()):
        if name in STUDIES:  # the study scenes' own settings: no coupled map reads them
            continue
        values = dict(section.as_dict())
        for k in NOT_IN_KEY.get(name, ()):
            values.pop(k, None)
        if name == "mechanics" and values.get("model") != "window":  # only the window model reads them
            for k in WINDOW_KEYS:
                values.pop(k, None)
        data[name] = values
    ep_mesh, mech_mesh = _ep_mesh(scene, preset, ep_preset), preset
    if ep_mesh == "window":
        ep_mesh = "/".join(["window", str(int(scene.ep.axial_cells)), *(f"{getattr(scene.ep, k):g}" for k in WINDOW_EP_KEYS)])
    if ep_mesh == "axial":
        ep_mesh = f"axial/{int(scene.ep.axial_cells)}"
        if scene.mechanics.model == "axisymmetric":  # no 3-D mesh reaches the maps: it only carries the fields
            mech_mesh = "section"
    if scene.mechanics.model == "window":  # the section and the window's own mesh (its keys are in [mechanics])
        mech_mesh = "window"
    data["meshes"] = {"mechanics": mech_mesh, "ep": ep_mesh}
    text = json.dumps(data, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def configuration(scene, preset: str, ep_preset: str | None = None) -> dict[str, Any]:
    """The configuration of ``scene`` run on ``preset`` (the EP on ``ep_preset``, default the same) that the front
    tells apart (``colontwin.coupling.expected.KEYS``): what a run states in its summary."""
    m = scene.mechanics.as_dict()
    return {"preset": preset, "ep_preset": _ep_mesh(scene, preset, ep_preset), "element": m["element"],
            "model": m["model"],
            "section_cells": int(m["section_cells"]) if m["model"] in SECTION_MODELS else None,
            **({k: m[k] for k in WINDOW_KEYS} if m["model"] == "window" else {}),
            **({f"ep_{k}": getattr(scene.ep, k) for k in WINDOW_EP_KEYS}
               if _ep_mesh(scene, preset, ep_preset) == "window" else {}),
            "H": float(scene.run.H), "ep_dt": float(scene.ep.dt), "ep_scheme": scene.ep.scheme, "solver": m["solver"],
            "settings_key": settings_key(scene, preset, ep_preset)}
