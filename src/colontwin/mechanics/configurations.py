"""Named nonlinear-solver configurations of the mechanics: PETSc options + LU-reuse policy + tolerances, as data.

The MECHANICS parameter ``solver`` (scenes: ``[mechanics] solver = "paper"``, FMU parameter ``solver``) names one
of :data:`CONFIGURATIONS`; :class:`colontwin.mechanics.MechanicsSolver` takes its PETSc options, reuse policy,
predictor and step cutting from it, explicit keyword arguments overriding single fields.

``default``
    the production solver: full Newton on the first solve and after a failure, then warm re-solves by GMRES
    preconditioned by the lagged MUMPS LU (strategy 'krylov') with Eisenstat-Walker forcing of the GMRES tolerance,
    stopping at ||R|| < resolve_atol = 1e-3 kPa cm^2 (max |p_sensor - p_paper| <= 1e-3 max |p_paper|,
    docs/model/mechanics.md).
``paper``
    the paper-like baseline: full Newton with a fresh MUMPS LU every iteration and every solve to the tight
    tolerances (snes_rtol 1e-9, snes_atol 1e-10 kPa cm^2).
``chord``
    modified Newton: as 'default', but a warm re-solve takes the lagged MUMPS LU as the Jacobian (strategy
    'chord'), so an iteration assembles the residual only, re-factorising when ||R|| contracts by less than 0.5;
    more iterations, no Jacobian assembly between factorisations. Where the assembly is the cost (the (r, z)
    section: 2x faster than 'default' on the healthy scene at H = 0.1 s, p_sensor within 1.3e-5 of the peak,
    docs/model/mechanics.md), it is the faster; the catalogue's healthy scene uses it.
``fieldsplit``
    no LU: FGMRES preconditioned by PCFIELDSPLIT (Schur factorisation over u and p; GAMG with the rigid-body
    near-nullspace on the displacement block, the pressure mass matrix / (2 mu) for the Schur complement:
    :class:`colontwin.mechanics.preconditioners.FieldSplitSchur`), Eisenstat-Walker forcing, the same Newton tolerances and
    re-solve tolerance as 'default'. Its memory grows linearly with the mesh (an LU's fill grows faster).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping

from colontwin.mechanics.reuse import ReusePolicy, Strategy

# SNES newtonls with full steps (basic line search), MUMPS LU; the GMRES options act only when a re-solve runs
# GMRES on the lagged LU (strategy 'krylov'). Tolerances in kPa cm^2 (residual of the u-p system).
_NEWTON_MUMPS = {"snes_type": "newtonls", "snes_linesearch_type": "basic", "snes_rtol": 1e-9, "snes_atol": 1e-10,
                 "snes_stol": 0.0, "snes_max_it": 25, "snes_divergence_tolerance": 1e8,
                 "ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps",
                 "ksp_rtol": 1e-6, "ksp_atol": 1e-14, "ksp_max_it": 60, "ksp_gmres_restart": 60,
                 "mat_mumps_icntl_14": 200}

# The same SNES; FGMRES with PCFIELDSPLIT (Schur, upper factorisation) instead of the LU: one GAMG V-cycle on the
# u-block (Chebyshev/Jacobi smoothing, 3 iterations per level: 1.4x fewer FGMRES iterations than PETSc's 2 at the
# same cost per step), an LU of the weighted pressure mass matrix (computed once) for the Schur complement. Field
# names u, p (FieldSplitSchur.attach).
_NEWTON_FIELDSPLIT = {**{k: v for k, v in _NEWTON_MUMPS.items() if not k.startswith(("ksp_", "pc_", "mat_"))},
                      "ksp_type": "fgmres", "ksp_rtol": 1e-6, "ksp_atol": 1e-14, "ksp_max_it": 300,
                      "ksp_gmres_restart": 100,
                      "pc_type": "fieldsplit", "pc_fieldsplit_type": "schur", "pc_fieldsplit_schur_fact_type": "upper",
                      "fieldsplit_u_ksp_type": "preonly", "fieldsplit_u_pc_type": "gamg",
                      "fieldsplit_u_mg_levels_ksp_max_it": 3,
                      "fieldsplit_p_ksp_type": "preonly", "fieldsplit_p_pc_type": "lu"}

# Eisenstat-Walker forcing: the linear tolerance of each Newton iteration follows the nonlinear convergence (PETSc's
# version 2 with its defaults: rtol_0 0.3, rtol_max 0.9, gamma 1, alpha (1 + sqrt 5)/2). Acts on the Krylov re-solves
# only (a 'preonly' LU step is exact whatever its tolerance). Measured: docs/benchmarks/mechanics.md, 'Speed levers'.
_EW = {"snes_ksp_ew": True}


@dataclass(frozen=True)
class SolverConfiguration:
    """One named configuration: ``petsc_options`` (under the solver's prefix), the LU ``reuse`` policy, the secant
    ``predictor``, up to ``max_cuts`` step halvings and the ``preconditioner`` strategy
    (:data:`colontwin.mechanics.preconditioners.PRECONDITIONERS`: 'lu' or 'fieldsplit')."""

    name: str
    description: str
    petsc_options: Mapping[str, Any]
    reuse: ReusePolicy
    predictor: bool = False
    max_cuts: int = 6
    preconditioner: str = "lu"


CONFIGURATIONS: Mapping[str, SolverConfiguration] = MappingProxyType({
    "default": SolverConfiguration(
        "default", "GMRES on the lagged LU for warm re-solves with Eisenstat-Walker forcing, stopping at ||R|| < 1e-3 "
        "kPa cm^2", MappingProxyType({**_NEWTON_MUMPS, **_EW}),
        ReusePolicy(Strategy.KRYLOV, refactor_ratio=0.5, max_krylov=25, resolve_atol=1e-3)),
    "paper": SolverConfiguration(
        "paper", "full Newton, a fresh MUMPS LU every iteration, every solve to the tight tolerances",
        MappingProxyType(dict(_NEWTON_MUMPS)),
        ReusePolicy(Strategy.NEWTON, resolve_atol=None)),
    "chord": SolverConfiguration(
        "chord", "modified Newton on the lagged LU (residual assembly only between factorisations), stopping at "
        "||R|| < 1e-3 kPa cm^2", MappingProxyType(dict(_NEWTON_MUMPS)),
        ReusePolicy(Strategy.CHORD, refactor_ratio=0.5, resolve_atol=1e-3)),
    "matfree": SolverConfiguration(
        "matfree", "as default, GMRES' operator the Jacobian's action assembled as a vector (no matrix): the Jacobian "
        "is assembled only when the lagged LU is re-factorised", MappingProxyType({**_NEWTON_MUMPS, **_EW}),
        ReusePolicy(Strategy.MATFREE, refactor_ratio=0.5, max_krylov=25, resolve_atol=1e-3)),
    "fieldsplit": SolverConfiguration(
        "fieldsplit", "FGMRES + fieldsplit Schur (GAMG on u, weighted pressure mass on S), no LU",
        MappingProxyType({**_NEWTON_FIELDSPLIT, **_EW}),
        ReusePolicy(Strategy.KRYLOV, refactor_ratio=0.5, max_krylov=60, resolve_atol=1e-3),
        preconditioner="fieldsplit"),
})


def configuration(name: str) -> SolverConfiguration:
    """The configuration called ``name``; ValueError naming the parameter 'solver' otherwise."""
    try:
        return CONFIGURATIONS[name]
    except (KeyError, TypeError):
        raise ValueError(f"parameter 'solver' must be one of {tuple(CONFIGURATIONS)}, got {name!r}") from None
