"""EP solver behaviour: stability guard, boundedness, patch factors, mechano-electric feedback, restart, warm-up cache."""

from __future__ import annotations

import time

import dolfinx_solver  # noqa: F401

import dolfinx
import numpy as np
import pytest
from mpi4py import MPI

from colontwin.ep import EPSolver, entrained_state, max_stable_dt, upstroke_times
from colontwin.parameters import resolve

P = resolve("ep").values


# --- stability ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("scheme, radius", [("paper", 2.0), ("strang", 2 * 2.785293563405282)])
def test_stability_limit_value_and_refusal(scheme, radius):
    """dt* = 2 / lambda for explicit Euler over dt ('paper'), 2 x 2.7853 / lambda for RK4 over dt/2 ('strang')."""
    lam = P["k_s"] * (1 - P["a_s"]) + P["D_si"]
    dt_max = max_stable_dt({"scheme": scheme})
    assert dt_max == pytest.approx(radius / lam, rel=1e-12)
    assert dt_max == pytest.approx({"paper": 0.2062, "strang": 0.5743}[scheme], abs=1e-4)
    mesh = dolfinx.mesh.create_unit_interval(MPI.COMM_WORLD, 4)
    with pytest.raises(ValueError, match=f"stability limit {dt_max:.4g} s of scheme '{scheme}'"):
        EPSolver(mesh, {"dt": 1.02 * dt_max, "scheme": scheme})
    # a stiffer reaction inside the patch lowers the limit accordingly
    cells = np.arange(2, dtype=np.int32)
    with pytest.raises(ValueError, match="stability limit"):
        EPSolver(mesh, {"dt": 0.4 * dt_max, "reaction_patch_factor": 3.0, "scheme": scheme}, patch_cells=cells)
    EPSolver(mesh, {"dt": 0.98 * dt_max, "scheme": scheme}).close()


@pytest.mark.parametrize("scheme", ["paper", "strang"])
def test_bounded_over_1000s_and_explicit_instability_above_limit(scheme):
    mesh = dolfinx.mesh.create_interval(MPI.COMM_WORLD, 100, [0.0, 50.0])
    s = EPSolver(mesh, {"scheme": scheme})
    lo, hi = np.inf, -np.inf
    for _ in range(10):
        s.advance(s.t + 100.0)
        lo, hi = min(lo, s.u_s.x.array.min()), max(hi, s.u_s.x.array.max())
    s.close()
    assert -0.5 < lo < -0.2 and 0.85 < hi < 1.0, (lo, hi)
    # well above the limit the explicit reaction leaves the physical range (measured, 'paper': blow-up from ~0.35 s)
    s = EPSolver(mesh, {"dt": 2.0 * max_stable_dt({"scheme": scheme}), "scheme": scheme}, allow_unstable_dt=True)
    with np.errstate(all="ignore"):
        s.advance(s.dt * 500)
    u = s.u_s.x.array
    s.close()
    assert not np.all(np.isfinite(u)) or np.abs(u).max() > 10


def test_advance_requires_multiple_of_dt():
    s = EPSolver(dolfinx.mesh.create_unit_interval(MPI.COMM_WORLD, 4))
    assert s.advance(1.0) == 10 and s.t == pytest.approx(1.0, abs=1e-12)
    assert s.advance(1.0) == 0
    with pytest.raises(ValueError, match="multiple"):
        s.advance(1.05)
    with pytest.raises(ValueError, match="multiple"):
        s.advance(0.5)
    s.close()


