"""The axisymmetric (r, z) mechanics model: the same active-strain u-p problem on the wall's meridian section.

Without a patch the healthy tube is axisymmetric (the geometry, u_s(z), roller ends, and the fibre families:
n_c = e_theta, n_l = e_z, and the helical pair d1, d2 = cos(theta) e_theta +- sin(theta) e_z with equal k1_d, k2_d,
whose shear stresses cancel), so a torsion-free axisymmetric solution u = u_r(R, Z) e_r + u_z(R, Z) e_z exists.
This module solves for it on the section [r_i, r_o] x [0, L] (cm; mesh coordinates x[0] = R, x[1] = Z):

* displacement (u_r, u_z) P2 and pressure P1 (Taylor-Hood, as the 3-D 'P2P1'; 'P1P1' with its stabilisation too);
* F in the orthonormal (r, theta, z) basis, F = [[1 + u_r,R, 0, u_r,Z], [0, 1 + u_r / R, 0], [u_z,R, 0, 1 + u_z,Z]],
  the test gradient of the same form, the measure 2 pi R dR dZ (forces per whole ring: kPa cm^2);
* the 3-D constitutive law and active strain unchanged (:func:`colontwin.mechanics.energy.first_piola`,
  :func:`colontwin.mechanics.active_strain.active_deformation_gradient` on 3x3 UFL tensors, constant fibre frame),
  the MECHANICS parameters as ``fem.Constant`` (:class:`colontwin.mechanics.model.MechanicsModel`'s machinery);
* roller ends (u_z = 0 on Z = 0, L; no rigid mode remains) or clamped ends, the follower load p0 (+ p_lumen(Z)) on
  the inner surface R = r_i by Nanson's formula.

:class:`AxisymmetricSolver` is :class:`colontwin.mechanics.MechanicsSolver` (Newton, LU reuse, step cutting, skip
tests, state) on this model. Its sensors (HRM outputs and r_profile) are
:class:`colontwin.manometry.sensors.AxisymmetricSensors`, the 3-D u_s onto its P1 nodes
:class:`colontwin.transfer.SectionSampler` (both importable from here too).
docs/model/mechanics.md, 'Axisymmetric model'.
"""

from __future__ import annotations

import math
from typing import Mapping

import dolfinx_solver  # noqa: F401  (must precede dolfinx/petsc4py)

import dolfinx
import numpy as np
import ufl
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from colontwin.geometry import TAGS
from colontwin.manometry.sensors import AxisymmetricSensors  # noqa: F401  (re-exported: its old home)
from colontwin.mechanics.activation import gamma, ufl_ops
from colontwin.mechanics.active_strain import active_deformation_gradient
from colontwin.mechanics.energy import FAMILIES, Material, cauchy, fibre_directions, first_piola
from colontwin.mechanics.model import MechanicsModel, constant_names
from colontwin.mechanics.solver import MechanicsSolver
from colontwin.transfer import SectionSampler, sample_u_s  # noqa: F401  (re-exported: their old home)

#: quadrature degree of the section's forms when ``quadrature_degree`` is 0 (the 3-D reference's; cheap in 2-D)
DEFAULT_QUADRATURE = 4


