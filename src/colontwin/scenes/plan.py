"""The run plan: a scene, the run's geometry preset and the command line's run settings resolved once into plain,
frozen values (issue 21, item 1): which components step in which order, on which meshes, with which parameter
values and links, with which lumen coupling, where the sensors and the lumen stations are, which readings the run
writes and which configuration of the work-precision front it is (the expected-error key).

``resolve_plan(scene, preset)`` answers every scene question of a run in one place. The CLI (``colontwin run``),
the coupling (``coupling.run_scene`` resolves it once and hands it to its plans, both backends and the recorder)
and the twin's build side (``twin.specs``: the FMUs' specs, their parameter values, the links, the SSP package)
read it; none of them decides a scene question again. The twin does not import this module (it is handed the plan,
and the scene object where it needs physics parameters). ``resolve_plan(None, preset)`` is the plan of the bare
FMUs (``build_fmus.py`` without ``--scene``: EP and mechanics with their defaults). Lengths in cm, times in s.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

from colontwin.errors import SceneError
from colontwin.parameters import SECTION_MODELS
from colontwin.twin.names import AXIAL, DISPLACEMENT_LINK, R_PROFILE_LINK, SLAVES, TWO_WAY_LINK, U_S_LINK, WINDOW

__all__ = ["COMPONENTS", "RunPlan", "check_axisymmetric_ep", "resolve_plan"]

#: The twin's components in the order Algorithm 1 steps them (Gauss-Seidel): :data:`colontwin.twin.names.SLAVES`.
COMPONENTS = SLAVES

#: The tube's length (cm) of every geometry preset.
TUBE_LENGTH = 50.0

Link = tuple[str, str, str, str]


@dataclass(frozen=True)
class RunPlan:
    """One run of a scene, resolved: nothing below it decides a scene question again."""

    scene: str | None  # the scene's name (None: the bare FMUs, no scene)
    mode: str  # 'coupled', 'ep_only' or the name of a study
    components: tuple[str, ...]  # the twin's components in stepping order; () for a study
    links: tuple[Link, ...]  # block links (start component, block, end component, block) among the components
    parameters: Mapping[str, Mapping[str, Any]]  # component -> the values the scene gives it (read-only)
    preset: str  # the run's 3-D mesh (the FMUs' colon.msh, the exchange mesh)
    ep_preset: str | None  # ColonEP's own mesh when it is not the run's ('axial': the axial EP), else None
    ep_mesh_preset: str  # the scene's [ep] mesh_preset as written ('same', a preset, 'axial')
    ep_axial_cells: int  # the axial EP's cells (0: a 3-D EP mesh)
    u_s_axial: bool  # u_s is exchanged at the axial EP's nodes (the axial EP with the section or the window)
    mechanics_model: str  # 'full' (3-D), 'axisymmetric' (the (r, z) section) or 'window' (the section + 3-D window)
    lumen_coupling: str  # 'off', 'one_way' or 'two_way', as the run couples the lumen
    n_profile: int  # lumen stations (0: no lumen)
    H: float  # communication step (s)
    t_end: float | None  # coupled time after the warm-up (s); None: no stop time (the bare FMUs)
    warmup: float  # EP-only entrainment before t = 0 (s)
    ep_dt: float  # EP time step (s)
    max_halvings: int
    checkpoint_every: int  # communication steps between checkpoints (0: none)
    fmu_ranks: int  # the FMUs' worker-group ranks under the FMI master (1: in process)
    length: float  # the tube's length (cm)
    sensor_z: tuple[float, ...]  # the HRM sensors' axial positions (cm)
    z_profile: tuple[float, ...]  # the lumen stations (cm); () without a lumen
    readings: tuple[str, ...]  # 'catheter' (the lumen's, hrm.csv) and/or 'lame' (the wall's); () without HRM
    configuration: Mapping[str, Any] | None  # the front's configuration and settings_key (a coupled run), else None

    @property
    def has_lumen(self) -> bool:
        return self.lumen_coupling != "off"

    @property
    def two_way(self) -> bool:
        """The lumen's pressure loads the wall: the (mechanics, lumen) pair is iterated within each step."""
        return self.lumen_coupling == "two_way"

    @property
    def ep_only(self) -> bool:
        return self.mode == "ep_only"

    @property
    def is_study(self) -> bool:
        return self.mode not in ("coupled", "ep_only")

    @property
    def ep_mesh(self) -> str:
        """The EP's mesh: its own preset (or 'axial'), else the run's."""
        return self.ep_preset or self.preset

    def check_length(self, length: float, what: str = "the geometry") -> None:
        """ValueError when ``length`` (cm, of the mesh or the FMUs a run built) is not the plan's: the sensors and
        stations of the plan are on a tube of :attr:`length`."""
        if abs(float(length) - self.length) > 1e-12 * self.length:
            raise ValueError(f"{what} is {float(length):g} cm long, the run plan's tube {self.length:g} cm: the plan's "
                             "sensors and lumen stations would not be on it (resolve_plan(..., length=...))")


