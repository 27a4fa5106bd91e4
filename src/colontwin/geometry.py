"""Idealised transverse colon: a hollow cylinder with a bio-printed patch on its inner wall (Section 4.1, Fig. 3).

The tube axis is z (proximal end z = 0, distal end z = L), centred on x = y = 0; lengths in cm. The wall occupies
r_i <= r <= r_o = r_i + wall_thickness. The optional patch, an ellipse on the inner wall, its exact volume and its
outline are :mod:`colontwin.geometry_patch` (``PatchSpec`` is importable from here too).

The mesh is built with gmsh (OpenCASCADE): the patch is a conforming sub-volume (boolean fragment), a Distance +
Threshold size field refines the patch and a margin around it while the global size stays ``mesh_size``. Meshing
is single-threaded with a fixed seed and fixed algorithms, and every mesh, fresh or cached, is read back from the
same ``.msh`` file, so equal parameters give equal meshes and node orders in every process.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

import dolfinx
import dolfinx.io.gmsh
import gmsh
import numpy as np
from mpi4py import MPI

from colontwin import paths
from colontwin.geometry_patch import PatchSpec, _patch_outline, _positive

TAGS = {"tissue": 1, "patch": 2, "inner": 11, "outer": 12, "proximal": 13, "distal": 14, "mirror": 15}

log = logging.getLogger(__name__)

#: Bumped whenever the construction changes, so cached meshes of older code are not reused.
GEOMETRY_VERSION = 1

#: Presets: global mesh size (cm) and geometry order; the patch size follows the rule of ``build_colon``.
#: Curved (order-2) cells: same dofs and solve cost, ~13x smaller inflation error on quick (docs/benchmarks.md).
PRESETS: dict[str, dict[str, float]] = {
    "quick": {"mesh_size": 1.0, "geometry_order": 2},
    "default": {"mesh_size": 0.5, "geometry_order": 2},
    "fine": {"mesh_size": 0.25, "geometry_order": 2},
}

@dataclass
class ColonGeometry:
    """A meshed colon segment and the parameters it was built from (lengths cm)."""

    mesh: dolfinx.mesh.Mesh
    cell_tags: dolfinx.mesh.MeshTags
    facet_tags: dolfinx.mesh.MeshTags
    length: float
    inner_radius: float
    wall_thickness: float
    mesh_size: float
    patch: PatchSpec | None
    msh_path: Path
    patch_mesh_size: float | None = None
    refine_margin: float | None = None
    geometry_order: int = 1

    @property
    def outer_radius(self) -> float:
        return self.inner_radius + self.wall_thickness


# --- parameters, validation, cache key ------------------------------------------------------------------------


def _parameters(length, inner_radius, wall_thickness, mesh_size, patch, patch_mesh_size, refine_margin,
                geometry_order=1) -> dict:
    """Validate and canonicalise; returns the JSON-able dict that keys the cache."""
    if geometry_order not in (1, 2) or isinstance(geometry_order, bool):
        raise ValueError(f"parameter 'geometry_order' must be 1 (straight cells) or 2 (curved), got {geometry_order!r}")
    L = _positive("length", length)
    ri = _positive("inner_radius", inner_radius)
    w = _positive("wall_thickness", wall_thickness)
    ms = _positive("mesh_size", mesh_size)
    patch = PatchSpec.coerce(patch)
    params: dict[str, Any] = {
        "length": L, "inner_radius": ri, "wall_thickness": w, "mesh_size": ms, "patch": None,
        "patch_mesh_size": None, "refine_margin": None, "geometry_order": int(geometry_order),
    }
    if patch is not None:
        if patch.thickness > w:
            raise ValueError(f"parameter 'thickness' (patch, {patch.thickness} cm) exceeds the wall thickness {w} cm")
        if 2.0 * patch.r_min >= 2.0 * math.pi * ri:
            raise ValueError(f"parameter 'r_min' (patch, {patch.r_min} cm): the patch width 2 r_min must be below "
                             f"the inner circumference 2 pi r_i = {2 * math.pi * ri:.4g} cm")
        if patch.center_z - patch.r_max <= 0.0 or patch.center_z + patch.r_max >= L:
            raise ValueError(f"parameter 'center_z' (patch, {patch.center_z} cm): the patch "
                             f"[{patch.center_z - patch.r_max}, {patch.center_z + patch.r_max}] must lie strictly "
                             f"inside the tube (0, {L})")
        hp = min(ms / 2.0, patch.thickness) if patch_mesh_size is None else _positive("patch_mesh_size",
                                                                                    patch_mesh_size)
        margin = 0.5 if refine_margin is None else float(refine_margin)
        if not math.isfinite(margin) or margin < 0.0:
            raise ValueError(f"parameter 'refine_margin' must be >= 0 cm, got {refine_margin!r}")
        params.update(patch=dataclasses.asdict(patch), patch_mesh_size=min(hp, ms), refine_margin=margin)
    return params


def _cache_key(params: dict) -> str:
    payload = dict(params, geometry_version=GEOMETRY_VERSION, gmsh=gmsh.__version__)
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:20]


def default_cache_dir() -> Path:
    """``$COLONTWIN_CACHE/meshes`` (default ``~/.cache/colontwin/meshes``, :mod:`colontwin.paths`)."""
    return paths.cache_dir("meshes")


# --- gmsh construction ------------------------------------------------------------------------------------------


def _classify_surface(tag: int, L: float, ri: float, ro: float) -> int | None:
    """Facet tag of a boundary surface from points of its underlying (untrimmed) surface."""
    (u0, v0), (u1, v1) = np.asarray(gmsh.model.getParametrizationBounds(2, tag)).T
    uv = [(u0 + (u1 - u0) * a, v0 + (v1 - v0) * b) for a in (0.2, 0.5, 0.8) for b in (0.2, 0.5, 0.8)]
    p = np.asarray(gmsh.model.getValue(2, tag, np.ravel(uv))).reshape(-1, 3)
    r = np.hypot(p[:, 0], p[:, 1])
    tol = 1e-7 * max(L, ro)
    if np.all(np.abs(p[:, 2]) < tol):
        return TAGS["proximal"]
    if np.all(np.abs(p[:, 2] - L) < tol):
        return TAGS["distal"]
    if np.all(np.abs(r - ri) < tol):
        return TAGS["inner"]
    if np.all(np.abs(r - ro) < tol):
        return TAGS["outer"]
    return None


def _build_model(params: dict) -> None:
    """Create, tag and mesh the colon in the current gmsh model."""
    occ = gmsh.model.occ
    L, ri, w, ms = params["length"], params["inner_radius"], params["wall_thickness"], params["mesh_size"]
    ro = ri + w
    patch = PatchSpec(**params["patch"]) if params["patch"] else None
    # Seams of the OCC cylinders go opposite the patch so no seam edge cuts it.
    seam = math.pi + (math.radians(patch.center_angle) if patch else 0.0)

    tube, _ = occ.cut([(3, occ.addCylinder(0, 0, 0, 0, 0, L, ro))], [(3, occ.addCylinder(0, 0, 0, 0, 0, L, ri))])
    occ.rotate(tube, 0, 0, 0, 0, 0, 1, seam)
    patch_vols: list[tuple[int, int]] = []
    if patch is not None:
        h, zc = patch.thickness, patch.center_z
        z0, dz = zc - patch.r_max - 1.0, 2.0 * patch.r_max + 2.0
        shell, _ = occ.cut([(3, occ.addCylinder(0, 0, z0, 0, 0, dz, ri + h))],
                           [(3, occ.addCylinder(0, 0, z0, 0, 0, dz, ri))])
        occ.rotate(shell, 0, 0, 0, 0, 0, 1, seam)
        wires = [_patch_outline(occ, patch, ri, R) for R in (0.5 * ri, ri + h + 0.5 * w)]
        lateral = occ.addThruSections(wires, makeSolid=False, makeRuled=True)
        pieces, _ = occ.fragment(shell, lateral)
        occ.synchronize()
        a = math.radians(patch.center_angle)
        centre = [(ri + 0.5 * h) * math.cos(a), (ri + 0.5 * h) * math.sin(a), zc]
        inside = [e for e in pieces if e[0] == 3 and gmsh.model.isInside(3, e[1], centre)]
        if len(inside) != 1:
            raise RuntimeError(f"patch construction failed: {len(inside)} pieces contain the patch centre")
        occ.remove([e for e in pieces if e != inside[0]], recursive=True)
        _, out_map = occ.fragment(tube, inside)
        patch_vols = out_map[1]
        tissue_vols = [e for e in out_map[0] if e not in patch_vols]
    else:
        tissue_vols = tube
    occ.synchronize()
    # Drop free entities (B-spline control points, leftovers) so every node belongs to a cell.
    level = tissue_vols + patch_vols
    closure = set(level)
    for _ in range(3):  # surfaces, curves, points
        level = list(dict.fromkeys(gmsh.model.getBoundary(level, combined=False, oriented=False)))
        closure |= set(level)
    free = [e for dim in (0, 1, 2) for e in gmsh.model.getEntities(dim) if e not in closure]
    if free:
        occ.remove(free)
        occ.synchronize()

    gmsh.model.addPhysicalGroup(3, [e[1] for e in tissue_vols], TAGS["tissue"], "tissue")
    if patch_vols:
        gmsh.model.addPhysicalGroup(3, [e[1] for e in patch_vols], TAGS["patch"], "patch")
    groups: dict[int, list[int]] = {TAGS[k]: [] for k in ("inner", "outer", "proximal", "distal")}
    for _, s in gmsh.model.getBoundary(tissue_vols + patch_vols, combined=True, oriented=False):
        t = _classify_surface(s, L, ri, ro)
        if t is None:
            raise RuntimeError(f"unclassified boundary surface {s}")
        groups[t].append(s)
    names = {v: k for k, v in TAGS.items()}
    for t, surfaces in groups.items():
        gmsh.model.addPhysicalGroup(2, sorted(surfaces), t, names[t])

    if patch_vols:
        hp, margin = params["patch_mesh_size"], params["refine_margin"]
        fields = gmsh.model.mesh.field
        dist = fields.add("Distance")
        psurf = gmsh.model.getBoundary(patch_vols, combined=True, oriented=False)
        fields.setNumbers(dist, "SurfacesList", sorted(e[1] for e in psurf))
        fields.setNumber(dist, "Sampling", 100)
        thr = fields.add("Threshold")
        fields.setNumber(thr, "InField", dist)
        fields.setNumber(thr, "SizeMin", hp)
        fields.setNumber(thr, "SizeMax", ms)
        fields.setNumber(thr, "DistMin", margin)
        fields.setNumber(thr, "DistMax", margin + 2.0 * ms)
        fields.setAsBackgroundMesh(thr)
    for name, value in {
        "Mesh.MeshSizeFromPoints": 0, "Mesh.MeshSizeFromCurvature": 0, "Mesh.MeshSizeExtendFromBoundary": 0,
        "Mesh.MeshSizeMax": ms, "Mesh.MeshSizeMin": 0.0, "Mesh.Algorithm": 6, "Mesh.Algorithm3D": 1,
        "Mesh.RandomSeed": 1, "Mesh.Optimize": 1, "Mesh.OptimizeNetgen": 1, "Mesh.ElementOrder": params["geometry_order"],
        "Mesh.SecondOrderLinear": 0, "Mesh.HighOrderOptimize": 0, "Mesh.SaveAll": 0, "Mesh.Binary": 1,
    }.items():
        gmsh.option.setNumber(name, value)
    gmsh.model.mesh.generate(3)
    if params["geometry_order"] > 1:
        _check_jacobians()


def _check_jacobians() -> None:
    """Curved cells: every tetrahedron must keep a positive Jacobian (a mid-edge node moved onto the cylinder can
    fold a thin cell); raise rather than hand a folded mesh to the solvers."""
    types, tags, _ = gmsh.model.mesh.getElements(3)
    for tags_t in tags:
        q = np.asarray(gmsh.model.mesh.getElementQualities(tags_t, "minSJ"))
        if q.size and q.min() <= 0.0:
            raise RuntimeError(f"{int(np.sum(q <= 0))} curved cells have a non-positive Jacobian; use geometry_order"
                               " 1 or a smaller mesh_size")


class _GmshSession:
    """gmsh.initialize/finalize around a block, quiet and single-threaded; reuses a session someone else opened."""

    def __enter__(self):
        self.owner = not gmsh.isInitialized()
        if self.owner:
            gmsh.initialize(interruptible=False)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        self.previous = gmsh.model.getCurrent() if not self.owner else None
        gmsh.model.add(f"colontwin-{os.getpid()}-{id(self)}")
        return self

    def __exit__(self, *exc):
        try:
            gmsh.model.remove()
            if self.previous:
                gmsh.model.setCurrent(self.previous)
        finally:
            if self.owner:
                gmsh.finalize()
        return False


def _write_mesh(params: dict, msh_path: Path, build=None) -> None:
    """Mesh with ``build(params)`` (default: the tetrahedral colon), write ``msh_path`` and its JSON atomically."""
    msh_path.parent.mkdir(parents=True, exist_ok=True)
    with _GmshSession():
        (build or _build_model)(params)
        fd, tmp = tempfile.mkstemp(suffix=".msh", dir=msh_path.parent)
        os.close(fd)
        try:
            gmsh.write(tmp)
            os.chmod(tmp, 0o644)
            os.replace(tmp, msh_path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    fd, tmp = tempfile.mkstemp(suffix=".json", dir=msh_path.parent)
    with os.fdopen(fd, "w") as f:
        json.dump(dict(params, geometry_version=GEOMETRY_VERSION, gmsh=gmsh.__version__), f, indent=1)
    os.chmod(tmp, 0o644)
    os.replace(tmp, msh_path.with_suffix(".json"))


def _read_mesh(msh_path: Path, comm: MPI.Comm) -> dolfinx.io.gmsh.MeshData:
    if comm.rank == 0:
        with _GmshSession():
            gmsh.merge(str(msh_path))
            return dolfinx.io.gmsh.model_to_mesh(gmsh.model, comm, 0, gdim=3)
    return dolfinx.io.gmsh.model_to_mesh(None, comm, 0, gdim=3)


# --- public API -------------------------------------------------------------------------------------------------


def load_colon(msh_path: str | Path, comm: MPI.Comm = MPI.COMM_WORLD) -> ColonGeometry:
    """Read a mesh written by ``build_colon`` (the parameters are read from the JSON beside the ``.msh``)."""
    msh_path = Path(msh_path)
    params = json.loads(msh_path.with_suffix(".json").read_text())
    data = _read_mesh(msh_path, comm)
    patch = PatchSpec(**params["patch"]) if params["patch"] else None
    return ColonGeometry(
        mesh=data.mesh, cell_tags=data.cell_tags, facet_tags=data.facet_tags, length=params["length"],
        inner_radius=params["inner_radius"], wall_thickness=params["wall_thickness"], mesh_size=params["mesh_size"],
        patch=patch, msh_path=msh_path, patch_mesh_size=params["patch_mesh_size"],
        refine_margin=params["refine_margin"], geometry_order=int(params.get("geometry_order", 1)))


def build_colon(length: float = 50.0, inner_radius: float = 2.5, wall_thickness: float = 0.5,
                mesh_size: float = 1.0, patch: PatchSpec | Mapping[str, Any] | None = None,
                comm: MPI.Comm = MPI.COMM_WORLD, cache_dir: str | Path | None = None, *,
                patch_mesh_size: float | None = None, refine_margin: float | None = None,
                geometry_order: int = 1) -> ColonGeometry:
    """Mesh the colon segment (cm), or read it from the on-disk cache when these parameters were meshed before.

    ``patch``: PatchSpec, a mapping of its fields, or None (no patch). ``patch_mesh_size`` (cm, default
    min(mesh_size / 2, patch thickness)) is the size inside the patch and within ``refine_margin`` (cm, default
    0.5) of its boundary; the size grows linearly to ``mesh_size`` over a further 2 mesh_size.
    ``geometry_order`` 2 gives curved (10-node) tetrahedra whose mid-edge nodes lie on the cylinders and the patch
    surface, so the lumen is not faceted; P1 fields still live on the vertices. The cache key
    hashes all of these plus the gmsh version and ``GEOMETRY_VERSION``; ``cache_dir`` defaults to
    ``default_cache_dir()``. Invalid input raises ValueError naming the parameter.
    """
    params = _parameters(length, inner_radius, wall_thickness, mesh_size, patch, patch_mesh_size, refine_margin,
                         geometry_order)
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    msh_path = root / f"colon-{_cache_key(params)}.msh"
    error = None
    if comm.rank == 0 and not (msh_path.exists() and msh_path.with_suffix(".json").exists()):
        log.info("meshing the colon (%s) into %s", ", ".join(f"{k}={v}" for k, v in params.items()
                                                              if not isinstance(v, dict)), msh_path)
        try:
            _write_mesh(params, msh_path)
        except Exception as e:  # re-raised on every rank
            error = e
    error = comm.bcast(error, root=0)
    if error is not None:
        raise error
    return load_colon(msh_path, comm)


def build_preset(name: str, patch: PatchSpec | Mapping[str, Any] | None = PatchSpec(),
                 comm: MPI.Comm = MPI.COMM_WORLD, cache_dir: str | Path | None = None) -> ColonGeometry:
    """The paper's tube (L = 50, r_i = 2.5, wall 0.5 cm) at a preset resolution: ``quick``, ``default``, ``fine``.

    ``patch`` defaults to the paper's r_min = 2, r_max = 3 cm patch at z = 25 cm; None gives the healthy tube."""
    if name not in PRESETS:
        raise ValueError(f"parameter 'name': unknown geometry preset {name!r}; known: {sorted(PRESETS)}")
    return build_colon(patch=patch, comm=comm, cache_dir=cache_dir, **PRESETS[name])


