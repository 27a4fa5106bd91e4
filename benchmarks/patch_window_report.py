"""The report of benchmarks/patch_window.py: the readings of its stored runs (benchmarks/patch_outputs), the healthy
twins against the converged section, the patch front against each scene's reference (stored with provenance in
benchmarks/reference/<scene>_window), the figure, and the doc part docs/benchmarks/patch_window.md.

    python benchmarks/patch_window.py --only report
"""

from __future__ import annotations

import json

import numpy as np
from patch_window import HERE, LEVELS, MARGIN, OUT, REFERENCE_LEVEL, REFINED, SCENES, SECTION, SOLVER_KW, _name
from patch_window import __doc__ as RUNS_DOC


def _load(scene: str, level: str, healthy: bool = False):
    path = OUT / f"{_name(scene, level, healthy)}.npz"
    return np.load(path) if path.exists() else None


def _rel(a, b) -> float:
    """||a - b|| / ||b||."""
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


def catheter(run, scene: str) -> np.ndarray:
    """The one-way catheter reading (kPa, samples x 36 sensors) of a run's wall motion at the lumen stations: the
    scene's lumen replayed from the first sample's radii (cubic in time, 8 sub-steps a sample, BDF2); the first
    sample reads zero."""
    from colontwin import scenes
    from colontwin.lumen.replay import replay

    t, r = run["t"], run["r_profile"]
    lumen = {**scenes.load(scene).lumen.as_dict(), "n_profile": r.shape[1]}  # the stations the run recorded
    out = replay(t[1:], r[1:], r[0], lumen, t0=float(t[0]), refine=8,
                 interpolation="cubic", time_scheme="bdf2")
    return np.vstack([np.zeros((1, out["p_sensor"].shape[1])), out["p_sensor"]])


def metrics(scene: str, level: str) -> dict | None:
    from colontwin import scenes
    from colontwin.manometry import sensor_z
    from colontwin.manometry.lame import lame_pressure
    from colontwin.manometry.patch_effect import patch_effect

    run, ref = _load(scene, level), _load(scene, level, True)
    if run is None or ref is None:
        return None
    patch = scenes.load(scene).patch_spec()
    lame, lame_ref = (lame_pressure(x["sigma"], x["ri"], x["ro"]) for x in (run, ref))
    eff = patch_effect(sensor_z(50.0), lame, lame_ref, patch.center_z, patch.r_max)
    cath, cath_ref = catheter(run, scene), catheter(ref, scene)
    eff_c = patch_effect(sensor_z(50.0), cath, cath_ref, patch.center_z, patch.r_max)
    return {"lame": lame, "effect": lame - lame_ref, "peak_ratio": eff.peak_ratio, "gap_z": eff.z_gap_cm,
            "gap_depth": eff.depth_kPa, "catheter": cath, "catheter_effect": cath - cath_ref,
            "catheter_peak_ratio": eff_c.peak_ratio, "catheter_gap_depth": eff_c.depth_kPa, "lame_healthy": lame_ref,
            "p_t": run["p_centre"], "p_t_healthy": ref["p_centre"], "t": run["t"], "p_centre": float(run["p_centre"].max()),
            "p_centre_healthy": float(ref["p_centre"].max()), "u_centre": float(run["u_centre"].max()),
            "u_centre_healthy": float(ref["u_centre"].max()), "dr_inner": run["ri"] - ref["ri"],
            "solve_s": float(np.median(run["times"][1:])), "dofs": int(run["dofs"]), "cells": int(run["cells"]),
            "rss_gb": float(run["rss_gb"])}


def verification() -> list[str]:
    """Table rows: each level's healthy twin (the patch scenes' window, the patch off) against the converged section,
    in both readings (relative L2 over the samples x 36 sensors, and over the window's sensors alone) and r_inner."""
    from colontwin.manometry.lame import lame_pressure

    ref = np.load(OUT / f"{SECTION}.npz") if (OUT / f"{SECTION}.npz").exists() else None
    if ref is None:
        return []
    lame_ref, cath_ref = lame_pressure(ref["sigma"], ref["ri"], ref["ro"]), catheter(ref, next(iter(SCENES)))
    lines = ["| healthy twin (r_max) | level | Lame, all sensors | Lame, window's sensors | catheter | max abs(r_inner) diff "
             "at the lumen stations (cm) |", "|---|---|---|---|---|---|"]
    for r_max, scene in ((3, "stiff_patch"), (2, "stiff_patch_r2")):
        for level in LEVELS:
            run = _load(scene, level, True)
            if run is None:
                continue
            lame, w = lame_pressure(run["sigma"], run["ri"], run["ro"]), run["inside"].astype(bool)
            lines.append(f"| {r_max} cm | {level} | {100 * _rel(lame, lame_ref):.2f} % "
                         f"| {100 * _rel(lame[:, w], lame_ref[:, w]):.2f} % | {100 * _rel(catheter(run, scene), cath_ref):.2f} % "
                         f"| {np.abs(run['r_profile'] - ref['r_profile']).max():.1e} |")
    return lines


