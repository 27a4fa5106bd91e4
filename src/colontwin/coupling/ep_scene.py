"""An EP-only scene (``[run] mode = 'ep_only'``, e.g. ``entrainment``): ColonEP alone through the same loop and
backends as a coupled run, recording the entrainment of the ICC oscillators.

Only ColonEP is built and instantiated (:func:`colontwin.twin.specs.slaves`): the SSP package lists it alone, the
in-process backend makes no mechanics; ``summary.json`` reports ``steps.mechanics_solves == 0`` and the same
timings as a coupled run (``setup_s``, ``ep_s``, ``exchange_s``, ``state_s``, ``io_s``). Outputs: ``u_s.csv`` and
``u_i.csv`` (``t`` then the ring means at mid-wall at the HRM sensors), ``frequency.csv`` (``z,t,f_cpm``: every
instantaneous ICC frequency), ``entrainment_frequency.png`` (frequency against time and z),
``entrainment_spacetime.png`` (space-time maps of u_s and u_i), and in ``summary.json`` the lock time, proximal
frequency and CV (:mod:`colontwin.ep.entrainment`). Checkpoints and ``--resume`` work as for a coupled run.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from colontwin.coupling.loop import CoupledLoop, Stats
from colontwin.coupling.recorder import _Csv, truncate_rows
from colontwin.coupling.system import colon_system

FILES = ("u_s.csv", "u_i.csv")


class EPRecorder(Stats):
    """Writes the outputs of an EP-only run into ``out_dir`` (see the module docstring); ``z``: the sensors (cm);
    ``resume``: a :meth:`checkpoint_state` to continue from."""

    def __init__(self, out_dir: str | Path, z: np.ndarray, meta: dict[str, Any], flush_every: int = 100,
                 resume: dict[str, Any] | None = None):
        super().__init__()
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.z = np.asarray(z, dtype=float)
        self.meta = dict(meta)
        self.flush_every = flush_every
        self.t: list[float] = []
        self.u: dict[str, list[np.ndarray]] = {"u_s": [], "u_i": []}
        self._t0 = time.perf_counter()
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
            self.t = [float(v) for v in resume["t"]]
            for key in self.u:
                self.u[key] = list(np.asarray(resume[key], dtype=float).reshape(len(self.t), self.z.size))
            self.timings.update(resume["timings"])
            self.steps.update(resume["steps"])
            self._t0 -= float(resume["wall_s"])
        self.count("mechanics_solves", 0)
        self.status, self.error = "running", None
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
                "timings": dict(self.timings), "steps": dict(self.steps), "wall_s": time.perf_counter() - self._t0}

    def summary(self) -> dict[str, Any]:
        return {**self.meta, "status": self.status, "error": self.error,
                "t_recorded_s": self.t[-1] if self.t else None, "rows": len(self.t),
                "wall_s": time.perf_counter() - self._t0, "timings": dict(self.timings), "steps": dict(self.steps),
                "reading": "EP alone (u_s, u_i ring means at the sensors)", "entrainment": self.entrainment,
                "sensor_z_cm": [float(v) for v in self.z]}

    def write_summary(self) -> None:
        tmp = self.out / "summary.json.tmp"
        tmp.write_text(json.dumps(self.summary(), indent=2))
        tmp.replace(self.out / "summary.json")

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


def _inprocess(scene, preset: str):
    """ColonEP in process on the preset's mesh with the scene's patch: ([stepper], tube length)."""
    from colontwin.coupling.inprocess import ComponentStepper
    from colontwin.geometry import build_preset
    from colontwin.manometry import sensor_z
    from colontwin.twin.components import EPComponent
    from colontwin.twin.specs import LABELS

    geo = build_preset(preset, patch=scene.patch_spec())
    ep = EPComponent(geo, scene.ep.as_dict(), patch_enabled=scene.patch.patch_enabled, warmup=scene.run.warmup,
                     sensor_z=sensor_z(geo.length))
    return [ComponentStepper("ColonEP", ep, LABELS["ColonEP"])], geo.length


def run_ep_scene(scene, out_dir: str | Path, preset: str = "quick", *, driver: str = "fmpy",
                 t_end: float | None = None, progress: bool = True, log: bool = False, fields: bool = False,
                 fmu_dir: str | Path | None = None, fmus: dict[str, str | Path] | None = None, resume=None) -> dict:
    """:func:`colontwin.coupling.run_scene` for an EP-only scene (same arguments; ``fields`` is refused)."""
    from colontwin.coupling.checkpoint import Checkpointer, run_info
    from colontwin.manometry import sensor_z

    if fields:
        raise ValueError("--fields writes u_s with the displacement; an EP-only scene has no displacement")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t_end = scene.run.t_end if t_end is None else float(t_end)
    t_setup = time.perf_counter()
    meta = {"scene": scene.name, "preset": preset, "driver": "fmpy-master" if driver == "fmpy" else "direct",
            "mode": "ep_only", "H_s": scene.run.H, "t_end_s": t_end, "warmup_s": scene.run.warmup}
    if resume is not None:
        meta["resumed_from"] = {"checkpoint": resume.path.name, "step": resume.step, "t_s": resume.t}
    checkpoints = Checkpointer(out_dir, scene.run.checkpoint_every, run_info(scene, preset, driver, t_end, fields),
                               step=0 if resume is None else resume.step)
    if driver == "fmpy":
        system, paths = colon_system(scene, out_dir, preset, t_end, fmu_dir, fmus, log)
        components, close = system.components, system.close
        length = float(components[0].get("length"))
        meta["fmus"] = paths
    else:
        components, length = _inprocess(scene, preset)

        def close():
            for comp in components:
                comp.close()
    try:
        rec = EPRecorder(out_dir, sensor_z(length), meta, resume=None if resume is None else resume.recorder_state())
    except BaseException:
        close()
        raise
    rec.add_time("setup_s", time.perf_counter() - t_setup)
    try:
        loop = CoupledLoop(components, [], max_halvings=scene.run.max_halvings, stats=rec)
        loop.initialize(exchange=resume is None)
        if resume is not None:
            resume.restore(loop)
        ep, dt = loop.by_name["ColonEP"], float(scene.ep.dt)

        def on_step(t: float, H: float) -> None:
            rec.count("ep_steps", int(round(H / dt)))
            t0 = time.perf_counter()
            u_s, u_i = ep.get_block("u_s_sensor"), ep.get_block("u_i_sensor")
            rec.add_time("exchange_s", time.perf_counter() - t0)
            rec.record(t, u_s, u_i)

        loop.run(t_end, scene.run.H, checkpoints.wrap(on_step, loop, rec),
                 progress=f"{scene.name} ({meta['driver']}, EP alone)" if progress else None)
    except BaseException as exc:
        rec.finish("failed", f"{type(exc).__name__}: {exc}")
        raise
    finally:
        close()
    return rec.finish("completed")
