"""Contraction events of an HRM map: detection (isobaric regions of the excursion above each sensor's baseline),
amplitude, duration, onset-fitted velocity, kind; their summary and propagation lines. Definitions in
:mod:`colontwin.manometry.metrics`. t in s, z in cm, p in kPa.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

KINDS = ("propagating", "simultaneous", "non-propagating", "isolated")


@dataclass(frozen=True)
class Event:
    """One contraction event: the sensors it covers (ascending z) and what each recorded. Times s, z cm, kPa."""

    label: int
    sensors: np.ndarray  # sensor indices (0-based)
    z: np.ndarray  # cm
    t_onset: np.ndarray  # s, isobar crossing before the event (interpolated)
    t_offset: np.ndarray  # s, isobar crossing after it
    t_peak: np.ndarray  # s
    amplitudes: np.ndarray  # kPa above the sensor's baseline
    durations: np.ndarray  # s, full width at half the sensor's amplitude
    velocity: float  # cm/s; +-inf for equal onsets, nan below 2 sensors
    t_c: float  # s, fitted time at z_c
    z_c: float  # cm, mean z of the sensors
    residual_s: float  # rms residual of the onset fit (s)
    kind: str
    truncated: bool  # the region touches the first or the last sample of the record

    @property
    def n_sensors(self) -> int:
        return int(self.sensors.size)

    @property
    def extent_cm(self) -> float:
        return float(self.z.max() - self.z.min())

    @property
    def amplitude(self) -> float:
        """Mean amplitude over the event's sensors (kPa)."""
        return float(self.amplitudes.mean())

    @property
    def amplitude_max(self) -> float:
        return float(self.amplitudes.max())

    @property
    def duration(self) -> float:
        """Mean full width at half maximum over the sensors where it is defined (s; nan if nowhere)."""
        d = self.durations[np.isfinite(self.durations)]
        return float(d.mean()) if d.size else float("nan")

    @property
    def durations_isobar(self) -> np.ndarray:
        return self.t_offset - self.t_onset

    @property
    def direction(self) -> str:
        """'antegrade' (v > 0, proximal to distal) or 'retrograde' for a propagating event, else ''."""
        if self.kind != "propagating":
            return ""
        return "antegrade" if self.velocity > 0 else "retrograde"

    def line(self) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """The fitted propagation line ((t_a, t_b), (z_a, z_b)) over the sensors covered, or None (< 2 sensors)."""
        if self.n_sensors < 2 or not np.isfinite(self.t_c):
            return None
        za, zb = float(self.z.min()), float(self.z.max())
        slope = 0.0 if np.isinf(self.velocity) else 1.0 / self.velocity
        return (self.t_c + (za - self.z_c) * slope, self.t_c + (zb - self.z_c) * slope), (za, zb)

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "direction": self.direction, "n_sensors": self.n_sensors,
                "extent_cm": self.extent_cm, "velocity_cm_s": json_number(self.velocity), "amplitude_kPa": self.amplitude,
                "amplitude_max_kPa": self.amplitude_max, "duration_s": json_number(self.duration),
                "t_onset_s": float(self.t_onset.min()), "z_cm": [float(self.z.min()), float(self.z.max())],
                "residual_s": json_number(self.residual_s), "truncated": self.truncated}


def json_number(x: float) -> float | str:
    """JSON-safe number: inf/nan as strings."""
    return float(x) if np.isfinite(x) else str(float(x))


def sensor_baseline(p: np.ndarray, polarity: int = 1, percentile: float = 10.0) -> np.ndarray:
    """Per sensor (n_z,): the ``percentile`` of the excursion ``polarity * p`` over time (kPa, excursion frame)."""
    return np.percentile(polarity * np.atleast_2d(np.asarray(p, dtype=float)), percentile, axis=0)


