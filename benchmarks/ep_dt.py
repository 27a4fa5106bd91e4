"""The EP time step and scheme at the HRM sensors: the healthy scene's slow wave after the 550 s warm-up, for both
EP schemes ('strang', second order, the default; 'paper', eq. 18, first order) at dt = 0.2 (strang only), 0.1 (the
paper's), 0.05, 0.025 and 0.0125 s, each warm-up at its own scheme and dt (cached), on one mesh.

    .venv/bin/python benchmarks/ep_dt.py [--preset quick] [--dts 0.2,0.1,0.05,0.025,0.0125] [--t-end 60] [--rerun]

Each run is the EP component the twin runs (:class:`colontwin.twin.components.EPComponent`) for T s after its
warm-up, recording the ring means of u_s at mid-wall at the sensors every 0.1 s (``out/ep_dt/<preset>-<scheme>-
<dt>.npz``, reused unless ``--rerun``). The reference is 'strang' at the finest dt (its own Richardson estimate, order
2, says how far it is from dt -> 0). Against it, with ep_mesh.py's measures: activation times (upward crossings of
u_s = V_th = 0.5, each paired with the nearest reference one) and the rel L2 of the u_s traces over t in [2, T] s;
the slow-wave period (mean interval of successive crossings) and the transit of a wave from z = 5 to 45 cm. The
phase at t = 0 is what 550 s of entrainment accumulated: a period error of e makes a phase error of ~55 e periods.
Writes the section "ep_dt" of docs/benchmarks/ep.md.
"""

from __future__ import annotations

import argparse
import json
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


SCHEMES = ("strang", "paper")
Z_TRANSIT = (5.0, 45.0)  # cm: the wave transit measured between the sensors nearest these


def run_ep(preset: str, scheme: str, dt: float, t_end: float, rerun: bool = False) -> dict:
    """The healthy scene's EP on ``preset`` with ``scheme`` and step ``dt`` (s), warm-up at those: t (s), u_s at the
    sensors."""
    path = OUT / f"{preset}-{scheme}-{dt:g}.npz"
    out = cached_run(path, t_end, rerun)
    if out is not None:
        return out
    from colontwin import scenes
    from colontwin.geometry import build_preset
    from colontwin.manometry import sensor_z
    from colontwin.twin.components import EPComponent

    scene = scenes.load("healthy_3d", {"ep": {"dt": dt, "scheme": scheme}})
    geo = build_preset(preset, patch=scene.patch_spec())
    t0 = time.perf_counter()
    ep = EPComponent(geo, scene.ep.as_dict(), patch_enabled=scene.patch.patch_enabled, warmup=scene.run.warmup,
                     sensor_z=sensor_z(geo.length))
    t1 = time.perf_counter()
    rec = max(RECORD, dt)  # a coarser dt is recorded at its own steps, interpolated to the 0.1 s grid in the report
    n = int(round(t_end / rec))
    t = np.arange(n + 1) * rec
    us = np.empty((n + 1, 36))
    us[0] = ep.blocks["u_s_sensor"]
    for k in range(n):
        ep.step(t[k], rec)
        us[k + 1] = ep.blocks["u_s_sensor"]
    t2 = time.perf_counter()
    out = {"t": t, "u_s": us, "warmup_s": np.array(t1 - t0), "step_s": np.array((t2 - t1) * dt / t_end)}
    ep.close()
    OUT.mkdir(parents=True, exist_ok=True)
    np.savez(path, **out)
    log.info("%s %s dt = %g s: set-up + warm-up %.0f s, %.2f ms per step", preset, scheme, dt, t1 - t0,
             1e3 * out["step_s"])
    return out


