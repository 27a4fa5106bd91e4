"""The unrolled inner surface of the layered wall, meshed in 2-D (:mod:`colontwin.geometry_layered` extrudes it).

The plane (s, z), s = r_i phi the arc length at r_i, is meshed as the periodic rectangle [s_c - pi r_i, s_c + pi r_i]
x [0, L] with the patch's exact ellipse embedded (s_c = r_i theta_p, the patch centre's angle), in quadrangle9 or
triangle6 cells, graded by the distance to the patch. With ``mirror`` (the half tube of the mirror symmetry through
the plane that holds the axis and the patch centre, docs/model/mechanics.md) it is the half [s_c, s_c + pi r_i]
x [0, L], not periodic, with the half ellipse, and its two straight sides (the cut faces phi = theta_p and theta_p +
pi) are returned as the 3-node lines under ``ends['mirror']``. Lengths in cm.
"""

from __future__ import annotations

import math

import gmsh
import numpy as np

from colontwin.geometry import PatchSpec

__all__ = ["surface_mesh"]


def surface_mesh(params: dict) -> dict:
    """The 2-D quadrangle9 mesh of the unrolled inner surface: node (s, z) by tag (periodic copies merged), the
    quadrangles (gmsh node tags), whether each lies in the patch, and the 3-node lines of z = 0 and z = L (and of
    the cut faces, ``params['mirror']``)."""
    occ = gmsh.model.occ
    L, ri, ms, a = params["length"], params["inner_radius"], params["mesh_size"], params["aspect"]
    patch = PatchSpec(**params["patch"]) if params["patch"] else None
    hexes = params["cell"] == "hexahedron"
    s_c = ri * math.radians(patch.center_angle) if patch else 0.0
    mirror = bool(params.get("mirror", False))
    width = 2.0 * math.pi * ri / a  # the scaled plane: sigma = s / aspect
    sig0 = s_c / a - (0.0 if mirror else 0.5 * width)
    span = 0.5 * width if mirror else width  # the meshed rectangle's width
    rect = occ.addRectangle(sig0, 0.0, 0.0, span, L)
    disk = None
    if patch is not None:
        rx, ry = patch.r_min / a, patch.r_max
        disk = occ.addDisk(s_c / a, patch.center_z, 0.0, max(rx, ry), min(rx, ry))
        if ry > rx:
            occ.rotate([(2, disk)], s_c / a, patch.center_z, 0.0, 0.0, 0.0, 1.0, math.pi / 2)
        tool = [(2, disk)]
        if mirror:  # the half ellipse on the meshed side
            tool, _ = occ.intersect(tool, [(2, occ.addRectangle(sig0, 0.0, 0.0, span, L))])
        out, out_map = occ.fragment([(2, rect)], tool)
        occ.synchronize()
        patch_surfaces = {t for _, t in out_map[1]}
    else:
        occ.synchronize()
        patch_surfaces = set()
    tol = 1e-7 * max(L, width)

    def curves_at(x=None, y=None):
        found = []
        for _, c in gmsh.model.getEntities(1):
            x0, y0, _, x1, y1, _ = gmsh.model.getBoundingBox(1, c)
            if x is not None and abs(x0 - x) < tol and abs(x1 - x) < tol:
                found.append(c)
            if y is not None and abs(y0 - y) < tol and abs(y1 - y) < tol:
                found.append(c)
        return found

    left, right = curves_at(x=sig0), curves_at(x=sig0 + span)
    if mirror:
        cut, right = left + right, []  # the cut faces: no seam
    else:
        if len(left) != 1 or len(right) != 1:
            raise RuntimeError("layered mesh: the seam of the unrolled surface is not one curve on each side")
        translation = [1, 0, 0, width, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
        gmsh.model.mesh.setPeriodic(1, right, left, translation)
    fields = gmsh.model.mesh.field
    if patch is not None:
        hp, margin = params["patch_mesh_size"], params["refine_margin"]
        ellipse = [c for _, c in gmsh.model.getBoundary([(2, t) for t in patch_surfaces], oriented=False)]
        dist = fields.add("Distance")
        fields.setNumbers(dist, "CurvesList", ellipse)
        fields.setNumber(dist, "Sampling", 400)
        thr = fields.add("Threshold")  # the rule of the tetrahedral mesh (colontwin.geometry)
        for key, value in {"InField": dist, "SizeMin": hp, "SizeMax": ms, "DistMin": margin,
                           "DistMax": margin + 2.0 * ms}.items():
            fields.setNumber(thr, key, value)
        const = fields.add("MathEval")
        fields.setString(const, "F", repr(hp))
        inside = fields.add("Restrict")
        fields.setNumber(inside, "InField", const)
        fields.setNumbers(inside, "SurfacesList", sorted(patch_surfaces))
        both = fields.add("Min")
        fields.setNumbers(both, "FieldsList", [thr, inside])
        fields.setAsBackgroundMesh(both)
    for name, value in {
        "Mesh.MeshSizeFromPoints": 0, "Mesh.MeshSizeFromCurvature": 0, "Mesh.MeshSizeExtendFromBoundary": 0,
        "Mesh.MeshSizeMax": ms, "Mesh.MeshSizeMin": 0.0, "Mesh.Algorithm": 8 if hexes else 6,
        "Mesh.RecombineAll": int(hexes),
        "Mesh.RecombinationAlgorithm": 3, "Mesh.RandomSeed": 1, "Mesh.ElementOrder": 2, "Mesh.SecondOrderLinear": 0,
        "Mesh.HighOrderOptimize": 2, "Mesh.SaveAll": 0,
    }.items():
        gmsh.option.setNumber(name, value)
    gmsh.model.mesh.generate(2)

    tags, coords, _ = gmsh.model.mesh.getNodes()
    xy = {int(t): (a * c[0], c[1]) for t, c in zip(tags, np.asarray(coords).reshape(-1, 3))}
    master = {}
    for c in right:
        _, slaves, masters, _ = gmsh.model.mesh.getPeriodicNodes(1, c, includeHighOrderNodes=True)
        master.update({int(s): int(m) for s, m in zip(slaves, masters)})
    quads, in_patch = [], []
    for _, surf in gmsh.model.getEntities(2):
        types, _, nodes = gmsh.model.mesh.getElements(2, surf)
        for t, n in zip(types, nodes):
            if t != (10 if hexes else 9):
                raise RuntimeError(f"layered mesh: the surface mesh has elements of gmsh type {t}, not "
                                   f"{'quadrangle9 (full-quad recombination failed)' if hexes else 'triangle6'}")
            q = np.asarray(n, dtype=np.int64).reshape(-1, 9 if hexes else 6)
            quads.append(q)
            in_patch.append(np.full(q.shape[0], surf in patch_surfaces))
    quads, in_patch = np.concatenate(quads), np.concatenate(in_patch)
    ends = {}
    sides = [("proximal", curves_at(y=0.0)), ("distal", curves_at(y=L))] + ([("mirror", cut)] if mirror else [])
    for key, curves in sides:
        lines = []
        for c in curves:
            types, _, nodes = gmsh.model.mesh.getElements(1, c)
            lines += [np.asarray(n, dtype=np.int64).reshape(-1, 3) for t, n in zip(types, nodes) if t == 8]
        ends[key] = np.concatenate(lines)
    remap = np.vectorize(lambda t: master.get(int(t), int(t)), otypes=[np.int64])
    if not hexes:  # tetrahedra may have either orientation
        return {"xy": xy, "quads": quads, "quads_merged": remap(quads), "in_patch": in_patch,
                "ends": {k: remap(v) for k, v in ends.items()}}
    # orientation: counter-clockwise quadrangles in (s, z) give right-handed (s, z, r) hexahedra
    p = np.array([xy[int(t)] for t in quads[:, :3].ravel()]).reshape(-1, 3, 2)
    p[..., 0] = np.where(p[..., 0] - p[:, :1, 0] > 0.5 * a * width, p[..., 0] - a * width, p[..., 0])
    p[..., 0] = np.where(p[..., 0] - p[:, :1, 0] < -0.5 * a * width, p[..., 0] + a * width, p[..., 0])
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 1]
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    flip = cross < 0
    quads[flip] = quads[flip][:, [0, 3, 2, 1, 7, 6, 5, 4, 8]]
    return {"xy": xy, "quads": quads, "quads_merged": remap(quads), "in_patch": in_patch,
            "ends": {k: remap(v) for k, v in ends.items()}}