def section_mesh(r_inner: float, r_outer: float, length: float, n_r: int, n_z: int, comm=MPI.COMM_WORLD,
                 diagonal: str = "crossed"):
    """(mesh, facet_tags) of the structured triangle mesh of [r_inner, r_outer] x [0, length] (cm; x[0] = R,
    x[1] = Z), n_r x n_z rectangles ('crossed': four triangles each), tagged with ``TAGS``' inner, outer, proximal
    (Z = 0) and distal (Z = length) facets."""
    if not 0 < r_inner < r_outer or not length > 0:
        raise ValueError(f"need 0 < r_inner < r_outer and length > 0, got {r_inner}, {r_outer}, {length}")
    if int(n_r) < 1 or int(n_z) < 1:
        raise ValueError(f"n_r and n_z must be positive integers, got {n_r}, {n_z}")
    diag = getattr(dolfinx.mesh.DiagonalType, diagonal)
    mesh = dolfinx.mesh.create_rectangle(comm, [[r_inner, 0.0], [r_outer, length]], [int(n_r), int(n_z)],
                                         dolfinx.mesh.CellType.triangle, diagonal=diag)
    tol = 1e-10 * max(r_outer, length)
    markers = [(TAGS["inner"], lambda x: np.abs(x[0] - r_inner) < tol),
               (TAGS["outer"], lambda x: np.abs(x[0] - r_outer) < tol),
               (TAGS["proximal"], lambda x: np.abs(x[1]) < tol),
               (TAGS["distal"], lambda x: np.abs(x[1] - length) < tol)]
    fdim = 1
    idx, val = [], []
    for tag, marker in markers:
        f = dolfinx.mesh.locate_entities_boundary(mesh, fdim, marker)
        idx.append(f)
        val.append(np.full(f.size, tag, dtype=np.int32))
    idx, val = np.concatenate(idx), np.concatenate(val)
    uniq, first = np.unique(idx, return_index=True)  # a facet is on one side only (corners are vertices)
    return mesh, dolfinx.mesh.meshtags(mesh, fdim, uniq.astype(np.int32), val[first])


def section_fibres(theta_deg: float):
    """The fibre frame in the (r, theta, z) basis: n_r = e_r, n_c = e_theta, n_l = e_z, n_d1,2 = cos(theta) e_theta
    +- sin(theta) e_z (constant UFL vectors; theta in degrees from the circumferential direction)."""
    from types import SimpleNamespace

    c, s = math.cos(math.radians(theta_deg)), math.sin(math.radians(theta_deg))
    vec = lambda *a: ufl.as_vector([float(v) for v in a])  # noqa: E731
    return SimpleNamespace(n_r=vec(1, 0, 0), n_c=vec(0, 1, 0), n_l=vec(0, 0, 1), n_d1=vec(0, c, s),
                           n_d2=vec(0, c, -s))


def _cylindrical_gradient(v, R):
    """The 3x3 gradient of the axisymmetric field v = v_r e_r + v_z e_z in the (r, theta, z) basis (UFL)."""
    g = ufl.grad(v)
    return ufl.as_matrix([[g[0, 0], 0.0, g[0, 1]], [0.0, v[0] / R, 0.0], [g[1, 0], 0.0, g[1, 1]]])