def period_and_transit(t: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """Mean interval (s) between successive crossings at the mid sensors, and the mean time (s) a wave takes from
    the sensor nearest z = 5 cm to the one nearest z = 45 cm (:data:`Z_TRANSIT`; crossings paired forward within
    15 s)."""
    from colontwin.manometry import sensor_z

    times = activation_times(t, u)
    z = sensor_z(50.0)
    periods = [np.diff(x) for x in times[12:24] if x.size > 1]
    a, b = (times[int(np.argmin(abs(z - zk)))] for zk in Z_TRANSIT)
    transit = [float(np.min(b[b > x] - x)) for x in a if np.any((b > x) & (b - x < 15))]
    return (float(np.mean(np.concatenate(periods))) if periods else float("nan"),
            float(np.mean(transit)) if transit else float("nan"))


def on_grid(run: dict, t: np.ndarray) -> dict:
    """The run's u_s linearly interpolated in time onto the grid ``t`` (s), as a map at 10 Hz would display it."""
    if run["t"].shape == t.shape and np.allclose(run["t"], t):
        return run
    from colontwin.manometry.map_error import on_grid as interpolate

    return {**run, "t": t, "u_s": interpolate(run["t"], run["u_s"], t)}


def report(preset: str, runs: dict[tuple[str, float], dict], t_end: float) -> tuple[str, dict]:
    """The section's text and the numbers behind it: every run against 'strang' at the finest dt."""
    dts = sorted({dt for _, dt in runs}, reverse=True)
    ref_key = ("strang", dts[-1])
    ref = runs[ref_key]
    ref_times = activation_times(ref["t"], ref["u_s"])
    keep = ref["t"] >= T_SKIP - 1e-9
    runs = {k: on_grid(r, ref["t"]) for k, r in runs.items()}
    stats = {k: period_and_transit(r["t"], r["u_s"]) for k, r in runs.items()}
    p_ref, c_ref = stats[ref_key]
    lines = ["## EP time step and scheme at the sensors (`benchmarks/ep_dt.py`)", "",
             f"{machine()}. The healthy scene's EP on the `{preset}` mesh, 550 s warm-up at each scheme and dt, "
             f"then {t_end:g} s; u_s ring means at the 36 sensors every 0.1 s, against 'strang' at dt = "
             f"{dts[-1]:g} s. Transit: a wave from the sensor nearest z = {Z_TRANSIT[0]:g} cm to the one nearest "
             f"z = {Z_TRANSIT[1]:g} cm.", "",
             "| scheme | dt (s) | ms / step | warm-up (s) | activation shift mean / max (s) | u_s rel L2 | period (s) | "
             "period err | transit (s) | transit err |", "|---|---|---|---|---|---|---|---|---|---|"]
    numbers = {}
    for (scheme, dt), r in sorted(runs.items(), key=lambda kv: (SCHEMES.index(kv[0][0]), -kv[0][1])):
        d = shifts(activation_times(r["t"], r["u_s"]), ref_times)
        rel = np.linalg.norm(r["u_s"][keep] - ref["u_s"][keep]) / np.linalg.norm(ref["u_s"][keep])
        period, transit = stats[(scheme, dt)]
        ep, ec = period / p_ref - 1, transit / c_ref - 1
        numbers[f"{scheme}-{dt:g}"] = {"period_s": period, "transit_s": transit, "period_err": ep, "transit_err": ec,
                                       "us_rel_l2": float(rel), "ms_per_step": 1e3 * float(r["step_s"])}
        lines.append(f"| {scheme} | {dt:g} | {1e3 * float(r['step_s']):.2f} | {float(r['warmup_s']):.0f} | "
                     f"{d.mean():+.2f} / {np.abs(d).max():.2f} | {rel:.3f} | {period:.4f} | {100 * ep:+.3f} % | "
                     f"{transit:.3f} | {100 * ec:+.2f} % |")
    fine = [dt for dt in dts if ("strang", dt) in runs][-2:]
    if len(fine) == 2 and abs(fine[0] / fine[1] - 2) < 1e-9:  # Richardson, order 2: e(h) ~ (f(h) - f(h/2)) / 3
        (p1, c1), (p2, c2) = stats[("strang", fine[0])], stats[("strang", fine[1])]
        rp, rc = (p2 - p1) / 3 / p2, (c2 - c1) / 3 / c2
        numbers["reference_richardson"] = {"period": rp, "transit": rc}
        lines += ["", f"* The reference ('strang' at dt = {fine[1]:g} s) from dt -> 0, Richardson at order 2 from "
                  f"dt = {fine[0]:g} s: period {100 * rp:+.4f} %, transit {100 * rc:+.3f} %."]
    for scheme in SCHEMES:
        for dt in dts:
            k = f"{scheme}-{dt:g}"
            if k in numbers and ("strang", dt / 8) in runs:
                n = numbers[k]
                lines.append(f"* {scheme} at dt = {dt:g} s against strang at dt / 8: period {100 * n['period_err']:+.3f} "
                             f"%, transit {100 * n['transit_err']:+.2f} % (targets: 0.3 %, 2 %).")
    lines += ["* The phase at t = 0 is what the 550 s of entrainment accumulated (about 55 periods x the period "
              "error): a first-order scheme shifts the activations by seconds, so an HRM map compared in absolute "
              "time after the warm-up carries that phase."]
    return "\n".join(lines) + "\n", numbers


def scheme_cost(presets: list[str], n_steps: int = 100, repeats: int = 3) -> str:
    """Wall time per EP step of both schemes at dt = 0.1 s, interleaved (paper, strang, paper, ...) on each preset
    so that the ratio is measured under the same load; the median of ``repeats`` pairs."""
    from colontwin.ep import EPSolver
    from colontwin.geometry import build_preset

    lines = ["## Cost per step of the two schemes (`benchmarks/ep_dt.py --cost`)", "",
             f"{machine()}. dt = 0.1 s, {n_steps} steps after 5 s, schemes interleaved {repeats} times on the same "
             "mesh (the ratio is measured under the same load); median per preset.", "",
             "| mesh | nodes | paper ms / step | strang ms / step | strang / paper |", "|---|---|---|---|---|"]
    for preset in presets:
        geo = build_preset(preset)
        times = {"paper": [], "strang": []}
        for _ in range(repeats):
            for scheme in times:
                s = EPSolver.from_geometry(geo, {"scheme": scheme})
                s.advance(5.0)
                t0 = time.perf_counter()
                s.advance(s.t + n_steps * s.dt)
                times[scheme].append((time.perf_counter() - t0) / n_steps)
                n = s.n_nodes
                s.close()
        ratios = [b / a for a, b in zip(times["paper"], times["strang"])]
        lines.append(f"| {preset} | {n} | {1e3 * np.median(times['paper']):.2f} | "
                     f"{1e3 * np.median(times['strang']):.2f} | {np.median(ratios):.2f} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="quick")
    ap.add_argument("--dts", default="0.2,0.1,0.05,0.025,0.0125")
    ap.add_argument("--paper-dts", default="0.1,0.05,0.025,0.0125", help="dt values of the 'paper' scheme")
    ap.add_argument("--t-end", type=float, default=60.0)
    ap.add_argument("--rerun", action="store_true")
    ap.add_argument("--cost", nargs="*", help="measure the schemes' cost per step on these presets instead")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="[ep_dt] %(message)s")
    if args.cost is not None:
        text = scheme_cost(args.cost or ["quick", "default", "fine"])
        write_section("ep_scheme_cost", text)
        log.info("\n%s", text)
        return 0
    plan = [("strang", float(x)) for x in args.dts.split(",")] + [("paper", float(x)) for x in args.paper_dts.split(",")]
    runs = {(sch, dt): run_ep(args.preset, sch, dt, args.t_end, args.rerun) for sch, dt in plan}
    text, numbers = report(args.preset, runs, args.t_end)
    write_section(f"ep_dt_{args.preset}", text)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f"{args.preset}.json").write_text(json.dumps(numbers, indent=1))
    log.info("\n%s", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
