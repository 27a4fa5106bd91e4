"""The twin's FMUs: which adapter scripts (``<adapters>/<Name>.py``), which resources, which connections, built once
per run plan, and the SSP package that lists them.

Everything here reads a run plan (``colontwin.scenes.resolve_plan``: the components, the run's mesh and the EP's,
the lumen stations, the links, the parameter values, H and t_end), and the scene object only for what the FMUs
carry of it (its name, patch shape and geometry): nothing here decides a scene question, and
the twin does not import ``colontwin.scenes`` (the caller resolves the plan and passes it in).

Both FMUs carry the same mesh (``resources/colon.msh`` + ``colon.json``, written by ``colontwin.geometry``) so each
is self-contained and both agree on the node order (the plan's ``ep_preset`` adds ColonEP's own mesh,
``ep_colon.msh``: the EP runs there and exchanges at colon.msh's nodes); ``resources/fmu_config.json`` holds the
preset, the scene's geometry and a build stamp (:func:`colontwin.fmi.build.ensure_fmu` reuses an FMU that is up to
date).

Where the adapter scripts and the FMUs live is the caller's to say (``build_fmus.py`` and the CLI pass the
repository's ``fmus/``, :func:`colontwin.paths.repo_fmus_dir`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from colontwin.fmi.build import FmuSpec, ensure_fmu
from colontwin.twin.names import AXIAL, LABELS, SLAVES, TWO_WAY_LINK, WINDOW

__all__ = ["LABELS", "SLAVES", "TWO_WAY_LINK", "colon_specs", "colon_ssp", "ensure_fmus", "field_links",
           "parameter_values", "run_geometry"]


def run_geometry(plan, scene=None):
    """The mechanics mesh of the run ``plan`` (its ``preset``) with the patch of ``scene`` (default patch without
    one): tetrahedral or layered (:func:`colontwin.geometry_layered.build_mesh_preset`)."""
    from colontwin.geometry import PatchSpec
    from colontwin.geometry_layered import build_mesh_preset

    return build_mesh_preset(plan.preset, patch=scene.patch_spec() if scene is not None else PatchSpec())


def colon_specs(adapters: str | Path, plan, scene=None) -> list[FmuSpec]:
    """The specs of the twin's FMUs for the run ``plan`` (its components on its ``preset``, ColonEP on its
    ``ep_preset`` too) and the ``scene`` it was resolved from (its patch shape; None with the bare plan);
    ``adapters``: the folder holding ``ColonEP.py``, ``ColonMechanics.py`` and ``ColonLumen.py``."""
    from colontwin.geometry import PatchSpec, build_preset

    patch = scene.patch_spec() if scene is not None else PatchSpec()
    geometry = run_geometry(plan, scene)
    plan.check_length(geometry.length, f"the {plan.preset!r} mesh")
    resources = {"colon.msh": Path(geometry.msh_path), "colon.json": Path(geometry.msh_path).with_suffix(".json")}
    config = {"preset": plan.preset, "mesh": "colon.msh", "scene": None if scene is None else scene.name,
              "geometry": None if scene is None else dict(scene.geometry), "n_profile": plan.n_profile,
              "lumen_load": plan.two_way}
    own = {}  # ColonEP on its own preset ([ep] mesh_preset): that mesh too, exchanging at colon.msh's nodes
    if plan.ep_preset == AXIAL:  # the EP on the tube's axis (colontwin.twin.axial): no mesh, its cells baked in
        config.update(ep_axial_cells=plan.ep_axial_cells, u_s_axial=plan.u_s_axial)
    elif plan.ep_preset == WINDOW:  # the window EP's mesh to both (u_s's second part is at its nodes)
        from colontwin.twin.ep_window import ep_window_bounds, ep_window_geometry

        g = ep_window_geometry(scene, geometry.length, geometry.inner_radius, geometry.wall_thickness)
        files = {"ep_window.msh": Path(g.msh_path), "ep_window.json": Path(g.msh_path).with_suffix(".json")}
        baked = {"ep_axial_cells": plan.ep_axial_cells, "ep_window": "ep_window.msh",
                 "ep_window_z": list(ep_window_bounds(scene, geometry.length)),
                 "ep_window_nodes": int(g.mesh.topology.index_map(0).size_local)}
        own["ColonEP"] = own["ColonMechanics"] = (files, baked)
    elif plan.ep_preset is not None:
        ep_geo = build_preset(plan.ep_preset, patch=patch)
        own["ColonEP"] = ({"ep_colon.msh": Path(ep_geo.msh_path),
                           "ep_colon.json": Path(ep_geo.msh_path).with_suffix(".json")},
                          {"ep_mesh": "ep_colon.msh", "ep_preset": plan.ep_preset})
    # ColonLumen (1-D) reads the tube's dimensions only: colon.json, not the mesh (31 MB on 'fine')
    carried = {name: {k: v for k, v in resources.items() if name != "ColonLumen" or k == "colon.json"}
               for name in SLAVES}
    return [FmuSpec(name, Path(adapters) / f"{name}.py", {**carried[name], **own.get(name, ({}, {}))[0]},
                    {**config, **own.get(name, ({}, {}))[1]}) for name in plan.components]


def ensure_fmus(plan, scene, fmu_dir: str | Path, adapters: str | Path | None = None,
                force: bool = False) -> dict[str, Path]:
    """Build (or reuse) the FMUs of the run ``plan`` (resolved from ``scene``) in ``fmu_dir`` from the adapters in
    ``adapters`` (default ``fmu_dir``)."""
    adapters = fmu_dir if adapters is None else adapters
    return {spec.name: ensure_fmu(spec, fmu_dir, force) for spec in colon_specs(adapters, plan, scene)}


def parameter_values(plan) -> dict[str, dict[str, Any]]:
    """The values the plan gives each FMU (by variable name; ``RunPlan.parameters``): EP with the patch switch and the
    run's ``warmup``, mechanics with the patch group, both with ``ranks`` = ``[run] fmu_ranks`` when it is > 1. Only
    the names an FMU declares are applied."""
    return {name: dict(values) for name, values in plan.parameters.items()}


def field_links(plan) -> list[tuple[str, str, str, str]]:
    """Block connections (start component, block, end component, block) of the twin for the run ``plan``
    (``RunPlan.links``: ``u_s`` EP -> mechanics; ``displacement`` back only with mechano-electric feedback;
    ``r_profile`` to the lumen with a lumen; with two-way coupling :data:`TWO_WAY_LINK`; none for EP alone)."""
    return [tuple(link) for link in plan.links]


def colon_ssp(paths: Mapping[str, Path], out: str | Path, plan) -> Path:
    """``ColonTwin.ssp``: the plan's FMUs in stepping order, its :func:`field_links` as element-wise connections and
    its :func:`parameter_values`, fixed step H and stop time from the plan."""
    from colontwin.fmi.ssp import Component, blocks, field_connections, write_ssp

    values = parameter_values(plan)
    comps = {}
    for name in plan.components:
        comp = Component(name, Path(paths[name]))
        params = {k: v for k, v in values[name].items()
                  if k in comp.variables() and comp.variables()[k].causality == "parameter"}
        comps[name] = Component(name, Path(paths[name]), params)
    connections = []
    for a, block_a, b, block_b in field_links(plan):
        size = blocks(comps[a], "output")[block_a]
        if blocks(comps[b], "input").get(block_b) != size:
            raise ValueError(f"{a}.{block_a} ({size} values) does not fit {b}.{block_b}")
        connections += field_connections(a, block_a, b, block_b, size)
    return write_ssp(out, list(comps.values()), connections, step_size=plan.H, stop_time=plan.t_end,
                     name="ColonTwin")
