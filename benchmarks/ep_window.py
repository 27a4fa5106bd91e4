"""The EP around a non-cellularized patch on the 3-D window EP (colontwin.ep.window.WindowEP; issue 20): its mesh
convergence, the window's margin, and what the patch does to the slow wave.

    python benchmarks/ep_window.py                 # run every level (its own process each), report
    python benchmarks/ep_window.py --only report   # the doc part from the stored outputs

The scene: `non_cellularized` (D^p = 0.01 D, reaction x 1e-3 in the patch, r_max 3, r_min 2, 0.3 cm of the 0.5 cm
wall) at dt = 0.1 s (the distal-margin level at the scene's 0.025 s: compared at the common record times, where the
axial EP's own dt difference is 0.8 %, docs/benchmarks/ep.md), on the half window of the patch's mirror plane. Each level: both EPs from rest
for the paper's 550 s warm-up (the window with the axial state in its end zones), then 20 s recorded every
0.1 s at fixed probes: rings of angles 0 .. 180 degrees (0: through the patch centre) at the z of 37 stations over
the patch and its margin, at mid-patch depth (r_i + 0.15 cm) and mid-rim (r_i + 0.4 cm, the host tissue outside
the patch's 0.3 cm). Readings:

* each level's rel L2 difference of u_s at the probes from the finest level (the window mesh's error);
* the margin: the same mesh with the window 2.5 cm longer at each end (the error of cutting the patch's effect off
  at the window's ends), 7.5 cm longer at its distal end only, and reaching the tube's distal end (`[ep]
  window_distal`'s default: no distal cut, the tube's own no-flux end), with mid-rim stations in the patch's wake;
  and the window reaching the tube's end against the same 2.5 cm longer proximally (its remaining cut);
* the time per EP step (each level in its own process beside one to three other jobs on the 2 cores: compare it
  only roughly);
* the patch's effect on the wave: u_s inside the patch (its peak), the delay of the wave's arrival (upward
  crossing of u_s = 0.5) at mid-rim over the patch centre against the axial EP at the same z, and the wave's
  velocity along the patch's centre line at mid-rim over its proximal half;
* the same three for the other EP patch scenes' patches (`conductivity`: D^p = 0.1 D, `conductivity_low`: 0.01 D,
  both with the host's reaction) on the level h0.125 (labels `<scene>-h0.125`), each from its own warm-up.

Outputs: benchmarks/ep_window_outputs/<level>.npz, the doc part docs/benchmarks/ep_window.md (with the section
of benchmarks/non_cellularized_window.py when its output exists).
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
OUT = HERE / "ep_window_outputs"
SCENE = "non_cellularized"
#: level -> (mesh_size cm, n_r, margin cm past the patch's axial edges: one value or (proximal, distal))
LEVELS = {"h0.25": (0.25, 4, 2.5), "h0.125": (0.125, 4, 2.5), "h0.125-nr6": (0.125, 6, 2.5), "h0.125-nr8": (0.125, 8, 2.5),
          "h0.0625": (0.0625, 4, 2.5), "h0.125-m5": (0.125, 4, 5.0), "h0.125-d10": (0.125, 4, (2.5, 10.0)),
          "h0.125-end": (0.125, 4, (2.5, 22.0)), "h0.125-end-p5": (0.125, 4, (5.0, 22.0))}
#: the wake: mid-rim stations on the patch's centre line and the far side (180 degrees) past its distal edge (cm)
WAKE = np.arange(0.0, 9.01, 1.0)
REFERENCE = "h0.0625"
#: the other EP patch scenes on the level h0.125 (the wave across each patch; contractility has conductivity_low's
#: EP, combined non_cellularized's): label -> (scene, level)
SCENE_LEVELS = {f"{sc}-h0.125": (sc, "h0.125") for sc in ("conductivity", "conductivity_low")}
#: conductivity_low's patch on finer EP meshes (its patch's lag behind the host drives its Lame reading,
#: benchmarks/ep_patch_stress.py): through the wall, and along and around
SCENE_LEVELS.update({f"conductivity_low-{lv}": ("conductivity_low", lv) for lv in ("h0.125-nr6", "h0.125-nr8", "h0.0625")})
#: each level's comparisons: (other level, what the difference measures)
COMPARE = {"h0.25": [("h0.0625", "mesh")], "h0.125": [("h0.0625", "mesh"), ("h0.125-nr8", "layers"),
                                                      ("h0.125-m5", "margin"), ("h0.125-d10", "distal margin"),
                                                      ("h0.125-end", "distal end")],
           "h0.125-nr6": [("h0.125-nr8", "layers")], "h0.125-end": [("h0.125-end-p5", "proximal margin")]}
#: the front's rows (what a run states): the levels with the default 2.5 cm proximal margin; a level reaching the
#: tube's distal end takes the mesh error of the level of its mesh (the probes lie in the same mesh over the patch)
FRONT_LEVELS = ("h0.25", "h0.125", "h0.125-end", "h0.0625")
#: the window EP's front a run states (colontwin.coupling.expected.ep_window_expected_error)
FRONT = HERE.parent / "src" / "colontwin" / "coupling" / "ep_window_front.json"
COVERS = ("u_s (rel L2) at the probes: mid-patch and mid-rim rings of 13 angles at 37 stations over the patch and 1.5 "
          "cm past it, 20 s every 0.1 s after the 550 s warm-up, dt = 0.1 s; 'mesh' against the finest level (0.0625 "
          "cm, 4 layers; a window to the tube's end: its mesh's level's), 'layers' against 6, 'margin', "
          "'distal_margin' and 'distal_end' against windows longer by 2.5 cm at both ends, by 7.5 cm distally and "
          "reaching the tube's distal end, 'proximal_margin' (a window to the tube's end) against one 2.5 cm longer "
          "proximally; not the EP's dt, the axial EP's cells, nor (a window short of the tube's end) the wake past it")
WARMUP, T_RECORD, EVERY = 550.0, 20.0, 1  # s; record every EVERY EP steps
DT = 0.1  # s: the EP step of the levels (h0.125-d10 ran at the scene's 0.025 s; compared at the common times)
ANGLES = np.radians(np.arange(0.0, 181.0, 15.0))
DEPTHS = {"patch": 0.15, "rim": 0.4}  # cm from r_i


def probes(patch, r_i: float) -> tuple[np.ndarray, np.ndarray]:
    """(z stations (cm), points (depth, z, angle, 3)) of the probe rings."""
    z = patch.center_z + np.linspace(-(patch.r_max + 1.5), patch.r_max + 1.5, 37)
    phi = np.radians(patch.center_angle) + ANGLES
    pts = np.array([[[(r_i + d) * np.cos(phi), (r_i + d) * np.sin(phi), np.full_like(phi, zz)] for zz in z]
                    for d in DEPTHS.values()])  # (depth, z, 3, angle)
    return z, np.moveaxis(pts, 2, -1)


def window_ep(sc, level: str):
    """Scene ``sc``'s window EP on ``level`` (LEVELS: its mesh size, layers and margins) after its WARMUP at DT (the
    cached state when one exists): (WindowEP, its window (z_a, z_b) in cm)."""
    from colontwin.ep.window import WindowEP

    h, n_r, margin = LEVELS[level]
    m_p, m_d = (margin, margin) if np.isscalar(margin) else margin
    patch = sc.patch_spec()
    window = (patch.center_z - patch.r_max - m_p, patch.center_z + patch.r_max + m_d)
    ep = WindowEP({**sc.ep.values, "dt": DT}, patch, window=window, mesh_size=h, n_r=n_r, mirror=True, warmup=WARMUP)
    return ep, window


def run(level: str) -> None:
    import dolfinx_solver  # noqa: F401

    from colontwin import scenes

    scene, base = SCENE_LEVELS.get(level, (SCENE, level))
    margin = LEVELS[base][2]
    m_d = margin if np.isscalar(margin) else margin[1]
    sc = scenes.load(scene)
    patch = sc.patch_spec()
    t0 = time.perf_counter()
    ep, _ = window_ep(sc, base)
    build = time.perf_counter() - t0
    z, pts = probes(patch, 2.5)
    sampler = ep.sampler(pts.reshape(-1, 3))
    z_wake = patch.center_z + patch.r_max + WAKE[WAKE < m_d - ep.overlap]
    r = 2.5 + DEPTHS["rim"]
    wake_pts = np.array([[s * r, 0.0, zz] for s in (1.0, -1.0) for zz in z_wake])  # angle 0, then 180 degrees
    wake_at = ep.sampler(wake_pts)
    rows, axial, times, wake, wake_axial = [], [], [], [], []
    steps = int(round(T_RECORD / ep.dt))
    t0 = time.perf_counter()
    for k in range(steps + 1):
        if k:
            ep.step()
        if k % EVERY == 0:
            times.append(ep.t)
            rows.append(sampler(ep.window.u_s).reshape(pts.shape[:-1]))
            axial.append(ep.u_s_axial(z))
            wake.append(wake_at(ep.window.u_s).reshape(2, -1))
            wake_axial.append(ep.u_s_axial(z_wake))
    step_s = (time.perf_counter() - t0) / steps
    OUT.mkdir(exist_ok=True)
    np.savez(OUT / f"{level}.npz", u_s=np.array(rows), axial=np.array(axial), t=np.array(times), z=z,
             wake=np.array(wake), wake_axial=np.array(wake_axial), z_wake=z_wake, dt=ep.dt,
             angles=ANGLES, depths=list(DEPTHS), nodes=ep.window.n_nodes, build_s=build, step_s=step_s,
             rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6)
    ep.close()


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _diff(d, o) -> float:
    """rel L2 of level ``d``'s u_s from level ``o``'s at the probes, at the record times both have (a level run at a
    finer dt records more)."""
    ta, tb = np.round(d["t"], 6), np.round(o["t"], 6)
    common = np.intersect1d(ta, tb)
    return _rel(d["u_s"][np.isin(ta, common)], o["u_s"][np.isin(tb, common)])


def _arrival(t: np.ndarray, u: np.ndarray, level: float = 0.5) -> np.ndarray:
    """The times (s) of the upward crossings of ``level`` of the series u(t), linear in between."""
    up = np.flatnonzero((u[:-1] < level) & (u[1:] >= level))
    return t[up] + (level - u[up]) / (u[up + 1] - u[up]) * (t[up + 1] - t[up])


def _delay(d, depth: int = 1) -> str:
    """The wave's delay at mid-rim (``depth`` 1; 0: mid-patch) over the patch centre (angle 0, the z station at the
    centre) against the axial."""
    t, k = d["t"], len(d["z"]) // 2
    tw, ta = _arrival(t, d["u_s"][:, depth, k, 0]), _arrival(t, d["axial"][:, k])
    if not tw.size or not ta.size:
        return "no crossing"
    return f"{tw[0] - ta[np.argmin(abs(ta - tw[0]))]:+.3f}"


def _cv(d, scene: str = SCENE) -> str:
    """The wave's velocity (cm/s) along the patch's centre line at mid-rim over its proximal half (from its edge to
    its centre: the least-squares slope of z against the first arrival at each station), against the axial wave's
    at the same stations: 'axial -> window'."""
    from colontwin import scenes

    patch = scenes.load(scene).patch_spec()
    t, z = d["t"], d["z"]
    idx = np.flatnonzero((z >= patch.center_z - patch.r_max) & (z <= patch.center_z))
    speeds = []
    for series in (d["axial"][:, idx].T, d["u_s"][:, 1, idx, 0].T):
        arrivals = [_arrival(t, u) for u in series]
        if not all(a.size for a in arrivals):
            return "no crossing"
        speeds.append(np.polyfit([a[0] for a in arrivals], z[idx], 1)[0])
    return f"{speeds[0]:.2f} -> {speeds[1]:.2f}"


def report() -> None:
    from report import machine, write_part

    data = {k: dict(np.load(OUT / f"{k}.npz")) for k in LEVELS if (OUT / f"{k}.npz").exists()}
    for d in data.values():  # the record's step (the levels stored before it was: the scene's dt then, 0.1 s)
        d.setdefault("dt", np.array(round(float(d["t"][1] - d["t"][0]), 6)))
    rows = ["| level | mesh size (cm) | layers | margin (cm) | EP dt (s) | window nodes | s per EP step | differs from | by (rel L2 "
            "of u_s at the probes) | what it measures | u_s peak in the patch (mid-patch, centre) | delay at mid-rim "
            "over the centre (s) | velocity over the patch's proximal half, mid-rim (cm/s): axial -> window |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for level, d in data.items():
        h, n_r, margin = LEVELS[level]
        margin = "/".join(f"{m:g}" for m in np.atleast_1d(margin))
        k = len(d["z"]) // 2
        peak = float(np.abs(d["u_s"][:, 0, k, 0]).max())
        cmp = [(o, what) for o, what in COMPARE.get(level, []) if o in data] or [(None, "")]
        for o, what in cmp:
            diff = f"{_diff(d, data[o]):.2%}" if o else "-"
            rows.append(f"| {level} | {h:g} | {n_r} | {margin} | {float(d['dt']):g} | {int(d['nodes'])} | {float(d['step_s']):.3f} | "
                        f"{o or '-'} | {diff} | {what or '-'} | {peak:.3f} | {_delay(d)} | {_cv(d)} |")
    ref = data.get(REFERENCE)
    effect = ""
    if ref is not None:
        u, a = ref["u_s"], ref["axial"]
        k = len(ref["z"]) // 2
        effect = (f"On {REFERENCE}, u_s in the patch (mid-patch depth, its centre) peaks at "
                  f"{np.abs(u[:, 0, k, 0]).max():.3f} against the axial wave's {np.abs(a[:, k]).max():.3f}; "
                  f"at mid-rim over the centre it peaks at {np.abs(u[:, 1, k, 0]).max():.3f}, and at the far side "
                  f"(180 degrees) the wave differs from the axial one by {_rel(u[:, 1, :, -1], a):.2%} (rel L2 over "
                  "the stations).")
    wake = ""
    longest = max((d for d in data.values() if "z_wake" in d and d["z_wake"].size),  # ties: the longest window
                  key=lambda d: (d["z_wake"].size, d["nodes"]), default=None)
    if longest is not None:
        c = longest["z_wake"][0]
        cells = [f"{zz - c:g} cm: {_rel(longest['wake'][:, 0, j], longest['wake_axial'][:, j]):.1%} "
                 f"({_rel(longest['wake'][:, 1, j], longest['wake_axial'][:, j]):.1%} on the far side)"
                 for j, zz in enumerate(longest["z_wake"])]
        wake = ("*The wake* (the longest window): u_s at mid-rim on the patch's centre line past its distal edge "
                "against the axial wave (rel L2 over the record), by the distance from the edge: " + "; ".join(cells) + ".")
    text = f"""# The EP around a non-cellularized patch: the window EP

