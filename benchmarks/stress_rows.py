"""The rows of the coupled loop's stress table (benchmarks/stress.py, issue 13), as data: what each row runs and which
outcomes it accepts. ``cheap`` rows are also tests (tests/test_stress.py)."""

from __future__ import annotations

from dataclasses import dataclass

#: what every 'run' row adds to ``colontwin run healthy_3d``: a short quick run (16 s warm-up, P1/P1)
BASE = ("--quick", "--warmup", "16", "--set", "mechanics.element=P1P1", "--no-progress")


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
    # --- EP dt against the explicit-reaction limit: 'paper' dt* = 2 / (k_s (1 - a_s) + D_si) = 0.2062 s, 'strang'
    # (the default, RK4 over dt/2) dt* = 5.5706 / (k_s (1 - a_s) + D_si) = 0.5743 s -------------------------------
    _run("dt0.05", "EP dt", "dt = 0.05 s", "--set", "ep.dt=0.05", "--H", "0.4", "--t-end", "0.8", expect=OK),
    _run("dt0.55", "EP dt", "strang, dt = 0.55 s (just below dt*)", "--set", "ep.dt=0.55", "--set",
         "run.max_halvings=0", "--H", "0.55", "--t-end", "1.1", expect=OK),
    _run("dt0.6", "EP dt", "strang, dt = 0.6 s (past dt*)", "--set", "ep.dt=0.6", "--set", "run.max_halvings=1",
         "--H", "1.2", "--t-end", "2.4", expect=("error",), message=r"stability limit 0\.5743 s", cheap=True),
    _run("dt0.2", "EP dt", "paper, dt = 0.2 s (just below dt*)", "--set", "ep.scheme=paper", "--set", "ep.dt=0.2",
         "--set", "run.max_halvings=1", "--H", "0.4", "--t-end", "0.8", expect=OK),
    _run("dt0.25", "EP dt", "paper, dt = 0.25 s (past dt*)", "--set", "ep.scheme=paper", "--set", "ep.dt=0.25",
         "--set", "run.max_halvings=1", "--H", "0.5", "--t-end", "1.0", expect=("error",),
         message=r"stability limit 0\.2062 s", cheap=True),
    _run("dt0.2-patch", "EP dt", "paper, dt = 0.2 s, patch reaction factor 1.5 (dt* = 0.1375 s)", "--set",
         "ep.scheme=paper", "--set", "ep.dt=0.2", "--set", "run.max_halvings=1", "--set", "patch.patch_enabled=true",
         "--set", "ep.reaction_patch_factor=1.5", "--H", "0.4", "--t-end", "0.8", expect=("error",),
         message=r"stability limit 0\.1375", cheap=True),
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

