"""What a catheter reads from the wall's motion: ends, rheology and viscosity of the content (one-way, replayed).

    .venv/bin/python benchmarks/lumen_study.py [--run benchmarks/reference/healthy] [--t-min 2]

One-way coupling makes the lumen a function of the wall's radius history, so every variant below is a replay
(:func:`colontwin.lumen.replay.replay`, cubic in time, 8 sub-steps, BDF2) of one recorded wall motion: the
``profile.csv`` of ``--run`` (default: the converged healthy reference, 20 s on the default mesh). For each
variant: the peak catheter pressure, the correlation per sensor of p with the wall's rate of narrowing
-dr_i/dt at that sensor, and the contraction events of :mod:`colontwin.manometry.metrics` (propagating vs
simultaneous). The wall itself is analysed the same way (events of -r_i): what propagates on the wall and what
the catheter makes of it. Writes ``docs/benchmarks/lumen.md`` and ``docs/figures/lumen_study.png``.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import numpy as np
from report import write_part

ROOT = Path(__file__).resolve().parents[1]
REPLAY = {"refine": 8, "interpolation": "cubic", "time_scheme": "bdf2"}
log = logging.getLogger("lumen_study")

# (name, lumen overrides); C in cm^3/kPa: a closed end is a chamber whose pressure rises 1 kPa per C cm^3 taken up
VARIANTS = [
    ("open ends, 1 Pa s", {}),
    ("open ends, 10 Pa s", {"viscosity": 10.0}),
    ("open ends, 100 Pa s", {"viscosity": 100.0}),
    ("closed proximal (C = 10), 1 Pa s", {"proximal_end": "closed", "proximal_compliance": 10.0}),
    ("closed proximal (C = 1), 1 Pa s", {"proximal_end": "closed", "proximal_compliance": 1.0}),
    ("both closed (C = 10 each), 1 Pa s", {"proximal_end": "closed", "proximal_compliance": 10.0,
                                            "distal_end": "closed", "distal_compliance": 10.0}),
    ("shear-thinning n = 0.5, 1 Pa s at 1/s", {"rheology": "power_law", "flow_index": 0.5}),
    ("shear-thinning n = 0.3, 1 Pa s at 1/s", {"rheology": "power_law", "flow_index": 0.3}),
    ("no catheter, 1 Pa s", {"catheter_radius": 0.0}),
]


READING = """**Reading.** The wall carries four propagating contractions at the slow wave's speed (~1.6 cm/s); the
catheter does not show them as propagating bands. With open ends and a Newtonian content the reading is dominated by
tube-wide simultaneous pressurisations whenever the proximal ring contracts (it narrows fastest and nearest an end),
and correlates only weakly with the local rate of narrowing (mean 0.25). In one-way coupling the pressure is linear
in the viscosity (the rows at 1, 10 and 100 Pa s differ by exactly 10x, tests/test_lumen.py): ~0.05 kPa at 1 Pa s,
~5 kPa, the paper's healthy level, only at 100 Pa s, a semi-solid content; no parameter is tuned to reach it.
Closing the proximal end (ileocaecal valve) makes the reading a whole-tube pressure that follows the net volume
change of the lumen; closing both ends pressurises the whole segment by several kPa (2 x 10 cm^3/kPa of
compliance), again simultaneously, not propagating. Shear-thinning content (n = 0.5, 0.3 with the same apparent
viscosity at 1/s) lowers the amplitude (its apparent viscosity falls at the shear rates of a contraction) and does
not create propagation. What a clinician would recognise: simultaneous pressure waves / pan-colonic pressurisations
(Corsetti et al. 2019; Dinning et al. 2014), not the high-amplitude propagating sequences, which in vivo come from
near-occluding contractions (Arkwright et al. 2013: non-occluding contractions register in proportion to the rate of
narrowing and to the viscosity); here r_i never falls below ~1.8 cm of 2.5 (no occlusion). Default kept: open ends,
Newtonian 1 Pa s (within the 1-6.8 Pa s of Arkwright et al.'s in-vitro contents; faeces are shear-thinning with
yield stress and far more viscous when formed, de Loubens et al. 2020, which would scale the amplitude up, not
change the pattern). Two-way coupling bounds these pressures by the wall's stiffness: its iterations and limit are
in docs/model.md (Coupling, two-way)."""


def amplitude_figure(rows: list[dict], path: Path) -> None:
    """Median sensor peak (kPa) against viscosity (Pa s), one-way, open ends, Newtonian."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eta = np.array([r["overrides"].get("viscosity", 1.0) for r in rows])
    amp = np.array([r["median_peak"] for r in rows])
    fig, ax = plt.subplots(figsize=(4.8, 3.6), constrained_layout=True)
    ax.loglog(eta, amp, "o-", label="median sensor peak, one-way (open ends, Newtonian)")
    ax.axhline(5.0, color="0.5", ls="--", lw=0.8)
    ax.text(eta.min(), 5.4, "paper, healthy (~5 kPa)", fontsize=7, color="0.4")
    ax.set_xlabel("content viscosity (Pa s)")
    ax.set_ylabel("catheter amplitude (kPa)")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def wall_at_sensors(z_profile, t, r, z_s):
    """r_i at the sensors (cm, linear in z) and -dr_i/dt (cm/s, from the cubic spline in time)."""
    from scipy.interpolate import CubicSpline

    r_s = np.array([np.interp(z_s, z_profile, row) for row in r])
    rate = -CubicSpline(t, r_s, axis=0)(t, 1)
    return r_s, rate


