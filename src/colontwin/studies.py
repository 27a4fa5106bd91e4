"""A study scene (``[run] mode`` names one of :data:`colontwin.scenes.STUDIES`): the paper's appendix tests run as
catalogue scenes, their solvers in process.

A study builds no FMU and no twin component: ``conduction_velocity`` makes only EP solvers on the 2-D section
(:mod:`colontwin.ep.cv_study`; ``steps.mechanics_solves == 0``), the ``calibration_*`` studies only mechanics solvers
on their own small meshes (:mod:`colontwin.mechanics.calibration`; ``steps.ep_steps == 0``). Under ``driver='fmpy'``
a study runs in process all the same and logs a note (there is no FMU of a 2-D section or a cube). The outputs and
``summary.json`` (timings ``setup_s``, ``ep_s`` or ``mechanics_s``, ``io_s``; counters as a coupled run's) are
written as the study goes: after each N or curve, so a failed study keeps what it measured. No checkpoints (a study
is minutes), so no ``--resume``. :data:`RUNNERS` is the one table from study name to its runner.

A study is no run of the loop, so it sits outside ``colontwin.coupling`` (it imports none of coupling, the twin or
the FMI layer); :func:`colontwin.coupling.run_scene` hands a study scene to :func:`run_study`.
"""

from __future__ import annotations

import csv
import json
import logging
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

_log = logging.getLogger(__name__)


class StudyRecord:
    """``summary.json`` of a study, rewritten (atomically) after each piece; ``timings`` and ``steps`` as in the
    coupled summary."""

    def __init__(self, out: Path, meta: dict[str, Any], steps: dict[str, int]):
        self.out, self.meta = out, dict(meta)
        self.timings: dict[str, float] = {"setup_s": 0.0, "io_s": 0.0}
        self.steps = dict(steps)
        self.results: list[dict[str, Any]] = []
        self.status, self.error = "running", None
        self._t0 = time.perf_counter()
        self.write()

    def add(self, key: str, seconds: float) -> None:
        self.timings[key] = self.timings.get(key, 0.0) + float(seconds)

    def summary(self) -> dict[str, Any]:
        return {**self.meta, "status": self.status, "error": self.error, "rows": len(self.results),
                "wall_s": time.perf_counter() - self._t0, "timings": dict(self.timings), "steps": dict(self.steps),
                "results": self.results}

    def write(self) -> None:
        tmp = self.out / "summary.json.tmp"
        tmp.write_text(json.dumps(self.summary(), indent=2))
        tmp.replace(self.out / "summary.json")

    def io(self, fn: Callable[[], None]) -> None:
        t0 = time.perf_counter()
        fn()
        self.write()
        self.add("io_s", time.perf_counter() - t0)


def _csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([[f"{v:.10g}" if isinstance(v, float) else v for v in row] for row in rows])


def _conduction_velocity(scene, settings: dict[str, Any], rec: StudyRecord) -> None:
    from colontwin.ep.cv_study import cv_run, plot_cv

    rows: list[list[Any]] = []
    ns = sorted(settings["n"])
    for n in ns:
        r = cv_run(n, scene.ep.as_dict(), settings["t_end"], settings["z_a"], settings["z_b"], settings["n_last"])
        rec.add("setup_s", r.setup_s)
        rec.add("ep_s", r.ep_s)
        rec.steps["ep_steps"] += r.ep_steps
        rows.append([r.n, r.nodes, r.cv, r.setup_s + r.ep_s])
        rec.results.append({"N": r.n, "h_cm": 50.0 / r.n, "nodes": r.nodes, "cv_cm_s": r.cv, "ep_steps": r.ep_steps,
                            "setup_s": r.setup_s, "ep_s": r.ep_s})
        _log.info("%s: N = %d (%d nodes): CV = %.4f cm/s after %g s (%.1f s)", scene.name, r.n, r.nodes, r.cv,
                  settings["t_end"], r.setup_s + r.ep_s)
        rec.io(lambda: _csv(rec.out / "cv.csv", ["N", "nodes", "cv_cm_s", "wall_s"], rows))
    mass = "lumped" if scene.ep.mass_lumping else "consistent"
    rec.io(lambda: plot_cv(rec.out / "cv.png", {f"{mass} mass": (ns, [row[2] for row in rows])},
                           f"slow-wave CV at z = {settings['z_a']:g}-{settings['z_b']:g} cm after "
                           f"{settings['t_end']:g} s (dt = {scene.ep.dt:g} s)"))


