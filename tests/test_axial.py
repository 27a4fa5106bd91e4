"""The axial EP (``[ep] mesh_preset = "axial"``, colontwin.twin.axial): its interpolation, where it is refused, what
the section and the 3-D mechanics read from it, and the FMI master equal to the in-process loop with it.
(Its convergence to the 3-D EP, and in h and dt: benchmarks/ep_axial.py, docs/benchmarks/ep.md.)"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from colontwin import scenes
from colontwin.errors import SceneError
from colontwin.scenes.plan import check_axisymmetric_ep
from colontwin.twin.axial import AxialEPComponent, axial_nodes, interpolation, u_s_stations

#: a short, coarse axial run: 200 cells, 16 s of warm-up
SMALL = {"ep": {"mesh_preset": "axial", "axial_cells": 200}, "run": {"warmup": 16.0, "t_end": 0.4}}


def test_interpolation_is_p1_in_z():
    """Linear data are reproduced exactly between the nodes, the nodes themselves give the identity, and points
    outside the interval take the end values."""
    z = axial_nodes(50.0, 7)
    f = 0.3 * z - 2.0
    pts = np.array([0.0, 0.1, 3.3, 49.99, 50.0])
    assert np.allclose(interpolation(z, pts) @ f, 0.3 * pts - 2.0, atol=1e-13)
    assert np.allclose(interpolation(z, z).toarray(), np.eye(z.size), atol=1e-14)
    assert np.allclose(interpolation(z, [-1.0, 51.0]) @ f, [f[0], f[-1]])
    assert np.allclose(interpolation(z, pts).sum(axis=1), 1.0)  # a partition of unity


def test_refused_where_the_ep_depends_on_the_angle():
    check_axisymmetric_ep(scenes.load("healthy"))
    check_axisymmetric_ep(scenes.load("stiff_patch", {"ep": {"mesh_preset": "axial"}}))  # a mechanical patch only
    with pytest.raises(SceneError, match="D_patch_factor = 0.01"):
        check_axisymmetric_ep(scenes.load("non_cellularized", {"ep": {"mesh_preset": "axial"}}))
    with pytest.raises(SceneError, match="mechano-electric feedback"):
        check_axisymmetric_ep(scenes.load("healthy_3d", {"ep": {"mesh_preset": "axial", "mechano_electric_feedback": True}}))
    with pytest.raises(SceneError, match="D_patch_factor = 0.01"):  # the run plan refuses it, before anything is built
        scenes.resolve_plan(scenes.load("non_cellularized", {"ep": {"mesh_preset": "axial"}}), "quick")
    # with the section the exchange is at the axial nodes, with the 3-D mechanics at the 3-D nodes
    def stations(*scene):
        return u_s_stations(scenes.resolve_plan(scenes.load(*scene)), 50.0)

    assert np.array_equal(stations("healthy"), axial_nodes(50.0, 1600))
    assert stations("healthy_3d", {"ep": {"mesh_preset": "axial"}}) is None
    assert stations("healthy_3d") is None


def test_the_component_publishes_its_p1_field():
    """u_s at the exchange points and the sensors is the P1 field of the interval mesh there; get/set_state
    round-trips; it advances H in substeps of dt."""
    scene = scenes.load("healthy", SMALL)
    z_x = np.array([0.0, 12.3, 25.0, 49.0])
    from colontwin.manometry import sensor_z

    sensors = sensor_z(50.0)
    ep = AxialEPComponent(50.0, scene.ep.as_dict(), cells=200, exchange_z=z_x, n_nodes=10, warmup=16.0,
                          sensor_z=sensors)
    try:
        assert ep.blocks["displacement"].size == 30 and ep.blocks["u_s"].size == 4
        z = ep.ep.V.tabulate_dof_coordinates()[:, 0]
        order = np.argsort(z)
        u = ep.ep.u_s.x.array[order]
        assert np.ptp(u) > 1e-3  # not the rest state: the warm-up ran
        assert np.allclose(ep.blocks["u_s"], np.interp(z_x, z[order], u), atol=1e-14)
        assert np.allclose(ep.blocks["u_i_sensor"], np.interp(sensors, z[order], ep.ep.u_i.x.array[order]))
        state = ep.get_state()
        before = ep.blocks["u_s"].copy()
        ep.step(16.0, 0.1)
        assert ep.ep.t == pytest.approx(16.1) and not np.allclose(ep.blocks["u_s"], before)
        ep.set_state(state)
        assert np.array_equal(ep.blocks["u_s"], before)
    finally:
        ep.close()


def test_fmi_master_equals_the_inprocess_loop_with_the_axial_ep(tmp_path):
    """`colontwin run healthy` on the axial EP through the FMUs (a subprocess: the FMI master) and in process: the
    same maps to round-off; u_s is exchanged at the 201 axial nodes."""
    from colontwin.coupling.scene import run_scene

    code = ("import sys; from colontwin import scenes; from colontwin.coupling.scene import run_scene; "
            "from colontwin.paths import repo_fmus_dir; from colontwin.twin.specs import ensure_fmus; "
            f"scene = scenes.load('healthy', {SMALL!r}); "
            "fmus = ensure_fmus(scenes.resolve_plan(scene, 'quick'), scene, sys.argv[2], repo_fmus_dir()); "
            "run_scene(scene, sys.argv[1], 'quick', driver='fmpy', progress=False, fmus=fmus)")
    fmu = subprocess.run([sys.executable, "-c", code, str(tmp_path / "fmu"), str(tmp_path / "fmus")],
                         capture_output=True, text=True)
    assert fmu.returncode == 0, fmu.stderr[-3000:]
    run_scene(scenes.load("healthy", SMALL), tmp_path / "direct", "quick", driver="direct", progress=False)
    for name in ("hrm.csv", "hrm_lame.csv"):
        a = np.loadtxt(tmp_path / "fmu" / name, delimiter=",", skiprows=1)
        b = np.loadtxt(tmp_path / "direct" / name, delimiter=",", skiprows=1)
        assert a.shape == b.shape == (round(0.4 / scenes.load("healthy").run.H), 37)
        assert np.abs(b[:, 1:]).max() > 1e-4  # the wall moves: not a comparison of zeros
        assert np.allclose(a, b, rtol=1e-10, atol=1e-12), name
