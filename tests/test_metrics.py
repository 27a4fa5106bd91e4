"""HRM metrics on synthetic maps with known answers: a travelling Gaussian band (velocity, amplitude, duration),
a simultaneous pressurisation, two bands, a band with a gap at a patch; the loader; slope lines on the map."""

import json

import numpy as np
import pytest

from colontwin.manometry import metrics
from colontwin.manometry.hrm import plot_hrm, write_hrm_csv

Z = (np.arange(36) + 0.5) * 50 / 36  # the 36 sensors of a 50 cm tube (cm)
DZ = 50 / 36
FWHM = 2 * np.sqrt(2 * np.log(2))  # full width at half maximum of a unit-sigma Gaussian


def band(t, z=Z, v=2.5, amplitude=1.2, sigma_t=1.0, t0=4.0, rest=0.0, gain=None):
    """Gaussian band travelling at v (cm/s): at sensor z it peaks at t0 + z / v (v > 0, from z = 0) or
    t0 + (50 - z) / |v| (v < 0) with ``amplitude`` (kPa) above ``rest`` and width sigma_t (s) in time;
    ``gain`` (n_z,) scales the amplitude per sensor."""
    t_peak = t0 + (z / v if v > 0 else (50 - z) / -v)
    g = np.ones_like(z) if gain is None else gain
    return rest + amplitude * g[None, :] * np.exp(-((t[:, None] - t_peak[None, :]) ** 2) / (2 * sigma_t**2))


@pytest.mark.parametrize("v, dt", [(2.5, 0.1), (-3.0, 0.1), (8.0, 0.1), (2.5, 0.4)])
def test_travelling_band_velocity_amplitude_duration(v, dt):
    t = np.arange(0.0, 30.0 + dt / 2, dt)
    A, sigma_t = 1.2, 1.0
    p = band(t, v=v, amplitude=A, sigma_t=sigma_t, rest=0.3)  # a resting pressure of 0.3 kPa: the baseline
    (ev,) = metrics.detect_events(t, Z, p)
    assert ev.kind == "propagating" and ev.direction == ("antegrade" if v > 0 else "retrograde")
    assert ev.n_sensors == 36 and ev.extent_cm == pytest.approx(Z[-1] - Z[0]) and not ev.truncated
    assert abs(ev.velocity / v - 1) < 0.02
    assert abs(ev.amplitude / A - 1) < 0.01 and abs(ev.amplitude_max / A - 1) < 0.01
    assert abs(ev.duration - FWHM * sigma_t) < dt
    assert np.all(np.abs(ev.durations - FWHM * sigma_t) < dt)
    # the isobar (25 % of the rise) is crossed sqrt(2 ln 4) sigma_t before the peak
    assert np.allclose(ev.t_peak - ev.t_onset, np.sqrt(2 * np.log(4)) * sigma_t, atol=dt)
    (peak,) = metrics.detect_events(t, Z, p, timing="peak")
    assert abs(peak.velocity / v - 1) < 0.02
    # the Lame estimate reads a contraction as a fall: polarity -1 gives the same event
    (low,) = metrics.detect_events(t, Z, -p, polarity=-1)
    assert low.velocity == pytest.approx(ev.velocity) and low.amplitude == pytest.approx(ev.amplitude)
    s = metrics.summarize([ev])
    assert s["events"] == s["propagating"] == 1 and s["velocity_cm_s"] == pytest.approx(ev.velocity)
    (ta, tb), (za, zb) = ev.line()
    assert (za, zb) == (Z[0], Z[-1]) and (zb - za) / (tb - ta) == pytest.approx(ev.velocity)


def test_simultaneous_pressurisation():
    t = np.arange(0.0, 20.0, 0.4)
    p = 0.8 * np.exp(-((t[:, None] - 10.0) ** 2) / 2.0) * np.ones((1, 36))
    (ev,) = metrics.detect_events(t, Z, p)
    assert ev.kind == "simultaneous" and np.isinf(ev.velocity) and ev.n_sensors == 36 and ev.direction == ""
    (ta, tb), _ = ev.line()
    assert ta == tb  # a vertical line
    # amplitudes varying along the catheter move the isobar crossings a little: still simultaneous
    (ev,) = metrics.detect_events(t, Z, p * (1 + 0.3 * np.sin(Z / 7))[None, :])
    assert ev.kind == "simultaneous" and abs(ev.velocity) > 100
    # a wave at 200 cm/s (onsets within two samples across the catheter) is simultaneous too; 20 cm/s is not
    fast = band(t, v=200.0, amplitude=0.8, sigma_t=1.5, t0=8.0)
    assert [e.kind for e in metrics.detect_events(t, Z, fast)] == ["simultaneous"]
    assert [e.kind for e in metrics.detect_events(t, Z, band(t, v=20.0, sigma_t=1.5, t0=8.0))] == ["propagating"]


def test_two_bands_two_events_and_slope_lines(tmp_path):
    t = np.arange(0.0, 50.0, 0.2)
    p = band(t, v=3.0, t0=2.0) + band(t, v=3.0, t0=22.0, amplitude=0.9)
    events = metrics.detect_events(t, Z, p)
    assert [e.kind for e in events] == ["propagating", "propagating"]
    assert [round(e.velocity, 1) for e in events] == [3.0, 3.0]
    assert events[0].amplitude == pytest.approx(1.2, rel=0.01) and events[1].amplitude == pytest.approx(0.9, rel=0.01)
    assert events[0].t_onset.min() < events[1].t_onset.min()
    s = metrics.summarize(events)
    assert (s["events"], s["propagating"], s["antegrade"]) == (2, 2, 2)
    lines = metrics.event_lines(events)
    assert len(lines) == 2
    import matplotlib.image as mpimg

    out = plot_hrm(tmp_path / "lines.png", t, Z, p, title="two bands", lines=lines)
    img = mpimg.imread(out)[..., :3]
    assert (img.sum(axis=-1) < 0.15).sum() > 200  # black slope lines drawn


