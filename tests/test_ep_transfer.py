"""EP on its own mesh (colontwin.twin.transfer): the node transfer between two meshes of the tube and a coupled run
with the EP on a finer preset than the mechanics.

* equal meshes: the transfer matrix is the identity (to the curved cells' pull-back tolerance);
* default -> quick nodes (the direction of u_s) and quick -> default (the displacement with feedback): a linear
  field within the source mesh's own curvature error (1.5 |grad f| delta, delta the largest offset of a curved
  cell's midside node from its chord); a field of z alone exactly except near the patch outline's curved edges;
* the keys: 'same' and the mechanics preset itself are the one-mesh path, the FMI master and EP-only runs refuse
  another EP mesh with one line naming the key;
* two coupled steps (quick P1/P1 mechanics, EP on default) complete, and u_s at the mechanics nodes is in [0, 1]
  and within the range of the EP field it is interpolated from.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.sparse as sp

from colontwin import scenes
from colontwin.geometry import build_preset
from colontwin.scenes import SceneError
from colontwin.twin.transfer import NodeTransfer, node_coordinates, p1_nodes


@pytest.fixture(scope="module")
def geometries():
    scene = scenes.load("healthy_3d")
    return {name: build_preset(name, patch=scene.patch_spec()) for name in ("quick", "default")}


@pytest.fixture(scope="module")
def meshes(geometries):
    return {name: p1_nodes(geo) for name, geo in geometries.items()}


def _linear(x: np.ndarray, grad: np.ndarray, c: float = 0.3) -> np.ndarray:
    return c + x @ grad


def test_equal_meshes_give_the_identity(meshes):
    V, perm = meshes["quick"]
    T = NodeTransfer(V, perm, V, perm)
    assert abs(T.matrix - sp.identity(perm.size, format="csr")).max() < 1e-10
    u = np.random.default_rng(0).random(perm.size)
    assert np.max(np.abs(T(u) - u)) < 1e-10


def curvature_offset(geometry) -> float:
    """The geometry's own curvature error (cm): the largest distance of a curved cell's midside node from the
    midpoint of its edge's vertices, i.e. of the quadratic cell from its straight chord cell."""
    import basix

    x, dm = geometry.mesh.geometry.x, geometry.mesh.geometry.dofmaps[0]
    edges = basix.topology(basix.CellType.tetrahedron)[1]  # midside node 4 + k sits on edge k
    return max(float(np.linalg.norm(x[dm[:, 4 + k]] - 0.5 * (x[dm[:, a]] + x[dm[:, b]]), axis=1).max())
               for k, (a, b) in enumerate(edges))


@pytest.mark.parametrize("source,target", [("default", "quick"), ("quick", "default")])
def test_linear_fields_at_the_target_nodes(meshes, geometries, source, target):
    """A field linear in x: P1 on a quadratic cell is linear in the reference cell, so it misses f(x) by
    grad f . (x - x_chord(X)), at most 1.5 delta |grad f| in a tetrahedron (sum over its six edges of
    4 lambda_i lambda_j <= 3/2 times the largest midside offset delta). Measured here: 0.011 |g| (delta = 0.019 cm)
    from default, 0.057 |g| (delta = 0.075 cm) from quick; the field is exact (1e-12) away from curved edges."""
    (Vs, ps), (Vt, pt) = meshes[source], meshes[target]
    T = NodeTransfer(Vs, ps, Vt, pt)
    xs, xt = node_coordinates(Vs, ps), node_coordinates(Vt, pt)
    delta = curvature_offset(geometries[source])
    assert 0.01 < delta < 0.1  # quick ~0.075, default ~0.019 cm
    for g in (np.array([0.0, 0.0, 0.02]), np.array([0.1, -0.2, 0.02])):
        err = np.abs(T(_linear(xs, g)) - _linear(xt, g))
        assert err.max() < 1.5 * delta * np.linalg.norm(g), (err.max(), delta)
    # the axis is straight: a field of z alone is exact except at nodes near the patch outline's curved edges
    gz = np.array([0.0, 0.0, 1.0])
    err = np.abs(T(_linear(xs, gz)) - _linear(xt, gz))
    assert np.mean(err > 1e-9) < 0.1 and np.all(np.abs(xt[err > 1e-9, 2] - 25.0) < 3.5)
    # vector fields component-wise, flat x y z per node
    d = np.column_stack([_linear(xs, g), _linear(xs, gz), _linear(xs, -g)]).ravel()
    dt = T.vector(d).reshape(-1, 3)
    assert np.max(np.abs(dt[:, 1] - T(_linear(xs, gz)))) < 1e-12
    assert np.max(np.abs(dt[:, 0] + dt[:, 2] - 2 * 0.3)) < 1e-12


