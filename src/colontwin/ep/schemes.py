"""The EP time schemes (``[ep] scheme``): the theta of their diffusion step, their reaction integrator and its
explicit stability limit dt*, the guard :func:`check_dt` (the solver's, and the scene validation's before anything
is built). The steps themselves are :class:`colontwin.ep.solver.EPSolver`'s; the schemes are described there and in
docs/model/ep.md. Units: dt in s, rates in 1/s.
"""

from __future__ import annotations

from typing import Any

from colontwin.parameters import resolve

#: the time schemes and the theta of their diffusion step
SCHEMES = {"strang": 0.5, "paper": 1.0}

#: what each scheme integrates with, in the warm-up cache key (a change of integrator is a new trajectory)
SCHEME_REVISION = {"strang": "rk4-cn-rk4", "paper": "euler-ie"}

#: the real-axis stability boundary of the classical RK4 method: |R(z)| <= 1 on [-2.7853, 0]
RK4_REAL_STABILITY = 2.785293563405282
#: the reaction sub-step of each scheme as a multiple of dt, and the stability interval [-R, 0] of its explicit
#: integrator on the real axis (explicit Euler: R = 2; RK4: 2.7853)
_REACTION_STEP = {"paper": (1.0, 2.0), "strang": (0.5, RK4_REAL_STABILITY)}


def max_stable_dt(params: Any = None, reaction_factor: float = 1.0) -> float:
    """Largest dt (s) for which the explicit reaction of the params' ``scheme`` is linearly stable.

    The stiffest eigenvalue the trajectories meet is on the SMC plateau near u_s = 1: d/du_s [f(u_s) + F_s] =
    -k_s (1 - a_s) - alpha_s D_si (and likewise for the ICC layer, which is less stiff with Table 1). Explicit Euler
    ('paper', over dt) is stable for h |lambda| <= 2 and RK4 ('strang', over dt/2) for h |lambda| <= 2.7853, so
    dt* = 2 / |lambda| ('paper', 0.2062 s with Table 1) and 5.5706 / |lambda| ('strang', 0.5743 s); the diffusion steps
    (implicit Euler, Crank-Nicolson) are unconditionally stable. ``reaction_factor`` scales the reaction (a patch
    factor > 1 makes it stiffer). Measured against runs in docs/benchmarks/ep.md.
    """
    p = resolve("ep", _as_dict(params)).values
    lam_s = p["k_s"] * (1.0 - p["a_s"]) + abs(p["alpha_s"]) * p["D_si"]
    lam_i = p["k_i"] * (1.0 - p["a_i"]) + abs(p["alpha_i"]) * p["D_is"]
    lam = max(lam_s, lam_i, p["eps_s"], p["eps_i_proximal"], p["eps_i_distal"]) * max(reaction_factor, 1e-300)
    fraction, radius = _REACTION_STEP[p["scheme"]]
    return radius / lam / fraction


def check_dt(params: Any = None, reaction_factor: float = 1.0) -> float:
    """The limit :func:`max_stable_dt` (s); ValueError naming it when the EP ``dt`` of ``params`` exceeds it (the
    solver's guard, also checked by the scene validation before anything is built)."""
    ep = resolve("ep", _as_dict(params))
    dt = float(ep.dt)
    dt_max = max_stable_dt(params, max(reaction_factor, 1.0))
    if dt > dt_max:
        patch = f", reaction_patch_factor {reaction_factor:g}" if reaction_factor > 1.0 else ""
        bound = "2 / (k_s (1 - a_s) + D_si)" if ep.values["scheme"] == "paper" else "5.571 / (k_s (1 - a_s) + D_si)"
        raise ValueError(f"EP dt = {dt:g} s exceeds the explicit-reaction stability limit {dt_max:.4g} s of scheme "
                         f"{ep.values['scheme']!r} ({bound} for these parameters{patch}); choose dt <= {dt_max:.4g} s")
    return dt_max


def _as_dict(params: Any) -> dict:
    if params is None:
        return {}
    if hasattr(params, "as_dict"):
        return params.as_dict()
    return dict(params)
