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

import numpy as np

from colontwin.coupling.loop import CoupledLoop, Link, StrongGroup
from colontwin.coupling.recorder import Recorder
from colontwin.coupling.run import System, closing
from colontwin.coupling.system import colon_system
from colontwin.scenes import RunPlan, Scene, resolve_plan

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
    from colontwin.twin.names import TWO_WAY_LINK

    settings = two_way_settings(lumen, H=H, length=length, inner_radius=inner_radius, wall_thickness=wall_thickness,
                                mu=mu, mechanics=mechanics)
    kind = {"iqn-ils": IQNILS, "aitken": Aitken, "none": Relaxation}[settings.acceleration]
    log.info("two-way lumen coupling: %s, estimated Gauss-Seidel gain %.3g at H = %g s, omega0 = %.3g",
             settings.acceleration, settings.gain, H, settings.omega0)

    def accelerator():
        return kind(tol=settings.tol, max_iter=settings.max_iter, atol=settings.atol, omega0=settings.omega0,
                    divergence=1e3)

    return StrongGroup(("ColonMechanics", "ColonLumen"), Link(*TWO_WAY_LINK), accelerator, settings.describe)


def inprocess_components(plan: RunPlan, scene: Scene, geometry=None) -> tuple[list, object]:
    """The twin's components of the run ``plan`` in process (stepping order) on ``geometry`` (default: the plan's
    mesh with the patch of ``scene``, the scene the plan was resolved from and whose physics parameters the
    components read); returns (steppers, geometry)."""
    from colontwin.coupling.inprocess import ComponentStepper
    from colontwin.twin.baked import mechanics_class
    from colontwin.twin.components import LumenComponent
    from colontwin.twin.ep_window import exchange_kw
    from colontwin.twin.names import LABELS
    from colontwin.twin.specs import run_geometry
    from colontwin.twin.transfer import ep_component

    geo = geometry if geometry is not None else run_geometry(plan, scene)
    plan.check_length(geo.length, f"the {plan.preset!r} mesh")
    z = np.array(plan.sensor_z)
    mechanics = mechanics_class(plan.mechanics_model)  # 3-D, the (r, z) section or the section with the window
    z_profile = np.array(plan.z_profile) if plan.has_lumen else None
    mech_kw = exchange_kw(plan, scene, geo)  # u_s at the axial EP's (and the window EP's) nodes, or the mesh's
    made = {"ColonEP": lambda: ep_component(plan, scene, geo, patch_enabled=scene.patch.patch_enabled,
                                            warmup=plan.warmup, sensor_z=z),
            "ColonMechanics": lambda: mechanics(geo, scene.mechanics_params(), sensor_z=z,
                                                z_profile=z_profile, lumen_load=plan.two_way, **mech_kw),
            "ColonLumen": lambda: LumenComponent(geo.length, geo.inner_radius, scene.section("lumen").as_dict(),
                                                 sensor_z=z)}
    steppers: list = []
    try:
        for name in plan.components:
            steppers.append(ComponentStepper(name, made[name](), LABELS[name]))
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
    Every ``[run] checkpoint_every`` steps a checkpoint goes to ``out_dir/checkpoints``; ``resume`` (a
    :class:`~colontwin.coupling.checkpoint.Checkpoint`, see ``resume_run``) continues from one. The scene, the
    ``preset`` and ``t_end`` are resolved once into the run plan (:func:`colontwin.scenes.resolve_plan`), which
    everything below reads. An EP-only scene runs ColonEP alone (:class:`~colontwin.coupling.ep_scene.EPPlan`), a
    study scene its study (:func:`colontwin.studies.run_study`). Returns the summary; on failure the summary says so
    and everything recorded so far stays on disk."""
    from colontwin.coupling.checkpoint import run_info
    from colontwin.coupling.run import run_plan

    if driver not in ("fmpy", "direct"):
        raise ValueError(f"driver must be 'fmpy' or 'direct', got {driver!r}")
    plan = resolve_plan(scene, preset, t_end=t_end)  # refuses another EP mesh where it is not built
    if driver == "direct" and plan.fmu_ranks > 1:
        raise ValueError(f"run.fmu_ranks = {plan.fmu_ranks} sets the FMUs' worker groups (the FMI master); the "
                         "in-process driver runs on K ranks under mpiexec -n K")
    if plan.is_study:  # a study of the paper's appendices: in process, no FMU
        from colontwin.studies import run_study

        _ranks(plan, driver)  # one process only

        return run_study(scene, out_dir, preset, driver=driver, t_end=t_end, progress=progress, log=log,
                         fields=fields, fmu_dir=fmu_dir, fmus=fmus, resume=resume)
    comm = _ranks(plan, driver)
    backend = (out_dir, driver, fmu_dir, fmus, log)
    if plan.ep_only:
        from colontwin.coupling.ep_scene import EPPlan

        run, comm = EPPlan(plan, scene, *backend, fields=fields), None  # (one process: the checkpoints of one rank)
    else:
        run = TwinPlan(plan, scene, *backend, fields=fields, resume=resume, comm=comm)
    return run_plan(run, out_dir, checkpoint_every=plan.checkpoint_every,
                    run_info=run_info(scene, plan.preset, driver, plan.t_end, fields), t_end=plan.t_end, H=plan.H,
                    max_halvings=plan.max_halvings, resume=resume, comm=comm, progress=progress)


class TwinPlan:
    """The coupled twin's :class:`~colontwin.coupling.run.Plan` for the run ``plan`` (a
    :class:`colontwin.scenes.RunPlan`, resolved from ``scene``): ColonEP, ColonMechanics (and ColonLumen) through
    the FMI master (``driver`` 'fmpy') or in process ('direct'), recorded by
    :class:`~colontwin.coupling.recorder.Recorder`; with two-way lumen coupling the (ColonMechanics, ColonLumen) pair
    is the loop's strongly coupled group (:func:`two_way_group`)."""

    def __init__(self, plan: RunPlan, scene: Scene, out_dir, driver: str, fmu_dir, fmus, log: bool, *,
                 fields: bool, resume, comm):
        from colontwin.coupling.expected import expected_error

        self.plan, self.scene, self.out_dir, self.driver = plan, scene, Path(out_dir), driver
        self.fmu_dir, self.fmus, self.fmi_log, self.fields, self.resume, self.comm = fmu_dir, fmus, log, fields, resume, comm
        self.meta = {"scene": plan.scene, "preset": plan.preset, "ep_preset": plan.ep_mesh,
                     "driver": "fmpy-master" if driver == "fmpy" else "direct",
                     "H_s": plan.H, "t_end_s": plan.t_end, "warmup_s": plan.warmup,
                     "mechanics": {k: scene.mechanics.as_dict()[k] for k in ("element", "solver")},
                     "patch": {"enabled": bool(scene.patch.patch_enabled),
                               "center_z": float(scene.patch_spec().center_z),
                               "r_max": float(scene.patch_spec().r_max)},
                     "lumen": dict(plan.parameters["ColonLumen"]) if plan.has_lumen else None,
                     "configuration": dict(plan.configuration)}
        self.meta["expected_error"] = expected_error(self.meta["configuration"], plan.scene)
        self.label = f"{plan.scene} ({self.meta['driver']})"

    def build(self) -> System:
        plan = self.plan
        if self.driver == "fmpy":
            system, paths = colon_system(plan, self.scene, self.out_dir, self.fmu_dir, self.fmus, self.fmi_log)
            first = system.components[0]
            self.meta["fmus"] = paths
            length = float(first.get("length"))
            plan.check_length(length, "the FMUs' tube")
            return System(system.components, system.links, system.close, length,
                          float(first.get("inner_radius")), float(first.get("wall_thickness")),
                          Path(first.unzipdir) / "resources" / "colon.msh")
        components, geo = inprocess_components(plan, self.scene)
        return System(components, [Link(*lk) for lk in plan.links], closing(components), geo.length,
                      geo.inner_radius, geo.wall_thickness, geo.msh_path)

    def recorder(self, system: System, resume) -> Recorder:
        plan = self.plan
        z_profile = np.array(plan.z_profile) if plan.has_lumen else None
        self.meta["mpi_ranks"] = self.comm.size
        return Recorder(self.out_dir, np.array(plan.sensor_z), self.meta, z_profile=z_profile, resume=resume,
                        write=self.comm.rank == 0)

    def open(self, system: System) -> list:
        if not (self.fields and self.comm.rank == 0):
            return []
        from colontwin.coupling.paraview import FieldWriter
        from colontwin.twin.axial import axial_nodes, u_s_stations
        from colontwin.twin.names import WINDOW

        resume = self.resume
        folder = self.out_dir / ("fields" if resume is None else f"fields_from_step{resume.step}")
        u_s_z = (axial_nodes(system.length, self.plan.ep_axial_cells) if self.plan.ep_preset == WINDOW
                 else u_s_stations(self.plan, system.length))  # the window EP's: its axial part
        return [FieldWriter(system.msh, folder, u_s_z=u_s_z)]

    def strong(self, system: System) -> StrongGroup | None:
        if not self.plan.two_way:
            return None
        return two_way_group(self.scene.section("lumen").as_dict(), H=self.plan.H, length=system.length,
                             inner_radius=system.inner_radius, wall_thickness=system.wall_thickness,
                             mechanics=self.scene.mechanics_params())

    def started(self, loop: CoupledLoop, rec: Recorder) -> None:
        rec.count("startup_newton_iterations", int(loop.by_name["ColonMechanics"].get_scalar("newton_iterations")))

    def on_step(self, loop: CoupledLoop, rec: Recorder, opened: list) -> Callable[[float, float], None]:
        return _twin_recording(loop, rec, self.plan.ep_dt, opened[0] if opened else None)


