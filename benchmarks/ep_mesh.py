"""EP on a finer mesh than the mechanics, checked at the EP level first: the healthy scene's slow wave at the 36 HRM
sensors on the quick, default and fine geometry presets, after the same (cached) 550 s warm-up.

    .venv/bin/python benchmarks/ep_mesh.py [--presets quick,default,fine] [--t-end 20] [--rerun]

Each preset runs the EP component the twin runs (:class:`colontwin.twin.components.EPComponent`: the healthy
scene's EP parameters, the meshed but disabled patch, the warm-up from the cache) for T = 20 s after the warm-up,
dt = 0.1 s, and records the ring means of u_s and u_i at mid-wall at the sensors every step (into
``out/ep_mesh/<preset>.npz``, reused unless ``--rerun``). Against the finest preset:

* activation times: upward crossings of u_s = 0.5 (the mechanics' V_th) by the ring mean, linearly interpolated
  between steps; every crossing is paired with the nearest one on the finest mesh; the shift is t - t_finest (s);
* rel L2 of the u_s ring-mean traces over sensors x steps with t in [2, T] s (the front's window).

When the front's EP-mesh variants have run (``benchmarks/front.py --only q-P2-H0.4-epd,q-P1-H0.4-epd``), the
coupled comparison is added with front.py's own error measures (imported): Lame and catheter errors of quick P2/P1
(and P1/P1) mechanics with the EP on the quick mesh against the EP on the default mesh, and the time shift of the inner radius traces at the sensors
against the reference's. Writes the section "ep_mesh" of docs/benchmarks/ep.md and docs/figures/ep_mesh.png.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import dolfinx_solver  # noqa: F401

import numpy as np
from ep_common import cached_run, figure_path, machine, write_section

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "ep_mesh"
T_SKIP, V_TH = 2.0, 0.5
log = logging.getLogger("ep_mesh")


def run_ep(preset: str, t_end: float, rerun: bool = False) -> dict:
    """The healthy scene's EP on ``preset`` for ``t_end`` s after the warm-up: t (s), u_s, u_i ring means at the
    sensors (steps x 36), the node count and timings (s)."""
    path = OUT / f"{preset}.npz"
    out = cached_run(path, t_end, rerun)
    if out is not None:
        return out
    from colontwin import scenes
    from colontwin.geometry import build_preset
    from colontwin.manometry import sensor_z
    from colontwin.twin.components import EPComponent

    scene = scenes.load("healthy_3d")
    t0 = time.perf_counter()
    geo = build_preset(preset, patch=scene.patch_spec())
    t1 = time.perf_counter()
    ep = EPComponent(geo, scene.ep.as_dict(), patch_enabled=scene.patch.patch_enabled, warmup=scene.run.warmup,
                     sensor_z=sensor_z(geo.length))
    t2 = time.perf_counter()
    dt = ep.dt
    n = int(round(t_end / dt))
    t = np.arange(n + 1) * dt
    us, ui = np.empty((n + 1, 36)), np.empty((n + 1, 36))
    us[0], ui[0] = ep.blocks["u_s_sensor"], ep.blocks["u_i_sensor"]
    t3 = time.perf_counter()
    for k in range(n):
        ep.step(t[k], dt)
        us[k + 1], ui[k + 1] = ep.blocks["u_s_sensor"], ep.blocks["u_i_sensor"]
    t4 = time.perf_counter()
    out = {"t": t, "u_s": us, "u_i": ui, "n_nodes": np.array(ep.ep.n_nodes), "mesh_s": np.array(t1 - t0),
           "setup_s": np.array(t2 - t1), "step_s": np.array((t4 - t3) / n)}
    ep.close()
    OUT.mkdir(parents=True, exist_ok=True)
    np.savez(path, **out)
    log.info("%s: %d nodes, mesh %.1f s, set-up + warm-up %.1f s, %.2f ms per step", preset, out["n_nodes"],
             t1 - t0, t2 - t1, 1e3 * out["step_s"])
    return out


def activation_times(t: np.ndarray, u: np.ndarray, level: float = V_TH) -> list[np.ndarray]:
    """Per sensor (column of ``u``), the times (s) of the upward crossings of ``level``, linear in time."""
    res = []
    for j in range(u.shape[1]):
        a, b = u[:-1, j], u[1:, j]
        k = np.flatnonzero((a < level) & (b >= level))
        res.append(t[k] + (level - a[k]) / (b[k] - a[k]) * (t[k + 1] - t[k]))
    return res


def shifts(times: list[np.ndarray], ref: list[np.ndarray], max_gap: float = 5.0) -> np.ndarray:
    """t - t_ref (s) for every crossing paired with the nearest reference crossing of the same sensor (within
    ``max_gap`` s; the slow-wave period is ~10 s)."""
    out = []
    for a, b in zip(times, ref):
        for x in a:
            if b.size:
                d = x - b[np.argmin(np.abs(b - x))]
                if abs(d) <= max_gap:
                    out.append(d)
    return np.array(out)


def compare(runs: dict[str, dict], against: str | None = None) -> list[dict]:
    """One row per run against the run ``against`` (default the last, the finest)."""
    names = list(runs)
    finest = runs[names[-1] if against is None else against]
    ref_times = activation_times(finest["t"], finest["u_s"])
    keep = finest["t"] >= T_SKIP - 1e-9
    rows = []
    for name in names:
        r = runs[name]
        d = shifts(activation_times(r["t"], r["u_s"]), ref_times)
        rel = np.linalg.norm(r["u_s"][keep] - finest["u_s"][keep]) / np.linalg.norm(finest["u_s"][keep])
        rows.append({"preset": name, "n_nodes": int(r["n_nodes"]), "step_ms": 1e3 * float(r["step_s"]),
                     "setup_s": float(r["setup_s"]), "crossings": int(d.size),
                     "shift_mean": float(d.mean()) if d.size else float("nan"),
                     "shift_max": float(np.abs(d).max()) if d.size else float("nan"), "rel_l2": float(rel)})
    return rows


def coupled_rows() -> list[dict]:
    """The front's quick rows (P2/P1 at H = 0.4 and 0.8 s, P1/P1 at 0.4 s) with the EP on quick and on default, by
    front.py's measures, for each whose EP-mesh variant has run."""
    import front

    def done(name: str) -> bool:
        path = front.OUT / name / "summary.json"
        return path.exists() and json.loads(path.read_text()).get("status") == "completed"

    pairs = [p for base in ("q-P2-H0.4", "q-P2-H0.8", "q-P1-H0.4") for p in ((base, "quick"), (f"{base}-epd", "default"))
             if done(f"{base}-epd") and done(base)]
    t_ref, lame_ref = front.read_map(front.REFERENCE / "hrm_lame.csv")
    _, cath_ref = front.read_map(front.REFERENCE / "hrm_catheter.csv")
    r_ref = np.loadtxt(front.REFERENCE / "radii.csv", delimiter=",", skiprows=1, ndmin=2)
    rows = []
    for name, ep_preset in pairs:
        out = front.OUT / name
        s = json.loads((out / "summary.json").read_text())
        t, cath = front.read_map(out / "hrm.csv")
        _, lame = front.read_map(out / "hrm_lame.csv")
        radii = np.loadtxt(out / "radii.csv", delimiter=",", skiprows=1, ndmin=2)
        rows.append({"name": name, "ep": ep_preset, "cost": front.loop_seconds(s) / s["t_end_s"],
                     "ep_share": s["timings"].get("ep_s", 0.0) / max(front.loop_seconds(s), 1e-12),
                     "lame": front.errors(t, lame, t_ref, lame_ref), "catheter": front.errors(t, cath, t_ref, cath_ref),
                     "r_shift": r_shift(radii, r_ref)})
    return rows


