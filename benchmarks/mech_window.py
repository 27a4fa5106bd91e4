"""The healthy tube's real slow wave replayed into mechanics variants: the section's axial and u_s resolution, and
the 3-D window (colontwin.mechanics.window) against the converged section (issue 20).

    python benchmarks/mech_window.py                 # record the wave, run every variant, write the doc part
    python benchmarks/mech_window.py --only report   # the doc part from the stored results

The wave: the axial EP of the healthy scene (6400 cells, dt = 0.0125 s, after the 550 s warm-up), u_s(z) every
0.1 s for 12 s. Every variant solves the same u_s (P1-interpolated in z at its own nodes), one-way (no lumen load).
Reference: the section at n_r = 16, n_z = 1600. Errors: the Lame reading at the sensors, relative L2 over sensors x
samples at t >= 2 s (the window: over its inside sensors and its samples, against the reference there). Each
variant runs in its own process (its peak memory is its own). Results: benchmarks/window_outputs/results.json.
The errors are the mechanics discretisation's alone: the EP, H and the lumen are not varied (the wave is a fixed
input), and the reference shares the variants' Newton tolerances (their effect: 0.00 %, docs/benchmarks.md, the
healthy reference's provenance). The largest error left in the window is its layers through the wall (n_r).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "window_outputs"
WAVE = OUT / "wave.npz"
T_WAVE, DT_SAMPLE, T_ERR = 12.0, 0.1, 2.0

#: (tag, n_r, n_z, u_s degree): the section's cells through the wall and along z (0.5 cm / n_z * 100), u_s's space
SECTIONS = [("ref", 16, 1600, 1), ("s8-1600", 8, 1600, 1), ("s8-800", 8, 800, 1), ("s4-400", 4, 400, 1),
            ("s4-200", 4, 200, 1), ("s4-100", 4, 100, 1), ("s4-100-p2", 4, 100, 2), ("s4-100-p3", 4, 100, 3),
            ("s4-200-p2", 4, 200, 2), ("s2-400", 2, 400, 1), ("s2-200-p2", 2, 200, 2), ("s2-100-p2", 2, 100, 2),
            ("s6-400", 6, 400, 1), ("s8-400", 8, 400, 1)]
#: (tag, scene, axial mesh size cm, n_r, aspect, window z_a, z_b cm): the 3-D window on the healthy tube (patch
#: meshed, its material the host's), read at the 36 sensors
WINDOWS = [("w0.5-nr2-a2", "healthy_3d", 0.5, 2, 2.0, 14.0, 36.0),
           ("w0.125-nr2-a4", "healthy_3d", 0.125, 2, 4.0, 19.0, 31.0),
           ("w0.125-nr2-a4-8cm", "healthy_3d", 0.125, 2, 4.0, 21.0, 29.0),
           ("w0.125-nr2-a2-8cm", "healthy_3d", 0.125, 2, 2.0, 21.0, 29.0),
           ("w0.125-nr4-a4-8cm", "healthy_3d", 0.125, 4, 4.0, 21.0, 29.0),
           ("w0.125-nr4-a4-8cm-H0.1", "healthy_3d", 0.125, 4, 4.0, 21.0, 29.0),
           ("w0.125-nr4-a4-8cm-chord", "healthy_3d", 0.125, 4, 4.0, 21.0, 29.0),
           ("h0.125-nr2-a4-8cm", "healthy_3d", 0.125, 2, 4.0, 21.0, 29.0),
           ("w0.125-nr6-a8-8cm", "healthy_3d", 0.125, 6, 8.0, 21.0, 29.0),
           ("w0.125-nr8-a8-8cm", "healthy_3d", 0.125, 8, 8.0, 21.0, 29.0)]
#: the windows' cells (default: P2/P1 tetrahedra, three per extruded prism)
CELLS = {"h0.125-nr2-a4-8cm": "hexahedron"}
#: windows solved longer than --steps: (solves, stride in samples)
LONGER = {"w0.125-nr4-a4-8cm": (12, 5), "w0.125-nr6-a8-8cm": (12, 5), "w0.125-nr8-a8-8cm": (12, 5),
          "w0.125-nr4-a4-8cm-H0.1": (12, 1), "w0.125-nr4-a4-8cm-chord": (12, 1)}
#: the solvers' keywords of a window (both the section and the window; default: the scene's configuration)
SOLVER_KW = {"w0.125-nr4-a4-8cm-chord": {"strategy": "chord"}}
#: the patch's decay (St Venant): one long window with and without the stiff patch, read every 0.25 cm along z
DECAY = [("d-healthy", "healthy_3d", 0.25, 2, 2.0, 12.0, 38.0), ("d-stiff", "stiff_patch", 0.25, 2, 2.0, 12.0, 38.0)]
DECAY_Z = np.arange(12.25, 37.8, 0.25)
DECAY_STRIDE = 10  # its samples 1 s apart (the wave moves ~1 cm/s... across the patch)


def record() -> None:
    import dolfinx_solver  # noqa: F401

    import dolfinx
    from mpi4py import MPI

    from colontwin import scenes
    from colontwin.ep import EPSolver

    scene = scenes.load("healthy", {"ep": {"axial_cells": 6400, "dt": 0.0125}})
    mesh = dolfinx.mesh.create_interval(MPI.COMM_SELF, 6400, [0.0, 50.0])
    ep = EPSolver(mesh, scene.ep.as_dict(), length=50.0, axis=0)
    ep.warm_up(float(scene.run.warmup))
    z = ep.V.tabulate_dof_coordinates()[:, 0]
    order = np.argsort(z)
    start, rows = ep.t, []
    for k in range(int(round(T_WAVE / DT_SAMPLE)) + 1):
        ep.advance(start + DT_SAMPLE * k)
        rows.append(ep.u_s.x.array[order].copy())
    OUT.mkdir(exist_ok=True)
    np.savez(WAVE, z=z[order], t=DT_SAMPLE * np.arange(len(rows)), u_s=np.array(rows))


def _save(tag: str, rows: list, times: list, ks: list, **extra) -> None:
    rows = np.array(rows)
    np.savez(OUT / f"{tag}.npz", sigma=rows[:, 0], ri=rows[:, 1], ro=rows[:, 2], k=np.array(ks), times=times,
             rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6, **extra)


def solve_section(n_r: int, n_z: int, z: np.ndarray, ks, degree: int = 1) -> tuple[np.ndarray, list, int]:
    """The healthy tube's (r, z) section (n_r cells through the wall, n_z along it, u_s in P<degree>) solved on the
    recorded wave's rows ks: (rows x 3 x len(z) of sigma_c (kPa), r_inner, r_outer (cm) at z, solve times (s), dofs)."""
    import dolfinx_solver  # noqa: F401

    from colontwin import scenes
    from colontwin.manometry.sensors import AxisymmetricSensors
    from colontwin.mechanics.axisymmetric import AxisymmetricModel, AxisymmetricSolver

    class Model(AxisymmetricModel):
        u_s_degree = degree

    class Solver(AxisymmetricSolver):
        model_class = Model

    w = np.load(WAVE)
    mech = Solver(scenes.load("healthy").mechanics_params(), n_r=n_r, n_z=n_z)
    sensors = AxisymmetricSensors(mech, z)
    Z = mech.nodes()[:, 1]
    rows, times = [], []
    for k in ks:
        t0 = time.perf_counter()
        mech.solve(np.interp(Z, w["z"], w["u_s"][k]))
        times.append(time.perf_counter() - t0)
        ri, ro = sensors.radii()
        rows.append([sensors.sigma_c(), ri, ro])
    return np.array(rows), times, mech.model.V_u.dofmap.index_map.size_global * 2


