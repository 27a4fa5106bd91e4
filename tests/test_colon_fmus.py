"""The twin's FMUs (ColonEP, ColonMechanics on the quick mesh, healthy scene) against the solver APIs.

* ColonEP alone in a foreign fmpy host (a plain FMU2Slave loop in a fresh interpreter that imports nothing of ours),
  1000 communication steps with zero displacement input: exit 0 and u_s, u_s_sensor, u_i_sensor equal, bit for bit,
  to ``colontwin.ep.EPSolver`` run through its API (in the mesh's input node order); the same with
  mechano-electric feedback on, where the zero displacement is really read (re-assembly every step).
* ColonMechanics alone under fmpy with a prescribed u_s (uniform above V_th, then a travelling slow-wave snapshot)
  equals ``MechanicsSolver`` + ``Manometry`` (p_sensor, radii, displacement); 1000 inactive steps (u_s = 0: the
  solver skips) and one active step in a foreign host: exit 0, rest state exactly, and the active step equals the API.
* Both FMUs pass the builder's validation, which reports what ``fmpy.validation.validate_fmu`` reports
  (``tests/test_fmi_build.py``; fmpy's own name check takes ~5 ms per variable: ~70 s per FMU here).
* OSP libcosim (libcosimpy) runs the SSP package of ``colon_ssp`` (3-D and section mechanics); its Jacobi step lags mechanics one step behind
  EP, so its p_sensor at t_{k+1} is compared with the fmpy master's (Gauss-Seidel) at t_k.
* FMU state rollback: get state, step, set state, step gives identical outputs (EP bit for bit; mechanics within
  the re-solve tolerance, its lagged LU being a cache outside the state).

The mechanics uses the P1/P1 element (~10x cheaper per solve than the default P2/P1; the FMI path is the same).
"""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
from toy import run_host  # noqa: E402

from colontwin import scenes  # noqa: E402

H = 0.4  # communication step (s), the scene's
WARMUP = 16.0  # s of EP-only warm-up: a slow wave is under way at t = 0 (tests/test_coupled.py)
MECH = {"element": "P1P1"}
U_UNIFORM = 0.8  # > V_th = 0.5


def _scene(model: str = "full", **run):
    return scenes.load("healthy_3d", {"mechanics": {**MECH, "model": model}, "run": {"warmup": WARMUP, **run}})


@pytest.fixture(scope="module")
def fmus(healthy_3d_fmus) -> dict[str, Path]:
    return healthy_3d_fmus  # conftest.py: built once a session


@pytest.fixture(scope="module")
def geometry(fmus, tmp_path_factory):
    """The mesh baked into the FMUs (read back from ColonEP.fmu's resources)."""
    from mpi4py import MPI

    from colontwin.geometry import load_colon

    tmp = tmp_path_factory.mktemp("baked")
    with zipfile.ZipFile(fmus["ColonEP"]) as z:
        for name in ("colon.msh", "colon.json"):
            z.extract(f"resources/{name}", tmp)
    return load_colon(tmp / "resources" / "colon.msh", MPI.COMM_SELF)


def _to_input(perm: np.ndarray, dof_values: np.ndarray, bs: int = 1) -> np.ndarray:
    """Owned dof values (n, bs) -> the exchanged input node order, flattened."""
    n = perm.size
    out = np.empty((n, bs))
    out[perm] = np.asarray(dof_values).reshape(-1, bs)[:n]
    return out.ravel()


# --- ColonEP alone -------------------------------------------------------------------------------------------------

def _ep_api(geometry, n_steps: int, every: int, mef: bool, warmup: float = 0.0) -> dict:
    """EPSolver through its API: u_s (input order) and the sensor ring means at the FMU's record points."""
    from colontwin.ep import EPSolver
    from colontwin.geometry import input_node_order
    from colontwin.manometry import sensor_z
    from colontwin.sampling import PointSampler, ring_points

    scene = scenes.load("healthy_3d")
    ep = EPSolver.from_geometry(geometry, {**scene.ep.as_dict(), "mechano_electric_feedback": mef},
                                patch_enabled=scene.patch.patch_enabled)
    perm = np.asarray(input_node_order(ep.V))[: ep.n_nodes]
    sampler = PointSampler(ep.V, ring_points(sensor_z(geometry.length), geometry.inner_radius
                                             + 0.5 * geometry.wall_thickness))
    if warmup:
        ep.warm_up(warmup)
    rec = {"u_s": [], "u_s_sensor": [], "u_i_sensor": []}

    def record():
        rec["u_s"].append(_to_input(perm, ep.u_s.x.array))
        s = ep.sample(sampler)
        rec["u_s_sensor"].append(s["u_s"].mean(axis=1))
        rec["u_i_sensor"].append(s["u_i"].mean(axis=1))

    record()
    for k in range(1, n_steps + 1):
        ep.advance(ep.t + H)
        if k % every == 0 or k == n_steps:
            record()
    ep.close()
    return {k: np.array(v) for k, v in rec.items()}