def r_shift(radii: np.ndarray, r_ref: np.ndarray, max_lag: float = 2.0, step: float = 0.02) -> dict:
    """Timing of the wall motion against the reference, per sensor: the lag tau (s, on a grid of ``step`` within
    +-``max_lag``) that minimises ||r_i(t) - r_i,ref(t + tau)|| over t in [T_SKIP + max_lag, T - max_lag] (the
    reference interpolated linearly); the shift is -tau (negative: the run's wall moves earlier)."""
    n = (radii.shape[1] - 1) // 2  # t, r_inner x 36, r_outer x 36
    t = radii[:, 0]
    keep = (t >= T_SKIP + max_lag - 1e-9) & (t <= r_ref[-1, 0] - max_lag + 1e-9)
    lags = np.arange(-max_lag, max_lag + 1e-9, step)
    shift = np.empty(n)
    for j in range(n):
        ref = [np.interp(t[keep] + tau, r_ref[:, 0], r_ref[:, 1 + j]) for tau in lags]
        cost = [np.sum((radii[keep, 1 + j] - r) ** 2) for r in ref]
        shift[j] = -lags[int(np.argmin(cost))]
    return {"mean": float(shift.mean()), "max": float(np.abs(shift).max()), "per_sensor": shift.round(3).tolist()}


