"""The Q2/Q1 mechanics on the layered wall (colontwin.geometry_layered): passive inflation of a short roller-ended
segment against the thick-wall solution, at order 2 in the number of cells through the wall for the inner hoop
stress (the quantity of the Lame reading)."""

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from colontwin.geometry_layered import build_layered
from colontwin.manometry import RingSensors
from colontwin.mechanics import MechanicsSolver, analytic
from colontwin.mechanics.testing import tube_fibres

RI, RO, P0 = 2.5, 3.0, 0.5


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("meshes")


def inflate(n_r, cache):
    g = build_layered(length=1.0, mesh_size=0.5, n_r=n_r, cache_dir=cache)  # 32 cells around, 2 along
    with MechanicsSolver.from_geometry(g, tube_fibres(g.mesh), {"element": "P2P1", "p0": P0}) as s:
        assert s.model.quadrature_degree == 4  # 3 x 3 x 3 Gauss points on Q2 hexahedra
        rep = s.solve(np.zeros(s.V_us.dofmap.index_map.size_local))
        assert rep.converged
        rings = RingSensors(s, np.array([0.5]), RI, RO)
        r_in, _ = rings.radii()
        return float(r_in[0]), float(rings.sigma_c()[0]), np.abs(s.reactions()["point"]).max()


def test_inflation_hoop_stress_converges_at_order_2_through_the_wall(cache):
    r_exact = analytic.thick_wall_inner_radius(P0, RI, RO)
    _, stt = analytic.thick_wall_stress(r_exact, RI, RO, [RI])
    err_r, err_s = [], []
    for n_r in (1, 2, 4):
        r, sigma_c, react = inflate(n_r, cache)
        err_r.append(abs((r - RI) / (r_exact - RI) - 1))
        err_s.append(abs(sigma_c / stt[0] - 1))
        assert react < 1e-8  # the isostatic point constraints carry no load
    # measured: sigma_c(r_i) 1.9e-3, 6.0e-4, 1.6e-4 (orders 1.6, 1.9); r_i 2.4e-5, 4.4e-6, 3.2e-6 of the inflation
    assert err_s[0] > err_s[1] > err_s[2] and err_s[2] < 5e-4
    assert np.log2(err_s[1] / err_s[2]) > 1.7
    assert max(err_r) < 1e-4


def test_underintegrated_q2_hexahedra_are_refused(cache):
    g = build_layered(length=1.0, mesh_size=0.5, n_r=1, cache_dir=cache)
    with pytest.raises(ValueError, match="quadrature_degree"):
        MechanicsSolver.from_geometry(g, tube_fibres(g.mesh), {"element": "P2P1", "quadrature_degree": 3})
