"""Why `conductivity_low`'s Lame reading rises near its patch (issue 20): the two EP patch scenes' window EPs
replayed through the same window mechanics, quasi-static, at three window meshes and two EP meshes.

    python benchmarks/ep_patch_stress.py                  # run each level (its own process), report
    python benchmarks/ep_patch_stress.py --only report    # the doc part from the stored outputs

The twin's 60 s runs (benchmarks/patch_twin.py) read 0.78 kPa near `conductivity_low`'s patch against 0.47 for
`conductivity`'s (sensor 18, z = 24.3 cm), with the same inward motion of the wall there. The two scenes have the
same mechanics (mu_p = 2 mu) and differ only in the patch's conductivity (D^p = 0.01 D against 0.1 D), so the
difference is the EP field's. Here both EPs (benchmarks/ep_window.py's level h0.125: the half window, margin 2.5
cm, each from its own cached 550 s warm-up at dt = 0.1 s) drive one mechanics each, on the same window mesh and
section; the section reads the axial (healthy) wave in both, so only the window's u_s differs. Samples every 0.5 s
(the default mesh over one 10 s period, the finer meshes over the reading's peak). Mechanics levels (all P2/P1,
half window, margin 2.5 cm, 6 tetrahedral layers through the wall, 0.125 cm along z): the patch scenes' default
(cells 8x longer around the tube than along it: 1 cm around), and 4x and 2x (0.5 and 0.25 cm around). Three more
levels: `conductivity_low`'s EP on 6 and 8 layers through the wall and on 0.0625 cm cells (ep_window.py's
`conductivity_low-h0.125-nr6`, `-h0.125-nr8` and `-h0.0625`, each its own warm-up) on the default mechanics: the EP
mesh's share in the patch's lag. And on the default level `contractility` (conductivity_low's EP, the patch's
contractility halved: other mechanics).

Readings at the window's sensors: the Lame reading p_sensor, the ring-mean inner radius, and around each ring the
inner wall's circumferential stress sigma_c and u_s at its 32 points (colontwin.manometry.sensors.RingSensors).
Output: benchmarks/ep_patch_stress_outputs/<level>-<scene>.npz; the doc part docs/benchmarks/ep_patch_stress.md.
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "ep_patch_stress_outputs"
SCENES = ("conductivity", "conductivity_low")
MARGIN = 2.5
PERIOD, PEAK = np.arange(555.0, 565.01, 0.5), np.arange(561.0, 564.51, 0.5)  # sample times (s of EP time)
#: aspect 2: matfree's Krylov solve diverges from rest; MUMPS with its workspace at its estimate + 40 %
_MUMPS = {"solver": "default", "petsc_options": {"mat_mumps_icntl_14": 40}}
#: level -> the mechanics window's aspect (cells around over along: 8 is 1 cm around), the sample times, the EP
#: level (benchmarks/ep_window.py's; each scene's own warm-up), the mechanics solver, the scenes run
LEVELS = {"aspect8": {"aspect": 8.0, "times": PERIOD, "ep": "h0.125", "solver": {"solver": "matfree"},
                     "scenes": (*SCENES, "contractility")},
          "aspect4": {"aspect": 4.0, "times": PEAK, "ep": "h0.125", "solver": {"solver": "matfree"}, "scenes": SCENES},
          "aspect2": {"aspect": 2.0, "times": PEAK, "ep": "h0.125", "solver": _MUMPS, "scenes": SCENES},
          **{f"aspect8-ep-{ep}": {"aspect": 8.0, "times": PERIOD, "ep": ep, "solver": {"solver": "matfree"},
                                  "scenes": ("conductivity_low",)} for ep in ("h0.125-nr6", "h0.125-nr8", "h0.0625")}}
#: what each level's map is compared with: the finest mechanics mesh, or (an EP level) the default on the default EP
AGAINST = {"aspect8": "aspect2", "aspect4": "aspect2", **{lv: "aspect8" for lv in LEVELS if "-ep-" in lv},
           "aspect8-ep-h0.125-nr6": "aspect8-ep-h0.125-nr8"}
MESH = {"mesh_size": 0.125, "n_r": 6, "cell": "tetrahedron", "mirror": True}
log = logging.getLogger("ep_patch_stress")


def run(level: str, scene_name: str) -> None:
    """One scene's EP through one mechanics level: benchmarks/ep_patch_stress_outputs/<level>-<scene>.npz."""
    import dolfinx_solver  # noqa: F401

    from ep_window import window_ep

    from colontwin import scenes
    from colontwin.manometry import sensor_z
    from colontwin.mechanics.window import SectionWindow
    from colontwin.sampling import sampler_for

    lv = LEVELS[level]
    solver = dict(lv["solver"])
    scene = scenes.load(scene_name, {"mechanics": {"solver": solver.pop("solver")}})
    assert all(scenes.load(s).mechanics_params() == scenes.load(SCENES[0]).mechanics_params() for s in SCENES)
    patch = scene.patch_spec()
    ep, window = window_ep(scene, lv["ep"])
    assert window == (patch.center_z - patch.r_max - MARGIN, patch.center_z + patch.r_max + MARGIN)  # the mechanics'
    z_s = sensor_z(50.0)
    sw = SectionWindow(scene.mechanics_params(), patch, window=window, sensor_z=z_s, aspect=lv["aspect"], **MESH,
                       **solver)
    rings = sw.sensors.window
    ring_u_s = sampler_for(ep.window.V, rings.X_in + np.array([0.0, 0.0, sw.z_a - ep.z_a]), sw.mirror_normal)
    u_s_window = ep.sampler(sw.x_window)
    out = {k: [] for k in ("p_sensor", "r_inner", "sigma_ring", "u_s_ring", "solve_s")}
    for t in lv["times"]:
        ep.advance(t)
        values = u_s_window(ep.window.u_s)
        t0 = time.perf_counter()
        sw.solve(ep.u_s_axial, lambda x, v=values: v)
        m = sw.measure()
        out["solve_s"].append(time.perf_counter() - t0)
        out["p_sensor"].append(m["p_sensor"])
        out["r_inner"].append(m["r_inner"])
        out["sigma_ring"].append(rings.sigma_c_samples())
        out["u_s_ring"].append(ring_u_s(ep.window.u_s))
        log.info("%s %s: t = %.1f s: %.1f s", level, scene_name, t, out["solve_s"][-1])
    OUT.mkdir(exist_ok=True)
    np.savez(OUT / f"{level}-{scene_name}.npz", t=lv["times"], z=z_s, inside=sw.inside, aspect=lv["aspect"],
             dofs=sw.window.model.V_u.dofmap.index_map.size_global * 3,
             theta=np.linspace(0.0, 2.0 * np.pi, rings.X_in.shape[1], endpoint=False),
             **{f"{scene_name}_{k}": np.array(v) for k, v in out.items()})
    sw.close()
    ep.close()


