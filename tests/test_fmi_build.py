"""colontwin.fmi.build / ssp / state: the toy FMU is valid and complete; SSP and state bytes are well formed."""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent / "fmus"))
from toy import build_toy  # noqa: E402

from colontwin.fmi import state as fmu_state  # noqa: E402
from colontwin.fmi.build import complete_model_description  # noqa: E402
from colontwin.fmi.ssp import Component, field_connections, matching_field_connections, read_ssd, write_ssp  # noqa: E402

N = 64


@pytest.fixture(scope="module")
def toy_fmu(tmp_path_factory) -> Path:
    return build_toy(tmp_path_factory.mktemp("toyfmu"), n_nodes=N)


def _md(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_validate_fmu_reports_no_problem(toy_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(toy_fmu)) == []


def test_model_structure_outputs_initial_unknowns_and_flags(toy_fmu):
    md = _md(toy_fmu)
    cosim = md.find("CoSimulation")
    assert cosim.get("canGetAndSetFMUstate") == "true" and cosim.get("canSerializeFMUstate") == "true"
    variables = list(md.find("ModelVariables"))
    by_name = {v.get("name"): (i + 1, v) for i, v in enumerate(variables)}
    outputs = [int(u.get("index")) for u in md.find("ModelStructure/Outputs")]
    initial = [int(u.get("index")) for u in md.find("ModelStructure/InitialUnknowns")]
    # outputs: last_error, n_nodes, length, x[1..N] (constants), T[1..N], T_mean, ksp_iterations
    assert len(outputs) == 2 * N + 5
    assert outputs == sorted(i for i, v in by_name.values() if v.get("causality") == "output")
    # initial unknowns: the non-constant outputs only
    assert len(initial) == N + 3
    assert by_name["x[1]"][0] not in initial and by_name["T[1]"][0] in initial and by_name["T_mean"][0] in initial
    # blocks have contiguous value references, 1-based names
    vr = [int(by_name[f"T[{i}]"][1].get("valueReference")) for i in range(1, N + 1)]
    assert vr == list(range(vr[0], vr[0] + N))
    # parameters from the table: tunable/fixed, start = default, unit and min
    kappa = by_name["kappa"][1]
    assert kappa.get("variability") == "tunable" and by_name["dt"][1].get("variability") == "fixed"
    assert kappa[0].get("start") == "1" and kappa[0].get("unit") == "cm^2/s" and kappa[0].get("min") == "0"
    assert by_name["ksp_max_it"][1][0].tag == "Integer"
    assert {u.get("name") for u in md.find("UnitDefinitions")} == {"1/s", "cm", "cm^2/s", "s"}
    assert [c.tag for c in md][-2:] == ["ModelVariables", "ModelStructure"]


def test_complete_model_description_rules():
    xml = b"""<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g"><CoSimulation modelIdentifier="M"/>
      <ModelVariables>
        <ScalarVariable name="a" valueReference="0" causality="output"><Real/></ScalarVariable>
        <ScalarVariable name="b" valueReference="1" causality="output" variability="constant" initial="exact">
          <Real start="1" unit="kPa"/></ScalarVariable>
        <ScalarVariable name="c" valueReference="2" causality="output" initial="exact"><Real start="0"/>
          </ScalarVariable>
        <ScalarVariable name="d" valueReference="3" causality="calculatedParameter" variability="fixed">
          <Real/></ScalarVariable>
        <ScalarVariable name="e" valueReference="4" causality="input"><Real start="0" unit="cm"/></ScalarVariable>
      </ModelVariables><ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
    </fmiModelDescription>"""
    root = ET.fromstring(complete_model_description(xml, can_get_and_set_state=False, can_serialize_state=True))
    assert [u.get("index") for u in root.find("ModelStructure/Outputs")] == ["1", "2", "3"]
    assert [u.get("index") for u in root.find("ModelStructure/InitialUnknowns")] == ["1", "4"]
    assert [u.get("name") for u in root.find("UnitDefinitions")] == ["cm", "kPa"]
    assert root.find("CoSimulation").get("canSerializeFMUstate") == "false"  # no serialisation without get/set
    assert [c.tag for c in root] == ["CoSimulation", "UnitDefinitions", "ModelVariables", "ModelStructure"]


def test_state_bytes_round_trip():
    tree = {"time": 0.25, "n": 3, "ok": True, "name": "x", "none": None,
            "blocks": {"T": np.arange(5.0), "i": np.array([1, 2], dtype=np.int32)}, "list": [np.ones(2), 1.5]}
    back = fmu_state.loads(fmu_state.dumps(tree))
    assert back["time"] == 0.25 and back["n"] == 3 and back["ok"] is True and back["none"] is None
    assert np.array_equal(back["blocks"]["T"], np.arange(5.0)) and back["blocks"]["i"].dtype == np.int32
    assert np.array_equal(back["list"][0], np.ones(2)) and back["list"][1] == 1.5
    with pytest.raises(ValueError):
        fmu_state.loads(b"not a state")


def test_ssp_structure(toy_fmu, tmp_path):
    a, b = Component("A", toy_fmu, {"q0": 1.0, "ksp_max_it": 50}), Component("B", toy_fmu, {"kappa": 0.5})
    conns = matching_field_connections(a, b)  # T (output) is not an input block; q has no output block
    assert conns == []
    conns = field_connections("A", "T", "B", "q", N)
    ssp = write_ssp(tmp_path / "chain.ssp", [a, b], conns, step_size=0.01, stop_time=0.5, name="Chain")
    with zipfile.ZipFile(ssp) as z:
        assert sorted(z.namelist()) == ["SystemStructure.ssd", "resources/ToyField.fmu"]
        ssd = z.read("SystemStructure.ssd").decode()
    assert "<ssd:SystemStructureDescription" in ssd and 'baseStepSize="0.01"' in ssd
    assert 'numWorkerThreads="1"' in ssd and ssd.count("<ssd:Connection ") == N
    desc = read_ssd(ssp)
    assert desc["step_size"] == 0.01 and desc["connections"][0] == ("A", "T[1]", "B", "q[1]")
    params = {c["name"]: c["parameters"] for c in desc["components"]}
    assert params == {"A": {"q0": ("Real", 1.0), "ksp_max_it": ("Integer", 50)}, "B": {"kappa": ("Real", 0.5)}}
    with pytest.raises(ValueError, match="causality"):
        write_ssp(tmp_path / "bad.ssp", [a, b], [("A", "q[1]", "B", "q[1]")], step_size=0.01)
    with pytest.raises(ValueError, match="not a parameter"):
        write_ssp(tmp_path / "bad.ssp", [Component("A", toy_fmu, {"T[1]": 1.0})], [], step_size=0.01)


def _with_md(fmu: Path, dest: Path, edit) -> Path:
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(dest, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            dst.writestr(item, data)
    return dest


def test_fast_validation_agrees_with_fmpy(toy_fmu, tmp_path):
    from fmpy.validation import validate_fmu

    from colontwin.fmi.build import validate

    assert validate(toy_fmu) == validate_fmu(str(toy_fmu)) == []
    bad_name = _with_md(toy_fmu, tmp_path / "name.fmu", lambda x: x.replace('name="T[7]"', 'name="T[7"', 1))
    bad_structure = _with_md(toy_fmu, tmp_path / "structure.fmu",
                             lambda x: x[:x.index("<InitialUnknowns>")] + "</ModelStructure></fmiModelDescription>")
    for fmu in (bad_name, bad_structure):
        fast, full = validate(fmu), validate_fmu(str(fmu))
        assert fast and sorted(fast) == sorted(full)


def test_model_description_is_parsed_once_per_content(tmp_path, monkeypatch):
    """fmi.ssp.model_description parses an FMU's modelDescription.xml once per content: a copy of the same FMU (the
    SSP package's unpacked copy) is not parsed again, another content is."""
    import fmpy

    from colontwin.fmi import ssp

    calls = []
    monkeypatch.setattr(fmpy, "read_model_description", lambda path, **kw: calls.append(path) or object())
    monkeypatch.setattr(ssp, "_DESCRIPTIONS", type(ssp._DESCRIPTIONS)())

    def fmu(name, text):
        path = tmp_path / name
        with zipfile.ZipFile(path, "w") as z:
            z.writestr("modelDescription.xml", text)
        return path

    a, a_copy, b = fmu("a.fmu", "<fmiModelDescription/>"), fmu("copy.fmu", "<fmiModelDescription/>"), fmu(
        "b.fmu", "<fmiModelDescription guid='x'/>")
    first = ssp.model_description(a)
    assert ssp.model_description(a_copy) is first and len(calls) == 1
    assert ssp.model_description(b) is not first and len(calls) == 2


def test_build_lock_serialises_runs_sharing_an_fmu_folder(tmp_path):
    """Two runs sharing fmus/ (a second lock on the folder, from another open file) wait for each other: the second
    gets the lock only once the first has built and packed."""
    import threading
    import time

    from colontwin.fmi.build import build_lock

    order = []

    def second():
        with build_lock(tmp_path):
            order.append("second")

    with build_lock(tmp_path):
        t = threading.Thread(target=second)
        t.start()
        time.sleep(0.3)
        order.append("first done")
    t.join(timeout=10)
    assert order == ["first done", "second"]
    assert (tmp_path / ".build.lock").exists()