@pytest.mark.parametrize("mef, n_steps, every", [(False, 1000, 100), (True, 60, 20)],
                         ids=["no-feedback-1000-steps", "feedback-60-steps"])
def test_ep_fmu_in_foreign_host_matches_api_bit_for_bit(fmus, geometry, tmp_path, mef, n_steps, every):
    out = tmp_path / "ep.npz"
    proc = run_host("host_colon_fmu.py", fmus["ColonEP"], n_steps, H, every, "--input", "displacement=0",
                    "warmup=0", "patch_enabled=false", f"mechano_electric_feedback={str(mef).lower()}", out)
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stderr[-3000:]}"
    assert proc.stdout.strip().endswith(f"{n_steps} steps")
    fmu = np.load(out)
    assert str(fmu["last_error"]) == ""
    ref = _ep_api(geometry, n_steps, every, mef)
    assert np.allclose(fmu["t"], H * np.r_[0:n_steps + 1:every][: len(fmu["t"])])
    assert fmu["u_s"].shape == (n_steps // every + 1, geometry.mesh.topology.index_map(0).size_local)
    for name in ("u_s", "u_s_sensor", "u_i_sensor"):
        assert np.array_equal(fmu[name], ref[name]), f"{name}: max |FMU - API| = {abs(fmu[name] - ref[name]).max():.3e}"
    # not a trivial field: slow waves above the activation threshold, moving between the records
    assert ref["u_s"][1:].max() > 0.8 and ref["u_s"][1:].min() < 0.1
    assert np.abs(np.diff(ref["u_s_sensor"], axis=0)).max() > 0.1


# --- ColonMechanics alone ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def wave(geometry) -> np.ndarray:
    """A travelling slow-wave snapshot u_s (input order): the EP after 16 s from rest, part of it above V_th."""
    return _ep_api(geometry, 0, 1, False, warmup=WARMUP)["u_s"][0]


@pytest.fixture(scope="module")
def mech_api(geometry, wave) -> list[dict]:
    """MechanicsSolver + Manometry through the API: solve(uniform), then solve(wave); outputs in input order."""
    from colontwin.geometry import input_node_order
    from colontwin.manometry import Manometry, sensor_z
    from colontwin.mechanics import MechanicsSolver

    mech = MechanicsSolver.from_geometry(geometry, None, _scene().mechanics_params())
    perm = np.asarray(input_node_order(mech.V_us))[: mech.V_us.dofmap.index_map.size_local]
    mano = Manometry(mech, sensor_z(geometry.length), geometry.inner_radius, geometry.outer_radius)
    out = []
    for u_s in (np.full(perm.size, U_UNIFORM), wave):
        report = mech.solve(u_s[perm])
        m = mano.measure()
        out.append({"p_sensor": m["p_sensor"], "r_inner": m["r_inner"], "r_outer": m["r_outer"],
                    "displacement": _to_input(perm, mech.displacement_at_nodes(), 3),
                    "newton_iterations": report.iterations})
    mech.close()
    return out


def _open(path: Path, name: str, tmp: Path, params: dict):
    from colontwin.coupling.fmpy_backend import FmuStepper, import_solvers_first

    import_solvers_first()
    fmu = FmuStepper(path, name, tmp)
    fmu.initialize(params)
    return fmu


MECH_OUT = ("p_sensor", "r_inner", "r_outer", "displacement")


def _mech_outputs(fmu) -> dict:
    return {**{k: fmu.get_block(k) for k in MECH_OUT}, "newton_iterations": fmu.get("newton_iterations"),
            "skipped": fmu.get("skipped")}


@pytest.fixture(scope="module")
def mech_fmu(fmus, wave, tmp_path_factory) -> dict:
    """ColonMechanics under fmpy (in process): step(uniform); get state; step(wave); set state; step(wave)."""
    fmu = _open(fmus["ColonMechanics"], "mechanics", tmp_path_factory.mktemp("mech"), _scene().mechanics_params())
    try:
        rec = {}
        fmu.set_block("u_s", np.full(wave.size, U_UNIFORM))
        fmu.slave.doStep(0.0, H)
        rec["uniform"] = _mech_outputs(fmu)
        state = fmu.slave.getFMUstate()
        fmu.set_block("u_s", wave)
        fmu.slave.doStep(H, H)
        rec["wave"] = _mech_outputs(fmu)
        fmu.slave.setFMUstate(state)
        rec["restored"] = _mech_outputs(fmu)
        fmu.set_block("u_s", wave)
        fmu.slave.doStep(H, H)
        rec["wave_again"] = _mech_outputs(fmu)
        fmu.slave.freeFMUstate(state)
        rec["last_error"] = fmu.get("last_error")
    finally:
        fmu.close()
    return rec


def _close(a: dict, b: dict, rtol: float = 1e-12) -> dict:
    """max |a - b| per output, relative to max(1, |b|)."""
    return {k: float(np.abs(a[k] - b[k]).max() / max(1.0, np.abs(b[k]).max())) for k in MECH_OUT}


def test_mechanics_fmu_matches_api(mech_fmu, mech_api, wave, geometry):
    assert mech_fmu["last_error"] == ""
    assert 0.05 < (wave > 0.5).mean() < 0.95, "the snapshot must be partly above V_th (a wave, not uniform)"
    for case, ref in zip(("uniform", "wave"), mech_api):
        got = mech_fmu[case]
        assert not got["skipped"] and got["newton_iterations"] == ref["newton_iterations"] > 0
        err = _close(got, ref)
        assert max(err.values()) <= 1e-12, f"{case}: {err}"
    uni, wav = mech_api
    # uniform activation contracts the whole tube; the wave only where u_s > V_th
    assert np.all(uni["r_inner"] < geometry.inner_radius - 0.5)
    assert np.ptp(wav["r_inner"]) > 0.1 and np.abs(wav["p_sensor"]).max() > 1e-3


def test_mechanics_fmu_in_foreign_host_1000_inactive_steps(fmus, mech_api, geometry, tmp_path):
    out = tmp_path / "mech.npz"
    proc = run_host("host_colon_fmu.py", fmus["ColonMechanics"], 1000, H, 250, "--input", "u_s=0",
                    "--then", f"u_s={U_UNIFORM}", "element=P1P1", "patch_enabled=false", out)
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stderr[-3000:]}"
    res = np.load(out)
    assert str(res["last_error"]) == ""
    assert int(res["count_skipped"]) == 1000  # every inactive step skipped the solve ...
    rest = slice(0, -1)
    assert np.all(res["displacement"][rest] == 0.0)  # ... and left the exact rest state
    assert np.all(res["r_inner"][rest] == geometry.inner_radius) and np.abs(res["p_sensor"][rest]).max() < 1e-12
    # the active step after them is the API's first solve from rest (the FMU runs its packed copy of colontwin)
    last = {k: res[k][-1] for k in MECH_OUT}
    assert int(res["count_newton_iterations"]) == mech_api[0]["newton_iterations"]
    err = _close(last, mech_api[0])
    assert max(err.values()) <= 1e-12, err


