"""The patch scenes run through the twin (the FMI master, `colontwin run`) on their default model, the 3-D window,
beside their healthy run: the paper's patch studies as the twin reports them (issue 20, item 5). The mechanical
patches run on the axial EP; the scenes whose patch changes the EP (`non_cellularized`, `conductivity`, ...) on the
window EP (the axial EP and a 3-D EP from the window to the tube's distal end, docs/benchmarks/ep_window.md).

    python benchmarks/patch_twin.py                  # run each scene (its own process, one at a time), report
    python benchmarks/patch_twin.py --only report    # the doc part from the stored outputs
    python benchmarks/patch_twin.py --t-end 60 --scenes stiff_patch   # 60 s (labelled ",t60"; --H too: ",H0.05")

Each run is `colontwin run SCENE --preset quick --t-end T --H H` (the FMUs, the axial EP after the cached 550 s
warm-up, the window at its default level, the one-way lumen); the healthy run of a patch scene is `healthy_window`
(the same tube, window and settings, the patch's material and EP the host's). `--preset` only carries the
displacement field (the axial EP and the window do not read it). With one-way coupling, the wall is quasi-static
in the EP's u_s, so H samples the Lame map and does not change it; the catheter reading depends on H through the
lumen's wall rate (the healthy front: 8 % at H = 0.1 s, 2.6 % at 0.05 s, docs/benchmarks.md). The patch effect of
each reading: `colontwin compare` (colontwin.manometry.metrics.patch_effect) of the scene against its healthy run
(the first row, the start-up step, dropped). Outputs: benchmarks/patch_twin_outputs/<scene>/ (the run folders) and
compare-<reading>/; the doc part docs/benchmarks/patch_twin.md and its figure.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "patch_twin_outputs"
HEALTHY = "healthy_window"
R_INNER = 2.5  # cm: the rest inner radius of every preset (colontwin.geometry.build_colon's default)
#: the scenes with their healthy run's overrides, and what the paper states for each (Figs 6, 8)
SCENES = {"stiff_patch": ((), "p: ~5 -> > 7 kPa over the patch (Fig. 6)"),
          "soft_patch": ((), "p: ~5 -> < 3 kPa over the patch (Fig. 8)"),
          "stiff_patch_r2": (("geometry.r_max=2",), "p: ~5 -> > 7 kPa over the patch (Fig. 6)"),
          "soft_patch_r2": (("geometry.r_max=2",), "p: ~5 -> < 3 kPa over the patch (Fig. 8)"),
          "non_cellularized": ((), "p as the stiff patch's (Fig. 6); the wave slowed and reduced over the patch, "
                               "wavebreaks, a gap in the p_i traces (Fig. NonDiffReact)"),
          "conductivity": ((), "p as the stiff patch's (Fig. 6); the CV lower across the patch; a p_i gap more "
                           "pronounced than the stiff patch's, the surrounding contraction delayed (Fig. 11)"),
          "conductivity_low": ((), "no significant difference from D^p = 0.1 D (Appendix E)"),
          "contractility": ((), "p varies significantly against Fig. 6; 0.4 cm displacement around the patch; a p_i "
                            "gap more pronounced than Fig. 11's (Fig. NonDiffContra)"),
          "combined": ((), "the effects of the non-cellularized patch and of the halved contractility together "
                       "(Fig. NonDiffReactContracdis)")}
#: stored runs of an earlier configuration of a scene, reported beside it: label -> (scene, series suffix, what
#: differs)
_U_MEAN = ("before the section read the ring mean of gamma: gamma of the window EP's cross-section mean of u_s "
           "(docs/benchmarks/section_input.md)")
VARIANTS = {"non_cellularized,t60,distal0": ("non_cellularized", ",t60", "before the window EP reached the tube's "
                                             "end: window_distal = 0, the section on the axial wave"),
            "non_cellularized,t60,u-mean": ("non_cellularized", ",t60", _U_MEAN),
            "conductivity,t60,u-mean": ("conductivity", ",t60", _U_MEAN),
            "combined,t60,u-mean": ("combined", ",t60", _U_MEAN)}


#: the runs' series: (t_end s, H s); a series other than the first is labelled by its settings (",t60" ...)
SERIES = ((20.0, 0.1), (60.0, 0.1))


def _suffix(t_end: float, H: float) -> str:
    return "" if (t_end, H) == SERIES[0] else f",t{t_end:g}" + ("" if H == SERIES[0][1] else f",H{H:g}")


def _healthy_label(sets: tuple[str, ...], suffix: str = "") -> str:
    return HEALTHY + "".join(f",{s.split('.')[-1]}" for s in sets) + suffix


def _completed(folder: Path) -> bool:
    summary = folder / "summary.json"
    return summary.exists() and json.loads(summary.read_text()).get("status") == "completed"


def run(label: str, scene: str, sets: tuple[str, ...], t_end: float, H: float) -> None:
    out = OUT / label
    if _completed(out):
        return
    cmd = [str(ROOT / ".venv" / "bin" / "colontwin"), "run", scene, "--preset", "quick", "--t-end", f"{t_end:g}",
           "--H", f"{H:g}", "--out", str(out), "--no-progress", *[a for s in sets for a in ("--set", s)]]
    OUT.mkdir(exist_ok=True)
    with open(OUT / f"{label}.log", "w") as log:
        subprocess.run(cmd, check=True, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)


def _radius_drop(folder: Path, centre: float, r_max: float) -> float:
    """The largest inward displacement (cm) of the inner wall over the sensors within the patch's axial extent."""
    data = np.loadtxt(folder / "radii.csv", delimiter=",", skiprows=1, ndmin=2)
    summary = json.loads((folder / "summary.json").read_text())
    z = np.array(summary["sensor_z_cm"])
    near = np.abs(z - centre) <= r_max
    r_inner = data[1:, 1:1 + z.size]  # the first row (t = H, the start-up step) dropped, as compare does
    return float(R_INNER - r_inner[:, near].min())


