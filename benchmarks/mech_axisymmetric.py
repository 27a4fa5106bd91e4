"""The axisymmetric (r, z) mechanics model against the 3-D solver on the healthy tube: cost per solve and p_sensor.

    .venv/bin/python benchmarks/mech_axisymmetric.py [--steps 5] [--presets quick default] [--levels 1 2 4 8 16]
                                                    [--no-write]

The travelling wave of benchmarks/mech_resolve.py (its ``wave(z, t)``: a band of u_s ~ 1, 3 cm wide, at
z = 20 + t cm), sampled at t = 0, H, ..., steps H (H = 0.4 s). Each model starts cold at t = 0 (full Newton from
rest) and re-solves every step warm, with the 'default' solver configuration (the 3-D production one); the
axisymmetric levels also with 'paper' (a fresh LU every iteration). 3-D: P2/P1 on the quick and default presets
(curved cells, the patch geometry meshed with patch_enabled = false: the healthy scene). Axisymmetric: P2/P1 on the
structured section with n_r cells through the wall and n_z = 100 n_r along it (crossed triangles, square cells of
0.5 / n_r cm), q = 4. Outputs at the 36 HRM sensors (Lame's p_sensor, r_inner). Errors against the finest
axisymmetric level over sensors x steps: relative L2 and max |p - p_ref| / max |p_ref| (the 'peak' error).

    .venv/bin/python benchmarks/mech_axisymmetric.py --front [q-ax-H0.4 d-ax-H0.4]

runs the front's axisymmetric variants (benchmarks/front.py) against the stored reference instead.
Writes its sections of docs/benchmarks/mechanics_axisymmetric.md.
"""

from __future__ import annotations

import argparse
import logging
import platform
import sys
import time
from pathlib import Path

import dolfinx_solver  # noqa: F401

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mech_resolve import H, wave  # noqa: E402
from report import write_section  # noqa: E402

from colontwin.fibres import compute_fibres  # noqa: E402
from colontwin.geometry import build_preset  # noqa: E402
from colontwin.manometry import AxisymmetricSensors, Manometry, sensor_z  # noqa: E402
from colontwin.mechanics import MechanicsSolver  # noqa: E402
from colontwin.mechanics.axisymmetric import AxisymmetricSolver  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HEALTHY = {"patch_enabled": False, "element": "P2P1"}
L, RI, RO = 50.0, 2.5, 3.0


def run_series(solver, sensors, z, steps: int, transfer=None) -> dict:
    """Cold solve at t = 0 and ``steps`` warm re-solves; per step seconds, Newton its, p_sensor, r_inner.
    ``transfer``: maps wave(z, t) onto the solver's u_s (default: it is the solver's u_s)."""
    out = {"seconds": [], "its": [], "p": [], "r": []}
    for k in range(steps + 1):
        us = wave(z, k * H)
        rep = solver.solve(us if transfer is None else transfer(us))
        m = sensors.measure()
        out["seconds"].append(rep.seconds)
        out["its"].append(rep.iterations)
        out["p"].append(m["p_sensor"])
        out["r"].append(m["r_inner"])
        logging.info("  step %d: %.2f s, %d its, max p %.4f kPa", k, rep.seconds, rep.iterations, m["p_sensor"].max())
    out = {k: np.array(v) for k, v in out.items()}
    out["cold"], out["warm"] = float(out["seconds"][0]), float(out["seconds"][1:].mean())
    out["warm_its"] = float(out["its"][1:].mean())
    return out


class _FromMesh:
    """The wave as the 3-D preset's P1 interpolant, ring-averaged onto the section's nodes: ``wave(z, t)`` of the
    section's z, with z the 3-D dofs' z and the result mapped by the SectionSampler."""

    def __init__(self, preset: str, nodes: np.ndarray):
        from dolfinx import fem

        from colontwin.transfer import SectionSampler

        V3 = fem.functionspace(build_preset(preset).mesh, ("Lagrange", 1))
        self.z3 = V3.tabulate_dof_coordinates()[:, 2]
        self.sample = SectionSampler(V3, nodes)


def axisymmetric(n_r: int, solver: str, steps: int, u_s_from: str | None = None) -> dict:
    """The wave on the section (n_r, n_z = 100 n_r); ``u_s_from``: a preset whose P1 interpolant of the wave is the
    input (the 3-D run's own u_s), None: the wave at the section's nodes."""
    t0 = time.perf_counter()
    s = AxisymmetricSolver({**HEALTHY, "solver": solver}, r_inner=RI, r_outer=RO, length=L, n_r=n_r, n_z=100 * n_r)
    sens = AxisymmetricSensors(s, sensor_z(L))
    setup = time.perf_counter() - t0
    logging.info("axisymmetric n_r = %d (%s, u_s from %s): set-up %.1f s", n_r, solver, u_s_from, setup)
    if u_s_from is None:
        res = run_series(s, sens, s.nodes()[:, 1], steps)
    else:
        src = _FromMesh(u_s_from, s.nodes())
        res = run_series(s, sens, src.z3, steps, lambda us: src.sample(us))
    res["dofs"] = s.V_u.dofmap.index_map.size_local * 2 + s.Q.dofmap.index_map.size_local
    res["setup"] = setup
    s.close()
    return res


