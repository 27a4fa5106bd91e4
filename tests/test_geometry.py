"""colontwin.geometry: the tube, its tags, the conforming patch, determinism, the mesh cache, validation."""

import math
import subprocess
import sys
import time
from pathlib import Path

import dolfinx_solver  # noqa: F401

import dolfinx
import gmsh
import numpy as np
import pytest
import ufl

from colontwin import geometry as G
from colontwin.geometry import TAGS, PatchSpec


def _integral(mesh, form_integrand, measure):
    return dolfinx.fem.assemble_scalar(dolfinx.fem.form(form_integrand * measure))


def _measures(geom):
    md = {"quadrature_degree": 1 if geom.geometry_order == 1 else 2}
    dx = ufl.Measure("dx", domain=geom.mesh, subdomain_data=geom.cell_tags, metadata=md)
    ds = ufl.Measure("ds", domain=geom.mesh, subdomain_data=geom.facet_tags, metadata=md)
    return dx, ds


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("meshes")


@pytest.fixture(scope="module")
def quick(cache):
    t0 = time.perf_counter()
    geom = G.build_preset("quick", cache_dir=cache)
    return geom, time.perf_counter() - t0


def test_quick_preset_shape_and_tags(quick):
    geom, _ = quick
    L, ri, ro = geom.length, geom.inner_radius, geom.outer_radius
    assert (L, ri, ro) == (50.0, 2.5, 3.0) and geom.patch == PatchSpec()
    x = geom.mesh.geometry.x
    r = np.hypot(x[:, 0], x[:, 1])
    assert r.min() >= ri * (1 - 1e-6) and r.max() <= ro * (1 + 1e-6)
    assert np.isclose(r.min(), ri, rtol=1e-6) and np.isclose(r.max(), ro, rtol=1e-6)
    assert x[:, 2].min() == pytest.approx(0.0, abs=1e-9) and x[:, 2].max() == pytest.approx(L, rel=1e-12)
    assert geom.geometry_order == 2 and geom.mesh.geometry.cmaps[0].degree == 2  # curved cells
    assert 2000 < geom.mesh.topology.index_map(0).size_local < 6000  # "a few thousand vertices"

    num_cells = geom.mesh.topology.index_map(3).size_local
    assert sorted(set(geom.cell_tags.values)) == [TAGS["tissue"], TAGS["patch"]]
    assert len(geom.cell_tags.indices) == num_cells  # every cell tagged once
    assert len(G.patch_cells(geom)) == np.count_nonzero(geom.cell_tags.values == TAGS["patch"]) > 0

    dx, ds = _measures(geom)
    # Areas and volumes of the curved cylinders: 1e-4 (a faceted one misses the lumen area by 0.5 %, see
    # test_straight_cells_are_faceted)
    areas = {name: _integral(geom.mesh, 1.0, ds(TAGS[name])) for name in ("inner", "outer", "proximal", "distal")}
    assert areas["inner"] == pytest.approx(2 * math.pi * ri * L, rel=1e-4)
    assert areas["outer"] == pytest.approx(2 * math.pi * ro * L, rel=1e-4)
    for end in ("proximal", "distal"):
        assert areas[end] == pytest.approx(math.pi * (ro**2 - ri**2), rel=1e-3)
    total = _integral(geom.mesh, 1.0, dx)
    assert total == pytest.approx(math.pi * (ro**2 - ri**2) * L, rel=1e-4)
    # All boundary facets are tagged: tagged area = total boundary area.
    assert sum(areas.values()) == pytest.approx(_integral(geom.mesh, 1.0, ufl.ds(domain=geom.mesh, metadata=ds.metadata())),
                                           rel=1e-12)