# --- patch factors ----------------------------------------------------------------------------------------------------
def _cable(over, patch=True, enabled=True, T=40.0, probes=(4.0, 6.0, 10.0, 13.0)):
    """SMC-only planar wave on a 20 cm cable (h = 0.025 cm) started at x < 1, patch in 8 <= x <= 14 cm."""
    mesh = dolfinx.mesh.create_interval(MPI.COMM_WORLD, 800, [0.0, 20.0])
    cells = dolfinx.mesh.locate_entities(mesh, 1, lambda x: (x[0] > 8 - 1e-9) & (x[0] < 14 + 1e-9)) if patch else None
    s = EPSolver(mesh, {"D_si": 0.0, "D_is": 0.0, **over}, patch_cells=cells, patch_enabled=enabled)
    x = s.V.tabulate_dof_coordinates()[:, 0]
    s.u_s.x.array[x < 1] = 1.0
    j = [int(np.argmin(abs(x - p))) for p in probes]
    n = int(round(T / s.dt))
    rec = np.empty((n + 1, len(j)))
    rec[0] = s.u_s.x.array[j]
    for k in range(n):
        s.step()
        rec[k + 1] = s.u_s.x.array[j]
    t = np.arange(n + 1) * s.dt
    s.close()
    return [upstroke_times(t, rec[:, i]) for i in range(len(j))], rec.max(axis=0), s


def test_patch_diffusion_factor_slows_conduction_by_sqrt_fD():
    (a4, a6, a10, a13), _, s0 = _cable({}, patch=False)
    (b4, b6, b10, b13), _, s1 = _cable({"D_patch_factor": 0.1})
    cv_host, cv_host_p = 2.0 / (a6[0] - a4[0]), 2.0 / (b6[0] - b4[0])
    cv0, cv1 = 3.0 / (a13[0] - a10[0]), 3.0 / (b13[0] - b10[0])
    assert cv_host_p == pytest.approx(cv_host, rel=1e-3)  # upstream of the patch: unchanged
    # SMC-only CV with Table 1, cm/s: 1.00671 at dt -> 0 (strang at dt = 0.0125 s; paper's Richardson limit 1.0064);
    # strang at dt = 0.1 s measured 1.00869 (+0.20 %, 0.2 s: +0.94 %), paper 0.9145 (first order, -9 %)
    assert cv0 == pytest.approx(1.00671, rel=3e-3)
    assert cv1 / cv0 == pytest.approx(np.sqrt(0.1), rel=0.03)  # CV ~ sqrt(D) inside the patch
    assert set(np.unique(np.round(s1.patch_fraction, 6))) == {0.0, 0.5, 1.0}


def test_patch_reaction_factor_blocks_and_disabled_patch_is_ignored():
    ups, umax, s = _cable({"reaction_patch_factor": 1e-3})
    assert len(ups[0]) == 1 and len(ups[1]) == 1  # host tissue upstream fires
    assert len(ups[2]) == 0 and len(ups[3]) == 0 and umax[3] < 0.02  # non-cellularised patch: no excitation
    assert s.reaction_factor.min() == pytest.approx(1e-3) and s.reaction_factor.max() == 1.0
    ups, umax, s = _cable({"reaction_patch_factor": 1e-3}, enabled=False)
    assert all(len(u) == 1 for u in ups) and s.reaction_factor.min() == 1.0


# --- mechano-electric feedback ---------------------------------------------------------------------------------------
class _Poison:
    """Raises on any use: passing it proves the displacement is never read."""

    def __getattr__(self, name):
        raise AssertionError(f"displacement was read ({name})")

    def __array__(self, *a, **k):
        raise AssertionError("displacement was read (__array__)")

    def __len__(self):
        raise AssertionError("displacement was read (__len__)")

    def __getitem__(self, item):
        raise AssertionError("displacement was read (__getitem__)")


def test_mef_off_never_reads_displacement():
    s = EPSolver(dolfinx.mesh.create_unit_square(MPI.COMM_WORLD, 4, 4))
    s.set_displacement(_Poison())
    assert s.displacement is None
    s.close()


