"""Run time against HRM error: the work-precision front of the healthy scene, measured against a converged reference.

    .venv/bin/python benchmarks/front.py --reference RUN_DIR   # store RUN_DIR as benchmarks/reference/healthy
    .venv/bin/python benchmarks/front.py                       # run the variants, write docs/benchmarks/front.md
    .venv/bin/python benchmarks/front.py --only q-P1-H0.4,... [--rerun] [--from-out]

The reference (``benchmarks/reference/healthy/``) is the healthy scene over a window of two slow-wave periods
(T = 20 s after the 550 s warm-up) on the finest discretisation that ran here; its Lame map is the run's, its
catheter map the run's wall motion (``profile.csv``) replayed by :func:`colontwin.lumen.replay.replay` with a cubic
spline in time, 8 sub-steps per step and BDF2 (third order in H), so that the reference catheter reading carries no
H/2 lag. Every variant below runs the same scene and window through the in-process loop (the same numbers as the
FMI master) into ``out/front/<name>/`` (kept: ``--from-out`` re-tabulates without running), one after the other in
one invocation (ratios of wall times come from one run on one machine).

Errors, both readings, over the samples t in [T_SKIP, T] (the first 2 s carry the start-up transient of a wall
that starts from rest under an active wave, docs/model.md, Coupling), at the variant's own sample times (the
reference interpolated linearly in time where a variant's times are not on its grid):

* rel L2 = ||p - p_ref||_2 / ||p_ref||_2 over sensors x samples;
* peak   = max over sensors of |max_t |p| - max_t |p_ref|| / max over sensors of max_t |p_ref|.

Cost: wall seconds of the loop (EP + mechanics + lumen + exchange + state) per simulated second; setup and the
cached warm-up are not counted. The variants are in benchmarks/front_variants.py, the measures in
benchmarks/front_measures.py.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
from front_measures import REPLAY, catheter_replay, errors, loop_seconds, read_map, write_map
from front_variants import OUT, REFERENCE, T_END, T_SKIP, VARIANTS, Variant
from report import write_part

ROOT = Path(__file__).resolve().parents[1]
log = logging.getLogger("front")


# --- the reference ----------------------------------------------------------------------------------------------
def make_reference(run: Path, commit: str | None = None) -> None:
    """Store ``run`` (a finished healthy run) as the reference: Lame map, replayed catheter map, profile,
    provenance, and the time-refinement evidence of the catheter reading (the replay of every 2nd row)."""
    summary = json.loads((run / "summary.json").read_text())
    if summary.get("status") != "completed" or summary.get("scene") not in ("healthy", "healthy_3d"):
        raise SystemExit(f"{run}: not a completed healthy run ({summary.get('scene')}, {summary.get('status')})")
    REFERENCE.mkdir(parents=True, exist_ok=True)
    shutil.copy(run / "hrm_lame.csv", REFERENCE / "hrm_lame.csv")
    for name in ("profile.csv", "radii.csv"):
        shutil.copy(run / name, REFERENCE / name)
    t, p = catheter_replay(run, summary)
    write_map(REFERENCE / "hrm_catheter.csv", t, p)
    t2, p2 = catheter_replay(run, summary, stride=2)
    t_online, p_online = read_map(run / "hrm.csv")
    if commit is None:  # the run was made at HEAD
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    prov = {
        "scene": "healthy", "preset": summary["preset"], "H_s": summary["H_s"], "t_end_s": summary["t_end_s"],
        "warmup_s": summary["warmup_s"], "element": summary.get("mechanics", {}).get("element", "P2P1"),
        "solver": summary.get("mechanics", {}).get("solver", "default"), "lumen": summary["lumen"],
        "catheter": f"replay of profile.csv: {REPLAY}", "commit": commit, "driver": summary["driver"],
        "wall_s": summary["wall_s"], "loop_s": loop_seconds(summary), "steps": summary["steps"],
        "machine": f"{platform.machine()}, {_cores()} cores, {platform.python_implementation()} "
                   f"{platform.python_version()}",
        "evidence": {
            "catheter, replay from every 2nd row (H = 2 H_ref) vs the reference":
                errors(t2, p2, t, p),
            "catheter, the run's own one-step backward Euler reading vs the reference": errors(t_online, p_online, t, p),
        },
    }
    (REFERENCE / "provenance.json").write_text(json.dumps(prov, indent=2) + "\n")
    log.info("reference stored in %s", REFERENCE)


def _cores() -> int:
    import os

    return os.cpu_count() or 0


# --- the variants -----------------------------------------------------------------------------------------------
def run_variant(v: Variant, rerun: bool) -> Path:
    from colontwin import scenes
    from colontwin.coupling import run_scene

    out = OUT / v.name
    done = out / "summary.json"
    if done.exists() and not rerun and json.loads(done.read_text()).get("status") == "completed":
        return out
    scene = scenes.load("healthy_3d", {**v.sets, "run": {**v.sets.get("run", {}), "t_end": v.t_end, "H": v.H}})
    t0 = time.perf_counter()
    run_scene(scene, out, preset=v.preset, driver="direct", progress=False)
    log.info("%s: %.0f s", v.name, time.perf_counter() - t0)
    return out


def tabulate(variants: list[Variant]) -> list[dict]:
    t_ref, lame_ref = read_map(REFERENCE / "hrm_lame.csv")
    _, cath_ref = read_map(REFERENCE / "hrm_catheter.csv")
    rows = []
    for v in variants:
        out = OUT / v.name
        if not (out / "summary.json").exists():
            continue
        s = json.loads((out / "summary.json").read_text())
        if s.get("status") != "completed":
            continue
        t, cath = read_map(out / "hrm.csv")
        _, lame = read_map(out / "hrm_lame.csv")
        tr, cath_rp = catheter_replay(out, s)
        steps = max(s["steps"].get("mechanics_solves", 0) + s["steps"].get("mechanics_skipped", 0), 1)
        rows.append({"name": v.name, "preset": v.preset, "H": v.H, "t_end": v.t_end, "note": v.note,
                     "sets": v.sets, "cost": loop_seconds(s) / v.t_end,
                     "mech_share": s["timings"].get("mechanics_s", 0.0) / max(loop_seconds(s), 1e-12),
                     "newton_per_step": s["steps"].get("newton_iterations", 0) / steps,
                     "lame": errors(t, lame, t_ref, lame_ref), "catheter": errors(t, cath, t_ref, cath_ref),
                     "catheter_replay": errors(tr, cath_rp, t_ref, cath_ref)})
    return rows


READING = """**Reading the front** (`docs/figures/front_traces.png`: both readings and r_i at three mid-tube sensors).

