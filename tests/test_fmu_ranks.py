"""FMUs whose solver runs on its own MPI worker group (``colontwin.fmi.remote``): the FMI host stays serial.

* The toy block component (``tests/fmus/toy_component.py``: a slice of the nodes per rank, an allreduce per step)
  through :class:`RemoteComponent` on 1, 2 and 3 ranks equals the in-process one; its state goes through the proxy
  (per rank), a worker exception comes back as the same exception type, a state of another group size is refused.
* The group fails clearly: a launcher that never connects times out with the configured limit in the message, one
  that exits says its exit code and output.
* The toy FMU (``ToyRemote``) under a plain fmpy host in a fresh interpreter: ranks = 1 (in process), a worker of
  one rank and ranks = 2 give the same outputs, a NaN input is fmi2Discard with the same message, the serialized
  FMU state restores, the host exits 0; a host killed with SIGKILL leaves no worker process behind.
* ColonMechanics (quick mesh, P1/P1) with a worker of one rank and with ranks = 2 under the plain fmpy host matches
  the serial FMU's p_sensor within 1e-6 kPa over three steps of a travelling activation band; exit 0.
* ColonEP with ranks = 2 (16 s of warm-up, five steps) matches the serial FMU within 1e-12, and its serialized FMU
  state (one part per rank) restores a step.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
from toy import HERE, run_host  # noqa: E402

from colontwin.fmi.component import ComponentFactory  # noqa: E402
from colontwin.fmi.remote import RemoteComponent, RemoteError  # noqa: E402

N = 12
TOY = ComponentFactory("toy_component", "make", {"n": N, "q0": 0.5}, sys_path=(str(HERE),))


def _drive(component, q: np.ndarray, H: float = 0.1) -> list[np.ndarray]:
    rows = [component.blocks["T"].copy()]
    for k, row in enumerate(q):
        component.blocks["q"][:] = row
        component.step(k * H, H)
        rows.append(component.blocks["T"].copy())
    return rows


@pytest.mark.parametrize("ranks", [1, 2, 3])
def test_toy_remote_component_equals_in_process(ranks):
    from toy_component import ToyError

    q = np.random.default_rng(0).random((4, N))
    local = TOY.build()
    expected = _drive(local, q)
    remote = RemoteComponent(TOY, ranks)
    try:
        assert remote.scalars["size"] == ranks and len(remote.group.pids) == ranks
        got = _drive(remote, q[:2])
        state = remote.get_state()
        got += _drive(remote, q[2:])[1:]
        assert np.abs(np.array(got) - np.array(expected)).max() < 1e-14
        assert remote.scalars["steps"] == 4
        remote.blocks["q"][3] = np.nan
        with pytest.raises(ToyError, match="NaN in the input q"):
            remote.step(0.4, 0.1)
        remote.set_state(state)  # the state of step 2, per rank
        assert remote.scalars["steps"] == 2
        assert np.abs(remote.blocks["T"] - expected[2]).max() < 1e-14
        assert np.abs(np.array(_drive(remote, q[2:])[1:]) - np.array(expected[3:])).max() < 1e-14
        other = {"worker_ranks": ranks + 1, "per_rank": []}
        with pytest.raises(ValueError, match=f"on {ranks + 1} rank"):
            remote.set_state(other)
        remote.update_params({"q0": 0.0})
        local.update_params({"q0": 0.0})
        assert np.abs(_drive(remote, q[:1])[1] - _drive(local, q[:1])[1]).max() < 1e-14
    finally:
        remote.close()
        local.close()
    assert remote.group is None


@pytest.mark.parametrize("rank", [0, 1])
def test_a_rank_failing_alone_aborts_the_group_clearly(rank, monkeypatch):
    from toy_component import ToyError

    monkeypatch.setenv("COLONTWIN_WORKER_GRACE", "1")
    remote = RemoteComponent(TOY, 2)
    try:
        remote.blocks["q"][0] = np.inf if rank == 0 else -np.inf
        t0 = time.perf_counter()
        # rank 0 sends its error before aborting; rank 1's error is in the group's output
        with pytest.raises(ToyError if rank == 0 else RemoteError, match=f"rank {rank} fails alone"):
            remote.step(0.0, 0.1)
        assert time.perf_counter() - t0 < 20
        with pytest.raises(RemoteError, match="aborted|gone"):
            remote.step(0.0, 0.1)
    finally:
        remote.close()


def test_launcher_of_an_embedded_interpreter_is_the_environments(monkeypatch, tmp_path):
    """In a C/C++ host ``sys.executable`` is the host program: the workers take ``<prefix>/bin/python3`` and the
    ``mpiexec`` of the ``site-packages`` on ``sys.path`` (the venv the README's PYTHONPATH names)."""
    from colontwin.fmi import remote

    venv_bin = Path(sys.executable).parent
    site = next(p for p in sys.path if p.endswith("site-packages") and (Path(p).parents[2] / "bin" / "mpiexec").is_file())
    monkeypatch.setattr(sys, "executable", "/opt/osp/bin/cosim")
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "python3.13-shared"))
    monkeypatch.setattr(sys, "path", ["/nowhere", site])
    monkeypatch.delenv("COLONTWIN_MPIEXEC", raising=False)
    mpiexec, python = remote.find_launcher()
    assert python == str(tmp_path / "python3.13-shared" / "bin" / "python3")
    assert mpiexec == [str(Path(site).parents[2] / "bin" / "mpiexec")] and Path(mpiexec[0]).parent == venv_bin
    monkeypatch.setenv("COLONTWIN_MPIEXEC", "srun --mpi=pmi2")
    assert remote.find_launcher()[0] == ["srun", "--mpi=pmi2"]


