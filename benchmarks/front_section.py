"""The healthy scene's front against the axisymmetric reference: the (r, z) section model converged in its own mesh
(docs/benchmarks.md, axisymmetric mechanics: n_r = 8 is 1.5 % from 16) with the EP on the `fine` mesh.

    SEC="--driver direct --set mechanics.model=axisymmetric --set mechanics.section_cells=8 --set run.checkpoint_every=0"
    .venv/bin/colontwin run healthy_3d --preset fine --H 0.1 --t-end 20 $SEC --out out/reference_ax_H0.1  # reference
    .venv/bin/colontwin run healthy_3d --preset fine --H 0.2 --t-end 20 $SEC --out out/reference_ax       # evidence: H
    .venv/bin/colontwin run healthy_3d --preset fine --H 0.05 --t-end 20 --set ep.dt=0.05 --set run.max_halvings=0 \\
        $SEC --out out/reference_ax_dt0.05                                                      # evidence: EP dt
    .venv/bin/python benchmarks/front_section.py --store out/reference_ax_H0.1 [--commit SHA] \\
        --evidence out/reference_ax out/reference_ax_dt0.05   # -> benchmarks/reference/healthy_section
    .venv/bin/python benchmarks/front_section.py              # -> docs/benchmarks/front_section.md, front.json

Every variant of benchmarks/front.py found completed in out/front/<name> and the 3-D reference
(benchmarks/reference/healthy) are measured against it with front.py's error measures (relative L2 over sensors x
time for t in [2, 20] s, peak error), the catheter map by front.py's refined replay of the recorded wall motion.
The compact table goes to ``colontwin/coupling/front.json``: what a run quotes as its expected error
(``colontwin.coupling.expected``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from front_measures import catheter_replay, errors, loop_seconds, read_map, write_map  # noqa: E402
from front_variants import OUT, REFERENCE, T_END, T_SKIP, VARIANTS  # noqa: E402
from report import write_part  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SECTION = ROOT / "benchmarks" / "reference" / "healthy_section"
log = logging.getLogger("front_section")

#: the overrides a front row may carry and still name a configuration (colontwin.coupling.expected.KEYS)
CONFIG_SETS = {"mechanics": {"element", "model", "section_cells", "solver"}, "ep": {"mesh_preset", "dt"},
               "run": {"max_halvings"}}


def _maps(run: Path, s: dict) -> dict:
    """The run's Lame map (t, p) and its catheter map by the refined replay."""
    return {"lame": read_map(run / "hrm_lame.csv"), "catheter": catheter_replay(run, s)}


def store(run: Path, evidence: list[Path], commit: str | None = None) -> None:
    """Store the finished section run ``run`` as benchmarks/reference/healthy_section (maps, profile, provenance),
    with the distance of each run in ``evidence`` (coarser runs of the same scene) to it."""
    s = json.loads((run / "summary.json").read_text())
    if s.get("status") != "completed" or s.get("scene") not in ("healthy", "healthy_3d"):
        raise SystemExit(f"{run}: not a completed healthy run")
    SECTION.mkdir(parents=True, exist_ok=True)
    for name in ("hrm_lame.csv", "profile.csv", "radii.csv"):
        shutil.copy(run / name, SECTION / name)
    ref = _maps(run, s)
    write_map(SECTION / "hrm_catheter.csv", *ref["catheter"])
    config = s.get("configuration", {})
    prov = {k: s.get(k) for k in ("scene", "preset", "ep_preset", "H_s", "t_end_s", "warmup_s", "mechanics",
                                  "configuration", "driver", "wall_s", "steps")}
    prov.update(loop_s=loop_seconds(s), model="axisymmetric", section_cells=config.get("section_cells", 8),
                ep_dt=config.get("ep_dt", s["t_end_s"] / s["steps"]["ep_steps"]), evidence={},
                note="the EP on the preset's 3-D mesh; the mechanics on the (r, z) section",
                commit=commit or subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                                                text=True).stdout.strip(),
                machine=f"{platform.machine()}, {os.cpu_count()} cores (shared), Python {platform.python_version()}")
    for other in evidence:
        so = json.loads((other / "summary.json").read_text())
        c = so.get("configuration", {})
        ep_dt = c.get("ep_dt", so["t_end_s"] / so["steps"]["ep_steps"])  # (older summaries: from the step count)
        what = (f"{other.name}: section_cells = {c.get('section_cells', 8)}, H = {so['H_s']:g} s, EP dt = "
                f"{ep_dt:g} s, EP on {so['ep_preset']}")
        maps = _maps(other, so)
        prov["evidence"][what] = {k: errors(*maps[k], *ref[k]) for k in ("lame", "catheter")}
        prov["evidence"][what]["lame_aligned"] = aligned(*maps["lame"], *ref["lame"])
    (SECTION / "provenance.json").write_text(json.dumps(prov, indent=2, default=str) + "\n")
    log.info("stored %s", SECTION)


