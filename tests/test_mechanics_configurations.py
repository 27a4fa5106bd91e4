"""Named solver configurations: 'paper' (full Newton, a fresh LU every iteration), 'default' (GMRES on the lagged
LU, re-solves to 1e-3) and 'fieldsplit' (FGMRES + Schur fieldsplit with GAMG, re-solves to 1e-3) give the same sensor
pressures and displacements on an active travelling wave within the default's stated tolerance; explicit keyword
arguments override a configuration; unknown names are refused; ``skip_tolerance`` skips unchanged inputs."""

import functools

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from colontwin import scenes
from colontwin.manometry import Manometry
from colontwin.mechanics import MechanicsSolver
from colontwin.mechanics.configurations import CONFIGURATIONS, configuration
from colontwin.mechanics.testing import structured_tube, tube_fibres
from colontwin.parameters import MECHANICS

RI, RO, L = 2.5, 3.0, 6.0
TOL = 1e-3  # max |p_sensor - p_paper| relative to the peak |p_paper| (docs/model/mechanics.md)


def wave(z, t, z0=1.5, c=1.0, w=3.0, ell=0.5):
    d = z - (z0 + c * t)
    return 0.5 * (np.tanh((d + w / 2) / ell) - np.tanh((d - w / 2) / ell))


@functools.cache
def run(solver):
    mesh, ft = structured_tube(RI, RO, L, 1, 16, 12)
    with MechanicsSolver(mesh, tube_fibres(mesh), {"element": "P2P1", "p0": 0.1, "solver": solver},
                         facet_tags=ft) as s:
        man = Manometry(s, np.linspace(0.5, L - 0.5, 6), RI, RO)
        z = s.V_us.tabulate_dof_coordinates()[: s.V_us.dofmap.index_map.size_local, 2]
        reps, p, u = [], [], []
        for k in range(3):
            reps.append(s.solve(wave(z, 0.4 * k)))
            p.append(man.measure()["p_sensor"])
            u.append(s.displacement_at_nodes())
        settings = (s.strategy, s.resolve_atol, s.predictor, s.max_cuts)
    return reps, np.array(p), np.array(u), settings


def test_paper_and_default_agree_within_the_default_tolerance():
    ref_reps, p_ref, u_ref, paper = run("paper")
    reps, p, u, default = run("default")
    assert paper == ("newton", None, False, 6) and default == ("krylov", 1e-3, False, 6)
    assert all(r.converged for r in ref_reps + reps)
    assert np.abs(p_ref).max() > 0.01 and np.abs(u_ref).max() > 1e-3  # the wave loads the sensors, moves the wall
    assert np.abs(p - p_ref).max() <= TOL * np.abs(p_ref).max()
    assert np.abs(u - u_ref).max() <= TOL * np.abs(u_ref).max()
    # paper: a fresh LU every Newton iteration, every solve to the tight tolerance; default: the LU is reused
    assert all(r.factorizations == r.iterations for r in ref_reps)
    assert all(r.residual_norms[-1] <= max(1e-10, 1e-9 * r.residual_norms[0]) for r in ref_reps)
    assert all(r.residual_norms[-1] < 1e-3 for r in reps)
    assert sum(r.factorizations for r in reps[1:]) <= 1
    assert all(r.krylov_iterations > r.iterations for r in reps[1:])


def test_fieldsplit_agrees_with_paper_within_the_default_tolerance():
    ref_reps, p_ref, u_ref, _ = run("paper")
    reps, p, u, settings = run("fieldsplit")
    assert settings == ("krylov", 1e-3, False, 6)
    assert all(r.converged for r in reps)
    assert np.abs(p - p_ref).max() <= TOL * np.abs(p_ref).max()
    assert np.abs(u - u_ref).max() <= TOL * np.abs(u_ref).max()
    assert reps[0].residual_norms[-1] <= max(1e-10, 1e-9 * reps[0].residual_norms[0])  # first solve: tight
    assert all(r.residual_norms[-1] < 1e-3 for r in reps)
    assert all(r.krylov_iterations >= 3 * r.iterations for r in reps)  # FGMRES does the work, no LU
    assert sum(r.factorizations for r in reps[1:]) <= 1  # the GAMG set-up is lagged like the LU


def _resolves_within_the_tolerance_of_paper(solver, strategy):
    """``solver``'s runs: its strategy, converged re-solves to 1e-3, p_sensor and u within TOL of paper's."""
    _, p_ref, u_ref, _ = run("paper")
    reps, p, u, settings = run(solver)
    assert settings == (strategy, 1e-3, False, 6)
    assert all(r.converged for r in reps) and all(r.residual_norms[-1] < 1e-3 for r in reps)
    assert np.abs(p - p_ref).max() <= TOL * np.abs(p_ref).max()
    assert np.abs(u - u_ref).max() <= TOL * np.abs(u_ref).max()
    return reps, p, np.abs(p_ref).max()


