"""front.json's errors are what the stored maps give (benchmarks/front_healthy.py; colontwin.manometry.map_error).

Each row of colontwin/coupling/front.json names a run whose two maps are stored in benchmarks/front_outputs/<name>/
(the reference's in benchmarks/reference/healthy_section/); recomputing the errors from those files must give the
table's numbers, and the reference's provenance must list every discretisation parameter with its evidence run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from colontwin.coupling.expected import load_front
from colontwin.manometry.map_error import map_errors

ROOT = Path(__file__).resolve().parents[1]
STORE = ROOT / "benchmarks" / "front_outputs"
REFERENCE = ROOT / "benchmarks" / "reference" / "healthy_section"
FRONT = load_front()


def _map(path: Path):
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], data[:, 1:]


@pytest.mark.parametrize("row", [r["name"] for r in FRONT["rows"]] if FRONT else [])
def test_front_errors_recomputed_from_stored_maps(row):
    r = next(x for x in FRONT["rows"] if x["name"] == row)
    for reading, name in (("lame", "hrm_lame.csv"), ("catheter", "hrm.csv")):
        e = map_errors(*_map(STORE / row / name), *_map(REFERENCE / name), t_skip=FRONT["window_s"][0],
                       t_end=FRONT["window_s"][1], grid=FRONT.get("grid_s"))
        for key in ("rel_l2", "peak", "rel_l2_aligned", "shift"):
            assert e[key] == pytest.approx(r[f"{reading}_{key}"], abs=1e-6), (row, reading, key)


def test_front_names_the_grid_and_every_row_its_settings():
    assert FRONT is not None and "10 Hz" in FRONT["grid"]
    for r in FRONT["rows"]:
        assert len(r["settings_key"]) == 16 and r["wall_s_per_sim_s"] > 0


def test_the_reference_lists_every_parameter_with_its_evidence():
    """provenance.json names each discretisation parameter, the reference's value and its evidence run, and the
    change that run makes is what the stored maps give."""
    import json

    prov = json.loads((REFERENCE / "provenance.json").read_text())
    params = {p["parameter"]: p for p in prov["parameters"]}
    assert {"EP time step", "EP mesh", "communication step H", "mechanics cells through the wall", "quadrature",
            "nonlinear solver and its tolerance", "lumen stations"} <= set(params)
    for p in params.values():
        assert p["reference_value"] and p["evidence_run"].startswith("ev-")
        assert p["change"] is not None, f"{p['parameter']}: no evidence run stored"
        for reading, name in (("lame", "hrm_lame.csv"), ("catheter", "hrm.csv")):
            base = REFERENCE if p["against"] == "ref" else STORE / p["against"]
            e = map_errors(*_map(STORE / p["evidence_run"] / name), *_map(base / name),
                           t_skip=FRONT["window_s"][0], t_end=FRONT["window_s"][1], grid=FRONT.get("grid_s"))
            assert e["rel_l2"] == pytest.approx(p["change"][reading], abs=1e-6), (p["parameter"], reading)
