"""`non_cellularized`'s patch reference (issue 20, item 3): its window EP replayed through the window mechanics,
quasi-static, at the finest EP and mechanics levels that run here, with the levels between it and the default.

    python benchmarks/non_cellularized_reference.py                 # run each level x run (its own process), report
    python benchmarks/non_cellularized_reference.py --only report   # the doc part and the reference from the outputs

As the mechanical patches' reference (benchmarks/patch_window.py): 21 quasi-static samples 0.5 s apart over one
period, each solved with the patch and with the patch disabled (its healthy twin, the axial wave everywhere) on the
same mesh, one-way (no lumen load). Here the wave is the scene's own window EP (benchmarks/ep_window.py: its 550 s
warm-up at dt = 0.1 s, the half window, margin 2.5 cm), which the mechanics' window reads where the patch changes
it; the section reads the axial wave. Levels, one lever at a time from the patch scenes' default:

* `default`: the EP h0.125 (0.125 cm, 4 layers), the mechanics `layers6-half` (0.125 cm along z, 1 cm around, 6
  layers, the half window);
* `ep`: the EP refined, h0.0625 (ep_window.py's reference level);
* `around`: and the mechanics' cells around halved (0.5 cm); `along`: `ep` with the cells along z halved (0.0625 cm)
  instead;
* `fine`: both (0.0625 cm along z, 0.5 cm around, 0.56 M dofs, MUMPS' workspace +40 %): the reference, stored (while
  it has not run, `around`); `around` and `along` are its neighbours one lever coarser;
* `ep-layers`, `ep-layers8`: the default with the EP on 6 and 8 layers through the wall (ep_window.py's
  `h0.125-nr6`, `h0.125-nr8`; 4, 5 layers in the patch's 0.3 cm against 2): the lever no level here refines on the
  finer EP (an EP of 0.0625 cm on 6 layers needs its own hour of warm-up);
* `default-around`: the default with 0.5 cm cells around (the candidate default of the EP patch scenes).

Readings: the Lame reading at the 36 sensors (the window's rings inside it, the section outside), the catheter (the
one-way lumen replayed on the ring-mean inner radius at 100 stations, patch_window_report.catheter) and the patch's
effect (patch - healthy twin) on the Lame reading. Outputs: benchmarks/ep_window_outputs/reference-<level>-<run>.npz,
benchmarks/reference/non_cellularized_window/ (the reference level as read, with provenance), and a section of
docs/benchmarks/ep_window.md.
"""

from __future__ import annotations

import argparse
import json
import logging
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "ep_window_outputs"
SCENE = "non_cellularized"
SAMPLES, EVERY, MARGIN = 21, 0.5, 2.5
STATIONS = 100  # the lumen stations r_inner is recorded at (patch_window.py's)
HALF = {"n_r": 6, "cell": "tetrahedron", "mirror": True}
#: level -> (EP level of benchmarks/ep_window.py, the mechanics' window mesh)
LEVELS = {"default": ("h0.125", {"mesh_size": 0.125, "aspect": 8.0, **HALF}),
          "ep": ("h0.0625", {"mesh_size": 0.125, "aspect": 8.0, **HALF}),
          "around": ("h0.0625", {"mesh_size": 0.125, "aspect": 4.0, **HALF}),
          "fine": ("h0.0625", {"mesh_size": 0.0625, "aspect": 8.0, **HALF}),
          "along": ("h0.0625", {"mesh_size": 0.0625, "aspect": 16.0, **HALF}),
          "ep-layers": ("h0.125-nr6", {"mesh_size": 0.125, "aspect": 8.0, **HALF}),
          "ep-layers8": ("h0.125-nr8", {"mesh_size": 0.125, "aspect": 8.0, **HALF}),
          "default-around": ("h0.125", {"mesh_size": 0.125, "aspect": 4.0, **HALF})}
#: the levels stored as the reference, the first that ran (fine: refined in the EP, along z and around)
REFERENCES = ("fine", "around")
#: a level's solver keywords: at ~0.5 M dofs MUMPS needs its workspace at its estimate + 40 % (patch_window.py's
#: SOLVER_KW; the default + 200 % fails to allocate, which the matfree Newton reports as DIVERGED_LINEAR_SOLVE)
SOLVER_KW = {"fine": {"petsc_options": {"mat_mumps_icntl_14": 40}}}
#: each level's neighbour: the next finer one; along and ep-layers: the level they refine by the lever the reference
#: does not (the mechanics' cells along z, the EP's layers)
NEIGHBOUR = {"default": "ep", "ep": "around", "around": "fine", "along": "fine", "ep-layers": "ep-layers8",
             "default-around": "default"}
