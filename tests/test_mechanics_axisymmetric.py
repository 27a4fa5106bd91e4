"""The axisymmetric (r, z) mechanics model: passive inflation against the semi-analytic thick-walled tube (order 2),
stress free at rest, the activated wave against the 3-D P2/P1 solver on a structured tube (and that the 3-D
solution is torsion free), self-convergence, the 3-D -> section u_s sampling, clear errors."""

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest
from dolfinx import fem

from colontwin.manometry import Manometry, lame_pressure
from colontwin.mechanics import MechanicsSolver, analytic
from colontwin.mechanics.axisymmetric import AxisymmetricSensors, AxisymmetricSolver, SectionSampler, sample_u_s
from colontwin.mechanics.testing import structured_tube, tube_fibres

RI, RO, P0 = 2.5, 3.0, 0.5
HEALTHY = {"patch_enabled": False}
# the activated comparison: a 6 cm tube, an axisymmetric band of u_s around z = 3 cm (edges at 2 and 4 cm)
L_WAVE = 6.0
Z_WAVE = np.array([2.1, 2.6, 3.0, 3.4, 3.9])  # off the mesh vertices in z (a vertex would pick one of two cells)


def band(z, zc=3.0, w=2.0, ell=0.5):
    d = np.asarray(z) - zc
    return 0.5 * (np.tanh((d + w / 2) / ell) - np.tanh((d - w / 2) / ell))


def inflate(n_r, element="P2P1"):
    s = AxisymmetricSolver({**HEALTHY, "p0": P0, "element": element}, r_inner=RI, r_outer=RO, length=1.0,
                           n_r=n_r, n_z=2)
    rep = s.solve(np.zeros(s.V_us.dofmap.index_map.size_local))
    m = AxisymmetricSensors(s, np.array([0.37])).measure()
    uz = np.abs(s.u.x.array.reshape(-1, 2)[:, 1]).max()
    s.close()
    return rep, m, uz


def test_inflation_against_thick_wall_second_order():
    """Roller ends = plane strain: r_i, r_o and Lame's p_i against analytic.thick_wall_*; the r_i error falls ~4x
    per halving of h (measured 4.4, 3.8, 3.7)."""
    r_ex = analytic.thick_wall_inner_radius(P0, RI, RO)
    ro_ex = analytic.thick_wall_outer_radius(P0, RI, RO)
    _, stt = analytic.thick_wall_stress(r_ex, RI, RO, [RI])
    p_ex = lame_pressure(stt[0], r_ex, ro_ex)
    errs = []
    for n_r in (1, 2, 4, 8):
        rep, m, uz = inflate(n_r)
        assert rep.converged and rep.iterations <= 6
        errs.append(abs(m["r_inner"][0] - r_ex) / (r_ex - RI))
        assert uz < 1e-5  # plane strain: u_z = 0 up to the discretisation
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > 1.8), (errs, rates)
    assert errs[-1] < 5e-6
    assert m["r_outer"][0] == pytest.approx(ro_ex, rel=1e-6)
    assert m["p_sensor"][0] == pytest.approx(p_ex, rel=2e-4)


def test_p1p1_inflation():
    r_ex = analytic.thick_wall_inner_radius(P0, RI, RO)
    rep, m, _ = inflate(4, "P1P1")
    assert rep.converged and abs(m["r_inner"][0] - r_ex) / (r_ex - RI) < 1e-3


def test_stress_free_at_rest():
    """At u = p = 0, u_s = 0, p0 = 0 the residual vanishes (no stress from the energy's ln J_e term or the fibre
    switch), the sensors read the reference radii and zero pressure, and a solve is the rest state."""
    with AxisymmetricSolver(HEALTHY, r_inner=RI, r_outer=RO, length=2.0, n_r=2, n_z=4) as s:
        rep = s.solve(np.zeros(s.V_us.dofmap.index_map.size_local))
        assert rep.skipped and rep.reason == "SKIPPED_REST_STATE"
        R = fem.assemble_vector(fem.form(s.R_u))
        Rp = fem.assemble_vector(fem.form(s.R_p))
        assert np.abs(R.array).max() < 1e-13 and np.abs(Rp.array).max() < 1e-13
        m = AxisymmetricSensors(s, np.array([0.3, 1.0, 1.7])).measure()
        assert np.abs(m["sigma_c"]).max() < 1e-13 and np.abs(m["p_sensor"]).max() < 1e-13
        assert np.allclose(m["r_inner"], RI, atol=0) and np.allclose(m["r_outer"], RO, atol=0)
        # below threshold nothing is active either: a forced Newton run stays at rest
        s.newton.lu.have = False
        rep = s.continuation.solve(np.full(s.V_us.dofmap.index_map.size_local, 0.4), 0.0, 0.0)
        assert rep.converged and np.abs(s.u.x.array).max() < 1e-12


