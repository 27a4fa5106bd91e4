"""Build an FMU from a :class:`~colontwin.fmi.fields.FieldSlave` script with pythonfmu, then complete and validate it.

pythonfmu 0.7.0's builder zips the slave script, its project files (copied to ``resources/``), its own Python sources
and the prebuilt ``libpythonfmu-export`` binary. It lists the outputs but writes no ``ModelStructure/InitialUnknowns``
and no ``UnitDefinitions``, and declares ``canGetAndSetFMUstate`` only on request, so :func:`build_fmu` rewrites
``modelDescription.xml`` (:func:`complete_model_description`) and checks the result with
``fmpy.validation.validate_fmu``, which must report no problem.

By default the ``colontwin`` package itself is packed into ``resources/`` (the FMU carries the solver code it was
built with; a host that already imported ``colontwin`` uses its own copy). dolfinx, PETSc and pythonfmu's runtime
needs come from the host's Python environment.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import json
import logging
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping
from xml.etree import ElementTree as ET

from colontwin.fmi.resources import CONFIG_RESOURCE

log = logging.getLogger(__name__)

#: The package this layer belongs to (``colontwin``), packed into every FMU by default.
PACKAGE = Path(__file__).resolve().parents[1]

#: Order of the children of fmiModelDescription in the FMI 2.0 schema.
_MD_ORDER = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions", "LogCategories",
             "DefaultExperiment", "VendorAnnotations", "ModelVariables", "ModelStructure")


class FmuBuildError(RuntimeError):
    """The built FMU failed validation; ``problems`` lists fmpy's findings."""

    def __init__(self, fmu: Path, problems: list[str]):
        super().__init__(f"{fmu} is not a valid FMU:\n  " + "\n  ".join(problems))
        self.problems = problems


def _effective_initial(var: ET.Element) -> str | None:
    """FMI 2.0 default of ``initial`` (spec table in 2.2.7) when the attribute is absent."""
    if "initial" in var.attrib:
        return var.get("initial")
    causality = var.get("causality", "local")
    variability = var.get("variability", "continuous")
    if variability == "constant":
        return "exact" if causality in ("output", "local") else None
    if causality in ("parameter", "input"):
        return "exact" if causality == "parameter" else None
    if causality == "calculatedParameter":
        return "calculated"
    if causality in ("output", "local"):
        return "calculated"
    return None


