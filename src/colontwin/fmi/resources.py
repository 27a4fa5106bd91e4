"""The resources packed in a :class:`~colontwin.fmi.fields.FieldSlave`'s FMU: the folder (the host passes a file URI),
a file in it, and the build configuration :data:`CONFIG_RESOURCE` written by :func:`colontwin.fmi.build.build_fmu`.
"""

from __future__ import annotations

import json
from pathlib import Path
from urllib.parse import unquote, urlparse

#: Resource written by :func:`colontwin.fmi.build.build_fmu` from its ``config`` argument.
CONFIG_RESOURCE = "fmu_config.json"


class Resources:
    """Mixin of FieldSlave: needs pythonfmu's ``resources`` and a ``_config`` cache (None until read)."""

    @property
    def config(self) -> dict:
        """The build configuration (``fmu_config.json`` in the resources; {} when absent)."""
        if self._config is None:
            path = self.resource_path(CONFIG_RESOURCE, must_exist=False)
            self._config = json.loads(path.read_text()) if path.is_file() else {}
        return self._config

    def resource_path(self, *parts: str, must_exist: bool = True) -> Path:
        """A file packed in the FMU's ``resources/`` folder (FileNotFoundError listing what is there)."""
        root = self.resources_dir()
        path = root.joinpath(*parts)
        if must_exist and not path.exists():
            have = sorted(p.name for p in root.iterdir()) if root.is_dir() else []
            raise FileNotFoundError(f"resource {'/'.join(parts)!r} not in {root} (has: {have})")
        return path

    def resources_dir(self) -> Path:
        """The FMU's resources folder as a path (the host passes a file URI; pythonfmu strips only 'file://')."""
        raw = str(self.resources or ".")
        if raw.startswith("file:"):
            raw = urlparse(raw).path
        path = Path(raw)
        if not path.exists() and "%" in raw:
            path = Path(unquote(raw))
        return path
