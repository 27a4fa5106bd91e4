"""Helpers of the FMI tests: build the toy FMU, run a foreign host script in a fresh interpreter, direct references."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TOY_SCRIPT = HERE / "ToyField.py"
PYTHON = sys.executable


def build_toy(dest: Path, **config) -> Path:
    from colontwin.fmi.build import build_fmu

    return build_fmu(TOY_SCRIPT, dest / "ToyField.fmu", config={"n_nodes": 64, "length": 1.0, **config})


def run_host(script: str, *args, env: dict | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """Run ``tests/fmus/<script>`` in a fresh interpreter from an empty folder (so it imports nothing of ours but
    the ``colontwin`` the tests import: a work tree's src on PYTHONPATH, not the one the virtualenv installed)."""
    import colontwin

    cwd = Path(args[-1]).parent if args else HERE
    full_env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    full_env["PYTHONPATH"] = str(Path(colontwin.__file__).resolve().parents[1])
    full_env.update(env or {})
    return subprocess.run([PYTHON, str(HERE / script), *map(str, args)], cwd=cwd, env=full_env,
                          capture_output=True, text=True, timeout=timeout)


def direct_run(n_steps: int, H: float = 0.01, n_nodes: int = 64, **params) -> np.ndarray:
    """T (nodes, input order) after each of ``n_steps`` steps of ToyHeat alone, with q = 0; row 0 is t = 0."""
    if str(HERE) not in sys.path:
        sys.path.insert(0, str(HERE))
    from ToyField import ToyHeat

    heat = ToyHeat(n_nodes, 1.0, **params)
    zero = np.zeros(n_nodes)
    rows = [heat.T_nodes]
    for _ in range(n_steps):
        heat.step(zero, H)
        rows.append(heat.T_nodes)
    heat.destroy()
    return np.array(rows)


def direct_chain(n_steps: int, H: float = 0.01, n_nodes: int = 64) -> np.ndarray:
    """B.T after ``n_steps`` Jacobi steps of the chain A.T -> B.q (A: q0 = 1; B: q0 = 0, kappa = 0.5)."""
    if str(HERE) not in sys.path:
        sys.path.insert(0, str(HERE))
    from ToyField import ToyHeat

    a, b = ToyHeat(n_nodes, 1.0, q0=1.0), ToyHeat(n_nodes, 1.0, q0=0.0, kappa=0.5)
    q_b, zero = a.T_nodes, np.zeros(n_nodes)
    for _ in range(n_steps):
        a.step(zero, H)
        b.step(q_b, H)  # Jacobi: B sees A's output of the previous communication point
        q_b = a.T_nodes
    out = b.T_nodes
    a.destroy()
    b.destroy()
    return out
