"""EP on the paper's domains: CV convergence on the 2-D study domain (Appendix A), and the tube (quick preset)."""

from __future__ import annotations

import dolfinx_solver  # noqa: F401

import numpy as np
import pytest

from colontwin.ep import EPSolver, conduction_velocity, study_domain_2d
from colontwin.geometry import build_preset
from colontwin.manometry import sensor_z
from colontwin.sampling import PointSampler, ring_points


def _cv_entrained(n, lumped, t_end=800.0, scheme="strang"):
    """CV (cm/s) of the slow wave between z = 20 and 30 cm after t_end s from rest (the paper: 800 s, dt = 0.1 s).

    The study domain's triangles (squares of side h = 50/N, right diagonals), but only 2 cells wide, probed on the
    middle row: the wave is planar, and the full 50 x 5 cm domain of benchmarks/ep_cv.py agrees within 0.1 %."""
    h = 50.0 / n
    s = EPSolver(study_domain_2d(n, ny=2, width=2 * h), {"mass_lumping": lumped, "scheme": scheme})
    probe = PointSampler(s.V, np.array([[20.0, h, 0.0], [30.0, h, 0.0]]))
    n_steps = int(round(t_end / s.dt))
    tr = np.empty((n_steps + 1, 2))
    tr[0] = probe(s.u_s)
    for k in range(n_steps):
        s.step()
        tr[k + 1] = probe(s.u_s)
    s.close()
    return conduction_velocity(np.arange(n_steps + 1) * s.dt, tr[:, 0], tr[:, 1], 20.0, 30.0)


def test_cv_converges_monotonically(scheme="strang", cons_200=1.7891, lump_200=1.7645):
    """Consistent mass overestimates the CV on coarse meshes (as the paper reports), lumped mass underestimates it;
    both converge monotonically to the same value. The default 'strang' at dt = 0.1 s converges to ~1.77 cm/s
    (measured 1.9170 / 1.8253 / 1.7891 consistent, 1.5885 / 1.7283 / 1.7645 lumped at N = 50 / 100 / 200); 'paper'
    at the same dt carries its first-order time error, -7 % (benchmark: 1.647 / 1.642 cm/s at N = 450; 1.6560 /
    1.6332 cm/s at N = 200)."""
    Ns = (50, 100, 200)
    cons = [_cv_entrained(n, False, scheme=scheme) for n in Ns]
    lump = [_cv_entrained(n, True, scheme=scheme) for n in Ns]
    assert cons[0] > cons[1] > cons[2] > lump[2] > lump[1] > lump[0]
    assert abs(cons[2] - cons[1]) < 0.5 * abs(cons[1] - cons[0])
    assert abs(lump[2] - lump[1]) < 0.5 * abs(lump[1] - lump[0])
    assert cons[2] == pytest.approx(cons_200, abs=0.005) and lump[2] == pytest.approx(lump_200, abs=0.005)


@pytest.fixture(scope="module")
def tube():
    return build_preset("quick")


def test_tube_patch_and_sampling(tube):
    s = EPSolver.from_geometry(tube, {"D_patch_factor": 0.1, "reaction_patch_factor": 1e-3})
    x = s.V.tabulate_dof_coordinates()
    r = np.hypot(x[:, 0], x[:, 1])
    inside = s.patch_fraction > 0
    h = tube.mesh_size
    ps = tube.patch
    assert inside.sum() > 0
    assert np.all(np.abs(x[inside, 2] - ps.center_z) <= ps.r_max + h)
    assert np.all(r[inside] <= tube.inner_radius + ps.thickness + h)
    assert np.isclose(s.reaction_factor.min(), 1e-3)
    assert set(np.unique(s.D_factor.x.array)) == {0.1, 1.0}
    assert s.length == tube.length and np.isclose(s.eps_i[np.argmin(x[:, 2])], s.params.eps_i_proximal)
    off = EPSolver.from_geometry(tube, {"D_patch_factor": 0.1}, patch_enabled=False)
    assert off.patch_fraction.max() == 0.0 and off.D_factor.x.array.min() == 1.0
    # sampling at the 36 HRM sensor rings (mid-wall): P1 reproduces a field linear in z exactly
    z = sensor_z(tube.length)
    sampler = PointSampler(s.V, ring_points(z, tube.inner_radius + 0.5 * tube.wall_thickness, 8))
    s.u_s.x.array[:] = x[:, 2] / tube.length
    s.u_i.x.array[:] = 1.0
    out = s.sample(sampler)
    assert out["u_s"].shape == (36, 8)
    assert np.allclose(out["u_s"], z[:, None] / tube.length, atol=1e-10) and np.allclose(out["u_i"], 1.0)
    s.close()
    off.close()


def test_tube_restart_bit_identical(tube, tmp_path):
    a = EPSolver.from_geometry(tube)
    a.advance(20.0)
    a.save(tmp_path / "half.npz")
    a.advance(40.0)
    b = EPSolver.from_geometry(tube)
    b.load(tmp_path / "half.npz")
    b.advance(40.0)
    for name in ("u_s", "v_s", "u_i", "v_i"):
        assert np.array_equal(getattr(a, name).x.array, getattr(b, name).x.array), name
    assert a.t == b.t == pytest.approx(40.0)
    # the fields are not trivial: the proximal ICCs have fired
    assert a.u_i.x.array.max() > 0.9
    a.close()
    b.close()
