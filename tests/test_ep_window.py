"""The window EP (colontwin.ep.window.WindowEP): the axial EP of the whole tube and a 3-D EP around a patch that
changes the EP, the axial state imposed in the window's end zones.

A 10 cm tube with a 1 x 1 cm patch (0.3 cm of the 0.5 cm wall) at z = 5, the half window [2.5, 7.5] cm, dt = 0.1 s.
"""

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from colontwin.ep.window import WindowEP
from colontwin.geometry import PatchSpec

PATCH = PatchSpec(r_min=1.0, r_max=1.0, thickness=0.3, center_z=5.0)
KW = dict(window=(2.5, 7.5), length=10.0, axial_cells=400, n_r=2, mirror=True, overlap=0.5)
HOST = {"dt": 0.1, "D_patch_factor": 1.0, "reaction_patch_factor": 1.0}
NON_CELLULARIZED = {"dt": 0.1, "D_patch_factor": 0.01, "reaction_patch_factor": 1e-3}


def _healthy_error(h: float, mesh_dir) -> float:
    """rel L2 (over the window's nodes and 10 s) of the window's u_s from the axial EP's at the nodes' z, the patch
    carrying the host's factors (then the exact solution is the axial one)."""
    with WindowEP(HOST, PATCH, mesh_size=h, mesh_cache_dir=mesh_dir, **KW) as ep:
        ep.axial.warm_up(100.0, use_cache=False)
        ep.start()
        num = den = 0.0
        for _ in range(100):
            ep.step()
            ua = ep._to_all @ ep.axial.u_s.x.array
            num += np.sum((ep.window.u_s.x.array - ua) ** 2)
            den += np.sum(ua**2)
            # the end zones carry the axial state exactly
            assert np.array_equal(ep.window.u_s.x.array[ep.ends], ua[ep.ends])
        return float(np.sqrt(num / den))


def test_healthy_window_converges_to_the_axial_ep(tmp_path):
    """With the host's factors in the patch the 3-D solution is the axial one: the window's difference from it
    falls at order ~2 in the mesh size (measured 0.57 % -> 0.13 %: 4.3x per halving)."""
    coarse, fine = (_healthy_error(h, tmp_path) for h in (0.5, 0.25))
    assert fine < 0.01 and coarse / fine > 3.0


@pytest.fixture(scope="module")
def non_cellularized(tmp_path_factory):
    root = tmp_path_factory.mktemp("ep_window")
    ep = WindowEP(NON_CELLULARIZED, PATCH, mesh_size=0.25, mesh_cache_dir=root, cache_dir=root, warmup=60.0, **KW)
    yield ep, root
    ep.close()


def test_non_cellularized_patch_is_passive_and_local(non_cellularized):
    """Inside the patch (reaction x 1e-3, D x 0.01) the SMC potential only follows its neighbours electrotonically,
    well below the host's upstroke, while the host tissue outside the patch's depth (the rim) and the tube's far
    side carry the wave: the far side is the axial wave (the patch's effect is local)."""
    ep, _ = non_cellularized
    pts = np.array([[2.65, 0.0, 5.0], [2.9, 0.0, 5.0], [-2.9, 0.0, 5.0]])  # mid-patch, mid-rim, far side (cm)
    smp = ep.sampler(pts)
    rows, axial = [], []
    for _ in range(150):  # 15 s: more than a period
        ep.step()
        rows.append(smp(ep.window.u_s))
        axial.append(ep.u_s_axial(np.array([5.0]))[0])
    rows, axial = np.array(rows), np.array(axial)
    peak = axial.max()
    assert peak > 0.8  # the slow wave passed
    assert np.abs(rows[:, 0]).max() < 0.5 * peak
    assert rows[:, 1].max() > 0.8 * peak
    assert np.linalg.norm(rows[:, 2] - axial) / np.linalg.norm(axial) < 0.01


def test_warm_up_cache_and_restart(non_cellularized):
    """A second window EP with the same inputs reads the cached warm-up; a restored state continues identically."""
    ep, root = non_cellularized
    assert len(list(root.glob("ep_window_*.npz"))) == 1
    with WindowEP(NON_CELLULARIZED, PATCH, mesh_size=0.25, mesh_cache_dir=root, cache_dir=root, warmup=60.0,
                  **KW) as again:
        assert again.t == pytest.approx(60.0)
        state = again.get_state()
        again.advance(again.t + 1.0)
        after = again.window.u_s.x.array.copy()
        again.set_state(state)
        assert again.t == pytest.approx(60.0)
        again.advance(again.t + 1.0)
        assert np.array_equal(again.window.u_s.x.array, after)