def _peak(d, s: str, near: np.ndarray) -> tuple[float, int, int]:
    """The largest |p_sensor| over the samples (the first of the default level: from rest) and the sensors ``near``:
    (kPa, sample, sensor)."""
    a = np.abs(d[f"{s}_p_sensor"])[:, near]
    k, j = np.unravel_index(np.argmax(a), a.shape)
    return float(a[k, j]), int(k), int(np.flatnonzero(near)[j])


def _against(d, base, name: str, s: str = "conductivity_low") -> str:
    """rel L2 of ``d``'s Lame map from ``base``'s over the window's sensors at the samples both have."""
    if base is None or d is base:
        return "-"
    ta, tb = np.round(d["t"], 6), np.round(base["t"], 6)
    w = d["inside"].astype(bool)
    a, b = d[f"{s}_p_sensor"][np.isin(ta, tb)][:, w], base[f"{s}_p_sensor"][np.isin(tb, ta)][:, w]
    return f"{np.linalg.norm(a - b) / np.linalg.norm(b):.1%} ({name})"


def report() -> str:
    from report import machine, write_part

    from colontwin import scenes

    patch = scenes.load(SCENES[0]).patch_spec()
    data = {}
    for lv, spec in LEVELS.items():
        files = [OUT / f"{lv}-{s}.npz" for s in spec["scenes"]]
        if all(f.exists() for f in files):
            data[lv] = {k: v for f in files for k, v in np.load(f).items()}
    if not data:
        return ""
    rows = ["| level: window (cells around / along), EP | dofs | Lame peak near the patch: conductivity (kPa) "
            "| conductivity_low (kPa) | ratio | contractility (kPa) | conductivity_low's: sensor z (cm), time (s) "
            "| inner radius there: conductivity_low, conductivity (cm) | sigma_c around that ring, conductivity_low: "
            "min, max (kPa) | conductivity_low's Lame map: against (rel L2, the window's sensors, the common samples) "
            "| mechanics per solve (s) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for lv, d in data.items():
        near = np.abs(d["z"] - patch.center_z) <= patch.r_max
        p = {s: _peak(d, s, near) for s in LEVELS[lv]["scenes"]}
        _, k, j = p["conductivity_low"]
        i = int(np.flatnonzero(np.flatnonzero(d["inside"]) == j)[0])  # the sensor's ring among the window's
        sig = d["conductivity_low_sigma_ring"][k, i]
        r_in = ", ".join(f"{d[f'{s}_r_inner'][k, j]:.4f}" for s in SCENES[::-1] if s in p)
        cond, contr = (f"{p[s][0]:.3f}" if s in p else "-" for s in ("conductivity", "contractility"))
        ratio = f"{p['conductivity_low'][0] / p['conductivity'][0]:.3f}" if "conductivity" in p else "-"
        rows.append(f"| {lv}: {d['aspect']:g}, {LEVELS[lv]['ep']} | {int(d['dofs'])} | {cond} | {p['conductivity_low'][0]:.3f} "
                    f"| {ratio} | {contr} | {d['z'][j]:.2f}, {d['t'][k]:.1f} | {r_in} | {sig.min():.2f}, {sig.max():.2f} "
                    f"| {_against(d, data.get(AGAINST.get(lv, '')), AGAINST.get(lv, ''))} | "
                    f"{np.median(np.concatenate([d[f'{s}_solve_s'][1:] for s in p])):.1f} |")
    meshes = {lv: d for lv, d in data.items() if LEVELS[lv]["ep"] == "h0.125"}
    text = f"""# Why conductivity_low's Lame reading rises (`benchmarks/ep_patch_stress.py`)

Generated by `benchmarks/ep_patch_stress.py` ({machine()}). {(chr(10) * 2).join(__doc__.split(chr(10) + chr(10))[2:4]).strip()}

{chr(10).join(rows)}

{figure(meshes, patch) if meshes else ''}

{READING}
"""
    write_part("ep_patch_stress", text)
    return text


def figure(data: dict, patch) -> str:
    """docs/figures/ep_patch_stress.png: around the ring of conductivity_low's Lame peak, sigma_c and u_s of both EPs
    at each mesh, and the Lame reading there over time (the default mesh); returns the figure's Markdown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from report import figure_path

    fig, (a, b, c) = plt.subplots(1, 3, figsize=(14, 4))
    for n, (lv, d) in enumerate(data.items()):
        near = np.abs(d["z"] - patch.center_z) <= patch.r_max
        _, k, j = _peak(d, "conductivity_low", near)
        i = int(np.flatnonzero(np.flatnonzero(d["inside"]) == j)[0])
        deg = np.degrees(d["theta"])
        deg = np.where(deg > 180.0, deg - 360.0, deg)
        order = np.argsort(deg)
        for s, style in zip(SCENES, ("--", "-")):
            a.plot(deg[order], d[f"{s}_sigma_ring"][k, i][order], style, color=f"C{n}", label=f"{s}, {lv}")
            if n == 0:
                b.plot(deg[order], d[f"{s}_u_s_ring"][k, i][order], style, color="k", label=s)
                c.plot(d["t"][1:], d[f"{s}_p_sensor"][1:, j], style, color="k", label=s)
        if n == 0:
            title = f"z = {d['z'][j]:.2f} cm, t = {d['t'][k]:.1f} s"
    a.axvspan(-np.degrees(patch.r_min / 2.5), np.degrees(patch.r_min / 2.5), color="0.9")
    b.axvspan(-np.degrees(patch.r_min / 2.5), np.degrees(patch.r_min / 2.5), color="0.9", label="the patch")
    a.set(xlabel="angle from the patch centre (degrees)", ylabel="sigma_c at the inner wall (kPa)", title=title)
    b.set(xlabel="angle from the patch centre (degrees)", ylabel="u_s at the inner wall", title=title)
    c.set(xlabel="EP time (s)", ylabel="Lame reading p_sensor (kPa)", title=f"the sensor at z = {d['z'][j]:.2f} cm, aspect 8")
    for ax in (a, b, c):
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(figure_path("ep_patch_stress.png"), dpi=110)
    return "![sigma_c and u_s around the ring](../figures/ep_patch_stress.png)"


READING = """**Reading.**

* *The rise reproduces.* The replay reads conductivity_low's Lame peak near the patch 1.65x conductivity's (0.635
  against 0.385 kPa, at the sensor z = 25.69 cm; the twin at H = 0.1 s: 0.78 against 0.47 at z = 24.3 cm, 1.66x;
  the replay's 0.5 s samples catch less of the peak). The inner radius there is the same to 0.003 cm.
* *Its cause: the patch's depth activates after the tissue over it.* At the peak (t = 563.5 s), conductivity_low's
  inner wall over the patch is at -6.2 to -7.9 kPa of hoop stress across the patch's whole width, the host's at
  -0.3 to -1.6 kPa; conductivity's stays within -0.6 to +0.7 kPa (the figure). u_s at that inner wall is 0.24-0.32
  over the patch against the host's 0.85. In the EP record (docs/benchmarks/ep_window.md, z = 25.75 cm, t = 563.0
  s), u_s at mid-patch depth is 0.19-0.24 under 0.71-0.76 at mid-rim (the host tissue over the patch);
  conductivity's 0.34-0.52 under 0.46-0.62. Over the patch centre the wave reaches mid-patch 0.84 s and mid-rim 0.20
  s after the axial wave (conductivity: 0.56 s and 0.44 s): with D^p = 0.01 D the patch's depth lags the tissue above
  it by 0.64 s, with 0.1 D by 0.12 s. For that half second the wall over the patch is activated in its outer part and
  not at its inner surface, and the inner surface is compressed. The ring mean reads it as a peak of its own, 0.5-1
  s after the host's (the right panel), where conductivity's lag hides inside the host's transient.
* *Not an edge artefact.* The compression is a plateau over the patch, not a spike at its edge, and it is resolved:
  cells of 0.5 and 0.25 cm around the tube (the default 1 cm) read 0.661 and 0.644 kPa (1.4 % from the finest at the
  default), conductivity 0.381 at both; the map near the patch is 7.1 % (default) and 3.7 % (0.5 cm) off the finest.
* *The patch's own contraction is half of it.* Halving the patch's contractility (`contractility`, the same EP)
  reads 0.509 kPa: half the rise above conductivity's (0.12 of 0.25 kPa), as in the twin (Lame peak ratio 1.31
  against 1.78). So the compression comes with the patch's own active strain, through its thickness, not only with
  the host's pull.
