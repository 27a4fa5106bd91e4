"""The layered 3-D wall (colontwin.geometry_layered, Q2/Q1 hexahedra) against the converged (r, z) section on the
healthy tube: the Lame and catheter readings, cost per step and peak memory (issue 20).

    .venv/bin/python benchmarks/mech_layered.py [--steps 5] [--variants 0.5,2,2,hex 0.5,2,2,tet ...]
                                               [--tets default] [--reference 16] [--report-only] [--no-write]

Input (the same for every model): the travelling wave of benchmarks/mech_resolve.py (a band of u_s ~ 1, 3 cm wide,
0.5 cm edges, at z = 20 + t cm) at t = 0, H, ..., steps H (H = 0.4 s), evaluated at each model's own P1 nodes.
Each model solves cold at t = 0 and re-solves warm every step ('default' solver: lagged MUMPS LU, GMRES re-solves).
The reference is the section at n_r = ``--reference`` cells through the wall (n_z = 100 n_r, P2/P1, q = 4; the
section's self-convergence is in docs/benchmarks/mechanics_axisymmetric.md). A layered variant is
``mesh_size,n_r,aspect[,cell]`` (cm along z, cells through the wall, circumferential stretch, 'hex' (default) or
'tet'), on the paper's tube with the
default patch meshed and ``patch_enabled = false`` (the healthy scene in the patch scenes' geometry).

Readings: the Lame reading p_sensor at the 36 HRM sensors (Lame's formula of the ring-mean inner hoop stress), and
the catheter reading: the one-way lumen (default lumen parameters, 100 stations) driven by each model's r_profile
sequence (the ring-mean deformed inner radius at the stations, zeroed at rest like ColonMechanics' block), replayed
by colontwin.lumen.replay from the t = 0 state (cubic in time, 8 sub-steps per H, BDF2: benchmarks/front.py's
REPLAY). Errors over sensors x steps: relative L2 and max abs(p - p_ref) / max abs(p_ref).

The coupled window (``--window RUN REF``, tabulated when measured):

    SET="--H 0.4 --t-end 6 --driver direct --set run.checkpoint_every=0"
    .venv/bin/colontwin -q run healthy_3d --preset layered --set ep.mesh_preset=fine $SET --out out/h3d_layered
    .venv/bin/colontwin -q run healthy_3d --preset fine $SET --set mechanics.model=axisymmetric \\
        --set mechanics.section_cells=8 --out out/h3d_section
    .venv/bin/python benchmarks/mech_layered.py --window out/h3d_layered out/h3d_section --report-only

Every model runs in its own process (its peak resident memory is the child's ru_maxrss); results are cached as JSON
in out/mech_layered/ (``--rerun`` recomputes). Writes docs/benchmarks/mechanics_layered.md.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mech_resolve import H, wave  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "mech_layered"
MD = ROOT / "docs" / "benchmarks" / "mechanics_layered.md"
HEALTHY = {"patch_enabled": False, "element": "P2P1", "solver": "default"}
L, RI, RO = 50.0, 2.5, 3.0
REPLAY = {"refine": 8, "interpolation": "cubic", "time_scheme": "bdf2"}
log = logging.getLogger("mech_layered")


def _series(solve, measure, profile, z_nodes, steps: int) -> dict:
    """Cold solve at t = 0, then ``steps`` warm re-solves of the wave; per step seconds, Newton its, readings."""
    out = {"seconds": [], "its": [], "p": [], "r": [], "profile": []}
    r_rest = profile()
    for k in range(steps + 1):
        rep = solve(wave(z_nodes, k * H))
        m = measure()
        out["seconds"].append(rep.seconds)
        out["its"].append(rep.iterations)
        out["p"].append(m["p_sensor"].tolist())
        out["r"].append(m["r_inner"].tolist())
        out["profile"].append((RI + profile() - r_rest).tolist())
        log.info("  step %d: %.2f s, %d its, max p %.4f kPa", k, rep.seconds, rep.iterations, max(m["p_sensor"]))
    return out


def run_one(kind: str, spec: str, steps: int) -> dict:
    """One model on the wave: kind 'section' (spec n_r), 'layered' (mesh_size,n_r,aspect) or 'tets' (a preset)."""
    import dolfinx_solver  # noqa: F401

    from colontwin.lumen import cell_centres
    from colontwin.manometry import AxisymmetricSensors, Manometry, RingSensors, sensor_z
    from colontwin.parameters import LUMEN

    z_st = cell_centres(L, LUMEN["n_profile"].default)
    t0 = time.perf_counter()
    if kind == "section":
        from colontwin.mechanics.axisymmetric import AxisymmetricSolver

        n_r, n_z = (int(v) for v in spec.split(",")) if "," in spec else (int(spec), 100 * int(spec))
        s = AxisymmetricSolver(HEALTHY, r_inner=RI, r_outer=RO, length=L, n_r=n_r, n_z=n_z)
        man, ring = AxisymmetricSensors(s, sensor_z(L)), AxisymmetricSensors(s, z_st)
        z_nodes = s.nodes()[:, 1]
        dofs = 2 * s.V_u.dofmap.index_map.size_global + s.Q.dofmap.index_map.size_global
        cells = s.mesh.topology.index_map(2).size_global
    else:
        from colontwin.fibres import compute_fibres
        from colontwin.geometry import PatchSpec, build_preset
        from colontwin.mechanics import MechanicsSolver

        if kind == "layered":
            from colontwin.geometry_layered import build_layered

            ms, n_r, aspect, cell = (spec.split(",") + ["hex"])[:4]
            geo = build_layered(mesh_size=float(ms), n_r=int(n_r), aspect=float(aspect), patch=PatchSpec(),
                                cell={"hex": "hexahedron", "tet": "tetrahedron"}[cell])
        else:
            geo = build_preset(spec)
        s = MechanicsSolver.from_geometry(geo, compute_fibres(geo), HEALTHY)
        man = Manometry(s, sensor_z(L), RI, RO)
        ring = RingSensors(s, z_st, RI, RO)
        z_nodes = s.V_us.tabulate_dof_coordinates()[: s.V_us.dofmap.index_map.size_local, 2]
        dofs = 3 * s.V_u.dofmap.index_map.size_global + s.Q.dofmap.index_map.size_global
        cells = s.mesh.topology.index_map(3).size_global
    setup = time.perf_counter() - t0
    log.info("%s %s: %d dofs, set-up %.1f s", kind, spec, dofs, setup)
    res = _series(s.solve, man.measure, lambda: ring.radii()[0], z_nodes, steps)
    s.close()
    res.update(kind=kind, spec=spec, dofs=int(dofs), cells=int(cells), setup=setup,
               peak_rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20)
    return res


def catheter(res: dict) -> np.ndarray:
    """The catheter reading (steps, 36) of a model's r_profile sequence: the lumen replayed from the t = 0 state."""
    from colontwin.lumen.replay import replay

    r = np.array(res["profile"])
    t = H * np.arange(1, r.shape[0])
    return replay(t, r[1:], r[0], None, length=L, t0=0.0, **REPLAY)["p_sensor"]