def store_reference(scene: str, ms: dict) -> None:
    """benchmarks/reference/<scene>_window/: the scene's finest run (REFERENCE_LEVEL) and its healthy twin as read
    (Lame and catheter, kPa, samples x 36 sensors, t in s), with provenance and its self-convergence."""
    from report import machine

    m = ms[REFERENCE_LEVEL]
    out = HERE / "reference" / f"{scene}_window"
    out.mkdir(parents=True, exist_ok=True)
    head = "t," + ",".join(f"p_{i + 1}" for i in range(m["lame"].shape[1]))
    readings = {"lame": m["lame"], "lame_healthy": m["lame_healthy"], "catheter": m["catheter"],
                "catheter_healthy": m["catheter"] - m["catheter_effect"]}
    for name, data in readings.items():
        np.savetxt(out / f"hrm_{name}.csv", np.column_stack([m["t"], data]), delimiter=",", header=head, comments="",
                   fmt="%.6g")
    coarser = {k: {"lame_map": _rel(ms[k]["lame"], m["lame"]), "patch_effect": _rel(ms[k]["effect"], m["effect"]),
                   "peak_ratio": ms[k]["peak_ratio"] - m["peak_ratio"]} for k in ms if REFERENCE_LEVEL in REFINED.get(k, [])}
    prov = {"scene": scene, "command": f"python benchmarks/patch_window.py --only runs --levels {REFERENCE_LEVEL} --scenes {scene}",
            "level": {REFERENCE_LEVEL: LEVELS[REFERENCE_LEVEL]}, "solver": SOLVER_KW.get(REFERENCE_LEVEL, {}),
            "window_margin_cm": MARGIN, "wave": "benchmarks/mech_window.py --only record", "t_s": m["t"].tolist(),
            "healthy_twin": "the same scene with patch_enabled = false on the same mesh",
            "readings": {"lame": "colontwin.manometry.lame at the 36 sensors (window rings inside, section outside)",
                         "catheter": "the one-way lumen replayed on the ring-mean inner radius (patch_window.catheter)"},
            "relative_l2_of_the_coarser_level": coarser, "dofs": m["dofs"], "warm_solve_s": m["solve_s"],
            "rss_gb": m["rss_gb"], "machine": machine()}
    (out / "provenance.json").write_text(json.dumps(prov, indent=1) + "\n")


