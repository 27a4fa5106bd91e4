"""The 'fieldsplit' solver configuration (FGMRES + PCFIELDSPLIT Schur, GAMG with the rigid-body near-nullspace on the
displacement block, weighted pressure mass matrix for the Schur complement): its Krylov iterations per Newton
iteration stay bounded under mesh refinement, and it converges to the MUMPS ('paper') solution."""

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest
import ufl
from dolfinx import fem

from colontwin.mechanics import MechanicsSolver
from colontwin.mechanics.preconditioners import FieldSplitSchur, make_preconditioner, rigid_body_modes
from colontwin.mechanics.testing import structured_tube, tube_fibres

RI, RO, L = 2.5, 3.0, 2.0
LEVELS = [(1, 8, 2), (2, 16, 4), (4, 32, 8)]  # (n_r, n_theta, n_z): the mesh refined twice (h, h/2, h/4)


def activation(s):
    """An activation that varies around and along the tube (gamma from 0 to ~0.8), no symmetry."""
    x = s.V_us.tabulate_dof_coordinates()[: s.V_us.dofmap.index_map.size_local]
    theta = np.arctan2(x[:, 1], x[:, 0])
    return 0.7 + 0.2 * np.cos(theta) * np.sin(np.pi * x[:, 2] / L) + 0.1 * np.sin(2 * theta)


def solve(level, solver):
    mesh, ft = structured_tube(RI, RO, L, *level)
    # a fixed FGMRES tolerance (1e-6, no Eisenstat-Walker forcing): the iteration counts measure the preconditioner
    with MechanicsSolver(mesh, tube_fibres(mesh), {"element": "P2P1", "p0": 0.1, "solver": solver},
                         facet_tags=ft, petsc_options={"snes_ksp_ew": False}) as s:
        rep = s.solve(activation(s))
        return rep, s.u.x.array.copy(), s.p.x.array.copy()


def test_krylov_iterations_bounded_under_refinement_and_mumps_solution_reproduced():
    per_newton = []
    for level in LEVELS:
        rep, u, p = solve(level, "fieldsplit")
        assert rep.converged and rep.factorizations == rep.iterations  # a first solve: a fresh GAMG every iteration
        assert rep.residual_norms[-1] <= max(1e-10, 1e-9 * rep.residual_norms[0])  # the 'default' tolerances
        per_newton.append(rep.krylov_iterations / rep.iterations)
        if level == LEVELS[1]:
            ref, u_ref, p_ref = solve(level, "paper")
            assert rep.iterations <= ref.iterations + 1  # inexact Newton (ksp_rtol 1e-6) keeps Newton's rate
            assert np.abs(u - u_ref).max() <= 1e-7 * np.abs(u_ref).max()
            assert np.abs(p - p_ref).max() <= 1e-7 * np.abs(p_ref).max()
    # FGMRES iterations per Newton iteration (measured 35, 52, 56 for ~0.8k, 4.6k, 31k dofs): each refinement grows
    # them by at most 1.5x and the growth dies out (the coarsest tube is nearly solved by GAMG's coarse grid)
    growth = np.array(per_newton[1:]) / np.array(per_newton[:-1])
    assert np.all(growth <= 1.5) and growth[-1] <= 1.2, per_newton


def test_rigid_body_modes_are_orthonormal_rigid_motions():
    mesh, _ = structured_tube(RI, RO, L, 1, 8, 2)
    V = fem.functionspace(mesh, ("Lagrange", 2, (3,)))
    ns = rigid_body_modes(V)
    modes = ns.getVecs()
    assert np.allclose([[a.dot(b) for b in modes] for a in modes], np.eye(6), atol=1e-12)
    w = fem.Function(V)  # each mode, as a P2 field, has zero small-strain tensor (P2 holds rigid motions exactly)
    strain = fem.form(ufl.inner(ufl.sym(ufl.grad(w)), ufl.sym(ufl.grad(w))) * ufl.dx(metadata={"quadrature_degree": 2}))
    n = V.dofmap.index_map.size_local * 3
    for v in modes:
        w.x.array[:n] = v.getArray(readonly=True)
        w.x.scatter_forward()
        assert abs(fem.assemble_scalar(strain)) < 1e-20
    ns.destroy()
    with pytest.raises(ValueError, match="preconditioner"):
        make_preconditioner("ilu")
    assert isinstance(make_preconditioner("fieldsplit"), FieldSplitSchur)