def test_mef_on_pulls_back_diffusion():
    """Uniform stretch x = lam X in 3-D: D J C^-1 = lam D, so the matrices equal those of D_s, D_i times lam."""
    lam = 1.3
    mesh = dolfinx.mesh.create_unit_cube(MPI.COMM_WORLD, 3, 3, 3)
    s = EPSolver(mesh, {"mechano_electric_feedback": True})
    ref = EPSolver(mesh, {"D_s": P["D_s"] * lam, "D_i": P["D_i"] * lam})
    plain = EPSolver(mesh)
    X = s.V.tabulate_dof_coordinates()[: s.n_nodes]
    A0 = s.diffusion.A["s"].copy()
    assert (A0 - plain.diffusion.A["s"]).norm() < 1e-12  # zero displacement: same as no feedback
    s.set_displacement((lam - 1.0) * X)
    for k in ("s", "i"):
        assert (s.diffusion.A[k] - ref.diffusion.A[k]).norm() < 1e-12 * ref.diffusion.A[k].norm()
    for x in (s, ref, plain):
        x.close()


# --- restart and warm-up --------------------------------------------------------------------------------------------
def test_restart_is_bit_identical(tmp_path):
    mesh = dolfinx.mesh.create_rectangle(MPI.COMM_WORLD, [[0, 0], [50, 5]], [50, 5])
    a = EPSolver(mesh)
    a.advance(40.0)
    straight = a.get_state()
    b = EPSolver(mesh)
    b.advance(20.0)
    b.save(tmp_path / "ep.npz")
    b.close()
    c = EPSolver(mesh)
    c.load(tmp_path / "ep.npz")
    assert c.t == pytest.approx(20.0, abs=1e-12)
    c.advance(40.0)
    restarted = c.get_state()
    for name in ("u_s", "v_s", "u_i", "v_i"):
        assert np.array_equal(straight[name], restarted[name]), name
    assert restarted["t"] == straight["t"] and restarted["n_steps"] == straight["n_steps"] == 400
    # a state from another mesh is refused
    d = EPSolver(dolfinx.mesh.create_rectangle(MPI.COMM_WORLD, [[0, 0], [50, 5]], [49, 5]))
    with pytest.raises(ValueError):
        d.load(tmp_path / "ep.npz")
    for x in (a, c, d):
        x.close()


def test_warm_up_cache(tmp_path):
    mesh = dolfinx.mesh.create_interval(MPI.COMM_WORLD, 50, [0.0, 50.0])
    s = EPSolver(mesh, cache_dir=tmp_path)
    t0 = time.perf_counter()
    s.warm_up(30.0)
    t_first = time.perf_counter() - t0
    assert s.t == pytest.approx(30.0) and len(list(tmp_path.glob("*.npz"))) == 1
    first = s.get_state()
    ref = EPSolver(mesh)
    ref.advance(30.0)
    assert np.array_equal(ref.u_s.x.array, s.u_s.x.array)
    s.reset()
    t0 = time.perf_counter()
    s.warm_up(30.0)
    t_second = time.perf_counter() - t0
    assert np.array_equal(s.get_state()["u_i"], first["u_i"]) and t_second < t_first
    # another parameter value is another cache entry
    other = EPSolver(mesh, {"eps_i_distal": 0.06}, cache_dir=tmp_path)
    st = entrained_state(other, 30.0, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 2 and not np.array_equal(st["u_i"], first["u_i"])
    for x in (s, ref, other):
        x.close()


def test_curved_cells_mass_consistent(tmp_path):
    """On curved (order-2) cells the lumped mass of the right-hand side is the vertex-rule diagonal of the system
    matrix, so diffusion leaves a uniform field uniform (A 1 = M_L 1, as on straight cells; with the former
    degree-2 row sums on the right-hand side it would drift), and it sums to the curved wall's volume (an annulus)."""
    from colontwin.geometry import build_colon

    geo = build_colon(length=4.0, mesh_size=1.0, patch=None, geometry_order=2, cache_dir=tmp_path)
    s = EPSolver.from_geometry(geo)
    ones = s.diffusion.A["s"].createVecRight()
    ones.set(1.0)
    for layer in ("s", "i"):
        y = s.diffusion.A[layer].createVecLeft()
        s.diffusion.A[layer].mult(ones, y)
        assert np.max(np.abs(y.array - s.diffusion.lumped_mass)) < 1e-12
    vol = np.pi * (3.0**2 - 2.5**2) * 4.0
    assert s.diffusion.lumped_mass.sum() == pytest.approx(vol, rel=2e-3)
    s.close()
