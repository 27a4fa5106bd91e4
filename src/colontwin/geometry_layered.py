"""The colon wall layered through its thickness: curved 27-node hexahedra (Q2 geometry), n_r cells through the wall.

The inner surface is meshed once in 2-D, in the unrolled plane (s, z) with s = r_i phi the arc length at r_i, where
the patch outline of :mod:`colontwin.geometry` is an exact ellipse (semi-axes r_min along s, r_max along z): gmsh
meshes the periodic rectangle [s_c - pi r_i, s_c + pi r_i] x [0, L] with that ellipse embedded, in quadrangles
(Frontal-Delaunay for quads + Blossom full-quad recombination) of second order (9 nodes; the ellipse's mid-edge nodes
lie on the ellipse), graded by the distance to the patch as the tetrahedral mesh is (``patch_mesh_size`` inside
and within ``refine_margin`` of the patch, growing linearly to ``mesh_size`` over 2 mesh_size). The quadrangles are
then extruded radially through the wall in ``n_r`` layers with a layer interface at the patch's deep face
r_i + h, and every node (s, z, r) of the extrusion is placed by the exact map

    x = r cos(s / r_i), y = r sin(s / r_i), z,

so the cylinders and the patch's radially ruled lateral face are those of the tetrahedral mesh, up to the Q2
interpolation of this map. ``aspect`` stretches the cells circumferentially (the 2-D mesh is made isotropic in
(s / aspect, z)): the healthy tube's fields vary along z, not around it.

The mesh is a discrete gmsh model (hexahedron27 cells, quadrangle9 facets) written to a ``.msh`` file, cached and
read back like :func:`colontwin.geometry.build_colon`'s (the same tags, cache directory, ``load_colon`` and node
order), so fibres, mechanics, sensors and the EP transfers take it unchanged. Lengths in cm.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any, Mapping

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

import gmsh
import numpy as np
from mpi4py import MPI

from colontwin import geometry as _g
from colontwin.geometry import TAGS, ColonGeometry, PatchSpec
from colontwin.geometry_surface import surface_mesh

log = logging.getLogger(__name__)

#: Bumped whenever the layered construction changes (part of the cache key with geometry.GEOMETRY_VERSION).
LAYERED_VERSION = 2

#: Layered presets of the paper's tube: axial size (cm), cells through the wall, circumferential aspect, cell kind
#: (tetrahedra: 1.7x cheaper per warm solve than Q2 hexahedra at the same sizes), and the tetrahedral preset the EP
#: runs on when the scene says ``[ep] mesh_preset = 'same'``. Measured in docs/benchmarks/mechanics_layered.md:
#: neither is within 5 % of the converged section in the Lame reading (the axial resolution is what limits them).
LAYERED_PRESETS: dict[str, dict[str, Any]] = {
    "layered_quick": {"mesh_size": 0.5, "n_r": 2, "aspect": 2.0, "cell": "tetrahedron", "ep": "quick"},
    "layered": {"mesh_size": 0.25, "n_r": 2, "aspect": 4.0, "cell": "tetrahedron", "ep": "default"},
}

#: Cell kinds: Q2 hexahedra (quadrangles extruded) or P2 tetrahedra (triangles extruded to prisms, 3 tetrahedra each)
CELLS = ("hexahedron", "tetrahedron")

# gmsh tetrahedron10 / triangle6 edges (vertex pairs) after the vertices
_TET10 = [(0, 1), (1, 2), (0, 2), (0, 3), (2, 3), (1, 3)]
_TRI6 = [(0, 1), (1, 2), (0, 2)]

# gmsh hexahedron27 nodes as (quadrangle9 node, radial level 0/1/2 of the layer): vertices 0-7, edges (0,1) (0,3)
# (0,4) (1,2) (1,5) (2,3) (2,6) (3,7) (4,5) (4,7) (5,6) (6,7), faces (0,1,2,3) (0,1,4,5) (0,3,4,7) (1,2,5,6)
# (2,3,6,7) (4,5,6,7), centre; quadrangle9: vertices 0-3, edges (0,1) (1,2) (2,3) (3,0), centre
_HEX27 = [(0, 0), (1, 0), (2, 0), (3, 0), (0, 2), (1, 2), (2, 2), (3, 2),
          (4, 0), (7, 0), (0, 1), (5, 0), (1, 1), (6, 0), (2, 1), (3, 1), (4, 2), (7, 2), (5, 2), (6, 2),
          (8, 0), (4, 1), (7, 1), (5, 1), (6, 1), (8, 2), (8, 1)]
# a lateral quadrangle9 facet from a 3-node boundary line (a, b, m) of the 2-D mesh: (line node, level)
_SIDE9 = [(0, 0), (1, 0), (1, 2), (0, 2), (2, 0), (1, 1), (2, 2), (0, 1), (2, 1)]


def layer_radii(inner_radius: float, wall_thickness: float, n_r: int, patch_thickness: float | None) -> np.ndarray:
    """The n_r + 1 layer interfaces (cm) from r_i to r_o: uniform, except that with a patch of thickness h < wall
    one interface is r_i + h and the layers are uniform within [r_i, r_i + h] (round(n_r h / w) of them, at least
    one) and within [r_i + h, r_o]."""
    ri, w, n = float(inner_radius), float(wall_thickness), int(n_r)
    if n < 1:
        raise ValueError(f"parameter 'n_r' must be a positive integer, got {n_r!r}")
    h = patch_thickness
    if h is None or h >= w:
        return ri + w * np.linspace(0.0, 1.0, n + 1)
    if n < 2:
        raise ValueError("parameter 'n_r' must be >= 2 with a patch thinner than the wall (a layer interface at "
                         "the patch's deep face)")
    n_in = min(max(1, round(n * h / w)), n - 1)
    return np.concatenate([ri + h * np.linspace(0.0, 1.0, n_in + 1), ri + h + (w - h) * np.linspace(0.0, 1.0,
                                                                                          n - n_in + 1)[1:]])


def _parameters(length, inner_radius, wall_thickness, mesh_size, patch, patch_mesh_size, refine_margin, n_r,
                aspect, cell="hexahedron", mirror=False) -> dict:
    params = _g._parameters(length, inner_radius, wall_thickness, mesh_size, patch, patch_mesh_size, refine_margin,
                            geometry_order=2)
    if isinstance(n_r, bool) or int(n_r) != n_r or n_r < 1:
        raise ValueError(f"parameter 'n_r' must be a positive integer, got {n_r!r}")
    aspect = _g._positive("aspect", aspect)
    h = params["patch"]["thickness"] if params["patch"] else None
    layer_radii(params["inner_radius"], params["wall_thickness"], int(n_r), h)  # validates n_r against the patch
    if cell not in CELLS:
        raise ValueError(f"parameter 'cell' must be one of {CELLS}, got {cell!r}")
    params.update(mesh_type="layered", n_r=int(n_r), aspect=aspect, cell=cell, layered_version=LAYERED_VERSION)
    if not isinstance(mirror, bool):
        raise ValueError(f"parameter 'mirror' must be True or False, got {mirror!r}")
    if mirror:  # only then a key: the full tubes' cache keys are unchanged
        params["mirror"] = True
    return params


def _extrude(params: dict, surface: dict) -> dict:
    """Hexahedron27 cells (node tags 1..N), their tags, the quadrangle9 facets by tag and the node coordinates."""
    ri, w = params["inner_radius"], params["wall_thickness"]
    patch = params["patch"]
    radii = layer_radii(ri, w, params["n_r"], patch["thickness"] if patch else None)
    levels = np.empty(2 * radii.size - 1)  # the Q2 levels: interfaces and layer midpoints
    levels[0::2], levels[1::2] = radii, 0.5 * (radii[:-1] + radii[1:])
    n_levels = levels.size
    quads, merged = surface["quads"], surface["quads_merged"]
    uniq = np.unique(merged)
    index = {int(t): i for i, t in enumerate(uniq)}  # 2-D node -> column
    node_id = lambda cols, lev: cols * n_levels + lev + 1  # noqa: E731  (gmsh tags from 1)
    s_z = np.array([surface["xy"][int(t)] for t in uniq])
    S, Lv = np.meshgrid(s_z[:, 0], levels, indexing="ij")
    Z = np.repeat(s_z[:, 1], n_levels).reshape(-1, n_levels)
    x = np.stack([Lv * np.cos(S / ri), Lv * np.sin(S / ri), Z], axis=-1).reshape(-1, 3)
    cols = np.vectorize(index.get, otypes=[np.int64])(merged)
    qn, lev = np.array([q for q, _ in _HEX27]), np.array([l for _, l in _HEX27])
    hexes, cell_tag = [], []
    h_patch = patch["thickness"] if patch else 0.0
    for k in range(radii.size - 1):
        hexes.append(node_id(cols[:, qn], 2 * k + lev))
        in_p = surface["in_patch"] & (radii[k + 1] <= ri + h_patch + 1e-9 * w)
        cell_tag.append(np.where(in_p, TAGS["patch"], TAGS["tissue"]))
    facets = {"inner": node_id(cols, 0), "outer": node_id(cols, n_levels - 1)}
    sn, sl = np.array([q for q, _ in _SIDE9]), np.array([l for _, l in _SIDE9])
    for key, lines in surface["ends"].items():
        lcols = np.vectorize(index.get, otypes=[np.int64])(lines)
        facets[key] = np.concatenate([node_id(lcols[:, sn], 2 * k + sl) for k in range(radii.size - 1)])
    del quads
    return {"x": x, "hexes": np.concatenate(hexes), "cell_tag": np.concatenate(cell_tag), "facets": facets}


def _extrude_tets(params: dict, surface: dict) -> dict:
    """Tetrahedron10 cells: each triangle6 extruded through each layer to a prism, split into 3 tetrahedra by the
    rule that a quadrilateral face's diagonal starts at its lowest-numbered vertex (the same diagonal from both sides,
    so the split conforms); the mid-edge nodes are the (2-D node, level) nodes of the extrusion, like the
    hexahedra's."""
    ri, w = params["inner_radius"], params["wall_thickness"]
    patch = params["patch"]
    radii = layer_radii(ri, w, params["n_r"], patch["thickness"] if patch else None)
    levels = np.empty(2 * radii.size - 1)
    levels[0::2], levels[1::2] = radii, 0.5 * (radii[:-1] + radii[1:])
    n_levels = levels.size
    tris = surface["quads_merged"]
    uniq = np.unique(tris)
    col = np.vectorize({int(t): i for i, t in enumerate(uniq)}.get, otypes=[np.int64])
    tris, n_col = col(tris), uniq.size
    s_z = np.array([surface["xy"][int(t)] for t in uniq])
    S, Lv = np.meshgrid(s_z[:, 0], levels, indexing="ij")
    Z = np.repeat(s_z[:, 1], n_levels).reshape(-1, n_levels)
    x = np.stack([Lv * np.cos(S / ri), Lv * np.sin(S / ri), Z], axis=-1).reshape(-1, 3)
    # the 2-D mid-edge node of each triangle edge, keyed by its vertex pair
    pairs = np.concatenate([tris[:, list(e)] for e in _TRI6])
    keys = np.minimum(pairs[:, 0], pairs[:, 1]) * n_col + np.maximum(pairs[:, 0], pairs[:, 1])
    mids = np.concatenate([tris[:, 3 + k] for k in range(3)])
    keys, first = np.unique(keys, return_index=True)
    mids = mids[first]

    def node(n, lev):  # gmsh tag of the node (2-D column n, level lev)
        return n * n_levels + lev + 1

    def mid(n1, l1, n2, l2):  # the mid-edge node of the edge (n1, l1) - (n2, l2)
        k = np.searchsorted(keys, np.minimum(n1, n2) * n_col + np.maximum(n1, n2))
        return node(np.where(n1 == n2, n1, mids[np.minimum(k, keys.size - 1)]), (l1 + l2) // 2)

    def cells10(vn, vl, edges):  # vertices (n, level) -> the quadratic simplex's gmsh nodes
        return np.column_stack([node(vn[:, i], vl[:, i]) for i in range(vn.shape[1])] +
                               [mid(vn[:, i], vl[:, i], vn[:, j], vl[:, j]) for i, j in edges])

    a, b, c = np.sort(tris[:, :3], axis=1).T
    tets, cell_tag = [], []
    h_patch = patch["thickness"] if patch else 0.0
    for k in range(radii.size - 1):
        lo, hi = 2 * k, 2 * k + 2
        for vn, vl in (((a, b, c, c), (lo, lo, lo, hi)), ((a, b, b, c), (lo, lo, hi, hi)),
                       ((a, a, b, c), (lo, hi, hi, hi))):
            vn = np.column_stack(vn)
            tets.append(cells10(vn, np.broadcast_to(np.array(vl), vn.shape), _TET10))
            in_p = surface["in_patch"] & (radii[k + 1] <= ri + h_patch + 1e-9 * w)
            cell_tag.append(np.where(in_p, TAGS["patch"], TAGS["tissue"]))
    facets = {}
    for key, lev in (("inner", 0), ("outer", n_levels - 1)):
        facets[key] = cells10(tris[:, :3], np.full((tris.shape[0], 3), lev), _TRI6)
    for key, lines in surface["ends"].items():
        ln = col(lines)
        lo_n, hi_n = np.minimum(ln[:, 0], ln[:, 1]), np.maximum(ln[:, 0], ln[:, 1])
        parts = []
        for k in range(radii.size - 1):
            lo, hi = 2 * k, 2 * k + 2
            for vn, vl in (((lo_n, hi_n, hi_n), (lo, lo, hi)), ((lo_n, hi_n, lo_n), (lo, hi, hi))):
                vn = np.column_stack(vn)
                parts.append(cells10(vn, np.broadcast_to(np.array(vl), vn.shape), _TRI6))
        facets[key] = np.concatenate(parts)
    tets = np.concatenate(tets)
    v = x[tets[:, :4] - 1]
    flip = np.einsum("ij,ij->i", np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), v[:, 3] - v[:, 0]) < 0
    tets[flip] = tets[flip][:, [1, 0, 2, 3, 4, 6, 5, 9, 8, 7]]  # positively oriented (swap vertices 0 and 1)
    return {"x": x, "hexes": tets, "cell_tag": np.concatenate(cell_tag), "facets": facets, "types": (11, 9)}


