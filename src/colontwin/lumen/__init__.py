"""Luminal content: axisymmetric lubrication flow in the deforming lumen (docs/model/lumen.md).

``LubricationLumen`` (finite volumes in z, one solve per communication step), ``Rheology`` (Newtonian or power
law, optional concentric catheter), semi-analytic references in ``colontwin.lumen.analytic``. numpy/scipy only.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from colontwin.lumen.conductance import Rheology, annulus_factor
from colontwin.lumen.grid import End, LumenStep, cell_centres
from colontwin.lumen.lubrication import LubricationLumen

__all__ = ["End", "LubricationLumen", "LumenStep", "Rheology", "annulus_factor", "cell_centres",
           "lumen_from_parameters"]


def lumen_from_parameters(r0, overrides: Mapping[str, Any] | None = None, *, length: float = 50.0,
                          t0: float = 0.0) -> LubricationLumen:
    """A lumen on ``n_profile`` cell centres of [0, length] (cm) from the ``lumen`` parameter group.

    ``r0`` (cm) is the rest radius: a scalar (uniform) or one value per station."""
    import numpy as np

    from colontwin.parameters import resolve

    ps = resolve("lumen", overrides)
    z = cell_centres(length, ps.n_profile)
    r0 = np.broadcast_to(np.asarray(r0, dtype=float), z.shape)
    ends = {side: End(getattr(ps, f"{side}_end"), getattr(ps, f"p_{side}"), getattr(ps, f"{side}_compliance"))
            for side in ("proximal", "distal")}
    return LubricationLumen(z, r0, viscosity=ps.viscosity, rheology=ps.rheology, flow_index=ps.flow_index,
                            shear_rate_ref=ps.shear_rate_ref, catheter_radius=ps.catheter_radius, h_min=ps.h_min,
                            t0=t0, time_scheme=ps.time_scheme, **ends)
