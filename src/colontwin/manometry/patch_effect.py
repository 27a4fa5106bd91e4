"""The patch's imprint on an HRM map against a healthy map: the peak ratio at the patch sensors and the gap (depth,
ratio, width) in the pressure bands. Definitions in :mod:`colontwin.manometry.metrics`. z in cm, p in kPa.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from colontwin.manometry.events import envelope, json_number


@dataclass(frozen=True)
class PatchEffect:
    """The patch's imprint on a map against a healthy map (kPa, cm); see :func:`patch_effect`."""

    sensors: np.ndarray  # indices of the patch sensors
    peak_ratio: float
    sensor_ratios: np.ndarray  # A_k / A_ref,k at the patch sensors
    z_gap_cm: float
    depth_kPa: float  # A_ref - A at z_gap (> 0: a gap, < 0: an excess)
    depth_ratio: float  # A / A_ref at z_gap
    width_cm: float  # full width at half depth

    def as_dict(self) -> dict[str, Any]:
        return {"patch_sensors": [int(k) + 1 for k in self.sensors], "peak_ratio": json_number(self.peak_ratio),
                "gap_z_cm": self.z_gap_cm, "gap_depth_kPa": self.depth_kPa, "gap_depth_ratio": json_number(self.depth_ratio),
                "gap_width_cm": self.width_cm}


def patch_sensors(z, center_z: float, r_max: float) -> np.ndarray:
    """Indices of the sensors within the patch's axial extent |z - center_z| <= r_max (cm)."""
    return np.nonzero(np.abs(np.asarray(z, dtype=float) - center_z) <= r_max + 1e-9)[0]


def patch_effect(z, p, p_ref, center_z: float, r_max: float, *, polarity: int = 1, baseline_percentile: float = 10.0,
                 search_cm: float | None = None) -> PatchEffect:
    """Peak ratio at the patch sensors and the gap in the pressure bands of ``p`` against the healthy ``p_ref``.

    ``p`` and ``p_ref`` (kPa, (n_t, n_z) and (n_t', n_z)) on the same sensors ``z`` (cm), e.g. the same time range;
    the patch is centred at ``center_z`` with axial semi-axis ``r_max`` (cm). The gap is sought within ``search_cm``
    (default 2 r_max) of the centre. Definitions in the module docstring."""
    z = np.asarray(z, dtype=float)
    a = envelope(p, polarity, baseline_percentile=baseline_percentile)
    a_ref = envelope(p_ref, polarity, baseline_percentile=baseline_percentile)
    if a.shape != z.shape or a_ref.shape != z.shape:
        raise ValueError(f"p and p_ref need {z.size} sensors, got {a.size} and {a_ref.size}")
    ks = patch_sensors(z, center_z, r_max)
    if not ks.size:
        raise ValueError(f"no sensor within the patch z = {center_z} +- {r_max} cm")
    with np.errstate(divide="ignore", invalid="ignore"):
        peak_ratio = float(a[ks].max() / a_ref[ks].max())
        ratios = a[ks] / a_ref[ks]
    d = a_ref - a
    near = np.nonzero(np.abs(z - center_z) <= (2 * r_max if search_cm is None else search_cm) + 1e-9)[0]
    j = int(near[np.argmax(np.abs(d[near]))])
    depth = float(d[j])
    with np.errstate(divide="ignore", invalid="ignore"):
        depth_ratio = float(a[j] / a_ref[j])
    width = _half_width(z, d * np.sign(depth), j) if depth != 0 else 0.0
    return PatchEffect(ks, peak_ratio, ratios, float(z[j]), depth, depth_ratio, width)


def _half_width(z, d, j) -> float:
    """Full width (cm) of the run of sensors around j where d >= d[j] / 2, edges interpolated linearly."""
    half = 0.5 * d[j]
    lo = j
    while lo > 0 and d[lo - 1] >= half:
        lo -= 1
    hi = j
    while hi < z.size - 1 and d[hi + 1] >= half:
        hi += 1
    left = z[lo] if lo == 0 else z[lo - 1] + (half - d[lo - 1]) / (d[lo] - d[lo - 1]) * (z[lo] - z[lo - 1])
    right = z[hi] if hi == z.size - 1 else z[hi] + (d[hi] - half) / (d[hi] - d[hi + 1]) * (z[hi + 1] - z[hi])
    return float(right - left)
