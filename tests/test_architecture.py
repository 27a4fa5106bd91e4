"""The layering of docs/architecture (../shared/ARCHITECTURE.md): a generic FMI layer, the layer rules, no import
cycles, lint clean.

* Importing every module of ``colontwin.fmi`` in a fresh interpreter imports no module of the colon (physics,
  scenes, coupling, the twin's FMUs): the FMI plumbing is generic.
* The layer rules, on every import (module level and inside functions): physics (:data:`PHYSICS`) imports none of
  coupling, the twin, scenes, fmi or the face; the twin (``colontwin.twin`` and the adapters ``fmus/*.py``) does not
  import scenes; coupling imports nothing of the face (:data:`FACE`) and of physics only what its run pipeline
  needs (:data:`COUPLING_PHYSICS`, each with its reason); the studies (``colontwin.studies``, no loop) import none
  of coupling, the twin, fmi or the face; ``paths``, ``mpi`` and ``errors`` import nothing of colontwin.
* No import cycle among colontwin's modules, counting imports at module level and inside functions.
* Tests import no benchmark script, only the benchmarks' helper modules (:data:`BENCHMARK_HELPERS`).
* No module over :data:`MAX_LINES` lines (src, fmus, benchmarks, tools).
* ``ruff check`` (configuration in pyproject.toml) finds nothing.
"""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "colontwin"
COLON = ("geometry", "geometry_patch", "geometry_layered", "fibres", "ep", "mechanics", "manometry", "lumen", "parameters", "sampling",
         "transfer", "scenes", "coupling", "studies", "twin", "export", "cli", "cli_parser", "check", "compare", "sweep")

#: the layers by top-level name under colontwin (``paths``, ``mpi`` and ``errors`` sit below them all)
PHYSICS = ("geometry", "geometry_patch", "geometry_layered", "fibres", "ep", "mechanics", "lumen", "manometry", "parameters",
           "sampling", "transfer")
