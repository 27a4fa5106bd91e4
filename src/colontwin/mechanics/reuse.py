"""When the lagged Newton solver re-factorises: the re-solve :class:`Strategy` and the :class:`ReusePolicy`
(docs/model/mechanics.md, 'Nonlinear solver strategy'). Residual tolerances in kPa cm^2."""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Strategy(str, enum.Enum):
    """How a warm re-solve uses the lagged LU factorisation (compares equal to its string value)."""

    KRYLOV = "krylov"  # current Jacobian, GMRES preconditioned by the lagged LU
    CHORD = "chord"  # the lagged LU is the Jacobian (modified Newton)
    NEWTON = "newton"  # a fresh LU every iteration
    MATFREE = "matfree"  # as krylov, GMRES' operator the Jacobian's action (colontwin.mechanics.action), no matrix


@dataclass(frozen=True)
class ReusePolicy:
    """When to re-factorise, and the re-solve tolerance.

    ``refactor_ratio`` (chord): re-factorise when ||R_k|| > refactor_ratio ||R_{k-1}||; ``max_krylov`` (krylov):
    re-factorise when GMRES needs more iterations; ``resolve_atol`` (kPa cm^2): warm re-solves with a kept LU stop at
    ||R|| < resolve_atol when that is looser than snes_atol (None: every run to snes_rtol/snes_atol).
    """

    strategy: Strategy = Strategy.KRYLOV
    refactor_ratio: float = 0.5
    max_krylov: int = 25
    resolve_atol: float | None = 1e-6

    def __post_init__(self):
        choices = tuple(s.value for s in Strategy)
        if self.strategy not in choices:
            raise ValueError(f"strategy must be one of {choices}, got {self.strategy!r}")
        object.__setattr__(self, "strategy", Strategy(self.strategy))
        if not 0.0 < self.refactor_ratio < 1.0:
            raise ValueError("refactor_ratio must lie in (0, 1)")
        object.__setattr__(self, "refactor_ratio", float(self.refactor_ratio))
        object.__setattr__(self, "max_krylov", int(self.max_krylov))
        if self.resolve_atol is not None:
            if not self.resolve_atol > 0.0:
                raise ValueError(f"resolve_atol must be positive or None, got {self.resolve_atol!r}")
            object.__setattr__(self, "resolve_atol", float(self.resolve_atol))
