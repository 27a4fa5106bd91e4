"""Rule-based fibre fields of the colon wall (Section 2.3 and Appendix C).

Two Laplace problems on the reference wall, P1:

* longitudinal potential zeta_l: zeta_l = 0 on ``proximal``, 1 on ``distal``, zero flux on ``inner``/``outer``;
* radial potential zeta_r: zeta_r = 0 on ``inner``, 1 on ``outer``, zero flux on the ends.

Their cell-wise constant gradients are recovered at the P1 nodes by a lumped-mass L2 projection (the
volume-weighted average of the gradients of the cells around each node) and normalised:
n_l = grad zeta_l / |.| (along +z), n_r = grad zeta_r / |.| (outward). n_r is then made exactly orthogonal to n_l
(one Gram-Schmidt step; the two differ from orthogonal only by discretisation error, and n_l is the more accurate
field: P1 reproduces zeta_l = z / L exactly on a straight tube) and

    n_c  = n_r x n_l                       (= -e_theta on a straight tube: clockwise seen from +z),
    n_d1 = R(n_r, +theta) n_c = cos(theta) n_c - sin(theta) n_l,
    n_d2 = R(n_r, -theta) n_c = cos(theta) n_c + sin(theta) n_l,

with R(a, t) the Rodrigues rotation by t about the axis a. The helical collagen families therefore lie in the
wall's tangent plane at +-theta from the circumferential direction. Appendix C names n_l as the rotation axis of a
"flat" field r_f (the centreline projected on the tangent plane, i.e. parallel to n_l): taken literally that rotation
leaves r_f unchanged (or, applied to n_c, tilts the fibres out of the wall), so we rotate about n_r; see
docs/model/geometry.md. All fibre fields are unit vectors at every node; their signs are immaterial to the model
(they enter only through n (x) n).
"""

from __future__ import annotations

from dataclasses import dataclass

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import ufl

from colontwin.geometry import TAGS, ColonGeometry
from colontwin.parameters import MECHANICS

_QUAD = {"quadrature_degree": 2}


@dataclass
class Fibres:
    """Unit fibre fields (vector P1 Functions) and the two Laplace potentials they come from."""

    n_l: dolfinx.fem.Function
    n_c: dolfinx.fem.Function
    n_r: dolfinx.fem.Function
    n_d1: dolfinx.fem.Function
    n_d2: dolfinx.fem.Function
    zeta_l: dolfinx.fem.Function
    zeta_r: dolfinx.fem.Function
    theta: float  # degrees


def _laplace(V: dolfinx.fem.FunctionSpace, facet_tags, zero: str, one: str, name: str) -> dolfinx.fem.Function:
    """Solve -div grad zeta = 0 with zeta = 0 on facets tagged ``zero``, 1 on ``one``, zero flux elsewhere."""
    mesh = V.mesh
    fdim = mesh.topology.dim - 1
    mesh.topology.create_connectivity(fdim, mesh.topology.dim)
    bcs = []
    for tag, value in ((zero, 0.0), (one, 1.0)):
        dofs = dolfinx.fem.locate_dofs_topological(V, fdim, facet_tags.find(TAGS[tag]))
        bcs.append(dolfinx.fem.dirichletbc(dolfinx.default_scalar_type(value), dofs, V))
    zeta, w = ufl.TrialFunction(V), ufl.TestFunction(V)
    dx = ufl.Measure("dx", domain=mesh, metadata=_QUAD)
    a = ufl.inner(ufl.grad(zeta), ufl.grad(w)) * dx
    L = ufl.inner(dolfinx.fem.Constant(mesh, dolfinx.default_scalar_type(0.0)), w) * dx
    u = dolfinx.fem.Function(V, name=name)
    problem = dolfinx.fem.petsc.LinearProblem(
        a, L, bcs=bcs, u=u, petsc_options_prefix=f"colontwin_fibres_{name}_",
        petsc_options={"ksp_type": "cg", "pc_type": "gamg", "ksp_rtol": 1e-12, "ksp_atol": 1e-14,
                       "ksp_max_it": 1000, "ksp_error_if_not_converged": True})
    problem.solve()
    return u


