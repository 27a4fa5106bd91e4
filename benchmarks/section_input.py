"""What the (r, z) section reads of a u_s that varies around the tube: gamma of the ring mean of u_s (before) or the
ring mean of gamma (colontwin.mechanics.activation.ActivationMean, now), measured two ways.

    python benchmarks/section_input.py                  # both measurements, then the doc part
    python benchmarks/section_input.py --only report    # the doc part from the stored outputs

*The wall* (`wall`): a tube activated on part of its circumference, uniform in z: u_s = 0.7 + 0.3 cos(theta)
('cos') or 1 on the patch's half and 0 on the other ('half', a tanh step of width 0.1 rad). `healthy_window`'s
mechanics (the section and the half window around the inactive patch, SectionWindow) with a window 10 cm past the
patch on each side (26 cm, [12, 38] cm: its middle is 13 cm from the ends it takes from the section), at three
levels; the section is fed each rule's value and the window the 3-D field; four continuation steps in the potential.
The 3-D answer is the window's ring mean at the sensor nearest its middle (z = 24.3 cm), the section's is at z = 4.9
cm (the same u_s: the tube is uniform in z). Shown: the section's inward displacement of the inner wall over the
window's, and the same for the Lame reading (the hoop stress); 'moved by the ends': how much the window's own
readings move between the two section inputs at its ends (what is left of the ends in the 3-D answer).

*The wake* (`wake`): 30 s of `non_cellularized`'s window EP (the scene's mesh, dt and cached 550 s warm-up) at
H = 0.1 s: at the section's stations distal of the mechanics' window, gamma of the cross-section mean of u_s (what the
section read before) against the cross-section mean of gamma (rel L2 over the stations and the record), by zone.

Outputs: benchmarks/section_input_outputs/results.json; the doc part docs/benchmarks/section_input.md; the rule's
error as a window-EP run states it, src/colontwin/coupling/section_rule.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUT = HERE / "section_input_outputs"
#: the window's levels: (layers, cm along z, aspect); the last is the patch scenes' default
LEVELS = ((2, 0.5, 2.0), (4, 0.25, 4.0), (6, 0.125, 8.0))
MARGIN = 10.0  # cm: the window past the patch on each side (the twin's 2.5 cm window's middle still moves with its ends)
CASES = {"cos": lambda th: 0.7 + 0.3 * np.cos(th), "half": lambda th: 0.5 * (1 + np.tanh(np.cos(th) / 0.1)),
         "uniform": lambda th: np.full_like(th, 0.6362)}  # the control: the discretisation's floor (both rules agree)
RULES = ("u_s", "gamma")  # gamma of the ring mean of u_s; the ring mean of gamma


def wall(cases: tuple[str, ...] = tuple(CASES)) -> list[dict]:
    """The wall's rows of ``cases`` at each level."""
    import dolfinx_solver  # noqa: F401

    from colontwin import scenes
    from colontwin.manometry import sensor_z
    from colontwin.mechanics.activation import ActivationMean
    from colontwin.mechanics.window import SectionWindow, window_bounds

    scene = scenes.load("healthy_window")
    params, patch = scene.mechanics_params(), scene.patch_spec()
    rows = []
    for n_r, h, aspect in LEVELS:
        sw = SectionWindow(params, patch, window=window_bounds(patch, MARGIN, 50.0), sensor_z=sensor_z(50.0), n_r=n_r,
                           mesh_size=h, aspect=aspect, mirror=True)
        try:
            theta = np.arctan2(sw.x_window[:, 1], sw.x_window[:, 0])
            i_mid, i_far = (int(np.argmin(np.abs(sw.sensor_z - z))) for z in (25.0, 5.0))
            rest = sw.get_state()
            for case, f in ((c, CASES[c]) for c in cases):
                ring = f(2.0 * np.pi * np.arange(720) / 720)[None, :]
                value = {"u_s": float(ring.mean()),
                         "gamma": float(ActivationMean(params)(ring, np.full(720, 1 / 720))[0])}
                row = {"layers": n_r, "h": h, "aspect": aspect, "case": case}
                for rule in RULES:
                    t0 = time.perf_counter()
                    for s in (0.25, 0.5, 0.75, 1.0):
                        sw.solve_values(np.full(sw.z_section.size, s * value[rule]), s * f(theta))
                    m = sw.measure()
                    row[rule] = {"u_section": value[rule], "r_window": float(m["r_inner"][i_mid]),
                                 "r_section": float(m["r_inner"][i_far]), "p_window": float(m["p_sensor"][i_mid]),
                                 "p_section": float(m["p_sensor"][i_far]), "wall_s": time.perf_counter() - t0}
                    sw.set_state(rest)
                rows.append(row)
                print(f"[section_input] wall {n_r} layers {h:g} cm {case}: {row}", flush=True)
        finally:
            sw.close()
    return rows


