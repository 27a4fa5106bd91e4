"""The bio-printed patch on the colon's inner wall (Section 4.1, Fig. 3): its shape, exact volume and outline.

The patch is the set of wall points

    (dz / r_max)^2 + (r_i dphi / r_min)^2 <= 1,    r_i <= r <= r_i + h,

with dz = z - center_z and dphi the angle from ``center_angle`` (so the semi-axes are measured along the inner
surface: r_max axial, r_min as arc length at r_i). Its lateral boundary is ruled by radial lines; its exact volume is
pi r_min r_max h (1 + h / (2 r_i)), i.e. 6 % above pi r_min r_max h for the paper's patch (h = 0.3, r_i = 2.5).
:mod:`colontwin.geometry` meshes the tube with it (a conforming sub-volume bounded by two :func:`_patch_outline`
wires); lengths in cm.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

_SPLINE_POINTS = 96  # control points of the patch outline (interpolating periodic cubic B-spline)


def _positive(name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"parameter {name!r} must be a number, got {value!r}") from None
    if not math.isfinite(x) or x <= 0.0:
        raise ValueError(f"parameter {name!r} must be a positive finite length (cm), got {value!r}")
    return x


@dataclass(frozen=True)
class PatchSpec:
    """Elliptic patch on the inner wall. Semi-axes measured along the inner surface (cm): ``r_max`` axial,
    ``r_min`` circumferential (arc length at r_i); ``thickness`` h radial (cm); ``center_z`` (cm);
    ``center_angle`` (degrees, from +x towards +y)."""

    r_min: float = 2.0
    r_max: float = 3.0
    thickness: float = 0.3
    center_z: float = 25.0
    center_angle: float = 0.0

    def __post_init__(self) -> None:
        for name in ("r_min", "r_max", "thickness"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        for name in ("center_z", "center_angle"):
            x = float(getattr(self, name))
            if not math.isfinite(x):
                raise ValueError(f"parameter {name!r} must be finite, got {x}")
            object.__setattr__(self, name, x)

    @classmethod
    def coerce(cls, patch: "PatchSpec | Mapping[str, Any] | None") -> "PatchSpec | None":
        """Accept a PatchSpec, a mapping with (a subset of) its fields, or None."""
        if patch is None or isinstance(patch, PatchSpec):
            return patch
        if isinstance(patch, Mapping):
            known = {f.name for f in dataclasses.fields(cls)}
            unknown = set(patch) - known
            if unknown:
                raise ValueError(f"unknown patch parameter(s): {sorted(unknown)}; known: {sorted(known)}")
            return cls(**patch)
        raise ValueError(f"parameter 'patch' must be a PatchSpec, a mapping or None, got {patch!r}")

    def volume(self, inner_radius: float) -> float:
        """Exact volume (cm^3) of the patch set: pi r_min r_max h (1 + h / (2 r_i))."""
        h = self.thickness
        return math.pi * self.r_min * self.r_max * h * (1.0 + h / (2.0 * inner_radius))


def _patch_outline(occ, patch: PatchSpec, ri: float, radius: float) -> int:
    """Wire of the patch outline lifted radially to ``radius``: an interpolating periodic cubic B-spline.

    The control points are solved once in unit-radius xy coordinates; scaling xy by ``radius`` gives every outline
    the same parametrisation, so the ruled surface between two outlines consists of exactly radial lines."""
    n = _SPLINE_POINTS
    t = 2.0 * np.pi * np.arange(n) / n
    phi = math.radians(patch.center_angle) + (patch.r_min / ri) * np.sin(t)
    X = np.stack([np.cos(phi), np.sin(phi), patch.center_z + patch.r_max * np.cos(t)], axis=1)
    i = np.arange(n)
    A = np.zeros((n, n))
    A[i, i] = 4.0 / 6.0
    A[i, (i - 1) % n] = 1.0 / 6.0
    A[i, (i + 1) % n] = 1.0 / 6.0
    C = np.linalg.solve(A, X)  # uniform cubic B-spline: curve(knot_i) = (C_{i-1} + 4 C_i + C_{i+1}) / 6 = X_i
    pts = [occ.addPoint(radius * c[0], radius * c[1], c[2]) for c in C]
    curve = occ.addBSpline(pts + [pts[0]], degree=3)
    return occ.addWire([curve])
