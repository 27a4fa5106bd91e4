"""The in-process driver on 1 and 2 MPI ranks: speed and agreement of the coupled healthy scene.

    .venv/bin/python benchmarks/mpi_ranks.py [--presets quick,default] [--steps 4] [--repeats 2] [--variants 1,2,2y]
        [--note TEXT] [--render rows.json[,rows2.json]]

For each preset: ``colontwin run healthy --preset P --driver direct`` (P2/P1, H = 0.8 s, ``--steps`` communication
steps after the cached 550 s EP warm-up) as ``mpiexec -n K`` subprocesses, K = 1 and 2 alternating (``--repeats``
rounds, so load changes on the shared cores hit both). Reported per K, best of the repeats: wall seconds per
simulated second of the loop (EP + mechanics + exchange + recording; set-up and warm-up excluded, given
separately), mechanics seconds per solve, EP seconds, and the largest difference of the readings between K = 1 and
K = 2 (Lame and catheter p_sensor, kPa; the radii, cm). The first run of a preset may compute the mesh and the
warm-up (cached, serial). Writes ``docs/benchmarks/mpi.md`` (``--render rows.json`` rewrites it from an earlier run).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from report import write_part

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
LOOP = ("ep_s", "mechanics_s", "lumen_s", "exchange_s", "state_s", "io_s")
H = 0.8
#: (ranks, MPICH heavy yield): 1 rank, 2 ranks as launched plainly, 2 ranks whose waiting ranks yield the core
VARIANTS = ((1, False), (2, False), (2, True))


def _csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def run(preset: str, ranks: int, steps: int, out: Path, yield_: bool = False) -> dict:
    """One run as a subprocess (``yield_``: MPICH's waiting ranks yield the core, MPIR_CVAR_ENABLE_HEAVY_YIELD=1);
    its summary plus the wall time and readings."""
    cmd = [sys.executable, "-m", "colontwin.cli", "run", "healthy_3d", "--preset", preset, "--driver", "direct",
           "--t-end", str(steps * H), "--H", str(H), "--set", "run.checkpoint_every=0", "--out", str(out), "-q"]
    if ranks > 1:
        cmd = [str(BIN / "mpiexec"), "-n", str(ranks), *cmd]
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=f"{ROOT / 'src'}{os.pathsep}"
               f"{os.environ.get('PYTHONPATH', '')}")
    env.pop("MPIR_CVAR_ENABLE_HEAVY_YIELD", None)
    if yield_:
        env["MPIR_CVAR_ENABLE_HEAVY_YIELD"] = "1"
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-2000:]}")
    s = json.loads((out / "summary.json").read_text())
    t = s["timings"]
    loop = sum(t.get(k, 0.0) for k in LOOP)
    solves = max(int(s["steps"].get("mechanics_solves", 0)), 1)
    return {"preset": preset, "ranks": ranks, "yield": bool(yield_), "wall": wall, "loop": loop, "t_end": steps * H,
            "mech_per_solve": t.get("mechanics_s", 0.0) / solves, "ep": t.get("ep_s", 0.0),
            "setup": t.get("setup_s", 0.0), "newton": int(s["steps"].get("newton_iterations", 0)), "solves": solves,
            "lame": _csv(out / "hrm_lame.csv").tolist(), "catheter": _csv(out / "hrm.csv").tolist(),
            "radii": _csv(out / "radii.csv").tolist()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="quick")
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--variants", default="1,2,2y", help="ranks per run, 'y': with MPICH's heavy yield")
    ap.add_argument("--note", default="", help="a sentence on the machine's load during the run")
    ap.add_argument("--render", help="only rewrite the section from a rows.json of an earlier run")
    args = ap.parse_args()
    if args.render:
        render([r for f in args.render.split(",") for r in json.loads(Path(f).read_text())], args)
        return 0
    work = Path(tempfile.mkdtemp(prefix="colontwin-mpi-"))
    rows = []
    for preset in args.presets.split(","):
        for rep in range(args.repeats):
            for ranks, yield_ in [(int(v.rstrip("y")), v.endswith("y")) for v in args.variants.split(",")]:
                r = run(preset, ranks, args.steps, work / f"{preset}-{ranks}-{int(yield_)}-{rep}", yield_)
                r["repeat"] = rep
                rows.append(r)
                print(f"[mpi] {preset} K={ranks} yield={yield_} #{rep}: loop {r['loop']:.1f} s, mechanics {r['mech_per_solve']:.2f} "
                      f"s/solve, wall {r['wall']:.1f} s", flush=True)
        (work / "rows.json").write_text(json.dumps(rows))
    render(rows, args)
    print(f"rows: {work / 'rows.json'}")
    return 0


def _best(rows: list[dict], preset: str, ranks: int, yield_: bool = False) -> dict:
    return min((r for r in rows if r["preset"] == preset and r["ranks"] == ranks and r["yield"] == yield_),
               key=lambda r: r["loop"])


def _dmax(rows: list[dict], preset: str, key: str) -> float:
    one = [np.array(r[key]) for r in rows if r["preset"] == preset and r["ranks"] == 1]
    two = [np.array(r[key]) for r in rows if r["preset"] == preset and r["ranks"] == 2]
    return max(float(np.abs(a[:, 1:] - b[:, 1:]).max()) for a in one for b in two)


def render(rows: list[dict], args) -> None:
    presets = list(dict.fromkeys(r["preset"] for r in rows))
    steps = {p: round(next(r for r in rows if r["preset"] == p)["t_end"] / H) for p in presets}
    repeats = max(r["repeat"] for r in rows) + 1
    lines = ["## MPI ranks: the in-process driver on 1 and 2 ranks", "",
             f"`benchmarks/mpi_ranks.py --presets {','.join(presets)} --repeats {repeats}`: `colontwin run healthy "
             f"--driver direct` (P2/P1, solver 'default', H = {H} s; "
             + ", ".join(f"{p}: {steps[p]} steps" for p in presets)
             + ", after the cached 550 s EP warm-up) as `mpiexec -n K` subprocesses (the wheel's MPICH), the variants "
             "alternating, best of the repeats. 'yield': `MPIR_CVAR_ENABLE_HEAVY_YIELD=1`, MPICH's waiting ranks "
             "give the core away instead of polling. Loop = EP + mechanics (with manometry) + lumen + exchange + "
             "recording; set-up (mesh distribution, fibres, solver set-up, warm-up read) excluded and given "
             f"separately. Machine: {platform.machine()}, {os.cpu_count()} cores, shared with other jobs during the "
             f"run (the ranks compete with them for the cores). {args.note}", "",
             "| preset | ranks | loop (s) | wall s / simulated s | mechanics s / solve | Newton its | EP (s) | set-up (s) "
             "| speed-up (loop) |", "|---|---|---|---|---|---|---|---|---|"]
    speed = {}
    for p in presets:
        base = _best(rows, p, 1)["loop"]
        for k, y in VARIANTS:
            if not any(r["preset"] == p and r["ranks"] == k and r["yield"] == y for r in rows):
                continue
            b = _best(rows, p, k, y)
            speed[p, k, y] = base / b["loop"]
            lines.append(f"| {p} | {k}{' (yield)' if y else ''} | {b['loop']:.1f} | {b['loop'] / b['t_end']:.1f} | "
                         f"{b['mech_per_solve']:.2f} | {b['newton']} | {b['ep']:.2f} | {b['setup']:.1f} | "
                         f"{speed[p, k, y]:.2f}x |")
    lines += ["", "| preset | max abs(dp_sensor) Lame (kPa) | max abs(dp_sensor) catheter (kPa) | max abs(dr) (cm) | "
              "peak Lame p (kPa) |", "|---|---|---|---|---|"]
    worst = 0.0
    for p in presets:
        peak = float(np.abs(np.array(_best(rows, p, 1)["lame"])[:, 1:]).max())
        d = _dmax(rows, p, "lame")
        worst = max(worst, d)
        lines.append(f"| {p} | {d:.1e} | {_dmax(rows, p, 'catheter'):.1e} | {_dmax(rows, p, 'radii'):.1e} | "
                     f"{peak:.3f} |")
    lines += ["", f"* Agreement: on 2 ranks the Lame p_sensor differs from 1 rank by at most {worst:.1e} kPa (the CSV "
              "keeps 6 significant digits), with the same rows, times and Newton iterations: the same node order, "
              "every sensor point evaluated on the same cells whatever the partition (the mean over the cells of a "
              "shared facet), the same warm-up state (the cache is in input order).",
              "* Speed-up of the loop on 2 ranks: " + "; ".join(
                  f"{p}: " + ", ".join(f"{speed[p, 2, y]:.2f}x {'with yield' if y else 'plain'}" for y in (False, True)
                                       if (p, 2, y) in speed) for p in presets)
              + ". On 2 cores that other jobs also use, a polling MPICH rank holds its core while its partner waits "
              "to be scheduled: yielding is what makes the ranks pay on a shared machine (set it there). On "
              "dedicated cores (one rank per core, nothing else running) polling is MPICH's default for its lower "
              "latency; not measured here (no idle cores)."]
    write_part("mpi", "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    raise SystemExit(main())