def test_patch_volume_and_location(quick):
    geom, _ = quick
    p, ri = geom.patch, geom.inner_radius
    dx, _ = _measures(geom)
    vol = _integral(geom.mesh, 1.0, dx(TAGS["patch"]))
    flat = math.pi * p.r_min * p.r_max * p.thickness
    assert vol == pytest.approx(flat, rel=0.10)  # the criterion
    # curvature correction 1 + h / (2 r_i) = 1.06: the mesh must see it (faceting costs < 1 %)
    assert p.volume(ri) == pytest.approx(flat * 1.06)
    assert vol == pytest.approx(p.volume(ri), rel=1e-5)  # curved cells: the patch surface is not faceted
    assert vol / flat > 1.04
    # every patch cell lies in the ellipse (dz/r_max)^2 + (r_i dphi/r_min)^2 <= 1, r in [r_i, r_i + h]
    x = geom.mesh.geometry.x[geom.mesh.geometry.dofmaps[0][G.patch_cells(geom)]]  # (n, 4, 3)
    r = np.hypot(x[..., 0], x[..., 1])
    s = ((x[..., 2] - p.center_z) / p.r_max) ** 2 + (ri * np.arctan2(x[..., 1], x[..., 0]) / p.r_min) ** 2
    assert s.max() <= 1 + 1e-3 and s.max() > 0.98
    assert r.min() >= ri * (1 - 1e-6) and r.max() <= (ri + p.thickness) * (1 + 1e-6)
    assert r.max() == pytest.approx(ri + p.thickness, rel=1e-6)


def test_patch_refined(quick):
    geom, _ = quick
    x = geom.mesh.geometry.x[geom.mesh.geometry.dofmaps[0]]
    edge = np.mean([np.linalg.norm(x[:, a] - x[:, b], axis=1) for a in range(4) for b in range(a)], axis=0)
    pc = G.patch_cells(geom)
    far = np.abs(x.mean(axis=1)[:, 2] - geom.patch.center_z) > 8.0
    assert edge[pc].mean() < 0.45 * edge[far].mean()
    assert edge[far].mean() == pytest.approx(geom.mesh_size, rel=0.2)  # global size stays mesh_size
    assert edge.max() < 1.6 * geom.mesh_size


def test_cache_hit_and_load(quick, cache):
    geom, t_build = quick
    t0 = time.perf_counter()
    again = G.build_preset("quick", cache_dir=cache)
    t_load = time.perf_counter() - t0
    assert again.msh_path == geom.msh_path and geom.msh_path.with_suffix(".json").exists()
    assert t_load < 0.5 * t_build
    assert np.array_equal(again.mesh.geometry.x, geom.mesh.geometry.x)
    assert np.array_equal(again.mesh.geometry.dofmaps[0], geom.mesh.geometry.dofmaps[0])
    loaded = G.load_colon(geom.msh_path)
    assert loaded.patch == geom.patch and loaded.mesh_size == geom.mesh_size == 1.0
    assert np.array_equal(loaded.mesh.geometry.x, geom.mesh.geometry.x)
    # different parameters, different file
    other = G.build_colon(length=6.0, mesh_size=1.0, cache_dir=cache)
    assert other.msh_path != geom.msh_path


