"""``colontwin mesh``: write the colon mesh, its tags and the fibre fields for ParaView.

Output directory ``out``:

* ``mesh.xdmf`` / ``mesh.h5``: the mesh with ``cell_tags`` (tissue 1, patch 2) and ``facet_tags`` (inner 11,
  outer 12, proximal 13, distal 14);
* ``fibres.bp`` (VTX/ADIOS2; ``fibres.xdmf`` if DOLFINx lacks ADIOS2): n_l, n_c, n_r, n_d1, n_d2 (vector P1);
* ``colon.msh`` + ``colon.json``: the gmsh mesh and its parameters, readable by ``colontwin.geometry.load_colon``.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

import dolfinx
import dolfinx.io
import ufl
from mpi4py import MPI

from colontwin.fibres import compute_fibres
from colontwin.geometry import TAGS, ColonGeometry, PatchSpec, patch_cells


def summary(geometry: ColonGeometry) -> dict[str, Any]:
    """Global counts and the patch volume (cm^3) of a geometry."""
    mesh = geometry.mesh
    comm = mesh.comm
    dx = ufl.Measure("dx", domain=mesh, subdomain_data=geometry.cell_tags, metadata={"quadrature_degree": 1})
    owned = mesh.topology.index_map(3).size_local
    pc = patch_cells(geometry)
    out = {
        "cells": mesh.topology.index_map(3).size_global,
        "vertices": mesh.topology.index_map(0).size_global,
        "patch_cells": comm.allreduce(int((pc < owned).sum()), op=MPI.SUM),
        "patch_volume": comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx(TAGS["patch"]))))
        if geometry.patch is not None else 0.0,
    }
    if geometry.patch is not None:
        p = geometry.patch
        out["patch_volume_exact"] = p.volume(geometry.inner_radius)
        out["patch_volume_flat"] = math.pi * p.r_min * p.r_max * p.thickness
    return out


def write_paraview(geometry: ColonGeometry, out: str | Path, theta: float | None = None) -> Path:
    """Write mesh + tags (XDMF), fibres (VTX or XDMF) and the .msh/.json pair into ``out``; returns ``out``."""
    out = Path(out)
    mesh = geometry.mesh
    comm = mesh.comm
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(geometry.msh_path, out / "colon.msh")
        params = json.loads(geometry.msh_path.with_suffix(".json").read_text())
        (out / "colon.json").write_text(json.dumps(params, indent=1))
    comm.barrier()
    mesh.topology.create_connectivity(2, 3)
    geometry.cell_tags.name = "cell_tags"
    geometry.facet_tags.name = "facet_tags"
    with dolfinx.io.XDMFFile(comm, out / "mesh.xdmf", "w") as f:
        f.write_mesh(mesh)
        f.write_meshtags(geometry.cell_tags, mesh.geometry)
        f.write_meshtags(geometry.facet_tags, mesh.geometry)
    fibres = compute_fibres(geometry, theta)
    fields = [fibres.n_l, fibres.n_c, fibres.n_r, fibres.n_d1, fibres.n_d2]
    if dolfinx.common.has_adios2:
        with dolfinx.io.VTXWriter(comm, out / "fibres.bp", fields, engine="BP4") as vtx:
            vtx.write(0.0)
    else:
        with dolfinx.io.XDMFFile(comm, out / "fibres.xdmf", "w") as f:
            f.write_mesh(mesh)
            for u in fields:
                f.write_function(u, 0.0)
    return out


def export_mesh(preset: str = "default", patch: PatchSpec | None = PatchSpec(), out: str | Path = "out/mesh",
                cache_dir: str | Path | None = None) -> dict[str, Any]:
    """Build (or load) a preset, write it for ParaView into ``out``, print the one-line summary; returns it."""
    from colontwin.geometry_layered import build_mesh_preset

    geometry = build_mesh_preset(preset, patch=patch, cache_dir=cache_dir)
    out = write_paraview(geometry, out)
    s = summary(geometry)
    if geometry.mesh.comm.rank == 0:
        line = (f"colontwin mesh: preset={preset} cells={s['cells']} vertices={s['vertices']} "
                f"patch_cells={s['patch_cells']} patch_volume={s['patch_volume']:.4f} cm^3")
        if patch is not None:
            line += (f" (exact {s['patch_volume_exact']:.4f}, pi r_min r_max h = {s['patch_volume_flat']:.4f})"
                     f" r_max={patch.r_max:g} cm")
        print(f"{line} -> {out}", flush=True)
    return s


def mesh_command(args) -> int:
    """CLI entry (exit code 0): ``args.quick`` (bool), ``args.preset`` (str | None, default ``default``),
    ``args.out`` (str), ``args.r_max`` (float | None: patch axial semi-axis, cm, default 3), ``args.no_patch``."""
    preset = "quick" if getattr(args, "quick", False) else (getattr(args, "preset", None) or "default")
    if getattr(args, "no_patch", False):
        patch = None
    elif getattr(args, "r_max", None) is not None:
        patch = PatchSpec(r_max=float(args.r_max))
    else:
        patch = PatchSpec()
    export_mesh(preset, patch, args.out)
    return 0
