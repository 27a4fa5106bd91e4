"""`non_cellularized` on the half window, quasi-static, driven by the window EP (colontwin.ep.window; issue 20): what
the patch does to the Lame reading through the EP and through its stiffness, one at a time.

    python benchmarks/non_cellularized_window.py                 # run, report
    python benchmarks/non_cellularized_window.py --only report   # the doc section from the stored output

The EP: benchmarks/ep_window.py's level `h0.125` (its cached 550 s warm-up, dt = 0.1 s), then 21 quasi-static samples
every 0.5 s over one period. At each sample three mechanics on the same half window (patch_window.py's `layers6-half`,
margin 2.5 cm, one-way, no lumen load) and the same section:

* `patch`: the scene (mu_p = 2 mu, the patch's EP), the window's u_s from the window EP, the section's from the axial;
* `stiffness`: the scene's mechanics, the axial wave everywhere (the patch's stiffness alone: stiff_patch's setting);
* `healthy`: the patch disabled, the axial wave everywhere (the healthy twin: the same mesh).

Readings: the Lame reading p_sensor at the 36 sensors; its peak ratio over the sensors within the patch's axial
extent (max over samples and those sensors, patch run over healthy), the hydrostatic pressure p and |u| at the patch
centre half-way through the patch. Output: benchmarks/ep_window_outputs/mechanics.npz; a section of
docs/benchmarks/ep_window.md (written by `benchmarks/ep_window.py --only report`).
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "ep_window_outputs"
SAMPLES, EVERY = 21, 0.5  # quasi-static samples, s between them
LEVEL = {"mesh_size": 0.125, "n_r": 6, "aspect": 8.0, "cell": "tetrahedron", "mirror": True}  # layers6-half
MARGIN = 2.5
RUNS = ("patch", "stiffness", "healthy")
log = logging.getLogger("non_cellularized_window")


def run() -> None:
    import dolfinx_solver  # noqa: F401

    from ep_window import LEVELS, SCENE, WARMUP

    from colontwin import scenes
    from colontwin.ep.window import WindowEP
    from colontwin.manometry import sensor_z
    from colontwin.mechanics.window import SectionWindow
    from colontwin.sampling import PointSampler

    solver = {"mechanics": {"solver": "matfree"}}  # the patch scenes' solver (docs/benchmarks/window_solvers.md)
    scene = scenes.load(SCENE, solver)
    patch = scene.patch_spec()
    window = (patch.center_z - patch.r_max - MARGIN, patch.center_z + patch.r_max + MARGIN)
    h, n_r, margin = LEVELS["h0.125"]
    assert margin == MARGIN
    ep = WindowEP(dict(scene.ep.values), patch, window=window, mesh_size=h, n_r=n_r, mirror=True, warmup=WARMUP)
    z_s = sensor_z(50.0)
    solvers = {"patch": SectionWindow(scene.mechanics_params(), patch, window=window, sensor_z=z_s, **LEVEL),
               "stiffness": SectionWindow(scene.mechanics_params(), patch, window=window, sensor_z=z_s, **LEVEL),
               "healthy": SectionWindow(scenes.load(SCENE, {**solver, "patch": {"patch_enabled": False}}).mechanics_params(),
                                        patch, window=window, sensor_z=z_s, **LEVEL)}
    u_s_window = ep.sampler(solvers["patch"].x_window)
    r = 2.5 + 0.5 * patch.thickness
    probe = np.array([[r, 0.0, patch.center_z - window[0]]])
    at = {k: (PointSampler(s.window.model.Q, probe), PointSampler(s.window.model.V_u, probe)) for k, s in solvers.items()}
    out = {k: {"p_sensor": [], "p_centre": [], "u_centre": [], "times": []} for k in RUNS}
    t_ep = []
    for k in range(SAMPLES):
        if k:
            ep.advance(ep.t + EVERY)
        t_ep.append(ep.t)
        axial = ep.u_s_axial
        window_u_s = u_s_window(ep.window.u_s)
        for name, sw in solvers.items():
            t0 = time.perf_counter()
            sw.solve(axial, (lambda x, v=window_u_s: v) if name == "patch" else None)
            o = out[name]
            o["times"].append(time.perf_counter() - t0)
            o["p_sensor"].append(sw.measure()["p_sensor"])
            o["p_centre"].append(float(at[name][0](sw.window.model.p).ravel()[0]))
            o["u_centre"].append(float(np.linalg.norm(at[name][1](sw.window.model.u))))
        log.info("sample %d (t = %.1f s): %s", k, ep.t, {n: f"{out[n]['times'][-1]:.1f} s" for n in RUNS})
    OUT.mkdir(exist_ok=True)
    np.savez(OUT / "mechanics.npz", t=np.array(t_ep), z=z_s, inside=solvers["patch"].inside,
             **{f"{n}_{k}": np.array(v) for n, o in out.items() for k, v in o.items()})
    for s in solvers.values():
        s.close()
    ep.close()


def report() -> str:
    from colontwin import scenes

    d = np.load(OUT / "mechanics.npz")
    patch = scenes.load("non_cellularized").patch_spec()
    near = np.abs(d["z"] - patch.center_z) <= patch.r_max
    peak = {n: float(np.abs(d[f"{n}_p_sensor"][1:, near]).max()) for n in RUNS}  # the first sample: from rest
    rows = ["| run | Lame peak near the patch (kPa) | peak ratio over healthy | p at the patch centre, max (kPa) "
            "| abs(u) at the patch centre, max (cm) | mechanics per sample (s) |", "|---|---|---|---|---|---|"]
    for n in RUNS:
        rows.append(f"| {n} | {peak[n]:.4f} | {peak[n] / peak['healthy']:.3f} | "
                    f"{np.abs(d[f'{n}_p_centre'][1:]).max():.3f} | {d[f'{n}_u_centre'][1:].max():.4f} | "
                    f"{np.median(d[f'{n}_times'][1:]):.1f} |")
    return f"""## `non_cellularized` on the window, quasi-static (`benchmarks/non_cellularized_window.py`)

{(chr(10) * 2).join(__doc__.split(chr(10) + chr(10))[2:]).split('Readings:')[0].strip()}

{chr(10).join(rows)}
"""


def main(argv=None) -> None:
    import sys

    sys.path.insert(0, str(HERE))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["run", "report"])
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    if a.only in (None, "run"):
        run()
    if a.only in (None, "report"):
        from ep_window import report as ep_report

        ep_report()


if __name__ == "__main__":
    main()