def test_rebuild_is_deterministic(quick, tmp_path):
    """A fresh gmsh run in another process (empty cache) writes the byte-identical mesh file."""
    geom, _ = quick
    code = (f"from colontwin import geometry as G; "
            f"print(G.build_preset('quick', cache_dir={str(tmp_path)!r}).msh_path)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    fresh = Path(out.stdout.strip().splitlines()[-1])
    assert fresh.parent == tmp_path and fresh.name == geom.msh_path.name
    assert fresh.read_bytes() == geom.msh_path.read_bytes()
    reread = G.load_colon(fresh)
    assert np.array_equal(reread.mesh.geometry.x, geom.mesh.geometry.x)
    assert np.array_equal(reread.mesh.geometry.input_global_indices, geom.mesh.geometry.input_global_indices)
    assert np.array_equal(reread.cell_tags.values, geom.cell_tags.values)


def test_cache_dir_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("COLONTWIN_CACHE", str(tmp_path / "env"))
    geom = G.build_colon(length=4.0, mesh_size=1.0)
    assert geom.msh_path.parent == tmp_path / "env" / "meshes" and geom.msh_path.exists()
    assert geom.patch is None and len(G.patch_cells(geom)) == 0
    assert sorted(set(geom.cell_tags.values)) == [TAGS["tissue"]]
    assert sorted(set(geom.facet_tags.values)) == [11, 12, 13, 14]


def test_input_node_order(quick):
    geom, _ = quick
    V = dolfinx.fem.functionspace(geom.mesh, ("Lagrange", 1))
    perm = G.input_node_order(V)
    n = V.dofmap.index_map.size_local
    assert np.array_equal(np.sort(perm[:n]), np.arange(n))  # serial: a permutation of the gmsh nodes
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.merge(str(geom.msh_path))
        tags, coords, _ = gmsh.model.mesh.getNodes()
    finally:
        gmsh.finalize()
    x_input = np.empty((len(tags), 3))
    x_input[tags.astype(np.int64) - 1] = coords.reshape(-1, 3)
    assert np.array_equal(geom.mesh.geometry.x, x_input[geom.mesh.geometry.input_global_indices])
    # curved mesh: the P1 nodes are the cell vertices, numbered in gmsh order with the mid-edge nodes skipped
    vertex_tags = np.unique(geom.mesh.geometry.input_global_indices[geom.mesh.geometry.dofmaps[0][:, :4]])
    assert vertex_tags.size == n
    assert np.allclose(V.tabulate_dof_coordinates(), x_input[vertex_tags][perm], rtol=0, atol=1e-12)
    W = dolfinx.fem.functionspace(geom.mesh, ("Lagrange", 1, (3,)))
    assert np.array_equal(G.input_node_order(W), perm)
    with pytest.raises(ValueError, match="'V'"):
        G.input_node_order(dolfinx.fem.functionspace(geom.mesh, ("Lagrange", 2)))


def test_straight_cells_are_faceted(cache):
    """geometry_order 1: straight cells, P1 nodes = gmsh nodes (perm = tag - 1), a faceted lumen (area -0.5 %)."""
    geom = G.build_colon(mesh_size=1.0, patch=None, geometry_order=1, cache_dir=cache)
    assert geom.geometry_order == 1 and geom.mesh.geometry.cmaps[0].degree == 1
    V = dolfinx.fem.functionspace(geom.mesh, ("Lagrange", 1))
    perm = G.input_node_order(V)
    x_input = np.empty_like(geom.mesh.geometry.x)
    x_input[np.asarray(geom.mesh.geometry.input_global_indices)] = geom.mesh.geometry.x
    assert x_input.shape[0] == perm.size == geom.mesh.topology.index_map(0).size_local
    assert np.allclose(V.tabulate_dof_coordinates(), x_input[perm], rtol=0, atol=1e-12)
    dx, ds = _measures(geom)
    inner = _integral(geom.mesh, 1.0, ds(TAGS["inner"]))
    assert -6e-3 < inner / (2 * math.pi * 2.5 * 50.0) - 1 < -3e-3


def test_rotated_full_thickness_patch(cache):
    """A patch at 90 deg spanning the whole wall: conforming, volume exact to faceting, outer face tagged outer."""
    ri, w = 2.5, 0.5
    patch = {"r_min": 1.5, "r_max": 2.0, "thickness": w, "center_z": 5.0, "center_angle": 90.0}
    geom = G.build_colon(length=10.0, inner_radius=ri, wall_thickness=w, mesh_size=1.0, patch=patch, cache_dir=cache)
    dx, ds = _measures(geom)
    vol = _integral(geom.mesh, 1.0, dx(TAGS["patch"]))
    assert vol == pytest.approx(PatchSpec(**patch).volume(ri), rel=1.5e-2)
    assert _integral(geom.mesh, 1.0, ds(TAGS["outer"])) == pytest.approx(2 * math.pi * 3.0 * 10.0, rel=1e-2)
    x = ufl.SpatialCoordinate(geom.mesh)
    centroid = [_integral(geom.mesh, x[i], dx(TAGS["patch"])) / vol for i in range(3)]
    assert abs(centroid[0]) < 0.02 and 2.0 < centroid[1] < 3.0 and centroid[2] == pytest.approx(5.0, abs=0.02)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"length": 0.0}, "length"),
        ({"length": -5.0}, "length"),
        ({"inner_radius": 0.0}, "inner_radius"),
        ({"wall_thickness": -0.1}, "wall_thickness"),
        ({"mesh_size": 0.0}, "mesh_size"),
        ({"mesh_size": float("nan")}, "mesh_size"),
        ({"patch": {"r_min": 0.0}}, "r_min"),
        ({"patch": {"r_max": -1.0}}, "r_max"),
        ({"patch": {"thickness": 0.0}}, "thickness"),
        ({"patch": {"thickness": 0.6}}, "thickness"),  # thicker than the 0.5 cm wall
        ({"patch": {"r_min": 8.0}}, "r_min"),  # 2 r_min = 16 > 2 pi 2.5 = 15.7
        ({"patch": {"center_z": 1.0}}, "center_z"),  # [-2, 4] leaves the tube
        ({"patch": {"center_z": 49.0, "r_max": 2.0}}, "center_z"),
        ({"patch": {"r_max": 30.0}}, "center_z"),
        ({"patch": {"colour": 1}}, "colour"),
        ({"patch": {}, "patch_mesh_size": 0.0}, "patch_mesh_size"),
        ({"geometry_order": 3}, "geometry_order"),
        ({"geometry_order": True}, "geometry_order"),
    ],
)
def test_bad_input_names_the_parameter(kwargs, name, tmp_path):
    with pytest.raises(ValueError, match=name):
        G.build_colon(cache_dir=tmp_path, **kwargs)
    assert not any(tmp_path.iterdir())  # nothing built


