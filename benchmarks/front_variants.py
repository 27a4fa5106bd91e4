"""The work-precision front's variants (benchmarks/front.py): the healthy scene on a preset with a communication step
and scene overrides, run over T = T_END s after the warm-up, errors over t in [T_SKIP, T] against the reference in
:data:`REFERENCE`; runs go to :data:`OUT`."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "benchmarks" / "reference" / "healthy"
OUT = ROOT / "out" / "front"
T_END, T_SKIP = 20.0, 2.0


@dataclass(frozen=True)
class Variant:
    """One point of the front: the healthy scene on ``preset`` with communication step ``H`` (s) and the scene
    overrides ``sets`` (section -> key -> value); ``t_end`` shorter than T for the expensive baselines."""

    name: str
    preset: str
    H: float
    sets: dict = field(default_factory=dict)
    t_end: float = T_END
    note: str = ""


VARIANTS = [
    Variant("q-P2-H0.4", "quick", 0.4, note="the catalogue's healthy run today (quick, P2/P1, H = 0.4 s); in the recorded table it ran while the "
                 "reference run shared the cores (its wall time ~1.5-2x a quiet machine's)"),
    Variant("q-P2-H0.8", "quick", 0.8, note="`make demo`'s H; ran beside the reference run, like q-P2-H0.4"),
    Variant("q-P2-H0.2", "quick", 0.2),
    Variant("q-P1-H0.8", "quick", 0.8, {"mechanics": {"element": "P1P1"}}),
    Variant("q-P1-H0.4", "quick", 0.4, {"mechanics": {"element": "P1P1"}}),
    Variant("q-P1-H0.2", "quick", 0.2, {"mechanics": {"element": "P1P1"}}),
    Variant("q-P1-H0.1", "quick", 0.1, {"mechanics": {"element": "P1P1"}},
            note="H = the EP step: the finest time resolution of the wall motion"),
    Variant("d-P1-H0.4", "default", 0.4, {"mechanics": {"element": "P1P1"}}),
    Variant("d-P1-H0.2", "default", 0.2, {"mechanics": {"element": "P1P1"}}),
    Variant("q-P2-H0.4-epd", "quick", 0.4, {"ep": {"mesh_preset": "default"}},
            note="the EP on the default mesh (the reference's), u_s interpolated to the quick mechanics nodes each "
                 "step (`[ep] mesh_preset`, docs/model.md, Coupling); compare q-P2-H0.4. The -epd rows ran later, "
                 "with Eisenstat-Walker forcing the default (more, cheaper Newton iterations: quick P1/P1 with the EP "
                 "on quick now takes 312 iterations in 20 s, 6.2 per step, against 250 in the q-P1-H0.4 row) and "
                 "under another load: their Newton counts and wall times are not comparable with the older rows'; "
                 "the EP mesh itself leaves the mechanics' work unchanged (docs/benchmarks.md, 'EP mesh')"),
    Variant("q-P2-H0.8-epd", "quick", 0.8, {"ep": {"mesh_preset": "default"}},
            note="`make demo`'s H with the EP on the default mesh; compare q-P2-H0.8"),
    Variant("q-P1-H0.4-epd", "quick", 0.4, {"mechanics": {"element": "P1P1"}, "ep": {"mesh_preset": "default"}},
            note="the EP on the default mesh; compare q-P1-H0.4"),
    Variant("q-ax-H0.4", "quick", 0.4, {"mechanics": {"model": "axisymmetric"}},
            note="the axisymmetric (r, z) mechanics (n_r = 4) on the quick preset's EP (benchmarks/mech_axisymmetric.py)"),
    Variant("d-ax-H0.4", "default", 0.4, {"mechanics": {"model": "axisymmetric"}},
            note="the axisymmetric (r, z) mechanics (n_r = 4) on the default preset's EP"),
    Variant("f-ax-H0.4", "fine", 0.4, {"mechanics": {"model": "axisymmetric"}},
            note="the axisymmetric (r, z) mechanics (n_r = 4) on the fine preset's EP (EP on fine: 8 s of 230 s in "
                 "the section reference's loop)"),
    Variant("q-ax-H0.4-epf", "quick", 0.4, {"mechanics": {"model": "axisymmetric"}, "ep": {"mesh_preset": "fine"}},
            note="the section (n_r = 4) with the EP on the fine mesh, exchanging at the quick mesh's nodes (u_s "
                 "interpolated fine -> quick -> ring means at the section's nodes): `colontwin run healthy --quick`"),
    Variant("d-ax-H0.4-epf", "default", 0.4, {"mechanics": {"model": "axisymmetric"}, "ep": {"mesh_preset": "fine"}},
            note="the same exchanging at the default mesh's nodes: `colontwin run healthy`"),
    Variant("f-ax-H0.2", "fine", 0.2, {"mechanics": {"model": "axisymmetric"}}, note="f-ax at H = 0.2 s (catheter)"),
    Variant("f-ax-H0.1", "fine", 0.1, {"mechanics": {"model": "axisymmetric"}},
            note="f-ax at H = dt = 0.1 s (catheter)"),
    Variant("f-ax-H0.1-chord", "fine", 0.1, {"mechanics": {"model": "axisymmetric", "solver": "chord"}},
            note="f-ax-H0.1 with the 'chord' solver (the lagged LU as the Jacobian): the catalogue's healthy"),
    Variant("q-P2-H0.4-paper", "quick", 0.4, {"mechanics": {"solver": "paper"}}, t_end=4.0,
            note="solver 'paper' (full Newton, fresh LU each iteration), first 4 s only: the speed ratio"),
]
