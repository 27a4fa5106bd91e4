"""A scene through Algorithm 1: the twin's components from either backend, the loop, and the recorder.

``run_scene(scene, out_dir, preset, driver="fmpy")`` builds (or reuses) the FMUs, writes ``out_dir/ColonTwin.ssp``
(components, order, connections and the scene's parameter values) and runs the FMUs of that package through fmpy;
``driver="direct"`` runs the same block components (:mod:`colontwin.twin.components`) in process with the same
links. Both record through one :class:`~colontwin.coupling.recorder.Recorder`. With ``[lumen] coupling =
'two_way'`` the (ColonMechanics, ColonLumen) pair is the loop's strongly coupled group (:func:`two_way_group`, its
settings the lumen's policy, :mod:`colontwin.lumen.two_way`).

The coupled twin and an EP-only scene are two plans (:class:`TwinPlan`, :class:`colontwin.coupling.ep_scene.EPPlan`)
through one pipeline, :func:`colontwin.coupling.run.run_plan`; a study scene runs its study
(:mod:`colontwin.studies`, no loop).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Callable

from colontwin.coupling.loop import CoupledLoop, Link, StrongGroup
from colontwin.coupling.recorder import Recorder
from colontwin.coupling.run import System, closing
from colontwin.coupling.system import colon_system
from colontwin.scenes import Scene

log = logging.getLogger(__name__)

def two_way_group(lumen, *, H: float, length: float, inner_radius: float, wall_thickness: float,
                  mu: float | None = None, mechanics=None) -> StrongGroup:
    """The strongly coupled (ColonMechanics, ColonLumen) group of a two-way run: the iteration's settings from the
    lumen's policy (:func:`colontwin.lumen.two_way.two_way_settings`: ``lumen`` the lumen parameters, ``H`` the
    communication step in s, the tube in cm, the wall's stiffness ``mu`` in kPa or the softest of the ``mechanics``
    parameters' walls); the iterate is the lumen pressure at the stations (kPa), accelerated as ``acceleration``
    says, to ``coupling_tol`` (relative) or ``coupling_atol`` (kPa, RMS over the stations) within
    ``coupling_max_iter`` evaluations, every step's first update relaxed by omega0 = 1 / (1 + g)."""
    from colontwin.coupling.acceleration import IQNILS, Aitken, Relaxation
    from colontwin.lumen.two_way import two_way_settings
    from colontwin.twin.specs import TWO_WAY_LINK

    settings = two_way_settings(lumen, H=H, length=length, inner_radius=inner_radius, wall_thickness=wall_thickness,
                                mu=mu, mechanics=mechanics)
    kind = {"iqn-ils": IQNILS, "aitken": Aitken, "none": Relaxation}[settings.acceleration]
    log.info("two-way lumen coupling: %s, estimated Gauss-Seidel gain %.3g at H = %g s, omega0 = %.3g",
             settings.acceleration, settings.gain, H, settings.omega0)

    def accelerator():
        return kind(tol=settings.tol, max_iter=settings.max_iter, atol=settings.atol, omega0=settings.omega0,
                    divergence=1e3)

    return StrongGroup(("ColonMechanics", "ColonLumen"), Link(*TWO_WAY_LINK), accelerator, settings.describe)


