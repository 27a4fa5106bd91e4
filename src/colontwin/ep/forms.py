"""The diffusion of the two-layer SMC/ICC model (paper eqs. 5a, 5c, 18): P1 mass and stiffness, one theta step.

For each potential layer x in {s (SMC), i (ICC)} the semi-discrete diffusion is M du/dt = -K_x u, with M the P1 mass
matrix (consistent, or lumped by the vertex rule) and K_x the stiffness matrix of D_x grad u . grad w (cm^2/s; times
``D_factor`` in the patch cells; pulled back with J C^-1 when a displacement is given: mechano-electric feedback).
One theta step of length dt is

    (M + theta dt K_x) u^{n+1} = (M - (1 - theta) dt K_x) u^n + M dt s,

theta = 1 the implicit Euler of the paper (eq. 18, with the explicit reaction folded into ``s``), theta = 1/2 Crank-
Nicolson (second order, the diffusion step of the Strang splitting, :mod:`colontwin.ep.solver`). The system matrix
A_x = M + theta dt K_x is constant: it is assembled and factorised once (re-assembled and re-factorised only by
:meth:`Diffusion.set_displacement`), and the right-hand side is formed without K_x as
(1/theta) M w - ((1 - theta)/theta) A_x w, so one step costs one or two matrix-vector products and one solve.

Units: length cm, time s, D in cm^2/s.
"""

from __future__ import annotations

from time import perf_counter

import dolfinx_solver  # noqa: F401  (must precede dolfinx/petsc4py)

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import ufl
from petsc4py import PETSc

from colontwin.mpi import global_min

#: PETSc options of the two diffusion solves unless ``petsc_options`` is given: the matrices are constant, so they are
#: factorised once (MUMPS) and every solve is a forward/back substitution (faster than CG here, docs/benchmarks/ep.md).
DEFAULT_PETSC_OPTIONS = {"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"}
LU_PETSC_OPTIONS = DEFAULT_PETSC_OPTIONS
#: Iterative alternative: CG + Jacobi (set up once), warm-started from u^n.
CG_PETSC_OPTIONS = {"ksp_type": "cg", "pc_type": "jacobi", "ksp_rtol": 1e-10, "ksp_atol": 1e-14,
                    "ksp_initial_guess_nonzero": True}

LAYERS = ("s", "i")


