"""colontwin.geometry_layered: the wall as curved hexahedra in layers through the thickness: patch volume, tags,
the layer interface at the patch's deep face, the cache, validation, and the fibres on it."""

import math

import dolfinx_solver  # noqa: F401

import dolfinx
import numpy as np
import pytest
import ufl

from colontwin import fibres as fibres_module
from colontwin import geometry_layered as GL
from colontwin.geometry import TAGS, PatchSpec

RI, W, L = 2.5, 0.5, 50.0


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("meshes")


@pytest.fixture(scope="module", params=GL.CELLS)
def layered(cache, request):
    """The paper's tube and patch, 1 cm cells (patch 0.3 cm), 3 layers through the wall (2 in the patch)."""
    return GL.build_layered(mesh_size=1.0, n_r=3, patch=PatchSpec(), cache_dir=cache, cell=request.param)


def _integrals(geom, integrand_fn, measure="dx"):
    m = geom.mesh
    tags = geom.cell_tags if measure == "dx" else geom.facet_tags
    d = ufl.Measure(measure, domain=m, subdomain_data=tags, metadata={"quadrature_degree": 6})
    return lambda tag=None: dolfinx.fem.assemble_scalar(dolfinx.fem.form(integrand_fn(m) * (d if tag is None
                                                                                           else d(tag))))


def test_cells_are_curved_and_layered(layered):
    m = layered.mesh
    assert m.topology.cell_type.name in GL.CELLS and m.geometry.cmaps[0].degree == 2
    D = dolfinx.fem.functionspace(m, ("DG", 0))
    detJ = dolfinx.fem.Function(D)
    detJ.interpolate(dolfinx.fem.Expression(ufl.JacobianDeterminant(m), D.element.interpolation_points))
    assert detJ.x.array.min() > 0.0  # positively oriented cells, none folded
    r = np.hypot(m.geometry.x[:, 0], m.geometry.x[:, 1])
    radii = GL.layer_radii(RI, W, 3, 0.3)
    assert np.allclose(radii, [2.5, 2.65, 2.8, 3.0])  # an interface at the patch's deep face r_i + h
    levels = np.sort(np.concatenate([radii, 0.5 * (radii[1:] + radii[:-1])]))
    assert np.abs(r[:, None] - levels[None, :]).min(axis=1).max() < 1e-12  # every node on its exact cylinder


def test_patch_volume_and_tags(layered):
    vol = _integrals(layered, lambda m: dolfinx.fem.Constant(m, 1.0))
    exact = PatchSpec().volume(RI)
    assert abs(vol(TAGS["patch"]) / exact - 1) < 1e-4  # measured 1.3e-6 (hexahedra), 2.5e-6 (tetrahedra)
    assert abs(vol() / (math.pi * ((RI + W) ** 2 - RI**2) * L) - 1) < 1e-4
    assert abs(vol(TAGS["tissue"]) + vol(TAGS["patch"]) - vol()) < 1e-9
    area = _integrals(layered, lambda m: dolfinx.fem.Constant(m, 1.0), "ds")
    for key, exact_area in (("inner", 2 * math.pi * RI * L), ("outer", 2 * math.pi * (RI + W) * L),
                            ("proximal", math.pi * ((RI + W) ** 2 - RI**2)),
                            ("distal", math.pi * ((RI + W) ** 2 - RI**2))):
        assert abs(area(TAGS[key]) / exact_area - 1) < 1e-4, key
    # every boundary facet carries exactly one tag, and only boundary facets are tagged
    m = layered.mesh
    m.topology.create_connectivity(2, 3)
    boundary = np.sort(dolfinx.mesh.exterior_facet_indices(m.topology))
    assert np.array_equal(np.sort(layered.facet_tags.indices), boundary)
    assert set(np.unique(layered.cell_tags.values)) == {TAGS["tissue"], TAGS["patch"]}
    # the patch cells are the cells whose midpoint lies in the patch set (ellipse in (phi, z), r_i <= r <= r_i + h)
    mid = dolfinx.mesh.compute_midpoints(m, 3, np.arange(m.topology.index_map(3).size_local, dtype=np.int32))
    p = PatchSpec()
    phi = np.arctan2(mid[:, 1], mid[:, 0])
    ell = ((mid[:, 2] - p.center_z) / p.r_max) ** 2 + (RI * phi / p.r_min) ** 2
    inside = np.hypot(mid[:, 0], mid[:, 1]) < RI + p.thickness
    tagged = np.zeros(mid.shape[0], bool)
    tagged[layered.cell_tags.find(TAGS["patch"])] = True
    assert not np.any(tagged & ~inside) and not np.any(tagged & (ell > 1.2))
    assert not np.any(~tagged & inside & (ell < 0.8))


def test_cache_and_validation(cache, layered):
    cell = layered.mesh.topology.cell_type.name
    again = GL.build_layered(mesh_size=1.0, n_r=3, patch=PatchSpec(), cache_dir=cache, cell=cell)
    assert again.msh_path == layered.msh_path and again.msh_path.name.startswith("layered-")
    assert GL.build_layered(length=2.0, mesh_size=1.0, n_r=2, cache_dir=cache).msh_path != layered.msh_path
    with pytest.raises(ValueError, match="n_r"):
        GL.build_layered(mesh_size=1.0, n_r=1, patch=PatchSpec(), cache_dir=cache)  # no interface at r_i + h
    with pytest.raises(ValueError, match="n_r"):
        GL.build_layered(mesh_size=1.0, n_r=0, cache_dir=cache)
    with pytest.raises(ValueError, match="cell"):
        GL.build_layered(mesh_size=1.0, cell="prism", cache_dir=cache)
    with pytest.raises(ValueError, match="aspect"):
        GL.build_layered(mesh_size=1.0, aspect=-1.0, cache_dir=cache)
    assert GL.ep_preset_of("layered") in ("quick", "default", "fine") and GL.ep_preset_of("quick") is None


