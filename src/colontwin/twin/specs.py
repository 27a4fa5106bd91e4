"""The twin's FMUs: which adapter scripts (``<adapters>/<Name>.py``), which resources, which connections, built once
per preset and scene, and the SSP package that lists them.

Both FMUs carry the same mesh (``resources/colon.msh`` + ``colon.json``, written by ``colontwin.geometry``) so each
is self-contained and both agree on the node order (a scene's ``[ep] mesh_preset`` adds ColonEP's own mesh,
``ep_colon.msh``: the EP runs there and exchanges at colon.msh's nodes); ``resources/fmu_config.json`` holds the preset, the scene's
geometry and a build stamp (:func:`colontwin.fmi.build.ensure_fmu` reuses an FMU that is up to date).

Where the adapter scripts and the FMUs live is the caller's to say (``build_fmus.py`` and the CLI pass the
repository's ``fmus/``, :func:`colontwin.paths.repo_fmus_dir`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from colontwin.fmi.build import FmuSpec, ensure_fmu

#: The twin's components, in the order Algorithm 1 steps them (Gauss-Seidel), and their short labels (timings).
SLAVES = ("ColonEP", "ColonMechanics", "ColonLumen")
LABELS = {"ColonEP": "ep", "ColonMechanics": "mechanics", "ColonLumen": "lumen"}


def ep_only(scene) -> bool:
    """Whether the scene runs EP alone (``[run] mode = 'ep_only'``): no mechanics, no lumen."""
    return scene is not None and scene.run.mode == "ep_only"


def study(scene) -> bool:
    """Whether the scene runs a study (``[run] mode`` names one of ``colontwin.scenes.STUDIES``): in process, no FMU."""
    return scene is not None and scene.study is not None


def has_lumen(scene) -> bool:
    """Whether the scene couples the luminal content (``[lumen] coupling`` is not 'off', not EP alone, no study)."""
    return (scene is not None and scene.section("lumen").coupling != "off" and not ep_only(scene)
            and not study(scene))


def two_way(scene) -> bool:
    """Whether the lumen's pressure loads the wall (``[lumen] coupling = 'two_way'``): then ColonMechanics reads
    ``p_lumen_profile`` and the (mechanics, lumen) pair is iterated within each step (:data:`TWO_WAY_LINK`)."""
    return has_lumen(scene) and scene.section("lumen").coupling == "two_way"


#: The link that closes the two-way loop: the lumen's pressure at the stations back to the wall (kPa).
TWO_WAY_LINK = ("ColonLumen", "p_profile", "ColonMechanics", "p_lumen_profile")


def slaves(scene) -> tuple[str, ...]:
    """The components the scene needs, in stepping order: ColonEP alone for an EP-only scene, ColonLumen only
    with a lumen, none for a study."""
    if study(scene):
        return ()
    if ep_only(scene):
        return SLAVES[:1]
    return SLAVES if has_lumen(scene) else SLAVES[:2]


def ep_preset(scene, preset: str) -> str | None:
    """The geometry preset of the EP mesh of ``scene`` run on ``preset``: None when it is the mechanics mesh
    ('same' or ``preset`` itself; with a layered ``preset`` 'same' is that preset's tetrahedral EP mesh,
    :data:`colontwin.geometry_layered.LAYERED_PRESETS`). Both drivers build another one (for the FMI master ColonEP
    carries it, :func:`colon_specs`); :class:`colontwin.errors.SceneError` (``colontwin.scenes.SceneError``) for an
    EP-only run (there ``--preset`` is the EP mesh)."""
    from colontwin.errors import SceneError
    from colontwin.geometry_layered import ep_preset_of

    name = scene.ep.mesh_preset
    if name == "same" and ep_preset_of(preset) is not None and not ep_only(scene):
        name = ep_preset_of(preset)  # a layered mechanics mesh: the EP stays on its tetrahedral preset
    if name in ("same", preset):
        return None
    where = f"scene {scene.name}: [ep] mesh_preset = {name!r} (the mechanics on {preset!r})"
    if ep_only(scene):
        raise SceneError(f"{where}: an EP-only run has no mechanics mesh; run it with --preset {name}")
    return name


def run_preset(scene, preset: str) -> str:
    """The preset of the run's 3-D mesh (the FMUs' ``colon.msh``, the exchange grid): ``preset``, except with the
    section mechanics (``[mechanics] model = 'axisymmetric'``), which has no 3-D mesh of its own: there the 3-D mesh
    is the EP's, so the scene's ``[ep] mesh_preset`` (when not 'same') is the run's preset, and u_s reaches the
    section without an interpolation onto a coarser exchange mesh (on the front that interpolation costs 17 %
    (quick), 6.5 % (default) of the Lame map: docs/benchmarks.md, the front against the axisymmetric reference)."""
    if (scene is not None and scene.mechanics.model == "axisymmetric"
            and scene.ep.mesh_preset not in ("same", "axial") and not ep_only(scene) and not study(scene)):
        return str(scene.ep.mesh_preset)
    return preset


def run_geometry(scene, preset: str):
    """The mechanics mesh of ``scene`` on ``preset`` with the scene's patch: tetrahedral or layered
    (:func:`colontwin.geometry_layered.build_mesh_preset`)."""
    from colontwin.geometry_layered import build_mesh_preset

    return build_mesh_preset(preset, patch=scene.patch_spec())


def n_profile(scene) -> int:
    """Lumen stations M baked into ColonMechanics and ColonLumen (0: no lumen)."""
    return int(scene.section("lumen").n_profile) if has_lumen(scene) else 0


def colon_specs(adapters: str | Path, preset: str = "quick", scene=None) -> list[FmuSpec]:
    """The specs of the twin's FMUs for a geometry ``preset`` (with the section mechanics the EP's,
    :func:`run_preset`, as ``colontwin run`` does) and optional ``scene`` (its patch shape); ``adapters``: the
    folder holding ``ColonEP.py`` and ``ColonMechanics.py``."""
    from colontwin.geometry import PatchSpec, build_preset
    from colontwin.geometry_layered import build_mesh_preset
    preset = run_preset(scene, preset)
    patch = scene.patch_spec() if scene is not None else PatchSpec()
    geometry = build_mesh_preset(preset, patch=patch)
    resources = {"colon.msh": Path(geometry.msh_path), "colon.json": Path(geometry.msh_path).with_suffix(".json")}
    config = {"preset": preset, "mesh": "colon.msh", "scene": None if scene is None else scene.name,
              "geometry": None if scene is None else dict(scene.geometry), "n_profile": n_profile(scene),
              "lumen_load": two_way(scene)}
    own = {}  # ColonEP on its own preset ([ep] mesh_preset): that mesh too, exchanging at colon.msh's nodes
    ep_name = ep_preset(scene, preset) if scene is not None else None
    if ep_name == "axial":  # the EP on the tube's axis (colontwin.twin.axial): no mesh, its cells baked in
        from colontwin.twin.axial import check_axisymmetric_ep, u_s_stations

        check_axisymmetric_ep(scene)
        config.update(ep_axial_cells=int(scene.ep.axial_cells),
                      u_s_axial=u_s_stations(scene, geometry.length) is not None)
    elif ep_name is not None:
        ep_geo = build_preset(ep_name, patch=patch)
        own["ColonEP"] = ({"ep_colon.msh": Path(ep_geo.msh_path),
                           "ep_colon.json": Path(ep_geo.msh_path).with_suffix(".json")},
                          {"ep_mesh": "ep_colon.msh", "ep_preset": ep_name})
    # ColonLumen (1-D) reads the tube's dimensions only: colon.json, not the mesh (31 MB on 'fine')
    carried = {name: {k: v for k, v in resources.items() if name != "ColonLumen" or k == "colon.json"}
               for name in SLAVES}
    return [FmuSpec(name, Path(adapters) / f"{name}.py", {**carried[name], **own.get(name, ({}, {}))[0]},
                    {**config, **own.get(name, ({}, {}))[1]}) for name in slaves(scene)]


def ensure_fmus(scene, preset: str, fmu_dir: str | Path, adapters: str | Path | None = None,
                force: bool = False) -> dict[str, Path]:
    """Build (or reuse) the twin's FMUs in ``fmu_dir`` from the adapters in ``adapters`` (default ``fmu_dir``)."""
    adapters = fmu_dir if adapters is None else adapters
    return {spec.name: ensure_fmu(spec, fmu_dir, force) for spec in colon_specs(adapters, preset, scene)}