def _write_model(mesh: dict) -> None:
    """The extruded mesh as a discrete gmsh model: one volume per cell tag, one surface per facet tag."""
    x, hexes, cell_tag = mesh["x"], mesh["hexes"], mesh["cell_tag"]
    cell_type, facet_type = mesh.get("types", (12, 10))  # gmsh hexahedron27 / quadrangle9 by default
    used = np.unique(hexes)
    gmsh.model.addDiscreteEntity(3, 1)
    gmsh.model.mesh.addNodes(3, 1, used, x[used - 1].ravel())
    next_tag = 1
    names = {v: k for k, v in TAGS.items()}
    for vol, tag in enumerate((TAGS["tissue"], TAGS["patch"]), start=1):
        cells = hexes[cell_tag == tag]
        if not cells.size:
            continue
        if vol != 1:
            gmsh.model.addDiscreteEntity(3, vol)
        gmsh.model.mesh.addElementsByType(vol, cell_type, np.arange(next_tag, next_tag + cells.shape[0]), cells.ravel())
        next_tag += cells.shape[0]
        gmsh.model.addPhysicalGroup(3, [vol], tag, names[tag])
    keys = ("inner", "outer", "proximal", "distal") + (("mirror",) if "mirror" in mesh["facets"] else ())
    for surf, key in enumerate(keys, start=1):
        f = mesh["facets"][key]
        gmsh.model.addDiscreteEntity(2, surf)
        gmsh.model.mesh.addElementsByType(surf, facet_type, np.arange(next_tag, next_tag + f.shape[0]), f.ravel())
        next_tag += f.shape[0]
        gmsh.model.addPhysicalGroup(2, [surf], TAGS[key], key)