def wake(t_record: float = 30.0, H: float = 0.1) -> dict:
    import dolfinx_solver  # noqa: F401

    from colontwin import scenes
    from colontwin.mechanics.activation import gamma
    from colontwin.mechanics.window import window_bounds
    from colontwin.twin.specs import run_geometry
    from colontwin.twin.transfer import ep_component

    scene = scenes.load("non_cellularized")
    plan = scenes.resolve_plan(scene, "quick")
    geo = run_geometry(plan, scene)
    comp = ep_component(plan, scene, geo, patch_enabled=True, warmup=plan.warmup, sensor_z=np.array(plan.sensor_z))
    m = scene.mechanics
    try:
        ep = comp.ep
        mean = ep.cross_section_mean
        rec = []
        while ep.t < plan.warmup + t_record - 1e-9:
            ep.advance(ep.t + H)
            s = mean.samples(ep.window.u_s)
            u = np.einsum("zij,ij->z", s, mean.weights)
            g = np.einsum("zij,ij->z", gamma(s, m.beta1, m.beta2, m.V_th), mean.weights)
            rec.append((gamma(u, m.beta1, m.beta2, m.V_th), g))
    finally:
        comp.close()
    a = np.array(rec)
    z_b = window_bounds(scene.patch_spec(), float(m.window_margin), geo.length)[1]
    zones = {}
    for name, lo, hi in (("distal of the mechanics' window", z_b, geo.length), ("its first 5 cm", z_b, z_b + 5.0),
                         ("the last 10 cm", geo.length - 10.0, geo.length)):
        sel = (mean.z >= lo) & (mean.z <= hi)
        old, new = a[:, 0, sel], a[:, 1, sel]
        zones[name] = {"z": [float(lo), float(hi)], "rel_l2": float(np.linalg.norm(old - new) / np.linalg.norm(new)),
                       "max_abs": float(np.abs(old - new).max())}
    return {"t_record": t_record, "H": H, "dt": float(scene.ep.dt), "z_b": float(z_b), "zones": zones}


def report() -> None:
    from report import machine, write_part

    res = json.loads((OUT / "results.json").read_text())
    rows = ["| window (layers, cm along z, aspect) | u_s | section's value, gamma of the ring mean of u_s -> ring mean "
            "of gamma | inward displacement, section over window (before -> now) | Lame reading, section over window "
            "(before -> now) | window's readings moved by the ends (displacement, Lame) |", "|---|---|---|---|---|---|"]
    def ratio(r, rule, k):
        w, s = r[rule][f"{k}_window"], r[rule][f"{k}_section"]
        return (2.5 - s) / (2.5 - w) if k == "r" else (s / w if w else float("nan"))

    for r in res.get("wall", []):
        moved = (abs((2.5 - r["gamma"]["r_window"]) / (2.5 - r["u_s"]["r_window"]) - 1.0),
                 abs(r["gamma"]["p_window"] / r["u_s"]["p_window"] - 1.0))
        rows.append(f"| {r['layers']}, {r['h']:g}, {r['aspect']:g} | {r['case']} | {r['u_s']['u_section']:.4f} -> "
                    f"{r['gamma']['u_section']:.4f} | {ratio(r, 'u_s', 'r'):.3f} -> {ratio(r, 'gamma', 'r'):.3f} | "
                    f"{ratio(r, 'u_s', 'p'):.3f} -> {ratio(r, 'gamma', 'p'):.3f} | {moved[0]:.1%}, {moved[1]:.1%} |")
    w = res.get("wake")
    wake = "" if w is None else (
        f"*The wake* ({w['t_record']:g} s of non_cellularized's window EP at dt = {w['dt']:g} s, sampled every "
        f"{w['H']:g} s; the mechanics' window ends at z = {w['z_b']:g} cm): gamma of the cross-section mean of u_s "
        "against the cross-section mean of gamma, rel L2 (largest difference of gamma): "
        + "; ".join(f"{k} (z {v['z'][0]:g}-{v['z'][1]:g} cm) {v['rel_l2']:.1%} ({v['max_abs']:.3f})"
                    for k, v in w["zones"].items()) + ".")
    doc = __doc__.split("\n\n")
    text = f"""# What the section reads of a u_s that varies around the tube

Generated by `benchmarks/section_input.py` ({machine()}). {chr(10).join(doc[0].splitlines())}

{doc[2]}

{chr(10).join(rows)}

{doc[3]}

{wake}

Reading: where the wave depends on the angle, gamma's threshold makes gamma of the ring mean a different input from
the ring mean of gamma at leading order (a ring half at rest and half active has its mean u_s at V_th, no
activation). Reading the ring mean of gamma, the section's inner wall moves within {_span(res, 'r')} of the 3-D wall's
ring mean and its Lame reading is within {_span(res, 'p', 'cos')} ('cos') and {_span(res, 'p', 'half')} ('half') of
the 3-D one; reading gamma of the ring mean it is {_span(res, 'r', 'cos', 'u_s')} off in displacement and
{_span(res, 'p', 'cos', 'u_s')} in Lame ('cos') or does not move ('half'). What is left is the coupling of the
wall's modes in the angle at finite strain: largest for the step in the angle. Where the wave does not depend on the
angle the two rules agree: the control ('uniform') puts the discretisation's floor at {_span(res, 'r', 'uniform', digits=2)}
(displacement) and {_span(res, 'p', 'uniform')} (Lame), below the rule's error at every level.
"""
    write_part("section_input", text)
    store(res)