def errors(p, ref) -> tuple[float, float]:
    """(relative L2 over sensors x steps, max abs(p - ref) / max abs(ref))."""
    p, ref = np.asarray(p), np.asarray(ref)
    return float(np.linalg.norm(p - ref) / np.linalg.norm(ref)), float(np.abs(p - ref).max() / np.abs(ref).max())


def cached(kind: str, spec: str, steps: int, rerun: bool, run: bool = True) -> dict:
    path = OUT / f"{kind}-{spec.replace(',', '_')}-s{steps}.json"
    if not run and not path.exists():
        return {"kind": kind, "spec": spec, "failed": "not run"}
    if rerun or not path.exists():
        OUT.mkdir(parents=True, exist_ok=True)
        cmd = [sys.executable, __file__, "--one", kind, spec, "--steps", str(steps), "--json", str(path)]
        log.info("running %s", " ".join(cmd[2:]))
        proc = subprocess.run(cmd)
        if proc.returncode != 0:
            log.warning("%s %s failed (exit %d)", kind, spec, proc.returncode)
            return {"kind": kind, "spec": spec, "failed": proc.returncode}
    return json.loads(path.read_text())


def window(run: Path, ref: Path) -> None:
    """The coupled run ``run`` (3-D) against ``ref`` (the section, same EP) -> OUT/window.json."""
    from front_measures import catheter_replay, read_map
    from front_measures import errors as map_errors
    from front_variants import T_SKIP

    s, s_ref = (json.loads((d / "summary.json").read_text()) for d in (run, ref))
    steps = round(s["t_end_s"] / s["H_s"])
    mech = s["timings"].get("mechanics_s", 0.0) / steps
    out = {"preset": s["preset"], "ep_preset": s["ep_preset"], "H": s["H_s"], "t_end": s["t_end_s"],
           "t_skip": T_SKIP, "mech_per_step": mech,
           "lame": map_errors(*read_map(run / "hrm_lame.csv"), *read_map(ref / "hrm_lame.csv")),
           "catheter": map_errors(*catheter_replay(run, s), *catheter_replay(ref, s_ref))}
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "window.json").write_text(json.dumps(out, indent=1))


