"""The paper's scenes side by side: HRM maps and pressures near the patch, quick preset, in one run.

    .venv/bin/python benchmarks/scenes_hrm.py [--t-end 12] [--H 0.8] [--scenes healthy,stiff_patch,...]

Each scene runs through the in-process loop (``colontwin.coupling.run_scene(driver='direct')``, the same numbers as the FMI master to round-off,
see tests/test_coupled.py) after the cached 550 s EP warm-up. Writes ``docs/figures/scenes_hrm.png`` and the section
``docs/benchmarks/scenes.md``; the raw outputs go to ``out/bench_scenes/<scene>/``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from report import write_part

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ("healthy_3d,stiff_patch,stiff_patch_r2,soft_patch,soft_patch_r2,conductivity,contractility,non_cellularized,"
           "combined")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=12.0)
    ap.add_argument("--H", type=float, default=0.8)
    ap.add_argument("--scenes", default=DEFAULT)
    ap.add_argument("--from-out", action="store_true",
                    help="do not run: re-render the figure and table from out/bench_scenes/<scene>/ of an earlier run")
    args = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from colontwin import scenes
    from colontwin.coupling import run_scene
    from colontwin.manometry.hrm import hrm_colormap

    names = args.scenes.split(",")
    rows, maps, refs, ref_of = [], {}, {}, {}
    shape_keys = ("r_min", "r_max", "thickness", "center_z", "center_angle")

    def run_or_load(label: str, scene):
        """Run ``scene`` into out/bench_scenes/<label> (or, with --from-out, read it when present)."""
        out = ROOT / "out" / "bench_scenes" / label
        if args.from_out and (out / "summary.json").exists():
            s = json.loads((out / "summary.json").read_text())
            wall = float(s["wall_s"])
        else:
            t0 = time.perf_counter()
            s = run_scene(scene, out, preset="quick", driver="direct", progress=False)
            wall = time.perf_counter() - t0
        data = np.loadtxt(out / "hrm.csv", delimiter=",", skiprows=1, ndmin=2)
        return s, wall, data[:, 0], np.array(s["sensor_z_cm"]), data[:, 1:]

    def reference(scene):
        """The healthy map on the same mesh (same patch shape, patch disabled): label and (t, z, p)."""
        spec = scene.patch_spec()
        shape = {k: getattr(spec, k) for k in shape_keys}
        base = scenes.load("healthy_3d").patch_spec()
        label = "healthy" if all(getattr(base, k) == v for k, v in shape.items()) else (
            "healthy_" + "_".join(f"{k}{v:g}" for k, v in shape.items() if getattr(base, k) != v))
        if label not in refs:
            if label in maps:
                refs[label] = maps[label]
            else:
                h = scenes.load("healthy_3d", {"geometry": shape, "run": {"t_end": args.t_end, "H": args.H}})
                _, wall, t, z, p = run_or_load(label, h)
                print(f"[scenes] reference {label}: {wall:.0f} s", flush=True)
                refs[label] = (t, z, p)
        return label, refs[label]

    for name in names:
        scene = scenes.load(name, {"run": {"t_end": args.t_end, "H": args.H}})
        s, wall, t, z, p = run_or_load(name, scene)
        maps[name] = (t, z, p)
        if name == "healthy_3d":  # the healthy tube on the patch scenes' 3-D mesh
            refs["healthy"] = maps[name]
        c = scene.patch_spec().center_z
        near = np.abs(z - c) <= scene.patch_spec().r_max + 1.0
        label, ref = reference(scene)
        ref_of[name] = (label, ref)
        d = np.abs(p - ref[2]) if ref[2].shape == p.shape else np.full(p.shape, np.nan)
        rows.append((name, p.max(), p.min(), p[:, near].max(), p[:, near].min(), p[:, ~near].min(), wall,
                     s["steps"].get("mechanics_solves", 0), s["steps"].get("newton_iterations", 0),
                     float(d.max()), float(d[:, ~near].max()), label))
        print(f"[scenes] {name}: {wall:.0f} s, p in [{p.min():.3f}, {p.max():.3f}] kPa", flush=True)

    n = len(names)
    rows_fig = 2
    fig, axes = plt.subplots(rows_fig, n, figsize=(2.6 * n + 1, 4.0 * rows_fig), sharex=True, sharey=True,
                             constrained_layout=True, squeeze=False)
    vmin = min(m[2].min() for m in maps.values())
    vmax = max(m[2].max() for m in maps.values())
    dmax = max((float(np.abs(maps[n][2] - ref_of[n][1][2]).max()) for n in names
                if maps[n][2].shape == ref_of[n][1][2].shape), default=0.0) or 1e-6
    for j, name in enumerate(names):
        t, z, p = maps[name]
        im = axes[0, j].pcolormesh(t, z, p.T, cmap=hrm_colormap(), vmin=vmin, vmax=vmax, shading="gouraud")
        axes[0, j].set_title(name.replace("_", " "), fontsize=9)
        label, ref = ref_of[name]
        if p.shape == ref[2].shape:
            imd = axes[1, j].pcolormesh(t, z, (p - ref[2]).T, cmap="RdBu_r", vmin=-dmax, vmax=dmax,
                                        shading="gouraud")
            axes[1, j].set_title("- " + label.replace("_", " "), fontsize=8)
        axes[-1, j].set_xlabel("t (s)")
    axes[0, 0].invert_yaxis()
    for i in range(rows_fig):
        axes[i, 0].set_ylabel("z (cm), proximal at the top")
    fig.colorbar(im, ax=axes[0, :], label="p_i (kPa)", shrink=0.9)
    fig.colorbar(imd, ax=axes[1, :], label="p_i - p_i,healthy on the same mesh (kPa)", shrink=0.9)
    fig_path = ROOT / "docs" / "figures" / "scenes_hrm.png"
    fig.savefig(fig_path, dpi=110)

    lines = ["## The paper's scenes (HRM, quick preset)", "",
             f"`benchmarks/scenes_hrm.py --t-end {args.t_end:g} --H {args.H:g}`: each scene after the cached 550 s "
             "EP warm-up, P2/P1 mechanics, in-process loop (identical to the FMI master). Machine: 2 cores (shared "
             f"with other jobs during some runs, so wall times are indicative), {platform.python_implementation()} {platform.python_version()}. "
             "'near patch' = sensors within r_max + 1 cm of the patch centre.", "",
             "![HRM maps of the scenes and their difference to the healthy map](../figures/scenes_hrm.png)", "",
             "| scene | p max (kPa) | p min (kPa) | near patch max | near patch min | elsewhere min | "
             "max abs(p - p_healthy) | same, away from the patch | healthy reference | wall (s) | solves | Newton its |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r[0]} | {r[1]:.3f} | {r[2]:.3f} | {r[3]:.3f} | {r[4]:.3f} | {r[5]:.3f} | {r[9]:.3f} | "
                     f"{r[10]:.4f} | {r[11]} | {r[6]:.0f} | {r[7]} | {r[8]} |")
    lines += ["", "Where each scene departs most from the healthy map on its own mesh (sensor z, time, p - p_healthy):",
              ""]
    for name in names:
        t, z, p = maps[name]
        label, ref = ref_of[name]
        if name == label or p.shape != ref[2].shape:
            continue
        d = p - ref[2]
        k, j = np.unravel_index(np.argmax(np.abs(d)), d.shape)
        lines.append(f"* {name}: {d[k, j]:+.3f} kPa at z = {z[j]:.1f} cm, t = {t[k]:.1f} s "
                     f"({label} there: {ref[2][k, j]:+.3f} kPa).")
    lines += ["", "Reading: the patch sits at z = 25 cm (sensors 18-19). Only the scenes that change the EP "
              "(conductivity, contractility, non_cellularized, combined: D^p = 0.1 or 0.01 D) change the map "
              "away from the patch, because the slow wave is delayed or blocked there and arrives later "
              "distally; the purely mechanical scenes (stiff, soft) change p_i only at the patch sensors, with "
              "opposite signs for a stiffer and a softer patch. The *_r2 scenes (r_max = 2 cm) run on their own mesh and are "
              "compared with a healthy run on that mesh (on the quick preset, changing the mesh alone moves "
              "p_i by about 0.05 kPa, as much as the patch does); comparing each with its r_max = 3 cm "
              "partner is the paper's patch-size study: both sizes give patch effects of similar size and the same "
              "sign, as the paper finds (motility ruled by the patch material, not its size). Absolute levels "
              "are below the paper's (see docs/model.md, Manometry)."]
    write_part("scenes", "\n".join(lines))
    (ROOT / "out" / "bench_scenes" / "table.json").write_text(json.dumps(rows, indent=1, default=float))
    print(f"[scenes] wrote {fig_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