def inprocess_components(scene: Scene, preset: str = "quick", geometry=None) -> tuple[list, object]:
    """The twin's components in process (stepping order) on ``geometry`` (default: the preset's mesh with the
    scene's patch); returns (steppers, geometry)."""
    from colontwin.coupling.inprocess import ComponentStepper
    from colontwin.lumen import cell_centres
    from colontwin.manometry import sensor_z
    from colontwin.twin.components import LumenComponent, MechanicsComponent
    from colontwin.twin.specs import LABELS, has_lumen, n_profile, run_geometry, two_way
    from colontwin.twin.transfer import ep_component

    geo = geometry if geometry is not None else run_geometry(scene, preset)
    z = sensor_z(geo.length)
    mechanics_class = MechanicsComponent
    if scene.mechanics.model == "axisymmetric":  # the (r, z) section model (scenes without a patch)
        from colontwin.twin.section import AxisymmetricMechanicsComponent as mechanics_class
    z_profile = cell_centres(geo.length, n_profile(scene)) if has_lumen(scene) else None
    from colontwin.twin.axial import u_s_stations

    axial = u_s_stations(scene, geo.length)  # u_s at the axial EP's nodes (None: at the 3-D mesh's nodes)
    mech_kw = {} if axial is None else {"u_s_z": axial}
    made = [("ColonEP", lambda: ep_component(scene, geo, preset, patch_enabled=scene.patch.patch_enabled,
                                             warmup=scene.run.warmup, sensor_z=z)),
            ("ColonMechanics", lambda: mechanics_class(geo, scene.mechanics_params(), sensor_z=z,
                                                       z_profile=z_profile, lumen_load=two_way(scene), **mech_kw))]
    if has_lumen(scene):
        made.append(("ColonLumen", lambda: LumenComponent(geo.length, geo.inner_radius,
                                                          scene.section("lumen").as_dict(), sensor_z=z)))
    steppers: list = []
    try:
        for name, make in made:
            steppers.append(ComponentStepper(name, make(), LABELS[name]))
    except BaseException:
        for st in steppers:
            st.close()
        raise
    return steppers, geo


def run_scene(scene: Scene, out_dir: str | Path, preset: str = "quick", *, driver: str = "fmpy",
              t_end: float | None = None, progress: bool = True, log: bool = False, fields: bool = False,
              fmu_dir: str | Path | None = None, fmus: dict[str, str | Path] | None = None,
              resume=None) -> dict:
    """Run ``scene`` for ``t_end`` s (default the scene's) after its EP warm-up and write into ``out_dir``:
    ``hrm.csv``, ``radii.csv``, ``summary.json``, the maps, and with ``fields`` u_s and the displacement for
    ParaView (``fields/``). ``driver``: 'fmpy' (FMUs from ``fmus`` or built in ``fmu_dir``) or 'direct'.
    Every ``scene.run.checkpoint_every`` steps a checkpoint goes to ``out_dir/checkpoints``; ``resume`` (a
    :class:`~colontwin.coupling.checkpoint.Checkpoint`, see ``resume_run``) continues from one. An EP-only scene
    runs ColonEP alone (:class:`~colontwin.coupling.ep_scene.EPPlan`), a study scene its study
    (:func:`colontwin.studies.run_study`). Returns the summary; on failure the summary says so and everything
    recorded so far stays on disk."""
    from colontwin.coupling.checkpoint import run_info
    from colontwin.coupling.run import run_plan
    from colontwin.twin.specs import ep_only, ep_preset, run_preset

    if driver not in ("fmpy", "direct"):
        raise ValueError(f"driver must be 'fmpy' or 'direct', got {driver!r}")
    if driver == "direct" and scene.run.fmu_ranks > 1:
        raise ValueError(f"run.fmu_ranks = {scene.run.fmu_ranks} sets the FMUs' worker groups (the FMI master); the "
                         "in-process driver runs on K ranks under mpiexec -n K")
    if scene.study is not None:  # a study of the paper's appendices: in process, no FMU
        from colontwin.studies import run_study

        _ranks(scene, driver)  # one process only

        return run_study(scene, out_dir, preset, driver=driver, t_end=t_end, progress=progress, log=log,
                         fields=fields, fmu_dir=fmu_dir, fmus=fmus, resume=resume)
    preset = run_preset(scene, preset)  # the section mechanics: the 3-D mesh is the EP's
    ep_mesh = ep_preset(scene, preset) or preset  # refuses another EP mesh where it is not built
    t_end = scene.run.t_end if t_end is None else float(t_end)
    comm = _ranks(scene, driver)
    backend = (out_dir, preset, t_end, driver, fmu_dir, fmus, log)
    if ep_only(scene):
        from colontwin.coupling.ep_scene import EPPlan

        plan, comm = EPPlan(scene, *backend, fields=fields), None  # (one process: the checkpoints of one rank)
    else:
        plan = TwinPlan(scene, *backend, ep_mesh=ep_mesh, fields=fields, resume=resume, comm=comm)
    return run_plan(plan, out_dir, checkpoint_every=scene.run.checkpoint_every,
                    run_info=run_info(scene, preset, driver, t_end, fields), t_end=t_end, H=scene.run.H,
                    max_halvings=scene.run.max_halvings, resume=resume, comm=comm, progress=progress)