def _commit() -> str:
    out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    return out.stdout.strip() or "unknown"


def report(ref: dict, rows: list[dict], steps: int) -> str:
    p_ref, c_ref, r_ref = np.array(ref["p"]), catheter(ref), np.array(ref["r"])
    lines = [
        "# The layered 3-D wall against the converged section",
        "",
        f"Generated by `benchmarks/mech_layered.py --steps {steps}` at commit {_commit()} ({platform.machine()}, 2 "
        "cores shared with other jobs: absolute times vary, ratios are from one run). The travelling wave of "
        "`benchmarks/mech_resolve.py` (a band of u_s ~ 1, 3 cm wide, 0.5 cm edges, at z = 20 + t cm) at t = 0, 0.4, "
        f"..., {steps * H:.1f} s, the same input at every model's nodes, on the healthy tube (L = 50, r = 2.5..3 cm, "
        "the default patch meshed, patch_enabled = false), P2/P1 (Q2/Q1 on the hexahedra), solver 'default', a cold "
        f"solve at t = 0 then warm re-solves. Reference: the (r, z) section at n_r = {ref['spec']} (n_z = "
        f"{100 * int(ref['spec'])}). Lame: p_sensor at the 36 sensors; catheter: the one-way lumen replayed on each "
        "model's r_profile from the t = 0 state. Errors over sensors x steps (rel L2; peak: max abs error / max abs "
        f"reference); peak abs(p_ref) = {np.abs(p_ref).max():.4f} kPa (Lame), {np.abs(c_ref).max():.4f} kPa "
        "(catheter). Memory: the peak resident set of the model's own process (mesh, fibres, forms, MUMPS).",
        "",
        "| model | mesh | cells | dofs | set-up (s) | cold solve (s) | warm solve (s) | Newton its / warm solve | "
        "peak memory (GB) | Lame rel L2 | Lame peak | catheter rel L2 | catheter peak | max abs(dr_inner) (cm) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if "failed" in r:
            why = r["failed"] if isinstance(r["failed"], str) else f"failed (exit {r['failed']})"
            lines.append(f"| {r['kind']} | {r['spec']} | {why} |" + " |" * 11)
            continue
        sec = np.array(r["seconds"])
        its = np.array(r["its"])
        lame, cath = errors(r["p"], p_ref), errors(catheter(r), c_ref)
        dr = float(np.abs(np.array(r["r"]) - r_ref).max())
        if r["kind"] == "layered":
            ms, n_r, a, cell = (r["spec"].split(",") + ["hex"])[:4]
            mesh = (f"{'Q2/Q1 hexahedra' if cell == 'hex' else 'P2/P1 tetrahedra'}, mesh_size {ms} cm, n_r = {n_r}, "
                    f"aspect {a}")
        elif r["kind"] == "section":
            n_r, n_z = r["spec"].split(",") if "," in r["spec"] else (r["spec"], 100 * int(r["spec"]))
            mesh = f"n_r = {n_r}, n_z = {n_z}"
        else:
            mesh = f"tetrahedral preset {r['spec']}"
        lines.append(f"| {'3-D ' if r['kind'] != 'section' else ''}{r['kind']} | {mesh} | {r['cells']} | {r['dofs']} | "
                     f"{r['setup']:.1f} | {sec[0]:.1f} | {sec[1:].mean():.2f} | {its[1:].mean():.1f} | "
                     f"{r['peak_rss_gb']:.2f} | {lame[0]:.3f} | {lame[1]:.3f} | {cath[0]:.3f} | {cath[1]:.3f} | "
                     f"{dr:.1e} |")
    window = OUT / "window.json"
    if window.exists():
        w = json.loads(window.read_text())
        lines += ["", "**A short healthy window in the coupled twin** (`--window RUN REF`): the healthy_3d scene, "
                  f"{w['t_end']:g} s at H = {w['H']:g} s after the cached EP warm-up, the EP on `{w['ep_preset']}` for "
                  f"both, in process; the run on `{w['preset']}` against the same scene with the section mechanics "
                  f"(n_r = 8). Errors over t in [{w['t_skip']:g}, {w['t_end']:g}] s (front_measures.errors; the "
                  "catheter map by the refined replay of each run's wall motion).", "",
                  "| run | mechanics s / step | Lame rel L2 | Lame peak | catheter rel L2 | catheter peak |",
                  "|---|---|---|---|---|---|",
                  f"| {w['preset']} | {w['mech_per_step']:.1f} | {w['lame']['rel_l2']:.3f} | {w['lame']['peak']:.3f} | "
                  f"{w['catheter']['rel_l2']:.3f} | {w['catheter']['peak']:.3f} |"]
    lines += ["", NOTES.rstrip()]
    return "\n".join(lines) + "\n"


#: What the table says (numbers of the run recorded with this script; docs/model/geometry.md, the layered wall).
NOTES = """
**Reading the table.**

* *Through the wall the layered mesh converges* (tests/test_mechanics_layered.py: the inner hoop stress of the
  inflated tube at order ~2 in n_r, 1.6e-4 off at n_r = 4). On the wave, at 0.5 cm along z, the 3-D layered wall
  is 0.49 (n_r = 2) and 0.41 (n_r = 4) off in the Lame reading, the section with 8 cells through the wall at the
  same axial size 0.48: what is left is the axial error. Halving the axial size (0.25 cm, n_r = 2, 1 cm around)
  gives 0.35 (the section at 0.25 cm: 0.26 with n_r = 8).
* *The catheter reading meets 5 % at 0.25 cm along z:* 0.015 (3.9 GB, ~46 s per warm solve in this run; 0.059 /
  0.056 at 0.5 cm), and r_inner is within 3e-3 cm of the reference there.
* *Along the tube it does not, at any size that fits here.* The section rows at n_r = 8 with n_z = 100, 200, 400,
  800 (axial cells of 0.5, 0.25, 0.125, 0.0625 cm) are the same model with the through-wall error removed: the
  Lame error falls 0.48, 0.26, 0.05, 0.014, i.e. the wave's sharp hoop-stress features at the band's edges (0.5
  cm wide) need axial cells of ~0.1 cm for 5 %, with the wave's u_s sampled at the P1 nodes on that spacing. A 3-D
  mesh with 0.125 cm along 50 cm, 16 cells around and 4 layers has ~0.7 M P2 dofs (0.0625 cm: ~1.4 M): its MUMPS
  factorisation does not fit the 8 GB a job may take here (0.25 cm, n_r = 4, aspect 4: 0.52 M dofs, stopped at 9.8
  GB resident in its cold solve).
* *Against the tetrahedral presets* (docs/benchmarks/mechanics_axisymmetric.md, the same wave and reference): the
  `default` preset (0.5 cm, 2-4 tetrahedra through the wall, 0.20 M dofs) is 0.63 off in the Lame reading, the
  layered wall at 0.5 cm 0.49.
* *Cost per dof.* At the same sizes (0.5 cm, n_r = 2, aspect 2: 0.13 M and 0.14 M dofs) the Q2/Q1 hexahedra cost
  1.7x the P2/P1 layered tetrahedra per warm solve (27-node element tensors at 27 Gauss points against 10-node
  tensors at 6 points, 6 tetrahedra per quadrangle's worth of wall), for a Lame error no smaller (0.51 against
  0.49) and a catheter error 3x larger: the layered presets use tetrahedra.
* *The catheter reading* converges much faster along z than the Lame reading (section, n_r = 8: 0.15, 0.03, 0.002
  at n_z = 100, 200, 400): it follows the wall's motion, not its inner hoop stress.
* Verdict on issue 20's target (5 % in both readings at a cost that fits 2 cores / 16 GB): met in the catheter
  reading (0.25 cm layered: 1.5 % on the wave, 1.8 % in the coupled window), missed in the Lame reading (0.35 on
  the wave, 0.14 in the coupled window, against 0.32 there for the `default` tetrahedra measured for issue 20);
  the Lame reading needs ~0.1 cm along the tube, which the 3-D wall with a MUMPS LU cannot afford here.
* The hexahedral row ran on a mesh built before the high-order optimisation and the Jacobian check
  (`LAYERED_VERSION` 1: gmsh's unoptimised interior high-order nodes); its solves converged, but it was not
  checked for folded cells.
* Timings: the machine ran ~10 jobs on 2 cores during this run (load 9-11), so absolute seconds are 3-5x those of a
  quiet machine; rows within the run compare.
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--variants", nargs="*", default=["0.5,2,2,hex", "0.5,2,2,tet", "0.5,4,2,tet", "0.25,2,4,tet"])
    ap.add_argument("--tets", nargs="*", default=[], help="tetrahedral presets for comparison (e.g. default)")
    ap.add_argument("--sections", nargs="*", default=["8,100", "8,200", "8,400", "2,800", "4,800", "4,400", "8,800",
                                                      "2,400"],
                    help="section levels for comparison: n_r (n_z = 100 n_r) or n_r,n_z")
    ap.add_argument("--reference", default="16", help="n_r of the reference section")
    ap.add_argument("--rerun", action="store_true")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--report-only", action="store_true", help="tabulate the cached results, run nothing")
    ap.add_argument("--window", nargs=2, metavar=("RUN", "REF"),
                    help="first measure a coupled run against the section run REF (same EP) for the report")
    ap.add_argument("--one", nargs=2, metavar=("KIND", "SPEC"), help=argparse.SUPPRESS)
    ap.add_argument("--json", help=argparse.SUPPRESS)
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    if args.window:
        window(*map(Path, args.window))
    if args.one:
        Path(args.json).write_text(json.dumps(run_one(*args.one, args.steps)))
        return 0
    run = not args.report_only
    ref = cached("section", args.reference, args.steps, args.rerun)
    rows = [cached("layered", v, args.steps, args.rerun, run) for v in args.variants]
    rows += [cached("tets", p, args.steps, args.rerun, run) for p in args.tets]
    rows += [cached("section", n, args.steps, args.rerun, run) for n in args.sections]
    md = report(ref, rows, args.steps)
    print(md)
    if not args.no_write:
        MD.write_text(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
