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
also tests (tests/test_stress.py runs them through :func:`stress_runner.run_row` and asserts their outcome).
The rows are in benchmarks/stress_rows.py, running and judging them in benchmarks/stress_runner.py.
"""


from __future__ import annotations

import argparse
import json
import logging
import platform
import re
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from report import part_path, write_part  # noqa: E402
from stress_rows import ROWS  # noqa: E402
from stress_runner import SRC, _host_group, built_fmus, run_hosts, run_row  # noqa: E402

log = logging.getLogger("stress")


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
    write_part("stress", head + table(results) + "\n\n" + FINDINGS)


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
    ap.add_argument("--out", default=None, help="work folder (default: a temporary one)")
    ap.add_argument("--merge", default=None, metavar="RESULTS",
                    help="with --only: put the rerun rows into the results.json of a run and rewrite the doc")
    ap.add_argument("--doc-from", default=None, metavar="RESULTS",
                    help="rewrite the doc from the results.json of a run (no rows run)")
    args = ap.parse_args(argv)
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
        log.info("wrote %s (%.1f min)", part_path("stress"), total / 60)
    return 0 if all(not r["defects"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