def mechanics_check(steps: int = 25, H: float = 0.4) -> list[dict]:
    """Whether the EP mesh changes the mechanics' work: quick P1/P1 mechanics driven for ``steps`` steps of ``H``
    (s) by the EP on quick, on default, and on quick again, back to back (the repeat shows the machine's load
    noise); Newton iterations, factorisations, GMRES iterations and solve seconds summed over the steps."""
    from colontwin import scenes
    from colontwin.coupling.scene import inprocess_components

    rows = []
    for ep_mesh in ("same", "default", "same"):
        scene = scenes.load("healthy_3d", {"mechanics": {"element": "P1P1"}, "ep": {"mesh_preset": ep_mesh},
                                        "lumen": {"coupling": "off"}})
        steppers, _ = inprocess_components(scenes.resolve_plan(scene, "quick"), scene)
        try:
            ep, mech = steppers[0].component, steppers[1].component
            tot = {"ep": "quick" if ep_mesh == "same" else ep_mesh, "newton": 0, "factorizations": 0, "krylov": 0,
                   "solve_s": 0.0}
            for k in range(steps):
                ep.step(k * H, H)
                r = mech.mech.solve(ep.blocks["u_s"][mech.perm])
                tot["newton"] += r.iterations
                tot["factorizations"] += r.factorizations
                tot["krylov"] += r.krylov_iterations
                tot["solve_s"] += r.seconds
        finally:
            for st in steppers:
                st.close()
        log.info("mechanics with the EP on %s: %s", tot["ep"], tot)
        rows.append(tot)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "mechanics.json").write_text(json.dumps(rows, indent=1))
    return rows