def aligned(t, p, t_ref, p_ref, max_shift: float = 5.0, step: float = 0.05) -> dict:
    """The map's rel L2 against the reference after the best global time shift tau (s, |tau| <= ``max_shift``, on a
    grid of ``step``): p(t) against p_ref(t - tau) at the map's own samples (as :func:`front.errors`) where both
    exist; the wave's timing (the phase the 550 s warm-up accumulated, the EP's conduction speed) apart from the
    rest of the map. tau > 0: the map runs late."""
    import numpy as np

    t, p = t[t >= T_SKIP - 1e-9], p[t >= T_SKIP - 1e-9]
    best = (np.inf, 0.0)
    for tau in np.arange(-max_shift, max_shift + 1e-9, step):
        ok = (t - tau >= T_SKIP - 1e-9) & (t - tau <= t_ref[-1] + 1e-9)
        if ok.sum() < 0.5 * t.size:
            continue
        ref = np.column_stack([np.interp(t[ok] - tau, t_ref, p_ref[:, j]) for j in range(p_ref.shape[1])])
        best = min(best, (float(np.linalg.norm(p[ok] - ref) / np.linalg.norm(ref)), float(tau)))
    return {"rel_l2": best[0], "shift": best[1]}


def _config(v) -> dict | None:
    """The configuration (colontwin.coupling.expected.KEYS) variant ``v`` runs, None if it sets anything else."""
    if any(set(kv) - CONFIG_SETS.get(sec, set()) for sec, kv in v.sets.items()):
        return None
    m, ep = v.sets.get("mechanics", {}), v.sets.get("ep", {})
    model = m.get("model", "full")
    return {"preset": v.preset, "ep_preset": ep.get("mesh_preset", v.preset), "element": m.get("element", "P2P1"),
            "model": model, "section_cells": int(m.get("section_cells", 4)) if model == "axisymmetric" else None,
            "H": v.H, "ep_dt": float(ep.get("dt", 0.1)), "solver": m.get("solver", "default")}


def measure() -> tuple[dict, list[dict]]:
    """(the reference's provenance, one row per completed variant of the full window, 3-D reference first)."""
    ref = {"lame": read_map(SECTION / "hrm_lame.csv"), "catheter": read_map(SECTION / "hrm_catheter.csv")}
    prov = json.loads((SECTION / "provenance.json").read_text())
    three_d = read_map(REFERENCE / "hrm_lame.csv")
    rows = [{"name": "3-D reference (default, P2/P1, H = 0.2 s)", "cost": None, "config": None,
             **{k: errors(*read_map(REFERENCE / f"hrm_{k}.csv"), *ref[k]) for k in ("lame", "catheter")},
             "lame_aligned": aligned(*three_d, *ref["lame"])}]
    for v in VARIANTS:
        out = OUT / v.name
        if not (out / "summary.json").exists():
            continue
        s = json.loads((out / "summary.json").read_text())
        if s.get("status") != "completed" or v.t_end < T_END:
            continue
        maps = _maps(out, s)
        rows.append({"name": v.name, "cost": loop_seconds(s) / v.t_end, "config": _config(v),
                     **{k: errors(*maps[k], *ref[k]) for k in ("lame", "catheter")},
                     "lame_aligned": aligned(*maps["lame"], *ref["lame"])})
    return prov, rows


def fastest(rows: list[dict], key: str, level: float) -> str:
    """The cheapest variant within ``level`` rel L2 in the reading ``key`` ('both': both readings)."""
    keys = ("lame", "catheter") if key == "both" else (key,)
    ok = [r for r in rows if r["cost"] is not None and all(r[k]["rel_l2"] <= level for k in keys)]
    return min(ok, key=lambda r: r["cost"])["name"] if ok else "none"


