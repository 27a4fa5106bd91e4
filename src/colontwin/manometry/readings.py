"""The two readings of a run folder (``colontwin.coupling.recorder`` layout) as maps: the catheter's (``hrm.csv``) and
the Lame estimate (``hrm_lame.csv``), with the polarity of a contraction in each (:data:`READINGS`).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

#: reading name -> (CSV of the run folder, polarity of a contraction in it)
READINGS = {"catheter": ("hrm.csv", +1), "lame": ("hrm_lame.csv", -1)}


@dataclass(frozen=True)
class Reading:
    """One reading of a run folder: t (s), z (cm), p (kPa, (n_t, n_z)), the polarity of a contraction in it."""

    t: np.ndarray
    z: np.ndarray
    p: np.ndarray
    name: str  # "catheter" or "lame"
    polarity: int
    path: Path
    summary: dict[str, Any] = field(default_factory=dict)


class ReadingError(ValueError):
    """A run folder without the reading asked for (message names the folder and the file)."""


def load_reading(run_dir: str | Path, reading: str = "catheter") -> Reading:
    """The ``reading`` ("catheter" or "lame") of a run folder (``colontwin.coupling.recorder`` layout).

    "catheter" is ``hrm.csv`` of a run with a lumen; "lame" is ``hrm_lame.csv``, or ``hrm.csv`` of a run without a
    lumen (then its summary says the reading is the Lame estimate). Sensor positions from ``summary.json``
    (``sensor_z_cm``), else the 36 cell centres of a 50 cm tube. Raises :class:`ReadingError`."""
    from colontwin.manometry.hrm import read_hrm_csv

    if reading not in READINGS:
        raise ReadingError(f"unknown reading {reading!r}: 'catheter' or 'lame'")
    d = Path(run_dir)
    if not (d / "hrm.csv").is_file():
        raise ReadingError(f"{d}: no hrm.csv (not a run folder, or the run wrote nothing yet)")
    summary: dict[str, Any] = {}
    if (d / "summary.json").is_file():
        try:
            summary = json.loads((d / "summary.json").read_text())
        except json.JSONDecodeError as exc:
            raise ReadingError(f"{d / 'summary.json'}: not JSON ({exc})") from None
    lame_only = "lame" in str(summary.get("reading", "")).lower()
    fname, polarity = READINGS[reading]
    if reading == "catheter" and lame_only:
        raise ReadingError(f"{d}: the run has no lumen, its hrm.csv is the Lame estimate; use --reading lame")
    if reading == "lame" and not (d / fname).is_file():
        if not lame_only:
            raise ReadingError(f"{d}: no {fname} (and summary.json does not say hrm.csv is the Lame estimate)")
        fname = "hrm.csv"
    path = d / fname
    try:
        t, p = read_hrm_csv(path)
    except (ValueError, OSError) as exc:
        raise ReadingError(f"{path}: not an HRM CSV ({' '.join(str(exc).split())})") from None
    if t.size < 2:
        raise ReadingError(f"{path}: {t.size} row(s); a map needs at least 2")
    z = summary.get("sensor_z_cm")
    if z is not None and len(z) == p.shape[1]:
        z = np.asarray(z, dtype=float)
    else:
        from colontwin.manometry.sensors import sensor_z

        z = sensor_z(50.0, p.shape[1])
        log.debug("%s: sensor positions from a 50 cm tube (summary.json has none for %d sensors)", d, p.shape[1])
    return Reading(t, z, p, reading, polarity, path, summary)
