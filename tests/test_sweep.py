"""``colontwin sweep`` on Dask: grids, a LocalCluster, lost workers, ``--resume``, Slurm/PBS job scripts, sweep.md.

The runs are EP alone on the quick mesh (the ``entrainment`` scene, a few simulated seconds: ~2 s a run), on at most
2 worker processes of 1 thread. The patch grid runs two coupled patch runs and their healthy reference (one
coupled step after the cached 16 s warm-up would leave no row to compare: three steps, P1/P1 mechanics).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import colontwin
from colontwin import cli, scenes
from colontwin.sweep import ClusterOptions, grid
from colontwin.sweep.cluster import jobqueue_cluster

SRC = Path(colontwin.__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")])}
EP = ["entrainment", "--quick", "--driver", "direct"]
GRID = ["--grid", "ep.D_si=0.3,0.6", "--grid", "ep.k_s=10,20"]
NAMES = ["D_si=0.3,k_s=10", "D_si=0.3,k_s=20", "D_si=0.6,k_s=10", "D_si=0.6,k_s=20"]


def _sweep(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "colontwin.cli", "sweep", *args], env=ENV, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def _finish(proc: subprocess.Popen, timeout: float = 300) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def _rows(path: Path) -> dict[str, dict[str, str]]:
    """sweep.md's table: run -> column -> cell."""
    lines = [ln for ln in path.read_text().splitlines() if ln.startswith("| ") and not ln.startswith("| ---")]
    head = [c.strip() for c in lines[0].strip("|").split(" | ")]
    return {cells[0]: dict(zip(head, cells)) for cells in
            ([c.strip() for c in ln.strip("|").split(" | ")] for ln in lines[1:])}


def _wait(predicate, timeout: float = 120.0, what: str = "") -> None:
    t0 = time.monotonic()
    while not predicate():
        assert time.monotonic() - t0 < timeout, f"timed out waiting for {what}"
        time.sleep(0.05)


def _manifest(folder: Path) -> dict:
    try:
        return json.loads((folder / "sweep.json").read_text())
    except (OSError, ValueError):
        return {"runs": {}}


def _completed(folder: Path) -> int:
    return sum(r["status"] == "completed" for r in _manifest(folder)["runs"].values())


def test_grid_on_two_workers_matches_single_runs(tmp_path):
    out = tmp_path / "sweep"
    rc, stdout, err = _finish(_sweep(*EP, "--t-end", "2", *GRID, "--workers", "2", "--out", str(out)))
    assert rc == 0, err[-3000:]
    assert "Dask LocalCluster of 2 worker(s); dashboard http" in err
    assert stdout.splitlines()[-1] == f"sweep: 4 of 4 completed; table in {out / 'sweep.md'}"
    rows = _rows(out / "sweep.md")
    assert sorted(rows) == NAMES
    for name, row in rows.items():
        d_si, k_s = re.fullmatch(r"D_si=(.*),k_s=(.*)", name).groups()
        assert (row["ep.D_si"], row["ep.k_s"], row["status"], row["attempts"], row["rows"]) == (d_si, k_s,
                                                                                            "completed", "1", "20")
    assert len({row["EP: max u_s"] for row in rows.values()}) == 4  # every grid value acts
    assert (out / "sweep.png").is_file()
    for name in (NAMES[0], NAMES[3]):  # two corners of the grid, run alone
        d_si, k_s = re.fullmatch(r"D_si=(.*),k_s=(.*)", name).groups()
        single = tmp_path / f"single-{name}"
        assert cli.main(["run", *EP, "--t-end", "2", "--set", f"ep.D_si={d_si}", "--set", f"ep.k_s={k_s}",
                         "--out", str(single), "--no-progress", "-q"]) == 0
        summary = json.loads((single / "summary.json").read_text())
        assert rows[name]["EP: max u_s"] == format(summary["entrainment"]["u_s_range"][1], ".4g")
        assert (out / name / "u_s.csv").read_text() == (single / "u_s.csv").read_text()