def _calibration_uniaxial(scene, settings: dict[str, Any], rec: StudyRecord) -> None:
    from colontwin.mechanics.calibration import plot_uniaxial, uniaxial_curve

    curves: list = []
    fe: list[list[Any]] = []
    ana: list[list[Any]] = []

    def write():
        _csv(rec.out / "uniaxial_fe.csv", ["set", "beta_deg", "stretch", "P_fe_kPa", "P_analytic_kPa", "rel_error"], fe)
        _csv(rec.out / "uniaxial_analytic.csv", ["set", "beta_deg", "stretch", "P_kPa"], ana)

    for beta in settings["beta"]:
        for name in settings["sets"]:
            c = uniaxial_curve(name, beta, settings["stretch_max"], settings["n_fe"], settings["n_analytic"],
                               settings["element"], settings["cells"])
            curves.append(c)
            rec.add("mechanics_s", c.mechanics_s)
            rec.steps["mechanics_solves"] += c.solves
            rec.steps["newton_iterations"] += c.iterations
            fe.extend([name, beta, float(lam), float(p), float(pa), float(p / pa - 1)]
                       for lam, p, pa in zip(c.stretch_fe, c.P_fe, c.P_fe_analytic))
            ana.extend([name, beta, float(lam), float(p)] for lam, p in zip(c.stretch, c.P))
            rec.results.append({"set": name, "beta_deg": beta, "stretch_max": float(c.stretch_fe[-1]),
                                "P_fe_kPa": float(c.P_fe[-1]), "P_analytic_kPa": float(c.P_fe_analytic[-1]),
                                "max_rel_error": c.max_rel_error, "mechanics_s": c.mechanics_s})
            _log.info("%s: Table B1 %s, beta = %g deg: P(%g) = %.4f kPa (FE), max rel. error %.1e (%.1f s)",
                      scene.name, name, beta, c.stretch_fe[-1], c.P_fe[-1], c.max_rel_error, c.mechanics_s)
            rec.io(write)
    rec.io(lambda: plot_uniaxial(rec.out / "uniaxial.png", curves, "Uniaxial test (Table B1), FE against "
                                 "semi-analytic"))


def _calibration_inflation(scene, settings: dict[str, Any], rec: StudyRecord) -> None:
    from colontwin.mechanics.calibration import clamped_inflation, plot_inflation

    pressures = np.linspace(0.0, settings["p_max"], settings["n_pressures"])
    c = clamped_inflation(scene.mechanics_params(), pressures, settings["length"], settings["inner_radius"],
                          settings["wall_thickness"], settings["n_r"], settings["n_theta"], settings["n_z"])
    rec.add("setup_s", c.setup_s)
    rec.add("mechanics_s", c.mechanics_s)
    rec.steps["mechanics_solves"] += len(c.p0)
    rec.steps["newton_iterations"] += sum(c.iterations)
    rows = [[float(p), float(a), float(b), n] for p, a, b, n in zip(c.p0, c.r_o, c.r_o_plane_strain, c.iterations)]
    rec.results += [{"p0_kPa": p, "r_o_fe_cm": a, "r_o_plane_strain_cm": b, "newton_iterations": n}
                    for p, a, b, n in rows]
    _log.info("%s: %d pressures to %g kPa: r_o = %.4f cm (FE, clamped), %.4f cm (plane strain) (%.1f s)", scene.name,
              len(c.p0), c.p0[-1], c.r_o[-1], c.r_o_plane_strain[-1], c.setup_s + c.mechanics_s)
    rec.io(lambda: _csv(rec.out / "inflation.csv",
                        ["p0_kPa", "r_o_fe_cm", "r_o_plane_strain_cm", "newton_iterations"], rows))
    rec.io(lambda: plot_inflation(rec.out / "inflation.png", c, settings["length"],
                                  f"Inflation test ({scene.mechanics.element}, Table B2 = [mechanics])"))