#: the window's coarsest level (2 layers, 0.5 cm along z, 1 cm around): the FMI path is that of every level
WINDOW = {"window_cells": 2, "window_mesh_size": 0.5, "window_aspect": 2.0}


@pytest.mark.parametrize("model", ["axisymmetric", "window"])
def test_mechanics_fmu_section_models_are_their_components(fmus, geometry, wave, tmp_path, model):
    """The same ColonMechanics with the parameter model = 'axisymmetric' (the section) or 'window' (the section and
    the 3-D window around the baked patch): under fmpy its blocks equal those of the model's component
    (colontwin.twin.baked.mechanics_class) on the baked mesh to round-off (uniform: bit for bit; the wave after it:
    ~3e-15), and its state rolls back exactly."""
    from colontwin.lumen import cell_centres
    from colontwin.manometry import sensor_z
    from colontwin.twin.baked import mechanics_class

    scene = scenes.load("healthy_3d", {"mechanics": {**MECH, "model": model, **(WINDOW if model == "window" else {})}})
    params = scene.mechanics_params()
    comp = mechanics_class(model)(geometry, params, sensor_z=sensor_z(geometry.length),
                                  z_profile=cell_centres(geometry.length, scene.section("lumen").n_profile))
    fmu = _open(fmus["ColonMechanics"], model, tmp_path, params)
    comp.initialize()  # what the FMU does at exitInitializationMode
    try:
        for k, u_s in enumerate((np.full(wave.size, U_UNIFORM), wave)):
            comp.blocks["u_s"][:] = u_s
            comp.step(k * H, H)
            fmu.set_block("u_s", u_s)
            fmu.slave.doStep(k * H, H)
            got = _mech_outputs(fmu)
            assert got["newton_iterations"] == comp.scalars["newton_iterations"] > 0 and not got["skipped"]
            for name in (*MECH_OUT, "r_profile"):
                err = np.abs(fmu.get_block(name) - comp.blocks[name]).max() / max(1.0, np.abs(comp.blocks[name]).max())
                assert err <= 1e-12, (name, err)
            if k == 0:
                state, first = fmu.slave.getFMUstate(), got
                assert np.all(got["r_inner"] < geometry.inner_radius - 0.5)  # the uniform contraction
        assert np.ptp(got["r_inner"]) > 0.1  # the wave: a ring, not the whole tube
        fmu.slave.setFMUstate(state)
        assert all(np.array_equal(fmu.get_block(n), first[n]) for n in MECH_OUT)
        fmu.slave.freeFMUstate(state)
        assert fmu.get("last_error") == ""
    finally:
        fmu.close()
        comp.close()