def window_front(all_ms: dict) -> None:
    """src/colontwin/coupling/window_front.json: each scene's levels against its patch reference and each healthy
    twin against the converged section, by the twin's window parameters (what a run with ``[mechanics] model =
    'window'`` states as its expected error, colontwin.coupling.expected)."""
    from report import machine

    from colontwin.manometry.lame import lame_pressure

    rows = []
    for scene, ms in all_ms.items():
        ref = ms.get(REFERENCE_LEVEL)
        for level, m in ms.items():
            if ref is None or level == REFERENCE_LEVEL:
                continue
            p_ratio = m["p_centre"] / m["p_centre_healthy"] / (ref["p_centre"] / ref["p_centre_healthy"]) - 1
            rows.append({"scene": scene, "level": level, **_window_keys(level),
                         "lame_rel_l2": _rel(m["lame"], ref["lame"]), "catheter_rel_l2": _rel(m["catheter"], ref["catheter"]),
                         "patch_effect_rel_l2": _rel(m["effect"], ref["effect"]), "p_centre_ratio_rel": abs(p_ratio),
                         "warm_solve_s": m["solve_s"], "dofs": m["dofs"], "rss_gb": m["rss_gb"]})
    rows += _ep_patch_rows()
    section = np.load(OUT / f"{SECTION}.npz")
    lame_sec, cath_sec = lame_pressure(section["sigma"], section["ri"], section["ro"]), catheter(section, next(iter(SCENES)))
    healthy = []
    for scene in ("stiff_patch", "stiff_patch_r2"):
        for level in LEVELS:
            run = _load(scene, level, True)
            if run is not None:
                lame = lame_pressure(run["sigma"], run["ri"], run["ro"])
                healthy.append({"r_max": float(scene.endswith("_r2") and 2 or 3), "level": level, **_window_keys(level),
                                "lame_rel_l2": _rel(lame, lame_sec), "catheter_rel_l2": _rel(catheter(run, scene), cath_sec)})
    out = {"reference": f"benchmarks/reference/<scene>_window ({REFERENCE_LEVEL}: {LEVELS[REFERENCE_LEVEL]})",
           "healthy_reference": f"the converged (r, z) section (n_r = 16, 0.03 cm along z, patch_outputs/{SECTION}.npz)",
           "grid": f"{len(section['t'])} samples 0.5 s apart x 36 sensors (quasi-static, one-way)",
           "covers": "the window's mesh alone, and of it the axial cell size only: the reference refines the default "
                     "along z (0.0625 cm) and shares its 6 layers through the wall (8 layers move the default's Lame map "
                     "0.28 %, the patch effect 1.3-2.1 %) and its 1 cm around the tube (0.5 cm around moves the half "
                     "window's Lame map 0.86 %, the patch effect 3.6 %: stiff_patch, layers6-half-a4), the section "
                     "outside, the EP wave, the samples and the Newton tolerances; not H, the EP's time step, the "
                     "lumen's load or the start-up",
           "largest_error_left": "inside the window the axial and the circumferential cell size alike (3.1 % and 3.6 % "
                                 "of the patch effect); over all 36 sensors the section outside (the healthy twin "
                                 "against the converged section)",
           "generated_by": "python benchmarks/patch_window.py --only report", "machine": machine(),
           "rows": rows, "healthy": healthy}
    path = HERE.parent / "src" / "colontwin" / "coupling" / "window_front.json"
    path.write_text(json.dumps(out, indent=1) + "\n")


def _ep_patch_rows() -> list[dict]:
    """The EP patch scenes' rows: each stored reference of a scene outside SCENES (benchmarks/reference/<scene>_window,
    e.g. benchmarks/non_cellularized_reference.py's) with the differences from it of its levels on the scenes' EP
    (``twin_levels``: each one's window parameters)."""
    rows = []
    for path in sorted((HERE / "reference").glob("*_window/provenance.json")):
        prov = json.loads(path.read_text())
        if prov["scene"] in SCENES:
            continue
        for level, window in prov.get("twin_levels", {}).items():
            d = prov["relative_l2_against_the_reference"][level]
            rows.append({"scene": prov["scene"], "level": level, **window, "lame_rel_l2": d["lame_map"],
                         "catheter_rel_l2": d["catheter_map"], "patch_effect_rel_l2": d["patch_effect"],
                         "p_centre_ratio_rel": None,
                         "against": f"benchmarks/reference/{path.parent.name} ({prov['level']}: {prov['mechanics']}, "
                                    f"the EP {prov['ep']})",
                         "covers": f"the level {level} (the scene's window EP h0.125) against the reference over "
                                   f"{prov['samples']}, one-way: the EP's and the mechanics' meshes; not H, the EP's "
                                   f"time step, the lumen's load or the start-up; the reference does not refine "
                                   f"{prov.get('not_refined')}"})
    return rows


def _window_keys(level: str) -> dict:
    """The twin's [mechanics] window parameters of a benchmark level (the section: 4 cells through the wall)."""
    lv = LEVELS[level]
    return {"window_cells": lv["n_r"], "window_mesh_size": lv["mesh_size"], "window_aspect": lv["aspect"],
            "window_margin": MARGIN, "section_cells": 4, "cell": lv["cell"], "window_mirror": bool(lv.get("mirror", False))}


