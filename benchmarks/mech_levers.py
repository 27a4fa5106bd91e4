"""Mechanics speed levers (issue 12) on the coupled re-solve benchmark: Eisenstat-Walker forcing, the 'fieldsplit'
configuration (no LU), the quadrature degree; and the peak memory of 'default' vs 'fieldsplit'.

    .venv/bin/python benchmarks/mech_levers.py [--steps 6] [--preset quick] [--memory] [--memory-preset quick]
        [--memory-only] [--quadrature-study [--degrees 2,3,4,5,6]] [--no-write]

The re-solve part is benchmarks/mech_resolve.py's test case (travelling activation wave on the quick preset, P2/P1),
every variant on its own solver from the same converged state, interleaved step by step in one process so that the
per-step time ratios see the same load (:func:`run_interleaved`); the reference is full Newton to ||R|| < 1e-11 with
q = 3. ``--memory`` runs each configuration in a fresh subprocess (cold solve from rest
+ 2 re-solves) and reports its peak resident set (ru_maxrss) before the solver exists, after its construction and
after the solves.

Writes the 'levers' section of docs/benchmarks/mechanics.md.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import dolfinx_solver  # noqa: F401

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mech_resolve import REFERENCE, H, Variant, configure, wave  # noqa: E402
from report import write_section  # noqa: E402

from colontwin.fibres import compute_fibres  # noqa: E402
from colontwin.geometry import build_preset  # noqa: E402
from colontwin.manometry import Manometry, sensor_z  # noqa: E402
from colontwin.mechanics import MechanicsSolver  # noqa: E402

log = logging.getLogger("mech_levers")

DEFAULT = "default: Krylov lagged LU, re-solve atol 1e-6"
LEVERS = {
    "paper: Newton, fresh LU every iteration": Variant("newton"),
    DEFAULT: Variant("krylov", resolve_atol=1e-6),
    "default + EW (PETSc defaults: rtol_0 0.3, rtol_max 0.9)": Variant("krylov", resolve_atol=1e-6, ew={}),
    "default + EW (rtol_0 = rtol_max = 0.1)": Variant("krylov", resolve_atol=1e-6,
                                                      ew={"rtol_0": 0.1, "rtol_max": 0.1}),
    "fieldsplit (GAMG + mass Schur), FGMRES rtol 1e-6": Variant("krylov", resolve_atol=1e-6, solver="fieldsplit"),
    "fieldsplit + EW (PETSc defaults)": Variant("krylov", resolve_atol=1e-6, solver="fieldsplit", ew={}),
    "default, quadrature degree 2 (instead of 3)": Variant("krylov", resolve_atol=1e-6, q=2),
    "default, quadrature degree 4 (instead of 3)": Variant("krylov", resolve_atol=1e-6, q=4),
    **{f"default + EW, re-solve atol {a:g}": Variant("krylov", resolve_atol=a, ew={}) for a in (1e-4, 1e-3, 1e-2, 1e-1)},
    "matfree + EW, re-solve atol 0.001 (GMRES on the Jacobian's action)": Variant("matfree", resolve_atol=1e-3, ew={}),
    "default + EW, smoothed fibre switch eps = 0.01": Variant("krylov", resolve_atol=1e-6, ew={},
                                                              params={"fibre_switch_width": 0.01}),
    "default + EW, smoothed fibre switch eps = 0.002": Variant("krylov", resolve_atol=1e-6, ew={},
                                                               params={"fibre_switch_width": 0.002}),
}
CRITERION = 1e-4  # max |p_sensor - p_ref| <= CRITERION max |p_ref| (docs/model/mechanics.md)


def run_interleaved(steps: int, names: list[str], preset: str = "quick"):
    """Every variant on its own solver object, all from the same converged state at t = 0 (with its LU / GAMG set-up,
    as left by the previous step of a coupled run), advanced step by step in turn: step k of every variant runs
    within the same minute, so the load drift of a shared machine cancels in the per-step ratios. The reference
    solver (q = 3, full Newton to ||R|| < 1e-11) advances alongside."""
    geo = build_preset(preset)
    fib = compute_fibres(geo)

    def make(v: Variant):
        s = MechanicsSolver.from_geometry(geo, fib, {"element": "P2P1", "solver": v.solver, **(v.params or {})},
                                          quadrature_degree=v.q)
        return s, Manometry(s, sensor_z(geo.length), geo.inner_radius, geo.outer_radius)

    ref, ref_man = make(REFERENCE)
    configure(ref, REFERENCE)
    z = ref.V_us.tabulate_dof_coordinates()[: ref.V_us.dofmap.index_map.size_local, 2]
    ndofs = ref.V_u.dofmap.index_map.size_global * 3 + ref.Q.dofmap.index_map.size_global
    r0 = ref.solve(wave(z, 0.0))
    log.info("cold solve %.1f s, %d its, %d dofs", r0.seconds, r0.iterations, ndofs)
    start = ref.get_state()
    solvers = {}
    for name in names:
        s, man = make(LEVERS[name])
        configure(s, LEVERS[name])
        s.set_state(start)
        s.factorize()
        solvers[name] = (s, man)
    reports = {name: [] for name in names}
    p = {name: [] for name in names}
    p_ref = []
    for k in range(1, steps + 1):
        us = wave(z, k * H)
        ref.solve(us)
        p_ref.append(ref_man.measure()["p_sensor"])
        for name, (s, man) in solvers.items():
            rep = s.solve(us)
            reports[name].append(rep)
            p[name].append(man.measure()["p_sensor"])
            log.info("  step %d %s: %.2f s, %d its, %d PC set-ups, %d krylov", k, name, rep.seconds, rep.iterations,
                     rep.factorizations, rep.krylov_iterations)
    p_ref = np.array(p_ref)
    t_def = np.array([r.seconds for r in reports[DEFAULT]]) if DEFAULT in reports else None
    rows = []
    for name in names:
        reps = reports[name]
        t = np.array([r.seconds for r in reps])
        rows.append({"name": name, "time": float(np.median(t)), "its": np.mean([r.iterations for r in reps]),
                     "lu": np.mean([r.factorizations for r in reps]), "lin": np.mean([r.linear_solve_seconds for r in reps]),
                     "kry": np.mean([r.krylov_iterations for r in reps]),
                     "err": float(np.abs(np.array(p[name]) - p_ref).max()),
                     "ratio": float(np.median(t_def / t)) if t_def is not None else float("nan")})
        log.info("%s", rows[-1])
    for s, _ in solvers.values():
        s.close()
    ref.close()
    return rows, float(np.abs(p_ref).max()), ndofs, r0


def quadrature_study(degrees=(2, 3, 4, 5, 6), t: float = 1.6, preset: str = "quick") -> dict:
    """p_sensor (kPa) of a cold solve (full Newton from rest, 'paper') of the wave at time ``t`` (s) on ``preset``
    for each quadrature degree: max |p_q - p_(highest)| and max |p_q - p_(q-1)| logged."""
    geo = build_preset(preset)
    fib = compute_fibres(geo)
    p = {}
    for q in degrees:
        with MechanicsSolver.from_geometry(geo, fib, {"element": "P2P1", "solver": "paper"}, quadrature_degree=q) as s:
            man = Manometry(s, sensor_z(geo.length), geo.inner_radius, geo.outer_radius)
            z = s.V_us.tabulate_dof_coordinates()[: s.V_us.dofmap.index_map.size_local, 2]
            rep = s.solve(wave(z, t))
            p[q] = man.measure()["p_sensor"]
            log.info("q = %d: %d Newton its, %.1f s (assembly %.1f s), peak p_sensor %.4f kPa", q, rep.iterations,
                     rep.seconds, rep.assembly_seconds, np.abs(p[q]).max())
    top = max(degrees)
    for q in degrees:
        log.info("q = %d: max |p_q - p_%d| = %.2e kPa, max |p_q - p_(q-1)| = %.2e kPa", q, top,
                 np.abs(p[q] - p[top]).max(), np.abs(p[q] - p.get(q - 1, p[q])).max())
    return p


def maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def memory_child(config: str, preset: str, resolves: int) -> dict:
    """One configuration in this (fresh) process: peak RSS (MB) after the geometry, after the solver's construction
    and after a cold solve + ``resolves`` re-solves of the wave; wall times (s)."""
    from colontwin.fibres import compute_fibres
    from colontwin.geometry import build_preset
    from colontwin.mechanics import MechanicsSolver

    geo = build_preset(preset)
    fib = compute_fibres(geo)
    out = {"config": config, "preset": preset, "rss_geometry": maxrss_mb()}
    s = MechanicsSolver.from_geometry(geo, fib, {"element": "P2P1", "solver": config})
    out["rss_solver"] = maxrss_mb()
    out["dofs"] = s.V_u.dofmap.index_map.size_global * 3 + s.Q.dofmap.index_map.size_global
    z = s.V_us.tabulate_dof_coordinates()[: s.V_us.dofmap.index_map.size_local, 2]
    t0 = time.perf_counter()
    r0 = s.solve(wave(z, 0.0))
    out["cold_s"], out["cold_its"] = time.perf_counter() - t0, r0.iterations
    t0 = time.perf_counter()
    for k in range(1, resolves + 1):
        s.solve(wave(z, k * H))
    out["resolve_s"] = (time.perf_counter() - t0) / max(resolves, 1)
    out["rss_solved"] = maxrss_mb()
    s.close()
    return out


def memory(preset: str, resolves: int = 2) -> list[dict]:
    rows = []
    for config in ("default", "fieldsplit"):
        cmd = [sys.executable, __file__, "--child", config, "--memory-preset", preset, "--resolves", str(resolves)]
        res = subprocess.run(cmd, capture_output=True, text=True, env=os.environ, check=True)
        rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
        log.info("memory %s", rows[-1])
    return rows


def table(rows, peak, ndofs, r0, steps, mem, preset: str = "quick") -> str:
    flag = "" if preset == "quick" else f" --preset {preset}"
    lines = [f"Generated by `benchmarks/mech_levers.py --steps {steps}{flag}` ({preset} preset with curved cells, P2/P1, "
             f"{ndofs} dofs; machine: 2 cores, 24 GB, serial, shared with other jobs, so absolute times vary "
             "between runs). All variants in one process, interleaved step by step; time / step is the median over "
             "the steps, 'speed-up vs default' the median of the per-step time ratios (both robust to the load bursts "
             "of a shared machine); the counts are means. Reference: "
             f"full Newton to ||R|| < 1e-11, q = 3. Criterion: max abs(p - p_ref) <= {CRITERION:g} max abs(p_ref) = "
             f"{CRITERION * peak:.1e} kPa.",
             "",
             f"Cold solve at t = 0 (from rest, full Newton): {r0.seconds:.1f} s, {r0.iterations} iterations. Peak "
             f"abs(p_ref) over sensors and steps: {peak:.4f} kPa.",
             "",
             "| variant | median time / step (s) | speed-up vs default | Newton its / step | (F)GMRES its / step | LU or GAMG set-ups "
             "/ step | linear (s) / step, mean | max abs(p - p_ref) (kPa) | criterion |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ok = "met" if r["err"] <= CRITERION * peak else "missed"
        lines.append(f"| {r['name']} | {r['time']:.2f} | {r['ratio']:.2f}x | {r['its']:.1f} | {r['kry']:.1f} | "
                     f"{r['lu']:.1f} | {r['lin']:.2f} | {r['err']:.1e} | {ok} |")
    if mem:
        lines += ["", f"Peak resident memory (ru_maxrss of a fresh process per configuration; {mem[0]['preset']} "
                  f"preset, {mem[0]['dofs']} dofs; cold solve from rest + re-solves of the wave):", "",
                  "| configuration | after geometry (MB) | after solver set-up (MB) | after solves (MB) | solver's "
                  "share (MB) | cold solve (s) | re-solve (s) |", "|---|---|---|---|---|---|---|"]
        for m in mem:
            lines.append(f"| {m['config']} | {m['rss_geometry']:.0f} | {m['rss_solver']:.0f} | {m['rss_solved']:.0f} "
                         f"| {m['rss_solved'] - m['rss_geometry']:.0f} | {m['cold_s']:.1f} ({m['cold_its']} its) | "
                         f"{m['resolve_s']:.1f} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--variants", default=";".join(LEVERS), help="names separated by ;")
    ap.add_argument("--memory", action="store_true", help="also measure the peak memory of each configuration")
    ap.add_argument("--memory-only", action="store_true")
    ap.add_argument("--memory-preset", default="quick")
    ap.add_argument("--preset", default="quick", help="geometry preset of the re-solve comparison")
    ap.add_argument("--resolves", type=int, default=2)
    ap.add_argument("--quadrature-study", action="store_true", help="cold solves at each q, p_sensor differences")
    ap.add_argument("--degrees", default="2,3,4,5,6", help="quadrature degrees of --quadrature-study")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(memory_child(args.child, args.memory_preset, args.resolves)))
        return 0
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.quadrature_study:
        quadrature_study(degrees=tuple(int(q) for q in args.degrees.split(",")), preset=args.preset)
        return 0
    mem = memory(args.memory_preset, args.resolves) if (args.memory or args.memory_only) else []
    if args.memory_only:
        log.info("\n%s", json.dumps(mem, indent=1))
        return 0
    names = [n for n in args.variants.split(";") if n]
    rows, peak, ndofs, r0 = run_interleaved(args.steps, names, args.preset)
    md = table(rows, peak, ndofs, r0, args.steps, mem, args.preset)
    log.info("\n%s", md)
    if not args.no_write:
        if args.preset == "quick":
            write_section("mechanics", "levers", "## Speed levers (issue 12)\n\n" + md + "\n")
        else:
            write_section("mechanics", f"levers_{args.preset}", f"### Speed levers on the {args.preset} preset\n\n" + md + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