def test_lost_worker_resubmitted_then_failed_after_retries(tmp_path):
    """Two runs of 300 s EP on two workers, --retries 1: run A's worker killed once (resubmitted, completes), run B's
    killed twice (reported failed)."""
    out = tmp_path / "sweep"
    proc = _sweep(*EP, "--t-end", "300", "--grid", "ep.D_si=0.3,0.6", "--workers", "2", "--retries", "1", "-q",
                  "--out", str(out))
    a, b = out / "D_si=0.3", out / "D_si=0.6"

    def started(folder: Path, attempt: int) -> int:
        """Wait until ``attempt`` of the run in ``folder`` has started its run; its worker's pid."""
        def running() -> bool:
            text = (folder / "run.log").read_text() if (folder / "run.log").is_file() else ""
            return text.count("# attempt ") == attempt and "\ncolontwin: " in text[text.rfind("# attempt "):]

        _wait(running, what=f"attempt {attempt} of {folder.name}")
        return int(re.findall(r"# attempt \d+: worker pid (\d+)", (folder / "run.log").read_text())[-1])

    # one loss at a time: a run resubmitted to a worker that died too (unnoticed yet) counts that loss as well
    os.kill(started(a, 1), signal.SIGKILL)
    started(a, 2)
    os.kill(started(b, 1), signal.SIGKILL)
    os.kill(started(b, 2), signal.SIGKILL)
    rc, stdout, err = _finish(proc)
    assert rc == 1, err[-3000:]
    rows = _rows(out / "sweep.md")
    assert rows["D_si=0.3"]["status"] == "completed" and rows["D_si=0.3"]["attempts"] == "2"
    assert rows["D_si=0.3"]["rows"] == "3000"
    assert len((a / "u_s.csv").read_text().splitlines()) == 3001  # no row lost or written twice
    assert rows["D_si=0.6"]["status"] == "failed: lost with its worker 2 time(s) (Dask KilledWorker)"
    assert rows["D_si=0.6"]["attempts"] == "2"
    assert "D_si=0.6: failed" in stdout


def test_resume_runs_only_what_did_not_complete(tmp_path):
    """Ctrl-C once 2 of 4 runs completed (one worker), then --resume on a running scheduler of 2 workers."""
    out = tmp_path / "sweep"
    proc = _sweep(*EP, "--t-end", "2", *GRID, "--workers", "1", "-q", "--out", str(out))
    _wait(lambda: _completed(out) >= 2, what="2 runs completed")
    proc.send_signal(signal.SIGINT)
    rc, _, err = _finish(proc)
    assert rc == 130, err[-3000:]
    before = {n for n, r in _manifest(out)["runs"].items() if r["status"] == "completed"}
    assert len(before) in (2, 3)  # the third may finish while the cluster closes
    stamps = {n: (out / n / "u_s.csv").stat().st_mtime_ns for n in before}
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as running:
        rc, stdout, err = _finish(_sweep("--resume", str(out), "--scheduler", running.scheduler_address, "-q"))
    assert rc == 0, err[-3000:]
    ran = [line.split(":")[0] for line in stdout.splitlines()[:-1]]
    assert sorted(ran) == sorted(set(NAMES) - before)
    assert {n: (out / n / "u_s.csv").stat().st_mtime_ns for n in before} == stamps
    assert all(r["status"] == "completed" for r in _manifest(out)["runs"].values())
    assert sorted(_rows(out / "sweep.md")) == NAMES


@pytest.mark.parametrize("kind, lines", [
    ("slurm", ["#SBATCH -p short", "#SBATCH --cpus-per-task=4", "#SBATCH --mem=8G", "#SBATCH -t 02:00:00"]),
    ("pbs", ["#PBS -q short", "#PBS -l select=1:ncpus=4:mem=", "#PBS -l walltime=02:00:00"])])
def test_job_script_carries_the_resources(kind, lines):
    cluster = jobqueue_cluster(ClusterOptions(kind=kind, cores=4, memory="8GB", walltime="02:00:00", queue="short",
                                              ranks=2))
    try:
        script = cluster.job_script()
    finally:
        cluster.close()
    for line in lines:
        assert line in script, script
    assert "export OMP_NUM_THREADS=1" in script and "--nthreads 4" in script and "--resources ranks=4" in script