def serial_reason(plan: RunPlan, driver: str, k: int) -> str | None:
    """Why the run ``plan`` cannot run on ``k > 1`` MPI ranks (what runs on one process only: the FMI master,
    EP-only and study scenes, the section mechanics, EP on its own mesh), None when it can. Checkpoints and
    ``--resume`` run on any number of ranks (the checkpoint holds the partition-independent state,
    :mod:`colontwin.twin.global_state`). Also checked by ``colontwin sweep --ranks K`` before it submits."""
    if plan.is_study:
        return f"study scenes run on one process: run {plan.scene!r} without mpiexec ({k} ranks)"
    if driver != "direct":
        return f"the FMI master (--driver {driver}) is serial: on {k} MPI ranks run --driver direct"
    if plan.ep_only:
        return f"EP-only scenes run on one process: run {plan.scene!r} without mpiexec ({k} ranks)"
    if plan.mechanics_model != "full":
        return f"mechanics.model = {plan.mechanics_model!r} is serial: run it without mpiexec ({k} ranks)"
    if plan.ep_mesh_preset != "same":  # the node transfer and the axial EP (its exchange) are serial
        return (f"EP on its own mesh ([ep] mesh_preset = {plan.ep_mesh_preset!r}) is serial: on {k} MPI ranks run "
                "with --set ep.mesh_preset=same")
    return None


def _ranks(plan: RunPlan, driver: str):
    """The communicator of the run (MPI.COMM_WORLD: under ``mpiexec -n K`` the in-process driver distributes the
    mesh over the K ranks; the components and the loop run on all of them, rank 0 writes). On K > 1: ValueError for
    what runs on one process only (:func:`serial_reason`); the other ranks log warnings and errors only."""
    from mpi4py import MPI

    comm = MPI.COMM_WORLD
    if comm.size == 1:
        return comm
    why = serial_reason(plan, driver, comm.size)
    if why:
        raise ValueError(why)
    if comm.rank != 0:
        logging.getLogger("colontwin").setLevel(max(logging.getLogger("colontwin").getEffectiveLevel(),
                                                     logging.WARNING))
    return comm


def _twin_recording(loop: CoupledLoop, rec: Recorder, dt: float, writer) -> Callable[[float, float], None]:
    """What the twin records after each communication step (``dt``: the EP step, s): counters, the HRM row, the
    fields on request."""
    ep, mech, lumen = loop.by_name["ColonEP"], loop.by_name["ColonMechanics"], loop.by_name.get("ColonLumen")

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
