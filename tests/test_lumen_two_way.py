"""Two-way lumen coupling: the loop's strongly coupled group, the wall's follower load from the lumen pressure, and
the iterated (mechanics, lumen) pair against a monolithic reference (docs/model/coupling.md, 'Two-way coupling').

* Unit (toy components): a linear spring wall r = r0 - a(t) s + p / k and a linear resistive lumen
  p = B (r_prev - r) / H iterated by the loop's strong group equal the monolithic solution of each step; IQN-ILS
  needs fewer evaluations than plain relaxation (omega = 1); a gain above 1 makes plain relaxation diverge, and the
  step then fails (rollback, H/2) into a CouplingError with the group's text, states restored, nothing NaN.
* Follower load: p_lumen_profile = 0 leaves the mechanics as without the input; a positive profile inflates the
  wall where it acts and cancels the rest-state skip.
* Physics (small structured tube, P1/P1, uniform activation ramp, both lumen ends closed by equal compliant
  chambers, so that for a uniform squeeze and a nearly inviscid content the lumen pressure is uniform): the iterated
  pair agrees within 1 % with the monolithic scalar problem
  pi (R(p, u_s)^2 - r_prev^2) L + 2 C (p - p_prev) = 0 per step, R(p, u_s) the wall's pressure-radius relation from
  static solves of the same mechanics at uniform pressures, interpolated.
* A viscosity beyond the documented limit: a clear CouplingError naming the viscosity, H and the limit.
* Both backends: two toy field FMUs closed into a strong group through the fmpy master (FMU states restored every
  iteration, foreign host) equal the in-process loop bit for bit, iteration counts included.
"""

import math
import re
from types import SimpleNamespace

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from colontwin.coupling import CoupledLoop, CouplingError, Link, StrongGroup
from colontwin.coupling.acceleration import IQNILS, Aitken, Relaxation
from colontwin.coupling.inprocess import ComponentStepper
from colontwin.fmi.component import Block, BlockComponent

M = 10


# --- unit: the strong group on toy components --------------------------------------------------------------------
def toy_lumen_matrix(gain: float, k: float, H: float) -> np.ndarray:
    """B = c K^-1 (K the Dirichlet Laplacian of M stations), scaled so that ||B|| / (k H) = gain."""
    K = 2 * np.eye(M) - np.eye(M, k=1) - np.eye(M, k=-1)
    B = np.linalg.inv(K)
    return B * gain * k * H / np.linalg.eigvalsh(B).max()


class ToyWall(BlockComponent):
    """r = r0 - a(t) s + p / k (cm), a(t) = 0.1 t: a linear tube law with an active squeeze s(z)."""

    def __init__(self, k: float):
        super().__init__([Block("p", M, "input"), Block("r", M, "output")])
        self.k, self.t, self.s = k, 0.0, np.sin(np.linspace(0.3, 2.8, M))
        self.blocks["r"][:] = 2.5

    def radius(self, t, p):
        return 2.5 - 0.1 * t * self.s + p / self.k

    def step(self, t, H):
        self.t = t + H
        self.blocks["r"][:] = self.radius(self.t, self.blocks["p"])

    def get_state(self):
        return {"t": self.t}

    def set_state(self, state):
        self.t = state["t"]


class ToyLumen(BlockComponent):
    """p = B (r_prev - r) / H (kPa): a linear resistive lumen with the previous radii as state."""

    def __init__(self, B):
        super().__init__([Block("r", M, "input"), Block("p", M, "output")])
        self.B, self.r_prev = B, np.full(M, 2.5)

    def step(self, t, H):
        self.blocks["p"][:] = self.B @ (self.r_prev - self.blocks["r"]) / H
        self.r_prev = self.blocks["r"].copy()

    def get_state(self):
        return {"r_prev": self.r_prev.copy()}

    def set_state(self, state):
        self.r_prev = state["r_prev"].copy()


TOY_LINKS = [Link("wall", "r", "lumen", "r"), Link("lumen", "p", "wall", "p")]


def toy_loop(gain, accelerator, *, k=2.0, H=0.4, max_halvings=0, describe=None):
    B = toy_lumen_matrix(gain, k, H)
    comps = [ComponentStepper("wall", ToyWall(k)), ComponentStepper("lumen", ToyLumen(B))]
    group = StrongGroup(("wall", "lumen"), TOY_LINKS[1], accelerator, describe)
    return CoupledLoop(comps, TOY_LINKS, strong=group, max_halvings=max_halvings), B


