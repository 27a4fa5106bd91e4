"""The 3-D window (colontwin.mechanics.window): its end faces carry the section's displacement exactly, the sensors
outside it read the section, and on an axisymmetric load its Lame reading converges to the section's at order ~2 in
the circumferential cell size (the lever that limits it, docs/model/mechanics.md 'The 3-D window'); the half window
of the mirror symmetry reads it as closely."""

from __future__ import annotations

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from colontwin import scenes
from colontwin.geometry import PatchSpec
from colontwin.manometry.lame import lame_pressure

LENGTH, WINDOW, U_S = 10.0, (3.0, 7.0), 0.8
SENSORS = np.array([1.5, 4.0, 5.0, 6.0, 8.5])


def _window(aspect: float, **kw):
    from colontwin.mechanics.window import SectionWindow

    scene = scenes.load("healthy_3d")
    return SectionWindow(scene.mechanics_params(), None, window=WINDOW, sensor_z=SENSORS, length=LENGTH,
                         mesh_size=0.5, n_r=4, aspect=aspect, section_cells=8, **kw)


@pytest.fixture(scope="module")
def readings():
    """The uniform contraction u_s = 0.8 solved at two circumferential sizes (1.0 and 0.5 cm; 0.5 cm along z): the window's
    readings, the section's, and the end faces' largest mismatch against the section (cm). The finer one gives the
    window its u_s as a field of the 3-D points (``u_s_of_x``, what a 3-D EP around a patch passes)."""
    out = {}
    for aspect in (2.0, 1.0, "half"):
        sw = _window(1.0, mirror=True) if aspect == "half" else _window(aspect)
        points = {"u_s_of_x": lambda x: np.full(len(x), U_S)} if aspect == 1.0 else {}
        sw.solve(lambda z: np.full_like(z, U_S), **points)
        m = sw.measure()
        sec = sw.section_sensors.measure()
        u = sw.window.model.u.x.array.reshape(-1, 3)[sw._end_dofs]
        mismatch = float(np.abs(u - sw._revolve_ends(sw.section.model.u)).max())
        out[aspect] = (m, sec, mismatch, (sw.x_window[:, 2].min(), sw.x_window[:, 2].max()))
        sw.close()
    return out


def _lame(m):
    return lame_pressure(m["sigma_c"], m["r_inner"], m["r_outer"])


def test_ends_carry_the_section_and_outside_sensors_read_it(readings):
    m, sec, mismatch, z_range = readings[1.0]
    assert mismatch < 1e-12
    assert np.allclose(z_range, WINDOW, atol=1e-12)  # u_s_of_x's points are in the tube's coordinates
    assert list(m["inside"]) == [False, True, True, True, False]
    out = ~m["inside"]
    for k in ("sigma_c", "r_inner", "r_outer"):
        assert np.array_equal(m[k][out], np.asarray(sec[k])[out])


def test_lame_converges_to_the_section_in_the_circumferential_size(readings):
    err = {}
    for aspect, (m, sec, *_) in ((k, readings[k]) for k in (2.0, 1.0)):
        p, p_sec = _lame(m)[m["inside"]], _lame(sec)[m["inside"]]
        err[aspect] = np.linalg.norm(p - p_sec) / np.linalg.norm(p_sec)
    order = np.log2(err[2.0] / err[1.0])
    assert order > 1.5, err
    assert err[1.0] < 0.005, err
    m, sec, *_ = readings[1.0]
    assert np.abs(m["r_inner"] - np.asarray(sec["r_inner"]))[m["inside"]].max() < 1e-3


def test_the_half_window_reads_the_section(readings):
    """The half window (``mirror``: the side y >= 0, u_y = 0 on its cut faces, the rings read whole by reflection)
    at 1 cm around: as close to the section as the whole window (0.32 % in the Lame reading, the whole one 0.21 %;
    with the cut faces' fibres left tilted by the one-sided nodal gradient it was 0.51 %, r_inner 3.9e-4 cm off)."""
    m, sec, mismatch, _ = readings["half"]
    assert mismatch < 1e-12
    p, p_sec = _lame(m)[m["inside"]], _lame(sec)[m["inside"]]
    assert np.linalg.norm(p - p_sec) / np.linalg.norm(p_sec) < 0.005
    assert np.abs(m["r_inner"] - np.asarray(sec["r_inner"]))[m["inside"]].max() < 1e-4


def test_window_refuses_a_patch_outside_it():
    from colontwin.mechanics.window import SectionWindow

    patch = PatchSpec(center_z=3.5, r_max=1.0)
    with pytest.raises(ValueError, match="inside the window"):
        SectionWindow({}, patch, window=WINDOW, sensor_z=SENSORS, length=LENGTH)
    with pytest.raises(ValueError, match="inside the tube"):
        SectionWindow({}, None, window=(0.0, 4.0), sensor_z=SENSORS, length=LENGTH)
