"""Running the stress table's rows (benchmarks/stress_rows.py) and judging them: each row in a subprocess with a
timeout (``colontwin run``, or an fmpy host feeding one FMU a bad block), its outcome and its defects.

* :func:`run_row` runs one row in a fresh folder and returns its record (outcome, message, defects, wall s);
* :func:`run_hosts` runs the 'host' rows, one fmpy host per FMU instance; the host itself is :func:`host`, run as
  ``python benchmarks/stress_runner.py FMU NAME CASES REPORT``;
* :func:`built_fmus`: the twin's FMUs the 'host' and 'mesh' rows use.

Used by benchmarks/stress.py (the whole table, docs/benchmarks/stress.md) and tests/test_stress.py (the cheap rows).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from stress_rows import BASE, Row

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PYTHON = sys.executable


# --- running a row -------------------------------------------------------------------------------------------------

def _env(extra: dict | None = None) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update(extra or {})
    return env


def _subprocess(argv: list[str], timeout: float, env: dict | None = None) -> tuple[int | None, str, str, float]:
    """(exit code or None on timeout, stdout, stderr, wall s); a timed-out process group is killed."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=ROOT, env=_env(env), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
        rc = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        out, err = proc.communicate()
        rc = None
    return rc, out, err, time.perf_counter() - t0


def cli(args: list[str], timeout: float, env: dict | None = None):
    return _subprocess([PYTHON, "-m", "colontwin.cli", *args], timeout, env)


def _csv_facts(out: Path) -> dict:
    """Rows and NaN/inf count of every CSV in ``out``."""
    import numpy as np

    facts = {}
    for path in sorted(out.glob("*.csv")):
        lines = path.read_text().splitlines()
        head = 2 if lines and lines[0].startswith("z,") else 1
        body = [ln for ln in lines[head:] if ln.strip()]
        bad = 0
        for ln in body:
            vals = np.array([float(v) for v in ln.split(",")])
            bad += int(np.count_nonzero(~np.isfinite(vals)))
        facts[path.name] = {"rows": len(body), "non_finite": bad}
    return facts


