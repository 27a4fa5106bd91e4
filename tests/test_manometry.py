"""Manometry: Lame's formula, ring sensors on an inflated tube (p_i recovers p0), HRM CSV and plots."""

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from colontwin.manometry import Manometry, lame_pressure, lame_sigma_c, ring_radius, sensor_z
from colontwin.manometry.hrm import HRMWriter, plot_hrm, plot_traces, read_hrm_csv, write_hrm_csv
from colontwin.mechanics import MechanicsSolver, analytic
from colontwin.mechanics.testing import structured_tube, tube_fibres

RI, RO = 2.5, 3.0


def test_lame_formula():
    assert lame_pressure(5.545454545, 2.5, 3.0) == pytest.approx(1.0, rel=1e-9)  # (9 + 6.25)/(9 - 6.25) = 5.5454
    p = np.array([0.1, 1.0, 3.0])
    assert np.allclose(lame_pressure(lame_sigma_c(p, 2.0, 2.6), 2.0, 2.6), p, rtol=1e-14)
    # Lame's sigma_c averaged through the wall is p r_i / (r_o - r_i) (equilibrium of half a ring)
    r = np.linspace(RI, RO, 20001)
    assert np.trapezoid(lame_sigma_c(1.0, RI, RO, r), r) / (RO - RI) == pytest.approx(RI / (RO - RI), rel=1e-8)
    with pytest.raises(ValueError):
        lame_pressure(1.0, 3.0, 2.5)


def test_one_sensor_interface_zeroes_r_profile_at_rest_and_reads_the_catheter():
    """WallSensors (the base of the 3-D rings and the section's sensors): Lame's p_sensor from the radii and sigma_c,
    r_profile zeroed at the reading taken when built; Catheter: the lumen's pressure at the sensors."""
    from colontwin.manometry import Catheter, Sensors, WallSensors

    class Fake(WallSensors):
        def __init__(self):
            self.z, self.r_ref, self.r = np.array([1.0, 2.0]), (RI, RO), np.array([RI + 1e-4, RI - 2e-4])
            self._zero()

        def radii(self):
            return self.r, self.r + (RO - RI)

        def sigma_c(self):
            return np.array([5.0, 6.0])

    f = Fake()
    assert np.array_equal(f.r_profile(), [RI, RI])  # the rest state reads the nominal inner radius
    f.r = f.r + 0.01
    assert np.allclose(f.r_profile(), RI + 0.01, atol=1e-15)
    m = f.measure()
    assert set(m) == {"p_sensor", "r_inner", "r_outer", "sigma_c"}
    assert np.array_equal(m["p_sensor"], lame_pressure(m["sigma_c"], m["r_inner"], m["r_outer"]))
    state = {"p": 1.0}
    cath = Catheter([1.0, 3.0], lambda z: state["p"] * z)
    state["p"] = 2.0  # the reading follows the current state
    assert np.array_equal(cath.measure()["p_sensor"], [2.0, 6.0])
    assert isinstance(cath, Sensors) and isinstance(f, Sensors)


def test_ring_radius_invariant_to_translation():
    th = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    x = np.stack([2.0 * np.cos(th), 2.0 * np.sin(th), np.zeros_like(th)], axis=-1)
    assert ring_radius(x) == pytest.approx(2.0) and ring_radius(x + [0.3, -0.2, 1.0]) == pytest.approx(2.0)


@pytest.fixture(scope="module")
def inflated():
    p0 = 0.05
    mesh, ft = structured_tube(RI, RO, 1.0, 2, 32, 1)
    s = MechanicsSolver(mesh, tube_fibres(mesh), {"element": "P2P1", "p0": p0}, facet_tags=ft)
    s.solve(np.zeros(s.V_us.dofmap.index_map.size_local))
    yield s, p0, Manometry(s, np.array([0.3, 0.5, 0.7]), RI, RO).measure()
    s.close()


def test_lame_recovers_luminal_pressure(inflated):
    s, p0, m = inflated
    assert m["p_sensor"].shape == (3,)
    assert np.all(np.abs(m["p_sensor"] / p0 - 1) < 0.10)
    # and it is close to what Lame gives for the semi-analytic stress at the inner wall (~0.4 % above p0)
    r_i = analytic.thick_wall_inner_radius(p0, RI, RO)
    _, stt = analytic.thick_wall_stress(r_i, RI, RO, [RI])
    r_o = np.sqrt(RO**2 + r_i**2 - RI**2)
    p_ref = lame_pressure(stt[0], r_i, r_o)
    assert abs(p_ref / p0 - 1) < 0.01
    assert np.all(np.abs(m["p_sensor"] / p_ref - 1) < 0.05)
    # radii against the semi-analytic solution (incompressible: r_o^2 - r_i^2 conserved)
    assert np.allclose(m["r_inner"], r_i, rtol=2e-3) and np.allclose(m["r_outer"], r_o, rtol=2e-3)


def test_hrm_csv_roundtrip_and_plots(tmp_path):
    t = np.linspace(0, 20, 41)
    z = (np.arange(36) + 0.5) * 50 / 36
    p = 2.0 * np.exp(-((z[None, :] - 2.0 * t[:, None]) ** 2) / 8.0) - 0.1
    write_hrm_csv(tmp_path / "hrm.csv", t, p)
    t2, p2 = read_hrm_csv(tmp_path / "hrm.csv")
    assert np.allclose(t2, t) and np.allclose(p2, p, rtol=1e-5, atol=1e-6)
    assert (tmp_path / "hrm.csv").read_text().splitlines()[0] == "t," + ",".join(f"p_{k}" for k in range(1, 37))
    with HRMWriter(tmp_path / "s.csv", 36) as w:
        w.write(0.0, p[0])
        with pytest.raises(ValueError):
            w.write(0.1, p[0][:5])
    import matplotlib.image as mpimg

    for fn in (plot_hrm, plot_traces):
        out = fn(tmp_path / f"{fn.__name__}.png", t, z, p, title="test")
        img = mpimg.imread(out)
        assert img.shape[0] > 300 and img.shape[1] > 600 and img[..., :3].std() > 0.05
    with pytest.raises(ValueError):
        plot_hrm(tmp_path / "bad.png", t, z, p[:, :5])


def test_sensor_z():
    z = sensor_z()
    assert z.shape == (36,)
    assert z[0] == pytest.approx(50 / 72) and z[-1] == pytest.approx(50 - 50 / 72)
    assert np.allclose(np.diff(z), 50 / 36) and 1.0 < 50 / 36 < 2.0
    assert np.allclose(sensor_z(10.0, 5), [1, 3, 5, 7, 9])
    with pytest.raises(ValueError, match="'n'"):
        sensor_z(50.0, 0)
    with pytest.raises(ValueError, match="length"):
        sensor_z(-1.0)
