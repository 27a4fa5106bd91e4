"""The Jacobian's action as GMRES' operator, without the matrix (reuse strategy 'matfree', solver = 'matfree').

Between factorisations of the lagged LU, GMRES needs only the products J(u, p) w with its vectors w; the assembled
Jacobian costs a matrix assembly per Newton iteration (on the 3-D window about 15 residual assemblies' worth, most of
it inserting 34 x 34 element blocks). :class:`JacobianAction` assembles the product instead, as the 1-form
``derivative(R, (u, p), w)`` (exact: the Gateaux derivative UFL takes for the Jacobian, in the direction w), and
applies the Dirichlet rows as the assembled Jacobian has them (rows and columns of constrained dofs zero, 1 on the
diagonal). It is the Python context of a PETSc MATPYTHON matrix (:func:`jacobian_action_matrix`). Units as the
residual's (kPa cm^2 per unit of w).
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401  (must precede dolfinx/petsc4py)

import dolfinx.fem.petsc
import numpy as np
import ufl
from dolfinx import fem
from petsc4py import PETSc

from colontwin.mechanics.forms import JIT_OPTIONS

__all__ = ["JacobianAction", "jacobian_action_matrix"]


class JacobianAction:
    """y = J(u, p) x for the stacked u-p vectors of :class:`colontwin.mechanics.newton.LaggedNewton`, at the model's
    current (u, p) (the SNES Jacobian callback's iterate); ``blocks``: the stacked vector's block layout."""

    def __init__(self, model, blocks):
        self.blocks = blocks
        self.w = [fem.Function(model.V_u, name="w_u"), fem.Function(model.Q, name="w_p")]
        unknowns = [model.u, model.p]
        action = [sum(ufl.derivative(R, v, w) for v, w in zip(unknowns, self.w)) for R in (model.R_u, model.R_p)]
        self.form = fem.form(action, form_compiler_options={"quadrature_degree": model.quadrature_degree},
                             jit_options=JIT_OPTIONS)
        spaces = [model.V_u, model.Q]
        self.constrained, rows, offset = [], [], 0
        for V, bcs in zip(spaces, fem.bcs_by_block(fem.extract_function_spaces(self.form), model.bcs)):
            dofs = [bc.dof_indices() for bc in bcs]
            local = np.unique(np.concatenate([d for d, _ in dofs])) if dofs else np.zeros(0, np.int32)
            self.constrained.append(local)
            owned = V.dofmap.index_map.size_local * V.dofmap.index_map_bs
            rows.append(offset + local[local < owned])
            offset += owned
        self.rows = np.concatenate(rows).astype(PETSc.IntType)

    def mult(self, mat, x, y) -> None:
        fp = dolfinx.fem.petsc
        for v in (x, y):
            if self.blocks is not None:
                v.setAttr("_blocks", self.blocks)
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        fp.assign(x, self.w)
        for w, dofs in zip(self.w, self.constrained):
            w.x.array[dofs] = 0.0  # the Jacobian's columns of constrained dofs are zero
        with y.localForm() as loc:
            loc.set(0.0)
        fp.assemble_vector(y, self.form)
        y.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        y.array[self.rows] = x.array_r[self.rows]  # the identity rows of constrained dofs


def jacobian_action_matrix(model, like: PETSc.Vec) -> PETSc.Mat:
    """A MATPYTHON matrix of :class:`JacobianAction` with the row and column layout of the stacked vector ``like``."""
    n, N = like.getLocalSize(), like.getSize()
    mat = PETSc.Mat().createPython(((n, N), (n, N)), context=JacobianAction(model, like.getAttr("_blocks")),
                                   comm=like.comm)
    mat.setUp()
    return mat
