"""Behaviour unchanged: three short scenes against the CSVs recorded under ``tests/data/unchanged/``, to round-off.

A guard for moves that must not change a result (renames, splits, moving code between layers: issue 21). Each case
runs in process (``driver='direct'``) on the quick mesh:

* ``ep_only``: the catalogue's ``entrainment`` (ColonEP alone) for 20 s from rest, recorded every 1 s:
  ``u_s.csv``, ``u_i.csv`` at the 36 sensors.
* ``section_one_way``: ``healthy`` (the (r, z) section mechanics, chord solver, one-way lumen) on the quick mesh
  for the EP and the mechanics, 16 s of EP warm-up, then 3 coupled steps of H = 0.4 s: ``hrm.csv`` (catheter),
  ``hrm_lame.csv``, ``radii.csv``, ``profile.csv``, ``p_profile.csv``.
* ``section_two_way``: the same with ``[lumen] coupling = 'two_way'`` at 10 Pa s (the strongly coupled
  mechanics-lumen group, IQN-ILS) for 2 coupled steps.

The CSVs hold 6 significant digits; the comparison allows a relative 1e-5 of each value plus a part of the file's
largest value (kPa, cm, dimensionless potentials): 2e-5 for the EP alone (on a new machine, with its own gmsh
meshes, MUMPS and BLAS kernels, the same code differed from the recording by 6e-6 of the largest value over 20 s of
slow waves from rest), and for the coupled cases the chord solver's own accuracy, 1e-3 of the largest pressure
(it stops at ||R|| < 1e-3 kPa cm^2, ``colontwin.mechanics.configurations``: round-off then changes where Newton
stops; measured 9e-5 of the largest Lame pressure between two machines). A change of behaviour (a time step, a
scheme, a start-up) moves them by 1e-2 and more. The step counters of ``summary.json`` (EP steps, mechanics
solves, Newton and coupling iterations) are compared exactly (``steps.json``).

**Regenerating** (after a change of behaviour made on purpose, e.g. the EP time scheme or the coupling start-up:
say so in the commit), one line, then commit ``tests/data/unchanged/``::

    COLONTWIN_REGEN_UNCHANGED=1 .venv/bin/python -m pytest tests/test_unchanged.py

With the variable set the test writes the files instead of comparing (and passes); unset, a missing file fails.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from colontwin import scenes

DATA = Path(__file__).with_name("data") / "unchanged"
REGEN = os.environ.get("COLONTWIN_REGEN_UNCHANGED", "") not in ("", "0")

#: healthy as recorded: the EP on the quick mesh at dt = 0.1 s, the backward-Euler lumen (the catalogue's healthy now
#: runs the axial EP at dt = 0.025 s and 200 BDF2 lumen stations; these are measured on the front, not here)
_SECTION = {"run": {"t_end": 1.2, "warmup": 16.0, "H": 0.4, "max_halvings": 2}, "ep": {"mesh_preset": "same", "dt": 0.1},
            "lumen": {"time_scheme": "euler", "n_profile": 100}}
_COUPLED_CSVS = ("hrm.csv", "hrm_lame.csv", "radii.csv", "profile.csv", "p_profile.csv")

#: case -> (catalogue scene, overrides, recorded CSVs)
CASES = {
    "ep_only": ("entrainment", {"run": {"t_end": 20.0, "H": 1.0, "checkpoint_every": 0}}, ("u_s.csv", "u_i.csv")),
    "section_one_way": ("healthy", _SECTION, _COUPLED_CSVS),
    "section_two_way": ("healthy", {**_SECTION, "run": {**_SECTION["run"], "t_end": 0.8},
                                    "lumen": {**_SECTION["lumen"], "coupling": "two_way", "viscosity": 10.0}},
                        _COUPLED_CSVS),
}


def _read(path: Path) -> tuple[list[str], np.ndarray]:
    """The header lines (those whose first field is not a number: ``profile.csv`` has two) and the table."""
    header, rows = [], []
    for line in path.read_text().splitlines():
        fields = line.split(",")
        try:
            rows.append([float(v) for v in fields])
        except ValueError:
            header.append(line)
    return header, np.array(rows)


@pytest.mark.parametrize("case", sorted(CASES))
def test_outputs_equal_the_recorded_ones(case, tmp_path):
    from colontwin.coupling import run_scene

    name, overrides, csvs = CASES[case]
    out = tmp_path / case
    summary = run_scene(scenes.load(name, overrides), out, "quick", driver="direct", progress=False)
    assert summary["status"] == "completed"
    steps = summary["steps"]
    ref_dir = DATA / case
    if REGEN:
        ref_dir.mkdir(parents=True, exist_ok=True)
        for csv in csvs:
            shutil.copyfile(out / csv, ref_dir / csv)
        (ref_dir / "steps.json").write_text(json.dumps(steps, indent=2, sort_keys=True) + "\n")
        return
    assert ref_dir.is_dir(), (f"no recorded outputs in {ref_dir}: record them with "
                              "COLONTWIN_REGEN_UNCHANGED=1 .venv/bin/python -m pytest tests/test_unchanged.py")
    assert steps == json.loads((ref_dir / "steps.json").read_text()), "step counters differ"
    for csv in csvs:
        head, new = _read(out / csv)
        ref_head, ref = _read(ref_dir / csv)
        assert head == ref_head and new.shape == ref.shape, csv
        scale = float(np.abs(ref).max())
        worst = float(np.max(np.abs(new - ref) - 1e-5 * np.abs(ref)))
        allowed = (2e-5 if case == "ep_only" else 1e-3) * scale
        assert worst <= allowed, f"{case}/{csv}: differs by {worst:.3g} beyond round-off (largest {scale:.3g})"