def run_section(tag: str, n_r: int, n_z: int, degree: int) -> None:
    from colontwin.manometry import sensor_z

    ks = list(range(len(np.load(WAVE)["t"])))
    rows, times, dofs = solve_section(n_r, n_z, sensor_z(50.0), ks, degree)
    _save(tag, rows, times, ks, dofs=dofs)


def run_window(tag: str, scene_name: str, mesh_size: float, n_r: int, aspect: float, z_a: float, z_b: float,
               steps: int, stride: int = 1) -> None:
    import dolfinx_solver  # noqa: F401

    from colontwin import scenes
    from colontwin.manometry import sensor_z
    from colontwin.mechanics.window import SectionWindow

    w = np.load(WAVE)
    scene = scenes.load(scene_name)
    decay = tag.startswith("d-")
    sw = SectionWindow(scene.mechanics_params(), scene.patch_spec(), window=(z_a, z_b),
                       sensor_z=DECAY_Z if decay else sensor_z(50.0), mesh_size=mesh_size, n_r=n_r, aspect=aspect,
                       cell=CELLS.get(tag, "tetrahedron"), **SOLVER_KW.get(tag, {}))
    first, stride = int(round(T_ERR / DT_SAMPLE)), DECAY_STRIDE if decay else stride
    ks = list(range(first, first + stride * steps, stride))
    rows, times, lus, its = [], [], [], []
    for k in ks:
        t0 = time.perf_counter()
        _, report = sw.solve(lambda z, k=k: np.interp(z, w["z"], w["u_s"][k]))
        times.append(time.perf_counter() - t0)
        lus.append(report.factorizations)
        its.append(report.iterations)
        m = sw.measure()
        rows.append([m["sigma_c"], m["r_inner"], m["r_outer"]])
    _save(tag, rows, times, ks, inside=sw.inside, dofs=sw.window.model.V_u.dofmap.index_map.size_global * 3,
          factorizations=np.array(lus), iterations=np.array(its),
          cells=sw.geometry.mesh.topology.index_map(3).size_global)