def report() -> None:
    from report import machine, write_part

    from colontwin.compare import compare_runs

    rows = ["| scene | healthy run | rows (t s) | wall (s) | mechanics per step (s, solver, window) | Lame peak ratio "
            "| Lame gap (kPa) | catheter peak ratio | catheter gap (kPa) | inner wall's largest inward displacement near "
            "the patch (cm): healthy -> patch | Lame events' velocity (cm/s): healthy -> patch | the paper |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    figures, ratios = [], {}
    runs = [(sets, paper, suffix, scene + suffix) for series in SERIES for scene, (sets, paper) in SCENES.items()
            for suffix in (_suffix(*series),)]
    runs += [(SCENES[scene][0], f"({why})", suffix, label) for label, (scene, suffix, why) in VARIANTS.items()]
    for sets, paper, suffix, label in runs:
        healthy = _healthy_label(sets, suffix)
        if not all(_completed(OUT / x) for x in (label, healthy)):
            continue
        res = {}
        for reading in ("lame", "catheter"):
            res[reading] = compare_runs([str(OUT / healthy), str(OUT / label)], reading, OUT / f"compare-{label}-{reading}")
        s = json.loads((OUT / label / "summary.json").read_text())
        steps = max(1, int(s["steps"]["mechanics_solves"]))
        eff = {k: v["runs"][1]["patch_effect"] for k, v in res.items()}
        ratios[label] = eff["lame"]["peak_ratio"]
        cv = [res["lame"]["runs"][i]["metrics"].get("velocity_cm_s") for i in (0, 1)]
        patch = res["lame"]["runs"][1]["patch"]
        drops = [_radius_drop(OUT / x, patch["center_z"], patch["r_max"]) for x in (healthy, label)]
        t = res["lame"]["t_range_s"]
        window = "half" if s["configuration"].get("window_mirror") else "whole"
        rows.append(f"| {label} | {healthy} | {res['lame']['runs'][1]['rows']} ({t[0]:g}-{t[1]:g}) | {s['wall_s']:.0f} "
                    f"| {s['timings']['mechanics_s'] / steps:.1f} ({s['mechanics']['solver']}, {window}) "
                    f"| {eff['lame']['peak_ratio']:.3f} "
                    f"| {eff['lame']['gap_depth_kPa']:.4f} | {eff['catheter']['peak_ratio']:.3f} "
                    f"| {eff['catheter']['gap_depth_kPa']:.4f} | {drops[0]:.4f} -> {drops[1]:.4f} "
                    f"| {_num(cv[0])} -> {_num(cv[1])} | {paper} |")
        fig = ROOT / "docs" / "figures" / f"patch_twin_{label.replace(',', '_')}.png"
        shutil.copy2(OUT / f"compare-{label}-lame" / "compare.png", fig)
        figures.append(f"![{label} against {healthy}, Lame reading](../figures/{fig.name})")
    if len(rows) == 2:
        return
    size = "; ".join(f"{k}: peak ratio {ratios[k]:.3f} at r_max 3, {ratios[k + '_r2']:.3f} at r_max 2, the patch's "
                     f"effect changed by {abs(ratios[k + '_r2'] - ratios[k]) / abs(ratios[k] - 1):.0%}"
                     for k in ("stiff_patch", "soft_patch") if k in ratios and k + "_r2" in ratios) or "no r_max = 2 run"
    long = "; ".join(f"{k}: {ratios[k + ',t60']:.3f} over 60 s on the half window against {ratios[k]:.3f} over 20 s on "
                     f"the whole one, the patch's effect changed by {abs(ratios[k + ',t60'] - ratios[k]) / abs(ratios[k] - 1):.0%}"
                     for k in SCENES if k in ratios and k + ",t60" in ratios) or "no 60 s run"
    text = f"""# The patch scenes through the twin (the 3-D window)

Generated by `benchmarks/patch_twin.py` ({machine()}). {__doc__.split(chr(10) + chr(10))[2]}

{chr(10).join(rows)}

Peak ratio: the largest rise above baseline at the sensors within the patch's axial extent over the healthy run's;
gap: the largest drop of that amplitude within 2 r_max of the patch centre (negative: a rise), both
`colontwin compare`'s (compare-<scene>-<reading>/compare.json); velocity: the mean fitted velocity of the events
`colontwin compare` classes as propagating in the Lame map (1-3 per run here, most events are 'other': no CV
measurement; the EP's CV is the healthy one's by construction for the mechanical patches; non_cellularized's wave over the
patch: docs/benchmarks/ep_window.md).
Mechanics per step: the run's mechanics time over its solves (the window and the section) with its solver
(`default` and `matfree` reach the same iterates to rounding, docs/benchmarks/window_solvers.md) and its window
(`whole`, or `half`: `window_mirror`, the patch scenes' default since, 2.6x faster a step in one series there, the
same problem on half the dofs: its readings differ from the whole window's by the mesh, within 5 % of the patch
reference, docs/benchmarks/patch_window.md); the runs were made two or three side by side on the 2 cores, so the
times compare the load as much as the solvers. The rows labelled `,t60` are 60 s runs (600 steps at H = 0.1 s),
each pair side by side; the first rows 20 s.

{chr(10).join(figures)}

**Reading the table.** The four patches stiff_patch ... soft_patch_r2 are mechanical (cellularized): the EP and its
conduction velocity are the healthy one's (the axial EP); the Lame events' velocity moves only because the patch
reshapes the map near it. The EP patches (`non_cellularized`, `conductivity`, `conductivity_low`, `contractility`,
`combined`) run on the window EP to the tube's distal end: the patch delays the wave over it and in its wake
(docs/benchmarks/ep_window.md), which changes the Lame map along the whole distal tube (below), and the Lame gap near
the patch of non_cellularized, combined and conductivity is the delayed contraction beside it. Their patch effects
near the patch carry mesh errors larger than most of the effects: non_cellularized's reference
(docs/benchmarks/ep_window.md, `benchmarks/non_cellularized_reference.py`) has its default 17.5 % off in the
patch's effect on the Lame map (2.65 % in the map, 0.73 % in the catheter), and the window EP's 4 layers move that
effect 35.5 % and its peak ratio from 0.85 to 1.03 on 6 layers; conductivity_low's map near the patch moves 31 %
from 4 to 8 EP layers (docs/benchmarks/ep_patch_stress.md). Their section reads the
ring mean of gamma of the window EP (docs/benchmarks/section_input.md); the rows `,u-mean` read gamma of its
cross-section mean of u_s, the rule before, which left the wall past the mechanics' window 14 % off in gamma on
non_cellularized's wake. `conductivity` (D^p = 0.1 D) at 60 s on the new rule: Lame peak ratio 1.056 (the same on the
earlier rule, `conductivity,t60,u-mean`) against the stiff patch's 1.184 at the same stiffness, a Lame gap of 0.12 kPa
(0.13 before) where the stiff patch has none, catheter peak ratio 1.025 (1.037 before); the rule moved its distal Lame
map by 13 % and the map near the patch by 0.4 % (below). The paper: no significant change of p against the stiff
patch, and a p_i gap more pronounced than the stiff patch's "because the contraction of the tissue surrounding the
patch is delayed" (Fig. 11): the gap agrees, the p comparison is not the same reading (the paper's p is the mechanics'
hydrostatic pressure over the patch). `conductivity_low` (D^p = 0.01 D, the host's reaction) at 60 s: Lame peak ratio
1.777 and no Lame gap (a rise of 0.36 kPa), catheter peak ratio 1.029, the inner wall's largest inward displacement
near the patch 0.605 cm (conductivity 0.608). The paper (Appendix E): no significant difference from D^p = 0.1 D. The
catheter agrees (1.029 against 1.025, below its H error); the Lame reading near the patch does not (1.78 against 1.06:
the largest Lame amplitude near the patch, 0.78 kPa, is above the healthy tube's largest anywhere, 0.63, in every 10 s
of the record). The two EPs have the same peaks and durations in the patch but not the same timing
(docs/benchmarks/ep_window.md, the wave across each EP patch: peak u_s 0.88 and 0.89, delay over the centre +0.20 and
+0.44 s; conductivity_low's u_s 10.9 % off conductivity's at the probes, 26 % at the patch's depth on its centre line,
where its wave takes 1 s from the patch's proximal edge to the next station against 0.5 s); at the sensor of the
largest amplitude (z = 24.3 cm, 20-30 s of radii.csv and hrm_lame.csv) the inner wall moves inward as far as
conductivity's (0.591 against 0.593 cm) while the Lame reading is 0.78 against 0.44 kPa, and it peaks at the wall's
largest contraction (22.7 s), where conductivity's and the healthy run's peak 1.1 s before it: the same ring-mean
motion under a larger ring-mean hoop stress. Its cause, from both EPs replayed through the same window mechanics
(docs/benchmarks/ep_patch_stress.md): the patch's depth activates 0.64 s after the host tissue over it (0.1 D: 0.12
s), and for that time the inner wall over the patch's whole width is compressed (-6 to -8 kPa of hoop stress against
the host's -0.3 to -1.6), which the ring mean reads as a peak of its own after the host's. Not an edge artefact: the
compression is a plateau, and cells of 0.5 and 0.25 cm around the tube move the peak 1.4-4 %; 6 EP layers through
the wall move it 4.9 % (the map 26 %, in timing). So the disagreement with Appendix E is the model's, not the
mesh's. `contractility`
(conductivity_low's EP and the patch's contractility halved) at 60 s: Lame peak ratio 1.305 (1.333 over the 20 s run)
and no Lame gap (a rise of 0.14 kPa), catheter peak ratio 1.043, the inner wall's largest inward displacement near the
patch 0.587 cm against the healthy 0.618: halving the patch's contraction takes about half of conductivity_low's rise
away. The paper: p varies significantly against Fig. 6, 0.4 cm displacement around the patch, a p_i gap more
pronounced than Fig. 11's (Fig. NonDiffContra): ours has a large change of the Lame peak but no gap, and 0.03 cm less
inward displacement near the patch.
`combined` (non_cellularized's EP and the patch's contractility halved) at 60 s is non_cellularized's map with a
local change: its Lame map is 5.3 % off non_cellularized's near the patch (its patch-effect map 10 %), 0.0 % distally
and proximally, and the catheter map 0.9 %; Lame peak ratio 0.949 against 0.952, the inner wall's largest inward
displacement near the patch 0.537 against 0.544 cm. The non-cellularized patch barely activates (its inner layer
peaks at u_s = 0.27, below V_th = 0.5), so halving its contractility has little to act on; the paper shows the two
effects "together" (Fig. NonDiffReactContracdis), and ours is dominated by the EP's.
The Lame reading over the patch is where a stiff patch shows (its wall carries more of the hoop load); the
catheter reads the lumen's pressure, set by the ring-mean inner radius, which a patch covering a third of the
circumference barely changes. The paper's figures show the mechanics' hydrostatic pressure p over the patch (~5 ->
> 7 kPa stiff, ~5 -> < 3 kPa soft); docs/benchmarks/patch_window.md reads p at the patch's centre on the same
window (x1.28 stiff, x0.45 soft, at ~10x lower magnitudes: the documented Lame-peak gap, not tuned).
*60 s.* The Lame peak ratios of the 60 s runs: {long}. The 60 s runs differ from the 20 s ones twice: the record
(three periods of the slow wave against one) and the window (half against whole). Over the first 20 s of both
({_half_vs_whole()}) the half window's Lame map is within 0.4 % of the whole one's and its patch-effect map within
3-4 % (the patch front: 3.1 % and 4.8 % against the reference, docs/benchmarks/patch_window.md), while the peak
ratio, a maximum over a few events above a detected baseline, can move by more (the stiff patch's): that metric
varies more between the two windows than the maps do. Both readings keep the direction and about the size the front gives
(x1.18 and x0.86 on its samples).
*Patch size.* The paper (its paragraph 'The role of patch geometry and stiffness') finds that the patch size (r_max 2 or
3 cm) does not alter the motility, which the material rules. Ours, in the Lame reading ({size}): the
size moves the effect in the material's direction by a part of it, the material sets it. The
catheter reading's effect, at most 1.5 %, is larger for r_max = 2 through the twin; the patch front's replay on the
window's samples did not show that for the soft pair (docs/benchmarks/patch_window.md: 0.987 / 1.010 at r_max 2,
0.992 / 1.012 at r_max 3). Not investigated; both are below the catheter's H error on the healthy front (8 % at
H = 0.1 s).
"""
    zones = _zones()
    if zones:
        text += ("\n*Where the EP patches change the maps* (the 60 s runs on the window EP; a run not completed over its "
                 "streamed rows, resumable with `colontwin run --resume benchmarks/patch_twin_outputs/<label>`): relative "
                 "L2 of the map over the common rows by sensor zone: " + zones + ".\n")
    write_part("patch_twin", text)


def _half_vs_whole() -> str:
    """The 60 s half-window runs' first 20 s against the 20 s whole-window runs (the start-up row dropped): relative
    L2 of the Lame map and of the patch's effect map (scene - healthy), and compare's peak ratio of both."""
    from colontwin.compare import compare_runs

    def lame(label: str) -> np.ndarray:
        a = np.loadtxt(OUT / label / "hrm_lame.csv", delimiter=",", skiprows=1, ndmin=2)
        return a[a[:, 0] <= SERIES[0][0] + 1e-9][1:, 1:]

    rel = lambda a, b: np.linalg.norm(a - b) / np.linalg.norm(b)  # noqa: E731
    parts = []
    for scene, (sets, _) in SCENES.items():
        labels = (_healthy_label(sets), scene, _healthy_label(sets, ",t60"), f"{scene},t60")
        if not all(_completed(OUT / x) for x in labels):
            continue
        hw, pw, hh, ph = (lame(x) for x in labels)
        n = min(len(hw), len(hh))
        first = OUT / f"compare-{scene},t60-first20"
        trunc = []
        for label in labels[2:]:  # the 60 s runs cut to the first series' t_end, for compare's peak ratio
            d = first / label
            d.mkdir(parents=True, exist_ok=True)
            shutil.copy2(OUT / label / "summary.json", d / "summary.json")
            for name in ("hrm.csv", "hrm_lame.csv", "radii.csv"):
                a = np.loadtxt(OUT / label / name, delimiter=",", skiprows=1, ndmin=2)
                head = (OUT / label / name).read_text().splitlines()[0]
                np.savetxt(d / name, a[a[:, 0] <= SERIES[0][0] + 1e-9], delimiter=",", header=head, comments="",
                           fmt="%.6g")
            trunc.append(str(d))
        peak = compare_runs(trunc, "lame", first / "lame")["runs"][1]["patch_effect"]["peak_ratio"]
        whole = json.loads((OUT / f"compare-{scene}-lame" / "compare.json").read_text())["runs"][1]["patch_effect"]
        parts.append(f"{scene}: Lame map {rel(ph[:n], pw[:n]):.2%} apart, patch-effect map {rel(ph[:n] - hh[:n], pw[:n] - hw[:n]):.1%}, "
                     f"peak ratio {peak:.3f} half against {whole['peak_ratio']:.3f} whole")
    return "; ".join(parts) or "no pair of both series"


def _zones() -> str:
    """Where the 60 s runs on the window EP change the maps (completed or not: over their streamed rows, the start-up
    row dropped): per reading the relative L2 difference of the map from the healthy run's, and from a stored
    variant's, over the rows both have, at the sensors near the patch (within r_max), distal and proximal to the
    mechanics' window (2.5 cm margin)."""
    def rows(label: str, name: str) -> np.ndarray:
        return np.loadtxt(OUT / label / name, delimiter=",", skiprows=1, ndmin=2)[1:, 1:]

    rel = lambda a, b: np.linalg.norm(a - b) / np.linalg.norm(b)  # noqa: E731
    parts = []
    for scene, (sets, _) in SCENES.items():
        label, healthy = scene + ",t60", _healthy_label(sets, ",t60")
        if not (OUT / label / "hrm_lame.csv").exists() or not _completed(OUT / healthy):
            continue
        if json.loads((OUT / label / "summary.json").read_text())["configuration"].get("ep_preset") != "window":
            continue
        done = "" if _completed(OUT / label) else ", not completed"
        from colontwin import scenes

        sc = scenes.load(scene)
        z = np.array(json.loads((OUT / healthy / "summary.json").read_text())["sensor_z_cm"])
        c, r, m = sc.patch_spec().center_z, sc.patch_spec().r_max, float(sc.mechanics.window_margin)
        zones = {"near": np.abs(z - c) <= r, "distal": z > c + r + m, "proximal": z < c - r - m}
        others = [(healthy, "healthy")] + [(v, "variant " + v + ("" if _completed(OUT / v) else ", not completed"))
                                           for v, (sc, sfx, _) in VARIANTS.items()
                                           if sc == scene and sfx == ",t60" and (OUT / v / "hrm_lame.csv").exists()]
        for reading, name in (("Lame", "hrm_lame.csv"), ("catheter", "hrm.csv")):
            own = rows(label, name)
            for other, what in others:
                ref = rows(other, name)
                n = min(len(own), len(ref))
                cells = ", ".join(f"{k} {rel(own[:n, m], ref[:n, m]):.1%}" for k, m in zones.items())
                parts.append(f"{label} ({n} rows{done}, {reading}) against {what}: {cells}")
    return "; ".join(parts)


def _num(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.2f}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split(chr(10))[0])
    ap.add_argument("--only", choices=["runs", "report"], default=None)
    ap.add_argument("--scenes", nargs="+", default=["stiff_patch", "soft_patch"])
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--H", type=float, default=0.1)
    args = ap.parse_args(argv)
    if args.only in (None, "runs"):
        suffix = _suffix(args.t_end, args.H)
        for scene in args.scenes:
            sets = SCENES[scene][0]
            run(_healthy_label(sets, suffix), HEALTHY, sets, args.t_end, args.H)
            run(scene + suffix, scene, (), args.t_end, args.H)
    if args.only in (None, "report"):
        sys.path.insert(0, str(HERE))
        report()


if __name__ == "__main__":
    main()