def _frozen(values: Mapping[str, Mapping[str, Any]]) -> Mapping[str, Mapping[str, Any]]:
    return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in values.items()})


def _run_mesh(scene, preset: str, twin_run: bool) -> str:
    """The preset of the run's 3-D mesh: ``preset``, except with the section mechanics (``[mechanics] model =
    'axisymmetric'``), which has no 3-D mesh of its own: there the 3-D mesh is the EP's, so the scene's ``[ep]
    mesh_preset`` (when not 'same' or 'axial') is the run's preset, and u_s reaches the section without an
    interpolation onto a coarser exchange mesh (on the front that interpolation costs 17 % (quick), 6.5 % (default)
    of the Lame map: docs/benchmarks.md, the front against the axisymmetric reference)."""
    ep_mesh = str(scene.ep.mesh_preset)
    if twin_run and str(scene.mechanics.model) == "axisymmetric" and ep_mesh not in ("same", AXIAL, WINDOW):
        return ep_mesh
    return preset


def _ep_own(scene, run_mesh: str, ep_only: bool) -> str | None:
    """ColonEP's own preset for the run's mesh ``run_mesh``: None when it is that mesh ('same' or ``run_mesh``
    itself; with a layered ``run_mesh`` 'same' is that preset's tetrahedral EP mesh,
    :data:`colontwin.geometry_layered.LAYERED_PRESETS`); :class:`SceneError` for an EP-only run asked for another
    (there ``--preset`` is the EP's mesh)."""
    from colontwin.geometry_layered import ep_preset_of

    name = str(scene.ep.mesh_preset)
    if name == "same" and ep_preset_of(run_mesh) is not None and not ep_only:
        name = ep_preset_of(run_mesh)  # a layered mechanics mesh: the EP stays on its tetrahedral preset
    if name in ("same", run_mesh):
        return None
    if ep_only:
        raise SceneError(f"scene {scene.name}: [ep] mesh_preset = {name!r} (the mechanics on {run_mesh!r}): an "
                         f"EP-only run has no mechanics mesh; run it with --preset {name}")
    return name


def check_axisymmetric_ep(scene) -> None:
    """:class:`SceneError` when ``scene``'s EP is not a function of z alone (the axial EP,
    :mod:`colontwin.twin.axial`, would not be its solution): the plan of a run on the axial EP checks it."""
    ep = scene.ep
    why = []
    if scene.patch.patch_enabled and (float(ep.D_patch_factor) != 1.0 or float(ep.reaction_patch_factor) != 1.0):
        why.append(f"the patch changes the EP (D_patch_factor = {ep.D_patch_factor}, reaction_patch_factor = "
                   f"{ep.reaction_patch_factor})")
    if bool(ep.mechano_electric_feedback):
        why.append("the mechano-electric feedback is on (the deformation varies with the angle)")
    if why:
        raise SceneError(f"scene {scene.name}: [ep] mesh_preset = 'axial' needs an EP that depends on z alone, but "
                         f"{' and '.join(why)}; use a 3-D EP mesh ('same', 'quick', 'default' or 'fine')")


def check_window_ep(scene) -> None:
    """:class:`SceneError` unless ``scene`` can run the window EP (``[ep] mesh_preset = 'window'``,
    :mod:`colontwin.twin.ep_window`): the mechanics' window (``[mechanics] model = 'window'``, whose window the EP
    shares) and no mechano-electric feedback."""
    why = []
    if str(scene.mechanics.model) != "window":
        why.append(f"[mechanics] model = 'window' (the window EP shares the mechanics' window; the scene has "
                   f"{str(scene.mechanics.model)!r})")
    if bool(scene.ep.mechano_electric_feedback):
        why.append("the mechano-electric feedback is on (the window EP has none)")
    if why:
        raise SceneError(f"scene {scene.name}: [ep] mesh_preset = 'window' needs {' and '.join(why)}")


def _links(scene, components: tuple[str, ...], coupling: str) -> tuple[Link, ...]:
    """``u_s`` EP -> mechanics; ``displacement`` mechanics -> EP only with mechano-electric feedback (without it EP
    never reads the block: neither the master nor libcosim should move 3N values per step for nothing);
    ``r_profile`` mechanics -> lumen with a lumen (the lumen reads the wall); with two-way coupling also
    :data:`colontwin.twin.names.TWO_WAY_LINK`, the lumen's ``p_profile`` back to the wall's ``p_lumen_profile``
    (iterated within the step by the master); none for EP alone or a study."""
    if "ColonMechanics" not in components:
        return ()
    links = [U_S_LINK]
    if scene is None or bool(scene.ep.mechano_electric_feedback):
        links.append(DISPLACEMENT_LINK)
    if coupling != "off":
        links.append(R_PROFILE_LINK)
    if coupling == "two_way":
        links.append(TWO_WAY_LINK)
    return tuple(links)


