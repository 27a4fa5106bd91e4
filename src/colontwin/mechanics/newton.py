"""Newton's method for the mixed u-p system: one PETSc SNES (``newtonls``) with a lagged preconditioner.

:class:`LaggedNewton` owns the SNES, the residual vector b, the iterate x, the Jacobian A and the matrix P_lu the
preconditioner is built from (a lagged copy of A, same nonzero pattern). How the preconditioner is built from P_lu is
a strategy of :mod:`colontwin.mechanics.preconditioners`: ``LaggedLU`` (MUMPS LU of P_lu; ``preonly`` for full
Newton, GMRES for re-solves) or ``FieldSplitSchur`` (FGMRES, PCFIELDSPLIT Schur over the u and p index sets, GAMG
with the rigid-body near-nullspace on P_lu's u-block, the pressure mass matrix weighted by 1/(2 mu) for the Schur
complement). Its residual and Jacobian callbacks are its own:

* residual: R(u, p) assembled without dolfinx's lifting term (every Dirichlet value is homogeneous and every iterate
  satisfies it, so A (g - x) = 0; on a short tube the lifting cost a Jacobian assembly per residual), b = 0 on the
  constrained dofs;
* Jacobian: ``dolfinx.fem.petsc.assemble_jacobian`` into A, copied into P_lu when a fresh factorisation (LU) or
  preconditioner set-up (fieldsplit: GAMG hierarchy) is due; both are counted as "factorisations".

The ``ReusePolicy`` of :mod:`colontwin.mechanics.reuse` says when a fresh factorisation is due
(docs/model/mechanics.md, 'Nonlinear solver strategy'): every run is full Newton (a fresh LU each iteration) when
asked to (first solve, retries after a failure) or when no factorisation exists yet; otherwise strategy 'krylov'
assembles A every iteration and solves with GMRES preconditioned by the lagged LU of P_lu, re-factorising when GMRES
needs more than ``max_krylov`` iterations or fails; 'matfree' is 'krylov' with GMRES' operator the Jacobian's action
(:mod:`colontwin.mechanics.action`, assembled as a vector): between factorisations no Jacobian matrix is assembled;
'chord' (modified Newton) keeps the lagged Jacobian as the
Jacobian, re-factorising when an iteration contracts ||R|| by less than ``refactor_ratio``; 'newton' factorises
every iteration. Residual norms are in kPa cm^2.
"""

from __future__ import annotations

import itertools
import logging
import time
import weakref
from dataclasses import dataclass, field

import dolfinx_solver  # noqa: F401  (must precede dolfinx/petsc4py)

import dolfinx.fem.petsc
import numpy as np
from dolfinx import fem
from petsc4py import PETSc

from colontwin.mechanics.action import jacobian_action_matrix
from colontwin.mechanics.preconditioners import Preconditioner, make_preconditioner
from colontwin.mechanics.reuse import ReusePolicy, Strategy
from colontwin.mpi import global_all

log = logging.getLogger(__name__)

_COUNTER = itertools.count()
_SNES_REASONS = {v: k for k, v in vars(PETSc.SNES.ConvergedReason).items() if isinstance(v, int)}


def snes_reason_name(code: int) -> str:
    """PETSc's name of a SNES converged/diverged reason code."""
    return _SNES_REASONS.get(int(code), str(code))


@dataclass
class LUState:
    """Book-keeping of the lagged factorisation across Newton iterations and solves."""

    refresh: bool = True  # the next Jacobian evaluation assembles A and re-factorises (copies A into P_lu)
    have: bool = False  # a factorisation from an earlier converged run exists
    newton: bool = True  # the current run factorises every iteration
    count: int = 0  # factorisations so far
    last_norm: float | None = None  # ||R|| at the previous iteration of the current run


