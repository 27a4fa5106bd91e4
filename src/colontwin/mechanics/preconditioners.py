"""How the linear solve of a mechanics Newton iteration is preconditioned from the lagged matrix P_lu (a copy of the
Jacobian taken when a fresh factorisation is due): :class:`LaggedLU` (MUMPS LU of P_lu) or :class:`FieldSplitSchur`
(FGMRES, PCFIELDSPLIT Schur over u and p, GAMG with the rigid-body near-nullspace :func:`rigid_body_modes`);
:func:`make_preconditioner` by name (:data:`PRECONDITIONERS`). Used by :class:`colontwin.mechanics.newton.LaggedNewton`.
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401  (must precede dolfinx/petsc4py)

import dolfinx.fem.petsc
import numpy as np
import ufl
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from colontwin.mechanics.reuse import Strategy


def rigid_body_modes(V) -> PETSc.NullSpace:
    """The six rigid-body modes of the blocked vector space ``V`` (3 components): translations e_x, e_y, e_z and
    rotations about the axes through the centroid of the dof coordinates (for P2 these are the vertices and edge
    midpoints), on the owned dofs, orthonormalised (modified Gram-Schmidt with global inner products). GAMG builds its
    coarse spaces from them (as in the DOLFINx elasticity demo)."""
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    if bs != 3:
        raise ValueError(f"rigid_body_modes needs a 3-component space, got block size {bs}")
    comm = V.mesh.comm
    n = imap.size_local
    x = V.tabulate_dof_coordinates()[:n]
    centre = comm.allreduce(x.sum(axis=0), op=MPI.SUM) / max(comm.allreduce(n, op=MPI.SUM), 1)
    x = x - centre
    modes = []
    for k in range(6):
        a = np.zeros((n, bs))
        if k < 3:
            a[:, k] = 1.0
        else:  # rotations about z, x, y: (-y, x, 0), (0, -z, y), (z, 0, -x)
            i, j = {3: (0, 1), 4: (1, 2), 5: (2, 0)}[k]
            a[:, i], a[:, j] = -x[:, j], x[:, i]
        v = PETSc.Vec().createMPI((n * bs, PETSc.DECIDE), bsize=bs, comm=comm)
        v.setArray(a.ravel())
        modes.append(v)
    for k, v in enumerate(modes):
        for w in modes[:k]:
            v.axpy(-v.dot(w), w)
        v.scale(1.0 / v.norm())
    return PETSc.NullSpace().create(vectors=modes, comm=comm)


class Preconditioner:
    """How the linear solver of a Newton iteration is preconditioned from the lagged matrix P_lu (a copy of the
    Jacobian taken when a fresh factorisation is due); the PETSc options of the configuration choose the PC type.

    ``ksp_type(newton)``: the Krylov method of a run that refreshes P_lu every iteration (``newton``) or reuses it;
    ``attach(solver)``: configure the SNES' PC once, after ``setFromOptions``; ``refresh()``: parameter values
    changed (recompute what depends on them); ``close()``: destroy what ``attach`` created.
    """

    name = ""

    def ksp_type(self, newton: bool, strategy: Strategy) -> str:
        raise NotImplementedError

    def attach(self, solver) -> None:  # solver: the colontwin.mechanics.newton.LaggedNewton
        pass

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        pass


class LaggedLU(Preconditioner):
    """MUMPS LU of P_lu: ``preonly`` (an exact Newton step) when P_lu is fresh every iteration, GMRES preconditioned
    by the lagged LU for re-solves (strategy 'krylov')."""

    name = "lu"

    def ksp_type(self, newton: bool, strategy: Strategy) -> str:
        return "gmres" if strategy in (Strategy.KRYLOV, Strategy.MATFREE) and not newton else "preonly"


class FieldSplitSchur(Preconditioner):
    """Block preconditioner of the u-p saddle point J = [[K, -B^T], [B, C]] (C = 0 for P2/P1, the stabilisation of
    eq. 16 for P1/P1): PCFIELDSPLIT with Schur factorisation over the index sets of u and p in the stacked vector,
    FGMRES outside (the splits' inner solves are allowed to vary).

    * u-block: GAMG on K taken from P_lu (lagged like the LU), with the six rigid-body modes of the displacement
      space as near-nullspace (composed on the u index set, so PCFIELDSPLIT sets it on the extracted submatrix; the
      index set has block size 3 so the submatrix keeps the nodal blocks).
    * Schur complement S = C + B K^{-1} B^T, preconditioned by the user matrix M_p / (2 mu) + C: the pressure mass
      matrix weighted by the inverse small-strain shear modulus 2 mu of the matrix material (Psi_iso = mu (I1 - 3),
      so G = 2 mu; mu_patch in the patch). For incompressible elasticity B K^{-1} B^T is spectrally equivalent to
      M_p / G (the Stokes analogy: K ~ 2 G eps:eps); the fibres stiffen K under tension, which shifts the spectrum but
      not its clustering. Equivalent to a preconditioner matrix P = [[K, -B^T], [B, M_p/(2 mu) + C]] with
      ``pc_fieldsplit_schur_precondition a11``; holding M_p apart keeps P_lu a plain copy of the Jacobian.
      The Schur matrix is assembled once (again after a parameter change: :meth:`refresh`).
    """

    name = "fieldsplit"

    def __init__(self):
        self.is_u = self.is_p = self.nullspace = self.S = None
        self._form = None

    def ksp_type(self, newton: bool, strategy: Strategy) -> str:
        return "fgmres"

    def attach(self, solver) -> None:  # solver: the colontwin.mechanics.newton.LaggedNewton
        model, A = solver.model, solver.A
        V_u, Q = model.V_u, model.Q
        n_u = V_u.dofmap.index_map.size_local * V_u.dofmap.index_map_bs
        n_p = Q.dofmap.index_map.size_local
        r0 = A.getOwnershipRange()[0]  # the stacked layout: owned u dofs, then owned p dofs, on every rank
        self.is_u = PETSc.IS().createStride(n_u, r0, 1, comm=A.comm)
        self.is_u.setBlockSize(V_u.dofmap.index_map_bs)
        self.is_p = PETSc.IS().createStride(n_p, r0 + n_u, 1, comm=A.comm)
        self.nullspace = rigid_body_modes(V_u)
        self.is_u.compose("nearnullspace", self.nullspace)
        dp, q = ufl.TrialFunction(Q), ufl.TestFunction(Q)
        schur = dp * q / (2.0 * model.material.mu) * model.dx
        if model.element == "P1P1":  # + C, the (constant) stabilisation block
            schur = schur + ufl.derivative(model.R_p, model.p, dp)
        self._form = fem.form(schur, form_compiler_options={"quadrature_degree": model.quadrature_degree})
        self.S = dolfinx.fem.petsc.create_matrix(self._form)
        self.refresh()
        pc = solver.snes.getKSP().getPC()
        pc.setFieldSplitIS(("u", self.is_u), ("p", self.is_p))
        pc.setFieldSplitSchurPreType(PETSc.PC.FieldSplitSchurPreType.USER, self.S)

    def refresh(self) -> None:
        if self.S is None:
            return
        self.S.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix(self.S, self._form)
        self.S.assemble()

    def close(self) -> None:
        for obj in (self.is_u, self.is_p, self.nullspace, self.S):
            if obj is not None:
                obj.destroy()
        self.is_u = self.is_p = self.nullspace = self.S = None


PRECONDITIONERS = {"lu": LaggedLU, "fieldsplit": FieldSplitSchur}


def make_preconditioner(name: str) -> Preconditioner:
    """A fresh :class:`Preconditioner` by name ('lu' or 'fieldsplit')."""
    try:
        return PRECONDITIONERS[name]()
    except KeyError:
        raise ValueError(f"preconditioner must be one of {tuple(PRECONDITIONERS)}, got {name!r}") from None
