"""Shared plumbing of the EP benchmarks: each script rewrites its own section of docs/benchmarks/ep.md in place
(``report.write_section``), so the scripts can be rerun one at a time; recorded runs are reused (:func:`cached_run`)."""

from __future__ import annotations

from pathlib import Path

import report
from report import figure_path, machine

__all__ = ["HEADER", "cached_run", "figure_path", "machine", "write_section"]

HEADER = """# Electrophysiology benchmarks

Scripts `benchmarks/ep_*.py` (each rewrites its own section below). Machine: 2 cores shared with other agents'
jobs at the time of measurement, so timings are indicative (measured wall-clock, serial, DOLFINx 0.11, PETSc 3.25).
Model and choices: docs/model/ep.md. Table 1 parameters, eps_i(z) from 0.08 (z = 0) to 0.057 1/s (z = L),
dt = 0.1 s, consistent mass and MUMPS LU unless stated.
"""


def write_section(name: str, text: str) -> None:
    """Replace (or append) the section ``name`` of docs/benchmarks/ep.md with ``text``."""
    report.write_section("ep", name, text, HEADER)


def cached_run(path: Path, t_end: float, rerun: bool = False) -> dict | None:
    """The arrays of a recorded run ``path`` (.npz with a time array ``t``) when it reaches ``t_end`` (s) and
    ``rerun`` is not asked for, else None."""
    import numpy as np

    if rerun or not path.exists():
        return None
    with np.load(path) as d:
        out = {k: d[k] for k in d.files}
    return out if float(out["t"][-1]) >= t_end - 1e-9 else None