def rise_above_baseline(p, polarity, baseline, baseline_percentile) -> np.ndarray:
    """The excursion ``polarity * p`` above each sensor's baseline (kPa, (n_t, n_z)): ``baseline`` (kPa) given, or
    the ``baseline_percentile`` of the excursion over time."""
    q = polarity * np.atleast_2d(np.asarray(p, dtype=float))
    if baseline is None:
        b = np.percentile(q, baseline_percentile, axis=0)
    else:
        b = polarity * np.broadcast_to(np.asarray(baseline, dtype=float), (q.shape[1],))
    return q - b[None, :]


def envelope(p: np.ndarray, polarity: int = 1, baseline=None, baseline_percentile: float = 10.0) -> np.ndarray:
    """Per sensor the largest excursion above its baseline over the record (kPa, (n_z,))."""
    return rise_above_baseline(p, polarity, baseline, baseline_percentile).max(axis=0)


def _cross(t, r, i, j, level) -> float:
    """Time where r crosses ``level`` between samples i and j (linear)."""
    if r[j] == r[i]:
        return float(t[j])
    return float(t[i] + (level - r[i]) / (r[j] - r[i]) * (t[j] - t[i]))


def _peak(t, r, lo, hi) -> tuple[float, float, int]:
    """(time, value, index) of the maximum of r over samples lo..hi, refined by the parabola through three samples."""
    i = lo + int(np.argmax(r[lo:hi + 1]))
    if 0 < i < r.size - 1 and r[i - 1] <= r[i] >= r[i + 1]:
        tt, rr = t[i - 1:i + 2] - t[i], r[i - 1:i + 2]
        a, b, c = np.polyfit(tt, rr, 2)
        if a < 0:
            tv = -b / (2 * a)
            if tt[0] <= tv <= tt[2]:
                return float(t[i] + tv), float(c - b * b / (4 * a)), i
    return float(t[i]), float(r[i]), i


def _fwhm(t, r, i, amp) -> float:
    """Time the trace r stays above amp / 2 around its peak sample i (s), nan if the record ends first."""
    half = 0.5 * amp
    left = np.nonzero(r[:i] < half)[0]
    right = np.nonzero(r[i + 1:] < half)[0]
    if not left.size or not right.size:
        return float("nan")
    a, b = left[-1], i + 1 + right[0]
    return _cross(t, r, b - 1, b, half) - _cross(t, r, a, a + 1, half)


def detect_events(t, z, p, *, polarity: int = 1, level: float | None = None, level_fraction: float = 0.25,
                  baseline=None, baseline_percentile: float = 10.0, timing: str = "onset", min_sensors: int = 3,
                  v_simultaneous: float = 50.0) -> list[Event]:
    """The contraction events of the map p (kPa, (len(t), len(z))), in order of onset (see the module docstring).

    ``level``: the isobaric contour (kPa above each sensor's baseline), default ``level_fraction`` of the largest
    rise of the map. ``baseline``: kPa (scalar or per sensor) instead of the ``baseline_percentile`` of each trace.
    ``timing``: fit the velocity to the onsets ("onset") or to the peaks ("peak").
    """
    t = np.asarray(t, dtype=float)
    z = np.asarray(z, dtype=float)
    r = rise_above_baseline(p, polarity, baseline, baseline_percentile)
    if r.shape != (t.size, z.size):
        raise ValueError(f"p must have shape (len(t), len(z)) = {(t.size, z.size)}, got {r.shape}")
    if timing not in ("onset", "peak"):
        raise ValueError(f"timing must be 'onset' or 'peak', got {timing!r}")
    if t.size < 2:
        return []
    top = float(r.max())
    if level is None:
        if top <= 0:
            return []
        level = level_fraction * top
    if not level > 0:
        raise ValueError(f"the isobaric level must be > 0 kPa, got {level}")
    from scipy import ndimage

    labels, n = ndimage.label(r >= level, structure=np.ones((3, 3), dtype=int))
    dt = float(np.median(np.diff(t)))
    order = np.argsort(z)
    events = []
    for lab in range(1, n + 1):
        cols = [k for k in order if np.any(labels[:, k] == lab)]
        on, off, tp, amp, fw, known = [], [], [], [], [], []
        truncated = False
        for k in cols:
            rows = np.nonzero(labels[:, k] == lab)[0]
            i0, i1 = int(rows[0]), int(rows[-1])
            rk = r[:, k]
            truncated |= i0 == 0 or i1 == t.size - 1
            on.append(_cross(t, rk, i0 - 1, i0, level) if i0 > 0 else float(t[0]))
            off.append(_cross(t, rk, i1, i1 + 1, level) if i1 < t.size - 1 else float(t[-1]))
            tpk, a, ip = _peak(t, rk, i0, i1)
            tp.append(tpk)
            amp.append(a)
            fw.append(_fwhm(t, rk, ip, a))
            known.append(i0 > 0 if timing == "onset" else 0 < ip < t.size - 1)
        sensors = np.array(cols, dtype=int)
        zz = z[sensors]
        on, off, tp = np.array(on), np.array(off), np.array(tp)
        times = on if timing == "onset" else tp
        # sensors whose onset (peak) lies before the record began are left out of the fit: their time is unknown
        known = np.array(known) if sum(known) >= 2 else np.ones(len(cols), dtype=bool)
        v, t_c, z_c, res = _fit(zz[known], times[known])
        kind = _classify(zz, times, known, v, dt, min_sensors, v_simultaneous)
        events.append(Event(lab, sensors, zz, on, off, tp, np.array(amp), np.array(fw), v, t_c, z_c, res, kind,
                            bool(truncated)))
    events.sort(key=lambda e: (float(e.t_onset.min()), float(e.z.min())))
    return events