def axisym_wave(n_r, n_z):
    with AxisymmetricSolver({**HEALTHY, "solver": "paper"}, r_inner=RI, r_outer=RO, length=L_WAVE, n_r=n_r,
                            n_z=n_z) as s:
        rep = s.solve(band(s.nodes()[:, 1]))
        assert rep.converged
        return AxisymmetricSensors(s, Z_WAVE).measure()


@pytest.fixture(scope="module")
def wave_fine():
    return axisym_wave(16, 192)


def test_activated_wave_self_converges(wave_fine):
    """r_inner under the band: the largest difference between successive levels (n_r = 4, 8, 16, n_z = 12 n_r)
    falls at order >= 2 (measured 6.9e-4, 5.6e-5 cm: order 3.6; 1.2e-5 cm more to n_r = 32); p_sensor within 2 %
    of the peak between the two finest (measured 1.6 %, at the band's edge z = 2.1 where the stress has kinks: the
    fibres' tension-only switch; 0.06 % under the band)."""
    coarse, mid = axisym_wave(4, 48), axisym_wave(8, 96)
    d1 = np.abs(mid["r_inner"] - coarse["r_inner"]).max()
    d2 = np.abs(wave_fine["r_inner"] - mid["r_inner"]).max()
    assert np.log2(d1 / d2) > 2.0, (d1, d2)
    peak = np.abs(wave_fine["p_sensor"]).max()
    dp = np.abs(wave_fine["p_sensor"] - mid["p_sensor"])
    assert dp.max() < 0.02 * peak and dp[1:4].max() < 0.002 * peak, dp / peak
    assert wave_fine["r_inner"][2] < RI - 0.5  # a strong contraction (~20 %): the nonlinear regime


def wave_3d(n_r, n_theta, n_z):
    mesh, ft = structured_tube(RI, RO, L_WAVE, n_r, n_theta, n_z)
    with MechanicsSolver(mesh, tube_fibres(mesh), {**HEALTHY, "solver": "paper"}, facet_tags=ft) as s:
        n = s.V_us.dofmap.index_map.size_local
        rep = s.solve(band(s.V_us.tabulate_dof_coordinates()[:n, 2]))
        assert rep.converged
        m3 = Manometry(s, Z_WAVE, RI, RO).measure()
        X = s.V_us.tabulate_dof_coordinates()[:n]
        u = s.displacement_at_nodes()
    R = np.hypot(X[:, 0], X[:, 1])
    u_r = (u[:, 0] * X[:, 0] + u[:, 1] * X[:, 1]) / R
    u_t = (-u[:, 0] * X[:, 1] + u[:, 1] * X[:, 0]) / R
    return m3, np.abs(u_t).max() / np.abs(u_r).max()


def test_activated_wave_matches_3d(wave_fine):
    """The 3-D P2/P1 solver on a structured tube (straight tets, 1 cell through the wall) with the same band, on
    1 x 16 x 12 and 1 x 32 x 24 cells (r, theta, z): its solution tends to the torsion-free one (max |u_theta| /
    max |u_r| = 6.8e-3, 1.1e-3: the Kuhn tets' own asymmetry, falling 6x per refinement); on
    the finer mesh r_inner is within 0.012 cm (measured 0.008) and p_sensor within 35 % of the peak (measured 31 %)
    of the converged axisymmetric values, and both differences shrink with the 3-D mesh (r_inner 3.8x, p_sensor
    1.3x from the coarser): the difference is the 3-D mesh's (its faceted 32-gon and the DG1 stress of one tet
    through the wall; the benchmark follows it to 2 x 48 x 36 cells: 0.003 cm, 13 %)."""
    peak = np.abs(wave_fine["p_sensor"]).max()
    diffs, twists = [], []
    for level in ((1, 16, 12), (1, 32, 24)):
        m3, twist = wave_3d(*level)
        twists.append(twist)
        diffs.append((np.abs(m3["r_inner"] - wave_fine["r_inner"]).max(),
                      np.abs(m3["p_sensor"] - wave_fine["p_sensor"]).max() / peak))
    (dr0, dp0), (dr1, dp1) = diffs
    assert twists[1] < 2e-3 and twists[0] > 4 * twists[1], twists
    assert dr1 < 0.012 and dp1 < 0.35, diffs
    assert dr0 > 2.5 * dr1 and dp0 > 1.15 * dp1, diffs


