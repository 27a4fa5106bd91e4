"""How the front (benchmarks/front.py, front_section.py) measures a run against its reference: the maps (hrm CSVs),
the catheter reading replayed from a run's wall motion, the errors (rel L2 and peak over t in [T_SKIP, T]) and the
loop's wall seconds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from front_variants import T_SKIP

REPLAY = {"refine": 8, "interpolation": "cubic", "time_scheme": "bdf2"}
LOOP_KEYS = ("ep_s", "mechanics_s", "lumen_s", "exchange_s", "state_s")


def read_map(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t, p) of an hrm CSV (s, kPa; one column per sensor)."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], data[:, 1:]


def write_map(path: Path, t: np.ndarray, p: np.ndarray) -> None:
    header = "t," + ",".join(f"p_{k + 1}" for k in range(p.shape[1]))
    np.savetxt(path, np.column_stack([t, p]), delimiter=",", header=header, comments="", fmt="%.8g")


def catheter_replay(run: Path, summary: dict, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The run's catheter reading recomputed from its profile.csv (every ``stride``-th row) by the refined replay."""
    from colontwin.lumen.replay import read_profile, replay

    z, t, r = read_profile(run / "profile.csv")
    t, r = t[stride - 1::stride], r[stride - 1::stride]
    out = replay(t, r, 2.5, summary["lumen"], length=50.0, **REPLAY)
    return out["t"], out["p_sensor"]


def errors(t: np.ndarray, p: np.ndarray, t_ref: np.ndarray, p_ref: np.ndarray) -> dict:
    """rel L2 and peak error of the map (t, p) against (t_ref, p_ref) over t in [T_SKIP, min(T, t_ref[-1])]."""
    keep = (t >= T_SKIP - 1e-9) & (t <= t_ref[-1] + 1e-9)
    t, p = t[keep], p[keep]
    ref = np.column_stack([np.interp(t, t_ref, p_ref[:, j]) for j in range(p_ref.shape[1])])
    peak, peak_ref = np.abs(p).max(axis=0), np.abs(ref).max(axis=0)
    return {"rel_l2": float(np.linalg.norm(p - ref) / np.linalg.norm(ref)),
            "peak": float(np.abs(peak - peak_ref).max() / peak_ref.max()), "samples": int(t.size)}


def loop_seconds(summary: dict) -> float:
    return float(sum(summary["timings"].get(k, 0.0) for k in LOOP_KEYS))


def front_figure(rows: dict, readings, default: str, path) -> None:
    """Run time against the rel L2 error on the 10 Hz grid, one panel per reading; ``rows``: name -> a row with
    ``wall_s_per_sim_s`` and ``errors[reading]['rel_l2']`` (evidence runs ``ev-*`` left out), ``default`` ringed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    for ax, key in zip(axes, readings):
        for name, r in rows.items():
            if name.startswith("ev-"):
                continue
            x, y = r["wall_s_per_sim_s"], max(r["errors"][key]["rel_l2"], 1e-4)
            ax.loglog(x, y, "o", color="C1")
            ax.annotate(name, (x, y), fontsize=7, xytext=(3, 2), textcoords="offset points")
            if name == default:
                ax.loglog(x, y, "o", mfc="none", mec="k", ms=13, mew=1.5)
        ax.axhline(0.05, color="0.6", lw=0.8, ls="--")
        ax.set_xlabel("wall s per simulated s (2 cores, shared)")
        ax.set_ylabel("relative L2 error on the 10 Hz grid")
        ax.set_title(f"{key} reading", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