FACE = ("cli", "cli_parser", "check", "compare", "sweep", "export")
#: below every layer: import nothing of colontwin
BASE = ("paths", "mpi", "errors")
#: the physics that colontwin.coupling may import, and what for
COUPLING_PHYSICS = {
    "colontwin.geometry": "the in-process backend's mesh (build_preset) and the ParaView writer's (load_colon)",
    "colontwin.manometry": "the sensors' z (sensor_z) the recorder and the EP-only run write at",
    "colontwin.manometry.hrm": "the recorder's HRM maps",
    "colontwin.lumen": "the lumen stations (cell_centres) the recorder writes at",
    "colontwin.lumen.two_way": "the lumen's two-way policy (gain, stiffness, omega0, tolerances) the group is made of",
    "colontwin.ep.entrainment": "the EP-only run's entrainment summary",
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        parts = ["colontwin", *path.relative_to(SRC).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(path: Path, module: str, known: set[str]) -> set[str]:
    """colontwin modules that ``module`` imports anywhere in its file (the most specific known module)."""
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            names = [f"{base}.{a.name}" for a in node.names] + [base]
        for name in names:
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name and name != module:
                found.add(name)
    # `from colontwin.x import y` names both colontwin.x and colontwin.x.y when y is a module: keep the specific one
    return {m for m in found if not any(o.startswith(m + ".") for o in found)}


def test_fmi_layer_imports_nothing_of_the_colon():
    mods = sorted(m for m in _modules() if m.startswith("colontwin.fmi"))
    code = ("import sys\n" + "".join(f"import {m}\n" for m in mods) +
            "print('\\n'.join(sorted(m for m in sys.modules if m.startswith('colontwin'))))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    loaded = set(proc.stdout.split())
    assert set(mods) <= loaded
    colon = sorted(m for m in loaded if m.split(".")[1:2] and m.split(".")[1] in COLON)
    assert colon == [], f"colontwin.fmi imports colon modules: {colon}"
    assert "dolfinx" not in proc.stdout


def _top(module: str) -> str:
    return module.split(".")[1] if module.count(".") else ""


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _imports(p, m, set(mods)) for m, p in mods.items()}


def _adapter_imports() -> dict[str, set[str]]:
    """The colontwin modules each FMU adapter (``fmus/*.py``) imports (the most specific known module)."""
    known = set(_modules())
    return {f"fmus/{p.name}": _imports(p, f"fmus.{p.stem}", known) for p in sorted((ROOT / "fmus").glob("*.py"))}


def test_physics_imports_no_layer_above():
    above = ("coupling", "twin", "scenes", "fmi", *FACE)
    bad = [f"{m} -> {n}" for m, deps in _graph().items() if _top(m) in PHYSICS for n in sorted(deps)
           if _top(n) in above]
    assert not bad, "physics imports a layer above it: " + "; ".join(bad)


def test_studies_import_no_loop():
    above = ("coupling", "twin", "fmi", *FACE)
    graph = _graph()
    assert "colontwin.studies" in graph
    bad = [f"{m} -> {n}" for m, deps in graph.items() if _top(m) == "studies" for n in sorted(deps) if _top(n) in above]
    assert not bad, "the studies run their solvers in process, outside the loop: " + "; ".join(bad)


def test_the_base_imports_nothing_of_colontwin():
    bad = [f"{m} -> {n}" for m, deps in _graph().items() if _top(m) in BASE for n in sorted(deps)]
    assert not bad, "paths, mpi and errors sit below every layer: " + "; ".join(bad)


def test_twin_does_not_import_scenes():
    found = {m: deps for m, deps in _graph().items() if _top(m) == "twin"} | _adapter_imports()
    assert len(found) > 3
    bad = [f"{m} -> {n}" for m, deps in found.items() for n in sorted(deps) if _top(n) == "scenes"]
    assert not bad, "the twin imports scenes (it reads what the caller resolved): " + "; ".join(bad)


def test_coupling_imports_no_face_and_only_the_physics_it_needs():
    graph = {m: deps for m, deps in _graph().items() if _top(m) == "coupling"}
    face = [f"{m} -> {n}" for m, deps in graph.items() for n in sorted(deps) if _top(n) in FACE]
    assert not face, "coupling imports the face: " + "; ".join(face)
    physics = {n for deps in graph.values() for n in deps if _top(n) in PHYSICS}
    extra = sorted(physics - set(COUPLING_PHYSICS))
    assert not extra, (f"coupling imports physics beyond COUPLING_PHYSICS: {extra} (call it through the twin's "
                       "components, or add it there with its reason)")


#: the modules of benchmarks/ that are not scripts: what tests may import from there
BENCHMARK_HELPERS = {"report", "ep_common", "stress_rows", "stress_runner", "front_variants", "front_measures"}


def test_tests_import_no_benchmark_script():
    scripts = {p.stem for p in (ROOT / "benchmarks").glob("*.py")} - BENCHMARK_HELPERS
    bad = []
    for path in sorted((ROOT / "tests").rglob("*.py")):
        text = path.read_text()
        if re.search(r"spec_from_file_location\([^)]*benchmarks", text):
            bad.append(f"{path.name}: loads a file of benchmarks/")
        for node in ast.walk(ast.parse(text)):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            bad += [f"{path.name}: imports {n}" for n in names if n.split(".")[0] in scripts]
    assert not bad, "tests import benchmark scripts (move what they need into src or a helper): " + "; ".join(bad)


#: one concept per module: at most this many lines
MAX_LINES = 400


def test_no_module_is_over_the_line_limit():
    files = [*SRC.rglob("*.py"), *(ROOT / "fmus").glob("*.py"), *(ROOT / "benchmarks").glob("*.py"),
             *(ROOT / "tools").glob("*.py"), ROOT / "build_fmus.py"]
    over = {str(p.relative_to(ROOT)): n for p in files if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not over, f"modules over {MAX_LINES} lines (split them, one concept per module): {over}"


def test_no_import_cycles():
    mods = _modules()
    graph = {m: _imports(p, m, set(mods)) for m, p in mods.items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                cycles.append(stack[stack.index(n):] + [n])
            elif n not in state:
                visit(n, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_ruff_is_clean():
    pytest.importorskip("ruff")
    proc = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", str(ROOT)], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stdout[-4000:]