def test_sample_u_s_ring_mean_and_theta0():
    """A 3-D P1 field a(z) + b(z) cos(theta) on the tube: the ring mean gives a(z) at the section's nodes, theta = 0
    gives a + b (exact where P1 represents it: a, b linear, cos(theta) to the faceting error)."""
    mesh, _ = structured_tube(RI, RO, 2.0, 1, 32, 4)
    V = fem.functionspace(mesh, ("Lagrange", 1))
    f = fem.Function(V)
    f.interpolate(lambda x: 0.2 + 0.3 * x[2] + 0.1 * x[0] / np.hypot(x[0], x[1]))
    with AxisymmetricSolver(HEALTHY, r_inner=RI, r_outer=RO, length=2.0, n_r=2, n_z=8) as s:
        nodes = s.nodes()
        ring = sample_u_s(V, f, nodes)
        assert np.allclose(ring, 0.2 + 0.3 * nodes[:, 1], atol=1e-12)
        th0 = SectionSampler(V, nodes, "theta0")(f.x.array)
        assert np.allclose(th0, 0.3 + 0.3 * nodes[:, 1], atol=1e-12)
        # the ring's samples one by one (what SectionInput's reduce, e.g. ActivationMean, reads): their mean is the ring
        # mean, and at theta = 2 pi k / 32 they are a + b cos(theta)
        rings = SectionSampler(V, nodes, "ring")
        samples = rings.samples(f.x.array)
        assert samples.shape == (len(nodes), 32) and np.allclose(samples @ rings.weights, ring, atol=1e-12)
        theta = 2.0 * np.pi * np.arange(32) / 32
        assert np.allclose(samples, (0.2 + 0.3 * nodes[:, 1])[:, None] + 0.1 * np.cos(theta), atol=1e-12)
    with pytest.raises(ValueError, match="mode"):
        SectionSampler(V, nodes, "mean")


def test_clear_errors():
    with pytest.raises(ValueError, match="no patch: set patch.patch_enabled = false"):
        AxisymmetricSolver({}, length=1.0, n_r=1, n_z=1)
    with pytest.raises(ValueError, match="ends 'roller' or 'clamped'"):
        AxisymmetricSolver(HEALTHY, length=1.0, n_r=1, n_z=1, ends="free")
    with pytest.raises(ValueError, match="r_inner < r_outer"):
        AxisymmetricSolver(HEALTHY, r_inner=3.0, r_outer=2.5)