def three_d(preset: str, steps: int) -> dict:
    t0 = time.perf_counter()
    geo = build_preset(preset)
    fib = compute_fibres(geo)
    s = MechanicsSolver.from_geometry(geo, fib, {**HEALTHY, "solver": "default"})
    man = Manometry(s, sensor_z(geo.length), geo.inner_radius, geo.outer_radius)
    setup = time.perf_counter() - t0
    logging.info("3-D %s: set-up %.1f s", preset, setup)
    z = s.V_us.tabulate_dof_coordinates()[: s.V_us.dofmap.index_map.size_local, 2]
    res = run_series(s, man, z, steps)
    res["dofs"] = s.V_u.dofmap.index_map.size_local * 3 + s.Q.dofmap.index_map.size_local
    res["setup"] = setup
    s.close()
    return res


def _commit() -> str:
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def errors(p, ref) -> tuple[float, float]:
    """(relative L2 over sensors x steps, max |p - ref| / max |ref|)."""
    return (float(np.linalg.norm(p - ref) / np.linalg.norm(ref)), float(np.abs(p - ref).max() / np.abs(ref).max()))


def report(ax: dict, ax_paper: dict, td: dict, same: dict, steps: int, levels: list[int], same_level: int) -> str:
    ref_level = max(levels)
    ref = ax[ref_level]
    p_ref, r_ref = ref["p"], ref["r"]
    peak = float(np.abs(p_ref).max())
    lines = [
        "## The travelling wave: cost per solve and p_sensor against the 3-D solver",
        "",
        f"Generated by `benchmarks/mech_axisymmetric.py --steps {steps}` at commit {_commit()} ({platform.machine()}, "
        "2 cores shared with "
        "other jobs: absolute times vary, ratios are from one run). The travelling wave of "
        "`benchmarks/mech_resolve.py` (band of u_s ~ 1, 3 cm wide, at z = 20 + t cm) at t = 0, 0.4, ..., "
        f"{steps * H:.1f} s on the healthy tube (L = 50, r = 2.5..3 cm, patch_enabled = false), P2/P1; a cold solve "
        "at t = 0, then warm re-solves (solver 'default' unless said). Errors over the 36 sensors x "
        f"{steps + 1} times against the finest axisymmetric level (n_r = {ref_level}); peak |p_ref| = {peak:.4f} kPa.",
        "",
        "| model | mesh | dofs | set-up (s) | cold solve (s) | warm solve (s) | Newton its / warm solve | "
        "p_sensor rel L2 | p_sensor peak error | max abs(r_inner - r_ref) (cm) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = [(f"3-D {k}", f"preset {k}", v) for k, v in td.items()]
    rows += [("axisymmetric", f"n_r = {n}, n_z = {100 * n}", ax[n]) for n in levels]
    rows += [("axisymmetric, solver 'paper'", f"n_r = {n}, n_z = {100 * n}", ax_paper[n]) for n in sorted(ax_paper)]
    rows += [(f"axisymmetric, u_s = the {k} preset's P1 wave", f"n_r = {same_level}, n_z = {100 * same_level}", v)
             for k, v in same.items()]
    for name, mesh, r in rows:
        l2, pk = errors(r["p"], p_ref)
        dr = float(np.abs(r["r"] - r_ref).max())
        lines.append(f"| {name} | {mesh} | {r['dofs']} | {r['setup']:.1f} | {r['cold']:.2f} | {r['warm']:.3f} | "
                     f"{r['warm_its']:.1f} | {l2:.2e} | {pk:.2e} | {dr:.1e} |")
    lines += ["", "The solver configurations on the section: max abs(p_default - p_paper) = "
              + ", ".join(f"{float(np.abs(ax[n]['p'] - ax_paper[n]['p']).max()):.1e} kPa (n_r = {n}, "
                          f"{ax_paper[n]['warm'] / ax[n]['warm']:.1f}x faster per warm solve)"
                          for n in sorted(ax_paper) if n in ax) + "."]
    lines += ["", "The 3-D solver against the section with the same input (u_s = the preset's P1 interpolant of the "
              f"wave, ring means onto the section's nodes, n_r = {same_level}): what remains is the 3-D mesh's "
              "mechanics error; the rest of the 3-D row's error above is its coarse u_s (the wave's 0.5 cm edges on "
              "its P1 nodes)."]
    lines += ["", "| 3-D preset | p_sensor rel L2 vs same-input section | peak error | max abs(dr_inner) (cm) | "
              "section with same input vs converged section: rel L2 |", "|---|---|---|---|---|"]
    for k, v in same.items():
        if k in td:
            l2, pk = errors(td[k]["p"], v["p"])
            dr = float(np.abs(td[k]["r"] - v["r"]).max())
            l2s, _ = errors(v["p"], p_ref)
            lines.append(f"| {k} | {l2:.2e} | {pk:.2e} | {dr:.1e} | {l2s:.2e} |")
    # successive differences of the axisymmetric levels (self-convergence)
    lines += ["", "Axisymmetric self-convergence (successive levels, over sensors x times):", "",
              "| levels | max abs(dp) (kPa) | max abs(dp) / peak | max abs(dr_inner) (cm) | observed order (dr) |",
              "|---|---|---|---|---|"]
    prev = None
    for a, b in zip(levels[:-1], levels[1:]):
        dp = float(np.abs(ax[b]["p"] - ax[a]["p"]).max())
        dr = float(np.abs(ax[b]["r"] - ax[a]["r"]).max())
        order = "-" if prev is None else f"{np.log2(prev / dr):.1f}"
        lines.append(f"| {a} -> {b} | {dp:.2e} | {dp / peak:.2e} | {dr:.2e} | {order} |")
        prev = dr
    # the converged wave at the sensors (the likely reference for the healthy scene's Lame map)
    zk = sensor_z(L)
    cols = [k for k in range(len(zk)) if np.abs(p_ref[:, k]).max() > 0.05 * peak]
    lines += ["", f"Converged p_sensor (kPa, n_r = {ref_level}) at the sensors the wave reaches (|p| > 5 % of the "
              "peak at some time):", "",
              "| t (s) | " + " | ".join(f"z = {zk[k]:.2f}" for k in cols) + " |",
              "|---|" + "---|" * len(cols)]
    for i in range(steps + 1):
        lines.append(f"| {i * H:.1f} | " + " | ".join(f"{p_ref[i, k]:.4f}" for k in cols) + " |")
    return "\n".join(lines) + "\n"


TITLE = "# Axisymmetric (r, z) mechanics model\n"


def front_section(names: list[str], rerun: bool) -> str:
    """Run the front's axisymmetric variants (benchmarks/front.py: the healthy scene, 20 s after the warm-up, in
    process) and tabulate their errors against the stored reference, as the front does."""
    import front

    by_name = {v.name: v for v in front.VARIANTS}
    variants = [by_name[n] for n in names]
    for v in variants:
        front.run_variant(v, rerun)
    rows = front.tabulate(variants)
    lines = ["## On the front: the healthy scene against the stored reference", "",
             f"`benchmarks/mech_axisymmetric.py --front` runs the front's variants {', '.join(names)} "
             "(`benchmarks/front.py`, `[mechanics] model = \"axisymmetric\"`, n_r = 4, in process) and measures them "
             "as the front does, against `benchmarks/reference/healthy` (the 3-D default preset, P2/P1, H = 0.2 s; "
             "the 3-D default mesh is itself far from the converged section on the wave above, so these errors are "
             "mostly the reference's). docs/benchmarks/front.md is not regenerated here. 2 cores, shared.", "",
             "| variant | preset (EP) | H (s) | wall s / sim s | mechanics share | Newton its / step | Lame rel L2 | "
             "Lame peak | catheter rel L2 | catheter peak |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['preset']} | {r['H']:g} | {r['cost']:.2f} | {100 * r['mech_share']:.0f} % | "
                     f"{r['newton_per_step']:.1f} | {r['lame']['rel_l2']:.3f} | {r['lame']['peak']:.3f} | "
                     f"{r['catheter']['rel_l2']:.3f} | {r['catheter']['peak']:.3f} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--presets", nargs="*", default=["quick", "default"])
    ap.add_argument("--levels", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    ap.add_argument("--paper-levels", type=int, nargs="*", default=[2, 4, 8])
    ap.add_argument("--same-level", type=int, default=8, help="n_r of the section run on each preset's P1 u_s")
    ap.add_argument("--front", nargs="*", metavar="VARIANT",
                    help="instead: run these axisymmetric front variants (default q-ax-H0.4) and write that section")
    ap.add_argument("--rerun", action="store_true", help="with --front: run the variants again")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    if args.front is not None:
        md = front_section(args.front or ["q-ax-H0.4"], args.rerun)
        print(md)
        if not args.no_write:
            write_section("mechanics_axisymmetric", "front", md, TITLE)
        return 0
    levels = sorted(args.levels)
    ax, ax_paper = {}, {}
    for n in levels:  # 'paper' right after 'default' on the same level: their ratio from neighbouring runs
        ax[n] = axisymmetric(n, "default", args.steps)
        if n in args.paper_levels:
            ax_paper[n] = axisymmetric(n, "paper", args.steps)
    same = {p: axisymmetric(args.same_level, "default", args.steps, u_s_from=p) for p in args.presets}
    td = {p: three_d(p, args.steps) for p in args.presets}
    md = report(ax, ax_paper, td, same, args.steps, levels, args.same_level)
    print(md)
    if not args.no_write:
        write_section("mechanics_axisymmetric", "wave", md, TITLE)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