def figure(ms: dict) -> str:
    """docs/figures/patch_window.png: per scene ({scene: (level, metrics)}, its finest level), the Lame amplitude per sensor against its
    healthy twin's, and p at the patch centre over time; returns the figure's Markdown."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from report import figure_path

    from colontwin.manometry import sensor_z
    from colontwin.manometry.events import envelope

    z = sensor_z(50.0)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for scene, (level, m) in ms.items():
        line, = a.plot(z, envelope(m["lame"]), ".-", label=f"{scene} ({level})")
        b.plot(m["t"], m["p_t"], "-", color=line.get_color(), label=scene)
    any_level, any_m = next(iter(ms.values()))
    a.plot(z, envelope(any_m["lame_healthy"]), "k--", label=f"healthy ({any_level}, r_max 3 mesh)")
    b.plot(any_m["t"], any_m["p_t_healthy"], "k--", label="healthy")
    a.set(xlim=(15, 35), xlabel="sensor z (cm)", ylabel="Lame reading: rise above baseline (kPa)",
          title="the patch's imprint on the Lame reading")
    b.set(xlabel="t (s)", ylabel="hydrostatic p at the patch centre (kPa)", title="p at the patch (paper Figs 6, 8)")
    a.legend(fontsize=7)
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(figure_path("patch_window.png"), dpi=110)
    return "![patch window](../figures/patch_window.png)"


def report() -> None:
    from report import machine, write_part

    lines = ["| scene | level | window dofs | warm solve (s, median) | Lame peak ratio at the patch | Lame gap (kPa, at z cm) "
             "| catheter peak ratio | p at the patch centre, peak (kPa): healthy -> patch | abs(u) there, peak (cm) "
             "| the paper | against its refinements: Lame map, patch effect, p peak, peak ratio |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    results, finest = {}, {}
    front = ["| scene | level | warm solve (s) | Lame map | patch effect on it | p at the centre over healthy p |",
             "|---|---|---|---|---|---|"]
    all_ms = {}
    for scene, paper in SCENES.items():
        ms = {level: metrics(scene, level) for level in LEVELS}
        ms = all_ms[scene] = {k: v for k, v in ms.items() if v is not None}
        if REFERENCE_LEVEL in ms:
            store_reference(scene, ms)
            ref = ms[REFERENCE_LEVEL]
            front += [f"| {scene} | {k} | {m['solve_s']:.1f} | {100 * _rel(m['lame'], ref['lame']):.2f} % "
                      f"| {100 * _rel(m['effect'], ref['effect']):.1f} % "
                      f"| {100 * abs(m['p_centre'] / m['p_centre_healthy'] / (ref['p_centre'] / ref['p_centre_healthy']) - 1):.1f} % |"
                      for k, m in ms.items() if k != REFERENCE_LEVEL]
        for level, m in ms.items():
            finest[scene] = (level, m)
            conv = "; ".join(f"vs {k}: {100 * _rel(m['lame'], n['lame']):.2f} %, {100 * _rel(m['effect'], n['effect']):.1f} %, "
                             f"{100 * abs(m['p_centre'] / n['p_centre'] - 1):.2f} %, {m['peak_ratio'] - n['peak_ratio']:+.3f}"
                             for k, n in ((k, ms[k]) for k in REFINED.get(level, []) if k in ms))
            results[f"{scene}-{level}"] = {k: v for k, v in m.items() if not isinstance(v, np.ndarray)}
            lines.append(f"| {scene} | {level} | {m['dofs']} | {m['solve_s']:.1f} | {m['peak_ratio']:.3f} "
                         f"| {m['gap_depth']:.4f} at {m['gap_z']:.1f} | {m['catheter_peak_ratio']:.3f} "
                         f"| {m['p_centre_healthy']:.3f} -> {m['p_centre']:.3f} "
                         f"| {m['u_centre_healthy']:.4f} -> {m['u_centre']:.4f} | {paper} | {conv} |")
    (OUT / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    window_front(all_ms)
    levels = "; ".join(f"{k}: {v['mesh_size']:g} cm along z, {v['mesh_size'] * v['aspect']:g} cm around, n_r = "
                       f"{v['n_r']}, {'Q2/Q1 hexahedra' if v['cell'] == 'hexahedron' else 'P2/P1 tetrahedra'}"
                       for k, v in LEVELS.items())
    text = f"""# The mechanical patch scenes on the 3-D window

Generated by `benchmarks/patch_window.py` ({machine()}). {RUNS_DOC.split(chr(10) + chr(10))[2]}

Levels: {levels}. The section outside: n_r = 4, 0.125 cm along z. Peak ratio: the largest rise above baseline at
the sensors within the patch's axial extent over the healthy twin's (colontwin.manometry.patch_effect); gap: the
largest drop of that amplitude within 2 r_max of the patch centre. The catheter: the one-way lumen replayed on each
run's ring-mean inner radius (benchmarks' catheter replay, from the first sample). The self-convergence column: a
level's relative L2 difference from each of its refinements (one lever each) over the samples x 36 sensors (the Lame map, and the patch's
effect on it), of the peak p at the patch centre, and the peak ratio's difference. Results:
benchmarks/patch_outputs/results.json.

