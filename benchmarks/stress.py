"""The coupled loop's stability stress table (issue 13): each row pushes one input to or past its limit and records
what happened.

    .venv/bin/python benchmarks/stress.py               # every row, writes docs/benchmarks/stress.md
    .venv/bin/python benchmarks/stress.py --only H,p0   # some groups (no doc written)

Rows are data (:data:`ROWS`): a short quick run of the healthy scene (``colontwin run healthy_3d --quick --warmup 16
--set mechanics.element=P1P1 ...`` in a subprocess, with a timeout), an fmpy host in a subprocess feeding one FMU a
bad input block, a run on FMUs with a missing or corrupt mesh resource, or a resume from a corrupt checkpoint. Each
row records its outcome

* ``completed``: exit 0, no step cut, no rollback;
* ``recovered``: exit 0 after the mechanics' own step cutting and/or the loop's rollback with H/2 (counts given);
* ``error``: exit 2, one line ``colontwin: error: ...`` before anything is built;
* ``run failed``: exit 1, one line ``colontwin: run failed: ...; outputs so far in DIR/``;
* ``refused`` (FMU hosts): the FMU returned fmi2Discard with the reason in ``last_error``, its outputs stayed finite,
  and a restored state steps again; ``ignored``: the block is not read (documented);

and checks it for defects: a NaN in any output CSV, a timeout (hang), a Python traceback on stderr, an error that
is not one line or does not match the row's pattern (the limit it must name), missing outputs (``summary.json``
with the error, ``hrm.csv`` with as many rows as the summary says), a host that did not exit 0. The cheap rows are
also tests (tests/test_stress.py runs them through :func:`run_row` and asserts their outcome).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PYTHON = sys.executable
DOC = ROOT / "docs" / "benchmarks" / "stress.md"
BASE = ("--quick", "--warmup", "16", "--set", "mechanics.element=P1P1", "--no-progress")

log = logging.getLogger("stress")


@dataclass(frozen=True)
class Row:
    """One stress case. ``kind``: 'run' (``colontwin run healthy_3d`` + BASE + ``args``), 'host' (an fmpy host feeding
    one FMU a bad block: ``args`` = (FMU, block, what)), 'mesh' (a run on FMUs whose ``args[0]`` has its mesh
    ``args[1]`` = 'missing' or 'corrupt') or 'resume' (``args[0]`` = 'last' or 'all' checkpoints corrupt).
    ``expect``: the acceptable outcomes; ``message``: a regex the error (or the FMU's last_error) must match."""

    key: str
    group: str
    setting: str
    kind: str
    args: tuple[str, ...]
    expect: tuple[str, ...]
    message: str | None = None
    timeout: float = 300.0
    cheap: bool = False


def _run(key, group, setting, *args, expect=("completed",), message=None, timeout=300.0, cheap=False) -> Row:
    return Row(key, group, setting, "run", tuple(args), tuple(expect), message, timeout, cheap)


OK = ("completed", "recovered")
ROWS: list[Row] = [
    # --- communication step H: 2 steps each (t_end = 2 H; the 0.1 s row 8 steps) ------------------------------
    _run("H0.1", "H", "H = 0.1 s (= dt)", "--H", "0.1", "--t-end", "0.8", expect=OK),
    _run("H0.4", "H", "H = 0.4 s (default)", "--H", "0.4", "--t-end", "0.8", expect=OK),
    *(_run(f"H{h:g}", "H", f"H = {h:g} s", "--H", f"{h:g}", "--t-end", f"{2 * h:g}", expect=OK + ("run failed",),
           timeout=600) for h in (3.2, 6.4, 12.8, 25.6)),
    # --- EP dt against the explicit-reaction limit dt* = 2 / (k_s (1 - a_s) + D_si) = 0.2062 s -----------------
    _run("dt0.05", "EP dt", "dt = 0.05 s", "--set", "ep.dt=0.05", "--H", "0.4", "--t-end", "0.8", expect=OK),
    _run("dt0.2", "EP dt", "dt = 0.2 s (just below dt*)", "--set", "ep.dt=0.2", "--set", "run.max_halvings=1",
         "--H", "0.4", "--t-end", "0.8", expect=OK),
    _run("dt0.25", "EP dt", "dt = 0.25 s (past dt*)", "--set", "ep.dt=0.25", "--set", "run.max_halvings=1",
         "--H", "0.5", "--t-end", "1.0", expect=("error",), message=r"stability limit 0\.2062 s", cheap=True),
    _run("dt0.2-patch", "EP dt", "dt = 0.2 s, patch reaction factor 1.5 (dt* = 0.1375 s)", "--set", "ep.dt=0.2",
         "--set", "run.max_halvings=1", "--set", "patch.patch_enabled=true", "--set", "ep.reaction_patch_factor=1.5",
         "--H", "0.4", "--t-end", "0.8", expect=("error",), message=r"stability limit 0\.1375", cheap=True),
    # --- luminal pressure p0 over [-1, 2] kPa, and the amplitudes: one step, no rollback (max_halvings = 0): p0 and
    # alpha are not scaled by H, so a halved step asks the same (measured: p0 = -1 kPa with max_halvings = 2 fails
    # three times the same way, 231 s) ------------------------------------------------------------------------
    *(_run(f"p0{v:g}", "p0", f"p0 = {v:g} kPa", "--set", f"mechanics.p0={v:g}", "--set", "run.max_halvings=0",
           "--t-end", "0.4", expect=OK + ("run failed",), message=r"p0 = -?[0-9.]+ kPa of the") for v in
      (-1.0, -0.5, -0.25, 1.0, 1.5, 2.0)),
    # --- active strain amplitudes up to the singular F_a (1 - alpha gamma -> 0) ---------------------------------
    *(_run(f"{a}{v:g}", "alpha", f"{a} = {v:g}", "--set", f"mechanics.{a}={v:g}", "--t-end", "1.6",
           expect=OK + ("run failed",)) for a, v in (("alpha_c", 0.3), ("alpha_c", 0.4), ("alpha_l", 0.5))),
    *(_run(f"{a}{v:g}", "alpha", f"{a} = {v:g}, max_halvings = 0", "--set", f"mechanics.{a}={v:g}", "--set",
           "run.max_halvings=0", "--t-end", "1.6", expect=OK + ("run failed",))
      for a, v in (("alpha_c", 0.5), ("alpha_c", 0.9), ("alpha_l", 0.9))),
    _run("alpha_c1", "alpha", "alpha_c = 1 (F_a singular at gamma -> 1)", "--set", "mechanics.alpha_c=1",
         "--t-end", "0.8", expect=("error",), message=r"alpha_c.*< 1", cheap=True),
    _run("alpha_l1", "alpha", "alpha_l = 1 (F_a singular at gamma -> 1)", "--set", "mechanics.alpha_l=1",
         "--t-end", "0.8", expect=("error",), message=r"alpha_l.*< 1", cheap=True),
    # --- patch stiffness mu_p from 0.1 mu_t to 10 mu_t (mu_t = 2.5 kPa) -----------------------------------------
    *(_run(f"mu_p{v:g}", "mu_p", f"mu_p = {v:g} kPa ({v / 2.5:g} mu_t)", "--set", "patch.patch_enabled=true",
           "--set", f"patch.mu_patch={v:g}", "--t-end", "0.8", expect=OK) for v in (0.25, 2.5, 25.0)),
    # --- the literal activation of eq. 4 (jumps to (1 - e)^2 = 2.95 at V_th): one rollback ---------------------
    _run("literal", "activation", "activation = literal (eq. 4 as printed), alpha = 0.2, max_halvings = 1", "--set",
         "mechanics.activation=literal", "--set", "run.max_halvings=1", "--t-end", "0.4",
         expect=OK + ("run failed",), timeout=600),
    _run("literal-alpha0.4", "activation", "activation = literal, alpha_c = 0.4 (alpha gamma_max = 1.18)",
         "--set", "mechanics.activation=literal", "--set", "mechanics.alpha_c=0.4", "--t-end", "0.8",
         expect=("error",), message=r"alpha_c < 1 / 2\.95 = 0\.339", cheap=True),
    # --- bad input blocks into each FMU (fmpy host in a subprocess) ---------------------------------------------
    Row("ep-disp-nan", "FMU input", "ColonEP displacement = NaN (feedback on)", "host",
        ("ColonEP", "displacement", "nan"), ("refused",), r"displacement.*(NaN|finite)", cheap=True),
    Row("ep-disp-inverted", "FMU input", "ColonEP displacement = noise of 5 cm (inverted cells, feedback on)",
        "host", ("ColonEP", "displacement", "inverted"), ("refused",), r"inverts cells", cheap=True),
    Row("ep-disp-nan-off", "FMU input", "ColonEP displacement = NaN (feedback off: not read)", "host",
        ("ColonEP", "displacement", "nan-off"), ("accepted",), cheap=True),
    Row("mech-us-nan", "FMU input", "ColonMechanics u_s = NaN", "host", ("ColonMechanics", "u_s", "nan"),
        ("refused",), r"u_s.*NaN", cheap=True),
    Row("mech-us-range", "FMU input", "ColonMechanics u_s = 1e6 (out of [0, 1]: gamma saturates at 1)", "host",
        ("ColonMechanics", "u_s", "huge"), ("accepted",), cheap=True),
    Row("lumen-r-nan", "FMU input", "ColonLumen r_profile = NaN", "host", ("ColonLumen", "r_profile", "nan"),
        ("refused",), r"r_profile.*finite", cheap=True),
    Row("lumen-r-range", "FMU input", "ColonLumen r_profile = 0.1 cm (inside the 0.15 cm catheter)", "host",
        ("ColonLumen", "r_profile", "small"), ("refused",), r"catheter_radius", cheap=True),
    # --- FMUs with a missing or corrupt mesh resource -----------------------------------------------------------
    Row("mesh-missing", "FMU mesh", "ColonEP.fmu without resources/colon.msh", "mesh", ("ColonEP", "missing"),
        ("run failed",), r"colon\.msh", cheap=True),
    Row("mesh-corrupt", "FMU mesh", "ColonMechanics.fmu with a corrupt resources/colon.msh", "mesh",
        ("ColonMechanics", "corrupt"), ("run failed",), r"colon\.msh", cheap=True),
    # --- corrupt checkpoints (colontwin run --resume) -----------------------------------------------------------
    Row("ckpt-last", "checkpoint", "newest checkpoint truncated", "resume", ("last",), ("completed",),
        r"truncated or corrupt"),
    Row("ckpt-all", "checkpoint", "every checkpoint corrupt", "resume", ("all",), ("error",),
        r"no usable checkpoint", cheap=True),
]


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

    return ensure_fmus(scenes.load("healthy_3d"), "quick", repo_fmus_dir())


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
        rc, _, err, wall = _subprocess([PYTHON, str(Path(__file__).resolve()), "--host", str(fmus[name]), name,
                                        cases, str(report)], timeout)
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


# --- the table -----------------------------------------------------------------------------------------------------

def _fmt_outcome(r: dict) -> str:
    o = r["outcome"]
    if o == "run failed" and r.get("halvings"):
        o += f" (after {r['halvings']} rollback(s) with H/2)"
    if o == "recovered":
        parts = [f"{r['cuts']} mechanics step cut(s)" if r.get("cuts") else "",
                 f"{r['rollbacks']} rollback(s) with H/2" if r.get("rollbacks") else ""]
        o += " (" + ", ".join(p for p in parts if p) + ")"
    return o


def _short(msg: str) -> str:
    """The message for the table: without the retry advice, source locations and the temporary folders."""
    msg = re.sub(r" \(restore a saved FMU state to retry\)| \(at [\w.]+:\d+\)", "", msg)
    return re.sub(r"/tmp/(?:[^\s/'\"]+/)*([^\s/'\"]+/[^\s/'\"]+/?)", r".../\1", msg)


def _cell(text: str, width: int = 320) -> str:
    text = " ".join(str(text).split()).replace("|", "\\|")
    return text if len(text) <= width else text[: width - 3] + "..."


def table(results: list[dict]) -> str:
    lines = ["| group | setting | outcome | rows on disk | message (the error, the FMU's last_error, or the warning) "
             "| defects | wall (s) |", "|---|---|---|---|---|---|---|"]
    for r in results:
        rows = r.get("csv", {}).get("hrm.csv", {}).get("rows", "") if r.get("csv") else ""
        lines.append(f"| {r['group']} | {_cell(r['setting'])} | {_fmt_outcome(r)}{'' if r['expected'] else ' (!)'} "
                     f"| {rows} | {_cell(_short(r['message']))} | {_cell('; '.join(r['defects']) or 'none')} "
                     f"| {r['wall_s']:.1f} |")
    return "\n".join(lines)


def write_doc(results: list[dict], total_s: float) -> None:
    head = f"""# Stress table of the coupled loop

`benchmarks/stress.py` (issue 13): each row pushes one input to or past its limit on a short quick run of the
healthy scene (`colontwin run healthy_3d --quick --warmup 16 --set mechanics.element=P1P1` plus the row's settings, in a
subprocess with a timeout), or feeds one FMU a bad input block through an fmpy host (a subprocess), or runs on FMUs
with a broken mesh resource, or resumes from damaged checkpoints. Outcome: *completed*; *recovered* (the mechanics'
own step cutting and/or the loop's rollback with H/2; counts from the run's log and summary); *error* (exit 2, one
line `colontwin: error: ...`, before anything is built); *run failed* (exit 1, one line, outputs so far on disk);
*refused* (the FMU returned fmi2Discard with the reason in `last_error`, its outputs stayed finite and a restored
state stepped again); *accepted* (the FMU stepped, outputs finite: the block is not read, or within what the solver
takes). Every row is checked for a NaN in any output CSV, a hang
(timeout), a traceback, an error that is not one line or does not name the limit, and missing outputs (summary.json
with the error, hrm.csv rows = the summary's). (!) marks an outcome other than the row's expected one. Rows marked
cheap are also tests (tests/test_stress.py).

Machine: {platform.machine()}, 2 cores shared with other jobs (load average 4-6 during the run: timings indicative),
Python {platform.python_version()}; the rows' wall times add up to {total_s / 60:.1f} min. Date: {time.strftime('%Y-%m-%d')}.

"""
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text(head + table(results) + "\n\n" + FINDINGS)


#: What the table shows (written from the measured rows above; rerun the script to refresh the table).
FINDINGS = """## What it shows

* **No defect left in the table except one** (below): no NaN in any output file, no hang, no traceback, every error
  one line naming its limit; the fixes the first run of the table called for are listed at the end. No row of this
  run needed the mechanics' step cutting and then completed: each coupled row either completes cleanly or fails
  at a limit.
* **H has no stability limit here.** From H = 0.1 s (= dt) to H = 25.6 s (2.5 slow-wave periods, 2 steps of 256 EP
  substeps each) every step completes without a cut or a rollback: the mechanics is quasi-static (no history), so
  a large H only means a larger jump in u_s, which Newton (with its own step cutting in reserve) follows. H sets the
  HRM sampling and the accuracy (docs/benchmarks.md, *front*), not the loop's stability.
* **EP dt**: 0.05 s and 0.2 s (just below dt* = 2 / (k_s (1 - a_s) + D_si) = 0.2062 s) complete; 0.25 s, and 0.2 s
  with a patch reaction factor 1.5 (dt* = 0.1375 s), are refused by the scene validation before anything is built.
* **p0 over [-1, 2] kPa** (one step from the state after 16 s of warm-up, quick mesh, P1/P1): -0.25 and 1 kPa
  complete; suction fails from about -0.25 to -0.4 kPa (DIVERGED_FUNCTION_NANORINF / DIVERGED_DTOL: the thin wall
  collapses), inflation from about 1.3 to 1.5 kPa (INVERTED_ELEMENTS). The limit depends on the activation it meets:
  a step ramps u_s and p0 together, and Newton converged to p0 = -0.375 kPa at 37.5 % of the step with p0 = -1,
  to -0.25 kPa at 50 % with p0 = -0.5, to 1.5 kPa at 75 % with p0 = 2 and to 1.31 kPa at 87.5 % with p0 = 1.5.
  The error gives the p0 reached.
* **alpha below the singular F_a**: alpha_c = 0.3 and 0.4, alpha_l = 0.5 complete (4 steps; alpha_c = 0.4 needed
  one mechanics step cut, and recovered, with the re-solve tolerance before 8801c3e, none since); alpha_c = 0.5 fails
  at 87.5 % of the first step's input change (INCOMPRESSIBILITY_VIOLATED:
  cell-mean det F in [0.44, 1.38], beyond the solver's j_tolerance 0.5), alpha_c = alpha_l = 0.9 with
  DIVERGED_FUNCTION_NANORINF. So on the quick P1/P1 mesh the usable circumferential amplitude ends between 0.4 and
  0.5, well before the singular F_a at alpha = 1 (refused by the range check, which now says why).
* **mu_p from 0.1 mu_t to 10 mu_t** (patch enabled): all complete.
* **The literal eq. 4** (gamma jumps from 0 to (1 - e)^2 = 2.95 at V_th) with alpha = 0.2: the first step fails, is
  rolled back and fails again at H/2 (7 cuts each; the last reason DIVERGED_MAX_IT): the jump is not an
  activation Newton can follow, which is why the smooth form is the default (docs/model.md, Mechanics). With
  alpha_c = 0.4 the literal form is refused before anything is built (alpha_c < 1 / 2.95 = 0.339).
* **Rollback with H/2 never rescued a step.** The failures found are limits of an input's magnitude (p0, alpha, the
  literal jump), which a halved step asks for just the same (p0 and alpha are not scaled by H); the mechanics' own
  cutting already refines the input change 64-fold within a step. Measured: p0 = -1 kPa with the default
  max_halvings = 2 fails three times the same way (231 s against 44 s with max_halvings = 0), so the p0 and alpha
  rows run with max_halvings = 0, and the literal row with 1 to show one rollback.
* **Bad input blocks** (fmpy host, one subprocess per FMU, every case from the same saved state): NaN blocks into each
  FMU, a cell-inverting displacement into ColonEP and an r_profile inside the catheter into ColonLumen are refused
  (fmi2Discard, the reason in `last_error`, outputs finite, the restored state steps again; the host exits 0).
  ColonEP ignores the displacement without mechano-electric feedback (documented); ColonMechanics accepts
  u_s = 1e6 (gamma saturates at 1).
* **Broken mesh resource**: a run on a ColonEP.fmu without `resources/colon.msh`, or a ColonMechanics.fmu with a
  corrupt one, fails with one line naming the file.
* **Checkpoints**: the newest one truncated: `--resume` warns naming it, resumes from the one before, and ends with
  hrm.csv of 2 rows (none lost or doubled); every one corrupt: exit 2 naming the damaged file, the run's row kept.

Fixes made for rows of this table (each with a test in tests/test_stress.py):

1. EP dt past its explicit-reaction limit, and alpha with alpha gamma_max >= 1 (literal activation), were refused
   only by the FMUs at initialisation, after the FMUs were built: exit 1 instead of 2, the message prefixed twice
   with the instance name, the alpha message without its limit. Now the scene validation calls the solvers' own
   checks (`colontwin.ep.solver.check_dt`, `colontwin.mechanics.model.check_active_range`, whose message gives
   alpha < 1 / gamma_max), and an FMU's set-up error is prefixed once.
2. ColonEP with mechano-electric feedback took a NaN displacement and wrote NaN potentials (and took a
   displacement inverting cells: negative diffusivity). `EPSolver.set_displacement` now refuses both, unchanged.
3. A failed FMU instantiation said only "Exception: Failed to instantiate model" (fmpy; pythonfmu logs the reason
   only to a host with logging on). The fmpy backend now asks again with logging on and quotes the FMU's exception.
4. The lumen's error on a bad r_profile named its internal argument 'r_new' only; it now names the block and where
   (stations, z). A failed mechanics solve now says how far it got (the converged fraction, the p0 reached).
5. alpha = 1 was refused as "must be < 1 -"; the range error now says why (F_a singular) and drops the unit '-'.

Left open (outside this table's files): a run that fails while its FMUs are loaded (the mesh rows) writes no
summary.json: `coupling.scene.run_scene` builds the recorder only after the FMUs are loaded. The CLI's one line says
what happened and "outputs so far in DIR/" (only ColonTwin.ssp is there).
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="comma-separated groups or row keys (no doc written)")
    ap.add_argument("--host", nargs=4, default=None, metavar=("FMU", "NAME", "CASES", "REPORT"),
                    help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None, help="work folder (default: a temporary one)")
    ap.add_argument("--merge", default=None, metavar="RESULTS",
                    help="with --only: put the rerun rows into the results.json of a run and rewrite the doc")
    ap.add_argument("--doc-from", default=None, metavar="RESULTS",
                    help="rewrite the doc from the results.json of a run (no rows run)")
    args = ap.parse_args(argv)
    if args.host:
        return host(*args.host)
    if args.doc_from:
        results = json.loads(Path(args.doc_from).read_text())
        write_doc(results, sum(r["wall_s"] for r in results))
        return 0
    merge = None
    if args.merge:  # rerun the --only rows into an earlier run's results, in table order
        merge = {r["key"]: r for r in json.loads(Path(args.merge).read_text())}
    logging.basicConfig(level=logging.INFO, format="stress: %(message)s")
    sys.path.insert(0, str(SRC))
    want = set(args.only.split(",")) if args.only else None
    rows = [r for r in ROWS if want is None or r.group in want or r.key in want]
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="colontwin-stress-"))
    root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    fmus = built_fmus()
    results, hosted = [], {}
    for row in rows:
        if row.kind == "host" and row.key not in hosted:
            hosted.update(run_hosts([r for r in rows if r.kind == "host" and _host_group(r) == _host_group(row)],
                                    root, fmus))
        res = hosted[row.key] if row.kind == "host" else run_row(row, root, fmus)
        results.append(res)
        log.info("%-18s %-14s %6.1f s  %s%s", row.key, res["outcome"], res["wall_s"],
                 "; ".join(res["defects"]) or "ok", "" if res["expected"] else "  (unexpected)")
        (root / "results.json").write_text(json.dumps(results, indent=1))
    total = time.perf_counter() - t0
    if merge is not None:
        merge.update({r["key"]: r for r in results})
        results = [{**merge[r.key], "setting": r.setting} for r in ROWS if r.key in merge]
        total = sum(r["wall_s"] for r in results)
        Path(args.merge).write_text(json.dumps(results, indent=1))
    print(table(results))
    if want is None or merge is not None:
        write_doc(results, total)
        log.info("wrote %s (%.1f min)", DOC, total / 60)
    return 0 if all(not r["defects"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