def _parameters(scene) -> dict[str, dict[str, Any]]:
    """The values the scene gives each FMU (by variable name): EP with the patch switch and the run's ``warmup``,
    mechanics with the patch group, both with ``ranks`` = ``[run] fmu_ranks`` when it is > 1 (1: the FMUs'
    default); none without a scene."""
    if scene is None:
        return {name: {} for name in SLAVES}
    ranks = {"ranks": int(scene.run.fmu_ranks)} if scene.run.fmu_ranks > 1 else {}
    return {"ColonEP": {**scene.ep.as_dict(), **scene.patch.as_dict(), "warmup": float(scene.run.warmup), **ranks},
            "ColonMechanics": {**scene.mechanics_params(), **ranks}, "ColonLumen": scene.section("lumen").as_dict()}


def _bare(preset: str, length: float) -> RunPlan:
    """The plan of the FMUs without a scene: EP and mechanics with their own defaults, no values set, no stop."""
    from colontwin.manometry.sensors import sensor_z
    from colontwin.parameters import EP
    from colontwin.scenes.schema import RUN

    return RunPlan(
        scene=None, mode="coupled", components=SLAVES[:2], links=_links(None, SLAVES[:2], "off"),
        parameters=_frozen(_parameters(None)), preset=preset, ep_preset=None, ep_mesh_preset="same",
        ep_axial_cells=0, u_s_axial=False, mechanics_model="full", lumen_coupling="off", n_profile=0,
        H=float(RUN["H"].default), t_end=None, warmup=float(RUN["warmup"].default), ep_dt=float(EP["dt"].default),
        max_halvings=int(RUN["max_halvings"].default),
        checkpoint_every=int(RUN["checkpoint_every"].default), fmu_ranks=1, length=float(length),
        sensor_z=tuple(float(z) for z in sensor_z(length)), z_profile=(), readings=("lame",), configuration=None)


def resolve_plan(scene, preset: str = "quick", *, t_end: float | None = None,
                 length: float = TUBE_LENGTH) -> RunPlan:
    """The plan of ``scene`` (a :class:`colontwin.scenes.Scene`; None: the bare FMUs) run on the geometry ``preset``,
    for ``t_end`` s (default the scene's) on a tube of ``length`` cm. :class:`SceneError` for an EP-only run asked
    for an EP mesh other than ``preset`` (there ``--preset`` is the EP's mesh) and for an axial EP that does not
    depend on z alone (:func:`check_axisymmetric_ep`)."""
    if scene is None:
        return _bare(preset, length)
    from colontwin.lumen.grid import cell_centres
    from colontwin.manometry.sensors import sensor_z
    from colontwin.scenes.configuration import configuration

    mode = str(scene.run.mode)
    ep_only = mode == "ep_only"
    study = scene.study is not None
    twin_run = not ep_only and not study
    coupling = str(scene.section("lumen").coupling) if twin_run else "off"
    model = str(scene.mechanics.model)
    run_mesh = _run_mesh(scene, preset, twin_run)
    ep_own = _ep_own(scene, run_mesh, ep_only)
    if twin_run and ep_own == AXIAL:
        check_axisymmetric_ep(scene)
    if twin_run and ep_own == WINDOW:
        check_window_ep(scene)
    if study:
        components: tuple[str, ...] = ()
    elif ep_only:
        components = SLAVES[:1]
    else:
        components = SLAVES if coupling != "off" else SLAVES[:2]
    axial = ep_own == AXIAL
    n_profile = int(scene.section("lumen").n_profile) if coupling != "off" else 0
    readings = (("catheter", "lame") if coupling != "off" else ("lame",)) if twin_run else ()
    run = scene.run
    return RunPlan(
        scene=scene.name, mode=mode, components=components, links=_links(scene, components, coupling),
        parameters=_frozen(_parameters(scene)), preset=run_mesh, ep_preset=ep_own,
        ep_mesh_preset=str(scene.ep.mesh_preset), ep_axial_cells=int(scene.ep.axial_cells) if ep_own in (AXIAL, WINDOW) else 0,
        u_s_axial=axial and model in SECTION_MODELS, mechanics_model=model, lumen_coupling=coupling,
        n_profile=n_profile, H=float(run.H), t_end=float(run.t_end if t_end is None else t_end),
        warmup=float(run.warmup), ep_dt=float(scene.ep.dt), max_halvings=int(run.max_halvings),
        checkpoint_every=int(run.checkpoint_every), fmu_ranks=int(run.fmu_ranks), length=float(length),
        sensor_z=tuple(float(z) for z in sensor_z(length)),
        z_profile=tuple(float(z) for z in cell_centres(length, n_profile)) if n_profile else (),
        readings=readings,
        configuration=MappingProxyType(configuration(scene, run_mesh, ep_own or run_mesh)) if twin_run else None)