def test_chord_agrees_with_paper_within_the_default_tolerance():
    """'chord': the lagged LU as the Jacobian of warm re-solves (no Jacobian assembly between factorisations)."""
    reps, _, _ = _resolves_within_the_tolerance_of_paper("chord", "chord")
    assert all(r.factorizations < r.iterations for r in reps[1:])  # the LU is reused across iterations


def test_matfree_equals_default_without_the_jacobian_matrix():
    """'matfree': default's GMRES on the lagged LU with the Jacobian's action as the operator; it is the assembled
    Jacobian's product, so the iterates are default's to rounding."""
    reps, p, top = _resolves_within_the_tolerance_of_paper("matfree", "matfree")
    def_reps, p_def, _, _ = run("default")
    assert sum(r.factorizations for r in reps[1:]) <= 1
    assert all(r.krylov_iterations > r.iterations for r in reps[1:])
    assert [r.krylov_iterations for r in reps] == [r.krylov_iterations for r in def_reps]
    assert np.abs(p - p_def).max() <= 1e-9 * top  # the same GMRES as default's


def test_keywords_override_the_configuration_and_names_are_checked():
    assert set(MECHANICS["solver"].choices) == set(CONFIGURATIONS)
    assert MECHANICS["solver"].default == "default"
    mesh, ft = structured_tube(RI, RO, L, 1, 4, 4)
    with MechanicsSolver(mesh, tube_fibres(mesh), {"element": "P1P1", "solver": "paper"}, facet_tags=ft,
                         strategy="krylov", petsc_options={"snes_max_it": 30}) as s:
        assert s.configuration.name == "paper"
        assert s.strategy == "krylov" and s.resolve_atol is None  # overridden / from 'paper'
        assert s.petsc_options["snes_max_it"] == 30 and s.petsc_options["snes_atol"] == 1e-10
        with pytest.raises(ValueError, match="solver"):
            s.update_params({"solver": "default"})  # fixed at construction
    with pytest.raises(ValueError, match="'solver'"):
        MechanicsSolver(mesh, tube_fibres(mesh), {"element": "P1P1", "solver": "fastest"}, facet_tags=ft)
    with pytest.raises(ValueError, match="'solver'"):
        configuration("fastest")
    with pytest.raises(ValueError, match="'solver'"):
        scenes.load("healthy_3d", {"mechanics": {"solver": "fastest"}})
    assert scenes.load("healthy_3d", {"mechanics": {"solver": "paper"}}).mechanics_params()["solver"] == "paper"


def test_skip_tolerance_skips_unchanged_inputs_and_keeps_the_state():
    mesh, ft = structured_tube(RI, RO, L, 1, 8, 6)
    assert MECHANICS["skip_tolerance"].default == 0.0
    with MechanicsSolver(mesh, tube_fibres(mesh), {"element": "P1P1", "p0": 0.1, "skip_tolerance": 1e-3},
                         facet_tags=ft) as s:
        z = s.V_us.tabulate_dof_coordinates()[: s.V_us.dofmap.index_map.size_local, 2]
        us = wave(z, 0.0)
        first = s.solve(us)
        assert first.converged and not first.skipped and first.iterations > 0
        state = s.get_state()
        for change in (0.0, 5e-4, -9e-4):  # within the tolerance of the last solve's u_s: skipped, state kept
            rep = s.solve(us + change)
            assert rep.skipped and rep.converged and rep.reason == "SKIPPED_UNCHANGED_INPUT" and rep.iterations == 0
        kept = s.get_state()
        assert all(np.array_equal(kept[k], state[k]) for k in ("u", "p", "u_s")) and kept["p0"] == state["p0"]
        moved = s.solve(us + 2e-3)  # beyond it: solved
        assert moved.converged and not moved.skipped and moved.iterations > 0
        assert np.array_equal(s.get_state()["u_s"], us + 2e-3)
        # compared with the inputs of the last solve, not of the last request: skips do not accumulate drift
        assert s.solve(us + 2.8e-3).skipped and not s.solve(us + 3.6e-3).skipped
        s.p0 = 0.12  # p0 changed: solved
        assert not s.solve(us + 3.6e-3).skipped
        s.update_params({"mu": 2.6})  # the solution map changed: solved
        assert not s.solve(us + 3.6e-3).skipped
        s.update_params({"skip_tolerance": 0.0})  # 0: never skip (a setting: the LU is kept)
        rep = s.solve(us + 3.6e-3)
        assert not rep.skipped and rep.converged and rep.factorizations == 0