def test_a_group_dropped_without_close_exits():
    import gc

    remote = RemoteComponent(TOY, 2)
    pids, workdir = list(remote.group.pids), remote.group.workdir
    assert all(_alive(p) for p in pids)
    del remote
    gc.collect()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids) and not workdir.exists()


def test_group_that_never_connects_times_out_clearly():
    t0 = time.perf_counter()
    with pytest.raises(RemoteError, match=r"did not connect within 1\.5 s"):
        RemoteComponent(TOY, 2, start_timeout=1.5, launcher=["sh", "-c", "sleep 30", "launcher"])
    assert time.perf_counter() - t0 < 10


def test_group_that_exits_reports_code_and_output():
    with pytest.raises(RemoteError, match=r"exited with code 3 before connecting.*no MPI here"):
        RemoteComponent(TOY, 2, launcher=["sh", "-c", "echo no MPI here >&2; exit 3", "launcher"])


# --- through FMI, in a plain fmpy host -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def toy_fmu(tmp_path_factory) -> Path:
    from colontwin.fmi.build import build_fmu

    return build_fmu(HERE / "ToyRemote.py", tmp_path_factory.mktemp("toyremote") / "ToyRemote.fmu",
                     config={"n_nodes": N}, project_files=[HERE / "toy_component.py"])


def _inputs(tmp: Path, H: float, **blocks) -> Path:
    path = tmp / "inputs.npz"
    np.savez(path, H=H, **blocks)
    return path


def test_toy_fmu_on_worker_groups_equals_in_process_under_fmpy(toy_fmu, tmp_path):
    inputs = _inputs(tmp_path, 0.1, q=np.random.default_rng(1).random((5, N)))
    runs = {}
    for label, params in (("serial", []), ("worker", ["worker=true"]), ("ranks2", ["ranks=2"])):
        out = tmp_path / f"{label}.npz"
        proc = run_host("host_ranks.py", toy_fmu, inputs, *params, "--redo", "2", "--nan", "3", out)
        assert proc.returncode == 0, f"{label}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
        assert proc.stdout.strip().endswith("5 steps")
        runs[label] = dict(np.load(out))
    ref = runs["serial"]
    assert list(ref["rec_size"]) == [1] * 6 and list(runs["ranks2"]["rec_size"]) == [2] * 6
    for label, run in runs.items():
        assert str(run["last_error"]) == ""
        assert np.abs(run["rec_T"] - ref["rec_T"]).max() < 1e-14, label
        assert np.array_equal(run["redo_T"], run["first_T"]), label  # deserialized state, step again
        assert list(run["rec_steps"]) == list(range(6))
        assert int(run["nan_status"]) == 2, label  # fmi2Discard
        assert "ToyError: NaN in the input q at t = 0.3 s" in str(run["nan_error"]), label
    assert "on worker rank 0" in str(runs["ranks2"]["nan_error"])