def _fit(z, times) -> tuple[float, float, float, float]:
    """Least squares t = t_c + (z - z_c) / v: (v (cm/s), t_c (s), z_c (cm), rms residual (s))."""
    if z.size < 2:
        return float("nan"), float(times.mean()), float(z.mean()), float("nan")
    z_c, t_c = float(z.mean()), float(times.mean())
    dz = z - z_c
    slope = float(np.dot(dz, times - t_c) / np.dot(dz, dz))  # s/cm
    res = float(np.sqrt(np.mean((times - t_c - slope * dz) ** 2)))
    scale = max(float(np.abs(times - t_c).max()), 1.0)
    v = float("inf") if abs(slope) * float(np.abs(dz).max()) <= 1e-12 * scale else 1.0 / slope
    return v, t_c, z_c, res


def _classify(z, times, known, v, dt, min_sensors, v_simultaneous) -> str:
    if z.size < min_sensors:
        return "isolated"
    if not np.isfinite(v) or abs(v) >= v_simultaneous:
        return "simultaneous"
    d = np.diff(times[known][np.argsort(z[known])])
    tol = 0.5 * dt
    return "propagating" if np.all(d >= -tol) or np.all(d <= tol) else "non-propagating"


def summarize(events: Iterable[Event]) -> dict[str, Any]:
    """Counts per kind and the means (amplitude kPa, duration s, velocity and extent of the propagating events)."""
    ev = list(events)
    prop = [e for e in ev if e.kind == "propagating"]
    dur = [e.duration for e in ev if np.isfinite(e.duration)]

    def mean(xs):
        return float(np.mean(xs)) if len(xs) else float("nan")

    out = {"events": len(ev), **{k: sum(e.kind == k for e in ev) for k in KINDS},
           "truncated": sum(e.truncated for e in ev),
           "amplitude_kPa": mean([e.amplitude for e in ev]), "duration_s": mean(dur),
           "velocity_cm_s": mean([e.velocity for e in prop]), "extent_cm": mean([e.extent_cm for e in prop]),
           "antegrade": sum(e.direction == "antegrade" for e in prop),
           "retrograde": sum(e.direction == "retrograde" for e in prop)}
    return out


def event_lines(events: Iterable[Event]) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The fitted propagation lines of the events that have one (for ``plot_hrm(..., lines=...)``)."""
    return [ln for ln in (e.line() for e in events) if ln is not None]
