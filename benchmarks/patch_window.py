"""The paper's mechanical patch scenes (stiff and soft, r_max 3 and 2 cm) on the 3-D window, driven by the healthy
tube's real slow wave, at window levels refined one lever at a time: the patch's effect and its self-convergence (issue 20).

    python benchmarks/patch_window.py                 # run every scene x level (its own process each), report
    python benchmarks/patch_window.py --only report   # the doc part from the stored outputs

Why the slow wave of the healthy tube: these four patches are cellularized (the patch's D and reaction are the
host's), so the EP does not see them and is axisymmetric, exactly the axial EP's wave (colontwin.twin.axial); only
the mechanics sees the patch. The wave: benchmarks/mech_window.py's record (the axial EP of the healthy scene, 6400
cells, dt = 0.0125 s, after the 550 s warm-up), one period, u_s(z) every 0.5 s for t = 2 .. 12 s. Each scene runs
twice per level: with its patch and with the patch disabled on the same mesh (its healthy twin), so the effect
(patch - healthy) carries no mesh difference. One-way (no lumen load), krylov re-solves. The window: the patch's
axial extent plus 2.5 cm on each side (the stress effect's 1 % decay length, docs/benchmarks/mechanics_window.md).

Readings, each also at the coarser level: the Lame reading at the 36 sensors (the window's rings inside it, the
section outside); the mechanics' hydrostatic pressure p (the paper's Figs 6 and 8, kPa) and the displacement |u|
(cm) at the patch's centre, half-way through the patch (r_i + h / 2).
"""

from __future__ import annotations

import argparse
import logging
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "patch_outputs"
sys.path.insert(0, str(HERE))
from mech_window import DT_SAMPLE, WAVE, solve_section  # noqa: E402  (the recorded wave, the section)

#: the mechanical patch scenes (the EP does not see them) and what the paper states for each (Figs 6, 8)
SCENES = {"stiff_patch": "p: ~5 -> > 7 kPa over the patch", "stiff_patch_r2": "p: ~5 -> > 7 kPa over the patch",
          "soft_patch": "p: ~5 -> < 3 kPa over the patch", "soft_patch_r2": "p: ~5 -> < 3 kPa over the patch"}
#: window levels: SectionWindow's mesh keywords (P2/P1 tetrahedra, layered through the wall; the levers' measured
#: order on the healthy tube, docs/benchmarks/mechanics_window.md: n_r first); 'layers6-half' is layers6 on the
#: half window of the mirror symmetry (SectionWindow's ``mirror``: half the dofs, the same problem); 'layers6-half-a4'
#: its cells around the tube halved (0.5 cm: the one lever the reference, 1 cm around, does not refine)
LEVELS = {"coarse": {"mesh_size": 0.125, "n_r": 2, "aspect": 4.0, "cell": "tetrahedron"},
          "fine": {"mesh_size": 0.125, "n_r": 4, "aspect": 4.0, "cell": "tetrahedron"},
          "layers6": {"mesh_size": 0.125, "n_r": 6, "aspect": 8.0, "cell": "tetrahedron"},
          "layers8": {"mesh_size": 0.125, "n_r": 8, "aspect": 8.0, "cell": "tetrahedron"},
          "layers6-z": {"mesh_size": 0.0625, "n_r": 6, "aspect": 16.0, "cell": "tetrahedron"},
          "layers6-half": {"mesh_size": 0.125, "n_r": 6, "aspect": 8.0, "cell": "tetrahedron", "mirror": True},
          "layers6-half-a4": {"mesh_size": 0.125, "n_r": 6, "aspect": 4.0, "cell": "tetrahedron", "mirror": True}}
#: a level's solver keywords: at 0.52 M dofs MUMPS's default workspace (its estimate + 200 %) fails to allocate
#: (INFOG(1) = -13) on 24 GB; the estimate + 40 % factorises
SOLVER_KW = {"layers6-z": {"petsc_options": {"mat_mumps_icntl_14": 40}}}
#: the level stored as a scene's patch reference (benchmarks/reference/<scene>_window), where it ran
REFERENCE_LEVEL = "layers6-z"
#: each level's refinements (one lever each): a level's row gives its difference from each
REFINED = {"coarse": ["fine"], "fine": ["layers6"], "layers6": ["layers8", "layers6-z"], "layers6-half": ["layers6-z", "layers6-half-a4"]}
MARGIN = 2.5  # cm past the patch's axial edge
#: the lumen stations every level records r_inner at (the scenes' n_profile when the levels ran; since 200): one
#: grid for all, so the catheter replay compares wall motions, not station counts
STATIONS = 100
SAMPLES = list(range(20, 121, 5))  # wave rows: t = 2 .. 12 s every 0.5 s
SECTION = "section-ref"  # the converged section's run (patch_outputs/section-ref.npz)
log = logging.getLogger("patch_window")