class TwinPlan:
    """The coupled twin's :class:`~colontwin.coupling.run.Plan`: ColonEP, ColonMechanics (and ColonLumen) through
    the FMI master (``driver`` 'fmpy') or in process ('direct'), recorded by
    :class:`~colontwin.coupling.recorder.Recorder`; with ``[lumen] coupling = 'two_way'`` the (ColonMechanics,
    ColonLumen) pair is the loop's strongly coupled group (:func:`two_way_group`)."""

    def __init__(self, scene: Scene, out_dir, preset: str, t_end: float, driver: str, fmu_dir, fmus, log: bool, *,
                 ep_mesh: str, fields: bool, resume, comm):
        from colontwin.coupling.expected import configuration, expected_error
        from colontwin.twin.specs import has_lumen

        self.scene, self.out_dir, self.preset, self.t_end, self.driver = scene, Path(out_dir), preset, t_end, driver
        self.fmu_dir, self.fmus, self.fmi_log, self.fields, self.resume, self.comm = fmu_dir, fmus, log, fields, resume, comm
        self.meta = {"scene": scene.name, "preset": preset, "ep_preset": ep_mesh,
                     "driver": "fmpy-master" if driver == "fmpy" else "direct",
                     "H_s": scene.run.H, "t_end_s": t_end, "warmup_s": scene.run.warmup,
                     "mechanics": {k: scene.mechanics.as_dict()[k] for k in ("element", "solver")},
                     "patch": {"enabled": bool(scene.patch.patch_enabled),
                               "center_z": float(scene.patch_spec().center_z),
                               "r_max": float(scene.patch_spec().r_max)},
                     "lumen": scene.section("lumen").as_dict() if has_lumen(scene) else None,
                     "configuration": configuration(scene, preset, ep_mesh)}
        self.meta["expected_error"] = expected_error(self.meta["configuration"], scene.name)
        self.label = f"{scene.name} ({self.meta['driver']})"

    def build(self) -> System:
        from colontwin.twin.specs import field_links

        if self.driver == "fmpy":
            system, paths = colon_system(self.scene, self.out_dir, self.preset, self.t_end, self.fmu_dir, self.fmus,
                                         self.fmi_log)
            first = system.components[0]
            self.meta["fmus"] = paths
            return System(system.components, system.links, system.close, float(first.get("length")),
                          float(first.get("inner_radius")), float(first.get("wall_thickness")),
                          Path(first.unzipdir) / "resources" / "colon.msh")
        components, geo = inprocess_components(self.scene, self.preset)
        return System(components, [Link(*lk) for lk in field_links(self.scene)], closing(components), geo.length,
                      geo.inner_radius, geo.wall_thickness, geo.msh_path)

    def recorder(self, system: System, resume) -> Recorder:
        from colontwin.lumen import cell_centres
        from colontwin.manometry import sensor_z
        from colontwin.twin.specs import has_lumen, n_profile

        z_profile = cell_centres(system.length, n_profile(self.scene)) if has_lumen(self.scene) else None
        self.meta["mpi_ranks"] = self.comm.size
        return Recorder(self.out_dir, sensor_z(system.length), self.meta, z_profile=z_profile, resume=resume,
                        write=self.comm.rank == 0)

    def open(self, system: System) -> list:
        if not (self.fields and self.comm.rank == 0):
            return []
        from colontwin.coupling.paraview import FieldWriter
        from colontwin.twin.axial import u_s_stations

        resume = self.resume
        folder = self.out_dir / ("fields" if resume is None else f"fields_from_step{resume.step}")
        return [FieldWriter(system.msh, folder, u_s_z=u_s_stations(self.scene, system.length))]

    def strong(self, system: System) -> StrongGroup | None:
        from colontwin.twin.specs import two_way

        if not two_way(self.scene):
            return None
        return two_way_group(self.scene.section("lumen").as_dict(), H=self.scene.run.H, length=system.length,
                             inner_radius=system.inner_radius, wall_thickness=system.wall_thickness,
                             mechanics=self.scene.mechanics_params())

    def started(self, loop: CoupledLoop, rec: Recorder) -> None:
        rec.count("startup_newton_iterations", int(loop.by_name["ColonMechanics"].get_scalar("newton_iterations")))

    def on_step(self, loop: CoupledLoop, rec: Recorder, opened: list) -> Callable[[float, float], None]:
        return _twin_recording(loop, rec, self.scene, opened[0] if opened else None)