Generated by `benchmarks/ep_window.py` ({machine()}). {(chr(10) * 2).join(__doc__.split(chr(10) + chr(10))[2:]).split('Outputs:')[0].strip()}

{chr(10).join(rows)}

{effect}

{wake}

{_scenes_table()}
"""
    if (OUT / "mechanics.npz").exists():  # benchmarks/non_cellularized_window.py: the mechanics it drives
        from non_cellularized_window import report as mechanics_report

        text += "\n" + mechanics_report()
    from non_cellularized_reference import report as reference_report

    text += "\n" + reference_report()
    write_part("ep_window", text)
    front = []  # what a run on the window EP states (colontwin.coupling.expected.ep_window_expected_error)
    sc = _scene()
    patch, margin_mech = sc.patch_spec(), float(sc.mechanics.window_margin)
    length = float(sc.geometry.get("length", 50.0))  # cm: the scene's tube (the geometry default 50 cm)
    for level in (k for k in FRONT_LEVELS if k in data):
        d = data[level]
        h, n_r, margin = LEVELS[level]
        m_p, m_d = (margin, margin) if np.isscalar(margin) else margin
        errors = {f"{what.replace(' ', '_')}_rel_l2": _diff(d, data[o])
                  for o, what in COMPARE.get(level, []) if o in data}
        same_mesh = next((k for k in FRONT_LEVELS if LEVELS[k][:2] == (h, n_r) and COMPARE.get(k)
                          and COMPARE[k][0][1] == "mesh"), None)
        if same_mesh not in (None, level) and same_mesh in data:  # the mesh's own levers (cells, layers)
            for o, what in COMPARE[same_mesh]:
                if what in ("mesh", "layers") and o in data:
                    errors.setdefault(f"{what}_rel_l2", _diff(data[same_mesh], data[o]))
        front.append({"level": level, "mesh_size": h, "layers": n_r, "margin_cm": [m_p, m_d],
                      "window_distal": round(m_d - margin_mech, 6),  # [ep] window_distal past the mechanics' window
                      "reaches_end": bool(patch.center_z + patch.r_max + m_d >= length - 1e-9), "nodes": int(d["nodes"]),
                      "step_s": float(d["step_s"]), **errors})
    FRONT.write_text(json.dumps({"scene": SCENE, "reference": REFERENCE, "rows": front, "covers": COVERS}, indent=1)
                     + "\n")


def _scenes_table() -> str:
    """The wave across each EP patch scene's patch on the level h0.125 (its own warm-up, dt 0.1 s)."""
    from colontwin import scenes

    cases = {SCENE: "h0.125", **{sc: label for label, (sc, base) in SCENE_LEVELS.items() if base == "h0.125"}}
    rows, ref = [], OUT / "conductivity-h0.125.npz"  # the others' u_s against D^p = 0.1 D's
    ref = dict(np.load(ref)) if ref.exists() else None
    for scene, label in cases.items():
        if not (OUT / f"{label}.npz").exists():
            continue
        d = dict(np.load(OUT / f"{label}.npz"))
        ep = scenes.load(scene).ep.values
        k = len(d["z"]) // 2
        factors = ", ".join(f"{key} {ep[key]:g}" for key in sorted(ep) if key.endswith("_patch_factor"))
        against = ("-" if ref is None or scene == "conductivity" else
                   f"{_rel(d['u_s'], ref['u_s']):.1%} ({_rel(d['u_s'][:, 0, :, 0], ref['u_s'][:, 0, :, 0]):.1%})")
        rows.append(f"| {scene} | {factors or '-'} | {np.abs(d['u_s'][:, 0, k, 0]).max():.3f} | "
                    f"{np.abs(d['u_s'][:, 1, k, 0]).max():.3f} | {_delay(d)} | {_cv(d, scene)} | {against} |")
    if len(rows) < 2:
        return ""
    return ("*The wave across each EP patch* (the level h0.125, each scene's patch EP from its own 550 s warm-up at dt "
            "= 0.1 s; `contractility` has `conductivity_low`'s EP and `combined` `non_cellularized`'s):\n\n"
            "| scene | the patch's EP | u_s peak in the patch (mid-patch, centre) | u_s peak at mid-rim over the centre "
            "| delay at mid-rim over the centre (s) | velocity over the patch's proximal half, mid-rim (cm/s): axial -> "
            "window | u_s against conductivity's (rel L2 at all probes; at the patch's depth on its centre line) |\n"
            "|---|---|---|---|---|---|---|\n" + "\n".join(rows) + _low_levels())


