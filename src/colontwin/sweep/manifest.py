"""``DIR/sweep.json``: what a sweep submitted and what finished, rewritten atomically at every change.

The sweep's client is its only writer. Each write goes to a temporary file in ``DIR``, is synced and renamed over
``sweep.json`` (``os.replace``), so a sweep killed at any moment leaves the previous or the new manifest, never half
of one. It holds the sweep's settings (scenes, grid, common ``--set``, preset, driver, ranks, retries: what
``colontwin sweep --resume DIR`` needs) and per run its :class:`colontwin.sweep.grid.RunSpec` with ``status``
(``pending``, ``submitted``, ``completed``, ``failed``), ``attempts`` (worker processes that started it), wall time
(s), exit status and error.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from colontwin.sweep.errors import SweepError
from colontwin.sweep.grid import RunSpec

NAME = "sweep.json"
VERSION = 1


class Manifest:
    """The manifest of the sweep in ``folder``: ``settings`` and ``runs`` (name -> record)."""

    def __init__(self, folder: str | Path, settings: dict[str, Any], runs: dict[str, dict[str, Any]]):
        self.folder = Path(folder)
        self.settings = settings
        self.runs = runs

    @property
    def path(self) -> Path:
        return self.folder / NAME

    @classmethod
    def create(cls, folder: str | Path, settings: dict[str, Any], specs: list[RunSpec]) -> Manifest:
        runs = {s.name: {**s.as_dict(), "status": "pending", "attempts": 0, "wall_s": None, "returncode": None,
                         "error": None} for s in specs}
        m = cls(folder, settings, runs)
        m.save()
        return m

    @classmethod
    def load(cls, folder: str | Path) -> Manifest:
        path = Path(folder) / NAME
        if not path.is_file():
            raise SweepError(f"--resume {folder}: no {NAME} (not a sweep folder)")
        try:
            data = json.loads(path.read_text())
        except (ValueError, OSError) as exc:
            raise SweepError(f"{path}: not a sweep manifest ({exc})") from None
        if data.get("version") != VERSION:
            raise SweepError(f"{path}: manifest version {data.get('version')!r}, this colontwin reads {VERSION}")
        return cls(folder, data["settings"], data["runs"])

    def specs(self) -> list[RunSpec]:
        return [RunSpec.from_dict(name, r) for name, r in self.runs.items()]

    def update(self, name: str, **fields: Any) -> None:
        """Set ``fields`` of run ``name`` and rewrite the manifest."""
        self.runs[name].update(fields)
        self.save()

    def save(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = self.folder / f".{NAME}.tmp{os.getpid()}"
        with open(tmp, "w") as f:
            json.dump({"version": VERSION, "settings": self.settings, "runs": self.runs}, f, indent=1)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
