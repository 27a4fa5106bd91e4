"""The layering of docs/architecture (../shared/ARCHITECTURE.md): a generic FMI layer, no import cycles, lint clean.

* Importing every module of ``colontwin.fmi`` in a fresh interpreter imports no module of the colon (physics,
  scenes, coupling, the twin's FMUs): the FMI plumbing is generic.
* No import cycle among colontwin's modules, counting imports at module level and inside functions.
* ``ruff check`` (configuration in pyproject.toml) finds nothing.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "colontwin"
COLON = ("geometry", "geometry_layered", "fibres", "ep", "mechanics", "manometry", "lumen", "parameters", "sampling", "scenes",
         "coupling", "twin", "export", "fieldio", "cli")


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
