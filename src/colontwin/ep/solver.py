"""Finite-element solver of the two-layer SMC/ICC model (P1), with two time schemes (EP parameter ``scheme``).

``strang`` (the default, second order): Strang splitting of the node-wise reaction and the diffusion,

    y <- RK4(y; t^n, dt/2)                                     (reaction, classical Runge-Kutta, node-wise)
    (M + dt/2 K_x) u_x <- (M - dt/2 K_x) u_x,   x = s, i       (diffusion, Crank-Nicolson)
    y <- RK4(y; t^n + dt/2, dt/2)

with y = (u_s, v_s, u_i, v_i) and the reaction rates r [I_ion^s, R_s, I_ion^i, R_i] + S(t). Each sub-step is second
order (the reaction fourth), so the splitting is (Strang 1968; the scheme family of openCARP and Chaste,
docs/model/ep.md). RK4 rather than a second-order reaction step: measured on the tube, the reaction's upstroke
error dominates the splitting error (Heun: transit +2.7 % at dt = 0.1 s; RK4: -0.05 %), for two more reaction
evaluations per half-step.

``paper`` (first order): eq. 18 as printed, implicit Euler diffusion and explicit Euler reaction at t^n,

    (M + dt K_s) u_s^{n+1} = M (u_s^n + dt [r I_ion^s(u_s^n, v_s^n, u_i^n) + S_s(t^n)])
    (M + dt K_i) u_i^{n+1} = M (u_i^n + dt [r I_ion^i(u_s^n, u_i^n, v_i^n) + S_i(t^n)])
    v_s^{n+1} = v_s^n + dt r R_s(u_s^n, v_s^n),   v_i^{n+1} = v_i^n + dt r R_i(u_i^n, v_i^n)      (node-wise)

M is the mass matrix (consistent, or lumped with ``mass_lumping``), K_x the stiffness matrix of D_x (cm^2/s; times
``D_patch_factor`` in the patch cells), r the nodal reaction factor (``reaction_patch_factor`` in the patch), and S
an optional source (the paper's I_stim). No-flux boundaries are natural. Both system matrices are constant
(:mod:`colontwin.ep.forms`): assembled and factorised once, a step is node-wise updates, one or two matrix-vector
products and one solve per layer. Either scheme is one-step: the state is the four fields and the clock.

Units: length cm, time s, D_s, D_i in cm^2/s, rates 1/s, potentials dimensionless.
"""

from __future__ import annotations

import json
import os
from typing import Any, Callable, Mapping

import dolfinx_solver  # noqa: F401  (must precede dolfinx/petsc4py)

import dolfinx
import numpy as np
import ufl

from colontwin.ep.excitability import eps_i_nodes
from colontwin.ep.forms import CG_PETSC_OPTIONS, DEFAULT_PETSC_OPTIONS, LU_PETSC_OPTIONS, Diffusion
from colontwin.ep.reaction import reaction as _reaction
from colontwin.ep.schemes import SCHEMES, _as_dict, check_dt, max_stable_dt
from colontwin.mpi import global_max, global_min
from colontwin.parameters import resolve

__all__ = ["EPSolver", "FIELDS", "SCHEMES", "max_stable_dt", "check_dt", "DEFAULT_PETSC_OPTIONS",
           "LU_PETSC_OPTIONS", "CG_PETSC_OPTIONS"]

FIELDS = ("u_s", "v_s", "u_i", "v_i")