@dataclass
class NewtonRun:
    """Outcome of one SNES run: ``reason`` the SNES reason name (or the admissibility failure), ``history`` the
    residual norms (kPa cm^2), ``assembly_seconds`` residual + Jacobian assembly, ``linear_seconds`` the rest."""

    ok: bool
    reason: str
    iterations: int
    history: list[float] = field(default_factory=list)
    assembly_seconds: float = 0.0
    linear_seconds: float = 0.0
    krylov_iterations: int = 0


def _delete_options(names) -> None:
    db = PETSc.Options()
    for name in names:
        if db.hasName(name):
            db.delValue(name)


class LaggedNewton:
    """SNES Newton on ``model`` (a :class:`colontwin.mechanics.model.MechanicsModel`) with the PETSc options
    ``petsc_options`` (a dict, read again at every run for snes_rtol / snes_atol), the reuse ``policy`` and the
    ``preconditioner`` strategy (a :class:`Preconditioner` or its name, default the lagged MUMPS LU).

    The options stay in the PETSc database under a unique prefix ``colontwin_mech_<n>_`` for the solver's life (MUMPS
    reads its ICNTLs at the first factorisation, after setFromOptions); :meth:`close` removes them and destroys every
    PETSc object created here.
    """

    def __init__(self, model, petsc_options: dict, policy: ReusePolicy, preconditioner: Preconditioner | str = "lu"):
        self.model = model
        self.petsc_options = petsc_options
        self.policy = policy
        self.preconditioner = (make_preconditioner(preconditioner) if isinstance(preconditioner, str)
                               else preconditioner)
        self.prefix = f"colontwin_mech_{next(_COUNTER)}_"
        self.F_forms, self.J_forms = model.compiled_forms()
        self.A = dolfinx.fem.petsc.create_matrix(self.J_forms)
        spaces = fem.extract_function_spaces(self.F_forms)
        self.b = dolfinx.fem.petsc.create_vector(spaces)
        self.x = dolfinx.fem.petsc.create_vector(spaces)
        self.J_mf = None  # matfree: GMRES' operator, the Jacobian's action (created at the first warm run)
        self.P_lu = None  # created at the first run from an assembled A (a copy of the unassembled, preallocated
        # A would lose its pattern)
        self.snes = PETSc.SNES().create(self.A.comm)
        self.snes.setOptionsPrefix(self.prefix)
        self.A.setOptionsPrefix(f"{self.prefix}A_")
        self.b.setOptionsPrefix(f"{self.prefix}b_")
        self.x.setOptionsPrefix(f"{self.prefix}x_")
        self.lu = LUState()
        self.assembly_seconds = 0.0
        self._set_callbacks()
        db = PETSc.Options()
        for key, val in petsc_options.items():
            db[self.prefix + key] = val
        self.snes.setFromOptions()
        self.preconditioner.attach(self)
        self._options_finalizer = weakref.finalize(self, _delete_options, [self.prefix + k for k in petsc_options])
        self.snes.setConvergenceHistory(length=1000, reset=True)

    # --- callbacks ------------------------------------------------------------------------------------------------
    def _set_callbacks(self) -> None:
        fp = dolfinx.fem.petsc
        u = [self.model.u, self.model.p]
        F_forms, J_forms, bcs = self.F_forms, self.J_forms, self.model.bcs
        bcs0 = fem.bcs_by_block(fem.extract_function_spaces(F_forms), bcs)
        blocks = self.b.getAttr("_blocks")  # block layout of the stacked u-p vector (dolfinx.fem.petsc.create_vector)
        lu = self.lu
        insert, add = PETSc.InsertMode.INSERT, PETSc.InsertMode.ADD
        forward, reverse = PETSc.ScatterMode.FORWARD, PETSc.ScatterMode.REVERSE

        def residual(snes, x, b):
            t0 = time.perf_counter()
            x.ghostUpdate(addv=insert, mode=forward)
            fp.assign(x, u)
            if blocks is not None:  # SNES work vectors do not carry the layout
                b.setAttr("_blocks", blocks)
                x.setAttr("_blocks", blocks)
            with b.localForm() as loc:
                loc.set(0.0)
            fp.assemble_vector(b, F_forms)
            b.ghostUpdate(addv=add, mode=reverse)
            fp.set_bc(b, bcs0, x0=x, alpha=-1.0)
            b.ghostUpdate(addv=insert, mode=forward)
            self.assembly_seconds += time.perf_counter() - t0

        def jacobian(snes, x, J, P):
            # A holds the current Jacobian (the GMRES operator), P_lu the one last factorised. PCSetUp re-factorises
            # only when P_lu's state changes, and then numerically only (the nonzero pattern never changes: MUMPS'
            # analysis is done once).
            fresh = lu.newton or lu.refresh
            if not fresh and self.policy.strategy == Strategy.CHORD:
                return  # A = P_lu keep the old Jacobian: modified Newton
            mf = self.J_mf is not None and J.handle == self.J_mf.handle
            if mf and not fresh:  # matfree: the action is taken at the model's (u, p), the iterate x
                x.ghostUpdate(addv=insert, mode=forward)
                fp.assign(x, u)
                return
            t0 = time.perf_counter()
            fp.assemble_jacobian(snes, x, self.A if mf else J, None, u, J_forms, None, bcs)
            if fresh:
                self.A.copy(P, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
                P.assemble()
                lu.refresh = False
                lu.count += 1
            self.assembly_seconds += time.perf_counter() - t0

        def monitor(snes, its, fnorm):
            # stall tests: chord, an iteration contracting the residual by less than refactor_ratio (or a
            # non-finite residual); krylov, GMRES needing more than max_krylov iterations. Either requests a fresh
            # Jacobian + factorisation at the current iterate.
            last, lu.last_norm = lu.last_norm, fnorm
            if its == 0 or last is None:
                return
            policy, ksp = self.policy, snes.getKSP()
            if policy.strategy == Strategy.CHORD and not (fnorm <= policy.refactor_ratio * last):
                lu.refresh = True
            if policy.strategy in (Strategy.KRYLOV, Strategy.MATFREE) and (ksp.getIterationNumber() > policy.max_krylov
                                                       or ksp.getConvergedReason() < 0 or not np.isfinite(fnorm)):
                lu.refresh = True

        self._jacobian = jacobian
        self.snes.setFunction(residual, self.b)
        self.snes.setJacobian(jacobian, self.A, self.A)
        self.snes.setMonitor(monitor)

    def _make_p_lu(self) -> None:
        """P_lu = the Jacobian at the current iterate (assembled into A first), made the SNES preconditioner matrix."""
        fem_u = [self.model.u, self.model.p]
        dolfinx.fem.petsc.assemble_jacobian(self.snes, self.x, self.A, None, fem_u, self.J_forms, None,
                                            self.model.bcs)
        self.P_lu = self.A.duplicate(copy=True)
        self.snes.setJacobian(self._jacobian, self.A, self.P_lu)

    # --- runs -----------------------------------------------------------------------------------------------------
    def request_refresh(self) -> None:
        """The next Jacobian evaluation re-factorises (the solution map changed: the lagged LU is stale); what the
        preconditioner computed from parameter values is recomputed now."""
        self.lu.refresh = True
        self.preconditioner.refresh()

    @property
    def factorizations(self) -> int:
        """LU factorisations so far."""
        return self.lu.count

    def residual_norm(self) -> float:
        """||R(u, p)|| (kPa cm^2) at the model's current state and inputs (the SNES residual, constrained rows 0)."""
        x, (b, _) = self.x, self.snes.getFunction()
        dolfinx.fem.petsc.assign([self.model.u, self.model.p], x)
        self.snes.computeFunction(x, b)
        return float(b.norm())

    def run(self, newton: bool, check=None) -> NewtonRun:
        """One SNES solve from the model's (u, p) at its current inputs; ``newton``: factorise every iteration.
        ``check()`` (optional) returns None or the name of a reason to reject a converged state."""
        model, lu, policy = self.model, self.lu, self.policy
        self.snes.setConvergenceHistory(length=1000, reset=True)
        for bc in model.bcs:  # start on the constraint set (then the residual needs no lifting)
            bc.set(model.u.x.array)
        if self.P_lu is None:
            dolfinx.fem.petsc.assign([model.u, model.p], self.x)
            self._make_p_lu()
        lu.newton = newton or policy.strategy == Strategy.NEWTON or not lu.have
        operator = self.A
        if policy.strategy == Strategy.MATFREE and not lu.newton:
            if self.J_mf is None:
                self.J_mf = jacobian_action_matrix(model, self.b)
            operator = self.J_mf
        self.snes.setJacobian(self._jacobian, operator, self.P_lu)
        lu.last_norm = None
        ksp = self.snes.getKSP()
        ksp_type = self.preconditioner.ksp_type(lu.newton, policy.strategy)
        if ksp.getType() != ksp_type:
            ksp.setType(ksp_type)
            if ksp_type in ("gmres", "fgmres") and "ksp_gmres_restart" in self.petsc_options:
                # a type set here does not read its options (setFromOptions ran with the configured type)
                ksp.setGMRESRestart(int(self.petsc_options["ksp_gmres_restart"]))
        atol = float(self.petsc_options["snes_atol"])
        if not lu.newton and policy.resolve_atol is not None:
            atol = max(atol, policy.resolve_atol)
        self.snes.setTolerances(rtol=float(self.petsc_options["snes_rtol"]), atol=atol)
        t_asm0 = self.assembly_seconds
        t0 = time.perf_counter()
        self._solve()
        dt = time.perf_counter() - t0
        reason = self.snes.getConvergedReason()
        its = self.snes.getIterationNumber()
        krylov_its = self.snes.getLinearSolveIterations()
        hist = [float(v) for v in self.snes.getConvergenceHistory()[0]]
        finite = global_all(model.mesh.comm, np.all(np.isfinite(model.u.x.array))
                            and np.all(np.isfinite(model.p.x.array)))  # collective: every rank decides alike
        ok = reason > 0 and finite
        name = snes_reason_name(reason)
        if ok and check is not None:
            failure = check()
            if failure is not None:
                ok, name = False, failure
        asm = self.assembly_seconds - t_asm0
        if ok:
            lu.have = True
        else:
            lu.refresh = True
        log.debug("SNES %s: %d Newton iteration(s), %d linear iteration(s), ||R|| %s, %.3f s", name, its, krylov_its,
                  f"{hist[-1]:.3e}" if hist else "-", dt)
        return NewtonRun(bool(ok), name, its, hist, asm, dt - asm, krylov_its)

    def _solve(self) -> None:
        """SNES from the model's (u, p), the solution copied back into them."""
        u = [self.model.u, self.model.p]
        dolfinx.fem.petsc.assign(u, self.x)
        self.snes.solve(None, self.x)
        self.x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        dolfinx.fem.petsc.assign(self.x, u)

    def factorize(self) -> None:
        """Assemble the Jacobian at the model's current state and inputs and LU-factorise it now."""
        x = self.x
        dolfinx.fem.petsc.assign([self.model.u, self.model.p], x)
        if self.P_lu is None:
            self._make_p_lu()
        A, P, _ = self.snes.getJacobian()
        self.lu.refresh = True  # the Jacobian callback assembles (and clears the request)
        self.snes.computeJacobian(x, A, P)
        ksp = self.snes.getKSP()
        ksp.setOperators(A, P)
        ksp.setUp()
        self.lu.have = True

    def close(self) -> None:
        """Remove the options from the database and destroy the SNES (with its KSP, PC), A, P_lu, b and x."""
        self._options_finalizer()
        if self.snes is not None:
            self.preconditioner.close()
        for obj in (self.snes, self.J_mf, self.A, self.P_lu, self.b, self.x):
            if obj is not None:
                obj.destroy()
        self.snes = self.J_mf = self.A = self.P_lu = self.b = self.x = None
