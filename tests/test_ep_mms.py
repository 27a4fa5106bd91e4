"""Manufactured solutions for the EP solver: L2 error order ~2 in h (P1), ~1 in dt ('paper', IMEX Euler) and ~2
in dt ('strang': RK4 reaction half-steps around a Crank-Nicolson diffusion step).

Exact fields (all four, with the coupling, eps_i(z) and the cubic reactions active) on the unit square/interval:
    u_s = 0.4 + 0.3 phi e^{-t},  v_s = 0.1 + 0.2 phi sin t,  u_i = 0.5 + 0.3 phi cos t,  v_i = 0.2 phi e^{-t/2},
phi = prod_k cos(pi x_k), which satisfies the no-flux condition. The source is passed to the solver through its
``source`` hook (the paper's I_stim slot) and evaluated at t^n like the reaction.

* space: the source is made consistent with the time discretisation (difference quotient over the step, diffusion at
  t^{n+1}, reaction at t^n), so the remaining error is the spatial one only;
* space: scheme 'paper' (the consistent source is written for its steps);
* time: the plain source S(t) on a fine 1-D mesh (spatial error ~1e-6), evaluated where each scheme evaluates the
  reaction (t^n for 'paper'; the RK4 stages for 'strang'), so the error is the scheme's temporal error.
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401

import dolfinx
import numpy as np
import pytest
import ufl
from mpi4py import MPI

from colontwin.ep import EPSolver
from colontwin.ep.excitability import eps_i as eps_i_fn
from colontwin.ep.reaction import reaction
from colontwin.parameters import resolve

P = resolve("ep").values


def _exact(x, t, mod=np):
    """The four exact fields at points x (gdim, n) or UFL coordinates, time t."""
    phi = 1.0
    for k in range(len(x)):
        phi = phi * mod.cos(mod.pi * x[k])
    e = mod.exp
    return (0.4 + 0.3 * phi * e(-t), 0.1 + 0.2 * phi * mod.sin(t), 0.5 + 0.3 * phi * mod.cos(t),
            0.2 * phi * e(-0.5 * t))


def _dt_exact(x, t):
    phi = np.prod([np.cos(np.pi * xk) for xk in x], axis=0)
    return (-0.3 * phi * np.exp(-t), 0.2 * phi * np.cos(t), -0.3 * phi * np.sin(t), -0.1 * phi * np.exp(-0.5 * t))


def _lap_factor(dim):
    return -dim * np.pi ** 2  # Laplacian of phi = -dim pi^2 phi


def _source(solver, consistent: bool):
    x = solver.V.tabulate_dof_coordinates().T[: solver.mesh.geometry.dim]
    dim = len(x)
    z = solver.V.tabulate_dof_coordinates()[:, solver.axis]  # the axial coordinate of eps_i(z): x (1-D, 2-D), z (3-D)
    eps = eps_i_fn(z, P["eps_i_proximal"], P["eps_i_distal"], 1.0)
    dt = solver.dt

    def source(t):
        ex = _exact(x, t)
        rx = reaction(*ex, P, eps)
        if consistent:
            ex1 = _exact(x, t + dt)
            dudt = [(a - b) / dt for a, b in zip(ex1, ex)]
            lap = [(ex1[0] - 0.4) * _lap_factor(dim), (ex1[2] - 0.5) * _lap_factor(dim)]
        else:
            dudt = _dt_exact(x, t)
            lap = [(ex[0] - 0.4) * _lap_factor(dim), (ex[2] - 0.5) * _lap_factor(dim)]
        return {"u_s": dudt[0] - P["D_s"] * lap[0] - rx[0], "v_s": dudt[1] - rx[1],
                "u_i": dudt[2] - P["D_i"] * lap[1] - rx[2], "v_i": dudt[3] - rx[3]}

    return source


def _run(mesh, dt, t_end, consistent, lumped=False, scheme="paper"):
    s = EPSolver(mesh, {"dt": dt, "mass_lumping": lumped, "scheme": scheme}, length=1.0)
    s.source = _source(s, consistent)
    x = s.V.tabulate_dof_coordinates().T[: mesh.geometry.dim]
    for name, val in zip(("u_s", "v_s", "u_i", "v_i"), _exact(x, 0.0)):
        getattr(s, name).x.array[:] = val
    s.advance(t_end)
    X = ufl.SpatialCoordinate(mesh)
    tc = dolfinx.fem.Constant(mesh, float(s.t))
    ex = _exact([X[k] for k in range(mesh.geometry.dim)], tc, ufl)
    dx = ufl.dx(metadata={"quadrature_degree": 6})
    err = {}
    for name, e in zip(("u_s", "u_i", "v_i"), (ex[0], ex[2], ex[3])):
        val = dolfinx.fem.assemble_scalar(dolfinx.fem.form((getattr(s, name) - e) ** 2 * dx))
        err[name] = float(np.sqrt(mesh.comm.allreduce(val)))
    s.close()
    return err


def _orders(errs, ratio=2.0):
    return [np.log(a / b) / np.log(ratio) for a, b in zip(errs[:-1], errs[1:])]


@pytest.mark.parametrize("lumped", [False, True])
def test_space_order_2d(lumped):
    Ns = [8, 16, 32]
    errs = [_run(dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, n, n), 0.02, 0.4, True, lumped) for n in Ns]
    for name in ("u_s", "u_i", "v_i"):
        orders = _orders([e[name] for e in errs])
        assert all(1.8 < o < 2.3 for o in orders), (name, orders, errs)


def test_space_order_3d():
    Ns = [4, 8, 16]
    errs = [_run(dolfinx.mesh.create_unit_cube(MPI.COMM_WORLD, n, n, n), 0.05, 0.2, True) for n in Ns]
    for name in ("u_s", "u_i", "v_i"):
        orders = _orders([e[name] for e in errs])
        assert orders[-1] > 1.85 and orders[0] > 1.6, (name, orders, errs)


def test_time_order_1d_paper():
    mesh = dolfinx.mesh.create_unit_interval(MPI.COMM_WORLD, 400)
    dts = [0.04, 0.02, 0.01, 0.005]
    errs = [_run(mesh, dt, 1.0, False) for dt in dts]
    for name in ("u_s", "u_i", "v_i"):
        orders = _orders([e[name] for e in errs])
        assert all(0.88 < o < 1.1 for o in orders), (name, orders, errs)
        assert orders[-1] > 0.95, (name, orders)


def test_time_order_1d_strang():
    mesh = dolfinx.mesh.create_unit_interval(MPI.COMM_WORLD, 1600)
    dts = [0.2, 0.1, 0.05, 0.025]
    errs = [_run(mesh, dt, 1.0, False, scheme="strang") for dt in dts]
    for name in ("u_s", "u_i", "v_i"):
        orders = _orders([e[name] for e in errs])
        assert all(1.9 < o < 2.2 for o in orders), (name, orders, errs)
