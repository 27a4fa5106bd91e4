"""The error of an HRM map as it is read: on the reference's time grid, the map interpolated in time as displayed.

A map is (t, p): sample times t (s, increasing) and p (len(t), n_sensors) in kPa, as ``hrm.csv`` / ``hrm_lame.csv``
hold it. A variant written every H s is compared with a reference written every H_ref s (10 Hz for the healthy
reference) on the reference's samples in the window [t_skip, t_end]: the variant is linearly interpolated to those
times, which is what a space-time plot of it shows between its rows. So a coarse H pays for the detail it does not
resolve, instead of being judged at its own (fewer) samples.

Two numbers per comparison, each in absolute time and after the best global time shift tau (the slow wave's phase
after the warm-up, its speed, apart from the rest of the map):

* ``rel_l2``: || p - p_ref ||_2 / || p_ref ||_2 over sensors x samples;
* ``peak``: max over sensors of | max_t |p| - max_t |p_ref| | / max |p_ref| (the error of the peak amplitude a
  clinician reads off each sensor's trace).

Units: t in s, p in kPa; errors dimensionless.
"""

from __future__ import annotations

import numpy as np

#: the default window start (s): the first coupled seconds are left out of the comparison (the start-up)
T_SKIP = 2.0


def on_grid(t: np.ndarray, p: np.ndarray, t_grid: np.ndarray) -> np.ndarray:
    """The map (t, p) linearly interpolated in time at ``t_grid`` (constant beyond its ends), (len(t_grid), n)."""
    t, p = np.asarray(t, dtype=float), np.asarray(p, dtype=float)
    if p.ndim != 2 or p.shape[0] != t.size:
        raise ValueError(f"a map is t (n,) and p (n, sensors); got {t.shape} and {p.shape}")
    tg = np.clip(np.asarray(t_grid, dtype=float), t[0], t[-1])
    k = np.clip(np.searchsorted(t, tg, side="right") - 1, 0, t.size - 2)
    w = ((tg - t[k]) / (t[k + 1] - t[k]))[:, None]
    return (1.0 - w) * p[k] + w * p[k + 1]


def _window(t_ref: np.ndarray, t: np.ndarray, t_skip: float, t_end: float | None) -> np.ndarray:
    end = min(float(t[-1]), float(t_ref[-1])) if t_end is None else float(t_end)
    return (t_ref >= t_skip - 1e-9) & (t_ref <= end + 1e-9)


def _rel_peak(q: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    rel = float(np.linalg.norm(q - ref) / np.linalg.norm(ref))
    peak, peak_ref = np.abs(q).max(axis=0), np.abs(ref).max(axis=0)
    return rel, float(np.abs(peak - peak_ref).max() / peak_ref.max())


def map_errors(t: np.ndarray, p: np.ndarray, t_ref: np.ndarray, p_ref: np.ndarray, *, t_skip: float = T_SKIP,
               t_end: float | None = None, max_shift: float = 5.0, shift_step: float = 0.01,
               grid: float | None = None) -> dict:
    """Errors of the map (t, p) against (t_ref, p_ref) on the reference's samples in [t_skip, t_end] (default: to
    the end both reach): ``rel_l2``, ``peak`` in absolute time, and ``rel_l2_aligned``, ``peak_aligned`` at the
    global shift ``shift`` (s, |shift| <= max_shift on a grid of ``shift_step``; > 0: the map runs late) that
    minimises the rel L2, with ``samples`` the number of reference samples compared. ``grid`` (s): compare on the
    reference's samples at multiples of ``grid`` only (0.1: the 10 Hz grid a map is displayed on, when the reference
    is sampled finer); default: all of them."""
    t, p, t_ref, p_ref = (np.asarray(a, dtype=float) for a in (t, p, t_ref, p_ref))
    if p.shape[1] != p_ref.shape[1]:
        raise ValueError(f"maps of {p.shape[1]} and {p_ref.shape[1]} sensors")
    if grid is not None:
        on = np.abs(t_ref / grid - np.round(t_ref / grid)) < 1e-6
        t_ref, p_ref = t_ref[on], p_ref[on]
    keep = _window(t_ref, t, t_skip, t_end)
    tg, ref = t_ref[keep], p_ref[keep]
    if tg.size < 2:
        raise ValueError(f"no common window: map to {t[-1]:g} s, reference to {t_ref[-1]:g} s, t_skip {t_skip:g} s")
    rel, peak = _rel_peak(on_grid(t, p, tg), ref)
    def shifted(tau: float) -> float:
        ok = (tg + tau >= t[0] - 1e-9) & (tg + tau <= t[-1] + 1e-9)  # the shifted map exists there
        if ok.sum() < 0.5 * tg.size:
            return np.inf
        return float(np.linalg.norm(on_grid(t, p, tg[ok] + tau) - ref[ok]) / np.linalg.norm(ref[ok]))

    best = (rel, 0.0)
    coarse = max(shift_step, 0.1)  # coarse-to-fine: the grid of 0.1 s, then shift_step around the best
    for grid in (np.arange(-max_shift, max_shift + 0.5 * coarse, coarse), None):
        if grid is None:
            grid = best[1] + np.arange(-coarse, coarse + 0.5 * shift_step, shift_step)
        for tau in grid:
            if abs(tau) <= max_shift + 1e-9:
                r = shifted(float(tau))
                if r < best[0] - 1e-15:
                    best = (r, float(tau))
    tau = best[1]
    ok = (tg + tau >= t[0] - 1e-9) & (tg + tau <= t[-1] + 1e-9)
    rel_a, peak_a = _rel_peak(on_grid(t, p, tg[ok] + tau), ref[ok])
    return {"rel_l2": rel, "peak": peak, "rel_l2_aligned": rel_a, "peak_aligned": peak_a, "shift": round(tau, 6),
            "samples": int(tg.size)}