# --- validation ----------------------------------------------------------------------------------------------------

def test_both_fmus_validate_and_declare_the_interface(fmus, geometry):
    from fmpy import read_model_description

    from colontwin.fmi.build import validate
    from colontwin.manometry import sensor_z

    n = geometry.mesh.topology.index_map(0).size_local
    M = scenes.load("healthy_3d").section("lumen").n_profile
    expect = {"ColonEP": {"u_s": ("output", n), "u_s_sensor": ("output", 36), "u_i_sensor": ("output", 36),
                          "displacement": ("input", 3 * n)},
              "ColonMechanics": {"u_s": ("input", n), "displacement": ("output", 3 * n),
                                 "p_sensor": ("output", 36), "r_inner": ("output", 36), "r_outer": ("output", 36),
                                 "r_profile": ("output", M)},
              "ColonLumen": {"r_profile": ("input", M), "p_profile": ("output", M), "p_sensor": ("output", 36),
                             "flow": ("output", M)}}
    assert set(fmus) == set(expect)  # the catalogue's healthy scene has a lumen: three FMUs
    with zipfile.ZipFile(fmus["ColonLumen"]) as z:  # the 1-D lumen carries the tube's dimensions, not the mesh
        names = set(z.namelist())
        assert "resources/colon.json" in names and "resources/colon.msh" not in names
    for name, path in fmus.items():
        assert validate(path) == [], name
        md = read_model_description(str(path))
        assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
        var = {v.name: v for v in md.modelVariables}
        for block, (causality, size) in expect[name].items():
            assert f"{block}[{size}]" in var and f"{block}[{size + 1}]" not in var, (name, block)
            vrs = [var[f"{block}[{i}]"].valueReference for i in range(1, size + 1)]
            assert vrs == list(range(vrs[0], vrs[0] + size)) and var[f"{block}[1]"].causality == causality
        assert float(var["length"].start) == geometry.length
        assert float(var["inner_radius"].start) == geometry.inner_radius
        if name == "ColonLumen":
            assert int(var["n_profile"].start) == M
        else:
            assert int(var["n_nodes"].start) == n
        z = [float(var[f"sensor_z[{i}]"].start) for i in range(1, 37)]
        assert np.allclose(z, sensor_z(geometry.length), rtol=0, atol=1e-12)
    mech = {v.name: v for v in read_model_description(str(fmus["ColonMechanics"])).modelVariables}
    assert mech["p_sensor[1]"].unit == "kPa" and mech["p0"].variability == "tunable"


# --- a second FMI tool: OSP libcosim from the SSP package ----------------------------------------------------------