def test_bad_block_sizes_are_one_line_errors(meshes):
    (Vs, ps), (Vt, pt) = meshes["default"], meshes["quick"]
    T = NodeTransfer(Vs, ps, Vt, pt)
    with pytest.raises(ValueError, match=f"expected {ps.size} nodal values"):
        T(np.zeros(3))
    with pytest.raises(ValueError, match="3 per node"):
        T.vector(np.zeros(5))


def ep_preset(scene, preset):
    return scenes.resolve_plan(scene, preset).ep_preset


def test_the_key_chooses_the_ep_mesh_and_the_unsupported_paths_refuse_it():
    from colontwin.geometry import PRESETS
    from colontwin.parameters import EP

    assert set(EP["mesh_preset"].choices) == {"same", "axial", "window", *PRESETS}  # the presets, the axis, the window EP
    assert ep_preset(scenes.load("healthy_3d"), "quick") is None  # default 'same'
    scene = scenes.load("healthy_3d", {"ep": {"mesh_preset": "default"}})
    assert ep_preset(scene, "default") is None and ep_preset(scene, "quick") == "default"
    only = scenes.load("healthy_3d", {"ep": {"mesh_preset": "default"}, "run": {"mode": "ep_only"}})
    with pytest.raises(SceneError, match="EP-only run has no mechanics mesh; run it with --preset default"):
        ep_preset(only, "quick")
    with pytest.raises(SceneError, match="mesh_preset"):
        scenes.load("healthy_3d", {"ep": {"mesh_preset": "finest"}})


@pytest.fixture(scope="module")
def finer_ep_run(tmp_path_factory):
    """healthy_3d on quick with the EP on the default preset's mesh, 2 steps, the in-process loop: (scene, its
    output folder, its summary); shared by the two tests below."""
    from colontwin.coupling import run_scene

    scene = scenes.load("healthy_3d", {"run": {"t_end": 0.8, "H": 0.4, "warmup": 16.0},
                                    "mechanics": {"element": "P1P1"}, "ep": {"mesh_preset": "default"}})
    out = tmp_path_factory.mktemp("finer_ep") / "direct"
    return scene, out, run_scene(scene, out, "quick", driver="direct", progress=False)


def test_the_fmi_master_runs_colonep_on_its_own_mesh_as_the_direct_loop_does(tmp_path, finer_ep_run):
    """ColonEP built with ep_colon.msh (the default preset) exchanging at the quick mesh's nodes: the FMI master
    writes what the in-process loop writes."""
    import zipfile

    from colontwin.coupling import run_scene
    from colontwin.paths import repo_fmus_dir
    from colontwin.twin.specs import ensure_fmus

    scene, direct, s_d = finer_ep_run
    fmus = ensure_fmus(scenes.resolve_plan(scene, "quick"), scene, tmp_path / "fmus", repo_fmus_dir())
    assert "resources/ep_colon.msh" in zipfile.ZipFile(fmus["ColonEP"]).namelist()
    assert "resources/ep_colon.msh" not in zipfile.ZipFile(fmus["ColonMechanics"]).namelist()
    s_m = run_scene(scene, tmp_path / "master", "quick", fmus=fmus, progress=False)
    assert s_m["status"] == s_d["status"] == "completed" and s_m["ep_preset"] == "default"
    for name in ("hrm_lame.csv", "hrm.csv"):
        m, d = (np.loadtxt(k / name, delimiter=",", skiprows=1, ndmin=2) for k in (tmp_path / "master", direct))
        assert m.shape == d.shape == (2, 37) and np.abs(m - d).max() <= 1e-9 * max(1.0, np.abs(d).max())


