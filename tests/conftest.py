"""Fixtures more than one test module reads, each built once per session (the suite's time budget)."""

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

import pytest

#: healthy_3d on quick, P1/P1, 3 steps of 0.4 s after a 16 s warm-up (tests/test_coupled.py, test_lumen_coupled.py)
QUICK_HEALTHY_3D = {"run": {"t_end": 1.2, "warmup": 16.0}, "mechanics": {"element": "P1P1"}}


@pytest.fixture(scope="session")
def quick_healthy_3d_direct(tmp_path_factory):
    """The in-process loop's run of QUICK_HEALTHY_3D: (its output folder, its summary). Read it, do not write it."""
    from colontwin import scenes
    from colontwin.coupling import run_scene

    out = tmp_path_factory.mktemp("quick_healthy_3d") / "direct"
    return out, run_scene(scenes.load("healthy_3d", QUICK_HEALTHY_3D), out, driver="direct", progress=False)


@pytest.fixture(scope="session")
def healthy_3d_fmus(tmp_path_factory):
    """healthy_3d's FMUs on quick (ColonEP, ColonMechanics, ColonLumen; the mechanics' element, the run's window
    and the ranks are parameters, so every healthy_3d variant of the tests runs on them), built once. Read them, do
    not write them."""
    from colontwin import scenes
    from colontwin.paths import repo_fmus_dir
    from colontwin.twin.specs import ensure_fmus

    scene = scenes.load("healthy_3d")
    return ensure_fmus(scenes.resolve_plan(scene, "quick"), scene, tmp_path_factory.mktemp("healthy_3d_fmus"),
                       repo_fmus_dir())
