"""The start of a coupled run (docs/model/coupling.md, 'Start-up'): the wall enters the first step in equilibrium
with the warmed-up EP and the lumen starts at rest in that wall, so no reading carries a start-up transient.

A short healthy run (the scene's (r, z) section and chord solver at H = dt = 0.1 s, the EP on the quick mesh after
16 s of warm-up: a slow wave is under way at t = 0), 2 s in process: in its first second, the largest |p| of either
reading (catheter and Lame) is at most 1.5 times the largest |p| after it. Without the start-up equilibrium (the
wall undeformed at t = 0, the lumen's previous radius the rest radius) the catheter's first row reads 6.1 kPa
against at most 0.47 kPa after it (13x).
"""

import numpy as np
import pytest

from colontwin import scenes

OVERRIDES = {"run": {"t_end": 2.0, "warmup": 16.0}}  # the catalogue healthy: the section and the axial EP


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from colontwin.coupling import run_scene

    out = tmp_path_factory.mktemp("startup")
    return out, run_scene(scenes.load("healthy", OVERRIDES), out, "quick", driver="direct", progress=False)


@pytest.mark.parametrize("reading", ["hrm.csv", "hrm_lame.csv"])
def test_no_reading_peaks_in_the_first_second(run, reading):
    out, summary = run
    assert summary["status"] == "completed" and summary["configuration"]["model"] == "axisymmetric"
    data = np.loadtxt(out / reading, delimiter=",", skiprows=1, ndmin=2)
    t, p = data[:, 0], np.abs(data[:, 1:])
    first, after = p[t <= 1.0 + 1e-9].max(), p[t > 1.0 + 1e-9].max()
    assert after > 0.1, "a slow wave must load the sensors after the first second"
    assert first <= 1.5 * after, f"{reading}: max |p| {first:.4g} kPa in the first second, {after:.4g} kPa after"


def test_the_start_is_the_wall_in_equilibrium(run):
    """The start-up solve ran (the warmed-up wave activates the wall at t = 0) and the map's colour scale and
    peaks are the run's (no row left out)."""
    out, summary = run
    assert summary["steps"]["startup_newton_iterations"] > 0
    assert summary["timings"]["initialization_s"] > 0
    data = np.loadtxt(out / "hrm.csv", delimiter=",", skiprows=1, ndmin=2)
    assert summary["peaks"]["p_max_kPa"] == pytest.approx(data[:, 1:].max(), rel=1e-6)