#: Study name -> its runner (scene, resolved settings, record); the counters each study reports.
RUNNERS: dict[str, tuple[Callable, dict[str, int]]] = {
    "conduction_velocity": (_conduction_velocity, {"ep_steps": 0, "mechanics_solves": 0}),
    "calibration_uniaxial": (_calibration_uniaxial, {"ep_steps": 0, "mechanics_solves": 0, "newton_iterations": 0}),
    "calibration_inflation": (_calibration_inflation, {"ep_steps": 0, "mechanics_solves": 0,
                                                       "newton_iterations": 0}),
}


#: Study name -> the result line of its summary's ``results`` (what ``colontwin run`` prints).
HEADLINES: dict[str, Callable[[list[dict[str, Any]]], str]] = {
    "conduction_velocity": lambda rows: "CV " + ", ".join(f"{r['cv_cm_s']:.4f} cm/s (N = {r['N']})" for r in rows),
    "calibration_uniaxial": lambda rows: "FE against semi-analytic: max rel. error "
    f"{max((r['max_rel_error'] for r in rows), default=float('nan')):.1e} over {len(rows)} curve(s)",
    "calibration_inflation": lambda rows: (f"outer radius {rows[-1]['r_o_fe_cm']:.4f} cm at p0 = "
                                           f"{rows[-1]['p0_kPa']:g} kPa" if rows else "no pressure solved"),
}


def headline(summary: dict[str, Any]) -> str:
    """``the STUDY study in W s; RESULT`` of a study's summary."""
    name = summary["study"]
    return (f"the {name} study in {summary.get('wall_s', float('nan')):.1f} s; "
            f"{HEADLINES[name](summary.get('results') or [])}")


def run_study(scene, out_dir: str | Path, preset: str = "default", *, driver: str | None = None,
              t_end: float | None = None, progress: bool = True, log: bool = False, fields: bool = False,
              fmu_dir=None, fmus=None, resume=None) -> dict:
    """Run the study of ``scene`` into ``out_dir`` and return its summary; the arguments of
    :func:`colontwin.coupling.run_scene` (``preset`` 'quick' selects the study's ``quick_*`` settings; ``t_end``
    stands for ``run.t_end`` of a study that reads it; ``log``, ``fmu_dir``, ``fmus`` are unused: no FMU;
    ``fields`` and ``resume`` are refused)."""
    if scene.study is None:
        raise ValueError(f"scene {scene.name} runs no study (run.mode = {scene.run.mode!r})")
    from mpi4py import MPI

    if MPI.COMM_WORLD.size > 1:  # (the solvers of a study are built on one process)
        raise ValueError(f"study scenes run on one process: run {scene.name!r} without mpiexec "
                         f"({MPI.COMM_WORLD.size} ranks)")
    if fields:
        raise ValueError(f"the {scene.run.mode} study writes no fields (--fields)")
    if resume is not None:
        raise ValueError(f"the {scene.run.mode} study has no checkpoints to resume from")
    name = scene.run.mode
    runner, steps = RUNNERS[name]
    if driver == "fmpy":
        _log.info("%s: a study runs its solver in process (no FMU); --driver fmpy does not apply", name)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    settings = scene.study_settings(preset)
    if t_end is not None and "t_end" in settings:
        settings["t_end"] = float(t_end)
    meta = {"scene": scene.name, "preset": preset, "mode": name, "study": name, "driver": "in-process (study)",
            "solver": scene.study.kind, "settings": settings}
    rec = StudyRecord(out, meta, steps)
    try:
        runner(scene, settings, rec)
    except BaseException as exc:
        rec.status, rec.error = "failed", f"{type(exc).__name__}: {exc}"
        rec.write()
        raise
    rec.status = "completed"
    rec.write()
    return rec.summary()