def patch_cells(geometry: ColonGeometry) -> np.ndarray:
    """Local indices (int32) of the cells tagged ``patch``; empty when there is no patch."""
    return geometry.cell_tags.find(TAGS["patch"]).astype(np.int32)


def input_node_order(V: dolfinx.fem.FunctionSpace) -> np.ndarray:
    """For a (scalar or blocked vector) P1 space: ``perm[dof] = input node index`` for every local dof (owned then
    ghost) node. On a linear mesh the input index is the gmsh node tag minus one; on a curved mesh only the cell
    vertices carry P1 dofs, and their input index is the rank of their tag among the vertex tags of the whole mesh
    (the mid-edge nodes are skipped, the gmsh order kept). On K MPI ranks the index is global (the vertex tags of
    all ranks are gathered: collective), so the owned dofs of all ranks together map one-to-one onto 0..N-1 and a
    ghost gets its owner's index. A nodal field ``f_in`` given in the mesh's input order is loaded with
    ``u.x.array.reshape(-1, bs)[:] = f_in[perm]`` and read back with ``f_in[perm] = ...``."""
    mesh = V.mesh
    if V.element.basix_element.degree != 1:
        raise ValueError("parameter 'V' must be a P1 space")
    tdim = mesh.topology.dim
    num_cells = mesh.topology.index_map(tdim).size_local + mesh.topology.index_map(tdim).num_ghosts
    dofs = V.dofmap.list[:num_cells]
    # Lagrange geometry dofs list the cell's vertices first, in the same reference order as the P1 dofs
    nodes = mesh.geometry.dofmaps[0][:num_cells, : dofs.shape[1]]
    imap = V.dofmap.index_map
    perm = np.full(imap.size_local + imap.num_ghosts, -1, dtype=np.int64)
    perm[dofs.ravel()] = np.asarray(mesh.geometry.input_global_indices, dtype=np.int64)[nodes.ravel()]
    if mesh.geometry.cmaps[0].degree > 1:
        owned = perm[: imap.size_local]
        tags = np.unique(np.concatenate(mesh.comm.allgather(owned)) if mesh.comm.size > 1 else owned)
        perm = np.searchsorted(tags, perm).astype(np.int64)
    return perm
