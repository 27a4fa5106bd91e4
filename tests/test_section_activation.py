"""What the (r, z) section reads of a u_s that varies around the tube (colontwin.mechanics.activation.ActivationMean):
gamma's inverse, the activation-equivalent ring mean, and the 3-D wall it stands for: a tube activated on part of
its circumference, uniform in z, whose 3-D window's ring-mean inward displacement the section matches when it reads
the ring mean of gamma, and misses when it reads gamma of the ring mean of u_s (docs/model/coupling.md)."""

from __future__ import annotations

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from colontwin.mechanics.activation import ActivationMean, gamma, gamma_inverse

SMOOTH = {"beta1": 10.0, "beta2": 10.0, "V_th": 0.5, "activation": "smooth"}


def test_gamma_inverse_is_gammas_inverse():
    for b1, b2, th in ((10.0, 10.0, 0.5), (3.0, 17.0, 0.4)):
        V = np.linspace(th, 1.2, 200)
        assert np.abs(gamma_inverse(gamma(V, b1, b2, th), b1, b2, th) - V).max() < 1e-12
    with pytest.raises(ValueError, match="monotone"):
        gamma_inverse(0.5, 10.0, 10.0, 0.5, "literal")
    with pytest.raises(ValueError, match="must lie in"):
        gamma_inverse(1.0, 10.0, 10.0, 0.5)


def test_activation_mean_is_the_ring_mean_of_gamma():
    theta = 2.0 * np.pi * np.arange(400) / 400
    w = np.full(400, 1 / 400)
    rings = np.stack([np.full(400, 0.8), np.full(400, 0.3), 0.5 * (1 + np.tanh(np.cos(theta) / 0.1)),
                      0.7 + 0.3 * np.cos(theta)])
    u = ActivationMean(SMOOTH)(rings, w)
    g = lambda v: gamma(v, 10.0, 10.0, 0.5)  # noqa: E731
    assert u[0] == pytest.approx(0.8, abs=1e-12) and u[1] == pytest.approx(0.3)  # uniform rings: their value
    np.testing.assert_allclose(g(u), g(rings) @ w, atol=1e-12)
    assert g(rings[2]) @ w > 0.45 and g(rings[2] @ w) < 1e-6  # half active: the plain mean (V_th) activates nothing
    literal = ActivationMean({**SMOOTH, "activation": "literal"})
    np.testing.assert_allclose(literal(rings, w), rings @ w)
    mean = ActivationMean(SMOOTH)
    mean.update({"V_th": 0.6, "other": 1.0})
    assert mean.V_th == 0.6 and mean.beta1 == 10.0


@pytest.fixture(scope="module")
def window():
    """healthy_window's mechanics with a window 10 cm past the patch on each side (26 cm: its middle is 13 cm from
    the ends it takes from the section), coarse (2 layers, 0.5 cm, aspect 2)."""
    from colontwin import scenes
    from colontwin.manometry import sensor_z
    from colontwin.mechanics.window import SectionWindow, window_bounds

    scene = scenes.load("healthy_window")
    patch = scene.patch_spec()
    sw = SectionWindow(scene.mechanics_params(), patch, window=window_bounds(patch, 10.0, 50.0),
                       sensor_z=sensor_z(50.0), n_r=2, mesh_size=0.5, aspect=2.0, mirror=True)
    yield sw, scene.mechanics_params()
    sw.close()


@pytest.mark.parametrize("case", ["cos", "half"])
def test_the_section_reading_the_ring_mean_of_gamma_moves_as_the_3d_wall(window, case):
    """u_s = 0.7 + 0.3 cos(theta) ('cos') or 1 on the patch's half and 0 on the other ('half'), uniform in z: the ring
    means of the inner wall's inward displacement and of the Lame reading at the window's middle (3-D) against the
    section's far from the window. Measured on this window, reading the ring mean of gamma: displacement 3.6 % (cos)
    and 3.8 % (half) off, Lame 0.1 % (cos; 'half', a step in the angle: 14 %); reading gamma of the ring mean of u_s:
    displacement 30 % and Lame 67 % off (cos), no activation at all (half). Other levels:
    docs/benchmarks/section_input.md."""
    sw, params = window
    f = {"cos": lambda th: 0.7 + 0.3 * np.cos(th), "half": lambda th: 0.5 * (1 + np.tanh(np.cos(th) / 0.1))}[case]
    u_window = f(np.arctan2(sw.x_window[:, 1], sw.x_window[:, 0]))
    ring = f(2.0 * np.pi * np.arange(720) / 720)[None, :]
    means = {"gamma": ActivationMean(params)(ring, np.full(720, 1 / 720))[0], "u_s": ring.mean()}
    i_mid, i_far = (int(np.argmin(np.abs(sw.sensor_z - z))) for z in (25.0, 5.0))
    state, off, lame = sw.get_state(), {}, {}
    for name, u_section in means.items():
        for s in (0.5, 1.0):  # continuation in the potential
            sw.solve_values(np.full(sw.z_section.size, s * u_section), s * u_window)
        m = sw.measure()
        r, p = m["r_inner"], m["p_sensor"]
        off[name] = abs((sw.r_inner - r[i_far]) / (sw.r_inner - r[i_mid]) - 1.0)
        lame[name] = abs(p[i_far] / p[i_mid] - 1.0)
        sw.set_state(state)
    assert off["gamma"] < 0.05 and off["u_s"] > 0.2
    if case == "cos":
        assert lame["gamma"] < 0.05 and lame["u_s"] > 0.5