def monolithic(B, k, H, steps):
    """Per step: (I + B / (k H)) p = B (r_prev - r0 + a s) / H, then r from the tube law."""
    wall, r_prev, out = ToyWall(k), np.full(M, 2.5), []
    for n in range(1, steps + 1):
        rhs = B @ (r_prev - wall.radius(n * H, np.zeros(M))) / H
        p = np.linalg.solve(np.eye(M) + B / (k * H), rhs)
        r_prev = wall.radius(n * H, p)
        out.append((p, r_prev))
    return out


@pytest.mark.parametrize("gain", [0.8, 3.0])
def test_strong_group_converges_to_the_monolithic_solution(gain):
    counts = {}
    kinds = {"iqn-ils": IQNILS, "aitken": Aitken} if gain > 1 else {"iqn-ils": IQNILS, "aitken": Aitken,
                                                                     "none": Relaxation}
    for name, kind in kinds.items():
        loop, B = toy_loop(gain, lambda kind=kind: kind(tol=1e-11, max_iter=200))
        ref = monolithic(B, 2.0, 0.4, 3)
        for p_ref, r_ref in ref:
            loop.step(0.4)
            p, r = loop.by_name["lumen"].get_block("p"), loop.by_name["wall"].get_block("r")
            assert np.abs(p - p_ref).max() < 1e-9 * np.abs(p_ref).max(), name
            assert np.abs(r - r_ref).max() < 1e-10, name
            # the wall's input is the accepted iterate: the pair is consistent to the tolerance
            assert np.abs(loop.by_name["wall"].get_block("p") - p).max() < 1e-9 * np.abs(p).max()
        st = loop.stats
        assert st.steps["coupling_steps"] == 3 and len(st.coupling_history) == 3
        assert st.steps["coupling_iterations"] == sum(n for _, _, n in st.coupling_history)
        counts[name] = st.steps["coupling_iterations"]
    assert counts["iqn-ils"] <= 3 * (M + 2)
    if "none" in counts:
        assert counts["iqn-ils"] < counts["none"] / 2 and counts["aitken"] < counts["none"]


def test_a_diverging_group_fails_the_step_clearly():
    loop, _ = toy_loop(3.0, lambda: Relaxation(tol=1e-10, max_iter=40), max_halvings=1,
                       describe=lambda H, why: f"toy coupling at H = {H:g} s: {why}; limit: gain < 1")
    wall = loop.by_name["wall"]
    with pytest.raises(CouplingError, match=r"after 1 halvings.*toy coupling at H = 0.2 s.*limit: gain < 1"):
        loop.step(0.4)
    # rolled back to the start: no NaN, nothing advanced
    assert loop.t == 0.0 and wall.component.t == 0.0 and loop.stats.steps["rollbacks"] == 2
    assert loop.stats.steps["coupling_failures"] == 2 and np.all(np.isfinite(wall.get_block("p")))
    assert np.all(loop.by_name["lumen"].component.r_prev == 2.5)


def test_strong_group_is_validated():
    comps = [ComponentStepper(n, ToyWall(1.0)) for n in ("a", "b", "c")]
    links = [Link("a", "r", "b", "p"), Link("b", "r", "c", "p"), Link("c", "r", "a", "p")]
    with pytest.raises(ValueError, match="consecutive"):
        CoupledLoop(comps, links, strong=StrongGroup(("a", "c"), links[2], Relaxation))
    with pytest.raises(ValueError, match="backwards"):
        CoupledLoop(comps, links, strong=StrongGroup(("a", "b"), links[0], Relaxation))


# --- the wall: small structured tube, prescribed uniform activation ----------------------------------------------
L_TUBE, M_TUBE, C_END = 4.0, 8, 5.0  # cm, stations, cm^3/kPa per closed end
H_STEP = 0.4


def us_ramp(t):
    """Uniform SMC potential (-): from the activation threshold 0.5 up by 0.125 per s."""
    return 0.5 + 0.125 * t


