"""The EP time step at the HRM sensors: the healthy scene's slow wave after the 550 s warm-up at dt = 0.1 s (the
paper's), 0.05, 0.025 and 0.0125 s, each warm-up at its own dt (cached per dt), on one mesh.

    .venv/bin/python benchmarks/ep_dt.py [--preset default] [--dts 0.1,0.05,0.025,0.0125] [--t-end 20] [--rerun]

Each dt runs the EP component the twin runs (:class:`colontwin.twin.components.EPComponent`) for T = 20 s after its
warm-up and records the ring means of u_s at mid-wall at the sensors every 0.1 s (``out/ep_dt/<preset>-<dt>.npz``,
reused unless ``--rerun``). Against the finest dt, with ep_mesh.py's measures: activation times (upward crossings of
u_s = V_th = 0.5, each paired with the nearest finest one) and the rel L2 of the u_s traces over t in [2, T] s; and
the slow-wave period (mean interval of successive crossings) and the conduction time from z = 10 to 40 cm. The
phase at t = 0 is what 550 s of entrainment accumulated: a period error of e makes a phase error of ~55 e periods.
Writes the section "ep_dt" of docs/benchmarks/ep.md.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import dolfinx_solver  # noqa: F401

import numpy as np
from ep_common import cached_run, machine, write_section
from ep_mesh import T_SKIP, activation_times, shifts

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "ep_dt"
RECORD = 0.1  # s between records (every dt is a divisor)
log = logging.getLogger("ep_dt")


def run_ep(preset: str, dt: float, t_end: float, rerun: bool = False) -> dict:
    """The healthy scene's EP on ``preset`` with step ``dt`` (s), warm-up at that dt: t (s), u_s at the sensors."""
    path = OUT / f"{preset}-{dt:g}.npz"
    out = cached_run(path, t_end, rerun)
    if out is not None:
        return out
    from colontwin import scenes
    from colontwin.geometry import build_preset
    from colontwin.manometry import sensor_z
    from colontwin.twin.components import EPComponent

    scene = scenes.load("healthy_3d", {"ep": {"dt": dt}})
    geo = build_preset(preset, patch=scene.patch_spec())
    t0 = time.perf_counter()
    ep = EPComponent(geo, scene.ep.as_dict(), patch_enabled=scene.patch.patch_enabled, warmup=scene.run.warmup,
                     sensor_z=sensor_z(geo.length))
    t1 = time.perf_counter()
    n = int(round(t_end / RECORD))
    t = np.arange(n + 1) * RECORD
    us = np.empty((n + 1, 36))
    us[0] = ep.blocks["u_s_sensor"]
    for k in range(n):
        ep.step(t[k], RECORD)
        us[k + 1] = ep.blocks["u_s_sensor"]
    t2 = time.perf_counter()
    out = {"t": t, "u_s": us, "warmup_s": np.array(t1 - t0), "step_s": np.array((t2 - t1) * dt / t_end)}
    ep.close()
    OUT.mkdir(parents=True, exist_ok=True)
    np.savez(path, **out)
    log.info("%s dt = %g s: set-up + warm-up %.0f s, %.2f ms per step", preset, dt, t1 - t0, 1e3 * out["step_s"])
    return out


def period_and_transit(t: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """Mean interval (s) between successive crossings at the mid sensors, and the mean time (s) a wave takes from
    the sensor nearest z = 10 cm to the one nearest z = 40 cm (crossings paired forward within 10 s)."""
    from colontwin.manometry import sensor_z

    times = activation_times(t, u)
    z = sensor_z(50.0)
    periods = [np.diff(x) for x in times[12:24] if x.size > 1]
    a, b = times[int(np.argmin(abs(z - 10)))], times[int(np.argmin(abs(z - 40)))]
    transit = [float(np.min(b[b > x] - x)) for x in a if np.any((b > x) & (b - x < 10))]
    return (float(np.mean(np.concatenate(periods))) if periods else float("nan"),
            float(np.mean(transit)) if transit else float("nan"))


def report(preset: str, dts: list[float], runs: dict[float, dict], t_end: float) -> str:
    finest = runs[dts[-1]]
    ref_times = activation_times(finest["t"], finest["u_s"])
    keep = finest["t"] >= T_SKIP - 1e-9
    lines = ["## EP time step at the sensors (`benchmarks/ep_dt.py`)", "",
             f"{machine()}. The healthy scene's EP on the `{preset}` mesh, 550 s warm-up at each dt, then {t_end:g} "
             "s; u_s ring means at the 36 sensors every 0.1 s, against the finest dt.", "",
             "| dt (s) | ms / step | warm-up (s) | activation shift mean / max (s) | u_s rel L2 | period (s) | "
             "transit z = 10 -> 40 cm (s) |", "|---|---|---|---|---|---|---|"]
    stats = {dt: period_and_transit(runs[dt]["t"], runs[dt]["u_s"]) for dt in dts}
    for dt in dts:
        r = runs[dt]
        d = shifts(activation_times(r["t"], r["u_s"]), ref_times)
        rel = np.linalg.norm(r["u_s"][keep] - finest["u_s"][keep]) / np.linalg.norm(finest["u_s"][keep])
        period, transit = stats[dt]
        lines.append(f"| {dt:g} | {1e3 * float(r['step_s']):.2f} | {float(r['warmup_s']):.0f} | "
                     f"{d.mean():+.2f} / {np.abs(d).max():.2f} | {rel:.3f} | {period:.3f} | {transit:.2f} |")
    if len(dts) >= 2:  # first order (the explicit reaction): Richardson from the two finest
        (p1, c1), (p2, c2) = stats[dts[-2]], stats[dts[-1]]
        period0, transit0 = 2 * p2 - p1, 2 * c2 - c1
        p_coarse, c_coarse = stats[dts[0]]
        lines += ["", f"* First order in dt: successive differences of the period and the transit halve with dt. "
                  f"Richardson from the two finest: period {period0:.3f} s, transit {transit0:.2f} s; at dt = "
                  f"{dts[0]:g} s the period is {100 * (p_coarse / period0 - 1):+.1f} % off and the transit "
                  f"{100 * (c_coarse / transit0 - 1):+.0f} % (the wave that much slower).",
                  "* The phase at t = 0 is what the 550 s of entrainment accumulated (about 55 periods x the period "
                  "error): the activation shifts (paired within 5 s, i.e. modulo the ~10 s period) do not converge "
                  "before the finest dt, so an HRM map compared in absolute time after the warm-up carries this "
                  "phase. The twin's coupled front is measured at the paper's dt = 0.1 s (docs/benchmarks.md, the "
                  "front against the axisymmetric reference)."]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="default")
    ap.add_argument("--dts", default="0.1,0.05,0.025,0.0125")
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--rerun", action="store_true")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="[ep_dt] %(message)s")
    dts = sorted((float(x) for x in args.dts.split(",")), reverse=True)
    runs = {dt: run_ep(args.preset, dt, args.t_end, args.rerun) for dt in dts}
    text = report(args.preset, dts, runs, args.t_end)
    write_section("ep_dt", text)
    log.info("\n%s", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
