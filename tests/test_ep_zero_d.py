"""Single-cell (0-D) limits of the EP model, through the FE solver and against an independent scipy integration.

A spatially uniform state stays uniform under no-flux diffusion, so on any mesh the FE solver reduces to its reaction
integrator on the ODEs (explicit Euler over dt for 'paper', RK4 over dt/2 twice for 'strang'). The reference
right-hand side below is written out again from the paper's eqs. 5-6 (with the documented corrections) rather than
taken from colontwin.ep.reaction, so it checks the reaction code too.
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401

import dolfinx
import numpy as np
import pytest
from mpi4py import MPI
from scipy.integrate import solve_ivp

from colontwin.ep import EPSolver, period_0d, upstroke_times
from colontwin.parameters import resolve

P = resolve("ep").values


def _paper_rhs(t, y, eps_i, coupled):
    u_s, v_s, u_i, v_i = y
    c = 1.0 if coupled else 0.0
    du_s = 10 * u_s * (u_s - 0.06) * (1 - u_s) - v_s + c * 0.3 * (u_i - u_s)    # k_s, a_s, D_si (pulls u_s to u_i)
    dv_s = 0.15 * (8 * (u_s - 0.0) - v_s)                                         # eps_s, lambda_s, beta_s
    du_i = 7 * u_i * (u_i - 0.5) * (1 - u_i) - v_i + c * 0.3 * (u_s - u_i)       # k_i, a_i, D_is (pulls u_i to u_s)
    dv_i = eps_i * (8 * (u_i - 0.5) - v_i)                                        # lambda_i, beta_i
    return [du_s, dv_s, du_i, dv_i]


def _scipy_period(eps_i, coupled, t_end=600.0):
    sol = solve_ivp(_paper_rhs, (0, t_end), [0, 0, 0, 0], args=(eps_i, coupled), method="DOP853", rtol=1e-10,
                    atol=1e-12, dense_output=True)
    t = np.linspace(t_end / 2, t_end, 30001)
    return float(np.mean(np.diff(upstroke_times(t, sol.sol(t)[2]))))


def _uniform_solver(overrides, eps):
    mesh = dolfinx.mesh.create_unit_interval(MPI.COMM_WORLD, 2)
    return EPSolver(mesh, {"eps_i_proximal": eps, "eps_i_distal": eps, **overrides})


def _fe_trace(solver, t_end, fields=("u_s", "u_i")):
    n = int(round(t_end / solver.dt))
    out = np.empty((n + 1, len(fields)))
    out[0] = [getattr(solver, f).x.array[0] for f in fields]
    for k in range(n):
        solver.step()
        out[k + 1] = [getattr(solver, f).x.array[0] for f in fields]
    return np.arange(n + 1) * solver.dt, out


@pytest.mark.parametrize("coupled", [False, True])
def test_icc_period_matches_scipy(coupled):
    """ICC alone (and the coupled node) oscillates; period through the solver within 1 % of solve_ivp."""
    eps = P["eps_i_proximal"]
    over = {"dt": 0.05} if coupled else {"dt": 0.05, "D_si": 0.0, "D_is": 0.0}
    s = _uniform_solver(over, eps)
    t, tr = _fe_trace(s, 600.0)
    s.close()
    assert np.ptp(tr[t > 300, 1]) > 1.0  # sustained: u_i oscillates between about -0.07 and 1.07
    ups = upstroke_times(t[t > 300], tr[t > 300, 1])
    T_fe = np.mean(np.diff(ups))
    T_ref = _scipy_period(eps, coupled)
    assert abs(T_fe / T_ref - 1) < 0.01, (T_fe, T_ref)
    # the package's own 0-D helper agrees with the hand-written reference
    assert abs(period_0d(P, eps, "both" if coupled else "icc", t_end=600.0) / T_ref - 1) < 1e-3


@pytest.mark.parametrize("scheme, dt, tol", [("strang", 0.1, 1e-3), ("strang", 0.2, 1e-3), ("paper", 0.1, 0.015)])
def test_default_dt_period_error(scheme, dt, tol):
    """The coupled node's period against solve_ivp (rtol 1e-10): within 0.1 % with the default 'strang' at dt = 0.1
    and 0.2 s (measured -0.0002 %, +0.0011 %), 1.5 % with 'paper' at dt = 0.1 s (first order: measured +1.16 %)."""
    eps = P["eps_i_proximal"]
    s = _uniform_solver({"scheme": scheme, "dt": dt}, eps)
    t, tr = _fe_trace(s, 600.0)
    s.close()
    T_fe = np.mean(np.diff(upstroke_times(t[t > 300], tr[t > 300, 1])))
    err = abs(T_fe / _scipy_period(eps, True) - 1)
    assert err < tol
    if scheme == "paper":
        assert err > 0.5 * tol  # first order: the paper's error is real, not a loose bound


def test_intrinsic_frequencies_of_defaults():
    """eps_i defaults give colonic slow-wave frequencies: coupled node 6.05 cpm at z = 0, 5.40 cpm at z = L."""
    f0 = 60 / _scipy_period(P["eps_i_proximal"], True)
    fL = 60 / _scipy_period(P["eps_i_distal"], True)
    assert 5.9 < f0 < 6.2 and 5.3 < fL < 5.5 and fL < f0


def test_smc_alone_rests_and_is_excitable():
    s = _uniform_solver({"D_si": 0.0, "D_is": 0.0}, P["eps_i_proximal"])
    # rest: (0, 0) is a fixed point of the SMC equations
    t, tr = _fe_trace(s, 50.0, ("u_s", "v_s"))
    assert np.max(np.abs(tr)) == 0.0
    # sub-threshold (u_s < a_s) perturbation decays monotonically back to rest
    s.u_s.x.array[:] = 0.05
    t, tr = _fe_trace(s, 50.0, ("u_s", "v_s"))
    assert tr[:, 0].max() <= 0.05 and abs(tr[-1, 0]) < 1e-3
    # just below the kick threshold (between 0.12 and 0.15 for Table 1): a graded response, no action potential
    s.reset()
    s.u_s.x.array[:] = 0.12
    t, tr = _fe_trace(s, 50.0, ("u_s", "v_s"))
    assert tr[:, 0].max() < 0.2
    # supra-threshold: one action potential (peak > 0.8), hyperpolarised recovery, then back to rest
    s.reset()
    s.u_s.x.array[:] = 0.2
    t, tr = _fe_trace(s, 150.0, ("u_s", "v_s"))
    s.close()
    assert tr[:, 0].max() > 0.8
    assert upstroke_times(t, tr[:, 0]).size == 1
    assert tr[:, 0].min() < -0.1
    assert np.max(np.abs(tr[t > 120])) < 2e-2


def test_lock_time_of_a_converging_frequency_trace():
    from colontwin.ep import lock_time

    tf = np.arange(10.0, 200.0, 10.0)
    locked = (tf, np.full(tf.size, 6.0))
    converging = (tf, 6.0 * (1.0 + 0.2 * np.exp(-tf / 30.0)))  # within 1 % once 0.2 e^{-t/30} <= 0.01
    t_expected = tf[np.flatnonzero(0.2 * np.exp(-tf / 30.0) > 0.01)[-1] + 1]
    assert lock_time([locked, converging], 6.0) == t_expected == 90.0  # 30 ln 20 = 89.9 s
    assert lock_time([locked], 6.0) == 0.0
    assert lock_time([(tf, np.r_[np.full(tf.size - 1, 6.0), 7.0])], 6.0) == np.inf  # off at its last upstroke
