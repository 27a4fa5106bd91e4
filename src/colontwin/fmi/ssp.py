"""Write an SSP 1.0 package (``.ssp``: ``SystemStructure.ssd`` + the FMUs in ``resources/``) that OSP libcosim loads.

What libcosim (libcosimpy 0.0.6) reads from an SSD, and therefore all this writer uses: ``ssd:System`` with
``ssd:Elements/ssd:Component`` (``name``, ``source``), their ``ssd:Connectors`` (``name``, ``kind`` and a type
element ``ssc:Real|Integer|Boolean|String``; a connection may only name declared connectors), inline
``ssd:ParameterBindings/ssd:ParameterBinding/ssd:ParameterValues/ssv:ParameterSet`` (applied as initial values to
parameters and inputs), ``ssd:Connections/ssd:Connection`` (``startElement``/``startConnector`` ->
``endElement``/``endConnector``, optionally ``ssc:LinearTransformation``) and ``ssd:DefaultExperiment``
(``startTime``, ``stopTime`` and the OSP annotation ``osp:FixedStepAlgorithm baseStepSize numWorkerThreads``).
Not supported by libcosim: signal dictionaries, units, parameter mappings (``.ssm``), nested systems,
Enumeration/Binary connectors (external ``.ssv`` parameter files are, but this writer inlines the values).
libcosim's fixed-step master is Jacobi-like: every component steps from the values the others had at the start of
the step.

``numWorkerThreads`` defaults to 1 here: libcosim would otherwise step components concurrently from a thread pool,
and PETSc/dolfinx in one process must not run concurrently.
"""

from __future__ import annotations

import zipfile
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Iterable, Mapping
from xml.etree import ElementTree as ET

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)

_TYPES = ("Real", "Integer", "Boolean", "String")


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


#: parsed model descriptions by the content of their modelDescription.xml (CRC-32, size), the last few
_DESCRIPTIONS: OrderedDict = OrderedDict()


def model_description(fmu: str | Path):
    """fmpy's ModelDescription of the FMU archive ``fmu``, parsed once per content (the archive's
    modelDescription.xml CRC-32 and size, read from its directory): the same FMU copied into an SSP package and
    unpacked again is not parsed again (an FMU with field blocks of 200 000 values takes ~5 s to parse)."""
    from fmpy import read_model_description

    with zipfile.ZipFile(fmu) as z:
        info = z.getinfo("modelDescription.xml")
    key = (info.CRC, info.file_size)
    if key not in _DESCRIPTIONS:
        _DESCRIPTIONS[key] = read_model_description(str(fmu))
        while len(_DESCRIPTIONS) > 4:
            _DESCRIPTIONS.popitem(last=False)
    _DESCRIPTIONS.move_to_end(key)
    return _DESCRIPTIONS[key]


@dataclass
class Component:
    """One FMU instance of the system: ``name`` (instance), ``fmu`` (path), parameter values by variable name."""

    name: str
    fmu: Path
    parameters: Mapping[str, Any] = field(default_factory=dict)

    @cached_property
    def _model_variables(self) -> dict:
        return {v.name: v for v in model_description(self.fmu).modelVariables}

    def variables(self) -> dict:
        """The FMU's variables by name (fmpy ``ScalarVariable`` objects)."""
        return self._model_variables


Connection = tuple[str, str, str, str]  # (start component, start variable, end component, end variable)


def field_connections(start: str, start_block: str, end: str, end_block: str, size: int) -> list[Connection]:
    """Element-wise connections ``start.start_block[i] -> end.end_block[i]``, i = 1..size."""
    return [(start, f"{start_block}[{i}]", end, f"{end_block}[{i}]") for i in range(1, size + 1)]


def blocks(component: Component, causality: str) -> dict[str, int]:
    """Field blocks ``name[1..n]`` of the component's FMU with the given causality: name -> n."""
    sizes: dict[str, int] = {}
    for var in component.variables().values():
        if var.causality == causality and var.name.endswith("]") and "[" in var.name:
            base, index = var.name[:-1].rsplit("[", 1)
            if index.isdigit():
                sizes[base] = max(sizes.get(base, 0), int(index))
    return sizes


def matching_field_connections(start: Component, end: Component) -> list[Connection]:
    """Connect every output block of ``start`` to the input block of ``end`` with the same name and size."""
    outputs, inputs = blocks(start, "output"), blocks(end, "input")
    out: list[Connection] = []
    for name, size in outputs.items():
        if name in inputs:
            if inputs[name] != size:
                raise ValueError(f"{start.name}.{name} has {size} elements, {end.name}.{name} {inputs[name]}")
            out += field_connections(start.name, name, end.name, name, size)
    return out