* *The saw-tooth of the quick traces is the stress response, sampled, not mesh noise.* Within each wave passage
  the Lame trace of the reference (default mesh, H = 0.2 s, 5-9 samples per dip) has three dips about 1.5 s
  apart, at the same times as on the quick mesh; the inner radius r_i falls smoothly, once per passage. At H =
  0.4 s each dip is sampled 2-3 times, which is the saw-tooth; P1/P1 adds stress noise of its own (its hoop stress
  at the inner wall is poor, docs/benchmarks.md, mechanics). The dips come from the wall's stress, not from its
  motion: the catheter reading, which depends on the motion only, has none.
* *Lame: the EP mesh dominates, and an L2 norm of sharp features punishes shifts in time.* The quick mesh's EP
  conducts faster: its wall moves 0.47 s earlier on average than the reference's, up to 1.7 s distally (the best
  matching shift of the r_i traces; the same as the EP's own activation shift against the default mesh,
  docs/benchmarks.md, 'EP mesh'), which moves the sharp dips by one or more samples: relative L2 errors of 0.8-0.9
  on the quick mesh, while the peaks are within 12 % (quick, P2/P1). With the EP on the reference's mesh
  (`[ep] mesh_preset = "default"`, the -epd rows; u_s interpolated to the quick mechanics nodes) the shift is
  0.01 s (at most 0.06 s) and the error falls to 0.20 (P2/P1, H = 0.4 and 0.8 s) and 0.47 (P1/P1; 0.34 for P1/P1
  on the default mechanics mesh); the peaks stay where they were (the mechanics mesh's error), the catheter reading too, and the
  EP costs 0.3 % of the loop (P2/P1); the mechanics' Newton and GMRES work is the same as with the EP on quick. With one-way coupling and no
  mechano-electric feedback the mechanics is quasi-static and has no history, so the Lame map at a sample time
  does not depend on H (the q-P1 rows at H = 0.1 to 0.8 s agree to the solver tolerance where their samples
  coincide): H only sets the sampling.
* *Catheter: H is the error, and the reference itself is not converged in H.* The reading is dominated by
  tube-wide pressurisations when the proximal ring contracts (t ~ 0-2 s and 10-12 s): that ring narrows within
  less than a communication step, so dA/dt is under-resolved. The reference's replay from every second row
  differs from the full one by ~20 % (provenance.json), so catheter errors below ~20 % are not resolved by this
  reference; the quick rows converge in H towards it (0.40 at H = 0.4 s, 0.27 at 0.2 s, 0.23 at 0.1 s for P1/P1)
  and stall at the reference's own error. A converged catheter reference needs the wall motion at the EP step
  (H = dt = 0.1 s) on the reference mesh, or the wall's rate from the mechanics tangent (dA/dt = dA/du_s du_s/dt,
  one linear solve with the factorised Jacobian per step): not done.
