"""The discrete mechanics model: spaces, unknowns, parameters as constants, the u-p forms and boundary conditions.

:class:`MechanicsModel` holds what the nonlinear solver works on: the displacement u (cm, P2 or P1 vector), the
pressure p (kPa, P1), the SMC potential u_s (P1, dimensionless) that drives gamma, the patch indicator chi_patch
(DG0), one ``fem.Constant`` per numeric parameter of the MECHANICS and PATCH groups (updatable without recompiling),
the residual (R_u, R_p) of eq. (16)/(17) and its Jacobian (``ufl.derivative``), the Dirichlet conditions, and the
post-processing of a state: det F, nodal displacement, reactions.

The follower load on the inner surface is p0 + p_lumen(Z): the uniform luminal pressure p0 (a constant) plus the
lumen's pressure profile p_lumen (kPa), a P1 function of the pressure space whose dof values are set by linear
interpolation in the *reference* axial coordinate Z of the dofs (:meth:`MechanicsModel.set_lumen_pressure`), so an
update is one ``np.interp`` and the forms compile once. It enters the residual exactly like p0 (Nanson's formula on
the deformed surface, ``colontwin.mechanics.forms``): int_Gamma_in (p0 + p_lumen) J F^{-T} N . du dA. Only a model
built with ``lumen_load=True`` (two-way lumen coupling) has the term; without it the forms are today's, so every
other run is unchanged bit for bit (with the term and p_lumen = 0 the results agree to round-off, 1e-16 cm).
"""

from __future__ import annotations

from typing import Callable, Mapping

import dolfinx_solver  # noqa: F401  (must precede dolfinx/petsc4py)

import dolfinx
import numpy as np
import ufl
from dolfinx import fem
from petsc4py import PETSc

from colontwin.geometry import TAGS
from colontwin.mechanics import bcs as _bcs
from colontwin.mechanics.activation import gamma, gamma_max, ufl_ops
from colontwin.mechanics.active_strain import active_deformation_gradient
from colontwin.mechanics.energy import FAMILIES, Material, cauchy, fibre_directions, first_piola
from colontwin.mechanics.forms import JIT_OPTIONS, residual_forms, stabilisation
from colontwin.mpi import global_max, global_min
from colontwin.parameters import MECHANICS, PATCH, WINDOW_KEYS, resolve

ENDS = ("roller", "clamped", "free", "none")

# Parameters that are inputs of a solve, not material data: the luminal pressure p0 (kPa) is ramped by the step
# cutting like u_s, so its constant holds the value of the current (sub)step, not the parameter.
INPUTS = ("p0",)


def split_params(params: Mapping | None):
    """(mechanics, patch) ParameterSets from one mapping holding keys of both groups; ValueError on unknown keys."""
    params = dict(params or {})
    unknown = set(params) - set(MECHANICS) - set(PATCH)
    if unknown:
        raise ValueError(f"unknown mechanics/patch parameter(s): {sorted(unknown)}")
    mech = resolve("mechanics", {k: v for k, v in params.items() if k in MECHANICS})
    patch = resolve("patch", {k: v for k, v in params.items() if k in PATCH})
    return mech, patch


def check_active_range(mech, patch) -> None:
    """ValueError unless 1 - gamma alpha > 0 for every admissible gamma (F_a invertible, eq. 3 finite)."""
    gmax = gamma_max(mech.beta1, mech.beta2, mech.V_th, mech.activation, V_max=1.0)
    f = max(1.0, patch.alpha_patch_factor) if patch.patch_enabled else 1.0
    for name in ("alpha_c", "alpha_l"):
        a = getattr(mech, name) * f
        if a * gmax >= 1.0:
            factor = f" x alpha_patch_factor {f:g}" if f > 1.0 else ""
            raise ValueError(f"{name} = {getattr(mech, name):g}{factor} with activation {mech.activation!r} (gamma up "
                             f"to {gmax:.3g}) gives 1 - gamma alpha <= 0: F_a is singular; the limit is {name} < "
                             f"1 / {gmax * f:.3g} = {1.0 / (gmax * f):.3g}")


def constant_names() -> list[str]:
    """Every numeric (real, int, bool) parameter of MECHANICS and PATCH, in table order: one ``fem.Constant`` each
    (theta's is not read by the forms: the fibre field is built from theta before the model). The enums (element,
    activation, solver) and the quadrature degree select forms or solvers and are fixed at construction."""
    return [name for table in (MECHANICS, PATCH) for name, par in table.items()
            if par.kind != "enum" and name not in FORM_SELECTORS]


