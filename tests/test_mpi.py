"""The in-process driver on 2 MPI ranks (``mpiexec -n 2 colontwin run ... --driver direct``) against 1 rank.

* The parallel input node order: on 2 ranks the owned P1 dofs of both ranks map one-to-one onto the N nodes of the
  curved quick mesh, and the node each index names is the one the serial order names (same coordinates).
* A coupled run (healthy, quick mesh, P1/P1, two steps of H = 0.8 s after a 16 s warm-up) on 2 ranks writes the same
  rows and times as on 1 rank, p_sensor (Lame and catheter) and the radii equal within 1e-6, the files once, and
  every rank exits 0 (no hang: the subprocess has a timeout).
* What runs on one process only is refused on 2 ranks with one clear line (the FMI master).
* Checkpoints on ranks (a checkpoint every step, so the runs above write them too): a 2-rank run SIGKILLed (every
  rank, the launcher's process group) after its first checkpoint, then ``--resume`` on 2 ranks, writes the same
  hrm.csv, hrm_lame.csv and radii.csv as the uninterrupted 2-rank run; the 2-rank checkpoint resumed on 1 rank too
  (the checkpoint holds the partition-independent state, colontwin.twin.global_state). Tolerance: the same times,
  values within 1e-4 of the peak, the solver tolerance of tests/test_resume.py (a resumed mechanics factorises its LU
  afresh, its re-solve stops at another iterate within resolve_atol); measured: 1e-6, the CSVs' last digit. A
  checkpoint rank 0 cannot write fails the run on both ranks (exit 1), no hang.

Each run is a subprocess under the wheel's MPICH ``mpiexec``.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

BIN = Path(sys.executable).parent
MPIEXEC = BIN / "mpiexec"
SRC = Path(__file__).resolve().parents[1] / "src"
ARGS = ["run", "healthy_3d", "--quick", "--driver", "direct", "--t-end", "1.6", "--H", "0.8", "--warmup", "16",
        "--set", "mechanics.element=P1P1", "--set", "run.checkpoint_every=1", "-q"]

pytestmark = pytest.mark.skipif(not MPIEXEC.exists(), reason="no mpiexec beside the interpreter")

#: runs the CLI and leaves the rank's exit code in OUT/rc.<rank> (the launcher's own code is checked as well)
_CLI = ("import os, sys; from colontwin.cli import main; rc = main(sys.argv[2:]); "
        "open(os.path.join(sys.argv[1], 'rc.' + os.environ.get('PMI_RANK', '0')), 'w').write(str(rc)); sys.exit(rc)")

_ORDER = """
import dolfinx_solver, dolfinx, numpy as np
from mpi4py import MPI
from colontwin.geometry import build_preset, input_node_order, load_colon
from colontwin.twin.components import NodeOrder
comm = MPI.COMM_WORLD
geo = build_preset("quick", patch=None)
V = dolfinx.fem.functionspace(geo.mesh, ("Lagrange", 1))
n = V.dofmap.index_map.size_global
nodes = NodeOrder(V, n)  # raises unless the owned dofs of all ranks map one-to-one onto the n nodes
owned = comm.allgather(nodes.perm[: nodes.n_owned])
X = np.zeros((n, 3))
nodes.gather(V.tabulate_dof_coordinates()[: nodes.n_owned], X)
if comm.rank == 0:
    serial = load_colon(geo.msh_path, MPI.COMM_SELF)
    Vs = dolfinx.fem.functionspace(serial.mesh, ("Lagrange", 1))
    Xs = np.zeros((n, 3))
    Xs[input_node_order(Vs)] = Vs.tabulate_dof_coordinates()
    both = np.concatenate(owned)
    print("RESULT", comm.size, n, int(both.size), int(np.unique(both).size), int(min(o.size for o in owned)),
          float(np.abs(X - Xs).max()))