def complete_model_description(xml: bytes, *, can_get_and_set_state: bool, can_serialize_state: bool) -> bytes:
    """Add ``UnitDefinitions`` (every unit used), rebuild ``ModelStructure`` (``Outputs``: every output;
    ``InitialUnknowns``: outputs with initial approx/calculated and calculated parameters; no ``dependencies``
    attribute, i.e. "depends on all knowns") and set the CoSimulation state capabilities."""
    root = ET.fromstring(xml)
    cosim = root.find("CoSimulation")
    if cosim is None:
        raise ValueError("modelDescription has no CoSimulation element")
    cosim.set("canGetAndSetFMUstate", str(bool(can_get_and_set_state)).lower())
    cosim.set("canSerializeFMUstate", str(bool(can_serialize_state and can_get_and_set_state)).lower())
    if "colontwin" not in root.get("generationTool", ""):
        root.set("generationTool", f"{root.get('generationTool', 'PythonFMU')} + colontwin.fmi")

    variables = root.find("ModelVariables")
    units = sorted({t.get("unit") for v in variables for t in v if t.get("unit")})
    for old in root.findall("UnitDefinitions"):
        root.remove(old)
    if units:
        unit_defs = ET.Element("UnitDefinitions")
        for u in units:
            ET.SubElement(unit_defs, "Unit", name=u)
        root.append(unit_defs)

    for old in root.findall("ModelStructure"):
        root.remove(old)
    structure = ET.Element("ModelStructure")
    outputs, initial_unknowns = [], []
    for index, var in enumerate(variables, start=1):
        causality = var.get("causality", "local")
        if causality == "output":
            outputs.append(index)
        if (causality == "output" and _effective_initial(var) in ("approx", "calculated")) or \
                causality == "calculatedParameter":
            initial_unknowns.append(index)
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for i in outputs:
            ET.SubElement(node, "Unknown", index=str(i))
    if initial_unknowns:
        node = ET.SubElement(structure, "InitialUnknowns")
        for i in initial_unknowns:
            ET.SubElement(node, "Unknown", index=str(i))
    root.append(structure)

    children = sorted(list(root), key=lambda e: _MD_ORDER.index(e.tag) if e.tag in _MD_ORDER else len(_MD_ORDER))
    for child in list(root):
        root.remove(child)
    root.extend(children)
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def _rewrite_zip(fmu: Path, replace: Mapping[str, bytes]) -> None:
    tmp = fmu.with_suffix(".fmu.tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = replace.get(item.filename)
            dst.writestr(item.filename, src.read(item) if data is None else data)
    tmp.replace(fmu)


def validate(fmu: str | Path) -> list[str]:
    """The problems ``fmpy.validation.validate_fmu`` reports, computed faster for FMUs with large field blocks.

    fmpy parses every variable name with an Earley parser (~5 ms per name: 2 minutes for a 20 000-variable FMU).
    Whether ``T[17]`` is a valid structured name does not depend on the digits, so the names are checked with fmpy's
    own check on one representative per pattern (bracketed digit runs replaced by 1); every other check (schema,
    uniqueness, model structure, start values, causality/variability/initial, units, zip paths) is fmpy's, on the
    whole FMU."""
    import copy
    import re

    from fmpy import read_model_description
    from fmpy.model_description import ValidationError
    from fmpy.validation import _validate_variable_names

    problems = []
    with zipfile.ZipFile(fmu) as z:
        problems += [f'The file path "{f.orig_filename}" contains a backslash.' for f in z.filelist
                     if "\\" in f.orig_filename]
    try:
        md = read_model_description(str(fmu), validate=True, validate_variable_names=False,
                                    validate_model_structure=True)
    except ValidationError as exc:
        return problems + list(exc.problems)
    except Exception as exc:  # noqa: BLE001 - reported like validate_fmu does
        return problems + [str(exc)]
    patterns: dict[str, Any] = {}
    for v in md.modelVariables:
        patterns.setdefault(re.sub(r"\[[0-9,]+\]", lambda m: re.sub(r"[0-9]+", "1", m.group()), v.name), v)
    sample = copy.copy(md)
    sample.modelVariables = list(patterns.values())
    return problems + _validate_variable_names(sample)


def slave_class(script: Path):
    """The FieldSlave subclass pythonfmu would pick from ``script`` (the one with the longest MRO)."""
    from pythonfmu.builder import get_model_class

    if str(script.parent) not in sys.path:
        sys.path.insert(0, str(script.parent))
    importlib.invalidate_caches()
    return get_model_class(script)


def build_fmu(script: str | Path, dest: str | Path, *, resources: Mapping[str, str | Path] | None = None,
              project_files: Iterable[str | Path] = (), config: Mapping[str, Any] | None = None,
              pack_colontwin: bool = True, check: str = "fast") -> Path:
    """Build ``<dest>/<ModelIdentifier>.fmu`` (or ``dest`` itself if it ends in .fmu) from a slave ``script``.

    ``resources`` maps a name inside ``resources/`` to a file or folder to pack under that name (a mesh, a stored
    state); ``config`` is written as ``resources/fmu_config.json`` (the slave reads it as ``self.config``);
    ``project_files`` are extra Python modules/packages the script imports. ``check``: "full" runs
    ``fmpy.validation.validate_fmu``, "fast" (default) the equivalent :func:`validate`, "none" nothing. Returns the
    FMU path; raises :class:`FmuBuildError` listing the problems found."""
    from pythonfmu.builder import FmuBuilder

    script = Path(script).resolve()
    dest = Path(dest)
    cls = slave_class(script)
    stateful = bool(getattr(cls, "supports_state", lambda: False)())
    with tempfile.TemporaryDirectory(prefix="colontwin-fmu-build-") as tmp:
        stage = Path(tmp)
        files: list[Path] = []
        for name, src in dict(resources or {}).items():
            if "/" in name or name in ("", ".", ".."):
                raise ValueError(f"resource name {name!r} must be a plain file or folder name")
            src = Path(src)
            target = stage / name
            if src.is_dir():
                shutil.copytree(src, target)
            else:
                shutil.copy2(src, target)
            files.append(target)
        if config is not None:
            (stage / CONFIG_RESOURCE).write_text(json.dumps(dict(config), indent=1, sort_keys=True))
            files.append(stage / CONFIG_RESOURCE)
        if pack_colontwin:
            files.append(PACKAGE)
        files.extend(Path(p).resolve() for p in project_files)
        names = [f.name for f in files]
        if len(set(names)) != len(names) or script.name in names:
            raise ValueError(f"resource and project file names must be unique and differ from the script: {names}")
        built = Path(FmuBuilder.build_FMU(script, dest=dest, project_files=files,
                                          canGetAndSetFMUstate=stateful, canSerializeFMUstate=stateful))
    with zipfile.ZipFile(built) as z:
        xml = z.read("modelDescription.xml")
    _rewrite_zip(built, {"modelDescription.xml": complete_model_description(
        xml, can_get_and_set_state=stateful, can_serialize_state=stateful)})
    if check not in ("full", "fast", "none"):
        raise ValueError(f"check must be 'full', 'fast' or 'none', got {check!r}")
    if check != "none":
        from fmpy.validation import validate_fmu

        problems = validate_fmu(str(built)) if check == "full" else validate(built)
        if problems:
            raise FmuBuildError(built, problems)
    return built


@dataclass(frozen=True)
class FmuSpec:
    """What one FMU is built from: slave ``script``, ``resources`` (name in resources/ -> file), ``config``."""

    name: str
    script: Path
    resources: Mapping[str, Path] = field(default_factory=dict)
    config: Mapping[str, Any] = field(default_factory=dict)


def build_stamp(spec: FmuSpec) -> str:
    """SHA-256 of everything the FMU is built from (script, the packed package's sources, resources, config)."""
    h = hashlib.sha256()
    for path in [spec.script, *sorted(PACKAGE.rglob("*.py")), *(spec.resources[k] for k in sorted(spec.resources))]:
        h.update(str(path.name).encode())
        h.update(Path(path).read_bytes())
    h.update(json.dumps(dict(spec.config), sort_keys=True, default=str).encode())
    return h.hexdigest()


def _stamp_of(fmu: Path) -> str | None:
    try:
        with zipfile.ZipFile(fmu) as z:
            return json.loads(z.read(f"resources/{CONFIG_RESOURCE}")).get("build_stamp")
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


@contextlib.contextmanager
def build_lock(out_dir: str | Path):
    """Hold the exclusive lock of the FMU folder ``out_dir`` (an flock on ``out_dir/.build.lock``, POSIX; elsewhere
    none): runs sharing the folder build their FMUs and pack them into their own SSP one after the other. Without it
    two runs started together rebuilt one file at once, and one read the other's half-written zip (BadZipFile)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # not POSIX
        yield
        return
    with open(out / ".build.lock", "a") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            log.info("waiting for another run building FMUs in %s", out)
            fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def ensure_fmu(spec: FmuSpec, out_dir: str | Path, force: bool = False) -> Path:
    """``out_dir/<name>.fmu``, rebuilt unless it exists with the same build stamp. Runs that share ``out_dir`` hold
    :func:`build_lock` from here until they have read the FMU."""
    if not spec.script.is_file():
        raise FileNotFoundError(f"slave script {spec.script} does not exist (yet)")
    target = Path(out_dir) / f"{spec.name}.fmu"
    stamp = build_stamp(spec)
    if not force and target.is_file() and _stamp_of(target) == stamp:
        return target
    log.info("building %s from %s", target, spec.script.name)
    return build_fmu(spec.script, target, resources=spec.resources, config={**spec.config, "build_stamp": stamp})