def _classify_run(rc, err: str, out: Path, row: Row, res: dict) -> None:
    """Outcome and defects of a CLI run (``res`` updated in place)."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    res["cuts"] = sum(bool(re.search(r"step cut \d+, retrying", ln)) for ln in lines)
    res["halvings"] = sum("retrying with H/2" in ln for ln in lines)
    fails = [ln for ln in lines if ln.startswith(("colontwin: error:", "colontwin: run failed:"))]
    res["message"] = fails[-1] if fails else ""
    defects = res["defects"]
    if rc is None:
        res["outcome"] = "timeout"
        defects.append(f"hang: killed after {row.timeout:g} s")
    elif rc == 0:
        res["outcome"] = "recovered" if res["cuts"] or res["halvings"] else "completed"
    elif rc == 2:
        res["outcome"] = "error"
    elif rc == 1:
        res["outcome"] = "run failed"
    else:
        res["outcome"] = f"crash (exit {rc})"
        defects.append(f"exit status {rc}")
    if any(ln.startswith("Traceback") for ln in lines):
        defects.append("a traceback on stderr")
    if rc in (1, 2) and len(fails) != 1:
        defects.append(f"{len(fails)} error lines (one expected)")
    if rc in (1, 2) and fails and not lines[-1].startswith(("colontwin: error:", "colontwin: run failed:")):
        defects.append("the error is not the last line")
    csvs = _csv_facts(out) if out.is_dir() else {}
    res["csv"] = csvs
    for name, f in csvs.items():
        if f["non_finite"]:
            defects.append(f"{f['non_finite']} NaN/inf values in {name}")
    summary_path = out / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
    res["rows"] = summary.get("rows") if summary else None
    res["rollbacks"] = (summary or {}).get("steps", {}).get("rollbacks", 0)
    if rc == 0 and summary and summary.get("status") != "completed":
        defects.append(f"exit 0 with summary status {summary.get('status')!r}")
    if rc == 1:
        if summary is None:
            defects.append("run failed without summary.json")
        else:
            if summary.get("status") != "failed" or not summary.get("error"):
                defects.append("summary.json does not say failed with the error")
            if summary.get("failed_during") == "setup":  # before the recorder: no CSV, 0 rows
                if summary.get("rows") != 0 or "hrm.csv" in csvs:
                    defects.append("a set-up failure with rows or CSVs")
            elif csvs.get("hrm.csv", {}).get("rows") != summary.get("rows"):
                defects.append(f"hrm.csv has {csvs.get('hrm.csv', {}).get('rows')} rows, summary {summary.get('rows')}")
    if rc == 0 and summary and csvs.get("hrm.csv", {}).get("rows") != summary.get("rows"):
        defects.append("hrm.csv rows differ from the summary's")


def run_row(row: Row, root: Path, fmus: dict | None = None) -> dict:
    """Run one row in a fresh folder under ``root``; returns its record (outcome, message, defects, wall_s, ...).
    ``fmus``: the built FMUs (name -> path) for the 'host' and 'mesh' rows (:func:`built_fmus`)."""
    out = root / row.key
    shutil.rmtree(out, ignore_errors=True)
    res = {"key": row.key, "group": row.group, "setting": row.setting, "defects": [], "message": ""}
    t0 = time.perf_counter()
    if row.kind == "run":
        rc, _, err, _ = cli(["run", "healthy_3d", *BASE, "--out", str(out), *row.args], row.timeout)
        _classify_run(rc, err, out, row, res)
    elif row.kind == "mesh":
        fmu_dir = _broken_fmus(fmus or built_fmus(), out / "fmus", *row.args)
        rc, _, err, _ = cli(["run", "healthy_3d", *BASE, "--out", str(out / "run"), "--t-end", "0.8"], row.timeout,
                            env={"COLONTWIN_FMUS": str(fmu_dir)})
        _classify_run(rc, err, out / "run", row, res)
    elif row.kind == "resume":
        _resume_row(row, out, res)
    elif row.kind == "host":
        return run_hosts([row], root, fmus or built_fmus())[row.key]
    else:
        raise ValueError(f"row {row.key}: unknown kind {row.kind!r}")
    res["wall_s"] = time.perf_counter() - t0
    if row.message and res["outcome"] in ("error", "run failed") and row.kind != "resume":
        if not re.search(row.message, res["message"]):
            res["defects"].append(f"the message does not match {row.message!r}")
    res["expected"] = res["outcome"] in row.expect
    return res


def _resume_row(row: Row, out: Path, res: dict) -> None:
    """A run with a checkpoint every step (2 steps; 1 when every checkpoint is damaged), its newest (or every)
    checkpoint cut in half, then ``--resume``."""
    steps = 1 if row.args[0] == "all" else 2
    rc, _, err, _ = cli(["run", "healthy_3d", *BASE, "--out", str(out), "--t-end", f"{0.4 * steps:g}", "--set",
                         "run.checkpoint_every=1"], row.timeout)
    ckpts = sorted((out / "checkpoints").glob("step_*.ckpt"))
    if rc != 0 or len(ckpts) != steps:
        res.update(outcome=f"set-up failed (exit {rc}, {len(ckpts)} checkpoints)", message=err[-300:])
        res["defects"].append("the run to resume did not complete")
        return
    for path in ckpts if row.args[0] == "all" else ckpts[-1:]:
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    rc, _, err, _ = cli(["run", "--resume", str(out), "--no-progress"], row.timeout)
    _classify_run(rc, err, out, row, res)
    warned = [ln for ln in err.splitlines() if "truncated or corrupt" in ln]
    if row.args[0] == "last":
        res["message"] = warned[0] if warned else res["message"]
        if not warned:
            res["defects"].append("no warning naming the damaged checkpoint")
        if res["csv"].get("hrm.csv", {}).get("rows") != 2:
            res["defects"].append(f"hrm.csv has {res['csv'].get('hrm.csv', {}).get('rows')} rows after the resume, 2 "
                                  "expected")
    if row.message and not re.search(row.message, res["message"]):
        res["defects"].append(f"the message does not match {row.message!r}")


# --- FMUs: the built ones, broken copies, and a host feeding them a bad block -------------------------------------

def built_fmus() -> dict[str, Path]:
    """The twin's FMUs for the healthy scene on the quick preset (built in the checkout's fmus/ when missing)."""
    from colontwin import scenes
    from colontwin.paths import repo_fmus_dir
    from colontwin.twin.specs import ensure_fmus

    scene = scenes.load("healthy_3d")
    return ensure_fmus(scenes.resolve_plan(scene, "quick"), scene, repo_fmus_dir())


def _broken_fmus(fmus: dict, folder: Path, name: str, how: str) -> Path:
    """A copy of the FMU folder (adapters and FMUs, same build stamps) with ``name``'s mesh resource removed
    ('missing') or overwritten by garbage ('corrupt')."""
    folder.mkdir(parents=True, exist_ok=True)
    src_dir = Path(fmus[name]).parent
    for path in src_dir.glob("*.py"):
        shutil.copy2(path, folder / path.name)
    for comp, path in fmus.items():
        if comp != name:
            shutil.copy2(path, folder / Path(path).name)
            continue
        with zipfile.ZipFile(path) as zin, zipfile.ZipFile(folder / Path(path).name, "w", zipfile.ZIP_DEFLATED) as zout:
            for info in zin.infolist():
                data = zin.read(info)
                if info.filename == "resources/colon.msh":
                    if how == "missing":
                        continue
                    data = b"$MeshFormat\nthis is not a mesh\n" + bytes(range(256)) * 4
                zout.writestr(info, data)
    return folder


def _host_group(row: Row) -> tuple[str, bool]:
    """Host rows sharing an FMU instance: the FMU, and for ColonEP whether mechano-electric feedback is on."""
    return row.args[0], row.args[2] != "nan-off"


def run_hosts(rows: list[Row], root: Path, fmus: dict) -> dict[str, dict]:
    """The 'host' rows, one fmpy host subprocess per :func:`_host_group` (one FMU instance serves its cases in
    turn, each from the same saved state); returns key -> record."""
    groups: dict[tuple[str, bool], list[Row]] = {}
    for row in rows:
        groups.setdefault(_host_group(row), []).append(row)
    out = {}
    for (name, feedback), members in groups.items():
        folder = root / f"host-{name}-{'feedback' if feedback else 'plain'}"
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        report = folder / "host.json"
        cases = json.dumps([[r.args[1], r.args[2]] for r in members])
        timeout = sum(r.timeout for r in members)
        rc, _, err, wall = _subprocess([PYTHON, str(Path(__file__).resolve()), str(fmus[name]), name, cases,
                                        str(report)], timeout)
        reps = json.loads(report.read_text()) if rc == 0 and report.is_file() else None
        for k, row in enumerate(members):
            res = {"key": row.key, "group": row.group, "setting": row.setting, "defects": [], "message": "",
                   "wall_s": wall / len(members)}
            if rc is None:
                res["outcome"] = "timeout"
                res["defects"].append(f"hang: the host was killed after {timeout:g} s")
            elif reps is None:
                res["outcome"] = f"host exit {rc}"
                res["message"] = err.strip().splitlines()[-1] if err.strip() else ""
                res["defects"].append(f"the fmpy host exited {rc}")
            else:
                rep = reps[k]
                res.update(host=rep, message=rep["last_error"], outcome="accepted" if rep["step_ok"] else "refused")
                if not rep["outputs_finite"]:
                    res["defects"].append("NaN/inf in an output block after the step")
                if not rep["step_ok"] and not rep["last_error"]:
                    res["defects"].append("refused without last_error")
                if not rep["recovered"]:
                    res["defects"].append(f"no good step after restoring the state: {rep['recover_error']}")
                if row.message and not re.search(row.message, res["message"]):
                    res["defects"].append(f"the message does not match {row.message!r}")
            res["expected"] = res["outcome"] in row.expect
            out[row.key] = res
    return out


def host(fmu: str, name: str, cases: str, report: str) -> int:
    """The fmpy host of the 'host' rows of one FMU (run in its own interpreter): instantiate ``fmu``, save its
    state; for each (block, what) of ``cases`` (JSON): restore the state, set the block to the bad values ``what``,
    step, check every output block is finite, restore the state, set good values and step again."""
    import dolfinx_solver  # noqa: F401

    import dolfinx  # noqa: F401
    import numpy as np

    from colontwin.coupling.fmpy_backend import FmuStepper
    from colontwin.coupling.loop import StepFailed

    cases = json.loads(cases)
    feedback = not any(what == "nan-off" for _, what in cases)
    params = {"ColonEP": {"warmup": 16.0, "mechano_electric_feedback": feedback},
              "ColonMechanics": {"element": "P1P1"}, "ColonLumen": {}}[name]
    work = Path(tempfile.mkdtemp(prefix="stress-host-"))
    comp = FmuStepper(fmu, name, work)
    reps = []
    try:
        comp.initialize(params, stop_time=10.0)
        outputs = sorted({v.name.split("[")[0] for v in comp.md.modelVariables
                          if v.causality == "output" and v.name.endswith("]")})
        state = comp.save_state()
        for block, what in cases:
            comp.restore_state(state)
            good = np.zeros(comp.get_block(block).size) if name == "ColonMechanics" else comp.get_block(block)
            n = good.size
            bad = {"nan": np.full(n, np.nan), "nan-off": np.full(n, np.nan), "huge": np.full(n, 1e6),
                   "inverted": np.random.default_rng(1).normal(0.0, 5.0, n), "small": np.full(n, 0.1)}[what]
            rep = {"fmu": fmu, "block": block, "what": what, "last_error": ""}
            comp.set_block(block, bad)
            try:
                comp.do_step(0.0, 0.4)
                rep["step_ok"] = True
            except StepFailed as exc:
                rep.update(step_ok=False, last_error=str(exc))
            rep["outputs_finite"] = bool(all(np.all(np.isfinite(comp.get_block(b))) for b in outputs))
            comp.restore_state(state)
            comp.set_block(block, good)
            try:
                comp.do_step(0.0, 0.4)
                rep.update(recovered=True, recover_error="")
            except StepFailed as exc:
                rep.update(recovered=False, recover_error=str(exc))
            reps.append(rep)
        comp.free_state(state)
    finally:
        comp.close()
        shutil.rmtree(work, ignore_errors=True)
    Path(report).write_text(json.dumps(reps, indent=1))
    return 0



if __name__ == "__main__":  # the fmpy host of run_hosts: FMU NAME CASES REPORT
    sys.exit(host(*sys.argv[1:5]))
