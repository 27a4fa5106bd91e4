"""Assemble ``docs/model.md`` and ``docs/benchmarks.md`` from their parts.

    .venv/bin/python tools/assemble_docs.py          # write both
    .venv/bin/python tools/assemble_docs.py --check  # exit 1 if either is out of date (used by the tests)

The parts are the files one edits: ``docs/model/<topic>.md`` (hand-written, one per physics module) and
``docs/benchmarks/<topic>.md`` (each rewritten by its benchmark script). Assembling demotes every part's headings so
that its title is a level-2 section, and rewrites the parts' relative links (``../figures/x.png``) for ``docs/``.
"""

from __future__ import annotations

import argparse
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

MODEL_ORDER = ["equations", "geometry", "ep", "mechanics", "manometry", "coupling", "scenes", "fmi"]
CATALOGUE = ROOT / "src" / "colontwin" / "scenes" / "catalogue"
BENCH_ORDER = ["geometry", "geometry_order", "ep", "mechanics", "mechanics_axisymmetric", "mechanics_layered",
               "mechanics_window", "patch_window", "ep_window", "section_input", "patch_twin", "ep_patch_stress", "window_solvers", "fmi",
               "coupled", "mpi", "stress", "front", "front_healthy", "lumen", "scenes"]

MODEL_HEAD = """# colontwin: the model as implemented

What colontwin computes, every choice the paper (`../shared/seed`, "a digital twin of colon electromechanics") leaves
open, and every correction of a paper typo, each with its reason. Units throughout: cm, s, kPa; potentials are
dimensionless. Assembled by `tools/assemble_docs.py` from `docs/model/<topic>.md` (edit those).

## Corrections and open choices at a glance

| where (paper) | what the paper says | what colontwin does | why | section |
| --- | --- | --- | --- | --- |
| eq. 6, F_s and F_i | (u_s - u_i) in both terms with alpha_s = 1, alpha_i = -1 (pushes the layers apart) | (u_i - u_s) in both terms, Table 1's alpha kept | electrotonic coupling pulls the two potentials together; the printed sign fires the SMC in anti-phase with the ICC | Electrophysiology |
| eq. 19, I_ion^s and R_s | -v_i in I_ion^s, lambda_i in R_s | -v_s, lambda_s | eq. 5a/5b; v_i and lambda_i belong to the ICC layer | Electrophysiology |
| Table 1 | the ICC offset labelled beta_s = 0.5 | beta_i = 0.5 | eq. 5d uses beta_i; with it the ICC is an oscillator | Electrophysiology |
| eps_i(z) | "space dependent", not given | linear 0.08 -> 0.057 1/s (6.05 -> 5.40 cpm intrinsic) | colonic frequencies, and the tube locks in ~510 s (paper: 550 s) with the SMC conducting every wave | Electrophysiology |
| eq. 18, time scheme | implicit Euler diffusion, explicit Euler reaction (first order) | Strang splitting: RK4 reaction over dt/2, Crank-Nicolson diffusion, RK4 over dt/2 (second order, `[ep] scheme = "strang"`, default); eq. 18 as `scheme = "paper"` | the first-order error at dt = 0.1 s (0-D period +1.2 %, CV -9 %) is the largest error of the HRM map after the 550 s warm-up; the one-step splitting keeps the state, the factorisation and the FMU rollback | Electrophysiology |
| eq. 4, gamma(V) | jumps to (1 - e)^2 ~ 2.95 at V_th, not monotone | smooth monotone activation in [0, 1) (default), literal form selectable | a jump makes Newton fail and is not an activation | Mechanics |
| eq. 9, Psi | energy on "C"; no volumetric term | energy on C_e, plus -2 mu ln J_e | active strain evaluates the energy on F_e; the ln term vanishes at J = 1 and makes the rest state p = 0 across the patch boundary | Mechanics |
| cylinder discretisation | not stated | curved (second-order) cells on every preset, P1/P2 fields unchanged | straight cells make the quick lumen a 16-gon: 2.8 % error in the wall's inflation; curved cells 0.2 % at the same dofs and LU cost (solve 1.1-1.3x) | Geometry |
| Appendix C, Rodrigues axis | rotate n_c about n_l | rotate about n_r | keeps the collagen fibres in the wall's tangent plane | Geometry |
| roller ends | u . n = 0 only | plus point constraints on x, y translation and z rotation | removes the rigid modes the rollers leave free, without stiffening (reactions are zero) | Mechanics |
| the 3-D mechanics of a patch scene | the whole tube in 3-D | the whole tube as the (r, z) section plus the wall around the patch in 3-D (the patch +- 2.5 cm, 6 P2/P1 layers through the wall, the section's displacement on its ends, one-way) for the four mechanical patches, on the axial EP | every full 3-D mesh that fits is 45-97 % off the converged section in the Lame reading; the patch acts locally (St Venant: 1 % within 2.5 cm); the window's healthy twin is within 3.1 % | Mechanics |
| Lame's formula | sigma_c "at the wall" | sigma_c ring-averaged at the inner wall | Lame's p_i is the inner-surface hoop stress relation | Manometry |
| Algorithm 1, Delta t | one step for both problems | EP dt = 0.1 s, communication step H = 0.4 s | mechanics is quasi-static; H sets HRM sampling, not stability | Coupling |
| Algorithm 1, start | coupling after 550 s of EP alone; the mechanics' start not given | a quasi-static solve at t = 0 for the warmed-up u_s and p0 (FMI initialization mode), the lumen at rest in that wall | a wall started undeformed jumps in the first step: a catheter transient 14x the signal in `make demo` | Coupling |

"""