def _low_levels() -> str:
    """conductivity_low's patch EP on the finer meshes against h0.125 (its patch's lag: the delay at mid-patch
    depth over the centre)."""
    labels = [lb for lb, (sc, _) in SCENE_LEVELS.items() if sc == "conductivity_low"]
    data = {lb: dict(np.load(OUT / f"{lb}.npz")) for lb in labels if (OUT / f"{lb}.npz").exists()}
    base = data.get("conductivity_low-h0.125")
    if base is None or len(data) < 2:
        return ""
    rows = []
    for lb, d in data.items():
        diff = "-" if d is base else f"{_diff(base, d):.1%}"
        rows.append(f"| {SCENE_LEVELS[lb][1]} | {_delay(d, 0)} | {_delay(d)} | "
                    f"{np.abs(d['u_s'][:, 0, len(d['z']) // 2, 0]).max():.3f} | {diff} |")
    return ("\n\n*conductivity_low's patch on finer EP meshes* (each from its own 550 s warm-up, dt = 0.1 s; the "
            "patch's lag behind the host is what its Lame reading reads, docs/benchmarks/ep_patch_stress.md):\n\n"
            "| EP level | delay at mid-patch depth over the centre (s) | at mid-rim (s) | u_s peak in the patch | h0.125's "
            "u_s against it (rel L2 at the probes) |\n|---|---|---|---|---|\n" + "\n".join(rows))


def _scene():
    from colontwin import scenes

    return scenes.load(SCENE)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["run", "report", *LEVELS, *SCENE_LEVELS])
    a = ap.parse_args(argv)
    if a.only in LEVELS or a.only in SCENE_LEVELS:
        return run(a.only)
    if a.only in (None, "run"):
        for level in (*LEVELS, *SCENE_LEVELS):
            if not (OUT / f"{level}.npz").exists():
                subprocess.run([sys.executable, __file__, "--only", level], check=True)
    if a.only in (None, "report"):
        report()


if __name__ == "__main__":
    main()
