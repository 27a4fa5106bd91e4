"""The window's solver configurations against `solver = paper` on the same mesh and element (issue 20's 10x target):
the twin's mechanics component (`[mechanics] model = "window"`, stiff_patch, its default level on the whole window;
matfree-half: on its half) stepped at H = 0.05 s
on the healthy tube's recorded wave, each configuration in its own process.

    python benchmarks/window_solvers.py                 # run every configuration, report
    python benchmarks/window_solvers.py --only report   # the doc part from the stored outputs

The wave: benchmarks/mech_window.py --only record (u_s(z) every 0.1 s, linear in between). Each run: the start-up
solve at t = 2 s (from rest), then STEPS steps of 0.05 s. Per configuration: the median step time, Newton and
Krylov iterations, factorisations, and the largest difference of the Lame reading (p_sensor, all 36 sensors, every
step) from `paper`'s, relative to paper's largest |p_sensor|. Outputs: benchmarks/window_outputs/solver-<name>.npz,
the doc part docs/benchmarks/window_solvers.md.

Kernel compile flags (`--only flags`, benchmarks/window_outputs/jit-flags.json): the window's Jacobian, its action and
its residual (stiff_patch, at a perturbed state) compiled with DOLFINx's default flags (-O2) and with
colontwin.mechanics.forms.JIT_OPTIONS, each assembled 5 times in one process (the fastest kept), with a mass-type
form of the same sparsity (the cost of inserting the element blocks alone).
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "window_outputs"
WAVE = OUT / "wave.npz"
#: name -> (the scene's `solver`, extra PETSc options of both solvers[, other [mechanics] settings]); matfree-blr:
#: MUMPS' block low-rank factorisation (ICNTL(35) = 1, dropping CNTL(7) = 1e-8), the lagged LU approximate (GMRES
#: corrects it); matfree-half: matfree on the half window of the patch's mirror symmetry (window_mirror, half the
#: dofs: its p_sensor column is the half window's difference from the whole one, a mesh difference)
SOLVERS = {"default": ("default", {}), "matfree": ("matfree", {}), "chord": ("chord", {}), "paper": ("paper", {}),
           "matfree-blr": ("matfree", {"mat_mumps_icntl_35": 1, "mat_mumps_cntl_7": 1e-8}),
           "matfree-half": ("matfree", {}, {"window_mirror": True})}
T0, H, STEPS = 2.0, 0.05, 8
#: how the stored runs shared the machine (stated in the doc part)
LOAD = ("each configuration in its own process, one after the other; default and paper beside one other run on the 2 "
        "cores, matfree-half and then matfree (re-run for this pair) beside one other run, matfree-blr beside the test "
        "suite, chord alone: compare within the table, matfree-blr's and chord's times only roughly")


def run(solver: str) -> None:
    import dolfinx_solver  # noqa: F401

    from colontwin import scenes
    from colontwin.geometry import build_preset
    from colontwin.manometry import sensor_z
    from colontwin.twin.window import WindowMechanicsComponent

    w = np.load(WAVE)
    name, extra, *mech = SOLVERS[solver]
    scene = scenes.load("stiff_patch", {"mechanics": {"solver": name, "window_mirror": False, **(mech[0] if mech else {})}})
    comp = WindowMechanicsComponent(build_preset("quick", patch=scene.patch_spec()), scene.mechanics_params(),
                                    sensor_z=sensor_z(50.0), u_s_z=w["z"], **({"petsc_options": extra} if extra else {}))

    def u_s(t: float) -> np.ndarray:
        k = t / (w["t"][1] - w["t"][0])
        i = int(k)
        return (1 - (k - i)) * w["u_s"][i] + (k - i) * w["u_s"][min(i + 1, len(w["t"]) - 1)]

    solve, reports = comp.mech.solve_values, []

    def traced(a, b):
        out = solve(a, b)
        reports.append(out)
        return out

    comp.mech.solve_values = traced
    comp.blocks["u_s"][:] = u_s(T0)
    t0 = time.perf_counter()
    comp.initialize()
    start = time.perf_counter() - t0
    rows, times = [], []
    for k in range(1, STEPS + 1):
        comp.blocks["u_s"][:] = u_s(T0 + k * H)
        t0 = time.perf_counter()
        comp.step(T0 + (k - 1) * H, H)
        times.append(time.perf_counter() - t0)
        rows.append(comp.blocks["p_sensor"].copy())
    win = reports[1:]
    np.savez(OUT / f"solver-{solver}.npz", p_sensor=np.array(rows), times=times, start_s=start,
             newton=[r[1].iterations for r in win], krylov=[r[1].krylov_iterations for r in win],
             factorizations=[r[1].factorizations for r in win],
             rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6)
    comp.close()


def flags() -> None:
    import functools
    import json

    import dolfinx_solver  # noqa: F401

    import dolfinx.fem.petsc as fp
    import ufl
    from dolfinx import fem

    from colontwin import scenes
    from colontwin.geometry import build_preset
    from colontwin.manometry import sensor_z
    from colontwin.mechanics.forms import JIT_OPTIONS
    from colontwin.twin.window import WindowMechanicsComponent

    scene = scenes.load("stiff_patch")
    comp = WindowMechanicsComponent(build_preset("quick", patch=scene.patch_spec()), scene.mechanics_params(),
                                    sensor_z=sensor_z(50.0))
    m = comp.mech.window.model
    rng = np.random.default_rng(0)
    m.u.x.array[:] = 1e-3 * rng.standard_normal(m.u.x.array.size)
    w = [fem.Function(m.V_u), fem.Function(m.Q)]
    for f in w:
        f.x.array[:] = rng.standard_normal(f.x.array.size)
    unknowns, res = [m.u, m.p], [m.R_u, m.R_p]
    trial = [ufl.TrialFunction(f.function_space) for f in unknowns]
    test = [ufl.TestFunction(f.function_space) for f in unknowns]
    jac = [[ufl.derivative(R, f, df) for f, df in zip(unknowns, trial)] for R in res]
    act = [sum(ufl.derivative(R, f, wf) for f, wf in zip(unknowns, w)) for R in res]
    dxq = ufl.dx(metadata={"quadrature_degree": 2})
    mass = [[ufl.inner(trial[0], test[0]) * dxq, trial[1] * ufl.div(test[0]) * dxq],
            [ufl.div(trial[0]) * test[1] * dxq, None]]
    fco = {"quadrature_degree": m.quadrature_degree}

    def best(fn) -> float:
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return min(times)

    out = {"dofs": int(m.V_u.dofmap.index_map.size_global * 3 + m.Q.dofmap.index_map.size_global),
           "jit_options": JIT_OPTIONS, "seconds": {}}
    for name, opts in (("DOLFINx default (-O2)", None), ("JIT_OPTIONS", JIT_OPTIONS)):
        kw = {} if opts is None else {"jit_options": opts}
        J, F, Fa = (fem.form(a, form_compiler_options=fco, **kw) for a in (jac, res, act))
        A = fp.create_matrix(J)
        b = fp.create_vector([m.V_u, m.Q])

        def matrix(form=J, A=A):
            A.zeroEntries()
            fp.assemble_matrix(A, form)
            A.assemble()

        def vector(form, b=b):
            with b.localForm() as loc:
                loc.set(0.0)
            fp.assemble_vector(b, form)

        out["seconds"][name] = {"jacobian": best(matrix), "action": best(functools.partial(vector, Fa)),
                                "residual": best(functools.partial(vector, F))}
        if opts is None:
            form = fem.form(mass)
            M = fp.create_matrix(form)
            out["seconds"]["insertion"] = best(functools.partial(matrix, form, M))
            M.destroy()
        A.destroy()
        b.destroy()
    (OUT / "jit-flags.json").write_text(json.dumps(out, indent=1))
    comp.close()


def report() -> None:
    from report import machine, write_part

    runs = {s: np.load(OUT / f"solver-{s}.npz") for s in SOLVERS if (OUT / f"solver-{s}.npz").exists()}
    if "paper" not in runs:
        return
    ref = runs["paper"]
    top = np.abs(ref["p_sensor"]).max()
    base = float(np.median(ref["times"]))
    lines = ["| solver | start-up solve (s) | median step (s) | speed-up over paper | window Newton its per step "
             "| Krylov its per step | factorisations per step | max abs(p_sensor - paper's) / max abs(paper's) | peak RSS (GB) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, r in runs.items():
        step = float(np.median(r["times"]))
        lines.append(f"| {name} | {float(r['start_s']):.0f} | {step:.1f} | {base / step:.1f}x | {np.mean(r['newton']):.1f} "
                     f"| {np.mean(r['krylov']):.1f} | {np.mean(r['factorizations']):.1f} "
                     f"| {np.abs(r['p_sensor'] - ref['p_sensor']).max() / top:.1e} | {float(r['rss_gb']):.1f} |")
    text = f"""# The window's solvers against `solver = paper`