def parameter_values(scene) -> dict[str, dict[str, Any]]:
    """The values the scene gives each FMU (by variable name): EP with the patch switch and the run's ``warmup``,
    mechanics with the patch group, both with ``ranks`` = ``[run] fmu_ranks`` when it is > 1. Only the names an FMU
    declares are applied."""
    if scene is None:
        return {name: {} for name in SLAVES}
    ranks = {"ranks": int(scene.run.fmu_ranks)} if scene.run.fmu_ranks > 1 else {}  # (1: the FMUs' default)
    return {"ColonEP": {**scene.ep.as_dict(), **scene.patch.as_dict(), "warmup": float(scene.run.warmup), **ranks},
            "ColonMechanics": {**scene.mechanics_params(), **ranks}, "ColonLumen": scene.section("lumen").as_dict()}


def field_links(scene) -> list[tuple[str, str, str, str]]:
    """Block connections (start component, block, end component, block) of the twin for ``scene``: ``u_s`` EP ->
    mechanics; ``displacement`` mechanics -> EP only with mechano-electric feedback (without it EP never reads the
    block: neither the master nor libcosim should move 3N values per step for nothing); ``r_profile`` mechanics ->
    lumen with a lumen (the lumen reads the wall); with two-way coupling also :data:`TWO_WAY_LINK`, the lumen's
    ``p_profile`` back to the wall's ``p_lumen_profile`` (iterated within the step by the master); none for EP
    alone."""
    if ep_only(scene):
        return []
    links = [("ColonEP", "u_s", "ColonMechanics", "u_s")]
    if scene is None or bool(scene.ep.mechano_electric_feedback):
        links.append(("ColonMechanics", "displacement", "ColonEP", "displacement"))
    if has_lumen(scene):
        links.append(("ColonMechanics", "r_profile", "ColonLumen", "r_profile"))
    if two_way(scene):
        links.append(TWO_WAY_LINK)
    return links


def colon_ssp(paths: Mapping[str, Path], out: str | Path, scene=None) -> Path:
    """``ColonTwin.ssp``: the FMUs in stepping order, the :func:`field_links` as element-wise connections and the
    scene's :func:`parameter_values`, fixed step H and stop time from the scene's run settings."""
    from colontwin.fmi.ssp import Component, blocks, field_connections, write_ssp

    values = parameter_values(scene)
    step, stop = (0.4, None) if scene is None else (float(scene.run.H), float(scene.run.t_end))
    comps = {}
    for name in slaves(scene):
        comp = Component(name, Path(paths[name]))
        params = {k: v for k, v in values[name].items()
                  if k in comp.variables() and comp.variables()[k].causality == "parameter"}
        comps[name] = Component(name, Path(paths[name]), params)
    connections = []
    for a, block_a, b, block_b in field_links(scene):
        size = blocks(comps[a], "output")[block_a]
        if blocks(comps[b], "input").get(block_b) != size:
            raise ValueError(f"{a}.{block_a} ({size} values) does not fit {b}.{block_b}")
        connections += field_connections(a, block_a, b, block_b, size)
    return write_ssp(out, list(comps.values()), connections, step_size=step, stop_time=stop, name="ColonTwin")