def table(prov: dict, rows: list[dict]) -> str:
    dt = f", EP dt = {prov['ep_dt']:g} s" if prov.get("ep_dt", 0.1) != 0.1 else ""
    lines = ["## The front against the axisymmetric reference", "",
             "Generated by `benchmarks/front_section.py` (2 cores, shared: wall times are indicative). **Reference** "
             "(`benchmarks/reference/healthy_section/`): the healthy scene, EP on the `fine` 3-D mesh, mechanics on "
             f"the (r, z) section with {prov['section_cells']} cells through the wall (P2/P1), H = {prov['H_s']:g} s"
             f"{dt}, 20 s after the 550 s warm-up, {prov['loop_s'] / 60:.1f} min of loop. Errors over t in "
             f"[{T_SKIP:g}, {T_END:g}] s at each variant's own samples; catheter maps by the refined replay of the "
             "recorded wall motion.", ""]
    if prov.get("evidence"):
        lines += ["Convergence evidence (coarser runs against the reference, relative L2 / peak):", ""]
        for what, e in prov["evidence"].items():
            al = e.get("lame_aligned")
            shifted = "" if al is None else f" ({al['rel_l2']:.3f} after the best time shift, {al['shift']:+.2f} s)"
            lines.append(f"* {what}: Lame {e['lame']['rel_l2']:.2e} / {e['lame']['peak']:.2e}{shifted}, catheter "
                         f"{e['catheter']['rel_l2']:.3f} / {e['catheter']['peak']:.3f}.")
        lines.append("")
    lines += ["| variant | wall s / sim s | Lame rel L2 | Lame peak | Lame rel L2 aligned (shift s) | "
              "catheter (replay) rel L2 | catheter peak |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        cost = "-" if r["cost"] is None else f"{r['cost']:.2f}"
        al = r["lame_aligned"]
        lines.append(f"| {r['name']} | {cost} | {r['lame']['rel_l2']:.3f} | {r['lame']['peak']:.3f} | "
                     f"{al['rel_l2']:.3f} ({al['shift']:+.2f}) | {r['catheter']['rel_l2']:.3f} | "
                     f"{r['catheter']['peak']:.3f} |")
    lines.append("")
    for key, what in (("lame", "Lame"), ("catheter", "catheter"), ("both", "both readings")):
        picks = ", ".join(f"{int(100 * lv)} %: {fastest(rows, key, lv)}" for lv in (0.01, 0.05, 0.1))
        lines.append(f"* Fastest within a relative L2 error of ({what}) {picks}.")
    lines += ["", "![run time against HRM error, section reference](../figures/front_section.png)"]
    return "\n".join(lines) + "\n\n" + READING


DEFAULT = "f-ax-H0.1-chord"  # the catalogue's healthy
FIGURE = ROOT / "docs" / "figures" / "front_section.png"


def figure(rows: list[dict], path: Path = FIGURE) -> None:
    """Run time against error, one panel per reading: every variant, the catalogue's default ringed, the 5 % level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker  # noqa: F401

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    for ax, (key, title) in zip(axes, (("lame", "Lame reading"), ("catheter", "catheter reading (replay)"))):
        for r in rows:
            if r["cost"] is None:
                continue
            section = (r["config"] or {}).get("model") == "axisymmetric"
            ax.loglog(r["cost"], max(r[key]["rel_l2"], 1e-4), "o" if section else "s",
                      color="C1" if section else "C0", ms=5)
            ax.annotate(r["name"], (r["cost"], max(r[key]["rel_l2"], 1e-4)), fontsize=6, xytext=(3, 2),
                        textcoords="offset points")
            if r["name"] == DEFAULT:
                ax.loglog(r["cost"], max(r[key]["rel_l2"], 1e-4), "o", mfc="none", mec="k", ms=13, mew=1.5)
        ax.axhline(0.05, color="0.6", lw=0.8, ls="--")
        ax.set_xlabel("wall s per simulated s (2 cores, shared)")
        ax.set_ylabel("relative L2 error vs the section reference")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axes[0].plot([], [], "s", color="C0", label="3-D mechanics")
    axes[0].plot([], [], "o", color="C1", label="(r, z) section")
    axes[0].plot([], [], "o", mfc="none", mec="k", label=f"the default ({DEFAULT})")
    axes[0].legend(fontsize=7, loc="lower right")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_expected(prov: dict, rows: list[dict]) -> None:
    """The compact front that runs quote as their expected error (``colontwin.coupling.expected``): one row per
    variant that names a configuration (preset, EP mesh and step, element, model, section cells, H)."""
    from colontwin.coupling.expected import FRONT

    ref = (f"benchmarks/reference/healthy_section (EP on {prov['ep_preset']}, section n_r = {prov['section_cells']}, "
           f"H = {prov['H_s']:g} s, EP dt = {prov.get('ep_dt', 0.1):g} s)")
    table = {"scene": "healthy", "window_s": [T_SKIP, T_END], "reference": ref,
             "rows": [{"name": r["name"], **r["config"],
                       "lame_rel_l2": round(r["lame"]["rel_l2"], 4), "lame_peak": round(r["lame"]["peak"], 4),
                       "catheter_rel_l2": round(r["catheter"]["rel_l2"], 4),
                       "catheter_peak": round(r["catheter"]["peak"], 4), "wall_s_per_sim_s": round(r["cost"], 2)}
                      for r in sorted((r for r in rows if r["config"] is not None), key=lambda r: r["cost"])]}
    FRONT.write_text(json.dumps(table, indent=1) + "\n")


READING = """**Reading.**

* *The reference.* The section with n_r = 8 (1.5 % from n_r = 16 on the wave, docs/benchmarks.md, axisymmetric
  mechanics), the EP on `fine` (the finest mesh that runs here), the mechanics solved at every EP step (H = dt =
  0.1 s: Algorithm 1 as the paper writes it). H only samples the Lame map (one-way, no feedback, quasi-static: H =
  0.2 s changes it by 6e-6) but decides the catheter reading, which reads dA/dt of a wall that narrows within a few
  EP steps as the front passes: H = 0.2 s is 11.8 % off H = 0.1 s. With the EP at dt = 0.05 s the replay from
  every 2nd / 4th row (H = 0.1 / 0.2 s) is 2.8 % / 8.3 % off H = 0.05 s: at H = 0.1 s the catheter reading is about
  3 % from converged in H.
* *What the reference does not converge: the EP time step.* dt = 0.05 s moves the whole map (best global shift
  -3.85 s: forward Euler's +1.2 % period error at dt = 0.1 s, accumulated over the ~55 slow waves of the 550 s
  warm-up, docs/model.md, EP) and changes its shape (0.66 after the shift: the CV is 7 % slow at dt = 0.1 s); the
  peaks stay within 10 %. Every error in this table is at the paper's dt = 0.1 s (docs/benchmarks.md, EP, 'EP time
  step at the sensors', has the EP's own convergence in dt).