class AxisymmetricModel(MechanicsModel):
    """The u-p problem on the section mesh (x[0] = R, x[1] = Z, cm) with the interface of
    :class:`~colontwin.mechanics.model.MechanicsModel` (the Newton and continuation machinery work on either).

    The constructor takes MechanicsModel's arguments; ``fibres`` is ignored (the frame of :func:`section_fibres`
    from theta), the patch (``patch_cells``, ``patch_enabled``) and extra ``dirichlet`` conditions are refused, and
    ``ends`` is 'roller' or 'clamped'. ``quadrature_degree`` None: the parameter's, 0 there meaning
    :data:`DEFAULT_QUADRATURE`.
    """

    #: Lagrange degree of u_s's space (1: the pressure's P1)
    u_s_degree = 1

    def __init__(self, mesh, fibres, mech, patch, *, cell_tags=None, facet_tags=None, patch_cells=None,
                 quadrature_degree: int | None = None, ends: str = "roller", dirichlet=None, lumen_load: bool = False):
        if patch.patch_enabled:
            raise ValueError("the axisymmetric mechanics model has no patch: set patch.patch_enabled = false")
        if patch_cells is not None and len(patch_cells):
            raise ValueError("the axisymmetric mechanics model has no patch cells")
        if dirichlet is not None or ends not in ("roller", "clamped"):
            raise ValueError(f"the axisymmetric mechanics model takes ends 'roller' or 'clamped', got {ends!r}")
        if facet_tags is None:
            raise ValueError("the axisymmetric mechanics model needs the section's facet_tags (section_mesh)")
        self.mesh, self.ends, self.element, self.tags = mesh, ends, mech.element, dict(TAGS)
        k = 2 if self.element == "P2P1" else 1
        q = int(mech.quadrature_degree) if quadrature_degree is None else int(quadrature_degree)
        self.quadrature_degree = q or DEFAULT_QUADRATURE
        if self.quadrature_degree < 1:
            raise ValueError("quadrature_degree must be >= 1")

        self.V_u = fem.functionspace(mesh, ("Lagrange", k, (2,)))
        self.Q = fem.functionspace(mesh, ("Lagrange", 1))
        self.V_us = self.Q if self.u_s_degree == 1 else fem.functionspace(mesh, ("Lagrange", self.u_s_degree))
        self.V_1 = fem.functionspace(mesh, ("Lagrange", 1, (2,)))
        self.u, self.p = fem.Function(self.V_u, name="u"), fem.Function(self.Q, name="p")
        self.u_s = fem.Function(self.V_us, name="u_s")
        self._u1 = fem.Function(self.V_1)
        self.D0 = fem.functionspace(mesh, ("DG", 0))
        self.chi_patch = fem.Function(self.D0, name="chi_patch")  # zero: no patch
        self.patch_cells = np.zeros(0, dtype=np.int32)

        self.c = {name: fem.Constant(mesh, PETSc.ScalarType(0.0)) for name in constant_names()}
        self.set_constants(mech, patch)
        cc = self.c
        fam = {"l": "l", "c": "c", "d1": "d", "d2": "d"}
        self.material = Material(mu=cc["mu"], k1={j: cc[f"k1_{fam[j]}"] for j in FAMILIES},
                                 k2={j: cc[f"k2_{fam[j]}"] for j in FAMILIES},
                                 switch_width=float(mech.fibre_switch_width))
        self.fibres = section_fibres(float(mech.theta))
        self.directions = fibre_directions(self.fibres)
        self.gamma = gamma(self.u_s, cc["beta1"], cc["beta2"], cc["V_th"], mech.activation, ufl_ops())
        self.F_a, self.F_a_inv = active_deformation_gradient(self.gamma, cc["alpha_c"], cc["alpha_l"],
                                                             self.fibres.n_c, self.fibres.n_l)

        X = ufl.SpatialCoordinate(mesh)
        self.R = X[0]
        self.w = 2.0 * math.pi * X[0]  # 2 pi R: dV = w dR dZ, dA = w dZ on R = const
        md = {"quadrature_degree": self.quadrature_degree}
        self.dx = ufl.Measure("dx", domain=mesh, metadata=md)
        self.ds_inner = ufl.Measure("ds", domain=mesh, subdomain_data=facet_tags, metadata=md)(self.tags["inner"])
        self.p_lumen = fem.Function(self.Q, name="p_lumen") if lumen_load else None
        self._z_lumen = self.Q.tabulate_dof_coordinates()[:, 1].copy() if lumen_load else None
        load = cc["p0"] + self.p_lumen if lumen_load else cc["p0"]

        self.F = ufl.Identity(3) + _cylindrical_gradient(self.u, self.R)
        self.P = first_piola(self.F, self.F_a_inv, self.p, self.directions, self.material)
        self.sigma = cauchy(self.F, self.P)
        du, dp = ufl.TestFunction(self.V_u), ufl.TestFunction(self.Q)
        J = ufl.det(self.F)
        n = ufl.FacetNormal(mesh)
        N3, du3 = ufl.as_vector([n[0], 0.0, n[1]]), ufl.as_vector([du[0], 0.0, du[1]])
        self.R_u = (ufl.inner(self.P, _cylindrical_gradient(du, self.R)) * self.w * self.dx
                    + load * J * ufl.dot(ufl.inv(self.F).T * N3, du3) * self.w * self.ds_inner)
        self.R_p = (J - 1.0) * dp * self.w * self.dx
        if self.element == "P1P1":  # eq. 16's stabilisation, zeta = zeta_stab h_K^2 / (2 mu)
            zeta = cc["zeta_stab"] * ufl.CellDiameter(mesh) ** 2 / (2.0 * cc["mu"])
            self.R_p += zeta * ufl.dot(ufl.grad(self.p), ufl.grad(dp)) * self.w * self.dx

        fdim = mesh.topology.dim - 1
        self.end_facets = (facet_tags.find(self.tags["proximal"]), facet_tags.find(self.tags["distal"]))
        ends_f = np.concatenate(self.end_facets)
        if ends == "roller":
            dofs = fem.locate_dofs_topological(self.V_u.sub(1), fdim, ends_f)
            self.bcs = [fem.dirichletbc(0.0, dofs, self.V_u.sub(1))]
        else:
            dofs = fem.locate_dofs_topological(self.V_u, fdim, ends_f)
            self.bcs = [fem.dirichletbc(np.zeros(2), dofs, self.V_u)]
        self.point_constraints: list = []  # u_r is no rigid mode (it strains the hoop), u_z is fixed at the ends
        self.homogeneous = True
        self._detJ: dict = {}

    def displacement_at_nodes(self) -> np.ndarray:
        """(n_P1_nodes, 2) displacement (u_r, u_z) (cm) at the section's P1 nodes, in V_us dof order."""
        n = self.V_1.dofmap.index_map.size_local
        if self.element == "P1P1":
            return self.u.x.array.reshape(-1, 2)[:n].copy()
        self._u1.interpolate(self.u)
        return self._u1.x.array.reshape(-1, 2)[:n].copy()

    def reactions(self) -> dict:
        """``ends_z``: the total axial force (kPa cm^2, whole ring) on the proximal and distal ends' u_z dofs."""
        vec = fem.assemble_vector(fem.form(self.R_u))
        vec.scatter_reverse(dolfinx.la.InsertMode.add)
        fdim = self.mesh.topology.dim - 1
        out = {"point": np.zeros(0), "ends_z": []}
        for facets in self.end_facets:
            dofs = fem.locate_dofs_topological(self.V_u.sub(1), fdim, facets)
            out["ends_z"].append(float(vec.array[dofs].sum()))
        return out