def test_coupled_run_with_the_ep_on_a_finer_mesh(finer_ep_run):
    from colontwin.coupling.scene import inprocess_components
    from colontwin.twin.transfer import TransferredEP

    scene, out, summary = finer_ep_run
    assert summary["status"] == "completed" and summary["rows"] == 2
    assert summary["ep_preset"] == "default" and summary["preset"] == "quick"
    assert summary["steps"]["mechanics_solves"] == 2
    assert json.loads((out / "summary.json").read_text())["ep_preset"] == "default"
    p = np.loadtxt(out / "hrm_lame.csv", delimiter=",", skiprows=1, ndmin=2)[:, 1:]
    assert np.all(np.isfinite(p)) and np.abs(p).max() > 1e-3  # an active wave loads the sensors

    steppers, geo = inprocess_components(scenes.resolve_plan(scene, "quick"), scene)
    try:
        ep = steppers[0].component
        assert isinstance(ep, TransferredEP)
        ep.step(0.0, 0.4)
        u_mech, u_ep = ep.blocks["u_s"], ep.inner.blocks["u_s"]
        assert u_mech.size < u_ep.size
        assert 0.0 <= u_mech.min() and u_mech.max() <= 1.0 and u_mech.max() > 0.5  # a wave front under way
        assert u_ep.min() - 1e-9 <= u_mech.min() and u_mech.max() <= u_ep.max() + 1e-9
    finally:
        for st in steppers:
            st.close()


def test_feedback_moves_the_displacement_to_the_ep_nodes(geometries):
    """With mechano-electric feedback the mechanics' nodal displacement (quick nodes) reaches the EP (default nodes)
    before the step, within the quick mesh's curvature error for a field linear in x."""
    from colontwin.manometry import sensor_z
    from colontwin.twin.transfer import TransferredEP

    params = scenes.load("healthy_3d", {"ep": {"mechano_electric_feedback": True}}).ep.as_dict()
    comp = TransferredEP(geometries["default"], geometries["quick"], params, patch_enabled=False, warmup=0.0,
                         sensor_z=sensor_z(50.0))
    try:
        assert comp.to_ep is not None and comp.blocks["u_s"].size == comp.to_mech.n_to
        x_mech = node_coordinates(*p1_nodes(geometries["quick"]))
        x_ep = node_coordinates(comp.ep.V, comp.inner.perm)
        grad = np.diag([0.01, 0.01, 0.02])  # a small linear stretch (cm per cm)
        comp.blocks["displacement"][:] = (x_mech @ grad).ravel()
        comp.step(0.0, 0.1)
        got = comp.inner.blocks["displacement"].reshape(-1, 3)
        err = np.abs(got - x_ep @ grad).max()
        assert err < 1.5 * curvature_offset(geometries["quick"]) * 0.02, err
        assert np.all(np.isfinite(comp.ep.u_s.x.array)) and abs(comp.ep.t - 0.1) < 1e-12
    finally:
        comp.close()


def test_expected_error_tells_the_ep_mesh_apart():
    from colontwin.coupling.expected import expected_error

    row = {"name": "q", "preset": "quick", "element": "P2P1", "H": 0.4, "lame_rel_l2": 0.8, "lame_peak": 0.1,
           "catheter_rel_l2": 0.4, "catheter_peak": 0.2}
    front = {"scene": "healthy_3d", "reference": "ref", "rows": [row, {**row, "name": "q-epd", "ep_preset": "default",
                                                                    "lame_rel_l2": 0.3}]}
    run = {"preset": "quick", "element": "P2P1", "H": 0.4}
    assert expected_error(run, front=front)["variant"] == "q"
    got = expected_error({**run, "ep_preset": "default"}, front=front)
    assert got["variant"] == "q-epd" and got["lame_rel_l2"] == 0.3
    miss = expected_error({**run, "ep_preset": "fine"}, front={**front, "rows": [row]})
    assert miss["variant"] is None and "ep_preset = fine" in miss["note"]
