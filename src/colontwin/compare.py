"""``colontwin compare RUN...``: the HRM metrics of several runs in one table and their maps in one figure.

Each RUN is a run folder (``colontwin run --out DIR``) or a scene name (its default folder ``out/SCENE``). Writes
into ``out``:

* ``compare.md``: one row per run (events, counts per kind, mean amplitude, duration and velocity, and for a run whose
  scene has the patch enabled its peak ratio and the gap against the *first* run, meant to be the healthy run on the
  same mesh), then the events of each run; definitions in ``colontwin.manometry.metrics``;
* ``compare.png``: one row per run, its map on a colour scale common to all runs with the fitted propagation lines,
  and its difference to the first run on a diverging scale;
* ``compare.json``: the same numbers.

All runs are compared on their common time range ``[max of the first times, min of the last times]``; the first
recorded row of each run is dropped (the start-up transient of the first communication step,
docs/model/coupling.md) unless ``t_min`` is given. Metrics use each run's own samples in that range; the maps
and differences are interpolated linearly onto the times of the run with the most samples in it when the runs'
times differ (``compare.md`` says so). The isobaric level is common to all runs: ``level_fraction`` of the first
run's largest rise above baseline.

The patch of a run is the one its ``summary.json`` records (``patch``: enabled, center_z, r_max, overrides
included); for older runs, that of the scene named there (without the run's ``--set`` overrides).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from colontwin.manometry import metrics

log = logging.getLogger(__name__)

MAX_EVENTS_LISTED = 30


class CompareError(ValueError):
    """Bad input to ``compare`` (the CLI turns it into its one-line error, exit status 2)."""


@dataclass
class Run:
    """One run in the comparison: its reading restricted to the common time range, events, metrics, patch."""

    label: str
    reading: metrics.Reading
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    p: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    events: list = field(default_factory=list)
    stats: dict[str, Any] = field(default_factory=dict)
    patch: dict[str, Any] | None = None
    effect: metrics.PatchEffect | None = None

    @property
    def scene(self) -> str:
        return str(self.reading.summary.get("scene", "?"))

    @property
    def preset(self) -> str:
        return str(self.reading.summary.get("preset", "?"))


def resolve_run(arg: str, out_root: Path = Path("out")) -> Path:
    """The run folder of ``arg``: the folder itself, or ``out/SCENE`` for a scene name or scene file."""
    p = Path(arg)
    if p.is_dir():
        return p
    name = p.stem if p.suffix == ".toml" else arg
    folder = out_root / name
    if folder.is_dir():
        return folder
    from colontwin import scenes

    if p.is_file() or name in scenes.catalogue():
        raise CompareError(f"{arg}: no run folder {folder}/ (run `colontwin run {arg}` first, or give the folder)")
    raise CompareError(f"{arg}: not a run folder and not a scene of the catalogue")


def _patch_of(summary: dict[str, Any]) -> dict[str, Any] | None:
    """The patch of the run: {enabled, center_z, r_max} (cm) as its summary.json records it, else that of the scene
    named there (without the run's overrides), or None when the scene cannot be loaded."""
    from colontwin import scenes

    if isinstance(summary.get("patch"), dict):  # recorded by the run (overrides included)
        return dict(summary["patch"])
    name = summary.get("scene")
    if not name:
        return None
    try:
        scene = scenes.load(name)
    except scenes.SceneError as exc:
        log.warning("scene %r of a run: %s; its patch is unknown", name, exc)
        return None
    spec = scene.patch_spec()
    return {"enabled": bool(scene.patch.patch_enabled), "center_z": float(spec.center_z), "r_max": float(spec.r_max)}


def _model_differs(summary: dict[str, Any], ref: dict[str, Any]) -> str:
    """What of the mechanics model and the EP mesh differs between two runs' summaries ('' if nothing or unknown)."""
    a, b = summary.get("configuration"), ref.get("configuration")
    if not a or not b:
        return ""
    from colontwin.parameters import WINDOW_KEYS

    keys = [k for k in ("model", "section_cells", *WINDOW_KEYS, "ep_preset", "ep_dt") if a.get(k) != b.get(k)]
    return "another " + ", ".join(f"{k} ({a.get(k)} vs {b.get(k)})" for k in keys) if keys else ""


def _labels(dirs: list[Path]) -> list[str]:
    names = [d.resolve().name for d in dirs]
    return [str(d) if names.count(n) > 1 else n for d, n in zip(dirs, names)]


def compare_runs(args: list[str], reading: str = "catheter", out: str | Path = "out/compare", *,
                 t_min: float | None = None, level_fraction: float = 0.25) -> dict[str, Any]:
    """Compare the runs ``args`` (folders or scene names) on ``reading``; write compare.md/.png/.json into
    ``out``; return the JSON content. Raises :class:`CompareError` on bad input."""
    if not args:
        raise CompareError("compare needs at least one run folder or scene name")
    dirs = [resolve_run(a) for a in args]
    runs = []
    for d, label in zip(dirs, _labels(dirs)):
        try:
            runs.append(Run(label, metrics.load_reading(d, reading)))
        except metrics.ReadingError as exc:
            raise CompareError(str(exc)) from None
    n_z = {r.label: r.reading.p.shape[1] for r in runs}
    if len(set(n_z.values())) > 1:
        raise CompareError("the maps have different sensor counts: "
                           + ", ".join(f"{k} {v}" for k, v in n_z.items()))
    z = runs[0].reading.z
    for r in runs[1:]:
        if not np.allclose(r.reading.z, z, atol=1e-6):
            raise CompareError(f"{r.label}: its sensors are not at the positions of {runs[0].label}'s "
                               "(a different tube length?)")
    t_lo, t_hi = _common_range(runs, t_min)
    for r in runs:
        keep = (r.reading.t >= t_lo - 1e-9) & (r.reading.t <= t_hi + 1e-9)
        r.t, r.p = r.reading.t[keep], r.reading.p[keep]
        if r.t.size < 2:
            raise CompareError(f"{r.label}: {r.t.size} row(s) in the common time range [{t_lo:g}, {t_hi:g}] s")
    ref = runs[0]
    pol = ref.reading.polarity
    top = float(metrics.envelope(ref.p, pol).max())
    if not top > 0:
        raise CompareError(f"{ref.label}: the map is flat (no rise above its baseline): nothing to detect")
    level = level_fraction * top
    for r in runs:
        r.events = metrics.detect_events(r.t, z, r.p, polarity=pol, level=level)
        r.stats = metrics.summarize(r.events)
        r.patch = _patch_of(r.reading.summary)
    if ref.patch and ref.patch["enabled"] and any(r.patch and r.patch["enabled"] for r in runs[1:]):
        log.warning("%s (the reference) has its patch enabled: the patch peak ratios are against a patched run",
                    ref.label)
    for r in runs[1:]:
        if r.patch and r.patch["enabled"]:
            if ref.patch and (ref.patch["center_z"], ref.patch["r_max"]) != (r.patch["center_z"], r.patch["r_max"]):
                log.warning("%s: patch r_max %g cm at z %g cm, but %s was meshed for r_max %g cm at z %g cm: "
                            "not the same mesh", r.label, r.patch["r_max"], r.patch["center_z"], ref.label,
                            ref.patch["r_max"], ref.patch["center_z"])
            if r.preset != ref.preset:
                log.warning("%s: preset %s, the reference %s is %s: not the same mesh", r.label, r.preset, ref.label,
                            ref.preset)
            differ = _model_differs(r.reading.summary, ref.reading.summary)
            if differ:
                log.warning("%s: %s than the reference %s: its patch effect mixes in the discretisation (compare "
                            "with the healthy run of its model: healthy_window for the window, healthy_3d on the "
                            "same preset for the full 3-D)", r.label, differ, ref.label)
            r.effect = metrics.patch_effect(z, r.p, ref.p, r.patch["center_z"], r.patch["r_max"], polarity=pol)
    t_grid, maps, interpolated = _common_maps(runs)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CompareError(f"--out {out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    _figure(out / "compare.png", runs, z, t_grid, maps, reading)
    result = _result(runs, reading, (t_lo, t_hi), level, level_fraction, interpolated, t_min)
    (out / "compare.json").write_text(json.dumps(result, indent=1))
    (out / "compare.md").write_text(_markdown(runs, result))
    log.debug("compared %d run(s) on t in [%g, %g] s: %s/compare.md, compare.png", len(runs), t_lo, t_hi, out)
    return result


def _common_range(runs: list[Run], t_min: float | None) -> tuple[float, float]:
    firsts = []
    for r in runs:
        t = r.reading.t
        firsts.append(t[1] if t_min is None else max(float(t_min), float(t[0])))
    t_lo, t_hi = max(firsts), min(float(r.reading.t[-1]) for r in runs)
    if not t_hi > t_lo:
        spans = ", ".join(f"{r.label} [{r.reading.t[0]:g}, {r.reading.t[-1]:g}] s" for r in runs)
        raise CompareError(f"the runs share no time range (after the first row, or from --t-min): {spans}")
    return float(t_lo), float(t_hi)


def _common_maps(runs: list[Run]) -> tuple[np.ndarray, list[np.ndarray], bool]:
    """The maps on one time grid (the times of the run with the most samples), linearly interpolated."""
    t_grid = max((r.t for r in runs), key=lambda t: t.size)
    maps, interpolated = [], False
    for r in runs:
        if r.t.shape == t_grid.shape and np.allclose(r.t, t_grid, atol=1e-9):
            maps.append(r.p)
        else:
            interpolated = True
            maps.append(np.stack([np.interp(t_grid, r.t, r.p[:, k]) for k in range(r.p.shape[1])], axis=1))
    return t_grid, maps, interpolated


def _figure(path: Path, runs: list[Run], z, t_grid, maps, reading: str) -> None:
    from colontwin.manometry.hrm import plot_hrm_grid

    lo = min(0.0, min(float(m.min()) for m in maps))
    hi = max(float(m.max()) for m in maps)
    hi = max(hi, lo + 1e-3)
    diffs = [m - maps[0] for m in maps]
    dmax = max((float(np.abs(d).max()) for d in diffs[1:]), default=0.0) or 1e-3
    what = "catheter" if reading == "catheter" else "Lame estimate"
    rows = []
    for i, (r, m, d) in enumerate(zip(runs, maps, diffs)):
        panel = {"t": t_grid, "z": z, "p": m, "vmin": lo, "vmax": hi, "lines": metrics.event_lines(r.events),
                 "title": f"{r.label} ({r.scene}, {what})"}
        diff = None if i == 0 else {"t": t_grid, "z": z, "p": d, "vmin": -dmax, "vmax": dmax, "cmap": "RdBu_r",
                                    "title": f"{r.label} - {runs[0].label}",
                                    "label": f"difference to {runs[0].label} (kPa)"}
        rows.append([panel, diff] if len(runs) > 1 else [panel])
    plot_hrm_grid(path, rows)


def _result(runs, reading, t_range, level, level_fraction, interpolated, t_min) -> dict[str, Any]:
    return {"reading": reading, "polarity": runs[0].reading.polarity, "t_range_s": list(t_range),
            "first_row_dropped": t_min is None, "interpolated": interpolated, "level_kPa": level,
            "level_fraction": level_fraction, "reference": runs[0].label,
            "runs": [{"label": r.label, "folder": str(r.reading.path.parent), "file": r.reading.path.name,
                      "scene": r.scene, "preset": r.preset, "rows": int(r.t.size), "patch": r.patch,
                      "metrics": {k: metrics.json_number(v) if isinstance(v, float) else v for k, v in r.stats.items()},
                      "patch_effect": r.effect.as_dict() if r.effect else None,
                      "events": [e.as_dict() for e in r.events]} for r in runs]}


def _f(x, fmt=".3g") -> str:
    if x is None or (isinstance(x, float) and np.isnan(x)):
        return "-"
    return ("inf" if x > 0 else "-inf") if isinstance(x, float) and np.isinf(x) else format(x, fmt)


def _markdown(runs: list[Run], res: dict[str, Any]) -> str:
    t_lo, t_hi = res["t_range_s"]
    sign = "+p (a contraction raises it)" if res["polarity"] > 0 else "-p (a contracting ring lowers the Lame estimate)"
    times = ("interpolated linearly onto the times of the run with the most samples (the runs' times differ)"
             if res["interpolated"] else "on the runs' common times")
    lines = ["# HRM comparison", "",
             f"Reading: {'catheter (hrm.csv)' if res['reading'] == 'catheter' else 'Lame estimate (hrm_lame.csv)'}, "
             f"analysed as the excursion {sign}. Time range common to all runs: t in [{t_lo:g}, {t_hi:g}] s"
             + (" (each run's first row, the start-up transient, dropped)" if res["first_row_dropped"] else "")
             + f"; maps and differences {times}.",
             f"Isobaric level {res['level_kPa']:.3g} kPa ({res['level_fraction']:.0%} of {res['reference']}'s largest "
             "rise) above each sensor's baseline (its 10th percentile). Amplitude: peak above baseline (mean over the "
             "event's sensors); duration: full width at half amplitude; velocity: least-squares fit of the onset "
             "times, > 0 antegrade (proximal to distal). Propagating: >= 3 sensors, onsets in order; simultaneous: "
             "|v| >= 50 cm/s. Patch peak ratio and gap: against the first run "
             f"({res['reference']}), at the sensors within r_max of the patch centre. Definitions and sources: "
             "docs/model/manometry.md (HRM metrics).", "",
             "| run | scene | rows | events | propagating | simultaneous | other | truncated | mean amplitude (kPa) | "
             "mean duration (s) | mean velocity (cm/s) | patch peak ratio | gap width (cm) | gap depth (kPa) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        s, e = r.stats, r.effect
        lines.append(f"| {r.label} | {r.scene} | {r.t.size} | {s['events']} | {s['propagating']} | "
                     f"{s['simultaneous']} | {s['non-propagating'] + s['isolated']} | {s['truncated']} | "
                     f"{_f(s['amplitude_kPa'])} | {_f(s['duration_s'])} | {_f(s['velocity_cm_s'])} | "
                     f"{_f(e.peak_ratio) if e else '-'} | {_f(e.width_cm) if e else '-'} | "
                     f"{_f(e.depth_kPa) if e else '-'} |")
    lines += ["", "![maps and differences to the first run](compare.png)", ""]
    for r in runs:
        lines += [f"## {r.label}", ""]
        if r.effect:
            e = r.effect
            lines += [f"Patch at z = {r.patch['center_z']:g} +- {r.patch['r_max']:g} cm (sensors "
                      f"{', '.join(str(k + 1) for k in e.sensors)}): peak ratio {_f(e.peak_ratio)}; largest change "
                      f"at z = {e.z_gap_cm:.2f} cm, {_f(e.depth_kPa)} kPa below {res['reference']} "
                      f"(ratio {_f(e.depth_ratio)}), {_f(e.width_cm)} cm wide at half depth.", ""]
        if not r.events:
            lines += ["No event above the isobaric level.", ""]
            continue
        lines += ["| onset (s) | kind | direction | sensors | z (cm) | velocity (cm/s) | amplitude (kPa) | "
                  "duration (s) | truncated |", "|---|---|---|---|---|---|---|---|---|"]
        for ev in r.events[:MAX_EVENTS_LISTED]:
            lines.append(f"| {ev.t_onset.min():.2f} | {ev.kind} | {ev.direction or '-'} | {ev.n_sensors} | "
                         f"{ev.z.min():.1f}-{ev.z.max():.1f} | {_f(ev.velocity)} | {_f(ev.amplitude)} | "
                         f"{_f(ev.duration)} | {'yes' if ev.truncated else ''} |")
        if len(r.events) > MAX_EVENTS_LISTED:
            lines.append(f"\n({len(r.events) - MAX_EVENTS_LISTED} more in compare.json)")
        lines.append("")
    return "\n".join(lines)
