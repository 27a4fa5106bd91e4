"""Mechanics performance: runtime vs error for P2/P1 and P1/P1, and the time per solve on the colon presets.

    .venv/bin/python benchmarks/mech_performance.py [--presets quick,default]

1. Error-runtime front on structured tubes (r_i = 2.5, r_o = 3 cm, roller ends = plane strain):
   (a) inner-radius change under p0 = 0.5 kPa vs the semi-analytic solution (exact reference);
   (b) sensor pressure p_i (Lame) under uniform activation u_s = 1 vs the finest P2/P1 run.
2. Presets (gmsh geometry, rule-based fibres): setup, first solve (uniform u_s = 1 from rest) and a warm-started
   solve after a 5 % change of u_s, with Newton iterations and the assembly / linear-solve split.

Writes docs/figures/mech_front.png and the 'performance' section of docs/benchmarks/mechanics.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import dolfinx_solver  # noqa: F401

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import FIG, write_section  # noqa: E402

from colontwin.manometry import Manometry  # noqa: E402
from colontwin.mechanics import MechanicsSolver, analytic  # noqa: E402
from colontwin.mechanics.testing import structured_tube, tube_fibres  # noqa: E402

RI, RO = 2.5, 3.0


def run_tube(element, n_r, n_theta, q=None, p0=0.0, u_s=0.0, zeta_stab=None):
    """One solve on a one-cell-long structured tube slice (length = circumferential cell size, so the cells are
    not needle-shaped; the plane-strain solution does not depend on the length)."""
    L = 2 * np.pi * RI / n_theta
    mesh, ft = structured_tube(RI, RO, L, n_r, n_theta, 1)
    params = {"element": element, "p0": p0, **({} if zeta_stab is None else {"zeta_stab": zeta_stab})}
    t0 = time.perf_counter()
    s = MechanicsSolver(mesh, tube_fibres(mesh), params, facet_tags=ft, quadrature_degree=q)
    t1 = time.perf_counter()
    rep = s.solve(np.full(s.V_us.dofmap.index_map.size_local, u_s))
    m = Manometry(s, np.array([0.5 * L]), RI, RO).measure()
    ndofs = s.V_u.dofmap.index_map.size_local * 3 + s.Q.dofmap.index_map.size_local
    p_range = float(np.ptp(s.p.x.array))
    s.close()
    return {"p_range": p_range, "element": element, "n_r": n_r, "n_theta": n_theta, "q": s.quadrature_degree, "dofs": ndofs,
            "setup": t1 - t0, "solve": rep.seconds, "asm": rep.assembly_seconds, "lin": rep.linear_solve_seconds,
            "its": rep.iterations, "r_inner": float(m["r_inner"][0]), "p": float(m["p_sensor"][0])}


def front():
    p0 = 0.5
    dr_ex = analytic.thick_wall_inner_radius(p0, RI, RO) - RI
    meshes = {"P2P1": [(1, 16), (2, 32), (2, 48), (3, 64), (4, 96)],
              "P1P1": [(1, 16), (2, 32), (4, 64), (6, 96), (8, 128)]}
    rows = []
    for el, ms in meshes.items():
        for n_r, n_t in ms:
            a = run_tube(el, n_r, n_t, p0=p0)
            a["err_r"] = abs((a["r_inner"] - RI) / dr_ex - 1)
            b = run_tube(el, n_r, n_t, u_s=1.0)
            a["p_act"], a["solve_act"], a["its_act"] = b["p"], b["solve"], b["its"]
            rows.append(a)
    for q in (2, 4):
        a = run_tube("P2P1", 3, 64, q=q, p0=p0)
        a["err_r"] = abs((a["r_inner"] - RI) / dr_ex - 1)
        b = run_tube("P2P1", 3, 64, q=q, u_s=1.0)
        a["p_act"], a["solve_act"], a["its_act"] = b["p"], b["solve"], b["its"]
        rows.append(a)
    ref = run_tube("P2P1", 6, 128, u_s=1.0)["p"]
    for r in rows:
        r["err_p"] = abs(r["p_act"] / ref - 1)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4), dpi=120)
    for el, mk in (("P2P1", "o-"), ("P1P1", "s-")):
        sel = [r for r in rows if r["element"] == el and (el == "P1P1" or r["q"] == 3)]
        ax[0].loglog([r["solve"] for r in sel], [r["err_r"] for r in sel], mk, label=el)
        ax[1].loglog([r["solve_act"] for r in sel], [max(r["err_p"], 1e-6) for r in sel], mk, label=el)
    ax[0].set_title("inflation p0 = 0.5 kPa: inner-radius change")
    ax[1].set_title("uniform activation u_s = 1: sensor p_i")
    for a_ in ax:
        a_.set_xlabel("Newton solve time (s), 2 shared cores")
        a_.set_ylabel("relative error")
        a_.grid(alpha=0.3, which="both")
        a_.legend()
    fig.tight_layout()
    fig.savefig(FIG / "mech_front.png")
    plt.close(fig)
    lines = ["| element | n_r x n_theta | q | dofs | solve (s) | assembly (s) | linear (s) | its | err dr_i | "
             "err p_i (activation) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['element']} | {r['n_r']} x {r['n_theta']} | {r['q']} | {r['dofs']} | {r['solve']:.2f} | "
                     f"{r['asm']:.2f} | {r['lin']:.2f} | {r['its']} | {r['err_r']:.2e} | {r['err_p']:.2e} |")
    lines.append("")
    lines.append(f"Reference p_i under u_s = 1 (P2/P1, 6 x 128): {ref:.5f} kPa.")
    lines.append("")
    lines.append("P1/P1 sensitivity to zeta_stab (structured 4 x 64 and 8 x 128):")
    lines.append("")
    lines.append("| n_r x n_theta | zeta_stab | err dr_i | p_i activation (kPa) | err p_i | range of p (kPa) |")
    lines.append("|---|---|---|---|---|---|")
    for n_r, n_t in ((4, 64), (8, 128)):
        for zs in (1e-3, 1e-2, 0.1, 1.0):
            a = run_tube("P1P1", n_r, n_t, p0=p0, zeta_stab=zs)
            b = run_tube("P1P1", n_r, n_t, u_s=1.0, zeta_stab=zs)
            lines.append(f"| {n_r} x {n_t} | {zs:g} | {abs((a['r_inner'] - RI) / dr_ex - 1):.2e} | {b['p']:.4f} | "
                         f"{abs(b['p'] / ref - 1):.2e} | {b['p_range']:.3f} |")
    return "\n".join(lines) + "\n"


def zeta_sweep_quick():
    """P1/P1 on the quick preset under uniform activation: sensor p_i and the range of the solid pressure."""
    from colontwin.fibres import compute_fibres
    from colontwin.geometry import build_preset
    from colontwin.manometry import sensor_z

    geo = build_preset("quick")
    fib = compute_fibres(geo)
    z = sensor_z(geo.length)
    lines = ["| element | zeta_stab | p_i sensor 1 (kPa) | median p_i (kPa) | min..max p_i (kPa) | range of p (kPa) |",
             "|---|---|---|---|---|---|"]
    for el, zs in [("P2P1", 0.0), ("P1P1", 1e-3), ("P1P1", 1e-2), ("P1P1", 0.1), ("P1P1", 1.0)]:
        with MechanicsSolver.from_geometry(geo, fib, {"element": el, "zeta_stab": zs}) as s:
            s.solve(np.full(s.V_us.dofmap.index_map.size_local, 1.0))
            p = Manometry(s, z, geo.inner_radius, geo.outer_radius).measure()["p_sensor"]
            lines.append(f"| {el} | {zs:g} | {p[0]:.4f} | {np.median(p):.4f} | {p.min():.3f}..{p.max():.3f} | "
                         f"{np.ptp(s.p.x.array):.2f} |")
        print(lines[-1], flush=True)
    return "\n".join(lines)


def presets(names):
    from colontwin.fibres import compute_fibres
    from colontwin.geometry import build_preset
    from colontwin.manometry import sensor_z

    lines = ["| preset | element | cells | dofs | setup (s) | solve from rest (s) | its | assembly / linear (s) | "
             "warm solve (s) | its | p_i mid (kPa) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in names:
        geo = build_preset(name)
        fib = compute_fibres(geo)
        for el in ("P1P1", "P2P1"):
            if name != "quick" and el == "P2P1":
                continue  # beyond this machine's memory/time budget
            t0 = time.perf_counter()
            s = MechanicsSolver.from_geometry(geo, fib, {"element": el})
            man = Manometry(s, sensor_z(geo.length), geo.inner_radius, geo.outer_radius)
            t1 = time.perf_counter()
            n = s.V_us.dofmap.index_map.size_local
            r1 = s.solve(np.full(n, 1.0))
            r2 = s.solve(np.full(n, 0.95))
            p = man.measure()["p_sensor"]
            ndofs = s.V_u.dofmap.index_map.size_local * 3 + s.Q.dofmap.index_map.size_local
            cells = geo.mesh.topology.index_map(3).size_local
            lines.append(f"| {name} | {el} | {cells} | {ndofs} | {t1 - t0:.1f} | {r1.seconds:.1f} | {r1.iterations} | "
                         f"{r1.assembly_seconds:.1f} / {r1.linear_solve_seconds:.1f} | {r2.seconds:.1f} | "
                         f"{r2.iterations} | {p[len(p) // 2]:.4f} |")
            s.close()
            print(lines[-1], flush=True)
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", default="quick,default")
    ap.add_argument("--skip-front", action="store_true")
    args = ap.parse_args()
    t0 = time.perf_counter()
    fr = "" if args.skip_front else front()
    print(fr, flush=True)
    pr = presets([p for p in args.presets.split(",") if p])
    zq = zeta_sweep_quick()
    text = f"""## Performance (time per solve, Newton iterations, runtime vs error)