"""


def _env():
    # MPICH's waiting ranks yield the core (the machine is shared: a polling rank starves its partner, 4x slower)
    env = dict(os.environ, PYTHONPATH=f"{SRC}{os.pathsep}{os.environ.get('PYTHONPATH', '')}", OMP_NUM_THREADS="1",
               MPIR_CVAR_ENABLE_HEAVY_YIELD="1")
    env.pop("PMI_RANK", None)
    return env


def _run(ranks: int, out: Path, *extra: str, timeout: float = 300) -> subprocess.CompletedProcess:
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-c", _CLI, str(out), *ARGS, "--out", str(out), *extra]
    if ranks > 1:
        cmd = [str(MPIEXEC), "-n", str(ranks), *cmd]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=_env())


def _csv(path: Path) -> np.ndarray:
    return np.loadtxt(path, delimiter=",", skiprows=2 if path.name == "profile.csv" else 1, ndmin=2)


_MATFREE = """
import dolfinx_solver, numpy as np
from mpi4py import MPI
from colontwin.manometry import Manometry
from colontwin.mechanics import MechanicsSolver
from colontwin.mechanics.testing import structured_tube, tube_fibres
out = {}
for solver in ("default", "matfree"):
    mesh, ft = structured_tube(2.5, 3.0, 6.0, 1, 12, 8)
    with MechanicsSolver(mesh, tube_fibres(mesh), {"element": "P2P1", "p0": 0.1, "solver": solver}, facet_tags=ft) as s:
        man = Manometry(s, np.linspace(0.5, 5.5, 6), 2.5, 3.0)
        z = s.V_us.tabulate_dof_coordinates()[: s.V_us.dofmap.index_map.size_local, 2]
        p, kry = [], []
        for k in range(3):
            d = z - 1.5 - 0.4 * k
            kry.append(s.solve(0.5 * (np.tanh((d + 1.5) / 0.5) - np.tanh((d - 1.5) / 0.5))).krylov_iterations)
            p.append(man.measure()["p_sensor"])
        out[solver] = (np.array(p), kry)
(pd, kd), (pm, km) = out["default"], out["matfree"]
if MPI.COMM_WORLD.rank == 0:
    print("RESULT", MPI.COMM_WORLD.size, kd == km, sum(kd), np.abs(pd - pm).max() / np.abs(pd).max())
