"""The run plan: a scene, the run's geometry preset and the command line's run settings resolved once into plain,
frozen values (issue 21, item 1): which components step in which order, on which meshes, with which lumen coupling,
where the sensors and the lumen stations are, which readings the run writes.

``resolve_plan(scene, preset)`` answers every scene question of a run in one place. This is the first step: the
plan and its resolution live here, and ``tests/test_plan.py`` checks that they agree with the answers the twin and
the coupling still compute for themselves (``colontwin.twin.specs``: ``slaves``, ``run_preset``, ``ep_preset``,
``has_lumen``, ``two_way``, ``n_profile``; ``sensor_z`` and ``cell_centres`` at their call sites) for every
catalogue scene; ``colontwin run`` (the CLI) reads its mesh from the plan, the next steps make the twin and the
coupling read it too. Lengths in cm, times in s.
"""

from __future__ import annotations

from dataclasses import dataclass

from colontwin.errors import SceneError

__all__ = ["COMPONENTS", "RunPlan", "resolve_plan"]

#: The twin's components in the order Algorithm 1 steps them (Gauss-Seidel).
COMPONENTS = ("ColonEP", "ColonMechanics", "ColonLumen")

#: The tube's length (cm) of every geometry preset.
TUBE_LENGTH = 50.0


@dataclass(frozen=True)
class RunPlan:
    """One run of a scene, resolved: nothing below it decides a scene question again."""

    scene: str
    mode: str  # 'coupled', 'ep_only' or the name of a study
    components: tuple[str, ...]  # the twin's components in stepping order; () for a study
    preset: str  # the run's 3-D mesh (the FMUs' colon.msh, the exchange mesh)
    ep_preset: str | None  # ColonEP's own mesh when it is not the run's, else None
    mechanics_model: str  # 'full' (3-D) or 'axisymmetric' (the (r, z) section)
    lumen_coupling: str  # 'off', 'one_way' or 'two_way', as the run couples the lumen
    n_profile: int  # lumen stations (0: no lumen)
    H: float  # communication step (s)
    t_end: float  # coupled time after the warm-up (s)
    warmup: float  # EP-only entrainment before t = 0 (s)
    ep_dt: float  # EP time step (s)
    max_halvings: int
    checkpoint_every: int  # communication steps between checkpoints (0: none)
    length: float  # the tube's length (cm)
    sensor_z: tuple[float, ...]  # the HRM sensors' axial positions (cm)
    z_profile: tuple[float, ...]  # the lumen stations (cm); () without a lumen
    readings: tuple[str, ...]  # 'catheter' (the lumen's, hrm.csv) and/or 'lame' (the wall's); () without HRM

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


def resolve_plan(scene, preset: str = "quick", *, t_end: float | None = None,
                 length: float = TUBE_LENGTH) -> RunPlan:
    """The plan of ``scene`` (a :class:`colontwin.scenes.Scene`) run on the geometry ``preset``, for ``t_end`` s
    (default the scene's) on a tube of ``length`` cm. :class:`SceneError` for an EP-only run asked for an EP mesh
    other than ``preset`` (there ``--preset`` is the EP's mesh)."""
    from colontwin.lumen.grid import cell_centres
    from colontwin.manometry.sensors import sensor_z

    mode = str(scene.run.mode)
    ep_only = mode == "ep_only"
    study = scene.study is not None
    twin_run = not ep_only and not study
    coupling = str(scene.section("lumen").coupling) if twin_run else "off"
    model = str(scene.mechanics.model)
    ep_mesh = str(scene.ep.mesh_preset)
    run_mesh = ep_mesh if twin_run and model == "axisymmetric" and ep_mesh not in ("same", "axial") else preset
    ep_own = None if ep_mesh in ("same", run_mesh) else ep_mesh
    if ep_own is not None and ep_only:
        raise SceneError(f"scene {scene.name}: [ep] mesh_preset = {ep_own!r} (the mechanics on {run_mesh!r}): an "
                         f"EP-only run has no mechanics mesh; run it with --preset {ep_own}")
    if study:
        components: tuple[str, ...] = ()
    elif ep_only:
        components = COMPONENTS[:1]
    else:
        components = COMPONENTS if coupling != "off" else COMPONENTS[:2]
    n_profile = int(scene.section("lumen").n_profile) if coupling != "off" else 0
    readings = (("catheter", "lame") if coupling != "off" else ("lame",)) if twin_run else ()
    run = scene.run
    return RunPlan(
        scene=scene.name, mode=mode, components=components, preset=run_mesh, ep_preset=ep_own,
        mechanics_model=model, lumen_coupling=coupling, n_profile=n_profile, H=float(run.H),
        t_end=float(run.t_end if t_end is None else t_end), warmup=float(run.warmup), ep_dt=float(scene.ep.dt),
        max_halvings=int(run.max_halvings), checkpoint_every=int(run.checkpoint_every), length=float(length),
        sensor_z=tuple(float(z) for z in sensor_z(length)),
        z_profile=tuple(float(z) for z in cell_centres(length, n_profile)) if n_profile else (),
        readings=readings)