#: Numeric parameters that select the compiled forms (no ``fem.Constant``; fixed at construction).
FORM_SELECTORS = ("quadrature_degree", "fibre_switch_width", "section_cells", *WINDOW_KEYS)


class MechanicsModel:
    """Spaces, unknowns, constants, forms and boundary conditions of the u-p problem on ``mesh`` (cm).

    ``mech``/``patch``: validated ParameterSets (:func:`split_params`); ``fibres``: n_l, n_c, n_r, n_d1, n_d2 (unit
    fields or UFL expressions); ``ends``/``dirichlet``/``patch_cells`` as in
    :class:`colontwin.mechanics.MechanicsSolver`; ``lumen_load``: add the lumen's pressure profile p_lumen (kPa,
    :meth:`set_lumen_pressure`) to the follower load p0.
    """

    def __init__(self, mesh, fibres, mech, patch, *, cell_tags=None, facet_tags=None,
                 patch_cells: np.ndarray | None = None, quadrature_degree: int | None = None, ends: str = "roller",
                 dirichlet: Callable | None = None, lumen_load: bool = False):
        if ends not in ENDS:
            raise ValueError(f"ends must be 'roller', 'clamped', 'free' or 'none', got {ends!r}")
        self.mesh = mesh
        self.ends = ends
        self.element = mech.element
        self.tags = dict(TAGS)
        k = 2 if self.element == "P2P1" else 1
        # Q2 hexahedra (the layered wall) need 3 x 3 x 3 Gauss points (degree 4): 2 x 2 x 2 leaves zero-energy modes
        hexes = mesh.topology.cell_type == dolfinx.mesh.CellType.hexahedron
        if quadrature_degree is None:
            quadrature_degree = int(mech.quadrature_degree) or (2 if k == 1 else 4 if hexes else 3)
        self.quadrature_degree = int(quadrature_degree)
        if self.quadrature_degree < (4 if hexes and k == 2 else 1):
            raise ValueError(f"quadrature_degree must be >= {4 if hexes and k == 2 else 1} here, got "
                             f"{self.quadrature_degree}")

        # --- spaces and unknowns ------------------------------------------------------------------------------
        self.V_u = fem.functionspace(mesh, ("Lagrange", k, (3,)))
        self.Q = fem.functionspace(mesh, ("Lagrange", 1))
        self.V_us = fem.functionspace(mesh, ("Lagrange", 1))
        self.V_1 = fem.functionspace(mesh, ("Lagrange", 1, (3,)))  # nodal displacement output
        self.u = fem.Function(self.V_u, name="u")
        self.p = fem.Function(self.Q, name="p")
        self.u_s = fem.Function(self.V_us, name="u_s")
        self._u1 = fem.Function(self.V_1)

        # --- patch indicator (DG0) ----------------------------------------------------------------------------
        self.D0 = fem.functionspace(mesh, ("DG", 0))
        self.chi_patch = fem.Function(self.D0, name="chi_patch")
        if patch_cells is None and cell_tags is not None:
            patch_cells = cell_tags.find(self.tags["patch"])
        self.patch_cells = np.asarray(patch_cells if patch_cells is not None else [], dtype=np.int32)
        self.chi_patch.x.array[:] = 0.0
        self.chi_patch.x.array[self.patch_cells] = 1.0

        # --- constants: one per numeric parameter (updatable without recompiling) -------------------------------
        self.c = {name: fem.Constant(mesh, PETSc.ScalarType(0.0)) for name in constant_names()}
        self.set_constants(mech, patch)
        cc = self.c
        chi = cc["patch_enabled"] * self.chi_patch
        mu = (1.0 - chi) * cc["mu"] + chi * cc["mu_patch"]
        fam = {"l": "l", "c": "c", "d1": "d", "d2": "d"}
        self.material = Material(mu=mu, k1={j: cc[f"k1_{fam[j]}"] for j in FAMILIES},
                                 k2={j: cc[f"k2_{fam[j]}"] for j in FAMILIES}, chi_fib=1.0 - chi,
                                 switch_width=float(mech.fibre_switch_width))

        # --- kinematics, forms -----------------------------------------------------------------------------------
        self.fibres = fibres
        self.directions = fibre_directions(fibres)
        self.gamma = gamma(self.u_s, cc["beta1"], cc["beta2"], cc["V_th"], mech.activation, ufl_ops())
        f_alpha = (1.0 - chi) + chi * cc["alpha_patch_factor"]
        self.F_a, self.F_a_inv = active_deformation_gradient(self.gamma, f_alpha * cc["alpha_c"],
                                                             f_alpha * cc["alpha_l"], fibres.n_c, fibres.n_l)
        md = {"quadrature_degree": self.quadrature_degree}
        self.dx = ufl.Measure("dx", domain=mesh, metadata=md)
        inner_facets = facet_tags.find(self.tags["inner"]) if facet_tags is not None else None
        if inner_facets is not None and inner_facets.size:
            self.ds_inner = ufl.Measure("ds", domain=mesh, subdomain_data=facet_tags, metadata=md)(self.tags["inner"])
        else:
            self.ds_inner = None
        zeta = stabilisation(mesh, cc["zeta_stab"], mu) if self.element == "P1P1" else None
        # the lumen's pressure profile (two-way coupling): P1 in the reference z, added to the uniform p0
        self.p_lumen = fem.Function(self.Q, name="p_lumen") if lumen_load else None
        self._z_lumen = self.Q.tabulate_dof_coordinates()[:, 2].copy() if lumen_load else None
        load = cc["p0"] + self.p_lumen if lumen_load else cc["p0"]
        self.R_u, self.R_p = residual_forms(self.u, self.p, self.F_a_inv, self.directions, self.material, load,
                                            self.ds_inner, self.dx, zeta)
        self.F = ufl.Identity(3) + ufl.grad(self.u)
        self.P = first_piola(self.F, self.F_a_inv, self.p, self.directions, self.material)
        self.sigma = cauchy(self.F, self.P)

        # --- boundary conditions ----------------------------------------------------------------------------------
        self.bcs: list = []
        self.point_constraints: list[tuple[int, int]] = []
        if ends in ("roller", "clamped"):
            prox, dist = _bcs.end_facets(mesh, facet_tags, self.tags)
            self.end_facets = (prox, dist)
            self.bcs += _bcs.end_bcs(self.V_u, np.concatenate([prox, dist]), ends)
            if ends == "roller":
                self.point_constraints = _bcs.rigid_point_constraints(self.V_u, "roller_z")
        elif ends == "free":
            self.point_constraints = _bcs.rigid_point_constraints(self.V_u, "free")
        self.bcs += _bcs.point_bcs(self.V_u, self.point_constraints)
        self.homogeneous = dirichlet is None  # every Dirichlet value is zero
        if dirichlet is not None:
            self.bcs += list(dirichlet(self.V_u))
        self._detJ: dict = {}

    # --- parameters and inputs -----------------------------------------------------------------------------------
    def set_constants(self, mech, patch) -> None:
        """Every constant from the ParameterSets (bools as 0/1), except the solve inputs (:data:`INPUTS`)."""
        values = {**mech.as_dict(), **patch.as_dict()}
        for name in constant_names():
            if name not in INPUTS:
                self.c[name].value = float(values[name])

    def set_inputs(self, u_s: np.ndarray, p0: float) -> None:
        """u_s (P1 values incl. ghosts, dimensionless) and the luminal pressure p0 (kPa) of the next evaluation."""
        self.u_s.x.array[:] = u_s
        self.c["p0"].value = p0

    def set_lumen_pressure(self, z_profile, p_profile) -> None:
        """The lumen's pressure ``p_profile`` (kPa) at the stations ``z_profile`` (cm, reference axial positions,
        strictly increasing) as the follower load p_lumen(Z) added to p0: linear between the stations, constant
        beyond the first and last (np.interp on the reference Z of the P1 dofs, ghosts included)."""
        if self.p_lumen is None:
            raise RuntimeError("this mechanics model was built without the lumen load (lumen_load=False)")
        z, p = np.asarray(z_profile, dtype=float), np.asarray(p_profile, dtype=float)
        if z.ndim != 1 or z.shape != p.shape or z.size < 1:
            raise ValueError(f"parameters 'z_profile' and 'p_profile' must be 1-D of equal size, got {z.shape}, "
                             f"{p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("parameter 'p_profile' (lumen pressure, kPa) contains NaN or infinite values")
        if np.any(np.diff(z) <= 0):
            raise ValueError("parameter 'z_profile' must be strictly increasing")
        self.p_lumen.x.array[:] = np.interp(self._z_lumen, z, p)

    @property
    def lumen_loaded(self) -> bool:
        """Whether the lumen's pressure profile is nonzero anywhere (over all ranks)."""
        if self.p_lumen is None:
            return False
        return global_max(self.mesh.comm, np.abs(self.p_lumen.x.array)) > 0.0

    def u_s_values(self, u_s) -> np.ndarray:
        """Validated copy of ``u_s`` (Function, or owned / owned + ghost values in V_us dof order) with ghosts."""
        arr = u_s.x.array if isinstance(u_s, fem.Function) else np.asarray(u_s, dtype=float).ravel()
        n = self.u_s.x.array.size
        n_own = self.V_us.dofmap.index_map.size_local
        if arr.size not in (n, n_own):
            raise ValueError(f"u_s has {arr.size} values, expected {n_own} (P1 nodes of V_us)")
        if not np.all(np.isfinite(arr)):
            raise ValueError("u_s contains NaN or infinite values")
        if arr.size == n_own and n != n_own:
            full = np.empty(n)
            full[:n_own] = arr
            f = fem.Function(self.V_us)
            f.x.array[:] = full
            f.x.scatter_forward()
            arr = f.x.array
        return np.array(arr, dtype=float)

    # --- compiled forms -------------------------------------------------------------------------------------------
    def compiled_forms(self):
        """(residual [R_u, R_p], Jacobian [[dR_i/du_j]]) compiled with the model's quadrature degree; the Jacobian
        is ``ufl.derivative`` of each residual block in the direction of a trial function of each unknown's space."""
        unknowns = [self.u, self.p]
        residual = [self.R_u, self.R_p]
        trial = [ufl.TrialFunction(w.function_space) for w in unknowns]
        jacobian = [[ufl.derivative(R, w, dw) for w, dw in zip(unknowns, trial)] for R in residual]
        fco = {"quadrature_degree": self.quadrature_degree}
        return (fem.form(residual, form_compiler_options=fco, jit_options=JIT_OPTIONS),
                fem.form(jacobian, form_compiler_options=fco, jit_options=JIT_OPTIONS))

    # --- post-processing ------------------------------------------------------------------------------------------
    def _det_F(self, degree: int) -> np.ndarray:
        """det F interpolated into DG``degree`` (0: cell midpoints, 1: cell vertices), local values."""
        if degree not in self._detJ:
            D = fem.functionspace(self.mesh, ("DG", degree))
            self._detJ[degree] = (fem.Function(D), fem.Expression(ufl.det(self.F), D.element.interpolation_points))
        f, expr = self._detJ[degree]
        f.interpolate(expr)
        return f.x.array

    def det_F_range(self) -> tuple[float, float]:
        """(min, max) of det F (dimensionless) at the cell midpoints."""
        a = self._det_F(0)
        return global_min(self.mesh.comm, a), global_max(self.mesh.comm, a)

    def min_det_F(self) -> float:
        """Smallest det F (dimensionless) over the cells' vertices."""
        return global_min(self.mesh.comm, self._det_F(1))

    def inadmissible(self, j_tolerance: float) -> str | None:
        """None, or why the current (converged) state is rejected: det F <= 0 at a vertex (INVERTED_ELEMENTS) or
        the cell-midpoint det F outside [1 - j_tolerance, 1 + j_tolerance] (INCOMPRESSIBILITY_VIOLATED)."""
        jmin, jmax = self.det_F_range()
        jvert = self.min_det_F()
        if not jvert > 0:
            return f"INVERTED_ELEMENTS(min det F = {jvert:.3g})"
        if max(1.0 - jmin, jmax - 1.0) > j_tolerance:
            return f"INCOMPRESSIBILITY_VIOLATED(det F in [{jmin:.3g}, {jmax:.3g}])"
        return None

    def displacement_at_nodes(self) -> np.ndarray:
        """(n_P1_nodes, 3) displacement (cm) at the mesh nodes, in V_us dof order (owned nodes)."""
        n = self.V_1.dofmap.index_map.size_local
        if self.element == "P1P1":
            return self.u.x.array.reshape(-1, 3)[:n].copy()
        self._u1.interpolate(self.u)
        return self._u1.x.array.reshape(-1, 3)[:n].copy()

    def reactions(self) -> dict:
        """Reactions (kPa cm^2) of the unconstrained residual at the current state: ``point`` at the isostatic point
        constraints (should be ~0), ``ends_z`` the total axial force on the proximal/distal Dirichlet dofs."""
        vec = fem.assemble_vector(fem.form(self.R_u))
        vec.scatter_reverse(dolfinx.la.InsertMode.add)
        arr = vec.array
        comm = self.mesh.comm
        point = [arr[3 * node + comp] for node, comp in self.point_constraints]  # this rank's (owned) supports
        out = {"point": np.array([v for part in comm.allgather(point) for v in part] if comm.size > 1 else point)}
        if self.ends in ("roller", "clamped"):
            fdim = self.mesh.topology.dim - 1
            n_owned = 3 * self.V_u.dofmap.index_map.size_local
            out["ends_z"] = []
            for facets in self.end_facets:
                dofs = fem.locate_dofs_topological(self.V_u.sub(2), fdim, facets)
                out["ends_z"].append(float(comm.allreduce(float(arr[dofs[dofs < n_owned]].sum()))))
        return out