Generated by `benchmarks/window_solvers.py` ({machine()}; {LOAD}). {__doc__.split(chr(10) + chr(10))[2]}

{chr(10).join(lines)}
{_half_note(runs)}{_flags_table()}"""
    write_part("window_solvers", text)


def _half_note(runs: dict) -> str:
    """The half window against the whole one (matfree both): its row compares it with paper on the whole window."""
    if not {"matfree", "matfree-half"} <= set(runs):
        return ""
    h, w = runs["matfree-half"], runs["matfree"]
    ratio = float(np.median(w["times"])) / float(np.median(h["times"]))
    return f"""
`matfree-half` is `matfree` on the half window of the patch's mirror symmetry (`window_mirror`): another mesh, so its
speed-up column is not a same-mesh ratio and its p_sensor column is the half window's difference from the whole
one (a mesh difference; the patch front measures both against the patch reference, docs/benchmarks/patch_window.md).
Against `matfree`, run after it under the same load: {ratio:.1f}x a step, {float(w['start_s']) / float(h['start_s']):.1f}x the
start-up solve, {float(w['rss_gb']) / float(h['rss_gb']):.1f}x less memory.
"""


def _flags_table() -> str:
    import json

    path = OUT / "jit-flags.json"
    if not path.exists():
        return ""
    f = json.loads(path.read_text())
    s = f["seconds"]
    base, new = s["DOLFINx default (-O2)"], s["JIT_OPTIONS"]
    rows = "\n".join(f"| {k} | {base[k]:.3f} | {new[k]:.3f} | {base[k] / new[k]:.2f}x |" for k in ("jacobian", "action", "residual"))
    return f"""