def test_bad_preset():
    with pytest.raises(ValueError, match="preset"):
        G.build_preset("huge")


def test_mesh_command_writes_paraview_files(quick, cache, tmp_path, monkeypatch, capsys):
    from types import SimpleNamespace

    from colontwin.export import mesh_command, summary

    geom, _ = quick
    monkeypatch.setattr(G, "default_cache_dir", lambda: cache)  # reuse the fixture's mesh
    args = SimpleNamespace(quick=True, preset=None, out=str(tmp_path / "out"), r_max=None, no_patch=False)
    assert mesh_command(args) == 0
    s = summary(geom)
    line = capsys.readouterr().out.strip()
    assert line.count("\n") == 0 and f"cells={s['cells']}" in line and f"patch_cells={s['patch_cells']}" in line
    assert s["vertices"] == geom.mesh.topology.index_map(0).size_local and s["patch_cells"] == len(G.patch_cells(geom))
    assert s["patch_volume"] == pytest.approx(geom.patch.volume(2.5), rel=1e-2)
    out = tmp_path / "out"
    assert (out / "mesh.xdmf").exists() and (out / "mesh.h5").exists() and (out / "fibres.bp").is_dir()
    assert (out / "colon.msh").read_bytes() == geom.msh_path.read_bytes()
    with dolfinx.io.XDMFFile(geom.mesh.comm, out / "mesh.xdmf", "r") as f:
        mesh = f.read_mesh()
        mesh.topology.create_connectivity(2, 3)
        ct = f.read_meshtags(mesh, "cell_tags")
        ft = f.read_meshtags(mesh, "facet_tags")
    assert mesh.topology.index_map(3).size_global == s["cells"]
    assert np.count_nonzero(ct.values == TAGS["patch"]) == s["patch_cells"]
    assert sorted(set(ft.values)) == [11, 12, 13, 14] and len(ft.values) == len(geom.facet_tags.values)
    # no patch, other preset file name
    args = SimpleNamespace(quick=True, preset=None, out=str(tmp_path / "healthy_3d"), r_max=None, no_patch=True)
    assert mesh_command(args) == 0
    line = capsys.readouterr().out
    assert "patch_cells=0 " in line and "patch_volume=0.0000" in line and "healthy_3d" in line