class UniformDrive(BlockComponent):
    """Prescribed uniform u_s(t) at the wall's nodes (stands in for ColonEP)."""

    def __init__(self, n: int):
        super().__init__([Block("u_s", n, "output")])
        self.t = 0.0

    def step(self, t, H):
        self.t = t + H
        self.blocks["u_s"][:] = us_ramp(self.t)

    def get_state(self):
        return {"t": self.t}

    def set_state(self, state):
        self.t = state["t"]
        self.blocks["u_s"][:] = us_ramp(self.t) if self.t > 0 else 0.0


def small_wall(lumen_load: bool):
    from colontwin.lumen import cell_centres
    from colontwin.manometry import sensor_z
    from colontwin.mechanics.testing import structured_tube, tube_fibres
    from colontwin.twin.components import MechanicsComponent

    mesh, ft = structured_tube(2.5, 3.0, L_TUBE, 1, 16, 4)
    geo = SimpleNamespace(mesh=mesh, cell_tags=None, facet_tags=ft, inner_radius=2.5, outer_radius=3.0)
    return MechanicsComponent(geo, {"element": "P1P1"}, sensor_z=sensor_z(L_TUBE),
                              z_profile=cell_centres(L_TUBE, M_TUBE), lumen_load=lumen_load,
                              fibres=tube_fibres(mesh))


def closed_lumen(**kw):
    from colontwin.manometry import sensor_z
    from colontwin.twin.components import LumenComponent

    params = {"n_profile": M_TUBE, "viscosity": 0.01, "catheter_radius": 0.0, "proximal_end": "closed",
              "distal_end": "closed", "proximal_compliance": C_END, "distal_compliance": C_END, **kw}
    return LumenComponent(L_TUBE, 2.5, params, sensor_z=sensor_z(L_TUBE)), params


def tube_pair(acceleration="iqn-ils", max_halvings=0, **lumen_kw):
    from colontwin.coupling.scene import two_way_group
    from colontwin.twin.specs import TWO_WAY_LINK

    wall = small_wall(True)
    lumen, params = closed_lumen(**lumen_kw)
    comps = [ComponentStepper("Drive", UniformDrive(wall.blocks["u_s"].size)),
             ComponentStepper("ColonMechanics", wall, "mechanics"), ComponentStepper("ColonLumen", lumen, "lumen")]
    links = [Link("Drive", "u_s", "ColonMechanics", "u_s"), Link("ColonMechanics", "r_profile", "ColonLumen",
                                                                  "r_profile"), Link(*TWO_WAY_LINK)]
    group = two_way_group({**params, "acceleration": acceleration, "coupling_tol": 1e-6}, H=H_STEP, length=L_TUBE,
                          inner_radius=2.5, wall_thickness=0.5, mu=2.5)
    return CoupledLoop(comps, links, strong=group, max_halvings=max_halvings)


