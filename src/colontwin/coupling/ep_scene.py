"""An EP-only scene (``[run] mode = 'ep_only'``, e.g. ``entrainment``): ColonEP alone through the same run pipeline
(:func:`colontwin.coupling.run.run_plan`), loop and backends as a coupled run, recording the entrainment of the ICC
oscillators. :class:`EPPlan` is what differs from the coupled twin's plan, :class:`EPRecorder` its recorder.

Only ColonEP is built and instantiated (the run plan's ``components``): the SSP package lists it alone, the
in-process backend makes no mechanics; ``summary.json`` reports ``steps.mechanics_solves == 0`` and the same
timings as a coupled run (``setup_s``, ``ep_s``, ``exchange_s``, ``state_s``, ``io_s``). Outputs: ``u_s.csv`` and
``u_i.csv`` (``t`` then the ring means at mid-wall at the HRM sensors), ``frequency.csv`` (``z,t,f_cpm``: every
instantaneous ICC frequency), ``entrainment_frequency.png`` (frequency against time and z),
``entrainment_spacetime.png`` (space-time maps of u_s and u_i), and in ``summary.json`` the lock time, proximal
frequency and CV (:mod:`colontwin.ep.entrainment`). Checkpoints and ``--resume`` work as for a coupled run.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from colontwin.coupling.loop import CoupledLoop
from colontwin.coupling.recorder import RunRecord, _Csv, truncate_rows
from colontwin.coupling.run import System, closing
from colontwin.coupling.system import colon_system

FILES = ("u_s.csv", "u_i.csv")


class EPRecorder(RunRecord):
    """Writes the outputs of an EP-only run into ``out_dir`` (see the module docstring); ``z``: the sensors (cm);
    ``resume``: a :meth:`checkpoint_state` to continue from."""

    def __init__(self, out_dir: str | Path, z: np.ndarray, meta: dict[str, Any], flush_every: int = 100,
                 resume: dict[str, Any] | None = None):
        super().__init__(out_dir, meta)
        self.z = np.asarray(z, dtype=float)
        self.flush_every = flush_every
        self.u: dict[str, list[np.ndarray]] = {"u_s": [], "u_i": []}
        self.entrainment: dict[str, Any] | None = None
        header = [f"s_{k + 1}" for k in range(self.z.size)]
        at = {name: None for name in FILES}
        if resume is not None:
            if set(resume["files"]) != set(FILES):
                raise ValueError(f"the checkpoint recorded {sorted(resume['files'])}, this run writes {list(FILES)}")
            rows = int(resume["rows"])
            for name in FILES:
                truncate_rows(self.out / name, int(resume["files"][name]), rows, check_only=True)
            at = {name: (int(resume["files"][name]), rows) for name in FILES}
        self._files = {name: _Csv(self.out / name, header, resume_at=at[name]) for name in FILES}
        if resume is not None:
            self._restore(resume)
            for key in self.u:
                self.u[key] = list(np.asarray(resume[key], dtype=float).reshape(len(self.t), self.z.size))
        self.count("mechanics_solves", 0)
        self.write_summary()

    def record(self, t: float, u_s: np.ndarray, u_i: np.ndarray) -> None:
        t0 = time.perf_counter()
        self.t.append(float(t))
        for key, values, name in (("u_s", u_s, "u_s.csv"), ("u_i", u_i, "u_i.csv")):
            self.u[key].append(np.asarray(values, dtype=float).copy())
            self._files[name].row(t, values)
        if len(self.t) % self.flush_every == 0:
            self.write_summary()
        self.timings["io_s"] += time.perf_counter() - t0

    def checkpoint_state(self) -> dict[str, Any]:
        for f in self._files.values():
            f.sync()
        n = self.z.size
        return {"rows": len(self.t), "files": {name: f.position() for name, f in self._files.items()},
                "t": np.array(self.t), **{k: np.array(v, dtype=float).reshape(-1, n) for k, v in self.u.items()},
                **self._state()}

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "reading": "EP alone (u_s, u_i ring means at the sensors)",
                "entrainment": self.entrainment, "sensor_z_cm": [float(v) for v in self.z]}

    def finish(self, status: str = "completed", error: str | None = None, plots: bool = True) -> dict[str, Any]:
        """Close the CSVs; analyse the entrainment (frequency.csv, summary) and draw its figures; write the summary."""
        self.status, self.error = status, error
        for f in self._files.values():
            f.close()
        if len(self.t) >= 2:
            from colontwin.ep import entrainment

            t0 = time.perf_counter()
            t, u_s, u_i = np.array(self.t), np.array(self.u["u_s"]), np.array(self.u["u_i"])
            a = entrainment.analyse(t, self.z, u_i, u_s)
            self.entrainment = entrainment.summary(a)
            with open(self.out / "frequency.csv", "w") as f:
                f.write("z,t,f_cpm\n")
                f.writelines(f"{z:.6g},{tt:.6g},{ff:.6g}\n" for z, tt, ff in entrainment.frequency_rows(self.z, a))
            if plots:
                title = f"{self.meta.get('scene', '')} ({self.meta.get('preset', '')}): EP alone, " \
                        f"{t[-1]:.0f} s after {self.meta.get('warmup_s', 0):g} s warm-up"
                entrainment.plot_frequency(self.out / "entrainment_frequency.png", t, self.z, a, title)
                entrainment.plot_spacetime(self.out / "entrainment_spacetime.png", t, self.z,
                                           {"u_s": u_s, "u_i": u_i}, title=title)
            self.timings["io_s"] += time.perf_counter() - t0
        self.write_summary()
        return self.summary()


class EPPlan:
    """The EP-only run's :class:`~colontwin.coupling.run.Plan` for the run ``plan`` (a
    :class:`colontwin.scenes.RunPlan`, resolved from ``scene``; the other arguments of
    :func:`colontwin.coupling.run_scene`; ``fields`` is refused): ColonEP alone through the FMI master (``driver``
    'fmpy') or in process ('direct') on the plan's mesh with the scene's patch, no links, recorded by
    :class:`EPRecorder`."""

    def __init__(self, plan, scene, out_dir: str | Path, driver: str, fmu_dir, fmus, log: bool, *,
                 fields: bool = False):
        if fields:
            raise ValueError("--fields writes u_s with the displacement; an EP-only scene has no displacement")
        self.plan, self.scene, self.out_dir, self.driver = plan, scene, Path(out_dir), driver
        self.fmu_dir, self.fmus, self.fmi_log = fmu_dir, fmus, log
        self.meta = {"scene": plan.scene, "preset": plan.preset,
                     "driver": "fmpy-master" if driver == "fmpy" else "direct",
                     "mode": "ep_only", "H_s": plan.H, "t_end_s": plan.t_end, "warmup_s": plan.warmup}
        self.label = f"{plan.scene} ({self.meta['driver']}, EP alone)"

    def build(self) -> System:
        plan = self.plan
        if self.driver == "fmpy":
            system, paths = colon_system(plan, self.scene, self.out_dir, self.fmu_dir, self.fmus, self.fmi_log)
            self.meta["fmus"] = paths
            length = float(system.components[0].get("length"))
            plan.check_length(length, "the FMU's tube")
            return System(system.components, [], system.close, length)
        from colontwin.coupling.inprocess import ComponentStepper
        from colontwin.geometry import build_preset
        from colontwin.twin.components import EPComponent
        from colontwin.twin.names import LABELS

        geo = build_preset(plan.preset, patch=self.scene.patch_spec())
        plan.check_length(geo.length, f"the {plan.preset!r} mesh")
        ep = EPComponent(geo, self.scene.ep.as_dict(), patch_enabled=self.scene.patch.patch_enabled,
                         warmup=plan.warmup, sensor_z=np.array(plan.sensor_z))
        components = [ComponentStepper("ColonEP", ep, LABELS["ColonEP"])]
        return System(components, [], closing(components), geo.length)

    def recorder(self, system: System, resume: dict[str, Any] | None) -> EPRecorder:
        return EPRecorder(self.out_dir, np.array(self.plan.sensor_z), self.meta, resume=resume)

    def open(self, system: System) -> list:
        return []

    def strong(self, system: System) -> None:
        return None

    def started(self, loop: CoupledLoop, rec: EPRecorder) -> None:
        pass

    def on_step(self, loop: CoupledLoop, rec: EPRecorder, opened: list) -> Callable[[float, float], None]:
        ep, dt = loop.by_name["ColonEP"], self.plan.ep_dt

        def on_step(t: float, H: float) -> None:
            rec.count("ep_steps", int(round(H / dt)))
            t0 = time.perf_counter()
            u_s, u_i = ep.get_block("u_s_sensor"), ep.get_block("u_i_sensor")
            rec.add_time("exchange_s", time.perf_counter() - t0)
            rec.record(t, u_s, u_i)

        return on_step