@pytest.mark.parametrize("kw, match", [({"window": (-1.0, 7.5)}, "inside the tube"),
                                       ({"window": (4.5, 7.5)}, "inside the EP window"),
                                       ({"overlap": 1.6}, "must not reach the patch"),
                                       ({"overlap": 0.0}, "overlap")])
def test_bad_input(kw, match, tmp_path):
    with pytest.raises(ValueError, match=match):
        WindowEP(HOST, PATCH, mesh_size=0.5, mesh_cache_dir=tmp_path, **{**KW, **kw})


def test_the_twin_exchange_carries_the_window_ep_to_the_mechanics(tmp_path):
    """ColonEP's u_s (the axial nodes, then the window EP's nodes in the mesh's input order) read back by the
    mechanics' WindowInput from a second load of the same mesh file is the window EP's P1 field at the points, and
    the axial part is the axial EP at its nodes."""
    from colontwin.ep.window import window_geometry
    from colontwin.geometry import load_colon
    from colontwin.sampling import PointSampler
    from colontwin.twin.ep_window import WindowEPComponent, WindowInput

    g = window_geometry(PATCH, KW["window"], mesh_size=0.5, n_r=2, mirror=True, cache_dir=tmp_path)
    params = {**NON_CELLULARIZED, "window_overlap": KW["overlap"]}
    comp = WindowEPComponent(g, params, window=KW["window"], length=KW["length"], cells=KW["axial_cells"], n_nodes=1,
                             warmup=0.0, sensor_z=np.linspace(1.0, 9.0, 36))
    try:
        comp.ep.axial.warm_up(100.0, use_cache=False)
        comp.ep.start()
        comp.step(comp.ep.t, 2.0)
        u_s = comp.blocks["u_s"].copy()
        assert u_s.size == KW["axial_cells"] + 1 + comp.ep.window.n_nodes
        rng = np.random.default_rng(1)
        phi, z = rng.uniform(0.1, 3.0, 50), rng.uniform(2.6, 7.4, 50)
        r = 2.5 + rng.uniform(0.05, 0.45, 50)
        pts = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
        read = WindowInput(load_colon(g.msh_path), KW["window"][0], KW["axial_cells"], pts)
        direct = PointSampler(comp.ep.window.V, pts - np.array([0.0, 0.0, KW["window"][0]]))(comp.ep.window.u_s)
        assert np.abs(direct).max() > 0.1  # a field that is not zero
        np.testing.assert_allclose(read.window(u_s), np.ravel(direct), atol=1e-12)
        # the section's part: the axial EP outside the window's interior, the window's cross-section mean inside
        z_ax = np.linspace(0.0, 10.0, 401)
        inside = (z_ax >= 3.0) & (z_ax <= 7.0)
        np.testing.assert_allclose(read.axial(u_s), comp.ep.section_values(), atol=1e-12)
        np.testing.assert_allclose(read.axial(u_s)[~inside], comp.ep.u_s_axial(z_ax)[~inside], atol=1e-12)
        assert np.abs(read.axial(u_s)[inside] - comp.ep.u_s_axial(z_ax)[inside]).max() > 1e-3  # the patch's mean
        with pytest.raises(ValueError, match="window exchange"):
            read.window(u_s[:-1])
        # what the mechanics' section reads: outside the window EP the first part, inside it the ring mean of gamma
        # of the window EP's field at each section node (ActivationMean), not gamma of the ring mean of u_s
        from colontwin.ep.window import RingSamples
        from colontwin.mechanics.activation import ActivationMean, gamma

        act = {"beta1": 10.0, "beta2": 10.0, "V_th": 0.5, "activation": "smooth"}
        R, Z = np.meshgrid(np.linspace(2.5, 3.0, 3), np.linspace(0.0, 10.0, 81))
        nodes = np.stack([R.ravel(), Z.ravel()], axis=1)
        read = WindowInput(load_colon(g.msh_path), KW["window"][0], KW["axial_cells"], pts, nodes=nodes,
                           reduce=ActivationMean(act))
        base = np.full(len(nodes), -1.0)
        sec = read.section(u_s, base)
        inside = (nodes[:, 1] >= 2.5) & (nodes[:, 1] <= 7.5)
        assert np.array_equal(np.sort(read.inside), np.flatnonzero(inside)) and np.all(sec[~inside] == -1.0)
        ring = RingSamples(comp.ep.window.V, nodes[inside], KW["window"][0], spacing=0.5, half_from=0.0)
        g_of = lambda v: gamma(v, 10.0, 10.0, 0.5)  # noqa: E731
        np.testing.assert_allclose(g_of(sec[inside]), g_of(ring(comp.ep.window.u_s)) @ ring.weights, atol=1e-12)
        # u_s = 0.7 + 0.3 cos(theta) in the window: gamma's ring mean is that of the exact field (to the P1
        # interpolant's error), gamma(u) of 0.6362 (the plain ring mean 0.7 would give 0.7476)
        X = comp.ep.window.V.tabulate_dof_coordinates()[:comp._perm.size]
        u_cos = u_s.copy()
        u_cos[KW["axial_cells"] + 1 + comp._perm] = 0.7 + 0.3 * X[:, 0] / np.hypot(X[:, 0], X[:, 1])
        theta = 2.0 * np.pi * np.arange(720) / 720
        exact = g_of(0.7 + 0.3 * np.cos(theta)).mean()
        np.testing.assert_allclose(g_of(read.section(u_cos, base)[inside]), exact, rtol=2e-3)  # measured 4.8e-4
    finally:
        comp.close()