class EPSolver:
    """Two-layer SMC/ICC slow-wave solver on any DOLFINx mesh (P1), see the module docstring for the scheme.

    Parameters
    ----------
    mesh: dolfinx mesh (1-D, 2-D or 3-D), coordinates in cm.
    params: EP overrides (``colontwin.parameters.EP``); Table 1 defaults otherwise.
    length: axial length L (cm) of eps_i(z); default: the mesh extent along ``axis``.
    patch_cells: local indices of the patch cells (D and reaction factors apply there when ``patch_enabled``).
    petsc_options: options of both diffusion KSPs (default :data:`DEFAULT_PETSC_OPTIONS`).
    axis: index of the axial coordinate z (default 2 for 3-D geometry, else 0); z is measured from the mesh minimum.
    z_offset: the tube coordinate (cm) of the mesh's minimum z: a mesh of a segment of a longer tube (a window)
        reads eps_i(z + z_offset) of the tube of ``length`` (which must then be given).
    source: optional ``source(t) -> {field: nodal array or float}`` added to the reaction term of that field at
        t^n (the paper's I_stim; also the manufactured-solution source). Not multiplied by the patch factor.
    cache_dir: where :meth:`warm_up` looks for / stores the entrained state (default :func:`colontwin.ep.warmup.default_cache_dir`).
    allow_unstable_dt: skip the dt <= :func:`max_stable_dt` check (stability studies only).
    """

    def __init__(self, mesh, params: Mapping | None = None, *, length: float | None = None,
                 patch_cells: np.ndarray | None = None, patch_enabled: bool = True,
                 petsc_options: dict | None = None, axis: int | None = None,
                 source: Callable[[float], Mapping[str, Any]] | None = None,
                 cache_dir: str | os.PathLike | None = None, allow_unstable_dt: bool = False,
                 z_offset: float = 0.0):
        self.params = resolve("ep", _as_dict(params))
        p = self.params.values
        self.dt = float(p["dt"])
        self.mesh = mesh
        self.comm = mesh.comm
        self.source = source
        self.mechano_electric_feedback = bool(p["mechano_electric_feedback"])
        self.mass_lumping = bool(p["mass_lumping"])
        self.scheme = str(p["scheme"])

        # --- node data ------------------------------------------------------------------------------------------
        self.V = dolfinx.fem.functionspace(mesh, ("Lagrange", 1))
        imap = self.V.dofmap.index_map
        self.n_nodes = imap.size_local
        self._n_all = imap.size_local + imap.num_ghosts
        for name in FIELDS:
            setattr(self, name, dolfinx.fem.Function(self.V, name=name))
        self.axis = (2 if mesh.geometry.dim == 3 else 0) if axis is None else int(axis)
        z = self.V.tabulate_dof_coordinates()[:, self.axis]
        z0, z1 = global_min(self.comm, z), global_max(self.comm, z)
        if z_offset != 0.0 and length is None:
            raise ValueError("EPSolver: a z_offset needs the tube's length")
        self.length = float(length) if length is not None else z1 - z0
        self.z = z - z0 + float(z_offset)
        self.eps_i = eps_i_nodes(p, self.z, self.length)

        # --- patch: DG0 indicator, diffusion factor per cell, reaction factor per node ---------------------------
        Q = dolfinx.fem.functionspace(mesh, ("DG", 0))
        self.patch_indicator = dolfinx.fem.Function(Q, name="patch")
        cells = np.asarray(patch_cells if (patch_enabled and patch_cells is not None) else [], dtype=np.int32)
        self.patch_indicator.x.array[cells] = 1.0
        self.patch_indicator.x.scatter_forward()
        self.D_factor = dolfinx.fem.Function(Q, name="D_factor")
        self.D_factor.x.array[:] = np.where(self.patch_indicator.x.array > 0.5, p["D_patch_factor"], 1.0)
        w = ufl.TestFunction(self.V)
        dx2 = ufl.dx(domain=mesh, metadata={"quadrature_degree": 2})
        vol = dolfinx.fem.assemble_vector(dolfinx.fem.form(w * dx2))
        vol.scatter_reverse(dolfinx.la.InsertMode.add)
        vol.scatter_forward()
        frac = dolfinx.fem.assemble_vector(dolfinx.fem.form(self.patch_indicator * w * dx2))
        frac.scatter_reverse(dolfinx.la.InsertMode.add)
        frac.scatter_forward()
        #: fraction of the node's lumped mass inside the patch (lumped L2 projection of the cell indicator)
        self.patch_fraction = frac.array / vol.array
        self.reaction_factor = p["reaction_patch_factor"] * self.patch_fraction + (1.0 - self.patch_fraction)
        self._r = None if np.all(self.reaction_factor == 1.0) else self.reaction_factor

        r_max = global_max(self.comm, self.reaction_factor if self._n_all else [1.0])
        self.dt_max = max_stable_dt(self.params, max(r_max, 1.0)) if allow_unstable_dt else check_dt(self.params, r_max)

        # --- the diffusion (M + theta dt K), assembled and factorised once: colontwin.ep.forms ----------------------
        self.diffusion = Diffusion(self.V, {"s": p["D_s"], "i": p["D_i"]}, self.D_factor, self.dt,
                                   theta=SCHEMES[self.scheme], mass_lumping=self.mass_lumping,
                                   feedback=self.mechano_electric_feedback, petsc_options=petsc_options)
        self.displacement = self.diffusion.displacement
        self.petsc_options = self.diffusion.petsc_options
        #: accumulated wall time of the KSP solves, their number and total iterations (benchmarks)
        self.stats = self.diffusion.stats
        self._w = {k: dolfinx.fem.Function(self.V) for k in ("s", "i")}
        self._t0 = 0.0
        self._n = 0
        self.t = 0.0
        self._fingerprint = None
        self.cache_dir = cache_dir

    # ------------------------------------------------------------------------------------------------------------
    @classmethod
    def from_geometry(cls, geometry, params: Mapping | None = None, *, patch_enabled: bool = True,
                      **kw) -> "EPSolver":
        """Solver on a :class:`colontwin.geometry.ColonGeometry` (length from the geometry, patch from its tags)."""
        from colontwin.geometry import patch_cells

        cells = patch_cells(geometry) if patch_enabled else None
        return cls(geometry.mesh, params, length=geometry.length, patch_cells=cells, patch_enabled=patch_enabled,
                   **kw)

    # ------------------------------------------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one dt with the solver's ``scheme`` (module docstring)."""
        if self.scheme == "paper":
            self._step_imex_euler()
        else:
            self._step_strang()
        self._n += 1
        self.t = self._t0 + self._n * self.dt

    def _rates(self, t: float, u_s, v_s, u_i, v_i):
        """The four reaction rates (1/s) at the nodal state, times the patch factor r, plus the source at t."""
        rates = _reaction(u_s, v_s, u_i, v_i, self.params.values, self.eps_i)
        if self._r is not None:
            for term in rates:
                term *= self._r
        if self.source is not None:
            src = self.source(t)
            for name, term in zip(FIELDS, rates):
                if name in src:
                    term += src[name]
        return rates

    def _step_imex_euler(self) -> None:
        """'paper' (eq. 18): explicit Euler reaction at t^n, implicit Euler diffusion."""
        dt = self.dt
        u_s, v_s, u_i, v_i = (getattr(self, n).x.array for n in FIELDS)
        I_s, R_s, I_i, R_i = self._rates(self.t, u_s, v_s, u_i, v_i)
        w_s, w_i = self._w["s"].x.array, self._w["i"].x.array
        np.multiply(I_s, dt, out=w_s)
        w_s += u_s
        np.multiply(I_i, dt, out=w_i)
        w_i += u_i
        v_s += dt * R_s
        v_i += dt * R_i
        self.diffusion.step("s", self._w["s"], self.u_s)
        self.diffusion.step("i", self._w["i"], self.u_i)

    def _react(self, t: float, h: float) -> None:
        """The classical fourth-order Runge-Kutta method on the node-wise reaction ODEs from t over h, in place."""
        y = [getattr(self, n).x.array for n in FIELDS]
        y0 = [a.copy() for a in y]
        k = self._rates(t, *y0)
        acc = [q.copy() for q in k]
        for c, w in ((0.5, 2.0), (0.5, 2.0), (1.0, 1.0)):
            k = self._rates(t + c * h, *(a + (c * h) * q for a, q in zip(y0, k)))
            for s_, q in zip(acc, k):
                s_ += w * q
        for a, a0, s_ in zip(y, y0, acc):
            np.multiply(s_, h / 6.0, out=a)
            a += a0

    def _step_strang(self) -> None:
        """'strang': reaction (RK4) over dt/2, Crank-Nicolson diffusion over dt, reaction over dt/2 (second order)."""
        h = 0.5 * self.dt
        self._react(self.t, h)
        self.diffusion.step("s", self.u_s, self.u_s)
        self.diffusion.step("i", self.u_i, self.u_i)
        self._react(self.t + h, h)

    def advance(self, t_end: float) -> int:
        """Step until ``t_end`` (s), which must be t + k dt up to round-off; returns the number of steps k."""
        k_real = (float(t_end) - self.t) / self.dt
        k = int(round(k_real))
        if k < 0 or abs(k_real - k) > 1e-6:
            raise ValueError(f"advance: t_end - t = {t_end - self.t} s is not a non-negative multiple of "
                             f"dt = {self.dt} s (t = {self.t} s)")
        for _ in range(k):
            self.step()
        return k

    def set_displacement(self, u_nodes: np.ndarray) -> None:
        """Displacement (n_nodes, 3) cm at the P1 nodes; used only with ``mechano_electric_feedback``.

        With the feedback off this returns without reading ``u_nodes``. With it on, the diffusion matrices
        (M + dt D J C^-1 stiffness) are re-assembled and re-factorised once here, never inside :meth:`step`.
        ValueError (the solver unchanged) for NaN/inf values or a displacement that inverts a cell (det F <= 0 at a
        cell midpoint: J C^-1 would be a negative diffusivity).
        """
        if not self.mechano_electric_feedback:
            return
        gdim = self.mesh.geometry.dim
        arr = np.asarray(u_nodes, dtype=float).reshape(-1, np.shape(u_nodes)[-1])[:, :gdim]
        if not np.all(np.isfinite(arr)):
            bad = int(np.count_nonzero(~np.all(np.isfinite(arr), axis=1)))
            raise ValueError(f"displacement contains NaN or infinite values (at {bad} of {arr.shape[0]} nodes)")
        self.diffusion.set_displacement(arr)

    def sample(self, sampler) -> dict[str, np.ndarray]:
        """u_s and u_i at the points of a :class:`colontwin.sampling.PointSampler` built on :attr:`V`."""
        return {"u_s": sampler(self.u_s), "u_i": sampler(self.u_i)}

    def warm_up(self, duration: float, use_cache: bool = True) -> None:
        """Replace the state by the one reached after ``duration`` s of EP alone from rest (cached on disk).

        This is the paper's entrainment run (Appendix A: 550 s) before the coupling; afterwards t = ``duration``.
        The state is read from / written to :attr:`cache_dir` (default :func:`colontwin.ep.warmup.default_cache_dir`), keyed by mesh,
        patch, parameters and ``duration`` (see :mod:`colontwin.ep.warmup`). With a ``source`` the warm-up is run
        without the cache.
        """
        from colontwin.ep.warmup import entrained_state

        if self.source is not None:
            self.reset()
            self.advance(duration)
            return
        self.set_state(entrained_state(self, duration, cache_dir=self.cache_dir, use_cache=use_cache))

    # --- state ----------------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Rest state: all four fields zero, t = 0 (the paper's start: every point then oscillates on its own)."""
        for name in FIELDS:
            getattr(self, name).x.array[:] = 0.0
        self._t0, self._n, self.t = 0.0, 0, 0.0

    def get_state(self) -> dict:
        """Copies of the owned nodal values of u_s, v_s, u_i, v_i and the clock (t, n_steps, t0), for restart."""
        state = {name: getattr(self, name).x.array[: self.n_nodes].copy() for name in FIELDS}
        state.update(t=float(self.t), n_steps=int(self._n), t0=float(self._t0))
        return state

    def set_state(self, state: Mapping) -> None:
        """Restore a :meth:`get_state` dict (fields of length n_nodes; the clock if present)."""
        for name in FIELDS:
            arr = np.asarray(state[name], dtype=float)
            if arr.shape != (self.n_nodes,):
                raise ValueError(f"state field {name} has shape {arr.shape}, expected ({self.n_nodes},)")
            f = getattr(self, name)
            f.x.array[: self.n_nodes] = arr
            f.x.scatter_forward()
        if "t" in state:
            t_saved = float(state["t"])
            self._t0 = float(state.get("t0", t_saved))
            self._n = int(state.get("n_steps", 0))
            self.t = self._t0 + self._n * self.dt
            if abs(self.t - t_saved) > 1e-9 * max(1.0, abs(t_saved)):  # saved with another dt: restart the count
                self._t0, self._n, self.t = t_saved, 0, t_saved

    def fingerprint(self) -> str:
        """Digest of the mesh (node coordinates, cells) and the patch factors, in the mesh's input node order: it
        identifies where a state belongs and is the same on any number of ranks (collective)."""
        if self._fingerprint is None:
            from colontwin.ep.warmup import fingerprint

            self._fingerprint = fingerprint(self)
        return self._fingerprint

    def save(self, path: str | os.PathLike) -> None:
        """Write the state (fields in the input node order, clock, parameters, mesh fingerprint) to an ``.npz``
        file (collective: rank 0 writes; the file serves any number of ranks)."""
        from colontwin.ep.warmup import global_state
        from colontwin.mpi import root_first

        state = global_state(self)
        meta = {"n_nodes": int(state["u_s"].size), "fingerprint": self.fingerprint(),
                "params": self.params.as_dict(), "order": "input"}
        root_first(self.comm, lambda: np.savez(path, **state, meta=json.dumps(meta)))

    @staticmethod
    def read_state(path: str | os.PathLike) -> dict:
        """The state dict stored by :meth:`save` (global fields in the input node order, plus ``meta``)."""
        with np.load(path, allow_pickle=False) as d:
            state = {name: d[name].copy() for name in FIELDS}
            state.update(t=float(d["t"]), n_steps=int(d["n_steps"]), t0=float(d["t0"]),
                         meta=json.loads(str(d["meta"])))
        return state

    def load(self, path: str | os.PathLike) -> None:
        """Restore the state written by :meth:`save`; the mesh (fingerprint) must be the same."""
        from colontwin.ep.warmup import set_global_state

        state = self.read_state(path)
        if state["meta"]["fingerprint"] != self.fingerprint():
            raise ValueError(f"{path}: state belongs to another mesh/patch (fingerprint "
                             f"{state['meta']['fingerprint']} != {self.fingerprint()})")
        set_global_state(self, state)

    # ------------------------------------------------------------------------------------------------------------
    def close(self) -> None:
        """Destroy the PETSc objects (KSPs, matrices, vectors) explicitly."""
        self.diffusion.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