{chr(10).join(lines)}

**Verification on the healthy tube.** Each healthy twin against the converged section (n_r = 16, 0.03 cm along z,
benchmarks/patch_outputs/section-ref.npz) at the same samples; its catheter through the same replay:

{chr(10).join(verification())}

**The patch front.** Each level against the scene's patch reference (`{REFERENCE_LEVEL}`), relative L2 over the
samples x 36 sensors, and the patch's ratio of the peak p at its centre:

{chr(10).join(front)}

{figure(finest) if finest else ""}

{READING}
"""
    write_part("patch_window", text)


READING = """**Reading the tables.**

* *Verification on the healthy tube* (issue 20's 5 % in both readings): at `layers6` (n_r = 6, 1 cm around, 0.125 cm
  along z) the healthy twin is 3.1 % off the converged section in the Lame reading over the 36 sensors and 4.4 %
  (r_max 3) or 3.6 % (r_max 2) over the window's own sensors, 0.09 % in the catheter reading, r_inner within 8.4e-4
  cm: met. `fine` (n_r = 4, 0.5 cm around) is 7.6 % at the window's sensors, `coarse` (n_r = 2) 15-17 %. Twist is
  not read (the window's readings are the rings' hoop stress and radii).
* *What the reference shares with every level:* the wave (the EP), the Newton tolerances, the section outside the
  window (n_r = 4, 0.125 cm along z), and the 21 samples 0.5 s apart (quasi-static, one-way: no H). Its errors
  against the levels are therefore the window mesh's alone; the section outside is covered by the healthy twins'
  check against the converged section (all 36 sensors), and the samples by *Sampling* below.
* *Self-convergence* (`stiff_patch` / `soft_patch`). Through the wall, `layers6` against `layers8`: 0.28 % / 0.26 %
  in the Lame map, 2.1 % / 1.3 % in the patch's effect on it, the peak ratio unchanged to 1e-3. The hydrostatic p at
  one point (the patch's centre, P1) moves 6.7-8 %, its healthy twin's with it (stiff: p over healthy p 1.284 and
  1.293). Along z, `layers6` against `layers6-z` (0.0625 cm along z, 0.52 M dofs, 12.9 GB, ~20 s a warm solve; MUMPS
  with ICNTL(14) = 40, see SOLVER_KW): 0.85 % / 0.83 % in the Lame map, 2.7 % / 2.2 % in the patch's effect; the
  healthy twin at `layers6-z` is 2.6 % off the section at the window's sensors. So `layers6` is within 2 % of both
  refinements in the Lame map and within 1.3-2.7 % in the patch's effect (issue 20's 2 % missed by up to 0.7 points
  there); the axial size is the larger lever left. A level refined in both (n_r 8 and 0.0625 cm: ~0.7 M dofs) is
  past this machine's memory with MUMPS. Each scene's `layers6-z` run is stored as its patch reference, with its
  healthy twin and provenance, in benchmarks/reference/<scene>_window/.
* *Around the tube* (`layers6-half-a4`: the half window with 0.5 cm cells around instead of 1 cm, 0.27 M dofs,
  ~11 s a warm solve; `stiff_patch` only): it moves `layers6-half`'s Lame map 0.86 %, the patch's effect on it 3.6
  %, p at the patch's centre 1.4 % and the peak ratio by 0.003, as much as the axial refinement does (0.78 %, 3.1 %).
  Its healthy twin is 3.50 % off the converged section at the window's sensors (4.27 % at 1 cm). The reference
  (`layers6-z`, 1 cm around) does not refine this lever, so its patch effect carries an error of about this size
  that its self-convergence does not show (a level refined along z and around, ~1 M dofs, is past MUMPS on 24 GB).
  `layers6-half-a4` against the reference: 0.78 % in the Lame map, 2.5 % in the effect, which mixes the two levers.
  The EP patches' stress, whose activation changes sharply around the tube, needs the same lever:
  docs/benchmarks/ep_patch_stress.md.
