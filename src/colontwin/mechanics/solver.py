"""The active-strain mechanics solver: the public facade over model, Newton and step cutting.

One :class:`MechanicsSolver` owns a :class:`~colontwin.mechanics.model.MechanicsModel` (spaces, unknowns, constants,
forms, boundary conditions), a :class:`~colontwin.mechanics.newton.LaggedNewton` (one SNES + MUMPS with LU reuse) and
a :class:`~colontwin.mechanics.continuation.Continuation` (step cutting, secant predictor), configured by a named
:mod:`~colontwin.mechanics.configurations` entry. ``solve(u_s)`` takes the SMC potential (P1, dimensionless) and
returns a :class:`SolveReport`; the new state (``u`` in cm, ``p`` in kPa) is warm-started from the last converged
one. When Newton fails, the step from the last converged inputs (u_s, p0) to the new ones is cut in halves (up to
``max_cuts`` times); if it still fails, :class:`MechanicsSolveError` carries the SNES reason and the state is left
at the last converged one: a wrong state is never returned silently.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Callable, Mapping

import numpy as np

from colontwin.mechanics.configurations import configuration
from colontwin.mechanics.continuation import Continuation, MechanicsSolveError, SolveReport
from colontwin.mechanics.model import ENDS, FORM_SELECTORS, INPUTS, MechanicsModel, check_active_range, split_params
from colontwin.mechanics.newton import LaggedNewton, snes_reason_name
from colontwin.mpi import global_max
from colontwin.parameters import MECHANICS, PATCH

__all__ = ["MechanicsSolver", "MechanicsSolveError", "SolveReport", "check_active_range", "snes_reason_name",
           "split_params"]

# Choices fixed at construction: the enum parameters (element, activation: the compiled forms; solver: the SNES).
_STRUCTURAL = tuple(name for table in (MECHANICS, PATCH) for name, par in table.items()
                    if par.kind == "enum" or name in FORM_SELECTORS)
# Parameters of the solve itself, not of the solution map (changing them keeps the LU and the solution history).
_SETTINGS = ("skip_tolerance",)


class _Configured:
    """Default of the keyword arguments that the named solver configuration supplies."""

    def __repr__(self) -> str:
        return "<from the solver configuration>"


CONFIGURED = _Configured()

# Model attributes the facade exposes unchanged (read-only).
_MODEL_ATTRIBUTES = ("mesh", "ends", "element", "tags", "quadrature_degree", "V_u", "Q", "V_us", "V_1", "D0", "u",
                     "p", "u_s", "chi_patch", "patch_cells", "material", "fibres", "directions", "gamma", "F_a",
                     "F_a_inv", "dx", "ds_inner", "R_u", "R_p", "F", "P", "sigma", "bcs", "point_constraints",
                     "end_facets")


class MechanicsSolver:
    """Mixed u-p active-strain mechanics on ``mesh`` (cm) with fibres ``fibres`` (attributes n_l, n_c, n_r, n_d1,
    n_d2: dolfinx Functions or UFL expressions, normalised inside the forms).

    ``params``: keys of the MECHANICS and PATCH parameter groups (defaults otherwise); ``params["solver"]`` names the
    solver configuration (:data:`colontwin.mechanics.configurations.CONFIGURATIONS`, default 'default'). ``ends``:
    'roller' (u_z = 0 on both ends, rigid modes removed by isostatic point constraints), 'clamped' (u = 0 on both
    ends) or 'free' (no Dirichlet condition, 3-2-1 point constraints); ``dirichlet``: a callable V_u -> list of extra
    DirichletBCs (then ``ends`` may be 'none'). ``patch_cells``: cell indices of the patch (default: cell tag
    'patch'). ``lumen_load``: the follower load is p0 plus the lumen's pressure profile (kPa, set by
    ``model.set_lumen_pressure``; two-way lumen coupling); without it the forms are those of p0 alone.

    Nonlinear strategy (docs/model/mechanics.md, 'Nonlinear solver strategy'): every strategy runs full Newton
    (MUMPS LU each iteration) on the first solve and after a failed attempt. Afterwards ``strategy='krylov'``
    assembles the Jacobian each Newton iteration but solves with GMRES preconditioned by the last LU
    factorisation, re-factorising when GMRES needs more than ``max_krylov`` iterations; ``'matfree'`` is krylov
    with GMRES' operator the Jacobian's action (no matrix between factorisations); ``'chord'`` (modified
    Newton) reuses the LU as the Jacobian itself and re-factorises when an iteration contracts the residual norm
    by less than ``refactor_ratio``; ``'newton'`` factorises every iteration. ``predictor=True`` starts a re-solve
    from the secant extrapolation of the last two solutions (kept only when it lowers the initial residual).
    Re-solves (warm starts with a kept LU: not the first solve, not a retry after a failure) stop at
    ||R|| < ``resolve_atol`` (kPa cm^2, residual of the u-p system) when that is looser than ``snes_atol``; None:
    every solve to ``snes_rtol``/``snes_atol``. ``strategy``, ``predictor``, ``refactor_ratio``, ``max_krylov``,
    ``resolve_atol``, ``max_cuts`` and the entries of ``petsc_options`` default to the configuration's (for
    'default': krylov, no predictor, 0.5, 25, 1e-3, 6); given explicitly they override it.
    """

    #: the discrete model built on ``mesh`` (same constructor signature as MechanicsModel; the axisymmetric (r, z)
    #: model of :mod:`colontwin.mechanics.axisymmetric` substitutes its own)
    model_class = MechanicsModel

    def __init__(self, mesh, fibres, params: Mapping | None = None, *, cell_tags=None, facet_tags=None,
                 patch_cells: np.ndarray | None = None, element: str | None = None,
                 quadrature_degree: int | None = None, petsc_options: dict | None = None, ends: str = "roller",
                 dirichlet: Callable | None = None, max_cuts=CONFIGURED, check_inversion: bool = True,
                 j_tolerance: float = 0.5, strategy=CONFIGURED, predictor=CONFIGURED, refactor_ratio=CONFIGURED,
                 max_krylov=CONFIGURED, resolve_atol=CONFIGURED, lumen_load: bool = False):
        params = dict(params or {})
        if element is not None:
            params["element"] = element
        self.mech, self.patch = split_params(params)
        check_active_range(self.mech, self.patch)
        if ends not in ENDS:
            raise ValueError(f"ends must be 'roller', 'clamped', 'free' or 'none', got {ends!r}")
        self.configuration = cfg = configuration(self.mech.solver)
        reuse = {k: v for k, v in (("strategy", strategy), ("refactor_ratio", refactor_ratio),
                                   ("max_krylov", max_krylov), ("resolve_atol", resolve_atol)) if v is not CONFIGURED}
        policy = dataclasses.replace(cfg.reuse, **reuse)
        self.check_inversion = check_inversion
        self.j_tolerance = float(j_tolerance)
        self.model = self.model_class(mesh, fibres, self.mech, self.patch, cell_tags=cell_tags,
                                      facet_tags=facet_tags, patch_cells=patch_cells,
                                      quadrature_degree=quadrature_degree, ends=ends, dirichlet=dirichlet,
                                      lumen_load=lumen_load)
        self.petsc_options = {**cfg.petsc_options, **(petsc_options or {})}
        self.newton = LaggedNewton(self.model, self.petsc_options, policy, cfg.preconditioner)
        self.continuation = Continuation(
            self.newton, cfg.max_cuts if max_cuts is CONFIGURED else max_cuts,
            cfg.predictor if predictor is CONFIGURED else predictor, check=self._inadmissible)
        self._p0_target = float(self.mech.p0)  # the p0 constant stays 0 until a solve ramps it
        self._balanced = False  # the state is a converged solution for the inputs it records (skip test)
        self._closed = False

    @classmethod
    def from_geometry(cls, geometry, fibres=None, params: Mapping | None = None, **kw) -> "MechanicsSolver":
        """Solver on a ``colontwin.geometry.ColonGeometry``; fibres default to ``compute_fibres(geometry, theta)``."""
        if fibres is None:
            from colontwin.fibres import compute_fibres

            theta = split_params(params)[0].theta
            fibres = compute_fibres(geometry, theta=theta)
        kw.setdefault("cell_tags", geometry.cell_tags)
        kw.setdefault("facet_tags", geometry.facet_tags)
        return cls(geometry.mesh, fibres, params, **kw)

    # --- solver settings (the reuse policy is immutable: a setter replaces it, validated) ---------------------------
    def _set_policy(self, **fields) -> None:
        self.newton.policy = dataclasses.replace(self.newton.policy, **fields)

    strategy = property(lambda self: self.newton.policy.strategy, lambda self, v: self._set_policy(strategy=v),
                        doc="LU reuse strategy of warm re-solves: 'krylov', 'matfree', 'chord' or 'newton'")
    refactor_ratio = property(lambda self: self.newton.policy.refactor_ratio,
                              lambda self, v: self._set_policy(refactor_ratio=v),
                              doc="chord: re-factorise when ||R|| contracts by less than this")
    max_krylov = property(lambda self: self.newton.policy.max_krylov,
                          lambda self, v: self._set_policy(max_krylov=v),
                          doc="krylov: re-factorise when GMRES needs more iterations")
    resolve_atol = property(lambda self: self.newton.policy.resolve_atol,
                            lambda self, v: self._set_policy(resolve_atol=v),
                            doc="absolute tolerance (kPa cm^2) of warm re-solves, None: the tight one")
    predictor = property(lambda self: self.continuation.predictor,
                         lambda self, v: setattr(self.continuation, "predictor", bool(v)),
                         doc="start re-solves from the secant extrapolation")
    max_cuts = property(lambda self: self.continuation.max_cuts,
                        lambda self, v: setattr(self.continuation, "max_cuts", int(v)), doc="step halvings")
    snes = property(lambda self: self.newton.snes, doc="the PETSc SNES")
    prefix = property(lambda self: self.newton.prefix, doc="PETSc options prefix of this solver")
    _history = property(lambda self: self.continuation.history,
                        lambda self, v: setattr(self.continuation, "history", list(v)),
                        doc="the last two converged (u, p, u_s, p0), for the predictor")

    # --- parameters ---------------------------------------------------------------------------------------------
    def update_params(self, params: Mapping) -> None:
        """Change parameter values (validated) without recompiling; p0 becomes the target of the next solve.
        The structural choices 'element', 'activation', 'solver' and 'quadrature_degree' are fixed at construction."""
        merged = {**self.mech.as_dict(), **self.patch.as_dict(), **dict(params)}
        mech, patch = split_params(merged)
        for key in _STRUCTURAL:
            if getattr(mech, key) != getattr(self.mech, key):
                raise ValueError(f"{key!r} is fixed at construction ({getattr(self.mech, key)!r})")
        check_active_range(mech, patch)
        changed = {k for k, v in {**mech.as_dict(), **patch.as_dict()}.items()
                   if v != {**self.mech.as_dict(), **self.patch.as_dict()}.get(k)}
        if changed - set(INPUTS) - set(_SETTINGS):  # the solution map changed: old solutions do not predict, the
            # LU is stale, the state no longer balances its inputs
            self.continuation.history.clear()
            self.newton.request_refresh()
            self._balanced = False
        self.mech, self.patch = mech, patch
        self.model.set_constants(mech, patch)
        self._p0_target = float(mech.p0)

    @property
    def p0(self) -> float:
        """Luminal pressure (kPa) the next solve drives to."""
        return self._p0_target

    @p0.setter
    def p0(self, value: float) -> None:
        self.update_params({"p0": float(value)})

    # --- solving ------------------------------------------------------------------------------------------------
    def _inadmissible(self) -> str | None:
        return self.model.inadmissible(self.j_tolerance) if self.check_inversion else None

    def _inactive(self, us: np.ndarray) -> bool:
        """Nothing drives the wall (gamma = 0 everywhere, p0 = 0, no lumen pressure, homogeneous BCs): the rest state
        u = p = 0 is the exact solution (the problem is elastic: no history), so no Newton solve is needed."""
        return (self.model.homogeneous and global_max(self.mesh.comm, us) < self.mech.V_th
                and self._p0_target == 0.0 and not self.model.lumen_loaded)

    def _unchanged(self, us: np.ndarray) -> bool:
        """The inputs are those of the current converged state up to ``skip_tolerance``: max |u_s - u_s of the last
        solve| <= skip_tolerance (dimensionless, over all ranks), p0 the same, the parameters unchanged since."""
        tol, c = float(self.mech.skip_tolerance), self.continuation
        if not (tol > 0.0 and self._balanced and self._p0_target == c.p0_done):
            return False
        return global_max(self.mesh.comm, np.abs(us - c.us_done)) <= tol

    def solve(self, u_s) -> SolveReport:
        """Equilibrium for SMC potential ``u_s`` (P1 array in V_us dof order, or Function) and the current p0.

        Skipped (``SolveReport.skipped``, no Newton iteration) when nothing drives the wall (the rest state is set,
        reason 'SKIPPED_REST_STATE') or when u_s moved by at most ``skip_tolerance`` from the u_s of the last solve
        with p0 unchanged (the state and its recorded inputs are kept, reason 'SKIPPED_UNCHANGED_INPUT'; the
        comparison is with the inputs the state balances, so skipped changes do not accumulate)."""
        if self._closed:
            raise RuntimeError("solver is closed")
        t_start = time.perf_counter()
        us_target = self.model.u_s_values(u_s)
        if self._unchanged(us_target):
            return SolveReport(True, 0, [], "SKIPPED_UNCHANGED_INPUT", time.perf_counter() - t_start, skipped=True,
                               substeps=0)
        if self._inactive(us_target):
            self.model.u.x.array[:] = 0.0
            self.model.p.x.array[:] = 0.0
            self.model.set_inputs(us_target, 0.0)
            self.continuation.us_done, self.continuation.p0_done = us_target, 0.0
            self.continuation.remember()
            self._balanced = True
            return SolveReport(True, 0, [], "SKIPPED_REST_STATE", time.perf_counter() - t_start, skipped=True,
                               substeps=0)
        try:
            report = self.continuation.solve(us_target, self._p0_target, t_start)
        except MechanicsSolveError:
            self._balanced = True  # left at the last converged state, with its inputs
            raise
        self._balanced = True
        return report

    def factorize(self) -> None:
        """Assemble the Jacobian at the current state and inputs and LU-factorise it now; the next solves reuse the
        factorisation (strategies 'krylov', 'chord'), e.g. after :meth:`set_state` on a restart."""
        self.model.set_inputs(self.continuation.us_done, self.continuation.p0_done)
        self.newton.factorize()

    # --- outputs ------------------------------------------------------------------------------------------------
    def det_F_range(self) -> tuple[float, float]:
        """(min, max) of det F at the cell midpoints (dimensionless). A converged state is rejected when this
        leaves [1 - j_tolerance, 1 + j_tolerance] (default 0.5: the weakly enforced incompressibility has broken
        down, e.g. a lumen sucked shut by an absurd p0) or when det F <= 0 at a vertex (:meth:`min_det_F`).
        Pointwise det F of the mixed solution is not 1: near the clamped corners of the Appendix B test it spans
        0.7-1.5 at the vertices while the cell means stay close to 1."""
        return self.model.det_F_range()

    def min_det_F(self) -> float:
        """Smallest det F over the cells' vertices (dimensionless)."""
        return self.model.min_det_F()

    def displacement_at_nodes(self) -> np.ndarray:
        """(n_P1_nodes, 3) displacement (cm) at the mesh nodes, in V_us dof order (owned nodes)."""
        return self.model.displacement_at_nodes()

    def reactions(self) -> dict:
        """Reactions (kPa cm^2) at the point constraints (``point``) and the axial end forces (``ends_z``)."""
        return self.model.reactions()

    # --- state --------------------------------------------------------------------------------------------------
    def get_state(self) -> dict:
        """Copy of the state: displacement (cm), pressure (kPa) and the inputs they balance."""
        c = self.continuation
        return {"u": self.model.u.x.array.copy(), "p": self.model.p.x.array.copy(), "u_s": c.us_done.copy(),
                "p0": float(c.p0_done), "element": self.element}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (the next solve warm-starts from it)."""
        if state.get("element", self.element) != self.element:
            raise ValueError(f"state is for element {state.get('element')!r}, solver uses {self.element!r}")
        m, c = self.model, self.continuation
        u, p, us = (np.asarray(state[k], dtype=float) for k in ("u", "p", "u_s"))
        if u.shape != m.u.x.array.shape or p.shape != m.p.x.array.shape or us.shape != m.u_s.x.array.shape:
            raise ValueError("state arrays do not match this solver's spaces")
        m.u.x.array[:], m.p.x.array[:] = u, p
        c.us_done, c.p0_done = us.copy(), float(state["p0"])
        m.set_inputs(c.us_done, c.p0_done)
        c.history = []  # a restored state has no solution history (the LU is kept: the stall test guards it)
        self._balanced = True  # a state from get_state balances the inputs it carries

    def close(self) -> None:
        """Destroy the PETSc objects and remove this solver's options from the database."""
        if self._closed:
            return
        self.newton.close()
        self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _delegate(name: str) -> property:
    return property(lambda self: getattr(self.model, name), doc=f"the model's ``{name}``")


for _name in _MODEL_ATTRIBUTES:
    setattr(MechanicsSolver, _name, _delegate(_name))