def _name(scene: str, level: str, healthy: bool) -> str:
    """A run's file stem; the healthy twin is shared by the scenes of one patch outline (r_max)."""
    if not healthy:
        return f"{scene}-{level}"
    from colontwin import scenes

    return f"healthy-r{scenes.load(scene).patch_spec().r_max:g}-{level}"


def run(scene_name: str, level: str, healthy: bool) -> None:
    import dolfinx_solver  # noqa: F401

    from colontwin import scenes
    from colontwin.lumen.grid import cell_centres
    from colontwin.manometry import sensor_z
    from colontwin.mechanics.window import SectionWindow
    from colontwin.sampling import PointSampler

    w = np.load(WAVE)
    scene = scenes.load(scene_name, {"patch": {"patch_enabled": False}} if healthy else None)
    patch = scene.patch_spec()
    window = (patch.center_z - patch.r_max - MARGIN, patch.center_z + patch.r_max + MARGIN)
    z_s, z_l = sensor_z(50.0), cell_centres(50.0, STATIONS)
    sw = SectionWindow(scene.mechanics_params(), patch, window=window, sensor_z=np.concatenate([z_s, z_l]),
                       **LEVELS[level], **SOLVER_KW.get(level, {}))
    r = 2.5 + 0.5 * patch.thickness  # the window's mesh is local: z - z_a
    a = np.radians(patch.center_angle)
    probe = np.array([[r * np.cos(a), r * np.sin(a), patch.center_z - window[0]]])
    p_at, u_at = PointSampler(sw.window.model.Q, probe), PointSampler(sw.window.model.V_u, probe)
    rows, times, its = [], [], []
    for k in SAMPLES:
        t0 = time.perf_counter()
        _, report = sw.solve(lambda z, k=k: np.interp(z, w["z"], w["u_s"][k]))
        times.append(time.perf_counter() - t0)
        its.append(report.iterations)
        m = sw.measure()
        rows.append(np.concatenate([m["sigma_c"], m["r_inner"], m["r_outer"],
                                    p_at(sw.window.model.p).ravel(), [np.linalg.norm(u_at(sw.window.model.u))]]))
        log.info("%s %s healthy=%s t = %.1f s: %.1f s", scene_name, level, healthy, k * DT_SAMPLE, times[-1])
    rows = np.array(rows)
    n, n_all = z_s.size, len(m["sigma_c"])
    OUT.mkdir(exist_ok=True)
    np.savez(OUT / f"{_name(scene_name, level, healthy)}.npz", sigma=rows[:, :n],
             ri=rows[:, n_all:n_all + n], ro=rows[:, 2 * n_all:2 * n_all + n], r_profile=rows[:, n_all + n:2 * n_all],
             p_centre=rows[:, 3 * n_all], u_centre=rows[:, 3 * n_all + 1],
             t=DT_SAMPLE * np.array(SAMPLES), times=times, iterations=its, inside=m["inside"][:n],
             dofs=sw.window.model.V_u.dofmap.index_map.size_global * 3,
             cells=sw.geometry.mesh.topology.index_map(3).size_global,
             rss_gb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6)
    sw.close()


def run_section() -> None:
    """The healthy tube's converged (r, z) section (mech_window.py's reference: n_r = 16, 0.03 cm along z) at the
    same samples: the Lame reading at the 36 sensors and r_inner at the patch scenes' lumen stations (the catheter)."""
    from colontwin.lumen.grid import cell_centres
    from colontwin.manometry import sensor_z

    z_s, z_l = sensor_z(50.0), cell_centres(50.0, STATIONS)
    rows, _, _ = solve_section(16, 1600, np.concatenate([z_s, z_l]), SAMPLES)
    n = z_s.size
    np.savez(OUT / f"{SECTION}.npz", sigma=rows[:, 0, :n], ri=rows[:, 1, :n], r_profile=rows[:, 1, n:],
             ro=rows[:, 2, :n], t=DT_SAMPLE * np.array(SAMPLES))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split(chr(10))[0])
    ap.add_argument("--only", choices=["runs", "report"], default=None)
    ap.add_argument("--scenes", nargs="+", default=list(SCENES))
    ap.add_argument("--levels", nargs="+", default=list(LEVELS))
    ap.add_argument("--variant", nargs=3, help=argparse.SUPPRESS)  # scene level healthy: one run in its own process
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    if args.variant:
        run(args.variant[0], args.variant[1], args.variant[2] == "1")
        return
    if args.only in (None, "runs") and not (OUT / f"{SECTION}.npz").exists():
        run_section()
    if args.only in (None, "runs"):
        for level in args.levels:
            for scene in args.scenes:
                for healthy in ("1", "0"):
                    if not (OUT / f"{_name(scene, level, healthy == '1')}.npz").exists():
                        subprocess.run([sys.executable, __file__, "--variant", scene, level, healthy], check=True)
    if args.only in (None, "report"):
        from patch_window_report import report

        report()


if __name__ == "__main__":
    main()