Generated by `benchmarks/mech_performance.py` ({time.perf_counter() - t0:.0f} s; 2 cores shared with other jobs, so
times are indicative). SNES newtonls (basic line search), MUMPS LU, explicit quadrature degree q (default 3 for
P2/P1, 2 for P1/P1), P1/P1 with the default zeta_stab = 0.01 (zeta = zeta_stab h^2 / (2 mu)).

**Error-runtime front** (`docs/figures/mech_front.png`), structured tube slice one cell long, roller ends. 'err dr_i': relative
error of the inner-radius change under p0 = 0.5 kPa vs the semi-analytic solution; 'err p_i': relative error of the
Lame sensor pressure under uniform activation u_s = 1 vs the finest P2/P1 run. The errors are dominated by the
faceting of the circle (n_theta), which is why P2/P1 converges like (1/n_theta)^2 and not faster.

{fr}

**Presets** (`colontwin.geometry.build_preset`, patch present with the default patch parameters). 'solve from rest':
uniform u_s = 1; 'warm solve': then u_s = 0.95, warm-started. P2/P1 on the default/fine presets was not run here
(MUMPS memory and minutes per factorisation on 2 shared cores).

{pr}

**P1/P1 stabilisation on the quick preset** (uniform u_s = 1, patch present; sensor 1 at z = 0.69 cm is far
from the patch). Too small a zeta_stab leaves spurious pressure modes on the unstructured mesh (the range of p
explodes and p_i with it); too large a one over-smooths the pressure and biases p_i; P2/P1 needs none.

{zq}
"""
    write_section("mechanics", "performance", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
