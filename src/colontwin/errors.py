"""The errors of bad input that more than one layer raises (below them all, like ``paths`` and ``mpi``).

:class:`SceneError` is raised by ``colontwin.scenes`` (file, key, value, run settings, and the run plan when a
scene asks for what a run cannot build: ``colontwin.scenes.resolve_plan``); ``colontwin.scenes.SceneError`` is
this class, and ``colontwin`` commands exit with status 2 on it.
"""

from __future__ import annotations

__all__ = ["SceneError"]


class SceneError(ValueError):
    """Bad scene input (file, key, value or run settings); the message names where and which key."""