* *The patch front:* `layers6` is the fastest level of the whole window within 5 % of the reference in the Lame
  map, the patch's effect on it and the p ratio (0.85 %, 2.7 %, 2.5 % for `stiff_patch`, 0.83 %, 2.2 %, 2.0 % for
  `soft_patch`); `fine` costs more for less, `coarse` is 13-19 % off in the effect. `layers6-half` is `layers6` on
  the half window of the patch's mirror symmetry (docs/model.md, mechanics: half the dofs, the same problem) and the
  fastest level within 5 %: 0.78 % / 0.78 % in the Lame map, 3.1 % / 4.8 % in the patch's effect, 3.7 % / 2.1 % in
  the p ratio, 0.14 M dofs, 2.6 GB. Its healthy twins are as close to the converged section as the whole window's
  (3.1 % / 3.0 % Lame over the 36 sensors, 0.09 % catheter). Its p series at the patch's centre, a point on the
  cut plane there, is 8-10 % off the reference's (`layers6`: 4.4-8.6 %): the pointwise P1 pressure is the reading
  the half window serves worst. The warm-solve times come from runs paired two at a time on the 2 cores (the half
  level's beside the window's solver series), so they carry ~30 % noise; the solver series measures the half
  window against the whole one in one series: 2.6x a step (docs/benchmarks/window_solvers.md). The twin's
  mechanical patch scenes default to `layers6-half` (`[mechanics] model = "window"`, `window_mirror = true`,
  docs/model/scenes.md), and a run states these errors for its window (`expected_error`, from
  src/colontwin/coupling/window_front.json, which this report writes).
* *What a mechanical patch does to the HRM.* The Lame reading over the patch rises 18 % (stiff) and falls 13 %
  (soft); r_max 2 and 3 read the same there (both patches are 2 cm wide around the tube, r_min, and the sensor over
  the centre reads the ring's mean). The catheter barely sees either patch (peak ratio 0.99 and 1.01): the lumen
  reads the ring-mean inner radius, which a patch on part of the ring barely moves (abs(u) at its centre changes by
  0.1 % for the stiff patch, 6 % for the soft). No patch opens a gap in the paper's sense (a drop of the contraction
  around a non-contracting patch, Figs 9-10): the gap column's negative depth for the stiff patch is a rise. The
  mechanics' p at the patch's centre: stiff x1.28, soft x0.45 at `layers6`; the paper gives ~5 -> > 7 kPa (x > 1.4)
  and ~5 -> < 3 kPa (x < 0.6): the soft patch agrees, the stiff one is short of the paper's rise; our magnitudes are
  ~10x lower (the documented Lame peak gap, docs/model.md; nothing tuned).
* *Cost* (two runs side by side on the 2 cores): `layers6` on the 11 cm window is 0.26 M dofs, 6.4 GB, ~11 s a warm
  solve (the first, with its factorisations, 2-3 min; `stiff_patch` run alone: 10.6 s, the first 134 s);
  `layers6-half` 0.14 M dofs, 2.6 GB, ~4 s. Through the twin (docs/benchmarks/patch_twin.md), on the half window
  with `solver = "matfree"` (the patch scenes' defaults): 60 s of `stiff_patch` at H = 0.1 s in 34 min beside its
  healthy run (3.3 s of mechanics a step), and 60 s of `soft_patch` in 34 min (its first 10 min alone, then beside
  the test suite: a twin run is single-threaded, so a run alone is not faster than one of a pair). Before the half
  window: 20 s of `soft_patch_r2` on the whole one in 24 min (6.3 s a step).
* *Issue 20's targets on the window:* within 5 % of the converged section on the healthy tube in both readings: met
  at `layers6` and `layers6-half`. 60 s of a patch scene within 5 % of its reference in under 30 min:
  at H = 0.1 s through the twin met for `stiff_patch_r2` (27.5 min), missed by ~1.1x for the r_max = 3 scenes (33-34
  min); the Lame reading is within 5 %, the catheter at H = 0.1 s carries the healthy front's 8 % H error; at the
  scenes' H = 0.05 s ~55 min (1200 steps at ~2.7 s), ~1.8x over.
  10x faster than `solver = paper` on the same mesh: met, 25x with `matfree` (docs/benchmarks/window_solvers.md).
  Peak memory at most 16 GB: `layers6-half` 2.6 GB, `layers6` 6.4 GB, the reference level 12.9 GB.
* *Sampling:* 21 samples 0.5 s apart undersample the envelopes (the zig-zag in the figure); the error is common to
  each scene and its healthy twin, so the ratios carry less of it than the maps.
"""


if __name__ == "__main__":
    report()