def _build_model(params: dict) -> None:
    """Mesh the unrolled inner surface, extrude it and leave the hexahedral mesh as the current gmsh model."""
    surface = surface_mesh(params)
    gmsh.model.remove()
    gmsh.model.add(f"colontwin-layered-{os.getpid()}")
    _write_model((_extrude if params["cell"] == "hexahedron" else _extrude_tets)(params, surface))
    _g._check_jacobians()  # a quadratic cell folded by a strongly curved patch outline raises here
    gmsh.option.setNumber("Mesh.Binary", 1)


def build_layered(length: float = 50.0, inner_radius: float = 2.5, wall_thickness: float = 0.5,
                  mesh_size: float = 0.5, patch: PatchSpec | Mapping[str, Any] | None = None,
                  comm: MPI.Comm = MPI.COMM_WORLD, cache_dir: str | Path | None = None, *, n_r: int = 4,
                  aspect: float = 1.0, cell: str = "hexahedron", patch_mesh_size: float | None = None,
                  refine_margin: float | None = None, mirror: bool = False) -> ColonGeometry:
    """The colon segment (cm) as curved hexahedra, ``n_r`` layers through the wall (a layer interface at the
    patch's deep face), in-plane size ``mesh_size`` along z and ``aspect`` x mesh_size around (cm), refined to
    ``patch_mesh_size`` at the patch as in :func:`colontwin.geometry.build_colon`; cached like it (the key hashes
    every parameter, the gmsh version and both construction versions). ``mirror``: only the half tube
    theta_p <= phi <= theta_p + pi (theta_p the patch centre's angle, 0 without a patch), the cut faces tagged
    ``TAGS['mirror']`` (:mod:`colontwin.geometry_surface`). Invalid input raises ValueError naming the parameter."""
    params = _parameters(length, inner_radius, wall_thickness, mesh_size, patch, patch_mesh_size, refine_margin,
                         n_r, aspect, cell, mirror)
    root = Path(cache_dir) if cache_dir is not None else _g.default_cache_dir()
    msh_path = root / f"layered-{_g._cache_key(params)}.msh"
    error = None
    if comm.rank == 0 and not (msh_path.exists() and msh_path.with_suffix(".json").exists()):
        log.info("meshing the layered colon (mesh_size=%g, n_r=%d, aspect=%g) into %s", params["mesh_size"],
                 params["n_r"], params["aspect"], msh_path)
        try:
            _g._write_mesh(params, msh_path, _build_model)
        except Exception as e:  # re-raised on every rank
            error = e
    error = comm.bcast(error, root=0)
    if error is not None:
        raise error
    return _g.load_colon(msh_path, comm)


