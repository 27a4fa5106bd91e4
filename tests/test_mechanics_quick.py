"""The mechanics + manometry stack on the quick colon preset (gmsh geometry, rule-based fibres): passive
inflation vs the semi-analytic solution at the 36 sensors, Lame's p_i, zero reaction at the rigid-mode supports."""

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

geometry = pytest.importorskip("colontwin.geometry")
fibres = pytest.importorskip("colontwin.fibres")

from colontwin.manometry import Manometry, sensor_z  # noqa: E402
from colontwin.mechanics import MechanicsSolver, analytic  # noqa: E402


@pytest.fixture(scope="module")
def quick_inflated():
    geo = geometry.build_preset("quick")
    fib = fibres.compute_fibres(geo)
    p0 = 0.05
    s = MechanicsSolver.from_geometry(geo, fib, {"element": "P2P1", "p0": p0, "patch_enabled": False})
    rep = s.solve(np.zeros(s.V_us.dofmap.index_map.size_local))
    m = Manometry(s, sensor_z(geo.length), geo.inner_radius, geo.outer_radius).measure()
    yield geo, s, rep, p0, m
    s.close()


def test_quick_inflation_and_lame(quick_inflated):
    geo, s, rep, p0, m = quick_inflated
    assert rep.converged and rep.iterations <= 8
    ri, ro = geo.inner_radius, geo.outer_radius
    r_ex = analytic.thick_wall_inner_radius(p0, ri, ro)
    err = (m["r_inner"] - ri) / (r_ex - ri) - 1
    # issue target 2 %; measured 0.2 % on the curved quick mesh (a faceted 16-gon lumen costs 2.8 %, see docs)
    assert np.all(np.abs(err) < 0.01) and abs(err.mean()) < 0.005
    assert np.all(np.abs(m["p_sensor"] / p0 - 1) < 0.10)
    react = s.reactions()
    assert np.abs(react["point"]).max() < 1e-8
