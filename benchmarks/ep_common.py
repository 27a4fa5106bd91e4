"""Shared plumbing of the EP benchmarks: each script rewrites its own section of docs/benchmarks/ep.md in place
(between ``<!-- name:begin -->`` and ``<!-- name:end -->``), so the scripts can be rerun one at a time."""

from __future__ import annotations

import os
import platform
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "benchmarks" / "ep.md"
FIG = ROOT / "docs" / "figures"

HEADER = """# Electrophysiology benchmarks

Scripts `benchmarks/ep_*.py` (each rewrites its own section below). Machine: 2 cores shared with other agents'
jobs at the time of measurement, so timings are indicative (measured wall-clock, serial, DOLFINx 0.11, PETSc 3.25).
Model and choices: docs/model/ep.md. Table 1 parameters, eps_i(z) from 0.08 (z = 0) to 0.057 1/s (z = L),
dt = 0.1 s, consistent mass and MUMPS LU unless stated.
"""


def machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} cores (shared), Python {platform.python_version()}"


def write_section(name: str, text: str) -> None:
    """Replace (or append) the section ``name`` of docs/benchmarks/ep.md with ``text``."""
    DOC.parent.mkdir(parents=True, exist_ok=True)
    doc = DOC.read_text() if DOC.exists() else HEADER
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    block = f"{begin}\n{text.rstrip()}\n{end}"
    if begin in doc and end in doc:
        doc = doc[: doc.index(begin)] + block + doc[doc.index(end) + len(end):]
    else:
        doc = doc.rstrip() + "\n\n" + block + "\n"
    DOC.write_text(doc)


def figure_path(name: str) -> Path:
    FIG.mkdir(parents=True, exist_ok=True)
    return FIG / name


def cached_run(path: Path, t_end: float, rerun: bool = False) -> dict | None:
    """The arrays of a recorded run ``path`` (.npz with a time array ``t``) when it reaches ``t_end`` (s) and
    ``rerun`` is not asked for, else None."""
    import numpy as np

    if rerun or not path.exists():
        return None
    with np.load(path) as d:
        out = {k: d[k] for k in d.files}
    return out if float(out["t"][-1]) >= t_end - 1e-9 else None