def errors(ref, run, like=None) -> dict:
    """Lame rel L2 and peak error, max abs r_inner error (cm), over the run's samples at t >= T_ERR and its inside
    sensors (all without a window); ``like``: a window run whose samples and inside sensors to use instead."""
    from colontwin.manometry.lame import lame_pressure

    on = run if like is None else like
    k = on["k"][on["k"] >= int(round(T_ERR / DT_SAMPLE))]
    sel = np.isin(run["k"], k)
    ins = on["inside"] if "inside" in on.files else np.ones(run["sigma"].shape[1], bool)
    p_ref = lame_pressure(ref["sigma"][k], ref["ri"][k], ref["ro"][k])[:, ins]
    p = lame_pressure(run["sigma"][sel], run["ri"][sel], run["ro"][sel])[:, ins]
    return {"lame": float(np.linalg.norm(p - p_ref) / np.linalg.norm(p_ref)),
            "lame_peak": float(np.abs(p - p_ref).max() / np.abs(p_ref).max()),
            "r_inner": float(np.abs(run["ri"][sel][:, ins] - ref["ri"][k][:, ins]).max()),
            "samples": int(len(k)), "sensors": int(ins.sum())}


def decay() -> tuple[str, dict]:
    """The stiff patch's effect, (stiff - healthy) on the same window mesh, against the distance from the patch's
    axial edge: its largest |effect| over the samples per z, over its largest; and the distances beyond which it
    stays under 5 % and 1 %. Writes docs/figures/window_decay.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from report import figure_path

    from colontwin import scenes
    from colontwin.manometry.lame import lame_pressure

    runs = {t: np.load(OUT / f"{t}.npz") for t, *_ in DECAY if (OUT / f"{t}.npz").exists()}
    if len(runs) < 2:
        return "", {}
    a, b = (runs[t] for t, *_ in DECAY)
    patch = scenes.load(DECAY[1][1]).patch_spec()
    d = np.abs(DECAY_Z - patch.center_z) - patch.r_max
    eff = {"Lame": lame_pressure(b["sigma"], b["ri"], b["ro"]) - lame_pressure(a["sigma"], a["ri"], a["ro"]),
           "r_inner": b["ri"] - a["ri"], "sigma_c": b["sigma"] - a["sigma"]}
    out, fig = {}, plt.figure(figsize=(6, 4))
    for name, e in eff.items():
        rel = np.abs(e).max(axis=0) / np.abs(e).max()
        out[name] = {"peak": float(np.abs(e).max()),
                     **{f"d_{int(100 * q)}pct": float(max(d[(d > 0) & (rel >= q)], default=0.0)) for q in (0.05, 0.01)}}
        plt.semilogy(d[d > 0], rel[d > 0], ".-", label=name)
    plt.axhline(0.01, color="grey", lw=0.5)
    plt.xlabel("distance from the patch's axial edge (cm)")
    plt.ylabel("|stiff - healthy|, max over samples / its max")
    plt.title(f"St Venant decay: {DECAY[1][1]}, window [{DECAY[0][5]:g}, {DECAY[0][6]:g}] cm")
    plt.legend()
    fig.tight_layout()
    fig.savefig(figure_path("window_decay.png"), dpi=110)
    rows = ["| reading | largest effect | beyond 5 % from (cm past the edge) | beyond 1 % from (cm) |", "|---|---|---|---|"]
    rows += [f"| {k} | {v['peak']:.3g} {'cm' if k == 'r_inner' else 'kPa'} | {v['d_5pct']:.2f} | {v['d_1pct']:.2f} |"
             for k, v in out.items()]
    _, _, ms, n_r, aspect, z_a, z_b = DECAY[0]
    text = (f"**The patch's decay (St Venant).** The window [{z_a:g}, {z_b:g}] cm ({ms:g} cm along z, {aspect * ms:g} "
            f"cm around, n_r = {n_r}) solved with `{DECAY[1][1]}` and with `{DECAY[0][1]}` (the same mesh), "
            f"{len(b['k'])} samples 1 s apart from t = 2 s, read every 0.25 cm; the effect is their difference:\n\n"
            + "\n".join(rows) + "\n\n![decay](../figures/window_decay.png)\n")
    return text, out


def report() -> None:
    sys.path.insert(0, str(HERE))
    from report import machine, write_part

    ref = np.load(OUT / "ref.npz")
    results = {}
    lines = ["| model | mesh | dofs | samples x sensors | solve (s, median) | peak memory (GB) | Lame rel L2 | Lame peak "
             "| max abs(dr_inner) (cm) | the section at the same n_r, n_z = 400, there |", "|---|---|---|---|---|---|---|---|---|---|"]
    for tag, n_r, n_z, deg in SECTIONS[1:]:
        if not (OUT / f"{tag}.npz").exists():
            continue
        run = np.load(OUT / f"{tag}.npz")
        e = errors(ref, run)
        results[tag] = {**e, "solve_s": float(np.median(run["times"])), "dofs": int(run["dofs"])}
        lines.append(f"| section | n_r = {n_r}, n_z = {n_z} ({50 / n_z:g} cm along z), u_s P{deg} | {int(run['dofs'])} "
                     f"| {e['samples']} x {e['sensors']} | {np.median(run['times']):.2f} | {float(run['rss_gb']):.2f} "
                     f"| {100 * e['lame']:.2f} % | {100 * e['lame_peak']:.2f} % | {e['r_inner']:.1e} | |")
    for tag, _, ms, n_r, aspect, z_a, z_b in WINDOWS:
        if not (OUT / f"{tag}.npz").exists():
            continue
        run = np.load(OUT / f"{tag}.npz")
        e = errors(ref, run)
        warm = float(np.median(run["times"][1:])) if len(run["times"]) > 1 else float(run["times"][0])
        twin = OUT / f"s{n_r}-400.npz"  # the section at the window's n_r and axial size
        same = errors(ref, np.load(twin), like=run)["lame"] if twin.exists() else np.nan
        results[tag] = {**e, "solve_s": warm, "dofs": int(run["dofs"]), "section_same_lame": same}
        spacing = DT_SAMPLE * LONGER.get(tag, (0, 1))[1]
        how = f"{SOLVER_KW.get(tag, {}).get('strategy', 'krylov')} re-solves {spacing:g} s apart"
        element = "Q2 hexahedra" if CELLS.get(tag) == "hexahedron" else "P2 tetrahedra"
        lines.append(f"| window [{z_a:g}, {z_b:g}] cm + section n_r = 4 | layered {element}, {ms:g} cm along z, "
                     f"{aspect * ms:g} cm around, n_r = {n_r} ({int(run['cells'])} cells); {how} | {int(run['dofs'])} "
                     f"| {e['samples']} x {e['sensors']} | {warm:.1f} (first {run['times'][0]:.0f}) "
                     f"| {float(run['rss_gb']):.2f} | {100 * e['lame']:.2f} % | {100 * e['lame_peak']:.2f} % "
                     f"| {e['r_inner']:.1e} | {100 * same:.2f} % |")
    decay_text, results["decay"] = decay()
    (OUT / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    text = f"""# The real slow wave replayed: axial resolution, u_s's space and the 3-D window

