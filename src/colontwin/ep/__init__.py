"""Electrophysiology: two-layer SMC/ICC slow waves (paper Section 2.2, eqs. 5-6, 18-19, Table 1).

``EPSolver`` (P1; time schemes ``strang``, second order, and ``paper``, eq. 18), its diffusion operators
(``colontwin.ep.forms``), the reaction terms and 0-D analysis
(``colontwin.ep.reaction``), the ICC excitability eps_i(z) (``colontwin.ep.excitability``) and the cached entrained
initial state (``colontwin.ep.warmup``), the 2-D conduction-velocity study (``colontwin.ep.cv_study``). Units: cm,
s; D in cm^2/s; potentials dimensionless.
"""

from colontwin.ep.analysis import (
                                   conduction_velocity,
                                   instantaneous_frequency,
                                   lock_time,
                                   study_domain_2d,
                                   upstroke_times,
)
from colontwin.ep.cv_study import CVRun, cv_run
from colontwin.ep.excitability import eps_i, eps_i_nodes
from colontwin.ep.reaction import F_i, F_s, I_ion_i, I_ion_s, R_i, R_s, f, g, period_0d, reaction, rhs_0d
from colontwin.ep.solver import (
                                   CG_PETSC_OPTIONS,
                                   DEFAULT_PETSC_OPTIONS,
                                   FIELDS,
                                   LU_PETSC_OPTIONS,
                                   SCHEMES,
                                   EPSolver,
                                   check_dt,
                                   max_stable_dt,
)
from colontwin.ep.warmup import default_cache_dir, entrained_state, state_key

__all__ = ["EPSolver", "FIELDS", "SCHEMES", "check_dt",
           "DEFAULT_PETSC_OPTIONS", "LU_PETSC_OPTIONS", "CG_PETSC_OPTIONS", "default_cache_dir",
           "max_stable_dt", "entrained_state", "state_key", "eps_i", "eps_i_nodes", "f", "g", "F_s", "F_i", "R_s", "R_i",
           "I_ion_s", "I_ion_i", "reaction", "rhs_0d", "period_0d", "upstroke_times", "instantaneous_frequency", "lock_time",
           "conduction_velocity", "study_domain_2d", "CVRun", "cv_run"]
