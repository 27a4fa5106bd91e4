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


def inflate(n_r, cache, cell):
    g = build_layered(length=1.0, mesh_size=0.5, n_r=n_r, cache_dir=cache, cell=cell)  # 32 cells around, 2 along
    with MechanicsSolver.from_geometry(g, tube_fibres(g.mesh), {"element": "P2P1", "p0": P0}) as s:
        # 3 x 3 x 3 Gauss points on Q2 hexahedra, the 3-D default (3) on tetrahedra
        assert s.model.quadrature_degree == (4 if cell == "hexahedron" else 3)
        rep = s.solve(np.zeros(s.V_us.dofmap.index_map.size_local))
        assert rep.converged
        rings = RingSensors(s, np.array([0.5]), RI, RO)
        r_in, _ = rings.radii()
        ring = rings.sigma_c_samples()[0]  # the hoop stress at each of the ring's 32 points
        assert ring.shape == (32,) and rings.sigma_c()[0] == pytest.approx(ring.mean(), rel=1e-12)
        return float(r_in[0]), ring, np.abs(s.reactions()["point"]).max()


@pytest.mark.parametrize("cell", ["hexahedron", "tetrahedron"])
def test_inflation_hoop_stress_converges_at_order_2_through_the_wall(cache, cell):
    r_exact = analytic.thick_wall_inner_radius(P0, RI, RO)
    _, stt = analytic.thick_wall_stress(r_exact, RI, RO, [RI])
    err_r, err_s, err_ring = [], [], []
    for n_r in (1, 2, 4):
        r, ring, react = inflate(n_r, cache, cell)
        err_r.append(abs((r - RI) / (r_exact - RI) - 1))
        err_s.append(abs(ring.mean() / stt[0] - 1))
        err_ring.append(np.abs(ring / stt[0] - 1).max())  # each point, not only the ring's mean
        assert react < 1e-8  # the isostatic point constraints carry no load
    # measured, hexahedra: sigma_c(r_i) 1.9e-3, 6.0e-4, 1.6e-4 (orders 1.6, 1.9), r_i 2.4e-5, 4.4e-6, 3.2e-6 of the
    # inflation; tetrahedra: sigma_c(r_i) 1.2e-3, 4.3e-4, 1.2e-4 (orders 1.5, 1.8), r_i 6.5e-5, 2.2e-6, 8e-8
    assert err_s[0] > err_s[1] > err_s[2] and err_s[2] < 5e-4
    assert np.log2(err_s[1] / err_s[2]) > 1.7
    assert max(err_r) < 1e-4
    # each ring point's hoop stress converges too (an axisymmetric load: no point is far from the mean), measured
    # hexahedra 1.9e-3, 6.0e-4, 1.6e-4; tetrahedra 3.2e-3, 8.0e-4, 2.7e-4
    assert err_ring[2] < 5e-4 and np.log2(err_ring[1] / err_ring[2]) > 1.5


def test_underintegrated_q2_hexahedra_are_refused(cache):
    g = build_layered(length=1.0, mesh_size=0.5, n_r=1, cache_dir=cache, cell="hexahedron")
    with pytest.raises(ValueError, match="quadrature_degree"):
        MechanicsSolver.from_geometry(g, tube_fibres(g.mesh), {"element": "P2P1", "quadrature_degree": 3})


@pytest.mark.slow  # builds an FMU
def test_colon_mechanics_fmu_equals_the_component_on_the_layered_mesh(tmp_path):
    """ColonMechanics built with a layered colon.msh (a 10 cm tube, 1 cm cells, 1.5 cm around, 2 layers) under fmpy:
    step(uniform u_s), get state, step(another u_s), set state, step again equals MechanicsComponent in process."""
    from colontwin import scenes
    from colontwin.coupling.fmpy_backend import FmuStepper, import_solvers_first
    from colontwin.fmi.build import FmuSpec, ensure_fmu
    from colontwin.geometry import PatchSpec
    from colontwin.manometry import sensor_z
    from colontwin.paths import repo_fmus_dir
    from colontwin.twin.components import MechanicsComponent

    g = build_layered(length=10.0, mesh_size=1.0, n_r=2, aspect=1.5, patch=PatchSpec(center_z=5.0),
                      cache_dir=tmp_path)
    spec = FmuSpec("ColonMechanics", repo_fmus_dir() / "ColonMechanics.py",
                   {"colon.msh": g.msh_path, "colon.json": g.msh_path.with_suffix(".json")},
                   {"preset": "custom", "mesh": "colon.msh", "scene": None, "geometry": None, "n_profile": 0,
                    "lumen_load": False})
    params = {**scenes.load("healthy_3d").mechanics_params(), "element": "P1P1"}  # Q1/Q1: the FMI path is the same
    comp = MechanicsComponent(g, params, sensor_z=sensor_z(g.length))
    n = comp.blocks["u_s"].size
    z = np.sort(np.unique(g.mesh.geometry.x[:, 2]))
    u_inputs = [np.full(n, 0.6), np.where(np.arange(n) % 3 == 0, 0.65, 0.55)]  # uniform, then a ragged field
    ref = []
    for u in u_inputs:
        comp.blocks["u_s"][:] = u
        comp.step(0.0, 0.4)
        ref.append({k: comp.blocks[k].copy() for k in ("p_sensor", "r_inner", "displacement")})
    comp.close()
    assert z.size > 2 and np.all(ref[0]["r_inner"] < g.inner_radius - 0.01)  # the active tube contracts

    import_solvers_first()
    fmu = FmuStepper(ensure_fmu(spec, tmp_path / "fmus"), "mechanics", tmp_path / "run")
    fmu.initialize(params)
    try:
        got = []
        for k, u in enumerate(u_inputs):
            fmu.set_block("u_s", u)
            fmu.slave.doStep(0.4 * k, 0.4)
            got.append({b: fmu.get_block(b) for b in ref[0]})
            if k == 0:
                state = fmu.slave.getFMUstate()
        fmu.slave.setFMUstate(state)
        fmu.set_block("u_s", u_inputs[1])
        fmu.slave.doStep(0.4, 0.4)
        again = {b: fmu.get_block(b) for b in ref[0]}
        fmu.slave.freeFMUstate(state)
        assert fmu.get("last_error") == ""
    finally:
        fmu.close()
    for a, b in zip(got, ref):
        for key in b:
            assert np.abs(a[key] - b[key]).max() <= 1e-12 * max(1.0, np.abs(b[key]).max()), key
    for key in again:  # the rollback: within the re-solve tolerance (the lagged LU is a cache outside the state)
        assert np.abs(again[key] - got[1][key]).max() <= 1e-6 * max(1.0, np.abs(got[1][key]).max()), key