def _descendants(pid: int) -> set[int]:
    """All live descendants of ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            found.add(c)
            todo.append(c)
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_killing_the_host_leaves_no_worker(toy_fmu, tmp_path):
    inputs = _inputs(tmp_path, 0.1, q=np.ones((2, N)))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    host = subprocess.Popen([sys.executable, str(HERE / "host_ranks.py"), str(toy_fmu), str(inputs), "ranks=2",
                             "--sleep", str(tmp_path / "out.npz")], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True)
    try:
        assert host.stdout.readline().strip() == "sleeping"
        workers = _descendants(host.pid)
        names = [Path(f"/proc/{p}/exe").resolve().name for p in workers if _alive(p)]
        # mpiexec, its proxy and the two Python ranks
        assert len(names) >= 4 and sum(n.startswith("python") for n in names) == 2, names
        argv = [Path(f"/proc/{p}/cmdline").read_bytes().split(b"\0") for p in workers if _alive(p)]
        address = next(a[a.index(b"colontwin.fmi.worker") + 1] for a in argv if b"colontwin.fmi.worker" in a)
        folder = Path(address.decode()).parent
        assert folder.name.startswith("colontwin-worker-") and folder.is_dir()
    finally:
        host.send_signal(signal.SIGKILL)
        host.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.2)
    assert not [p for p in workers if _alive(p)], "worker processes outlived the killed host"
    assert not folder.exists()  # the orphaned rank 0 removed the group's folder


# --- ColonMechanics ------------------------------------------------------------------------------------------------

H = 0.4
STEPS = 3


@pytest.fixture(scope="module")
def mech_fmu(healthy_3d_fmus) -> Path:
    return healthy_3d_fmus["ColonMechanics"]  # conftest.py: built once a session


@pytest.fixture(scope="module")
def band(mech_fmu, tmp_path_factory) -> Path:
    """u_s (input node order) of an activation band travelling distally at 2 cm/s, one row per step."""
    import zipfile

    import dolfinx
    from mpi4py import MPI

    from colontwin.geometry import input_node_order, load_colon

    tmp = tmp_path_factory.mktemp("band")
    with zipfile.ZipFile(mech_fmu) as z:
        for name in ("colon.msh", "colon.json"):
            z.extract(f"resources/{name}", tmp)
    geometry = load_colon(tmp / "resources" / "colon.msh", MPI.COMM_SELF)
    V = dolfinx.fem.functionspace(geometry.mesh, ("Lagrange", 1))
    n = V.dofmap.index_map.size_local
    z = np.empty(n)
    z[np.asarray(input_node_order(V))[:n]] = V.tabulate_dof_coordinates()[:n, 2]
    rows = [np.exp(-(((z - 10.0 - 2.0 * H * k) / 3.0) ** 2)) for k in range(1, STEPS + 1)]
    return _inputs(tmp, H, u_s=np.array(rows))


def test_mechanics_fmu_with_ranks_matches_serial_under_fmpy(mech_fmu, band, tmp_path):
    runs = {}
    for label, params in (("serial", []), ("worker", ["worker=true"]), ("ranks2", ["ranks=2"])):
        out = tmp_path / f"{label}.npz"
        t0 = time.perf_counter()
        proc = run_host("host_ranks.py", mech_fmu, band, "element=P1P1", *params, out, timeout=900)
        assert proc.returncode == 0, f"{label}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
        assert proc.stdout.strip().endswith(f"{STEPS} steps")
        runs[label] = dict(np.load(out))
        runs[label]["wall"] = time.perf_counter() - t0
        assert str(runs[label]["last_error"]) == "", runs[label]["last_error"]
    ref = runs["serial"]["rec_p_sensor"]
    assert ref.shape == (STEPS + 1, 36) and np.abs(ref[-1]).max() > 1e-3  # the band really loads the wall
    for label in ("worker", "ranks2"):
        dp = np.abs(runs[label]["rec_p_sensor"] - ref).max()
        du = np.abs(runs[label]["rec_displacement"] - runs["serial"]["rec_displacement"]).max()
        print(f"{label}: max |dp_sensor| = {dp:.3e} kPa, max |du| = {du:.3e} cm, wall {runs[label]['wall']:.1f} s "
              f"(serial {runs['serial']['wall']:.1f} s)")
        assert dp < 1e-6, f"{label}: max |p_sensor - serial| = {dp:.3e} kPa"
        assert du < 1e-6, f"{label}: max |displacement - serial| = {du:.3e} cm"


def test_ep_fmu_with_ranks_matches_serial_under_fmpy(mech_fmu, band, tmp_path):
    ep_fmu = mech_fmu.with_name("ColonEP.fmu")
    n = np.load(band)["u_s"].shape[1]
    inputs = _inputs(tmp_path, H, displacement=np.zeros((5, 3 * n)))
    runs = {}
    for label, params in (("serial", []), ("ranks2", ["ranks=2"])):
        out = tmp_path / f"{label}.npz"
        proc = run_host("host_ranks.py", ep_fmu, inputs, "warmup=16", *params, "--redo", "2", out, timeout=600)
        assert proc.returncode == 0, f"{label}: exit {proc.returncode}\n{proc.stderr[-3000:]}"
        runs[label] = dict(np.load(out))
    for name in ("u_s", "u_s_sensor", "u_i_sensor"):
        ref = runs["serial"][f"rec_{name}"]
        assert np.abs(runs["ranks2"][f"rec_{name}"] - ref).max() < 1e-12, name
    assert runs["serial"]["rec_u_s"].max() > 0.8  # a slow wave under way
    assert np.abs(runs["ranks2"]["redo_u_s"] - runs["ranks2"]["first_u_s"]).max() < 1e-12


def test_scene_key_fmu_ranks_runs_the_twin_fmus_on_worker_groups(tmp_path, healthy_3d_fmus, quick_healthy_3d_direct):
    """``[run] fmu_ranks = 2``: the FMI master sets ColonEP's and ColonMechanics' ``ranks``; the run writes what the
    serial in-process loop writes (to the solver tolerance; the loop's run is conftest's QUICK_HEALTHY_3D); the
    in-process driver refuses the key."""
    import json

    from conftest import QUICK_HEALTHY_3D

    from colontwin import scenes
    from colontwin.coupling import run_scene
    from colontwin.twin.specs import parameter_values

    scene = scenes.load("healthy_3d", {**QUICK_HEALTHY_3D, "run": {**QUICK_HEALTHY_3D["run"], "fmu_ranks": 2}})
    plan = scenes.resolve_plan(scene, "quick")
    values = parameter_values(plan)
    assert values["ColonEP"]["ranks"] == values["ColonMechanics"]["ranks"] == 2 and "ranks" not in values["ColonLumen"]
    assert "ranks" not in parameter_values(scenes.resolve_plan(scenes.load("healthy_3d")))["ColonMechanics"]  # 1: the FMUs' default
    s_m = run_scene(scene, tmp_path / "master", "quick", fmus=healthy_3d_fmus, progress=False)
    direct, s_d = quick_healthy_3d_direct
    assert s_m["status"] == s_d["status"] == "completed"
    m, d = (np.loadtxt(k / "hrm_lame.csv", delimiter=",", skiprows=1, ndmin=2) for k in (tmp_path / "master", direct))
    assert m.shape == d.shape == (3, 37) and np.abs(m - d).max() <= 1e-6 * max(1.0, np.abs(d).max())
    assert json.loads((tmp_path / "master" / "summary.json").read_text())["status"] == "completed"
    with pytest.raises(ValueError, match="fmu_ranks"):
        run_scene(scene, tmp_path / "bad", "quick", driver="direct", progress=False)