* *The EP's layers through the wall are the larger lever.* With 6 and 8 EP layers (4 by default) the patch's lag
  at mid-patch over the centre is 0.94 and 0.95 s (0.84 s on 4, ep_window.md) and the peak reads 0.604 and 0.597
  kPa (-4.9 % and -6.0 %: converging, 1.2 % between 6 and 8). The Lame map near the patch moves 30.6 % from 4 to 8
  layers, mostly in timing, and 5.1 % from 6 to 8. The EP's cells along and around (0.0625 cm against 0.125) move
  the peak 0.3 % and the map 1.5 %. So the largest error left in this reading is the window EP's 4 layers (the
  scenes' default, `[ep] window_layers`): 31 % of the map near the patch, 6 % of its peak; 6 layers would bring it
  to ~5 % with 1.4x the window EP's nodes (7 node layers against 5; the stored EP step times ran under different
  loads and give no ratio), a small share of a twin step, which the mechanics dominates (~7 s). Not changed here:
  each scene's default needs its own 550 s warm-up at dt = 0.025 s on 6 layers first.
* *Against the paper.* Appendix E: no significant difference between D^p = 0.1 D and 0.01 D. Our catheter agrees
  (peak ratio 1.029 against 1.025); our Lame reading does not, and the difference is the model's (a resolved
  response to a resolved lag), not the discretisation's. Nothing tuned."""


def main(argv=None) -> None:
    sys.path.insert(0, str(HERE))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["run", "report"])
    ap.add_argument("--variant", nargs=2, metavar=("LEVEL", "SCENE"), help="one run in this process")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    if a.variant:
        return run(*a.variant)
    if a.only in (None, "run"):
        for lv, spec in LEVELS.items():
            for s in spec["scenes"]:
                if not (OUT / f"{lv}-{s}.npz").exists():
                    subprocess.run([sys.executable, __file__, "--variant", lv, s], check=True)
    if a.only in (None, "report"):
        log.info("%s", report())


if __name__ == "__main__":
    main()