def _value(kind: str, value: Any) -> str:
    if kind == "Boolean":
        return "true" if bool(value) else "false"
    if kind == "Integer":
        return str(int(value))
    if kind == "Real":
        return f"{float(value):.17g}"
    return str(value)


def system_structure(components: list[Component], connections: Iterable[Connection], *, step_size: float,
                     start_time: float = 0.0, stop_time: float | None = None, name: str = "System",
                     worker_threads: int | None = 1) -> ET.Element:
    """The ``ssd:SystemStructureDescription`` element (FMU sources are ``resources/<file name>``)."""
    by_name = {c.name: c for c in components}
    if len(by_name) != len(components):
        raise ValueError("component names must be unique")
    connections = list(connections)
    used: dict[str, dict[str, str]] = {c.name: {} for c in components}  # component -> connector -> kind
    for a, va, b, vb in connections:
        for comp, var, want in ((a, va, "output"), (b, vb, "input")):
            if comp not in by_name:
                raise ValueError(f"connection names unknown component {comp!r}")
            v = by_name[comp].variables().get(var)
            if v is None:
                raise ValueError(f"{comp} ({by_name[comp].fmu.name}) has no variable {var!r}")
            if v.causality != want and not (want == "input" and v.causality == "parameter"):
                raise ValueError(f"{comp}.{var} has causality {v.causality!r}, a connection needs {want!r}")
            used[comp][var] = v.causality
        if by_name[a].variables()[va].type != by_name[b].variables()[vb].type:
            raise ValueError(f"type mismatch in connection {a}.{va} -> {b}.{vb}")

    root = ET.Element(_q("ssd:SystemStructureDescription"), {"name": name, "version": "1.0"})
    system = ET.SubElement(root, _q("ssd:System"), {"name": name})
    elements = ET.SubElement(system, _q("ssd:Elements"))
    for comp in components:
        node = ET.SubElement(elements, _q("ssd:Component"), {
            "name": comp.name, "source": f"resources/{Path(comp.fmu).name}",
            "type": "application/x-fmu-sharedlibrary"})
        variables = comp.variables()
        if used[comp.name]:
            connectors = ET.SubElement(node, _q("ssd:Connectors"))
            for var, kind in used[comp.name].items():
                c = ET.SubElement(connectors, _q("ssd:Connector"), {"name": var, "kind": kind})
                ET.SubElement(c, _q(f"ssc:{variables[var].type}"))
        if comp.parameters:
            bindings = ET.SubElement(node, _q("ssd:ParameterBindings"))
            binding = ET.SubElement(bindings, _q("ssd:ParameterBinding"))
            values = ET.SubElement(binding, _q("ssd:ParameterValues"))
            pset = ET.SubElement(values, _q("ssv:ParameterSet"), {"version": "1.0", "name": f"{comp.name}-values"})
            params = ET.SubElement(pset, _q("ssv:Parameters"))
            for pname, value in comp.parameters.items():
                v = variables.get(pname)
                if v is None or v.causality not in ("parameter", "input"):
                    raise ValueError(f"{comp.name}: {pname!r} is not a parameter or input of {comp.fmu.name}")
                if v.type not in _TYPES:
                    raise ValueError(f"{comp.name}: {pname!r} has type {v.type}, not settable through SSP here")
                p = ET.SubElement(params, _q("ssv:Parameter"), {"name": pname})
                ET.SubElement(p, _q(f"ssv:{v.type}"), {"value": _value(v.type, value)})
    if connections:
        conns = ET.SubElement(system, _q("ssd:Connections"))
        for a, va, b, vb in connections:
            ET.SubElement(conns, _q("ssd:Connection"),
                          {"startElement": a, "startConnector": va, "endElement": b, "endConnector": vb})
    experiment = {"startTime": f"{start_time:.17g}"}
    if stop_time is not None:
        experiment["stopTime"] = f"{stop_time:.17g}"
    exp = ET.SubElement(root, _q("ssd:DefaultExperiment"), experiment)
    annotations = ET.SubElement(exp, _q("ssd:Annotations"))
    annotation = ET.SubElement(annotations, _q("ssc:Annotation"), {"type": "com.opensimulationplatform"})
    algorithm = ET.SubElement(annotation, _q("osp:Algorithm"))
    fixed = {"baseStepSize": f"{step_size:.17g}"}
    if worker_threads is not None:
        fixed["numWorkerThreads"] = str(int(worker_threads))
    ET.SubElement(algorithm, _q("osp:FixedStepAlgorithm"), fixed)
    return root