def test_zero_lumen_pressure_leaves_the_wall_unchanged():
    plain, loaded = small_wall(False), small_wall(True)
    assert "p_lumen_profile" not in plain.blocks and loaded.blocks["p_lumen_profile"].size == M_TUBE
    for wall in (plain, loaded):  # at rest the solve is skipped with or without the (zero) lumen load
        wall.step(0.0, H_STEP)
        assert wall.scalars["skipped"]
    for wall in (plain, loaded):
        wall.blocks["u_s"][:] = 0.6
        wall.step(0.0, H_STEP)
    assert np.abs(plain.blocks["displacement"] - loaded.blocks["displacement"]).max() < 1e-13
    assert np.array_equal(plain.blocks["r_profile"], loaded.blocks["r_profile"]) or \
        np.abs(plain.blocks["r_profile"] - loaded.blocks["r_profile"]).max() < 1e-13
    # a lumen pressure at rest: no skip, the wall inflates most where the pressure acts (the distal half)
    loaded.blocks["u_s"][:] = 0.0
    loaded.blocks["p_lumen_profile"][:] = np.where(np.arange(M_TUBE) >= M_TUBE // 2, 0.2, 0.0)
    loaded.step(0.0, H_STEP)
    r = loaded.blocks["r_profile"]
    assert not loaded.scalars["skipped"] and r.min() > 2.5 and r[-1] - 2.5 > 2 * (r[0] - 2.5)
    plain.close()
    loaded.close()


def wall_volume_relation(u_values, brackets):
    """V(p) (cm^3, content volume pi sum r_i^2 w_i) per activation from static solves of the same wall at five
    uniform pressures p0 (the parameter, not the lumen input) spanning each bracket (kPa); returns
    [(pressures, CubicSpline in p)]."""
    from scipy.interpolate import CubicSpline

    wall, out = small_wall(False), []
    w = L_TUBE / M_TUBE
    for us, (lo, hi) in zip(u_values, brackets):
        pressures, vols = np.linspace(lo, hi, 5), []
        for p in pressures:
            wall.update_params({"p0": float(p)})
            wall.blocks["u_s"][:] = us
            wall.step(0.0, H_STEP)
            vols.append(math.pi * np.sum(wall.blocks["r_profile"] ** 2) * w)
        out.append((pressures, CubicSpline(pressures, vols)))
    wall.close()
    return out


def test_iterated_pair_matches_the_monolithic_uniform_squeeze():
    from scipy.optimize import brentq

    steps = 3
    loop = tube_pair()
    rows = []
    for _ in range(steps):
        loop.step(H_STEP)
        p = loop.by_name["ColonLumen"].get_block("p_profile")
        r = loop.by_name["ColonMechanics"].get_block("r_profile")
        rows.append((loop.t, p, r))
        # the premise of the scalar reference: a uniform squeeze of a nearly inviscid content, uniform pressure
        assert np.ptp(p) < 1e-3 * abs(p.mean()) and np.ptp(r) < 0.05 * (2.5 - r.mean())
    its = [n for _, _, n in loop.stats.coupling_history]
    assert loop.stats.steps["rollbacks"] == 0 and max(its) <= 12
    for c in loop.components:
        c.close()

    # the reference's interpolation nodes span +-0.1 kPa around the pair's pressure; its root must lie inside
    V = wall_volume_relation([us_ramp(t) for t, _, _ in rows], [(p.mean() - 0.1, p.mean() + 0.1) for _, p, _ in rows])
    v_prev, p_prev = math.pi * 2.5**2 * L_TUBE, 0.0
    for (t, p, r), (pressures, Vn) in zip(rows, V):
        # content volume + chamber volumes conserved: V(p) - V_prev + 2 C (p - p_prev) = 0
        def balance(q, Vn=Vn, v_prev=v_prev, p_prev=p_prev):
            return Vn(q) - v_prev + 2 * C_END * (q - p_prev)

        p_ref = brentq(balance, pressures[0], pressures[-1], xtol=1e-12)
        r_ref = math.sqrt(float(Vn(p_ref)) / (math.pi * L_TUBE))
        assert p_ref > 0.02  # the squeeze pressurises the chambers
        assert abs(p.mean() - p_ref) < 0.01 * p_ref, (t, p.mean(), p_ref)
        r_mean = math.sqrt(np.mean(r**2))
        assert abs(r_mean - r_ref) < 0.01 * (2.5 - r_ref), (t, r_mean, r_ref)
        v_prev, p_prev = float(Vn(p_ref)), p_ref


def test_viscosity_beyond_the_limit_is_a_clear_error():
    from colontwin.lumen.two_way import TWO_WAY_LIMIT

    # open ends: the squeezed content must leave the 4 cm tube within H; at 1e9 Pa s (estimated gain 3e6) the
    # quasi-Newton iterate overshoots into a wall the mechanics cannot solve: the step fails, clearly
    loop = tube_pair(viscosity=1e9, proximal_end="open", distal_end="open")
    with pytest.raises(CouplingError) as err:
        loop.step(H_STEP)
    text = str(err.value)
    assert "viscosity = 1e+09 Pa s" in text and "H = 0.4 s" in text and TWO_WAY_LIMIT in text, text
    assert re.search(r"\bnan\b", text, re.IGNORECASE) is None, text  # (a SNES reason may say NANORINF)
    mech, lumen = loop.by_name["ColonMechanics"], loop.by_name["ColonLumen"]
    for comp, block in ((mech, "r_profile"), (mech, "p_lumen_profile"), (lumen, "p_profile")):
        assert np.all(np.isfinite(comp.get_block(block))), block
    assert loop.stats.steps["coupling_failures"] == 1 and loop.t == 0.0
    for c in loop.components:
        c.close()


# --- the strong group through the FMI master --------------------------------------------------------------------
@pytest.mark.slow
def test_strong_group_through_the_master_equals_the_in_process_loop(tmp_path):
    """Two toy field FMUs closed into a loop (A.T -> B.q, B.T -> A.q) and iterated by IQN-ILS within each step:
    the fmpy master (FMU states saved and restored per iteration, in a foreign host) equals the in-process loop."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent / "fmus"))
    from test_coupling_loop import ToyComponent
    from toy import build_toy, run_host

    from colontwin.fmi.ssp import Component, field_connections, write_ssp

    n, H, steps = 16, 0.01, 4
    params = {"A": {"q0": 1.0}, "B": {"q0": 0.0, "kappa": 0.5}}
    fmu = build_toy(tmp_path, n_nodes=n)
    links = field_connections("A", "T", "B", "q", n) + field_connections("B", "T", "A", "q", n)
    ssp = write_ssp(tmp_path / "strong.ssp", [Component(k, fmu, v) for k, v in params.items()], links,
                    step_size=H, name="ToyStrong")
    import colontwin

    # the host imports the colontwin under test (a checkout's src, not only the installed one)
    proc = run_host("host_loop_strong.py", ssp, steps, H, tmp_path / "master.npz",
                    env={"PYTHONPATH": str(Path(colontwin.__file__).resolve().parents[1])})
    assert proc.returncode == 0, proc.stderr[-3000:]
    master = np.load(tmp_path / "master.npz")

    comps = [ComponentStepper(k, ToyComponent(n, **v)) for k, v in params.items()]
    lk = [Link("A", "T", "B", "q"), Link("B", "T", "A", "q")]
    loop = CoupledLoop(comps, lk, strong=StrongGroup(("A", "B"), lk[1], lambda: IQNILS(tol=1e-12, max_iter=30)))
    loop.run(steps * H, H)
    its = [k for _, _, k in loop.stats.coupling_history]
    direct = {c.name: c.get_block("T") for c in comps}
    for c in comps:
        c.close()
    assert list(master["iterations"]) == its and min(its) >= 2
    # the fixed point: A's input is B's output to the tolerance
    assert np.abs(comps[0].get_block("q") - direct["B"]).max() < 1e-10 * np.abs(direct["B"]).max()
    for name in params:
        assert np.array_equal(master[name], direct[name]), name


def test_the_two_way_settings_are_the_lumens_policy():
    """:func:`colontwin.lumen.two_way.two_way_settings`: the softest wall of the mechanics parameters (the patch's
    when it is softer), omega0 = min(0.1, 1 / (1 + g)) for IQN-ILS, the absolute tolerance summed over the stations,
    the wall's stiffness given exactly once."""
    from colontwin.lumen.analytic import tube_two_way_gain
    from colontwin.lumen.two_way import two_way_settings

    tube = {"H": 0.4, "length": 50.0, "inner_radius": 2.5, "wall_thickness": 0.5}
    lumen = {"viscosity": 100.0, "acceleration": "iqn-ils", "n_profile": 100, "coupling_atol": 1e-4}
    soft = two_way_settings(lumen, **tube, mechanics={"mu": 3.0, "mu_patch": 1.0, "patch_enabled": True})
    assert soft == two_way_settings(lumen, **tube, mu=1.0)
    assert two_way_settings(lumen, **tube, mechanics={"mu": 3.0, "mu_patch": 1.0, "patch_enabled": False}).mu == 3.0
    g = tube_two_way_gain(100.0, 0.4, 50.0, 2.5, 0.5, 1.0)
    assert soft.gain == g and soft.omega0 == min(0.1, 1.0 / (1.0 + g)) and soft.gain_at(0.2) > g
    assert soft.atol == pytest.approx(1e-4 * 10.0)
    assert two_way_settings({**lumen, "acceleration": "none"}, **tube, mu=1.0).omega0 == 1.0
    for both in ({}, {"mu": 1.0, "mechanics": {"mu": 1.0, "mu_patch": 1.0, "patch_enabled": False}}):
        with pytest.raises(ValueError, match="exactly one"):
            two_way_settings(lumen, **tube, **both)