**Kernel compile flags** (`--only flags`, one process, the fastest of 5 assemblies; {f['dofs']} dofs;
JIT_OPTIONS = `{' '.join(f['jit_options']['cffi_extra_compile_args'])}`). Inserting the element blocks of a
mass-type form of the same sparsity alone takes {s['insertion']:.3f} s: most of the Jacobian's cost is insertion,
which the matrix-free action (`matfree`) does not pay.

| form (s) | DOLFINx default (-O2) | JIT_OPTIONS | speed-up |
|---|---|---|---|
{rows}
"""


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split(chr(10))[0])
    ap.add_argument("--only", choices=["runs", "flags", "report"], default=None)
    ap.add_argument("--solvers", nargs="+", default=list(SOLVERS))
    ap.add_argument("--solver", help=argparse.SUPPRESS)  # one run in its own process
    args = ap.parse_args(argv)
    if args.solver:
        run(args.solver)
        return
    if args.only in (None, "runs"):
        if not WAVE.exists():
            subprocess.run([sys.executable, str(HERE / "mech_window.py"), "--only", "record"], check=True)
        for s in args.solvers:
            if not (OUT / f"solver-{s}.npz").exists():
                subprocess.run([sys.executable, __file__, "--solver", s], check=True)
    if args.only in (None, "flags") and not (OUT / "jit-flags.json").exists():
        flags()
    if args.only in (None, "report"):
        sys.path.insert(0, str(HERE))
        report()


if __name__ == "__main__":
    main()