def write_ssp(path: str | Path, components: list[Component], connections: Iterable[Connection], *,
              step_size: float, start_time: float = 0.0, stop_time: float | None = None, name: str = "System",
              worker_threads: int | None = 1) -> Path:
    """Write the ``.ssp`` zip: ``SystemStructure.ssd`` and each distinct FMU file once under ``resources/``."""
    path = Path(path)
    root = system_structure(components, connections, step_size=step_size, start_time=start_time,
                            stop_time=stop_time, name=name, worker_threads=worker_threads)
    ET.indent(root, space="  ")
    ssd = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    fmus: dict[str, Path] = {}
    for comp in components:
        arcname = Path(comp.fmu).name
        if arcname in fmus and fmus[arcname].resolve() != Path(comp.fmu).resolve():
            raise ValueError(f"two different FMU files are both named {arcname}")
        fmus.setdefault(arcname, Path(comp.fmu))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for arcname, fmu in fmus.items():
            z.write(fmu, f"resources/{arcname}")
    tmp.replace(path)
    return path


def read_ssd(ssp: str | Path) -> dict:
    """The subset of an SSD this module writes: components (name, source, parameter values), connections, step."""
    ssp = Path(ssp)
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    system = root.find(_q("ssd:System"))
    components = []
    for comp in system.find(_q("ssd:Elements")):
        values = {}
        for p in comp.iter(_q("ssv:Parameter")):
            (typed,) = list(p)
            kind = typed.tag.split("}")[1]
            raw = typed.get("value")
            values[p.get("name")] = (kind, {"Real": float, "Integer": int, "Boolean": lambda s: s == "true",
                                            "String": str}[kind](raw))
        components.append({"name": comp.get("name"), "source": comp.get("source"), "parameters": values})
    connections = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
                   for c in system.iter(_q("ssd:Connection"))]
    fixed = root.find(f".//{_q('osp:FixedStepAlgorithm')}")
    exp = root.find(_q("ssd:DefaultExperiment"))
    return {"name": root.get("name"), "components": components, "connections": connections,
            "step_size": None if fixed is None else float(fixed.get("baseStepSize")),
            "start_time": 0.0 if exp is None else float(exp.get("startTime", 0.0))}


class LibcosimSystem:
    """An SSP package written by :func:`write_ssp`, set up in OSP libcosim through libcosimpy's execution API.

    libcosim's own SSP loader (``CosimExecution.from_ssp_file``) copies its whole component table for every
    connection it resolves, so its load time grows with connections x connectors (measured with two toy FMUs:
    0.2 s for 500 connections, 6.8 s and 1.1 GB for 2000; the twin's quick mesh has ~14 500). This builds the same
    execution (same FMUs, parameter values as initial values, connections, fixed step) with one API call per item.
    ``index`` maps component names to slave indices, ``refs[name]`` variable names to value references.
    """

    def __init__(self, ssp: str | Path, workdir: str | Path):
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimSlave import CosimLocalSlave

        desc = read_ssd(ssp)
        workdir = Path(workdir)
        with zipfile.ZipFile(ssp) as z:
            z.extractall(workdir)
        step = desc["step_size"]
        if step is None:
            raise ValueError(f"{ssp} has no osp:FixedStepAlgorithm step size")
        self.step_ns = int(round(step * 1e9))
        self.execution = CosimExecution.from_step_size(self.step_ns)
        self._slaves, self.index, self.refs = [], {}, {}
        for comp in desc["components"]:
            slave = CosimLocalSlave(str(workdir / comp["source"]), comp["name"])
            self._slaves.append(slave)
            i = self.execution.add_local_slave(slave)
            self.index[comp["name"]] = i
            self.refs[comp["name"]] = {v.name.decode(): v.reference for v in self.execution.slave_variables(i)}
            for pname, (kind, value) in comp["parameters"].items():
                setter = {"Real": self.execution.real_initial_value, "Integer": self.execution.integer_initial_value,
                          "Boolean": self.execution.boolean_initial_value,
                          "String": self.execution.string_initial_value}[kind]
                if not setter(i, self.refs[comp["name"]][pname], value):
                    raise RuntimeError(f"libcosim refused the initial value {comp['name']}.{pname} = {value!r}")
        for a, va, b, vb in desc["connections"]:  # Real connections only (all this package writes)
            rc = self.execution.connect_real_variables(self.index[a], self.refs[a][va], self.index[b],
                                                       self.refs[b][vb])
            if rc != 0:
                raise RuntimeError(f"libcosim could not connect {a}.{va} -> {b}.{vb}")