def test_fibres_unit_and_orthogonal(layered):
    f = fibres_module.compute_fibres(layered)
    vec = {k: getattr(f, k).x.array.reshape(-1, 3) for k in ("n_l", "n_c", "n_r", "n_d1", "n_d2")}
    for k, v in vec.items():
        assert np.abs(np.linalg.norm(v, axis=1) - 1).max() < 1e-12, k
    for a, b in (("n_l", "n_c"), ("n_l", "n_r"), ("n_c", "n_r")):
        assert np.abs(np.sum(vec[a] * vec[b], axis=1)).max() < 1e-12, (a, b)
    # and they are the tube's directions (P1 on the Q2 geometry): n_l = e_z, n_r = e_r
    X = f.n_l.function_space.tabulate_dof_coordinates()
    e_r = np.c_[X[:, :2] / np.hypot(X[:, 0], X[:, 1])[:, None], np.zeros(len(X))]
    assert np.abs(vec["n_l"][:, 2]).min() > 1 - 1e-4  # measured 6e-6 (an angle of 3e-3 rad at the patch)
    cos_r = np.sum(vec["n_r"] * e_r, axis=1)  # n_r is recovered at first order (docs/model/geometry.md, Fibres)
    assert cos_r.min() > 0.99 and cos_r.mean() > 0.999  # measured min 0.9995 (hexahedra), 0.996 (tetrahedra)


def test_presets_are_named_on_the_command_line():
    from colontwin import cli_parser, geometry

    assert cli_parser.PRESET_NAMES == [*geometry.PRESETS, *GL.LAYERED_PRESETS]
    assert all(spec["ep"] in geometry.PRESETS for spec in GL.LAYERED_PRESETS.values())


def test_a_layered_run_keeps_the_ep_on_tetrahedra():
    from colontwin import scenes
    def ep_preset(scene, preset):
        return scenes.resolve_plan(scene, preset).ep_preset

    scene = scenes.load("stiff_patch", {"mechanics": {"model": "full"}, "ep": {"mesh_preset": "same"}})
    assert ep_preset(scene, "layered") == GL.LAYERED_PRESETS["layered"]["ep"]  # [ep] mesh_preset = 'same'
    assert ep_preset(scene, "default") is None
    assert ep_preset(scenes.load("stiff_patch", {"ep": {"mesh_preset": "fine"}}), "layered") == "fine"


@pytest.fixture(scope="module")
def half(cache):
    """The half tube of the mirror symmetry (the side y >= 0 of the patch's plane), tetrahedra, as ``layered``."""
    return GL.build_layered(mesh_size=1.0, n_r=3, patch=PatchSpec(), cache_dir=cache, cell="tetrahedron", mirror=True)


def test_half_tube_volume_tags_and_fibres(half):
    """Half the patch's exact volume and half the wall's, the cut faces (two 0.5 x 50 cm rectangles) tagged, and
    fibres that respect the mirror: n_c normal to the cut plane on it, n_l and n_r in it (to rounding)."""
    vol = _integrals(half, lambda m: dolfinx.fem.Constant(m, 1.0))
    assert abs(vol(TAGS["patch"]) / (0.5 * PatchSpec().volume(RI)) - 1) < 1e-4
    assert abs(vol() / (0.5 * math.pi * ((RI + W) ** 2 - RI**2) * L) - 1) < 1e-4
    area = _integrals(half, lambda m: dolfinx.fem.Constant(m, 1.0), "ds")
    assert abs(area(TAGS["mirror"]) / (2 * W * L) - 1) < 1e-9
    assert half.mesh.geometry.x[:, 1].min() > -1e-12
    f = fibres_module.compute_fibres(half)
    V = f.n_c.function_space
    cut = dolfinx.fem.locate_dofs_topological(V, 2, half.facet_tags.find(TAGS["mirror"]))
    x = V.tabulate_dof_coordinates()[cut]
    e_t = np.stack([-x[:, 1], x[:, 0], 0 * x[:, 0]], axis=1) / np.hypot(x[:, 0], x[:, 1])[:, None]
    along = {k: np.sum(getattr(f, k).x.array.reshape(-1, 3)[cut] * e_t, axis=1) for k in ("n_c", "n_l", "n_r")}
    assert np.abs(np.abs(along["n_c"]) - 1).max() < 1e-12
    assert np.abs(along["n_l"]).max() < 1e-12 and np.abs(along["n_r"]).max() < 1e-12


def test_mirrored_sampler_reads_the_other_side(half):
    """A field symmetric under y -> -y, u = (0.3 x + 0.1 z, 0.5 y, 0.2 x - 0.02 z) (linear in the coordinates: P2 on
    the isoparametric cells represents it exactly), read at whole rings, half of each off the mesh: exactly the
    field there."""
    from colontwin.sampling import MirroredSampler, mirror_normal, ring_points

    V = dolfinx.fem.functionspace(half.mesh, ("Lagrange", 2, (3,)))
    u = dolfinx.fem.Function(V)
    field = lambda x: np.stack([0.3 * x[0] + 0.1 * x[2], 0.5 * x[1], 0.2 * x[0] - 0.02 * x[2]])  # noqa: E731
    u.interpolate(field)
    X = ring_points(np.array([10.0, 25.3]), RI + 0.2, 24, theta0=0.1)
    got = MirroredSampler(V, X, mirror_normal(0.0))(u)
    exact = np.moveaxis(field(np.moveaxis(X, -1, 0)), 0, -1)
    assert (X[..., 1] < 0).sum() == 24 and np.abs(got - exact).max() < 1e-10