def figure(runs: dict[str, dict], path: Path, sensors=(8, 15, 22)) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(sensors), 1, figsize=(9, 2.1 * len(sensors)), sharex=True, constrained_layout=True)
    from colontwin.manometry import sensor_z

    z = sensor_z(50.0)
    for ax, k in zip(axes, sensors):
        for name, r in runs.items():
            ax.plot(r["t"], r["u_s"][:, k - 1], lw=1.0, label=name)
        ax.axhline(V_TH, color="0.7", lw=0.7, ls="--")
        ax.set_ylabel(f"u_s, z = {z[k - 1]:.1f} cm", fontsize=8)
    axes[0].legend(fontsize=7, loc="upper right", title="EP mesh", title_fontsize=7)
    axes[-1].set_xlabel("t after the 550 s warm-up (s)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(rows: list[dict], vs_default: list[dict], crows: list[dict], t_end: float, fig: Path) -> None:
    finest = rows[-1]["preset"]
    lines = ["## EP mesh: the healthy slow wave at the sensors on quick, default and fine", "",
             f"`benchmarks/ep_mesh.py` ({machine()}): the healthy scene's EP component after the cached 550 s "
             f"warm-up, then T = {t_end:g} s with dt = 0.1 s on each preset (the same tube and patch geometry); ring "
             f"means of u_s at mid-wall at the 36 sensors every step, compared with the finest ({finest}). "
             f"Activation: upward crossings of u_s = {V_TH} (V_th), each paired with the nearest one on {finest}; "
             f"rel L2 of the u_s traces over t in [{T_SKIP:g}, {t_end:g}] s.", "",
             "| EP mesh | P1 nodes | step (ms) | set-up + warm-up (s) | crossings | mean shift (s) | max abs shift (s) | "
             "u_s rel L2 |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['preset']} | {r['n_nodes']} | {r['step_ms']:.1f} | {r['setup_s']:.0f} | {r['crossings']} | "
                     f"{r['shift_mean']:+.3f} | {r['shift_max']:.3f} | {r['rel_l2']:.3f} |")
    for r in vs_default:
        lines.append(f"| {r['preset']} against default | | | | {r['crossings']} | {r['shift_mean']:+.3f} | "
                     f"{r['shift_max']:.3f} | {r['rel_l2']:.3f} |")
    lines += ["", "Set-up + warm-up is a cache hit where it is a few seconds (the first run of a mesh computes 5500 EP "
              "steps). 'against default': the same measures with the default mesh (the reference's EP mesh) in place "
              "of the finest. Negative shifts: that mesh's wave arrives earlier (it conducts faster: consistent "
              "mass overestimates the CV on coarse meshes, section cv)."]
    if crows:
        lines += ["", "Coupled (front.py's measures against `benchmarks/reference/healthy`, default mesh P2/P1 H = 0.2 s): "
                  "quick mechanics (P2/P1, P1/P1), T = 20 s, with the EP on the quick mesh and on the default mesh "
                  "(`[ep] mesh_preset = \"default\"`, u_s transferred to the mechanics nodes each step, "
                  "docs/model.md, Coupling). r_i shift: per sensor, the time shift of the inner-radius trace "
                  "that best matches the reference's (least squares over t in [4, 18] s, 0.02 s grid; negative: "
                  "earlier), mean and largest magnitude over the sensors. The wall times of a pair are of different runs "
                  "(another machine load; the -epd rows ran after Eisenstat-Walker forcing became the default): "
                  "the EP share and the same-load check below say what the EP mesh costs.", "",
                  "| variant | EP mesh | wall s / sim s | EP share | Lame rel L2 | Lame peak | catheter rel L2 | "
                  "catheter peak | r_i shift mean / max (s) |", "|---|---|---|---|---|---|---|---|---|"]
        for r in crows:
            lines.append(f"| {r['name']} | {r['ep']} | {r['cost']:.1f} | {100 * r['ep_share']:.2f} % | "
                         f"{r['lame']['rel_l2']:.3f} | {r['lame']['peak']:.3f} | {r['catheter']['rel_l2']:.3f} | "
                         f"{r['catheter']['peak']:.3f} | {r['r_shift']['mean']:+.2f} / "
                         f"{r['r_shift']['max']:.2f} |")
    mech = OUT / "mechanics.json"
    if mech.exists():
        m = json.loads(mech.read_text())
        cols = [" / ".join(str(round(r[k], 1 if k == "solve_s" else None)) for r in m)
                for k in ("newton", "factorizations", "krylov", "solve_s")]
        lines += ["", "Does the EP mesh change the mechanics' work? (`--mechanics`: quick P1/P1 mechanics, 25 steps of "
                  "H = 0.4 s after the warm-up, driven by the EP on " + " / ".join(r["ep"] for r in m) + ", back to "
                  f"back): Newton iterations {cols[0]}, factorisations {cols[1]}, GMRES iterations {cols[2]}, "
                  f"solve seconds {cols[3]} (the repeat on quick shows the load noise of the shared machine)."]
    lines += ["", f"![u_s ring means at three sensors on the three EP meshes](../figures/{fig.name})"]
    write_section("ep_mesh", "\n".join(lines))
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "ep_mesh.json").write_text(json.dumps({"ep": rows, "coupled": crows}, indent=1))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="quick,default,fine", help="comma-separated, coarsest first")
    ap.add_argument("--t-end", type=float, default=20.0)
    ap.add_argument("--rerun", action="store_true")
    ap.add_argument("--mechanics", action="store_true", help="also run the mechanics-work check (a few minutes)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="[ep_mesh] %(message)s")
    runs = {p: run_ep(p, args.t_end, args.rerun) for p in args.presets.split(",")}
    rows = compare(runs)
    vs_default = compare({p: r for p, r in runs.items() if p != "default"} | {"default": runs["default"]},
                         "default") if "default" in runs and len(runs) > 1 else []
    for r in rows:
        log.info("%s", r)
    if args.mechanics:
        mechanics_check()
    crows = coupled_rows()
    for r in crows:
        log.info("%s", r)
    fig = figure_path("ep_mesh.png")
    figure(runs, fig)
    report(rows, [r for r in vs_default if r["preset"] != "default"], crows, args.t_end, fig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