def _nodal_gradient(zeta: dolfinx.fem.Function, W: dolfinx.fem.FunctionSpace) -> np.ndarray:
    """Lumped-mass projection of grad zeta onto vector P1: (num local nodes, 3) array incl. ghosts."""
    mesh = W.mesh
    psi = ufl.TestFunction(W)
    dx = ufl.Measure("dx", domain=mesh, metadata=_QUAD)
    b = dolfinx.fem.assemble_vector(dolfinx.fem.form(ufl.inner(ufl.grad(zeta), psi) * dx))
    m = dolfinx.fem.assemble_vector(dolfinx.fem.form(ufl.inner(ufl.as_vector((1.0, 1.0, 1.0)), psi) * dx))
    for vec in (b, m):
        vec.scatter_reverse(dolfinx.la.InsertMode.add)
        vec.scatter_forward()
    return (b.array / m.array).reshape(-1, 3)


def _mirror_plane(V: dolfinx.fem.FunctionSpace, facet_tags):
    """On a half tube (facets tagged ``mirror``: cut faces in a plane through the z axis, colontwin.geometry_surface)
    the map that removes a nodal gradient's component normal to the plane at the cut faces' nodes (e_theta there):
    the potentials are symmetric about the plane, so their gradients lie in it, but the lumped projection sees the
    cells of one side only and tilts them (by about half a cell's angle; tilted fibres put a boundary layer of
    stress on the cut faces). The identity on a whole tube."""
    facets = facet_tags.find(TAGS["mirror"]) if facet_tags is not None else np.zeros(0, dtype=np.int32)
    if not facets.size:
        return lambda g: g
    nodes = dolfinx.fem.locate_dofs_topological(V, V.mesh.topology.dim - 1, facets)
    x = V.tabulate_dof_coordinates()[nodes]
    e_t = np.stack([-x[:, 1], x[:, 0], np.zeros(len(x))], axis=1) / np.hypot(x[:, 0], x[:, 1])[:, None]

    def project(g: np.ndarray) -> np.ndarray:
        g = g.copy()
        g[nodes] -= np.sum(g[nodes] * e_t, axis=1, keepdims=True) * e_t
        return g

    return project


def _unit(a: np.ndarray) -> np.ndarray:
    return a / np.linalg.norm(a, axis=1, keepdims=True)


def compute_fibres(geometry: ColonGeometry, theta: float | None = None) -> Fibres:
    """Fibre fields n_l, n_c, n_r, n_d1, n_d2 of ``geometry`` (unit vector P1 Functions).

    ``theta`` (degrees) is the helical collagen angle from the circumferential direction; default: the
    ``mechanics`` parameter ``theta`` (39.5 deg, Table tm)."""
    theta = MECHANICS["theta"].check(MECHANICS["theta"].default if theta is None else theta)
    mesh = geometry.mesh
    V = dolfinx.fem.functionspace(mesh, ("Lagrange", 1))
    W = dolfinx.fem.functionspace(mesh, ("Lagrange", 1, (3,)))
    zeta_l = _laplace(V, geometry.facet_tags, "proximal", "distal", "zeta_l")
    zeta_r = _laplace(V, geometry.facet_tags, "inner", "outer", "zeta_r")
    in_plane = _mirror_plane(V, geometry.facet_tags)
    n_l = _unit(in_plane(_nodal_gradient(zeta_l, W)))
    g_r = in_plane(_nodal_gradient(zeta_r, W))
    n_r = _unit(g_r - np.sum(g_r * n_l, axis=1, keepdims=True) * n_l)
    n_c = _unit(np.cross(n_r, n_l))
    t = np.radians(theta)
    fields = {"n_l": n_l, "n_c": n_c, "n_r": n_r,
              "n_d1": np.cos(t) * n_c - np.sin(t) * n_l, "n_d2": np.cos(t) * n_c + np.sin(t) * n_l}
    out = {}
    for name, values in fields.items():
        f = dolfinx.fem.Function(W, name=name)
        f.x.array[:] = values.ravel()
        out[name] = f
    return Fibres(**out, zeta_l=zeta_l, zeta_r=zeta_r, theta=theta)