* *Lame: the EP mesh and the resolution through the wall decide it.* The quick EP runs the wave 0.47 s early, the
  default EP 0.10 s (against fine); 2-4 tetrahedra through the wall do not resolve the inner hoop stress (every 3-D
  row is 0.45-0.97 off). The section with n_r = 4 on the EP's own fine mesh is 3 % off at any H.
* *The exchange mesh.* With the EP on fine but the FMUs' exchange on a coarser 3-D mesh (-epf rows), the front is
  interpolated twice and smeared: 17 % (quick), 6.5 % (default) at the same cost; so the section runs on the EP's
  mesh (`colontwin.twin.specs.run_preset`).
* *Catheter: H decides it.* 25 % at H = 0.4 s, 12 % at 0.2 s, 0.1 % at 0.1 s (n_r = 4 vs 8 hardly matters to
  the wall's motion).
* *The default.* f-ax-H0.1 (the section, n_r = 4, the EP on fine, H = dt = 0.1 s) is within 5 % in both readings
  (within 1 % in the catheter reading only); with the `chord` solver (f-ax-H0.1-chord: the lagged LU as the Jacobian, the section's cost
  being its Jacobian assembly) the same maps to 1e-5 at about half the cost: the fastest configuration within 5 % in
  both readings and the catalogue's `healthy` (`make demo`, `colontwin run healthy` with or without `--quick`). For
  the Lame reading alone, `--H 0.4` (f-ax-H0.4, 3.1 %) is cheaper still. The patch
  scenes have no such reference: the 3-D model is the only one with a patch, and its 3-D rows here are 0.4-1.0 off.
* *The issue's targets.* (1) Same mesh and element, the default configuration >= 10x faster than 'paper' within
  0.5 %: not met in 3-D, 2.6x (docs/benchmarks.md, mechanics, re-solve strategies; ~5 Newton iterations a step
  remain, the active strain moves about one cell per step); the section is ~30x cheaper than quick 3-D P2/P1, but
  that is another discretisation. (2) The healthy scene, 60 s within 5 % of the reference in under 5 minutes: met
  for both readings by the default, 2.4 wall s per simulated second here (`make demo`: 149 s of loop, 3 minutes
  with the set-up), against the reference at the paper's EP step (the EP's own time error is not in it, above).
  Stretch, real time at 5 %: not met (2.4x; f-ax-H0.4 is 1.8x for the Lame reading alone). (3) P2/P1 3-D on `fine`:
  not run (MUMPS ~40 GB, fieldsplit/GAMG hours here); for the healthy tube the section reference supersedes it, for
  the patch scenes it remains the open reference. `default` per simulated second no dearer than quick today: met
  for the healthy scene (2.4 against ~25 s for 3-D quick P2/P1), not for 3-D meshes (~100 s on `default`).
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, help="store this finished section run as the reference, then tabulate")
    ap.add_argument("--evidence", type=Path, nargs="*", default=[],
                    help="with --store: coarser runs whose distance to the reference is recorded")
    ap.add_argument("--commit", help="with --store: the commit the run was made at (default HEAD)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="[front_section] %(message)s")
    if args.store is not None:
        store(args.store, args.evidence, args.commit)
    prov, rows = measure()
    figure(rows)
    md = write_part("front_section", table(prov, rows))
    write_expected(prov, rows)
    log.info("\n%s", md.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
