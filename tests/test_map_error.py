"""The HRM map error as read (colontwin.manometry.map_error): on the reference's 10 Hz grid, shift recovered."""

from __future__ import annotations

import numpy as np
import pytest

from colontwin.manometry.map_error import map_errors, on_grid

Z = np.linspace(0.7, 49.3, 36)  # cm


def _wave(t, delay=0.0, c=2.0, period=10.0):
    """A travelling slow wave p(t, z) = max(sin, 0) ** 2 (kPa), at speed c (cm/s), ``delay`` s late."""
    phase = 2 * np.pi * (t[:, None] - delay - Z[None, :] / c) / period
    return np.maximum(np.sin(phase), 0.0) ** 2


def test_a_delayed_map_is_aligned_by_its_delay():
    t_ref = np.arange(0, 60.0001, 0.1)
    ref = _wave(t_ref)
    e = map_errors(t_ref, _wave(t_ref, delay=0.73), t_ref, ref)
    assert e["rel_l2"] > 0.3  # 0.73 s late: far off in absolute time
    assert e["shift"] == pytest.approx(0.73, abs=0.006)
    assert e["rel_l2_aligned"] < 0.01 and e["peak_aligned"] < 1e-3
    assert e["samples"] == np.count_nonzero(t_ref >= 2.0 - 1e-9)


def test_a_coarse_map_pays_for_what_it_does_not_resolve():
    """Linear interpolation in time: the error on the reference's grid is second order in the variant's step H."""
    t_ref = np.arange(0, 60.0001, 0.1)
    ref = _wave(t_ref)
    errs = []
    for H in (0.8, 0.4, 0.2):
        t = np.arange(0, 60.0001, H)
        errs.append(map_errors(t, _wave(t), t_ref, ref, max_shift=0.0)["rel_l2"])
    assert errs[0] > errs[1] > errs[2] > 0
    orders = [np.log2(a / b) for a, b in zip(errs[:-1], errs[1:])]
    assert all(1.7 < o < 2.3 for o in orders), (errs, orders)
    # at its own samples (every 4th reference row) the H = 0.4 map would be exact: on the grid it is not
    t = np.arange(0, 60.0001, 0.4)
    assert np.allclose(on_grid(t, _wave(t), t), _wave(t))


def test_a_finer_reference_is_read_on_the_10_hz_grid():
    """A reference sampled at 40 Hz, compared with grid = 0.1 s: only its 10 Hz rows count, so an H = 0.1 s map of the
    same wave is exact there (on all 40 Hz rows its interpolation between samples would cost it)."""
    t_ref = np.arange(0, 60.0001, 0.025)
    ref = _wave(t_ref)
    t = np.arange(0, 60.0001, 0.1)
    on_10hz = map_errors(t, _wave(t), t_ref, ref, max_shift=0.0, grid=0.1)
    assert on_10hz["rel_l2"] < 1e-12 and on_10hz["samples"] == np.count_nonzero(t >= 2.0 - 1e-9)
    assert map_errors(t, _wave(t), t_ref, ref, max_shift=0.0)["rel_l2"] > 5e-4  # 8e-4: H^2 interpolation


def test_peak_error_and_bad_input():
    t = np.arange(0, 30.0001, 0.1)
    ref = _wave(t)
    e = map_errors(t, 1.1 * ref, t, ref)
    assert e["peak"] == pytest.approx(0.1, rel=1e-9) and e["rel_l2"] == pytest.approx(0.1, rel=1e-9)
    with pytest.raises(ValueError, match="sensors"):
        map_errors(t, ref[:, :3], t, ref)
    with pytest.raises(ValueError, match="no common window"):
        map_errors(t[:10], ref[:10], t, ref)
