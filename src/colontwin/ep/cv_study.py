"""The paper's conduction-velocity study (Appendix A, Fig. A3): one run of EP alone on the 2-D axial section.

:func:`cv_run` builds :func:`~colontwin.ep.analysis.study_domain_2d` with N x N/10 square cells, runs
:class:`~colontwin.ep.solver.EPSolver` from rest for ``t_end`` s with the given Table 1 parameters (dt included),
probes u_s at z_a and z_b on the mid-line every step, and returns the CV of the last waves
(:func:`~colontwin.ep.analysis.conduction_velocity`). Used by the ``conduction_velocity`` scene
(``colontwin.studies``) and by ``benchmarks/ep_cv.py``. Units: cm, s, cm/s.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from colontwin.ep.analysis import conduction_velocity, study_domain_2d

LENGTH, WIDTH = 50.0, 5.0  # cm: the section of the paper's tube (L = 50 cm, inner diameter 5 cm)


@dataclass(frozen=True)
class CVRun:
    """One run of the study: N, P1 nodes, CV (cm/s), the EP steps, and the wall seconds of the mesh and solver
    set-up (``setup_s``) and of the time stepping with the probes (``ep_s``)."""

    n: int
    nodes: int
    cv: float
    ep_steps: int
    setup_s: float
    ep_s: float


def cv_run(n: int, params: Mapping[str, Any] | None = None, t_end: float = 800.0, z_a: float = 20.0,
           z_b: float = 30.0, n_last: int = 3) -> CVRun:
    """The CV (cm/s) of the slow wave between ``z_a`` and ``z_b`` (cm, on the mid-line y = 2.5 cm) after ``t_end``
    s from rest on the N x N/10 section, EP parameters ``params`` (``colontwin.parameters.EP`` keys, ``dt`` in s).
    ValueError when no wave reached z_b from z_a within ``t_end``."""
    import dolfinx_solver  # noqa: F401

    from colontwin.ep.solver import EPSolver
    from colontwin.sampling import PointSampler

    if not 0 <= z_a < z_b <= LENGTH:
        raise ValueError(f"need 0 <= z_a < z_b <= {LENGTH:g} cm, got z_a = {z_a:g}, z_b = {z_b:g}")
    t0 = time.perf_counter()
    s = EPSolver(study_domain_2d(int(n), length=LENGTH, width=WIDTH), dict(params or {}))
    try:
        probe = PointSampler(s.V, np.array([[z_a, 0.5 * WIDTH, 0.0], [z_b, 0.5 * WIDTH, 0.0]]))
        n_steps = int(round(t_end / s.dt))
        trace = np.empty((n_steps + 1, 2))
        trace[0] = probe(s.u_s)
        t1 = time.perf_counter()
        for k in range(n_steps):
            s.step()
            trace[k + 1] = probe(s.u_s)
        t2 = time.perf_counter()
        nodes = s.n_nodes
        t = np.arange(n_steps + 1) * s.dt
    finally:
        s.close()
    try:
        cv = conduction_velocity(t, trace[:, 0], trace[:, 1], z_a, z_b, n_last=n_last)
    except ValueError:
        raise ValueError(f"N = {n}: no slow wave travelled from z = {z_a:g} to {z_b:g} cm within {t_end:g} s "
                         "from rest (a longer t_end?)") from None
    return CVRun(int(n), int(nodes), cv, n_steps, t1 - t0, t2 - t1)


def plot_cv(path, series: Mapping[str, tuple], title: str, reference: float | None = None) -> None:
    """CV (cm/s) against N: one line per ``series`` entry (label -> (N values, CVs)), a dotted line at
    ``reference`` (cm/s) when given; written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for (label, (ns, cvs)), marker in zip(series.items(), "osd^v"):
        ax.plot(ns, cvs, f"{marker}-", label=label)
    if reference is not None:
        ax.axhline(reference, color="k", ls=":", lw=0.8)
    ax.set(xlabel="N (axial subdivisions of 50 cm; h = 50/N cm)", ylabel="CV (cm/s)", title=title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