@pytest.mark.parametrize("model", ["full", "axisymmetric"])
def test_libcosim_runs_the_ssp_and_matches_the_master_one_step_behind(fmus, tmp_path, model):
    from colontwin.coupling import run_scene
    from colontwin.fmi.ssp import read_ssd
    from colontwin.manometry.hrm import read_hrm_csv
    from colontwin.twin.specs import colon_ssp

    steps = 3
    scene = _scene(model, t_end=steps * H)
    ssp = colon_ssp(fmus, tmp_path / "ColonTwin.ssp", scenes.resolve_plan(scene, "quick"))
    desc = read_ssd(ssp)
    params = {c["name"]: c["parameters"] for c in desc["components"]}
    assert params["ColonEP"]["warmup"] == ("Real", WARMUP) and params["ColonEP"]["patch_enabled"] == ("Boolean", False)
    assert params["ColonMechanics"]["element"] == ("String", "P1P1") and desc["step_size"] == H
    assert params["ColonMechanics"]["model"] == ("String", model)  # the section: a parameter of the same FMU
    n = sum(1 for c in desc["connections"] if c[1].startswith("u_s["))
    m = sum(1 for c in desc["connections"] if c[1].startswith("r_profile["))
    # u_s EP -> mechanics, r_profile mechanics -> lumen; no displacement back without feedback
    assert len(desc["connections"]) == n + m and n > 3000 and m == scene.section("lumen").n_profile
    assert [c["name"] for c in desc["components"]] == ["ColonEP", "ColonMechanics", "ColonLumen"]

    out = tmp_path / "cosim.npz"
    proc = run_host("host_colon_libcosim.py", ssp, steps, out, timeout=600)
    assert proc.returncode == 0, f"exit {proc.returncode}\n{proc.stderr[-3000:]}"
    cosim = np.load(out)
    assert np.array_equal(cosim["time_ns"], [400_000_000 * (k + 1) for k in range(steps)])
    assert not cosim["skipped"].any()

    run_scene(_scene(model, t_end=(steps - 1) * H), tmp_path / "master", fmus=fmus, progress=False)
    t_m, p_m = read_hrm_csv(tmp_path / "master" / "hrm_lame.csv")  # hrm.csv is the catheter (lumen) reading
    assert np.allclose(t_m, [0.4, 0.8])
    # Jacobi: libcosim's mechanics at t_{k+1} solved with EP's u_s(t_k); the master's at t_k with the same u_s(t_k)
    p_c = cosim["p_sensor"][1:]
    scale = np.abs(p_m).max()
    assert scale > 1e-3  # an active wave loads the sensors
    shifted = np.abs(p_c - p_m).max()
    unshifted = np.abs(cosim["p_sensor"][:-1] - p_m).max()
    # hrm.csv holds 6 significant digits (<= 5e-7 relative); the mechanics re-solve stops at ||R|| < 1e-3 (1e-4
    # of the peak, docs/model.md, mechanics) and libcosim's solve at u_s(t_1) starts from its u_s(t_0) solution, the
    # master's from rest: see the module notes
    assert shifted <= 5e-7 * np.abs(p_m) .max() + 1e-4 * scale, (shifted, unshifted)
    assert unshifted > 100 * shifted  # the one-step lag is the whole difference


# --- FMU state rollback --------------------------------------------------------------------------------------------

def test_ep_fmu_state_rollback(fmus, tmp_path):
    scene = _scene()
    fmu = _open(fmus["ColonEP"], "ep", tmp_path, {**scene.ep.as_dict(), "patch_enabled": False, "warmup": WARMUP})
    try:
        outs = ("u_s", "u_s_sensor", "u_i_sensor")
        before = {k: fmu.get_block(k) for k in outs}
        state = fmu.slave.getFMUstate()
        fmu.slave.doStep(0.0, H)
        first = {k: fmu.get_block(k) for k in outs}
        fmu.slave.setFMUstate(state)
        restored = {k: fmu.get_block(k) for k in outs}
        fmu.slave.doStep(0.0, H)
        again = {k: fmu.get_block(k) for k in outs}
        blob = fmu.slave.serializeFMUstate(state)
        fmu.slave.setFMUstate(fmu.slave.deSerializeFMUstate(blob))
        fmu.slave.doStep(0.0, H)
        from_bytes = {k: fmu.get_block(k) for k in outs}
        fmu.slave.freeFMUstate(state)
        assert fmu.get("last_error") == ""
    finally:
        fmu.close()
    assert np.abs(first["u_s"] - before["u_s"]).max() > 1e-2  # the step changed the field (a wave is under way)
    for k in outs:
        assert np.array_equal(restored[k], before[k]), k
        assert np.array_equal(again[k], first[k]), k
        assert np.array_equal(from_bytes[k], first[k]), k
    assert len(blob) > 4 * 8 * first["u_s"].size  # u_s, v_s, u_i, v_i of the solver are in the state


def test_mechanics_fmu_state_rollback(mech_fmu):
    for k in MECH_OUT:
        assert np.array_equal(mech_fmu["restored"][k], mech_fmu["uniform"][k]), k
    # The re-solve after the rollback starts from the same state and inputs but is preconditioned by the LU kept from
    # the discarded step (the factorisation is a solver cache, not part of the FMU state): it converges to the same
    # solution within the re-solve tolerance (||R|| < resolve_atol = 1e-6 kPa cm^2), not bit for bit.
    err = _close(mech_fmu["wave_again"], mech_fmu["wave"])
    assert max(err.values()) <= 1e-6, err
    assert np.abs(mech_fmu["wave"]["p_sensor"] - mech_fmu["uniform"]["p_sensor"]).max() > 1e-2