class Diffusion:
    """The SMC and ICC diffusion operators on the P1 space ``V`` and their theta step (module docstring).

    Parameters
    ----------
    V: the P1 space of the potentials.
    D: ``{"s": D_s, "i": D_i}`` in cm^2/s.
    D_factor: DG0 function, the diffusivity factor per cell (the patch's D^p / D).
    dt: time step (s); theta: 1 (implicit Euler) or 1/2 (Crank-Nicolson).
    mass_lumping: lumped (vertex-rule) mass instead of the consistent one.
    feedback: build the J C^-1 pull-back of the diffusion with a displacement field (:attr:`displacement`).
    petsc_options: options of both KSPs (default :data:`DEFAULT_PETSC_OPTIONS`).
    """

    def __init__(self, V, D: dict, D_factor, dt: float, *, theta: float = 1.0, mass_lumping: bool = False,
                 feedback: bool = False, petsc_options: dict | None = None):
        if not 0.5 <= theta <= 1.0:
            raise ValueError(f"theta must be in [1/2, 1] (unconditionally stable), got {theta}")
        self.theta = float(theta)
        mesh = V.mesh
        self.comm = mesh.comm
        self.n_nodes = V.dofmap.index_map.size_local
        u, w = ufl.TrialFunction(V), ufl.TestFunction(V)
        dx2 = ufl.dx(domain=mesh, metadata={"quadrature_degree": 2})
        dxm = (ufl.dx(domain=mesh, metadata={"quadrature_rule": "vertex", "quadrature_degree": 1})
               if mass_lumping else dx2)
        self._c = dolfinx.fem.Constant(mesh, PETSc.ScalarType(self.theta * dt))
        if feedback:
            gdim = mesh.geometry.dim
            Vd = dolfinx.fem.functionspace(mesh, ("Lagrange", 1, (gdim,)))
            self.displacement = dolfinx.fem.Function(Vd, name="displacement")
            Fd = ufl.Identity(gdim) + ufl.grad(self.displacement)
            Dt = ufl.det(Fd) * ufl.inv(Fd.T * Fd)  # J C^{-1}: diffusion pulled back to the reference configuration
            D0 = dolfinx.fem.functionspace(mesh, ("DG", 0))  # det F at the cell midpoints: inverted cells refused
            self._detF = (dolfinx.fem.Function(D0), dolfinx.fem.Expression(ufl.det(Fd), D0.element.interpolation_points))
            grad_term = ufl.inner(Dt * ufl.grad(u), ufl.grad(w))
            dxk = dx2
        else:
            self.displacement = None
            grad_term = ufl.inner(ufl.grad(u), ufl.grad(w))
            # straight cells: grad u . grad w is constant (degree 0 is exact); curved cells: degree 2
            curved = mesh.geometry.cmaps[0].degree > 1
            dxk = ufl.dx(domain=mesh, metadata={"quadrature_degree": 2 if curved else 0})
        self._D = {k: dolfinx.fem.Constant(mesh, PETSc.ScalarType(D[k])) for k in LAYERS}
        self._a = {k: dolfinx.fem.form(u * w * dxm + self._c * self._D[k] * D_factor * grad_term * dxk)
                   for k in LAYERS}
        # the diagonal of the mass in the system matrix (vertex rule; = row sums of the consistent mass on straight
        # cells); the right-hand side uses the same numbers, so a uniform state stays uniform on curved cells too
        lumped = dolfinx.fem.assemble_vector(dolfinx.fem.form(w * dxm))
        lumped.scatter_reverse(dolfinx.la.InsertMode.add)
        lumped.scatter_forward()
        self.lumped_mass = lumped.array[: self.n_nodes].copy()
        self.A = {k: dolfinx.fem.petsc.assemble_matrix(a) for k, a in self._a.items()}
        for A in self.A.values():
            A.assemble()
        if mass_lumping:
            self.M = None
        else:
            self.M = dolfinx.fem.petsc.assemble_matrix(dolfinx.fem.form(u * w * dx2))
            self.M.assemble()
        self._b = {k: self.A[k].createVecLeft() for k in LAYERS}
        self._Aw = self.A["s"].createVecLeft() if self.theta < 1.0 else None
        self.petsc_options = dict(DEFAULT_PETSC_OPTIONS if petsc_options is None else petsc_options)
        self.ksp = {}
        for k in LAYERS:
            ksp = PETSc.KSP().create(self.comm)
            ksp.setOperators(self.A[k])
            ksp.setOptionsPrefix(f"colontwin_ep_{k}_")
            opts = PETSc.Options(ksp.getOptionsPrefix())  # (prefixPush + del leaves the options set here)
            for key, val in self.petsc_options.items():
                opts[key] = val
            ksp.setFromOptions()
            for key in self.petsc_options:
                del opts[key]
            ksp.setUp()  # factorise / set up the preconditioner once
            self.ksp[k] = ksp
        #: accumulated wall time of the KSP solves, their number and total iterations (benchmarks)
        self.stats = {"solve_s": 0.0, "solves": 0, "ksp_its": 0}

    def step(self, k: str, w: dolfinx.fem.Function, u: dolfinx.fem.Function) -> None:
        """u <- A_k^{-1} [(1/theta) M w - ((1 - theta)/theta) A_k w]: one theta step from w (``w`` may be ``u``)."""
        b = self._b[k]
        if self.M is None:
            b.array_w[:] = self.lumped_mass * w.x.array[: self.n_nodes]
        else:
            self.M.mult(w.x.petsc_vec, b)
        if self._Aw is not None:
            self.A[k].mult(w.x.petsc_vec, self._Aw)
            b.scale(1.0 / self.theta)
            b.axpy(-(1.0 - self.theta) / self.theta, self._Aw)
        t0 = perf_counter()
        self.ksp[k].solve(b, u.x.petsc_vec)
        self.stats["solve_s"] += perf_counter() - t0
        self.stats["solves"] += 1
        self.stats["ksp_its"] += self.ksp[k].getIterationNumber()
        u.x.scatter_forward()

    def set_displacement(self, arr: np.ndarray) -> None:
        """Nodal displacement (n, gdim) cm: re-assemble and re-factorise A_s, A_i once (mechano-electric feedback).

        ValueError, the operators unchanged, when it inverts a cell (det F <= 0 at a cell midpoint: J C^-1 would be a
        negative diffusivity)."""
        gdim = self.displacement.function_space.mesh.geometry.dim
        nd = self.displacement.x.array.reshape(-1, gdim)
        keep = nd.copy()
        nd[: arr.shape[0]] = arr
        self.displacement.x.scatter_forward()
        J, expr = self._detF
        J.interpolate(expr)
        j_min = global_min(self.comm, J.x.array)
        if not j_min > 0:
            nd[:] = keep
            raise ValueError(f"displacement inverts cells: det(I + grad d) = {j_min:.3g} <= 0 at a cell midpoint "
                             "(feedback diffusion J C^-1 undefined)")
        for k in LAYERS:
            A = self.A[k]
            A.zeroEntries()
            dolfinx.fem.petsc.assemble_matrix(A, self._a[k])
            A.assemble()
            self.ksp[k].setOperators(A)
            self.ksp[k].setUp()

    def close(self) -> None:
        """Destroy the PETSc objects (KSPs, matrices, vectors) explicitly."""
        for ksp in self.ksp.values():
            ksp.destroy()
        for obj in (*self.A.values(), *self._b.values(), self.M, self._Aw):
            if obj is not None:
                obj.destroy()
        self.ksp, self.A, self._b, self.M, self._Aw = {}, {}, {}, None, None