RUNS = ("patch", "healthy")
log = logging.getLogger("non_cellularized_reference")


def _path(level: str, run: str) -> Path:
    return OUT / f"reference-{level}-{run}.npz"


def run(level: str, which: str) -> None:
    """One level's run (``which``: 'patch' or 'healthy') of 21 samples: ``_path(level, which)``."""
    import dolfinx_solver  # noqa: F401

    from ep_window import window_ep

    from colontwin import scenes
    from colontwin.lumen.grid import cell_centres
    from colontwin.manometry import sensor_z
    from colontwin.mechanics.window import SectionWindow

    solver = {"mechanics": {"solver": "matfree"}}  # the patch scenes' solver
    scene = scenes.load(SCENE, solver)
    patch = scene.patch_spec()
    ep_level, mesh = LEVELS[level]
    ep, window = window_ep(scene, ep_level)
    assert window == (patch.center_z - patch.r_max - MARGIN, patch.center_z + patch.r_max + MARGIN)  # the mechanics'

    mech = scene if which == "patch" else scenes.load(SCENE, {**solver, "patch": {"patch_enabled": False}})
    z_s, z_l = sensor_z(50.0), cell_centres(50.0, STATIONS)
    sw = SectionWindow(mech.mechanics_params(), patch, window=window, sensor_z=np.concatenate([z_s, z_l]), **mesh,
                       **SOLVER_KW.get(level, {}))
    u_s_window = ep.sampler(sw.x_window)
    n = z_s.size
    rows, times, t_ep = [], [], []
    for k in range(SAMPLES):
        if k:
            ep.advance(ep.t + EVERY)
        t_ep.append(ep.t)
        t0 = time.perf_counter()
        values = u_s_window(ep.window.u_s)
        sw.solve(ep.u_s_axial, (lambda x, v=values: v) if which == "patch" else None)
        times.append(time.perf_counter() - t0)
        m = sw.measure()
        rows.append((m["sigma_c"][:n], m["r_inner"][:n], m["r_outer"][:n], m["r_inner"][n:]))
        log.info("%s %s: t = %.1f s: %.1f s", level, which, ep.t, times[-1])
    sigma, ri, ro, r_profile = (np.array(v) for v in zip(*rows))
    OUT.mkdir(exist_ok=True)
    np.savez(_path(level, which), sigma=sigma, ri=ri, ro=ro, r_profile=r_profile, t=np.array(t_ep) - t_ep[0],
             t_ep=np.array(t_ep), times=times, inside=sw.inside[:n], dofs=sw.window.model.V_u.dofmap.index_map.size_global * 3,
             ep_nodes=ep.window.n_nodes, rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6)
    sw.close()
    ep.close()


