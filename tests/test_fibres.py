"""colontwin.fibres: rule-based fibres against the analytic directions of a straight tube (Appendix C)."""

import math

import dolfinx_solver  # noqa: F401

import dolfinx
import numpy as np
import pytest
import ufl

from colontwin import geometry as G
from colontwin.fibres import compute_fibres

THETA = 39.5
NAMES = ("n_l", "n_c", "n_r", "n_d1", "n_d2")


def _exact(mesh, theta):
    """e_z, -e_theta (= e_r x e_z), e_r and the +-theta rotations of n_c about e_r."""
    x = ufl.SpatialCoordinate(mesh)
    r = ufl.sqrt(x[0] ** 2 + x[1] ** 2)
    e_r = ufl.as_vector((x[0] / r, x[1] / r, 0.0))
    e_z = ufl.as_vector((0.0, 0.0, 1.0))
    n_c = ufl.as_vector((x[1] / r, -x[0] / r, 0.0))
    c, s = math.cos(math.radians(theta)), math.sin(math.radians(theta))
    return {"n_l": e_z, "n_c": n_c, "n_r": e_r, "n_d1": c * n_c - s * e_z, "n_d2": c * n_c + s * e_z}


def _l2_errors(geom, fibres):
    dx = ufl.Measure("dx", domain=geom.mesh, metadata={"quadrature_degree": 4})
    vol = dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx))
    out = {}
    for name, e in _exact(geom.mesh, fibres.theta).items():
        d = getattr(fibres, name) - e
        out[name] = math.sqrt(dolfinx.fem.assemble_scalar(dolfinx.fem.form(ufl.inner(d, d) * dx)) / vol)
    return out


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("meshes")


@pytest.fixture(scope="module")
def tubes(cache):
    """Short straight tubes (paper's radii) at two mesh sizes, with their fibres."""
    out = {}
    for h in (0.5, 0.25):
        geom = G.build_colon(length=2.0, mesh_size=h, cache_dir=cache)
        out[h] = (geom, compute_fibres(geom, theta=THETA))
    return out


def test_analytic_l2_error_decreases(tubes):
    e_coarse = _l2_errors(*tubes[0.5])
    e_fine = _l2_errors(*tubes[0.25])
    for name in NAMES:
        assert e_coarse[name] < 1.5e-2, (name, e_coarse[name])
        assert e_fine[name] < 0.6 * e_coarse[name], (name, e_coarse[name], e_fine[name])
    # measured orders: ~2 for n_l (only the faceted Neumann walls perturb zeta = z / L), ~1 for the rest
    assert math.log2(e_coarse["n_l"] / e_fine["n_l"]) > 1.5
    assert math.log2(e_coarse["n_r"] / e_fine["n_r"]) > 0.8


def test_unit_and_orthonormal_at_nodes(tubes):
    geom, f = tubes[0.25]
    v = {name: getattr(f, name).x.array.reshape(-1, 3) for name in NAMES}
    for name in NAMES:
        assert np.allclose(np.linalg.norm(v[name], axis=1), 1.0, rtol=0, atol=1e-12), name
    dot = lambda a, b: np.abs(np.sum(v[a] * v[b], axis=1)).max()  # noqa: E731
    assert dot("n_l", "n_r") < 1e-12 and dot("n_l", "n_c") < 1e-12 and dot("n_r", "n_c") < 1e-12
    assert np.allclose(np.cross(v["n_r"], v["n_l"]), v["n_c"], atol=1e-12)  # n_c = n_r x n_l
    # helical families: in the tangent plane, at +-theta from n_c, symmetric about it
    assert dot("n_d1", "n_r") < 1e-12 and dot("n_d2", "n_r") < 1e-12
    c = math.cos(math.radians(THETA))
    assert np.allclose(np.sum(v["n_d1"] * v["n_c"], axis=1), c, atol=1e-12)
    assert np.allclose(np.sum(v["n_d2"] * v["n_c"], axis=1), c, atol=1e-12)
    assert np.allclose(v["n_d1"] + v["n_d2"], 2 * c * v["n_c"], atol=1e-12)
    assert np.allclose(np.sum(v["n_d1"] * v["n_l"], axis=1), -math.sin(math.radians(THETA)), atol=1e-12)


def test_orientation_conventions(tubes):
    geom, f = tubes[0.5]
    x = f.n_l.function_space.tabulate_dof_coordinates()
    r = np.hypot(x[:, 0], x[:, 1])
    e_r = np.stack([x[:, 0] / r, x[:, 1] / r, 0 * r], axis=1)
    e_t = np.stack([-x[:, 1] / r, x[:, 0] / r, 0 * r], axis=1)
    assert f.n_l.x.array.reshape(-1, 3)[:, 2].min() > 0.99  # +z: proximal -> distal
    assert np.sum(f.n_r.x.array.reshape(-1, 3) * e_r, axis=1).min() > 0.95  # outward
    assert np.sum(f.n_c.x.array.reshape(-1, 3) * e_t, axis=1).max() < -0.95  # n_c = -e_theta
    # the Laplace potentials themselves: zeta_l = z / L, zeta_r = ln(r / r_i) / ln(r_o / r_i) at the nodes
    xs = f.zeta_l.function_space.tabulate_dof_coordinates()
    assert np.allclose(f.zeta_l.x.array, xs[:, 2] / geom.length, atol=5e-3)
    rs = np.hypot(xs[:, 0], xs[:, 1])
    assert np.allclose(f.zeta_r.x.array, np.log(rs / 2.5) / np.log(3.0 / 2.5), atol=2e-2)


def test_theta_argument(tubes):
    geom, _ = tubes[0.5]
    f0 = compute_fibres(geom, theta=0.0)
    assert np.allclose(f0.n_d1.x.array, f0.n_c.x.array) and np.allclose(f0.n_d2.x.array, f0.n_c.x.array)
    f90 = compute_fibres(geom, theta=90.0)
    assert np.allclose(f90.n_d2.x.array, f90.n_l.x.array, atol=1e-12)
    assert compute_fibres(geom).theta == 39.5  # default read from colontwin.parameters
    with pytest.raises(ValueError, match="theta"):
        compute_fibres(geom, theta=120.0)


def test_patch_does_not_disturb_fibres(cache):
    """The patch is an internal sub-volume: the fibres around it stay those of the tube."""
    geom = G.build_colon(length=10.0, mesh_size=1.0, patch={"center_z": 5.0}, cache_dir=cache)
    f = compute_fibres(geom)
    err = _l2_errors(geom, f)
    assert max(err.values()) < 2e-2, err