def test_scene_model_axisymmetric_in_process(tmp_path):
    """The healthy scene with [mechanics] model = "axisymmetric" through the in-process driver: the component's
    blocks carry the section's solution (p0 = 0.5 kPa inflates the long roller-ended tube in plane strain: r_inner
    at every sensor within 1e-4 cm of the thick-wall solution, the revolved displacement radial); a patch,
    mechano-electric feedback and FMU worker groups (``run.fmu_ranks``) are refused with one-line errors (the
    section under the FMI master: tests/test_colon_fmus.py, tests/test_coupled.py)."""
    import json

    from colontwin import scenes
    from colontwin.coupling import run_scene
    from colontwin.scenes import SceneError

    over = {"run": {"t_end": 0.4, "H": 0.4, "warmup": 0.0, "checkpoint_every": 0},
            "mechanics": {"model": "axisymmetric", "p0": P0}}
    scene = scenes.load("healthy_3d", over)
    summary = run_scene(scene, tmp_path / "ax", driver="direct", progress=False, fields=False)
    assert summary["status"] == "completed", summary
    r = np.loadtxt(tmp_path / "ax" / "radii.csv", delimiter=",", skiprows=1, ndmin=2)[-1, 1:37]  # r_inner_1..36
    assert np.abs(r - analytic.thick_wall_inner_radius(P0, RI, RO)).max() < 1e-4
    summary = json.loads((tmp_path / "ax" / "summary.json").read_text())  # the section on quick, p0: not measured
    assert summary["configuration"]["model"] == "axisymmetric" and summary["expected_error"]["variant"] is None
    with pytest.raises(SceneError, match="runs on one rank: set run.fmu_ranks = 1"):
        scenes.load("healthy_3d", {"mechanics": {"model": "axisymmetric"}, "run": {"fmu_ranks": 2}})
    from colontwin import cli

    assert cli.main(["run", "healthy_3d", "--quick", "--set", "mechanics.model=axisymmetric", "--set",
                     "run.fmu_ranks=2", "--out", str(tmp_path / "cli")]) == 2  # refused before anything is built
    assert not (tmp_path / "cli" / "summary.json").exists()
    with pytest.raises(SceneError, match="set patch.patch_enabled = false"):
        scenes.load("stiff_patch", {"mechanics": {"model": "axisymmetric"}})
    with pytest.raises(SceneError, match="set ep.mechano_electric_feedback = false"):
        scenes.load("healthy_3d", {"mechanics": {"model": "axisymmetric"}, "ep": {"mechano_electric_feedback": True}})


def test_component_revolves_the_section():
    """AxisymmetricMechanicsComponent on a structured tube: u_s of an axisymmetric 3-D field reaches the section
    as its P1 interpolant, the displacement block is (u_r cos, u_r sin, u_z) of the section at each node's (R, Z)."""
    from types import SimpleNamespace

    from colontwin.twin.section import AxisymmetricMechanicsComponent

    mesh, _ = structured_tube(RI, RO, L_WAVE, 1, 16, 12)
    geo = SimpleNamespace(mesh=mesh, inner_radius=RI, outer_radius=RO, length=L_WAVE)
    from colontwin.manometry import sensor_z

    zk = sensor_z(L_WAVE)
    comp = AxisymmetricMechanicsComponent(geo, {**HEALTHY, "solver": "paper", "section_cells": 2}, sensor_z=zk)
    try:
        # the scene key mechanics.section_cells sets the cells through the wall (crossed squares: 4 triangles each,
        # square cells along z; vertex levels in r: the 3 square edges and the 2 centres)
        n_z = round(L_WAVE * 2 / (RO - RI))
        assert comp.mech.mesh.topology.index_map(2).size_local == 4 * 2 * n_z
        assert np.unique(np.round(comp.mech.mesh.geometry.x[:, 0], 9)).size == 2 * 2 + 1
        V3 = fem.functionspace(mesh, ("Lagrange", 1))
        Xd = V3.tabulate_dof_coordinates()  # dof order
        comp.blocks["u_s"][comp.perm] = band(Xd[:, 2])
        comp.step(0.0, 0.4)
        sec = comp.mech.nodes()
        zg = np.linspace(0.0, L_WAVE, 13)  # the tube's z levels: P1 of a z-only field is linear in z between them
        assert np.allclose(comp._u_s(comp.blocks["u_s"]), np.interp(sec[:, 1], zg, band(zg)), atol=1e-12)
        d = comp.blocks["displacement"].reshape(-1, 3)[comp.perm]  # dof order
        R = np.hypot(Xd[:, 0], Xd[:, 1])
        u_t = (-d[:, 0] * Xd[:, 1] + d[:, 1] * Xd[:, 0]) / R
        u_r = (d[:, 0] * Xd[:, 0] + d[:, 1] * Xd[:, 1]) / R
        assert np.abs(u_t).max() < 1e-14 and np.abs(u_r).max() > 0.4
        m = AxisymmetricSensors(comp.mech, zk).measure()
        assert np.array_equal(comp.blocks["r_inner"], m["r_inner"])
        assert np.array_equal(comp.blocks["p_sensor"], m["p_sensor"])
    finally:
        comp.close()