* *Targets (against this 3-D reference; superseded by the next table).* No configuration is within 5 % of this
  reference in relative L2 for either reading; against the converged section reference (next table) the section
  with the EP on fine at H = 0.1 s is within 5 % in both, and is the catalogue's `healthy` since. The cheapest configuration with the
  Lame peaks within 15 % is quick P2/P1 at H = 0.8 s (`make demo`); quick P1/P1 is 10x cheaper but its Lame peaks
  are 35 % off (its catheter reading, which needs the motion only, is as good as P2/P1's). The lowest Lame L2 error
  is quick P2/P1 with the EP on the default mesh: 0.20 at H = 0.4 and at 0.8 s (q-P2-H0.8-epd was `make demo`'s
  configuration until the section front), at the quick P2/P1 cost plus < 0.4 % for the EP.
* *The reference itself is not converged in the mechanics mesh.* The axisymmetric (r, z) model of the healthy tube
  (docs/model.md, mechanics; benchmarks/mech_axisymmetric.py), converged in its own mesh (n_r = 8 vs 16: 1.5 %),
  puts the 3-D default mesh's Lame reading 0.60 off in relative L2 on the same travelling wave with the same u_s
  (the 3-D quick mesh's 0.71), while the wall radii agree to 0.006 cm: the Lame map's sharp features at the wave's
  edges (about 0.9 kPa within one sensor spacing) are not resolved by 2-4 tetrahedra through the wall. The errors in
  this table are therefore distances to a reference that is itself ~60 % off; the axisymmetric rows (q-ax, d-ax:
  1.8-1.9 wall s per simulated second, 32x faster than q-P2-H0.4, about 2 minutes for the issue's 60 s) are as
  far from it as the 3-D variants are. The section at n_r = 8 with the EP on the fine mesh is the better
  reference: `benchmarks/reference/healthy_section` (then with the paper's EP scheme; now benchmarks/front_healthy.py); against it this
  3-D reference is 0.45 off in Lame rel L2 (peaks 32 %) and 0.17 in the catheter reading.
* *Speed.* 'paper' against the default solver: 2.6x on the interleaved re-solve benchmark (the re-solve tolerance
  1e-3, set by the HRM error it causes: 1e-4 of the peak); the front's 3-D rows ran before that change (their
  Newton counts are 5-6 per step, now ~5). The issue's 10x is met only by the axisymmetric model (~30x), for
  scenes without a patch."""


# --- the report -------------------------------------------------------------------------------------------------
def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    for ax, (key, title) in zip(axes, (("lame", "Lame estimate (wall hoop stress)"),
                                       ("catheter", "catheter reading (lumen, one-way)"))):
        for r in rows:
            epd = "mesh_preset" in r["sets"].get("ep", {})
            marker = ("D" if epd else "o") if "P2" in r["name"] else ("^" if epd else "s")
            ax.loglog(r["cost"], r[key]["rel_l2"], marker, color="C0" if r["preset"] == "quick" else "C1")
            ax.annotate(r["name"], (r["cost"], r[key]["rel_l2"]), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")
            if key == "catheter":
                ax.loglog(r["cost"], r["catheter_replay"]["rel_l2"], "x", color="C2")
        for level in (0.01, 0.05, 0.1):
            ax.axhline(level, color="0.7", lw=0.8, ls="--")
        ax.set_xlabel("wall s per simulated s (2 cores)")
        ax.set_ylabel("relative L2 error vs the reference")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axes[1].plot([], [], "x", color="C2", label="same wall motion, refined replay")
    axes[1].plot([], [], "o", color="C0", label="quick mesh (o P2/P1, s P1/P1; D, ^ with the EP on default)")
    axes[1].plot([], [], "o", color="C1", label="default mesh")
    axes[1].legend(fontsize=7, loc="lower left")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def traces(path: Path, names=("q-P2-H0.4", "q-P2-H0.4-epd", "q-P2-H0.2", "q-P1-H0.4"), sensors=(12, 14, 16)) -> None:
    """The Lame and catheter traces and the inner radius at a few mid-tube sensors (1-based): the reference against
    some variants, to tell a sampled fast front from mesh noise from the stress response itself."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t_ref, lame_ref = read_map(REFERENCE / "hrm_lame.csv")
    _, cath_ref = read_map(REFERENCE / "hrm_catheter.csv")
    radii = REFERENCE / "radii.csv"
    r_ref = np.loadtxt(radii, delimiter=",", skiprows=1, ndmin=2) if radii.exists() else None
    fig, axes = plt.subplots(3, len(sensors), figsize=(4.2 * len(sensors), 8), sharex=True, constrained_layout=True)
    for j, k in enumerate(sensors):
        ax_l, ax_c, ax_r = axes[:, j]
        ax_l.plot(t_ref, lame_ref[:, k - 1], "k-", lw=1.6, label="reference")
        ax_c.plot(t_ref, cath_ref[:, k - 1], "k-", lw=1.6, label="reference")
        if r_ref is not None:
            ax_r.plot(r_ref[:, 0], r_ref[:, k], "k-", lw=1.6, label="reference")
        for i, name in enumerate(names):
            out = OUT / name
            if not (out / "hrm_lame.csv").exists():
                continue
            t, lame = read_map(out / "hrm_lame.csv")
            _, cath = read_map(out / "hrm.csv")
            r = np.loadtxt(out / "radii.csv", delimiter=",", skiprows=1, ndmin=2)
            style = dict(marker=".", ms=4, lw=0.9, color=f"C{i}", label=name)
            ax_l.plot(t, lame[:, k - 1], **style)
            ax_c.plot(t, cath[:, k - 1], **style)
            ax_r.plot(r[:, 0], r[:, k], **style)
        z = 50.0 * (k - 0.5) / 36
        ax_l.set_title(f"sensor {k}, z = {z:.1f} cm", fontsize=9)
        ax_l.set_ylabel("Lame p_i (kPa)")
        ax_c.set_ylabel("catheter p (kPa)")
        ax_r.set_ylabel("r_i (cm)")
        ax_r.set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=7)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def fastest(rows: list[dict], key: str, level: float) -> str:
    ok = [r for r in rows if r[key]["rel_l2"] <= level and r["t_end"] >= T_END]
    return min(ok, key=lambda r: r["cost"])["name"] if ok else "none"


def report(rows: list[dict]) -> None:
    prov = json.loads((REFERENCE / "provenance.json").read_text())
    fig = ROOT / "docs" / "figures" / "front.png"
    figure(rows, fig)
    traces(ROOT / "docs" / "figures" / "front_traces.png")
    lines = ["## Run time against HRM error (the front)", "",
             f"Generated by `benchmarks/front.py` ({prov['machine']}; the variants ran one after the other in one "
             "invocation, while other jobs shared the 2 cores at times: wall times are indicative, "
             "the ratios between variants are of one run). Healthy scene, "
             f"T = {T_END:g} s after the 550 s warm-up, errors over t in [{T_SKIP:g}, {T_END:g}] s (the start-up "
             "transient excluded).", "",
             f"**Reference** (`benchmarks/reference/healthy/`, provenance.json): preset `{prov['preset']}`, "
             f"{prov['element']}, solver `{prov['solver']}`, H = {prov['H_s']:g} s, commit {prov['commit'][:10]}, "
             f"{prov['loop_s'] / 60:.0f} min of loop on this machine. Catheter map: {prov['catheter']}.", ""]
    for what, e in prov["evidence"].items():
        lines.append(f"* {what}: rel L2 {e['rel_l2']:.2e}, peak {e['peak']:.2e}.")
    lines += ["", "![run time against HRM error](../figures/front.png)", "",
              "| variant | preset | H (s) | overrides | wall s / sim s | mechanics share | Newton its / step | "
              "Lame rel L2 | Lame peak | catheter rel L2 | catheter peak | catheter, refined replay rel L2 |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: r["cost"]):
        sets = ", ".join(f"{s}.{k}={v}" for s, kv in r["sets"].items() for k, v in kv.items()) or "-"
        lines.append(f"| {r['name']} | {r['preset']} | {r['H']:g} | {sets} | {r['cost']:.2f} | "
                     f"{100 * r['mech_share']:.0f} % | {r['newton_per_step']:.1f} | {r['lame']['rel_l2']:.3f} | "
                     f"{r['lame']['peak']:.3f} | {r['catheter']['rel_l2']:.3f} | {r['catheter']['peak']:.3f} | "
                     f"{r['catheter_replay']['rel_l2']:.3f} |")
    lines += [""]
    for key, name in (("lame", "Lame"), ("catheter", "catheter")):
        picks = ", ".join(f"{int(100 * lv)} %: {fastest(rows, key, lv)}" for lv in (0.01, 0.05, 0.1))
        lines.append(f"* Fastest within a relative L2 error of ({name}) {picks}.")
    notes = [f"* {r['name']}: {r['note']}." for r in rows if r["note"]]
    lines += [""] + notes + ["", READING, "", "![traces at mid-tube sensors](../figures/front_traces.png)", ""]
    write_part("front", "\n".join(lines))
    (OUT / "front.json").write_text(json.dumps(rows, indent=1))
    log.info("wrote docs/benchmarks/front.md and %s", fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", type=Path, help="store this finished healthy run as the reference, then stop")
    ap.add_argument("--commit", help="with --reference: the commit the run was made at (default HEAD)")
    ap.add_argument("--only", help="comma-separated variant names")
    ap.add_argument("--rerun", action="store_true", help="run variants again even when out/front/<name> is complete")
    ap.add_argument("--from-out", action="store_true", help="do not run: tabulate what out/front holds")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="[front] %(message)s")
    if args.reference is not None:
        make_reference(args.reference, args.commit)
        return 0
    by_name = {v.name: v for v in VARIANTS}
    names = list(by_name) if args.only is None else args.only.split(",")
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise SystemExit(f"unknown variant(s) {unknown}; known: {list(by_name)}")
    variants = [by_name[n] for n in names]
    if not args.from_out:
        for v in variants:
            run_variant(v, args.rerun)
    report(tabulate(VARIANTS))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