def test_short_and_disordered_events():
    t = np.arange(0.0, 20.0, 0.2)
    p = np.zeros((t.size, 36))
    p[:, 5] = np.exp(-((t - 5) ** 2) / 2)  # one sensor
    onsets = {20: 8.0, 21: 10.0, 22: 8.5, 23: 11.0}  # adjacent sensors, out of order
    for k, tk in onsets.items():
        p[:, k] = np.exp(-((t - tk) ** 2) / 2)
    kinds = sorted(e.kind for e in metrics.detect_events(t, Z, p))
    assert kinds == ["isolated", "non-propagating"]


def test_patch_gap_peak_ratio_and_width():
    t = np.arange(0.0, 30.0, 0.2)
    depth, r_max = 0.6, 2 * DZ  # the patch covers the cells of sensors 17-20 (z in [22.2, 27.8] cm)
    inside = metrics.patch_sensors(Z, 25.0, r_max)
    assert list(inside) == [16, 17, 18, 19]
    gain = np.ones(36)
    gain[inside] = 1 - depth
    healthy, patched = band(t, rest=0.1), band(t, gain=gain, rest=0.1)
    e = metrics.patch_effect(Z, patched, healthy, 25.0, r_max)
    assert e.peak_ratio == pytest.approx(1 - depth, rel=1e-6)
    assert np.allclose(e.sensor_ratios, 1 - depth)
    assert e.depth_kPa == pytest.approx(depth * 1.2, rel=1e-3) and e.depth_ratio == pytest.approx(1 - depth)
    assert e.width_cm == pytest.approx(4 * DZ) and 22.2 < e.z_gap_cm < 27.8
    # the same on the Lame estimate's sign, and a stiff patch's excess reads as a negative depth
    e2 = metrics.patch_effect(Z, -patched, -healthy, 25.0, r_max, polarity=-1)
    assert e2.peak_ratio == pytest.approx(e.peak_ratio) and e2.width_cm == pytest.approx(e.width_cm)
    gain[inside] = 1.5
    e3 = metrics.patch_effect(Z, band(t, gain=gain), band(t), 25.0, r_max)
    assert e3.peak_ratio == pytest.approx(1.5) and e3.depth_kPa == pytest.approx(-0.6, rel=1e-3)
    assert e3.width_cm == pytest.approx(4 * DZ)
    # a deep gap breaks the band in two at the patch: two propagating events, ending and starting at its edges
    gain[inside] = 0.1
    first, second = metrics.detect_events(t, Z, band(t, gain=gain))
    assert first.z.max() == pytest.approx(Z[15]) and second.z.min() == pytest.approx(Z[20])
    assert first.kind == second.kind == "propagating"
    with pytest.raises(ValueError, match="no sensor within the patch"):
        metrics.patch_effect(Z, patched, healthy, 25.3, 0.1)


def test_bad_input():
    t = np.arange(0.0, 10.0, 0.5)
    with pytest.raises(ValueError, match="shape"):
        metrics.detect_events(t, Z, np.zeros((t.size, 5)))
    assert metrics.detect_events(t, Z, np.zeros((t.size, 36))) == []  # flat: no event
    with pytest.raises(ValueError, match="timing"):
        metrics.detect_events(t, Z, band(t), timing="end")


def _run_folder(path, t, p, reading="catheter (lumen)", lame=None):
    path.mkdir()
    write_hrm_csv(path / "hrm.csv", t, p)
    if lame is not None:
        write_hrm_csv(path / "hrm_lame.csv", t, lame)
    (path / "summary.json").write_text(json.dumps({"scene": "healthy_3d", "reading": reading,
                                                   "sensor_z_cm": list(Z)}))
    return path


def test_load_reading(tmp_path):
    t = np.arange(0.0, 10.0, 0.4)
    p = band(t)
    d = _run_folder(tmp_path / "lumen", t, p, lame=-p)
    r = metrics.load_reading(d)
    assert (r.name, r.polarity, r.path.name) == ("catheter", 1, "hrm.csv") and np.allclose(r.z, Z)
    assert np.allclose(r.p, p, atol=1e-5)
    r = metrics.load_reading(d, "lame")
    assert (r.polarity, r.path.name) == (-1, "hrm_lame.csv") and np.allclose(r.p, -p, atol=1e-5)
    wall = _run_folder(tmp_path / "wall", t, -p, reading="Lame (wall stress)")
    assert metrics.load_reading(wall, "lame").path.name == "hrm.csv"
    with pytest.raises(metrics.ReadingError, match="no lumen"):
        metrics.load_reading(wall, "catheter")
    with pytest.raises(metrics.ReadingError, match="no hrm.csv"):
        metrics.load_reading(tmp_path)
    (tmp_path / "short").mkdir()
    (tmp_path / "short" / "hrm.csv").write_text("t,p_1\n0.4,0.1\n")
    with pytest.raises(metrics.ReadingError, match="1 row"):
        metrics.load_reading(tmp_path / "short")