def build_layered_preset(name: str, patch: PatchSpec | Mapping[str, Any] | None = PatchSpec(),
                         comm: MPI.Comm = MPI.COMM_WORLD, cache_dir: str | Path | None = None) -> ColonGeometry:
    """The paper's tube at a layered preset (:data:`LAYERED_PRESETS`)."""
    spec = {k: v for k, v in LAYERED_PRESETS[name].items() if k != "ep"}
    return build_layered(patch=patch, comm=comm, cache_dir=cache_dir, **spec)


def build_mesh_preset(name: str, patch: PatchSpec | Mapping[str, Any] | None = PatchSpec(), **kw) -> ColonGeometry:
    """The mechanics mesh of a run's preset: layered (:data:`LAYERED_PRESETS`) or tetrahedral
    (:data:`colontwin.geometry.PRESETS`); ``kw``: ``comm``, ``cache_dir``."""
    if name in LAYERED_PRESETS:
        return build_layered_preset(name, patch=patch, **kw)
    return _g.build_preset(name, patch=patch, **kw)


def ep_preset_of(name: str) -> str | None:
    """The tetrahedral preset the EP runs on for the layered preset ``name`` (None: ``name`` is not layered)."""
    return LAYERED_PRESETS[name]["ep"] if name in LAYERED_PRESETS else None