def correlation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pearson correlation of each column of a with the same column of b."""
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    den = np.sqrt((a**2).sum(axis=0) * (b**2).sum(axis=0))
    return np.where(den > 0, (a * b).sum(axis=0) / np.where(den > 0, den, 1.0), np.nan)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, default=ROOT / "benchmarks" / "reference" / "healthy")
    ap.add_argument("--t-min", type=float, default=2.0, help="ignore the start-up transient before this time (s)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="[lumen_study] %(message)s")

    from colontwin.lumen.replay import read_profile, replay
    from colontwin.manometry import metrics, sensor_z
    from colontwin.manometry.hrm import plot_hrm_grid

    z_p, t, r = read_profile(args.run / "profile.csv")
    meta = json.loads(next(p for p in (args.run / "provenance.json", args.run / "summary.json") if p.exists())
                      .read_text())
    base = dict(meta["lumen"])
    z_s = sensor_z(50.0)
    keep = t >= args.t_min - 1e-9
    r_s, rate = wall_at_sensors(z_p, t, r, z_s)
    wall_events = metrics.detect_events(t[keep], z_s, -(r_s[keep] - 2.5), polarity=1)
    wall = metrics.summarize(wall_events)
    rows, panels = [], [{"t": t[keep], "z": z_s, "p": 10 * (r_s[keep] - 2.5), "cmap": "RdBu",
                         "label": "10 x (r_i - r_rest) (mm)", "title": "the wall: r_i - r_rest (mm)",
                         "lines": metrics.event_lines(wall_events), "mmhg": False}]
    for name, over in VARIANTS:
        params = {**base, **over}
        out = replay(t, r, 2.5, params, length=50.0, **REPLAY)
        p = out["p_sensor"][keep]
        events = metrics.detect_events(t[keep], z_s, p, polarity=1)
        s = metrics.summarize(events)
        c = correlation(p, rate[keep])
        rows.append({"name": name, "overrides": over, "p_max": float(p.max()), "p_min": float(p.min()),
                     "median_peak": float(np.median(p.max(axis=0))), "corr_mean": float(np.nanmean(c)),
                     "corr_pos": int(np.sum(c > 0.5)), **{k: s[k] for k in ("events", "propagating", "simultaneous",
                                                                              "isolated", "velocity_cm_s")}})
        panels.append({"t": t[keep], "z": z_s, "p": p, "title": name, "lines": metrics.event_lines(events)})
        log.info("%s: p in [%.3f, %.3f] kPa, corr %.2f, %s", name, p.min(), p.max(), rows[-1]["corr_mean"], s)
    grid = [panels[i:i + 2] for i in range(0, len(panels), 2)]
    fig = ROOT / "docs" / "figures" / "lumen_study.png"
    plot_hrm_grid(fig, grid, title="one-way catheter reading of one wall motion (healthy, reference run)",
                  panel_size=(6.0, 3.4), dpi=80)
    run = args.run.resolve()
    shown = run.relative_to(ROOT) if run.is_relative_to(ROOT) else run
    lines = ["## What the catheter reads: ends, rheology, viscosity (one-way)", "",
             f"Generated by `benchmarks/lumen_study.py` from the wall motion of `{shown}` "
             f"(profile.csv, {t.size} rows, t = {t[0]:g}..{t[-1]:g} s; analysed from t = {args.t_min:g} s). "
             "Every row replays the same wall motion through the lumen with other content or ends (one-way "
             f"coupling: the lumen does not load the wall), replay {REPLAY}. 'corr': Pearson correlation per sensor "
             "of the catheter pressure with the rate of narrowing -dr_i/dt of the wall at that sensor; events and "
             "kinds from `colontwin.manometry.metrics` (isobar at 25 % of the map's largest rise).", "",
             f"The wall itself (events of -(r_i - r_rest)): {wall['events']} events, {wall['propagating']} "
             f"propagating at {wall['velocity_cm_s']:.2f} cm/s on average, {wall['simultaneous']} simultaneous, "
             f"{wall['isolated']} isolated; r_i in [{r_s[keep].min():.3f}, {r_s[keep].max():.3f}] cm.", "",
             "![catheter maps of one wall motion](../figures/lumen_study.png)", "",
             "| content / ends | p max (kPa) | p min (kPa) | median sensor peak (kPa) | mean corr | sensors corr > 0.5 | "
             "events | propagating | simultaneous | isolated | mean velocity (cm/s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['name']} | {row['p_max']:.3f} | {row['p_min']:.3f} | {row['median_peak']:.3f} | "
                     f"{row['corr_mean']:.2f} | {row['corr_pos']} / {z_s.size} | {row['events']} | "
                     f"{row['propagating']} | {row['simultaneous']} | {row['isolated']} | "
                     f"{row['velocity_cm_s']:.2f} |")
    lines += ["", READING, "", "![amplitude against viscosity](../figures/lumen_viscosity.png)", ""]
    amplitude_figure([r for r in rows if r["name"].startswith("open ends")], ROOT / "docs" / "figures" /
                     "lumen_viscosity.png")
    write_part("lumen", "\n".join(lines))
    log.info("wrote docs/benchmarks/lumen.md and %s", fig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