"""


def test_matfree_equals_default_on_two_ranks():
    """solver = 'matfree' (the Jacobian's action, ghosted vectors and the Dirichlet rows of each rank) reaches
    default's iterates on 2 ranks: the same Krylov counts, p_sensor to 1e-9 of the peak (measured: 1e-15)."""
    proc = subprocess.run([str(MPIEXEC), "-n", "2", sys.executable, "-c", _MATFREE], capture_output=True, text=True,
                          timeout=300, env=_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT")]
    assert len(line) == 1, proc.stdout
    _, size, same, krylov, diff = line[0].split()
    assert int(size) == 2 and same == "True" and int(krylov) > 3
    assert float(diff) <= 1e-9


def test_parallel_input_node_order_is_the_serial_one():
    proc = subprocess.run([str(MPIEXEC), "-n", "2", sys.executable, "-c", _ORDER], capture_output=True, text=True,
                          timeout=300, env=_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT")]
    assert len(line) == 1, proc.stdout
    _, size, n, total, unique, smallest, dx = line[0].split()
    assert int(size) == 2
    assert int(total) == int(unique) == int(n) > 1000  # a bijection onto the N nodes
    assert int(smallest) > 0.2 * int(n)  # both ranks own a real share
    assert float(dx) < 1e-12  # the same node behind every index (coordinates to round-off)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("mpi")
    one = _run(1, root / "one")  # first: it computes the (cached) warm-up the 2-rank run then reads
    two = _run(2, root / "two")
    return (root / "one", one), (root / "two", two)


def test_two_ranks_write_what_one_rank_writes(runs):
    (d1, p1), (d2, p2) = runs
    assert p1.returncode == 0, p1.stderr[-3000:]
    assert p2.returncode == 0, p2.stderr[-3000:]
    assert sorted(f.name for f in d2.glob("rc.*")) == ["rc.0", "rc.1"]
    assert all((d2 / f"rc.{r}").read_text() == "0" for r in (0, 1))
    for name in ("hrm_lame.csv", "hrm.csv", "radii.csv", "profile.csv"):
        a, b = _csv(d1 / name), _csv(d2 / name)
        assert a.shape == b.shape and a.shape[0] == 2, name
        assert np.array_equal(a[:, 0], b[:, 0]), name
        assert np.abs(a[:, 1:] - b[:, 1:]).max() <= 1e-6, name
    lame = _csv(d1 / "hrm_lame.csv")[:, 1:]
    assert np.abs(lame).max() > 0.05  # the wall is loaded: the comparison is not one of zeros
    s1, s2 = (json.loads((d / "summary.json").read_text()) for d in (d1, d2))
    assert s1["mpi_ranks"] == 1 and s2["mpi_ranks"] == 2 and s2["status"] == "completed"
    assert s1["steps"] == s2["steps"] and s2["steps"]["mechanics_solves"] == 2
    for png in ("hrm.png", "traces.png", "hrm_lame.png"):
        assert (d2 / png).stat().st_size > 1000
    assert p2.stdout.count("healthy_3d: 2 steps") == 1  # the result line once (rank 0)


def test_fmi_master_is_refused_on_two_ranks(tmp_path):
    proc = _run(2, tmp_path, "--driver", "fmpy", timeout=120)
    assert proc.returncode != 0
    lines = [ln for ln in proc.stderr.splitlines() if "serial" in ln]
    assert lines and all("--driver direct" in ln for ln in lines), proc.stderr[-2000:]
    assert all((tmp_path / f"rc.{r}").read_text() == "1" for r in (0, 1))


def test_point_on_a_shared_facet_reads_the_mean_of_its_cells():
    """The rule that makes a sample independent of the cell numbering (and so of the partition): a DG field that
    is 1 left of the plane x = 0 and 3 right of it reads 2 on the plane, 1 and 3 off it."""
    import dolfinx_solver  # noqa: F401

    import dolfinx
    from mpi4py import MPI

    from colontwin.sampling import PointSampler

    mesh = dolfinx.mesh.create_box(MPI.COMM_SELF, [[-1, -1, -1], [1, 1, 1]], [4, 3, 3])
    Q = dolfinx.fem.functionspace(mesh, ("DG", 0))
    f = dolfinx.fem.Function(Q)
    cells = np.arange(mesh.topology.index_map(3).size_local, dtype=np.int32)
    mid = dolfinx.mesh.compute_midpoints(mesh, 3, cells)
    f.x.array[Q.dofmap.list[cells, 0]] = np.where(mid[:, 0] < 0, 1.0, 3.0)
    pts = np.array([[0.0, 0.137, -0.281], [0.0, -0.523, 0.419], [-0.3, 0.1, 0.2], [0.4, 0.1, 0.2]])
    assert np.allclose(PointSampler(Q, pts)(f), [2.0, 2.0, 1.0, 3.0], atol=1e-12)


def test_a_failing_start_fails_on_every_rank_without_a_hang(tmp_path):
    """Newton diverges (p0 = -20 kPa sucks the lumen shut) in the wall's start-up solve (docs/model.md, Coupling,
    'Start-up'): both ranks fail together before the first step and exit 1 (every decision of the loop and the step
    cutting is collective); the summary says so."""
    proc = _run(2, tmp_path, "--t-end", "0.8", "--set", "mechanics.p0=-20", "--set", "run.max_halvings=1",
                timeout=300)
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert all((tmp_path / f"rc.{r}").read_text() == "1" for r in (0, 1))
    assert "run failed: the start at t = 0 s failed: ColonMechanics" in proc.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["steps"].get("rollbacks", 0) == 0 and summary["rows"] == 0


def test_a_study_scene_is_refused_on_two_ranks(tmp_path):
    proc = subprocess.run([str(MPIEXEC), "-n", "2", str(BIN / "colontwin"), "run", "calibration_uniaxial", "--quick",
                           "--out", str(tmp_path / "st")], capture_output=True, text=True, timeout=120, env=_env())
    assert proc.returncode == 1
    lines = [ln for ln in proc.stderr.splitlines() if "study scenes run on one process" in ln]
    assert lines, proc.stderr[-2000:]  # the ranks say it (their lines may interleave), none ran the study
    assert not (tmp_path / "st" / "summary.json").exists()


def _resume(ranks: int, out: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", _CLI, str(out), "run", "--resume", str(out), "-q"]
    if ranks > 1:
        cmd = [str(MPIEXEC), "-n", str(ranks), *cmd]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=_env())


def _assert_resumed_like(out: Path, ref: Path, ranks: int, step: int = 1) -> None:
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["rows"] == 2 and summary["mpi_ranks"] == ranks
    assert summary["resumed_from"]["step"] == step
    for name in ("hrm.csv", "hrm_lame.csv", "radii.csv"):
        a, b = _csv(ref / name), _csv(out / name)
        assert a.shape == b.shape and np.array_equal(a[:, 0], b[:, 0]), name  # every row once, the same times
        assert np.abs(a[:, 1:] - b[:, 1:]).max() <= 1e-4 * np.abs(a[:, 1:]).max(), name


def test_two_ranks_killed_then_resumed_on_two_ranks(runs, tmp_path):
    _, (ref, p2) = runs
    assert p2.returncode == 0, p2.stderr[-3000:]
    assert sorted(p.name for p in (ref / "checkpoints").glob("*.ckpt")) == ["step_000001.ckpt", "step_000002.ckpt"]
    out = tmp_path / "killed"
    out.mkdir()
    proc = subprocess.Popen([str(MPIEXEC), "-n", "2", sys.executable, "-c", _CLI, str(out), *ARGS, "--out", str(out)],
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    first, deadline = out / "checkpoints" / "step_000001.ckpt", time.monotonic() + 300
    while proc.poll() is None and not first.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)  # the launcher and both ranks: a batch job's time limit
    _, err = proc.communicate()
    assert proc.returncode == -signal.SIGKILL, err.decode()[-2000:]
    assert len(_csv(out / "hrm.csv")) == 1, "killed after its first checkpoint, before the end"
    assert json.loads((out / "summary.json").read_text())["status"] == "running"
    r = _resume(2, out)
    assert r.returncode == 0, r.stderr[-3000:]
    assert all((out / f"rc.{k}").read_text() == "0" for k in (0, 1))
    assert r.stdout.count("healthy_3d: 2 steps") == 1  # the result line once (rank 0)
    _assert_resumed_like(out, ref, ranks=2)


def test_a_two_rank_checkpoint_resumes_on_one_rank(runs, tmp_path):
    _, (ref, p2) = runs
    assert p2.returncode == 0, p2.stderr[-3000:]
    out = tmp_path / "one"
    shutil.copytree(ref, out)
    (out / "checkpoints" / "step_000002.ckpt").unlink()  # from step 1: step 2 is run again, on one rank
    r = _resume(1, out)
    assert r.returncode == 0, r.stderr[-3000:]
    _assert_resumed_like(out, ref, ranks=1)


def test_a_failed_checkpoint_write_fails_every_rank_without_a_hang(tmp_path):
    """Rank 0 cannot write the checkpoint (``checkpoints`` is a file, not a folder): every rank gets its error and
    exits 1 (colontwin.mpi.root_first), none waits for a rank that failed; the summary says why."""
    tmp_path.mkdir(exist_ok=True)
    (tmp_path / "checkpoints").write_text("not a folder")
    proc = _run(2, tmp_path, "--t-end", "0.8", timeout=300)
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert all((tmp_path / f"rc.{r}").read_text() == "1" for r in (0, 1))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "checkpoints" in summary["error"], summary["error"]