def test_patch_grid_plans_a_healthy_reference_per_mesh():
    runs = grid.plan(["stiff_patch"], ["patch.mu_patch=1.25,5", "geometry.r_max=2,3"], ["run.t_end=1.2"])
    assert [r.name for r in runs] == ["healthy,r_max=2", "healthy,r_max=3", "mu_patch=1.25,r_max=2",
                                      "mu_patch=1.25,r_max=3", "mu_patch=5,r_max=2", "mu_patch=5,r_max=3"]
    ref = runs[0]
    assert ref.role == "reference" and ref.sets == ("run.t_end=1.2", "patch.patch_enabled=false", "geometry.r_max=2")
    assert runs[2].reference == "healthy,r_max=2" and runs[2].sets[-2:] == ("patch.mu_patch=1.25", "geometry.r_max=2")
    assert all(r.reference is None for r in grid.plan(["healthy_3d"], ["ep.D_si=0.3,0.6"], []))


def test_patch_grid_ratio_against_the_healthy_run(tmp_path):
    out = tmp_path / "sweep"
    rc, _, err = _finish(_sweep("stiff_patch", "--quick", "--driver", "direct", "--t-end", "1.2", "--warmup", "16",
                                "--set", "mechanics.element=P1P1", "--set", "mechanics.model=full", "--set",
                                "ep.mesh_preset=same", "--set", "ep.dt=0.1", "--set", "run.H=0.4",  # the 3-D quick mesh
                                "--grid", "patch.mu_patch=5", "--workers", "2",
                                "-q", "--out", str(out)))
    assert rc == 0, err[-3000:]
    rows = _rows(out / "sweep.md")
    assert list(rows) == ["healthy", "mu_patch=5"]
    assert rows["healthy"]["patch peak ratio, catheter"] == "(reference)"
    summary = json.loads((out / "healthy" / "summary.json").read_text())
    assert summary["patch"]["enabled"] is False and summary["rows"] == 3
    for reading, column in (("catheter", "patch peak ratio, catheter"), ("lame", "patch peak ratio, Lame")):
        res = json.loads((out / "compare" / f"healthy-{reading}" / "compare.json").read_text())  # colontwin compare
        assert [r["label"] for r in res["runs"]] == ["healthy", "mu_patch=5"] and res["reading"] == reading
        assert rows["mu_patch=5"][column] == format(res["runs"][1]["patch_effect"]["peak_ratio"], ".4g")
    assert rows["mu_patch=5"]["peak p, catheter (kPa)"].count(" / ") == 2
    assert (out / "sweep.png").is_file()


def test_sweep_checks_every_run_before_submitting(capsys, tmp_path):
    cases = [(["entrainment", "--grid", "ep.D_si"], "expected SECTION.KEY=V1,V2"),
             (["entrainment", "--grid", "ep.nope=1,2"], "nope"),
             (["entrainment", "--grid", "ep.D_si=0.3,-1"], "D_si"),
             (["entrainment", "--grid", "ep.D_si=0.3", "--set", "ep.D_si=0.4"], "both in --set and in --grid"),
             (["entrainment", "no_such_scene"], "no scene 'no_such_scene'"),
             (["entrainment", "entrainment"], "would both write entrainment/"),
             (["healthy_3d", "--ranks", "2"], "run healthy_3d: the FMI master (--driver fmpy) is serial"),
             (["entrainment", "--ranks", "2", "--driver", "direct"], "EP-only scenes run on one process"),
             (["entrainment", "--workers", "0"], "--workers 0: at least 1"),
             (["--resume", str(tmp_path)], "no sweep.json")]
    for k, (args, message) in enumerate(cases):
        assert cli.main(["sweep", *args, "--out", str(tmp_path / f"c{k}")]) == 2, args
        err = capsys.readouterr().err
        assert message in err and err.startswith("colontwin: error: ") and err.count("\n") == 1, (args, err)
    assert not any((tmp_path / f"c{k}").exists() for k in range(len(cases)))


def test_ranks_take_runs_that_write_checkpoints():
    """Checkpoints and their resume run on K ranks (tests/test_mpi.py): a run that writes checkpoints is no longer
    refused for ``--ranks 2`` (it needed ``--set run.checkpoint_every=0`` before); the FMI master still is."""
    from colontwin.coupling.scene import serial_reason

    scene = scenes.load("healthy_3d")
    assert scene.run.checkpoint_every > 0 and serial_reason(scenes.resolve_plan(scene), "direct", 2) is None
    grid.check_ranks(grid.plan(["healthy_3d"], [], []), "direct", 2)  # no SweepError
    assert "FMI master" in serial_reason(scenes.resolve_plan(scene), "fmpy", 2)