def _rel(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


def metrics(level: str) -> dict | None:
    """A level's readings: Lame and catheter maps (samples x 36 sensors, kPa), the patch's effect on each, its Lame
    peak ratio and gap (colontwin.manometry.patch_effect), cost."""
    from patch_window_report import catheter

    from colontwin import scenes
    from colontwin.manometry import sensor_z
    from colontwin.manometry.lame import lame_pressure
    from colontwin.manometry.patch_effect import patch_effect

    if not all(_path(level, r).exists() for r in RUNS):
        return None
    run, ref = (dict(np.load(_path(level, r))) for r in RUNS)
    patch = scenes.load(SCENE).patch_spec()
    lame, lame_h = (lame_pressure(x["sigma"], x["ri"], x["ro"]) for x in (run, ref))
    cath, cath_h = catheter(run, SCENE), catheter(ref, SCENE)
    z = sensor_z(50.0)
    eff, eff_c = (patch_effect(z, a, b, patch.center_z, patch.r_max) for a, b in ((lame, lame_h), (cath, cath_h)))
    return {"lame": lame, "lame_healthy": lame_h, "catheter": cath, "catheter_healthy": cath_h, "effect": lame - lame_h,
            "peak_ratio": eff.peak_ratio, "gap_depth": eff.depth_kPa, "gap_z": eff.z_gap_cm,
            "catheter_peak_ratio": eff_c.peak_ratio, "t": run["t"], "dofs": int(run["dofs"]), "ep_nodes": int(run["ep_nodes"]),
            "solve_s": float(np.median(run["times"][1:])), "rss_gb": float(max(run["rss_gb"], ref["rss_gb"]))}


def store_reference(ms: dict, reference: str) -> None:
    """benchmarks/reference/non_cellularized_window/: the reference level as read, with provenance and the
    differences of each other level from it."""
    from ep_window import DT, WARMUP
    from report import machine

    m = ms[reference]
    out = HERE / "reference" / f"{SCENE}_window"
    out.mkdir(parents=True, exist_ok=True)
    head = "t," + ",".join(f"p_{i + 1}" for i in range(m["lame"].shape[1]))
    for name in ("lame", "lame_healthy", "catheter", "catheter_healthy"):
        np.savetxt(out / f"hrm_{name}.csv", np.column_stack([m["t"], m[name]]), delimiter=",", header=head, comments="",
                   fmt="%.6g")
    ep_level, mesh = LEVELS[reference]
    prov = {"scene": SCENE, "command": "python benchmarks/non_cellularized_reference.py",
            "ep": f"benchmarks/ep_window.py's level {ep_level} ({WARMUP:g} s warm-up, dt = {DT} s, the half window, "
                  f"margin {MARGIN} cm)",
            "mechanics": mesh, "solver": "matfree", "window_margin_cm": MARGIN,
            "samples": f"{SAMPLES} quasi-static samples {EVERY} s apart from the warm-up's end (t in s from it)",
            "healthy_twin": "the same mesh, patch_enabled = false, the axial wave everywhere",
            "readings": {"lame": "colontwin.manometry.lame at the 36 sensors (window rings inside, section outside)",
                         "catheter": "the one-way lumen replayed on the ring-mean inner radius (patch_window_report.catheter)"},
            "relative_l2_against_the_reference": {k: {"lame_map": _rel(v["lame"], m["lame"]),
                                                      "patch_effect": _rel(v["effect"], m["effect"]),
                                                      "catheter_map": _rel(v["catheter"], m["catheter"]),
                                                      "peak_ratio": v["peak_ratio"] - m["peak_ratio"]}
                                                  for k, v in ms.items() if k != reference},
            "level": reference,
            "not_refined": ("" if reference == "fine" else "the mechanics' cells along z (0.125 cm: the level along "
                            "measures that lever) and ") + "the EP's layers through the wall (4, as the default's: the "
                           "level ep-layers measures that lever on the default), docs/benchmarks/ep_window.md",
            "levels": {k: {"ep": e, **mesh_k} for k, (e, mesh_k) in LEVELS.items()},
            #: the twin's configuration of each level on the scenes' EP (h0.125): what a run of the scene at it
            #: states (src/colontwin/coupling/window_front.json, written by benchmarks/patch_window.py --only report)
            "twin_levels": {k: {"window_cells": mesh_k["n_r"], "window_mesh_size": mesh_k["mesh_size"],
                                "window_aspect": mesh_k["aspect"], "window_margin": MARGIN, "section_cells": 4,
                                "cell": mesh_k["cell"], "window_mirror": mesh_k["mirror"]}
                            for k, (e, mesh_k) in LEVELS.items() if e == "h0.125" and k in ms and k != reference},
            "dofs": m["dofs"], "ep_nodes": m["ep_nodes"], "warm_solve_s": m["solve_s"], "rss_gb": m["rss_gb"],
            "machine": machine()}
    (out / "provenance.json").write_text(json.dumps(prov, indent=1) + "\n")


def report() -> str:
    """The section of docs/benchmarks/ep_window.md (and the stored reference when its level ran)."""
    ms = {lv: m for lv in LEVELS if (m := metrics(lv)) is not None}
    if not ms:
        return ""
    reference = next((k for k in REFERENCES if k in ms), None)
    if reference is not None:
        store_reference(ms, reference)
    rows = ["| level | EP | mechanics: along z, around (cm) | window dofs | warm solve (s) | Lame peak ratio | Lame gap (kPa) "
            "| catheter peak ratio | against its neighbour level: Lame map, patch effect, catheter map | against "
            "the reference: Lame map, patch effect, catheter map |", "|---|---|---|---|---|---|---|---|---|---|"]
    ref = ms.get(reference)
    for lv, m in ms.items():
        ep_level, mesh = LEVELS[lv]
        cmp = [(ms.get(NEIGHBOUR.get(lv)), f" ({NEIGHBOUR.get(lv)})"),
               (ref if lv != reference else None, f" ({reference})")]
        cells = ["-" if o is None else f"{_rel(m['lame'], o['lame']):.2%}, {_rel(m['effect'], o['effect']):.1%}, "
                 f"{_rel(m['catheter'], o['catheter']):.2%}{name}" for o, name in cmp]
        rows.append(f"| {lv} | {ep_level} | {mesh['mesh_size']:g}, {mesh['mesh_size'] * mesh['aspect']:g} | {m['dofs']} "
                    f"| {m['solve_s']:.1f} | {m['peak_ratio']:.3f} | {m['gap_depth']:.4f} at {m['gap_z']:.1f} "
                    f"| {m['catheter_peak_ratio']:.3f} | {cells[0]} | {cells[1]} |")
    return f"""## `non_cellularized`'s patch reference (`benchmarks/non_cellularized_reference.py`)

{(chr(10) * 2).join(__doc__.split(chr(10) + chr(10))[2:4]).strip()}

{chr(10).join(rows)}

{READING}
"""


READING = """**Reading.** (From the stored runs; the peak ratio is the Lame reading's over the patch, patch over healthy
twin; the patch effect is the patch run's Lame map minus its twin's, relative L2 over 21 samples x 36 sensors.)

* *The Lame map and the catheter converge; the patch's effect does not.* Against `fine` the default is 2.65 % off
  in the Lame map and 0.73 % in the catheter map (within 5 %), but 17.5 % in the patch's effect on the Lame map
  (peak ratio 0.848 against 0.901). The effect is a small difference of two maps, so each lever shows in it 5-10x.
* *Self-convergence (issue 20's 2 %) is not shown.* `fine`'s two neighbours, one lever coarser each: 0.125 cm along
  z (`around`) is 0.77 % / 5.6 % / 0.06 % off it (Lame map / effect / catheter), 1 cm around (`along`) 3.31 % / 22.3
  % / 0.93 %. The cells around the tube are the largest mechanics lever for this patch, as they were not for the
  stiff one (3.6 % of its effect, docs/benchmarks/patch_window.md): the non-cellularized patch does not contract, so
  the active strain jumps at its edge around the tube, on the 1 cm cells. A level refined again around (0.25 cm
  with 0.0625 cm along z, ~1 M dofs) is past MUMPS on 24 GB.
* *The EP's layers through the wall are the larger lever, and the reference does not refine them.* On 4, 6 and 8 EP
  layers (2, 4 and 5 in the patch's 0.3 cm) the default's peak ratio is 0.848, 1.027 and 1.049 (a drop becomes a
  rise), its effect moves 35.5 % from 4 to 6 layers and 19.2 % from 6 to 8, the catheter map 4.9 % and 2.7 %. The EP's
  u_s at the probes moves 13.4 % from 4 to 8 layers and 5.2 % from 6 to 8, and the wave's delay at mid-rim over the
  patch centre is 2.76, 1.98 and 1.64 s (ep_window.md; its cells, 0.125 against 0.0625 cm: 1.0 %). Not converged at
  8 layers: the sign of non_cellularized's Lame effect over the patch is not settled by any level here, and the
  twin's reading of it (patch_twin.md: peak ratio 0.95) carries this error.
* *The front.* No level is within 5 % of the reference in the patch's effect: 0.5 cm cells around on the scenes' EP
  (`default-around`, 0.27 M dofs; 2.2x a solve, measured side by side in ep_patch_stress.md) is 6.6 % off (Lame
  map 0.92 %, catheter 0.41 %), the default 17.5 %. The scene keeps its default (the mechanical patches'
  `layers6-half`); a run states the default's row (`expected_error`: its own reference, and what that does not
  refine), or default-around's with `--set mechanics.window_aspect=4`."""


def main(argv=None) -> None:
    sys.path.insert(0, str(HERE))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["run", "report"])
    ap.add_argument("--levels", nargs="+", default=list(LEVELS), choices=list(LEVELS))
    ap.add_argument("--variant", nargs=2, metavar=("LEVEL", "RUN"), help="one run in this process")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    if a.variant:
        return run(*a.variant)
    if a.only in (None, "run"):
        for lv in a.levels:
            for r in RUNS:
                if not _path(lv, r).exists():
                    subprocess.run([sys.executable, __file__, "--variant", lv, r], check=True)
    if a.only in (None, "report"):
        from ep_window import report as ep_report

        ep_report()


if __name__ == "__main__":
    main()
