"""The paper's calibration tests (Appendix B) as plain functions: uniaxial tension of a cube (Table B1 sets, Fig. B1)
and the inflation of a short tube with clamped ends (Table B2, Fig. B2), each FE next to its semi-analytic curve.

Used by the ``calibration_uniaxial`` and ``calibration_inflation`` scenes (``colontwin.studies``) and by
``benchmarks/mech_calibration.py``. Stresses and pressures in kPa, lengths in cm, angles in degrees.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from colontwin.mechanics import analytic

#: The load angle beta of Appendix B (degrees from the longitudinal fibres) -> the fibre family along the load.
BETA_DIRECTION = {90.0: "c", 0.0: "l"}


@dataclass(frozen=True)
class UniaxialCurve:
    """Nominal stress P (kPa) against the stretch along the load: the semi-analytic curve (``stretch``, ``P``),
    the FE points (``stretch_fe``, ``P_fe``) and the semi-analytic values there (``P_fe_analytic``); Newton
    ``iterations`` and ``solves`` of the FE side, its wall seconds ``mechanics_s``."""

    set_name: str
    beta: float
    stretch: np.ndarray
    P: np.ndarray
    stretch_fe: np.ndarray
    P_fe: np.ndarray
    P_fe_analytic: np.ndarray
    solves: int
    iterations: int
    mechanics_s: float

    @property
    def max_rel_error(self) -> float:
        """max |P_fe / P_analytic - 1| over the FE points."""
        return float(np.max(np.abs(self.P_fe / self.P_fe_analytic - 1.0)))


def uniaxial_curve(set_name: str, beta: float, stretch_max: float = 1.5, n_fe: int = 5, n_analytic: int = 26,
                   element: str = "P1P1", cells: int = 2) -> UniaxialCurve:
    """Appendix B's uniaxial test for the Table B1 set ``set_name`` ('max', 'min') loaded at ``beta`` (90: along the
    circumferential fibres, 0: along the longitudinal ones): FE at ``n_fe`` stretches evenly spaced in
    (1, stretch_max] (:func:`colontwin.mechanics.testing.uniaxial_fe`, ``cells``^3 cubes), semi-analytic at
    ``n_analytic`` stretches in [1, stretch_max]."""
    from colontwin.mechanics.testing import uniaxial_fe

    if set_name not in analytic.TABLE_B1:
        raise ValueError(f"Table B1 has the sets {sorted(analytic.TABLE_B1)}, not {set_name!r}")
    direction = BETA_DIRECTION.get(float(beta))
    if direction is None:
        raise ValueError(f"beta must be one of {sorted(BETA_DIRECTION)} deg (load along n_l or n_c), got {beta!r}")
    params = analytic.TABLE_B1[set_name]
    lam = np.linspace(1.0, stretch_max, n_analytic)
    lam_fe = np.linspace(1.0, stretch_max, n_fe + 1)[1:]
    reports: list = []
    t0 = time.perf_counter()
    P_fe = uniaxial_fe(params, lam_fe, direction, element=element, n=cells, reports=reports)
    seconds = time.perf_counter() - t0
    return UniaxialCurve(set_name, float(beta), lam, analytic.uniaxial(lam, direction, params)[0], lam_fe, P_fe,
                         analytic.uniaxial(lam_fe, direction, params)[0], len(reports),
                         sum(r.iterations for r in reports), seconds)


@dataclass(frozen=True)
class InflationCurve:
    """Outer radius at mid-length (cm) against the luminal pressure ``p0`` (kPa): FE with clamped ends (``r_o``)
    and the long-tube plane-strain solution (``r_o_plane_strain``); Newton ``iterations`` per pressure; wall
    seconds of the mesh and solver set-up (``setup_s``) and of the solves (``mechanics_s``)."""

    p0: np.ndarray
    r_o: np.ndarray
    r_o_plane_strain: np.ndarray
    iterations: list[int]
    setup_s: float
    mechanics_s: float


def clamped_inflation(params: Mapping[str, Any] | None = None, pressures=None,
                      length: float = 3.5, inner_radius: float = 2.5, wall_thickness: float = 0.5, n_r: int = 2,
                      n_theta: int = 32, n_z: int = 8) -> InflationCurve:
    """Appendix B's inflation test: a tube of ``length`` with both ends clamped, passive (u_s = 0), parameters
    ``params`` (MECHANICS/PATCH keys, default Table B2 = the defaults; ``element`` among them), p0 ramped through
    ``pressures`` (kPa, default 0, 0.2, ..., 2); a structured n_r x n_theta x n_z tube
    (:func:`colontwin.mechanics.testing.structured_tube`), the outer radius sampled on a ring of n_theta points at
    mid-length."""
    from colontwin.mechanics.solver import MechanicsSolver
    from colontwin.mechanics.testing import structured_tube, tube_fibres
    from colontwin.sampling import PointSampler, ring_points

    pressures = np.linspace(0.0, 2.0, 11) if pressures is None else np.asarray(pressures, dtype=float)
    params = dict(params or {})
    params.pop("p0", None)  # the test sets p0 itself
    r_o_ref = inner_radius + wall_thickness
    t0 = time.perf_counter()
    mesh, ft = structured_tube(inner_radius, r_o_ref, length, n_r, n_theta, n_z)
    r_o, its = [], []
    with MechanicsSolver(mesh, tube_fibres(mesh, params.get("theta", 39.5)), params, facet_tags=ft,
                         ends="clamped") as s:
        zero = np.zeros(s.V_us.dofmap.index_map.size_local)
        pts = ring_points(np.array([0.5 * length]), r_o_ref, n_theta)
        sample = PointSampler(s.V_u, pts)
        t1 = time.perf_counter()
        for p0 in pressures:
            s.p0 = float(p0)
            its.append(int(s.solve(zero).iterations))
            x = pts + sample(s.u)
            r_o.append(float(np.hypot(x[..., 0], x[..., 1]).mean()))
        t2 = time.perf_counter()
    plane = [analytic.thick_wall_outer_radius(float(p0), inner_radius, r_o_ref, params) for p0 in pressures]
    return InflationCurve(pressures, np.array(r_o), np.array(plane), its, t1 - t0, t2 - t1)


def plot_uniaxial(path, curves: list[UniaxialCurve], title: str | None = None) -> None:
    """One panel per load angle beta: semi-analytic lines and FE points of each set; written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    betas = list(dict.fromkeys(c.beta for c in curves))
    fig, ax = plt.subplots(1, len(betas), figsize=(5 * len(betas), 4), dpi=120, squeeze=False)
    colours = {"max": "C3", "min": "C0"}
    for k, beta in enumerate(betas):
        a = ax[0, k]
        for c in (c for c in curves if c.beta == beta):
            col = colours.get(c.set_name, "C2")
            a.plot(c.stretch, c.P, color=col, label=f"Table B1 {c.set_name}: semi-analytic")
            a.plot(c.stretch_fe, c.P_fe, "o", mfc="none", color=col, label=f"Table B1 {c.set_name}: FE")
        along = {"c": "along c", "l": "along l"}[BETA_DIRECTION[beta]]
        a.set(xlabel="stretch along the load (-)", ylabel="nominal stress P (kPa)",
              title=f"beta = {beta:g} deg (load {along})")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_inflation(path, curve: InflationCurve, length: float, title: str = "Inflation test (Table B2 parameters)"
                   ) -> None:
    """Pressure against outer radius: FE (clamped tube of ``length`` cm, mid-length) and the plane-strain curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4), dpi=120)
    ax.plot(curve.r_o, curve.p0, "o-", label=f"FE, clamped {length:g} cm tube (mid-length)")
    ax.plot(curve.r_o_plane_strain, curve.p0, "k--", label="semi-analytic, long tube (plane strain)")
    ax.set(xlabel="outer radius (cm)", ylabel="luminal pressure p0 (kPa)", title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
