"""What every benchmark script writes, written once: its part of the benchmark docs and its figures.

* :func:`write_part` rewrites a whole part ``docs/benchmarks/<topic>.md`` (a script that owns its part);
* :func:`write_section` rewrites one section of a part shared by several scripts, between the markers
  ``<!-- name:begin -->`` and ``<!-- name:end -->`` (appended when absent), so the scripts can be rerun one at a
  time;
* :func:`figure_path` is where a figure goes (``docs/figures/``), :func:`machine` the line that says where it ran.

``tools/assemble_docs.py`` then assembles ``docs/benchmarks.md`` from the parts.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PARTS = ROOT / "docs" / "benchmarks"
FIG = ROOT / "docs" / "figures"


def part_path(topic: str) -> Path:
    """``docs/benchmarks/<topic>.md``."""
    return PARTS / f"{topic}.md"


def write_part(topic: str, text: str) -> Path:
    """Write ``text`` (one trailing newline) as the whole part ``docs/benchmarks/<topic>.md``; returns its path."""
    path = part_path(topic)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.rstrip("\n") + "\n")
    return path


def write_section(topic: str, name: str, text: str, header: str | None = None) -> Path:
    """Replace the section ``name`` of ``docs/benchmarks/<topic>.md`` with ``text`` (appended when absent; a new
    part starts with ``header``, default ``# <Topic> benchmarks``); returns the part's path."""
    path = part_path(topic)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = path.read_text() if path.exists() else (header or f"# {topic.capitalize()} benchmarks\n")
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    block = f"{begin}\n{text.rstrip()}\n{end}"
    if begin in doc and end in doc:
        doc = doc[: doc.index(begin)] + block + doc[doc.index(end) + len(end):]
    else:
        doc = doc.rstrip() + "\n\n" + block + "\n"
    path.write_text(doc)
    return path


def figure_path(name: str) -> Path:
    """``docs/figures/<name>`` (the folder made if missing)."""
    FIG.mkdir(parents=True, exist_ok=True)
    return FIG / name


def machine() -> str:
    """Where it ran: architecture, cores, Python."""
    return f"{platform.machine()}, {os.cpu_count()} cores (shared), Python {platform.python_version()}"