def serial_reason(scene: Scene, driver: str, k: int) -> str | None:
    """Why this run cannot run on ``k > 1`` MPI ranks (what runs on one process only: the FMI master, EP-only and
    study scenes, the section mechanics, EP on its own mesh), None when it can. Checkpoints and ``--resume`` run on
    any number of ranks (the checkpoint holds the partition-independent state, :mod:`colontwin.twin.global_state`).
    Also checked by ``colontwin sweep --ranks K`` before it submits."""
    from colontwin.twin.specs import ep_only

    if scene.study is not None:
        return f"study scenes run on one process: run {scene.name!r} without mpiexec ({k} ranks)"
    if driver != "direct":
        return f"the FMI master (--driver {driver}) is serial: on {k} MPI ranks run --driver direct"
    if ep_only(scene):
        return f"EP-only scenes run on one process: run {scene.name!r} without mpiexec ({k} ranks)"
    if scene.mechanics.model != "full":
        return f"mechanics.model = {scene.mechanics.model!r} is serial: run it without mpiexec ({k} ranks)"
    if scene.ep.mesh_preset != "same":  # the node transfer and the axial EP (its exchange) are serial
        return (f"EP on its own mesh ([ep] mesh_preset = {scene.ep.mesh_preset!r}) is serial: on {k} MPI ranks run "
                "with --set ep.mesh_preset=same")
    return None


def _ranks(scene: Scene, driver: str):
    """The communicator of the run (MPI.COMM_WORLD: under ``mpiexec -n K`` the in-process driver distributes the
    mesh over the K ranks; the components and the loop run on all of them, rank 0 writes). On K > 1: ValueError for
    what runs on one process only (:func:`serial_reason`); the other ranks log warnings and errors only."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    if comm.size == 1:
        return comm
    why = serial_reason(scene, driver, comm.size)
    if why:
        raise ValueError(why)
    if comm.rank != 0:
        logging.getLogger("colontwin").setLevel(max(logging.getLogger("colontwin").getEffectiveLevel(),
                                                     logging.WARNING))
    return comm


def _twin_recording(loop: CoupledLoop, rec: Recorder, scene: Scene, writer) -> Callable[[float, float], None]:
    """What the twin records after each communication step: counters, the HRM row, the fields on request."""
    ep, mech, lumen = loop.by_name["ColonEP"], loop.by_name["ColonMechanics"], loop.by_name.get("ColonLumen")
    dt = float(scene.ep.dt)

    def on_step(t: float, H: float) -> None:
        t0 = time.perf_counter()
        rec.count("ep_steps", int(round(H / dt)))
        rec.count("mechanics_skipped" if bool(mech.get_scalar("skipped")) else "mechanics_solves")
        rec.count("newton_iterations", int(mech.get_scalar("newton_iterations")))
        p, r_i, r_o = (mech.get_block(name) for name in ("p_sensor", "r_inner", "r_outer"))
        if lumen is None:
            rec.add_time("exchange_s", time.perf_counter() - t0)
            rec.record(t, p, r_i, r_o)
        else:  # hrm.csv is the catheter's reading; the Lame estimate goes beside it
            catheter, r_profile, p_profile = (lumen.get_block(name) for name in ("p_sensor", "r_profile", "p_profile"))
            rec.add_time("exchange_s", time.perf_counter() - t0)
            rec.record(t, catheter, r_i, r_o, p_lame=p, r_profile=r_profile, p_profile=p_profile)
        if writer is not None:
            t1 = time.perf_counter()
            writer.write(t, ep.get_block("u_s"), mech.get_block("displacement"))
            rec.add_time("io_s", time.perf_counter() - t1)

    return on_step