@pytest.mark.parametrize("mirror", [True, False])
def test_cross_section_mean_converges(mirror, tmp_path):
    """CrossSectionMean of P1 fields on the window mesh (curved hexahedra), against the exact means: 1 + x + z / 10
    has the mean 1 + z / 10; x^2 + y^2 the area-weighted (r dr) mean (r_o^2 + r_i^2) / 2 = 7.625 (the unweighted
    radial mean, 7.583, is 0.55 % off it). Both errors fall at order 2 (measured 4x: 2.1e-3 -> 3.6e-4 and 1.4e-3 ->
    3.6e-4 from 0.5 cm and 2 layers to 0.25 cm and 4)."""
    import dolfinx

    from colontwin.ep.window import CrossSectionMean, window_geometry

    z = np.linspace(3.0, 7.0, 9)
    errors = []
    for h, n_r in ((0.5, 2), (0.25, 4)):
        g = window_geometry(PATCH, KW["window"], mesh_size=h, n_r=n_r, mirror=mirror, cache_dir=tmp_path)
        V = dolfinx.fem.functionspace(g.mesh, ("Lagrange", 1))
        mean = CrossSectionMean(V, z, KW["window"][0], 2.5, 3.0, spacing=h, half_from=0.0 if mirror else None)
        f = dolfinx.fem.Function(V)
        f.interpolate(lambda x: 1.0 + x[0] + (x[2] + KW["window"][0]) / 10.0)
        linear = np.abs(mean(f) - (1.0 + z / 10.0)).max()
        f.interpolate(lambda x: x[0] ** 2 + x[1] ** 2)
        errors.append((linear, np.abs(mean(f) / 7.625 - 1.0).max()))
    (l0, q0), (l1, q1) = errors
    assert l0 / l1 > 3.0 and q0 / q1 > 3.0 and q1 < 1e-3


def _tube_end_errors(h: float, mesh_dir) -> tuple[float, float]:
    """rel L2 over 10 s of a window reaching the tube's end from the axial EP, the patch with the host's factors: the
    window's u_s at its nodes, and the section's input (its cross-section mean) at the axial nodes past z = 3 cm."""
    with WindowEP(HOST, PATCH, mesh_size=h, mesh_cache_dir=mesh_dir, **{**KW, "window": (2.5, 10.0)}) as ep:
        assert ep.inner_ends == (True, False) and ep.interior == (3.0, 10.0)
        assert ep.ends.size > 0 and ep.x[ep.ends, 2].max() <= 3.0 + 1e-12  # no end zone at the tube's end
        ep.axial.warm_up(100.0, use_cache=False)
        ep.start()
        ua, uw, sec, ax = [], [], [], []
        past = ep.z_axial >= 3.0
        for _ in range(100):
            ep.step()
            ua.append(ep._to_all @ ep.axial.u_s.x.array)
            uw.append(ep.window.u_s.x.array.copy())
            sec.append((ep.section_values() - ep.axial_values())[past])
            ax.append(ep.axial_values()[past])
        ua = np.array(ua)
        return (float(np.linalg.norm(np.array(uw) - ua) / np.linalg.norm(ua)),
                float(np.linalg.norm(sec) / np.linalg.norm(ax)))


def test_a_window_at_the_tube_end_keeps_the_tube_end(tmp_path):
    """A window reaching the tube's distal end imposes the axial state only at its proximal end (its distal face is
    the tube's no-flux end); with the host's factors it converges to the axial EP, and so does the section's input
    (the window's cross-section mean there): measured 1.39 % -> 0.44 % and 2.5 % -> 0.73 % from 0.5 to 0.25 cm."""
    (w0, s0), (w1, s1) = (_tube_end_errors(h, tmp_path) for h in (0.5, 0.25))
    assert w0 / w1 > 2.5 and s0 / s1 > 2.5 and w1 < 0.01 and s1 < 0.01
    with pytest.raises(ValueError, match="must not reach the patch"):
        WindowEP(HOST, PATCH, mesh_size=0.5, mesh_cache_dir=tmp_path, **{**KW, "window": (3.7, 10.0)})
