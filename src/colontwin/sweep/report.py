"""``DIR/sweep.md`` and ``DIR/sweep.png``: one row per run of a sweep, and its metric over the grid.

Per run: its grid values, status, attempts, wall time (s) of its last attempt, rows, the time reached, and the peak
pressure (each sensor's maximum over the run, then min / median / max over the sensors, kPa) of the catheter
(``hrm.csv``) and the Lame reading (``hrm_lame.csv``); an EP-only run instead its largest u_s and the proximal ICC
frequency. A patch run also has its near-patch peak ratio against its healthy reference in each reading, from
:func:`colontwin.compare.compare_runs` (``colontwin.manometry.metrics.patch_effect`` on the runs' common time
range, the first row dropped), which writes its table and maps of each reference and its patch runs into
``DIR/compare/REFERENCE-READING/``.

The figure plots one metric of the grid runs: the patch peak ratio (catheter, else Lame) when the sweep has patch
runs, else the largest catheter peak, else the largest Lame peak, else the largest u_s; as a heat map over two grid
axes, as curves over one (more axes: one curve per combination of the others), as bars for a list of scenes.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from colontwin.sweep.grid import RunSpec

log = logging.getLogger(__name__)

READINGS = ("catheter", "lame")


def _spread(values) -> str:
    v = np.asarray(values or [], dtype=float)
    if not v.size:
        return "-"
    return f"{v.min():.3g} / {np.median(v):.3g} / {v.max():.3g}"


def _per_sensor(summary: dict[str, Any] | None, reading: str) -> list[float] | None:
    """Each sensor's peak (kPa) in ``reading`` of a run's summary, None when the run has no such reading."""
    if not summary or summary.get("mode") == "ep_only":
        return None
    catheter = str(summary.get("reading", "")).startswith("catheter")
    key = {"catheter": "peaks" if catheter else None, "lame": "peaks_lame" if catheter else "peaks"}[reading]
    return (summary.get(key) or {}).get("p_max_per_sensor_kPa") if key else None


def _ep(summary: dict[str, Any] | None) -> tuple[float | None, float | None]:
    """(largest u_s, proximal ICC frequency in cpm) of an EP-only run."""
    e = (summary or {}).get("entrainment") or {}
    rng = e.get("u_s_range")
    return (float(rng[1]) if rng else None), e.get("f_proximal_cpm")


def patch_ratios(folder: Path, specs: list[RunSpec], done: set[str]) -> dict[str, dict[str, float]]:
    """run name -> reading -> near-patch peak ratio against its reference, for the completed patch runs."""
    from colontwin.compare import CompareError, compare_runs

    out: dict[str, dict[str, float]] = {}
    for ref in sorted({s.reference for s in specs if s.reference and s.reference in done}):
        runs = [s.name for s in specs if s.reference == ref and s.name in done]
        if not runs:
            continue
        for reading in READINGS:
            try:
                res = compare_runs([str(folder / ref), *(str(folder / r) for r in runs)], reading=reading,
                                   out=folder / "compare" / f"{ref}-{reading}")
            except CompareError as exc:
                log.debug("patch ratios against %s, %s reading: %s", ref, reading, exc)
                continue
            for r in res["runs"][1:]:
                effect = r.get("patch_effect")
                if effect and isinstance(effect.get("peak_ratio"), float):
                    out.setdefault(Path(r["folder"]).name, {})[reading] = effect["peak_ratio"]
    return out


def _f(x, fmt: str = ".4g") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def write_report(folder: Path, settings: dict[str, Any], runs: dict[str, dict[str, Any]],
                 summaries: dict[str, dict | None], wall_s: float, where: str) -> Path:
    """Write ``folder/sweep.md`` (and ``sweep.png``) from the manifest's ``runs`` and the runs' summaries."""
    specs = [RunSpec.from_dict(n, r) for n, r in runs.items()]
    done = {n for n, r in runs.items() if r["status"] == "completed"}
    ratios = patch_ratios(folder, specs, done) if any(s.reference for s in specs) else {}
    keys = [k for k, _ in settings["grid"]]
    ep_only = any((summaries.get(n) or {}).get("mode") == "ep_only" for n in runs)
    patch = any(s.reference for s in specs)
    n_ok = len(done)
    lines = [f"# Sweep: {len(runs)} run(s), {n_ok} completed ({where}; {wall_s:.1f} s wall this session)", "",
             f"Each run: `colontwin run SCENE --preset {settings['preset']} --driver {settings['driver']} "
             + " ".join(f"--set {t}" for t in settings["sets"]) + " --set KEY=VALUE (its grid values) --out "
             f"{folder}/RUN` (log: `RUN/run.log`)" + (f" on {settings['ranks']} MPI ranks" if settings["ranks"] > 1
                                                     else "") + f"; scene(s): {', '.join(settings['scenes'])}.", "",
             "Peak pressure: each sensor's maximum over the run, then min / median / max over the sensors (kPa). "
             "Catheter: the lumen's pressure at the sensors (hrm.csv); Lame: the wall-stress estimate (hrm_lame.csv)."
             + (" Patch peak ratio: the largest rise at the patch's sensors against its healthy reference run "
                "(colontwin compare, maps in compare/)." if patch else "")
             + (" EP alone: the largest u_s, and the proximal ICC frequency (cpm)." if ep_only else ""), ""]
    head = ["run", *keys, "status", "attempts", "wall (s)", "rows", "t (s)", "peak p, catheter (kPa)",
            "peak p, Lame (kPa)"]
    head += ["patch peak ratio, catheter", "patch peak ratio, Lame"] if patch else []
    head += ["EP: max u_s", "EP: proximal ICC (cpm)"] if ep_only else []
    lines += ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for s in specs:
        r, summ = runs[s.name], summaries.get(s.name) or {}
        status = r["status"] if not r.get("error") else f"{r['status']}: {r['error']}".replace("|", "\\|")
        row = [s.name, *(s.values.get(k, "-") for k in keys), status, str(r.get("attempts") or 0),
               _f(r.get("wall_s"), ".1f"), str(summ.get("rows", "-")), _f(summ.get("t_recorded_s"), ".4g")]
        row += [_spread(_per_sensor(summ, rd)) if summ.get("mode") != "ep_only" else "(EP alone)" for rd in READINGS]
        if patch:
            row += [_f(ratios.get(s.name, {}).get(rd)) if s.reference else "(reference)" if s.role == "reference"
                    else "-" for rd in READINGS]
        if ep_only:
            row += [_f(v) for v in _ep(summ)]
        lines.append("| " + " | ".join(row) + " |")
    figure = _figure(folder / "sweep.png", settings, specs, summaries, ratios)
    if figure:
        lines += ["", f"![{figure}](sweep.png)"]
    path = folder / "sweep.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _metric(specs: list[RunSpec], summaries, ratios) -> tuple[str, dict[str, float]]:
    """The figure's metric: (its label, run name -> value) over the grid runs that have it."""
    grid = [s for s in specs if s.role == "grid"]
    for label, get in (
            ("patch peak ratio, catheter", lambda s: ratios.get(s.name, {}).get("catheter")),
            ("patch peak ratio, Lame", lambda s: ratios.get(s.name, {}).get("lame")),
            ("largest catheter peak (kPa)", lambda s: max(_per_sensor(summaries.get(s.name), "catheter") or [None])),
            ("largest Lame peak (kPa)", lambda s: max(_per_sensor(summaries.get(s.name), "lame") or [None])),
            ("EP alone: largest u_s", lambda s: _ep(summaries.get(s.name))[0])):
        values = {s.name: float(v) for s in grid if (v := get(s)) is not None}
        if values:
            return label, values
    return "", {}


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _figure(path: Path, settings, specs: list[RunSpec], summaries, ratios) -> str | None:
    """Draw the metric over the grid (module docstring); its caption, None when nothing to draw."""
    label, values = _metric(specs, summaries, ratios)
    if not values:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = [s for s in specs if s.role == "grid"]
    axes = [[k, list(v)] for k, v in settings["grid"]]
    if len(settings["scenes"]) > 1:  # the scene is one more axis
        names = list(dict.fromkeys(s.scene for s in grid))
        axes = [["scene", names], *axes]
        grid = [RunSpec(s.name, s.scene, s.sets, {"scene": s.scene, **s.values}, s.reference) for s in grid]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    if len(axes) == 2:
        (ky, ys), (kx, xs) = axes
        m = np.full((len(ys), len(xs)), np.nan)
        for s in grid:
            if s.name in values:
                m[ys.index(s.values[ky]), xs.index(s.values[kx])] = values[s.name]
        im = ax.imshow(m, origin="lower", cmap="viridis", aspect="auto")
        for (i, j), v in np.ndenumerate(m):
            if not np.isnan(v):
                ax.text(j, i, f"{v:.3g}", ha="center", va="center", color="w", fontsize=8)
        ax.set_xticks(range(len(xs)), xs)
        ax.set_yticks(range(len(ys)), ys)
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
        fig.colorbar(im, ax=ax, label=label)
        caption = f"{label} over {ky} and {kx}"
    elif axes:
        kx, xs = axes[0]
        numeric = all(_number(x) is not None for x in xs)
        at = {x: (_number(x) if numeric else i) for i, x in enumerate(xs)}
        curves: dict[str, list[tuple[float, float]]] = {}
        for s in grid:
            if s.name in values:
                rest = ", ".join(f"{k}={s.values[k]}" for k, _ in axes[1:])
                curves.setdefault(rest, []).append((at[s.values[kx]], values[s.name]))
        for rest, pts in curves.items():
            pts.sort()
            ax.plot(*zip(*pts), "o-", label=rest or None)
        if not numeric:
            ax.set_xticks(range(len(xs)), xs)
        if len(curves) > 1:
            ax.legend(fontsize=7)
        ax.set_xlabel(kx)
        ax.set_ylabel(label)
        caption = f"{label} against {kx}"
    else:
        names = [s.name for s in grid if s.name in values]
        ax.bar(range(len(names)), [values[n] for n in names])
        ax.set_xticks(range(len(names)), names, rotation=30, ha="right")
        ax.set_ylabel(label)
        caption = f"{label} per run"
    ax.set_title(caption, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return caption