def _range(res: dict, k: str, case: str | None = None, rule: str = "gamma") -> list[float]:
    """[min, max] over the levels (and the cases but the control) of |section / window - 1| of reading ``k`` ('r'
    or 'p') with the section on ``rule``; [] without rows."""
    off = []
    for r in res.get("wall", []):
        if r["case"] == case or (case is None and r["case"] != "uniform"):  # the control is not a case of the rule
            g = r[rule]
            w, s = g[f"{k}_window"], g[f"{k}_section"]
            off.append(abs(((2.5 - s) / (2.5 - w) if k == "r" else s / w) - 1.0))
    return [min(off), max(off)] if off else []


def _span(res: dict, k: str, case: str | None = None, rule: str = "gamma", digits: int = 1) -> str:
    off = _range(res, k, case, rule)
    return f"{off[0]:.{digits}%}-{off[1]:.{digits}%}" if off else "-"


def store(res: dict) -> dict:
    """The rule's measured error as a run states it (colontwin.coupling.expected.SECTION_RULE): written next to
    the expected-error module."""
    from colontwin.coupling.expected import SECTION_RULE

    table = {"source": "benchmarks/section_input.py (docs/benchmarks/section_input.md)",
             "covers": ("the (r, z) section's inward displacement of the inner wall and its Lame reading against the "
                        "ring mean of a 26 cm 3-D window, for u_s uniform in z and varying in the angle "
                        f"('cos': 0.7 + 0.3 cos(theta); 'half': a step, half the ring active), window levels "
                        f"{', '.join(str(lv[0]) for lv in LEVELS)} layers; relative, |section / window - 1|"),
             "displacement_rel": _range(res, "r"), "lame_rel": {c: _range(res, "p", c) for c in ("cos", "half")},
             "floor": {"displacement_rel": _range(res, "r", "uniform"), "lame_rel": _range(res, "p", "uniform")},
             "before": {"displacement_rel": _range(res, "r", "cos", "u_s"), "lame_rel": _range(res, "p", "cos", "u_s")}}
    SECTION_RULE.write_text(json.dumps(table, indent=1) + "\n")
    return table


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("wall", "wake", "report"))
    ap.add_argument("--cases", nargs="+", choices=tuple(CASES), default=tuple(CASES),
                    help="the wall's cases to (re)run; the stored rows of the others are kept")
    args = ap.parse_args()
    OUT.mkdir(exist_ok=True)
    path = OUT / "results.json"
    res = json.loads(path.read_text()) if path.exists() else {}
    if args.only in (None, "wall"):
        rows = [r for r in res.get("wall", []) if r["case"] not in args.cases] + wall(tuple(args.cases))
        res["wall"] = sorted(rows, key=lambda r: ([lv[0] for lv in LEVELS].index(r["layers"]), list(CASES).index(r["case"])))
        path.write_text(json.dumps(res, indent=1))
    if args.only in (None, "wake"):
        res["wake"] = wake()
        path.write_text(json.dumps(res, indent=1))
    report()
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    sys.exit(main())
