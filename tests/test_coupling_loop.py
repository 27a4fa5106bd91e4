"""colontwin.coupling.loop: Algorithm 1 is one loop over any number of components and either backend.

* A toy three-component SSP (the toy field FMU three times, chained A.T -> B.q -> C.q) through the fmpy backend in
  a foreign host equals the same chain of block components run in process, bit for bit: the loop is not tied to
  two components, and its Gauss-Seidel order is the package's.
* Initialization: each component starts from the start values of the components before it (a quasi-static one in
  equilibrium with them), a backward link keeps its start value, a resumed run exchanges nothing.
* Rollback and halving: a component that cannot take steps longer than h_max is rolled back (every component's
  state restored) and retried with H/2; past ``max_halvings`` the run stops with the component's reason.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
from toy import build_toy, run_host  # noqa: E402

from colontwin.coupling import CoupledLoop, CouplingError, Link, StepFailed  # noqa: E402
from colontwin.coupling.fmpy_backend import block_links  # noqa: E402
from colontwin.coupling.inprocess import ComponentStepper  # noqa: E402
from colontwin.fmi.component import Block, BlockComponent  # noqa: E402
from colontwin.fmi.ssp import Component, field_connections, write_ssp  # noqa: E402

N, H, STEPS = 32, 0.01, 25
CHAIN = {"A": {"q0": 1.0}, "B": {"q0": 0.0, "kappa": 0.5}, "C": {"q0": 0.0, "kappa": 2.0}}


class ToyComponent(BlockComponent):
    """The toy heat solver (tests/fmus/ToyField.py's ToyHeat) as a block component: input q, output T."""

    def __init__(self, n: int, **params):
        from ToyField import ToyHeat

        super().__init__([Block("q", n, "input"), Block("T", n, "output")])
        self.heat = ToyHeat(n, 1.0, **params)

    def step(self, t, H):
        self.heat.step(self.blocks["q"], H)
        self.blocks["T"][:] = self.heat.T_nodes

    def get_state(self):
        return self.heat.state()

    def set_state(self, state):
        self.heat.set_state(state)
        self.blocks["T"][:] = self.heat.T_nodes

    def close(self):
        self.heat.destroy()


@pytest.fixture(scope="module")
def chain_ssp(tmp_path_factory):
    fmu = build_toy(tmp_path_factory.mktemp("toy3"), n_nodes=N)
    comps = [Component(name, fmu, params) for name, params in CHAIN.items()]
    links = field_connections("A", "T", "B", "q", N) + field_connections("B", "T", "C", "q", N)
    return write_ssp(tmp_path_factory.mktemp("ssp3") / "chain3.ssp", comps, links, step_size=H, name="ToyChain3")


def test_three_component_ssp_through_the_master_equals_the_in_process_loop(chain_ssp, tmp_path):
    out = tmp_path / "master.npz"
    proc = run_host("host_loop_chain.py", chain_ssp, STEPS, H, out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    master = np.load(out)
    assert list(master["names"]) == ["A", "B", "C"] and master["t"] == pytest.approx(STEPS * H)

    comps = [ComponentStepper(name, ToyComponent(N, **params)) for name, params in CHAIN.items()]
    links = [Link("A", "T", "B", "q"), Link("B", "T", "C", "q")]
    loop = CoupledLoop(comps, links)
    loop.run(STEPS * H, H)
    direct = {c.name: c.get_block("T") for c in comps}
    for c in comps:
        c.close()
    assert direct["C"].max() > 1e-4, "C must receive B's field, which receives A's"
    for name in CHAIN:
        assert np.array_equal(master[name], direct[name]), name
    assert loop.stats.timings["A_s"] > 0 and loop.stats.steps["rollbacks"] == 0


def test_block_links_group_element_connections():
    links = block_links(field_connections("A", "T", "B", "q", 3) + field_connections("B", "T", "C", "q", 2))
    assert links == [Link("A", "T", "B", "q"), Link("B", "T", "C", "q")]
    with pytest.raises(ValueError, match="do not cover"):
        block_links(field_connections("A", "T", "B", "q", 3)[1:])
    with pytest.raises(ValueError, match="not element i"):
        block_links([("A", "T[1]", "B", "q[2]")])


class Ramp(BlockComponent):
    """x' = 1 per step of H, refuses steps longer than ``h_max``; ``y`` copies its input ``x_in``."""

    def __init__(self, h_max=np.inf):
        super().__init__([Block("x_in", 1, "input"), Block("x", 1, "output")])
        self.h_max, self.steps = h_max, []

    def step(self, t, H):
        self.blocks["x"][:] += H  # the output moves before the failure: the rollback must undo it
        if H > self.h_max + 1e-12:
            raise RuntimeError(f"H = {H} > h_max = {self.h_max}")
        self.steps.append(H)

    def get_state(self):
        return {"x": self.blocks["x"].copy()}

    def set_state(self, state):
        self.blocks["x"][:] = state["x"]


def test_failed_step_is_rolled_back_and_halved():
    a, b = Ramp(), Ramp(h_max=0.25)
    loop = CoupledLoop([ComponentStepper("a", a), ComponentStepper("b", b)], [Link("a", "x", "b", "x_in")],
                       max_halvings=2)
    taken = []
    loop.run(1.0, 0.5, on_step=lambda t, h: taken.append((t, h)))
    # each step tries H = 0.5 (rolled back) before 0.25 goes through, the next starts again from H; the last
    # one is shortened to land on t_end and needs no halving
    assert taken == [(0.25, 0.25), (0.5, 0.25), (0.75, 0.25), (1.0, 0.25)]
    assert a.blocks["x"][0] == pytest.approx(1.0) and b.blocks["x"][0] == pytest.approx(1.0)
    assert a.steps == [0.5, 0.25] * 3 + [0.25] and loop.stats.steps["rollbacks"] == 3  # a re-stepped too
    assert b.blocks["x_in"][0] == pytest.approx(1.0)  # Gauss-Seidel: b saw a's new value


def test_past_max_halvings_the_run_stops_with_the_reason():
    loop = CoupledLoop([ComponentStepper("b", Ramp(h_max=0.1))], [], max_halvings=1)
    with pytest.raises(CouplingError, match=r"after 1 halvings of H: b: .*h_max = 0.1"):
        loop.run(1.0, 1.0)
    assert loop.t == 0.0 and loop.stats.steps["rollbacks"] == 2


class Follower(Ramp):
    """Quasi-static: its output ``x`` is its input ``x_in``, at every step and at the start (``initialize``)."""

    def initialize(self):
        self.blocks["x"][:] = self.blocks["x_in"]

    def step(self, t, H):
        self.initialize()


def test_initialization_hands_the_start_values_forward_in_the_stepping_order():
    a, b, c = Ramp(), Follower(), Follower()
    a.blocks["x"][:] = 3.0  # a's start value (e.g. the warmed-up EP)
    c.blocks["x"][:] = 7.0
    links = [Link("a", "x", "b", "x_in"), Link("b", "x", "c", "x_in"), Link("c", "x", "a", "x_in")]
    loop = CoupledLoop([ComponentStepper(n, comp) for n, comp in zip("abc", (a, b, c))], links)
    loop.initialize()
    assert b.blocks["x"][0] == 3.0 and c.blocks["x"][0] == 3.0  # b in equilibrium with a, c with b
    assert a.blocks["x_in"][0] == 0.0  # a backward link is not exchanged: c starts after a
    assert loop.initialized and loop.t == 0.0 and loop.stats.timings["initialization_s"] >= 0
    loop.run(0.5, 0.5)  # initializes once only
    assert a.blocks["x_in"][0] == 3.0 and b.blocks["x"][0] == 3.5
    resumed = [Ramp(), Follower()]
    resumed[0].blocks["x"][:] = 3.0
    loop = CoupledLoop([ComponentStepper(n, comp) for n, comp in zip("ab", resumed)], links[:1])
    loop.initialize(exchange=False)  # a resumed run: the states come from the checkpoint next
    assert resumed[1].blocks["x"][0] == 0.0


def test_links_must_name_known_components():
    with pytest.raises(ValueError, match="unknown component 'z'"):
        CoupledLoop([ComponentStepper("a", Ramp())], [Link("a", "x", "z", "x_in")])
    assert issubclass(StepFailed, RuntimeError)


def test_map_colour_scale_is_the_whole_map():
    """hrm.png's colour scale is the map's whole range with 0 in it (every row: no start-up transient to leave out)."""
    import numpy as np

    from colontwin.coupling.recorder import colour_scale

    p = np.array([[0.3, -0.01], [0.2, 0.1], [0.4, -0.05]])
    assert colour_scale(p) == {"vmin": -0.05, "vmax": 0.4}
    assert colour_scale(p[:1]) == {"vmin": -0.01, "vmax": 0.3}
    assert colour_scale(np.zeros((4, 2))) == {"vmin": 0.0, "vmax": 1e-3}
