"""What a scene may contain: its sections, their keys, and the one check every value goes through.

The sections are ``[geometry]`` (the patch shape, :data:`GEOMETRY`), one section per parameter group of
:data:`colontwin.parameters.GROUPS` (``[ep]``, ``[mechanics]``, ``[patch]``, and any group added to that table later),
``[run]`` (the coupled-run settings, :data:`RUN`) and one section per study of
:data:`colontwin.scenes.studies.STUDIES` (its settings, read only when ``[run] mode`` names it). A value from a
scene file and a value from ``--set`` are checked by :func:`check_entry`, so both get the same error message, which
names the section and the key.
"""

from __future__ import annotations

import difflib
from typing import Any

from colontwin import parameters
from colontwin.errors import SceneError
from colontwin.parameters import WARMUP, Param, _table
from colontwin.scenes.studies import STUDIES

# Coupled-run settings: one definition, read by the master, the direct loop and the CLI.
RUN = _table(
    Param("t_end", 60.0, "s", "simulated time of the coupled run (after the warm-up)", lo=0, lo_open=True),
    Param("H", 0.4, "s", "communication step of Algorithm 1: a multiple of the EP dt (substeps inside), halved on "
          "failure, so H / 2**max_halvings should stay a multiple of dt", lo=0, lo_open=True),
    WARMUP,
    Param("max_halvings", 2, "-", "on a failed step, retry with H/2 at most this many times", lo=0, hi=10, kind="int"),
    Param("mode", "coupled", "-", "'coupled': EP -> mechanics (-> lumen), the HRM outputs; 'ep_only': EP alone (no "
          "mechanics or lumen is built), the entrainment outputs (u_s.csv, u_i.csv, frequency.csv and figures); "
          "or a study (" + ", ".join(f"'{k}': {v.doc}" for k, v in STUDIES.items()) + "), in process, settings in "
          "the section of its name", kind="enum", choices=("coupled", "ep_only", *STUDIES)),
    Param("checkpoint_every", 10, "-", "write a checkpoint (OUT/checkpoints, for colontwin run --resume OUT) every "
          "this many communication steps; 0: none", lo=0, kind="int"),
    Param("fmu_ranks", 1, "-", "MPI ranks of the ColonEP and ColonMechanics solvers under the FMI master: each FMU "
          "starts its own worker group (FMU parameter 'ranks', docs/model/fmi.md); 1: in process. The in-process "
          "driver runs on ranks with mpiexec -n K instead", lo=1, hi=256, kind="int"),
)

# The patch shape (colontwin.geometry.PatchSpec; tests/test_cli.py checks the defaults agree).
GEOMETRY = _table(
    Param("r_min", 2.0, "cm", "patch circumferential semi-axis (arc length on the inner surface)", lo=0, lo_open=True),
    Param("r_max", 3.0, "cm", "patch axial semi-axis", lo=0, lo_open=True),
    Param("thickness", 0.3, "cm", "patch radial thickness h", lo=0, lo_open=True),
    Param("center_z", 25.0, "cm", "axial position of the patch centre"),
    Param("center_angle", 0.0, "deg", "angular position of the patch centre, from +x towards +y"),
)
GEOMETRY_KEYS = tuple(GEOMETRY)


def sections() -> dict[str, dict[str, Param]]:
    """Section name -> its parameter table, in display order: geometry, every parameter group, run, the studies.

    Read at call time, so a group added to :data:`colontwin.parameters.GROUPS` is a scene section at once."""
    out: dict[str, dict[str, Param]] = {"geometry": GEOMETRY}
    for name, table in parameters.GROUPS.items():
        if name in ("geometry", "run", "description", *STUDIES):
            raise RuntimeError(f"parameter group {name!r} clashes with a built-in scene section")
        out[name] = table
    out["run"] = RUN
    out.update({name: study.table for name, study in STUDIES.items()})
    return out


def _suggest(word: str, choices) -> str:
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_section(section: str, where: str) -> dict[str, Param]:
    """The table of ``section``, or SceneError naming it and the allowed sections."""
    table = sections().get(section)
    if table is None:
        allowed = ", ".join(f"[{s}]" for s in sections())
        raise SceneError(f"{where}: unknown section [{section}]{_suggest(section, sections())}; sections: {allowed}")
    return table


def check_entry(section: str, key: str, value: Any, where: str) -> Any:
    """``value`` of ``section.key`` converted to its kind, or SceneError naming ``where``, the section and the key."""
    table = check_section(section, where)
    param = table.get(key)
    if param is None:
        raise SceneError(f"{where}: unknown key {key!r} in [{section}]{_suggest(key, table)}; "
                         f"keys of [{section}]: {', '.join(table)}")
    if param.kind in ("real", "int") and (isinstance(value, bool) or not isinstance(value, (int, float))):
        # Param.check would take True as 1 and "0.5" as 0.5; a scene says numbers as numbers.
        raise SceneError(f"{where}: [{section}] parameter {key!r} must be a number, got {value!r}")
    try:
        return param.check(value)
    except ValueError as exc:
        raise SceneError(f"{where}: [{section}] {exc}") from None