class AxisymmetricSolver(MechanicsSolver):
    """:class:`colontwin.mechanics.MechanicsSolver` on the section of the tube r_inner <= R <= r_outer,
    0 <= Z <= length (cm), n_r x n_z crossed rectangles (or the given ``mesh`` and ``facet_tags`` of
    :func:`section_mesh`; n_z default: square cells). ``params``: MECHANICS and PATCH keys as for the 3-D solver (patch_enabled must be false);
    further keywords (solver settings, ``quadrature_degree``, ``lumen_load``, ``ends``) as there. ``solve(u_s)``
    takes u_s at the section's P1 nodes (V_us dof order; :func:`colontwin.transfer.sample_u_s`)."""

    model_class = AxisymmetricModel

    def __init__(self, params: Mapping | None = None, *, r_inner: float = 2.5, r_outer: float = 3.0,
                 length: float = 50.0, n_r: int = 4, n_z: int | None = None, mesh=None, facet_tags=None, **kw):
        if mesh is None:
            n_z = n_z or max(1, round(length * n_r / (r_outer - r_inner)))  # default: square cells
            mesh, facet_tags = section_mesh(r_inner, r_outer, length, n_r, n_z)
        else:  # the section's extent from the given mesh
            x = mesh.geometry.x
            r_inner, r_outer, length = x[:, 0].min(), x[:, 0].max(), x[:, 1].max()
        self.r_inner, self.r_outer, self.length = float(r_inner), float(r_outer), float(length)
        super().__init__(mesh, None, params, facet_tags=facet_tags, **kw)

    @classmethod
    def from_geometry(cls, geometry, params: Mapping | None = None, *, n_r: int = 4, n_z: int | None = None,
                      **kw) -> "AxisymmetricSolver":
        """The section of a ``colontwin.geometry.ColonGeometry``'s tube (its radii and length); ``n_z`` default:
        square cells of the radial size."""
        return cls(params, r_inner=geometry.inner_radius, r_outer=geometry.outer_radius, length=geometry.length,
                   n_r=n_r, n_z=n_z, **kw)

    def nodes(self) -> np.ndarray:
        """(n, 2) reference (R, Z) (cm) of the section's P1 nodes (V_us dof order, owned)."""
        return self.V_us.tabulate_dof_coordinates()[: self.V_us.dofmap.index_map.size_local, :2].copy()
