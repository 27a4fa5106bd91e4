"""docs/model.md and docs/benchmarks.md are assembled from their parts and every figure they show exists."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_assembled_docs_are_up_to_date():
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "assemble_docs.py"), "--check"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_every_linked_figure_exists():
    missing = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        for target in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", doc.read_text()):
            if not (doc.parent / target).is_file():
                missing.append(f"{doc.relative_to(ROOT)}: {target}")
    assert not missing, missing


def test_every_equation_names_a_file_and_names_defined_in_it():
    """docs/model/equations.md: in each table row, every `file.py` exists under src/colontwin/ and every other
    backticked name of the last column is defined (def, class or assignment) in one of the row's files."""
    src = ROOT / "src" / "colontwin"
    rows = [line for line in (ROOT / "docs" / "model" / "equations.md").read_text().splitlines()
            if line.startswith("| ") and "`" in line]
    assert len(rows) > 40
    bad = []
    for row in rows:
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", row)[1:-1]]
        files = re.findall(r"`([\w/]+\.py)`", " ".join(cells))
        names = [n for n in re.findall(r"`([^`]+)`", cells[-1]) if not n.endswith(".py")]
        texts = []
        for f in files:
            if not (src / f).is_file():
                bad.append(f"{f}: no such file")
            else:
                texts.append((src / f).read_text())
        for name in names:
            pattern = rf"^\s*(def|class) {re.escape(name)}\b|^{re.escape(name)}\s*[:=]"
            if not any(re.search(pattern, t, re.M) for t in texts):
                bad.append(f"{name}: not defined in {files}")
        if not files or not names:
            bad.append(f"row without a file or a name: {row[:80]}")
    assert not bad, bad