Generated by `benchmarks/mech_window.py` ({machine()}). {__doc__.split(chr(10) + chr(10))[2]}

{chr(10).join(lines)}

{decay_text}
{READING}
"""
    write_part("mechanics_window", text)


READING = """**Reading the table.**

* *The section's Lame reading is limited by the axial size of the wall's cells, not by how u_s reaches them.* At
  n_r = 4 it is 24.5 % off at 0.5 cm along z, 10.6 % at 0.25 cm and 3.9 % at 0.125 cm (the default). Giving the
  0.5 cm section u_s in P2 or P3 (gamma at the quadrature points from it) leaves 24.1 %: dropped. It moves r_inner
  (1.7e-2 -> 6.8e-3 cm), which the catheter reads, but not the hoop stress.
* *The 3-D window* (the patch's neighbourhood in 3-D, the section's displacement on its end faces, the rest of the
  tube the section's) follows the section's wall motion at 0.125 cm along z (r_inner within 6e-4 to 8e-4 cm, the
  section n_r = 4's own error over the tube 8.6e-4 cm). Its Lame reading is set by the layers through the wall:
  at two layers it is 12-13 % off whether the cells are 0.5 or 0.25 cm around (the section at two layers: 3.5-3.7 %
  at the same sensors and samples; tetrahedra split from prisms resolve the through-wall stress less well than the
  section's cells), at four layers 6.2 % over 12 samples across 5.5 s (the section at four layers there: 4.5 %),
  at six layers 3.76 % and at eight 3.46 % (both 1 cm around: the cells around the tube matter less than the
  layers). So the window at 0.125 cm along z, 1 cm around and n_r = 6 meets issue 20's 5 % on the healthy tube
  (Lame peak 5.6 %), at 0.19 M dofs, 4.9 GB and ~23 s a warm solve; n_r = 8 gains 0.3 points for 1.6x the time.
  The window now matches the section at its own resolution (the section at 0.125 cm along z, at the same sensors
  and samples: 3.90 % at n_r = 6, 3.65 % at n_r = 8), so what is left is the axial size: the section at n_r = 8
  goes from 3.65 % (0.125 cm along z) to 0.8 % (0.0625 cm). That lever doubles the window's dofs again.
* *Hexahedra* (Q2/Q1 from the recombined extrusion, n_r = 2, 0.5 cm around): 13.4 % off in Lame against 12.3 % for
  the tetrahedra of the same layers, at 26.8 s a warm solve against 8.3 s (2.6 GB): dropped.
* *The decay* (the figure): the stiff patch's effect on the hoop stress and the Lame reading falls to 5 % of its
  peak within 0.75 cm of the patch's axial edge and to 1 % within 2.0-2.5 cm: St Venant's decay, a window of the
  patch's length plus 2.5 cm on each side (11 cm for r_max = 3) holds the stress reading to 1 %. Its effect on
  r_inner does not decay that way: 30 % at the edge, 5 % at 3 cm, then a plateau of 2-3 % of its peak (1-2e-4 cm)
  to the window's ends, where the patch-free section's ends force it to zero. That is a change of the whole tube's
  radius that the one-way window cannot carry: the section outside does not see the patch (a two-way window, the
  window's end tractions fed back to the section, would).
* *Cost:* a warm solve of the 8 cm window at 0.125 cm, n_r = 4, is 15-21 s here (0.26 M dofs, 6.1 GB; the first,
  with four factorisations, 3 min). On consecutive solves 0.1 s apart the default re-solve ('krylov': Newton's
  Jacobian assembled, GMRES on the first solve's LU) never re-factorises in 11 solves (3-4 Newton iterations
  each); 'chord' (the lagged LU as the Jacobian) re-factorises on every solve (its residual contracts by less than
  0.5) and takes 44-54 s: dropped for the window. Both read the same (5.66 %). 60 s of a scene at H = 0.05 s is
  1200 solves, ~5-6 h: the 30-minute target of issue 20 is missed by ~10x on this lever alone.
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split(chr(10))[0])
    ap.add_argument("--only", choices=["record", "sections", "windows", "decay", "report"], default=None)
    ap.add_argument("--steps", type=int, default=3, help="window solves (from t = 2 s, every 0.1 s)")
    ap.add_argument("--stride", type=int, default=1, help="the window solves' spacing in samples of 0.1 s")
    ap.add_argument("--decay-steps", type=int, default=6, help="the decay windows' solves (from t = 2 s, every 1 s)")
    ap.add_argument("--tags", nargs="+", help="run only these variants (tags of SECTIONS, WINDOWS, DECAY)")
    ap.add_argument("--variant", nargs="+", help=argparse.SUPPRESS)  # one variant, in its own process
    args = ap.parse_args(argv)
    if args.variant:
        kind, tag = args.variant[:2]
        if kind == "section":
            run_section(tag, *(int(v) for v in args.variant[2:5]))
        else:
            scene, ms, n_r, aspect, z_a, z_b = args.variant[2:8]
            run_window(tag, scene, float(ms), int(n_r), float(aspect), float(z_a), float(z_b), args.steps, args.stride)
        return
    me = [sys.executable, __file__]
    if args.only in (None, "record"):
        record()
    if args.only in (None, "sections"):
        for tag, *v in SECTIONS:
            if args.tags and tag not in args.tags:
                continue
            subprocess.run(me + ["--variant", "section", tag, *map(str, v)], check=True)
    if args.only in (None, "windows"):
        for tag, *v in WINDOWS:
            if args.tags and tag not in args.tags:
                continue
            steps, stride = LONGER.get(tag, (args.steps, 1))
            subprocess.run(me + ["--steps", str(steps), "--stride", str(stride), "--variant", "window", tag, *map(str, v)],
                           check=True)
    if args.only in (None, "decay"):
        for tag, *v in DECAY:
            if args.tags and tag not in args.tags:
                continue
            subprocess.run(me + ["--steps", str(args.decay_steps), "--variant", "window", tag, *map(str, v)], check=True)
    if args.only in (None, "report"):
        report()


if __name__ == "__main__":
    main()
