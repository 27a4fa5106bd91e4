"""Coupled re-solve speed: the warm mechanics re-solve of Algorithm 1 on the quick preset, run time vs error.

    .venv/bin/python benchmarks/mech_resolve.py [--steps 10] [--no-write]

A travelling activation wave u_s(z, t) = (tanh((d + w/2)/l) - tanh((d - w/2)/l))/2, d = z - z0 - c t (peak ~1,
u_s > V_th = 0.5 over a band w = 3 cm, edge width l = 0.5 cm, c = 1 cm/s, z0 = 20 cm, reaching the patch at
z = 25 cm), sampled every H = 0.4 s. All variants run in one process on one solver (P2/P1, quick preset, patch
present), each starting from the same converged state at t = 0 with the LU factorisation of that state (as in a
coupled run after its first step), so their times are comparable as ratios. The reference is full Newton
converged to ||R|| < 1e-11 at every step. Reported per variant: mean wall time per step, Newton iterations,
factorisations (Jacobian assembly + numeric LU) per step, and max over steps and the 36 sensors of
|p_sensor - p_ref| (kPa).

Writes the 'resolve' section of docs/benchmarks/mechanics.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import dolfinx_solver  # noqa: F401

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import write_section  # noqa: E402

from colontwin.fibres import compute_fibres  # noqa: E402
from colontwin.geometry import build_preset  # noqa: E402
from colontwin.manometry import (
    Manometry,  # noqa: E402
    sensor_z,  # noqa: E402
)
from colontwin.mechanics import MechanicsSolver  # noqa: E402

H, C, Z0, W, ELL = 0.4, 1.0, 20.0, 3.0, 0.5
TIGHT = (1e-12, 1e-11)  # (rtol, atol) of the reference
OLD = (1e-9, 1e-10)  # the solver's default tolerances


@dataclass(frozen=True)
class Variant:
    """One re-solve variant: the reuse ``strategy``, the secant ``predictor``, the chord ``ratio``, the (rtol, atol)
    ``tol`` of every solve (kPa cm^2), the re-solve ``resolve_atol`` (None: as every solve), the named solver
    configuration ``solver`` and quadrature degree ``q`` (None: the model's) of the solver object it runs on, and the
    Eisenstat-Walker parameters ``ew`` (SNES.setParamsEW keywords over PETSc's defaults; None: off), further
    mechanics ``params``."""

    strategy: str
    predictor: bool = False
    ratio: float = 0.5
    tol: tuple = OLD
    resolve_atol: float | None = None
    solver: str = "default"
    q: int | None = None
    ew: dict | None = None
    params: dict | None = None  # further MECHANICS parameters of the solver object (e.g. fibre_switch_width)


REFERENCE = Variant("newton", tol=TIGHT)
VARIANTS = {
    "Newton (before)": Variant("newton"),
    "Newton + predictor": Variant("newton", True),
    "Newton atol 1e-6": Variant("newton", tol=(0.0, 1e-6)),
    "chord (modified Newton)": Variant("chord"),
    "chord + predictor": Variant("chord", True),
    "Krylov lagged LU, tight": Variant("krylov"),
    "Krylov lagged LU + predictor": Variant("krylov", True),
    "Krylov lagged LU, re-solve atol 1e-6 (default)": Variant("krylov", resolve_atol=1e-6),
    "Krylov + predictor atol 1e-6": Variant("krylov", True, tol=(0.0, 1e-6)),
    "Krylov, re-solve atol 1e-4": Variant("krylov", resolve_atol=1e-4),
}
DEFAULT_SET = ("Newton (before)", "chord + predictor", "Krylov lagged LU, tight",
               "Krylov lagged LU, re-solve atol 1e-6 (default)", "Krylov, re-solve atol 1e-4")
# PETSc's Eisenstat-Walker defaults (SNESKSPSetParametersEW), set explicitly so that no variant inherits another's
EW_DEFAULTS = {"version": 2, "rtol_0": 0.3, "rtol_max": 0.9, "gamma": 1.0, "alpha": (1 + 5 ** 0.5) / 2,
               "alpha2": (1 + 5 ** 0.5) / 2, "threshold": 0.1}


def wave(z: np.ndarray, t: float) -> np.ndarray:
    d = z - (Z0 + C * t)
    return 0.5 * (np.tanh((d + W / 2) / ELL) - np.tanh((d - W / 2) / ELL))


def configure(s: MechanicsSolver, v: Variant) -> None:
    s.strategy, s.predictor, s.refactor_ratio, s.resolve_atol = v.strategy, v.predictor, v.ratio, v.resolve_atol
    s.petsc_options["snes_rtol"], s.petsc_options["snes_atol"] = v.tol  # applied by the solver at every solve
    s.snes.setUseEW(v.ew is not None)
    if v.ew is not None:
        s.snes.setParamsEW(**{**EW_DEFAULTS, **v.ew})
    s.snes.getKSP().setTolerances(rtol=float(s.petsc_options["ksp_rtol"]))  # EW leaves its last rtol behind


def run(steps: int, names: list[str], variants: dict | None = None):
    """Every variant of ``names`` (keys of ``variants``, default :data:`VARIANTS`) for ``steps`` steps from the same
    converged state; the first carries the reference. One solver object per (configuration, quadrature degree)."""
    variants = VARIANTS if variants is None else variants
    geo = build_preset("quick")
    fib = compute_fibres(geo)
    solvers: dict = {}

    def solver_for(v: Variant):
        key = (v.solver, v.q)
        if key not in solvers:
            sv = MechanicsSolver.from_geometry(geo, fib, {"element": "P2P1", "solver": v.solver}, quadrature_degree=v.q)
            solvers[key] = (sv, Manometry(sv, sensor_z(geo.length), geo.inner_radius, geo.outer_radius))
        return solvers[key]

    s, man = solver_for(variants[names[0]])
    z = s.V_us.tabulate_dof_coordinates()[: s.V_us.dofmap.index_map.size_local, 2]
    ndofs = s.V_u.dofmap.index_map.size_local * 3 + s.Q.dofmap.index_map.size_local
    configure(s, REFERENCE)
    t0 = time.perf_counter()
    r0 = s.solve(wave(z, 0.0))
    print(f"cold solve {time.perf_counter() - t0:.1f} s, {r0.iterations} its, {ndofs} dofs", flush=True)
    start = s.get_state()
    p_ref, rows = None, []
    for name in names:
        v = variants[name]
        s, man = solver_for(v)
        configure(s, v)
        s.set_state(start)
        s.factorize()  # the LU of the start state, as left by the previous step of a coupled run
        ref = p_ref is None
        p_all, times, its, facts, lin, kry = [], [], [], [], [], []
        for k in range(1, steps + 1):
            rep = s.solve(wave(z, k * H))
            times.append(rep.seconds)
            its.append(rep.iterations)
            facts.append(rep.factorizations)
            lin.append(rep.linear_solve_seconds)
            kry.append(rep.krylov_iterations)
            p_all.append(man.measure()["p_sensor"])
            if ref:  # the reference: converge this state further (untimed), continue from it
                configure(s, REFERENCE)
                s._history.clear()  # a plain re-solve at the same inputs
                s.solve(wave(z, k * H))
                configure(s, v)
                p_ref = (p_ref or []) + [man.measure()["p_sensor"]]
                s._history.clear()
            print(f"  {name} step {k}: {rep.seconds:.2f} s, {rep.iterations} its, {rep.factorizations} LU, "
                  f"{rep.krylov_iterations} gmres, pred {rep.predicted}", flush=True)
        err = float(np.max(np.abs(np.array(p_all) - np.array(p_ref))))
        rows.append({"name": name, "time": np.mean(times), "its": np.mean(its), "lu": np.mean(facts),
                     "err": err, "lin": np.mean(lin), "kry": np.mean(kry)})
        print(rows[-1], flush=True)
    peak = float(np.max(np.abs(p_ref)))
    for sv, _ in solvers.values():
        sv.close()
    return rows, peak, ndofs, r0


def table(rows, peak, ndofs, r0, steps) -> str:
    base = rows[0]["time"]
    lines = [f"Generated by `benchmarks/mech_resolve.py --steps {steps}` (quick preset, P2/P1, {ndofs} dofs; 2 cores "
             "shared with other jobs, so absolute times vary by ~2x between runs; the ratios are from one run). "
             "Default: Krylov lagged LU with re-solves stopped at ||R|| < 1e-6 (since 'Speed levers' the default adds "
             "Eisenstat-Walker forcing; the variants here run without it).",
             "",
             f"Cold solve at t = 0 (from rest, full Newton): {r0.seconds:.1f} s, {r0.iterations} iterations. Peak "
             f"|p_ref| over sensors and steps: {peak:.4f} kPa.",
             "",
             "| variant | time / step (s) | speed-up | Newton its / step | GMRES its / step | LU / step | linear (s) / step | "
             "max abs(p - p_ref) (kPa) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['time']:.2f} | {base / r['time']:.1f}x | {r['its']:.1f} | {r['kry']:.1f} | {r['lu']:.1f} | "
                     f"{r['lin']:.2f} | {r['err']:.1e} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--variants", default=";".join(DEFAULT_SET), help="names separated by ; (all: " + "; ".join(VARIANTS) + ")")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    names = [n for n in args.variants.split(";") if n]
    if names[0] != "Newton (before)":
        names.insert(0, "Newton (before)")  # carries the reference
    rows, peak, ndofs, r0 = run(args.steps, names)
    md = table(rows, peak, ndofs, r0, args.steps)
    print(md)
    if not args.no_write:
        write_section("mechanics", "resolve", "## Coupled re-solve speed\n\n" + md + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