BENCH_HEAD = """# colontwin benchmarks

Every table and figure below is written by a script in `benchmarks/` (rerun all with
`.venv/bin/python benchmarks/run_all.py`; each script rewrites its own part `docs/benchmarks/<topic>.md`, then
`tools/assemble_docs.py` assembles this file). Machine: 2 cores, 24 GB, no GPU, Debian 12, CPython 3.13 (static),
DOLFINx 0.11 / PETSc 3.25 (MUMPS), serial runs; some sections were measured while other jobs shared the cores, which
they say. Variants are compared as ratios measured in one run.

Since 2026-12-15 the presets mesh the tube with curved (second-order) cells. Sections on the presets measured before
that (EP speed on the tube, mechanics presets and re-solve speed, FMI overhead of the twin,
scenes) used straight cells; the section *Straight vs curved cells* measures what the switch changes on the same
mesh: the same dofs and the same LU factorisation (solve time 1.1-1.3x), the wall's inflation error 13x smaller,
sensor p_i under activation by 4 % (P2/P1).

"""


def _ordered(folder: Path, order: list[str]) -> list[Path]:
    return sorted(folder.glob("*.md"), key=lambda p: (order.index(p.stem) if p.stem in order else len(order), p.stem))


def demote(text: str) -> str:
    """Shift headings so the part's first heading is level 2; relative links made valid from docs/."""
    lines = text.strip().splitlines()
    levels = [len(m.group(1)) for line in lines if (m := re.match(r"^(#+) ", line))]
    shift = 2 - levels[0] if levels else 0
    out, fence = [], False
    for line in lines:
        if line.startswith("```"):
            fence = not fence
        m = re.match(r"^(#+) ", line)
        if m and not fence:
            line = "#" * max(2, len(m.group(1)) + shift) + line[len(m.group(1)):]
        out.append(line.replace("](../figures/", "](figures/"))
    return "\n".join(out) + "\n"


def scenes_section() -> str:
    """The scene catalogue (src/colontwin/scenes/catalogue/*.toml) as a table: what each scene changes; it follows
    the hand-written part docs/model/scenes.md."""
    lines = ["### The catalogue", "",
             "Each scene is a TOML file overriding the defaults by section (README, 'Scenes'); everything not listed "
             "keeps the Table 1 / Table tm / Table 2 values, the patch shape r_min = 2, r_max = 3, h = 0.3 cm at the "
             "mid-length, and the run settings (t_end 60 s, H = 0.4 s, 550 s EP warm-up). mu_t = mu = 2.5 kPa.", "",
             "| scene | what (paper) | overrides |", "| --- | --- | --- |"]
    for path in sorted(CATALOGUE.glob("*.toml")):
        data = tomllib.loads(path.read_text())
        desc = data.pop("description", "")
        over = "; ".join(f"{sec}.{k} = {v}" for sec, kv in data.items() for k, v in kv.items())
        lines.append(f"| `{path.stem}` | {desc} | {over} |")
    return "\n".join(lines) + "\n"


def build(kind: str) -> tuple[Path, str]:
    folder, order, head = {"model": (DOCS / "model", MODEL_ORDER, MODEL_HEAD),
                           "benchmarks": (DOCS / "benchmarks", BENCH_ORDER, BENCH_HEAD)}[kind]
    named = {p.stem: demote(p.read_text()) for p in _ordered(folder, order)}
    if kind == "model":
        named["scenes"] = named.get("scenes", "## Scenes: the paper's experiments as data\n") + "\n" + scenes_section()
    parts = [named[k] for k in sorted(named, key=lambda k: (order.index(k) if k in order else len(order), k))]
    return DOCS / f"{kind}.md", head + "\n".join(parts)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only check that the assembled files are up to date")
    args = ap.parse_args()
    stale = []
    for kind in ("model", "benchmarks"):
        path, text = build(kind)
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(str(path.relative_to(ROOT)))
        else:
            path.write_text(text)
            print(f"wrote {path.relative_to(ROOT)} ({len(text.splitlines())} lines)")
    if stale:
        print("out of date (run tools/assemble_docs.py): " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
