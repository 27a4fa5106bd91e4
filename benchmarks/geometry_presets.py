"""Geometry presets and fibre accuracy: counts, build/load times, patch volume, element quality, fibre L2 errors.

    .venv/bin/python benchmarks/geometry_presets.py [--skip-fine]

Builds every preset in a fresh temporary cache (so the gmsh time is measured), reloads it (cache hit), computes
the fibres, runs the fibre convergence study on a short straight tube and writes ``docs/benchmarks/geometry.md``
plus ``docs/figures/geometry_mesh.png``, ``geometry_fibres.png``, ``geometry_fibre_convergence.png``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import dolfinx_solver  # noqa: F401

import dolfinx
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import ufl  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from report import part_path, write_part  # noqa: E402

from colontwin import geometry as G  # noqa: E402
from colontwin.export import summary  # noqa: E402
from colontwin.fibres import compute_fibres  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIG = ROOT / "docs" / "figures"


def cell_stats(geom):
    x = geom.mesh.geometry.x[geom.mesh.geometry.dofmaps[0][:, :4]]
    edges = np.stack([np.linalg.norm(x[:, a] - x[:, b], axis=1) for a in range(4) for b in range(a)], axis=1)
    vol = np.abs(np.einsum("ij,ij->i", x[:, 1] - x[:, 0], np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]))) / 6
    q = 6 * math.sqrt(2) * vol / edges.max(axis=1) ** 3  # 1 for the regular tetrahedron
    pc = G.patch_cells(geom)
    far = np.abs(x.mean(axis=1)[:, 2] - 25.0) > 8.0
    return {"q_min": q.min(), "q_p1": np.percentile(q, 1), "edge_patch": edges[pc].mean() if len(pc) else np.nan,
            "edge_far": edges[far].mean()}


def presets(names):
    rows = []
    for name in names:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            geom = G.build_preset(name, cache_dir=tmp)
            t_build = time.perf_counter() - t0
            t0 = time.perf_counter()
            geom = G.build_preset(name, cache_dir=tmp)
            t_load = time.perf_counter() - t0
            t0 = time.perf_counter()
            compute_fibres(geom)
            t_fib = time.perf_counter() - t0
            s = summary(geom)
            rows.append(dict(name=name, mesh_size=geom.mesh_size, patch_mesh_size=geom.patch_mesh_size,
                             t_build=t_build, t_load=t_load, t_fib=t_fib, **s, **cell_stats(geom)))
            print(rows[-1], flush=True)
    return rows


def exact_fields(mesh, theta):
    x = ufl.SpatialCoordinate(mesh)
    r = ufl.sqrt(x[0] ** 2 + x[1] ** 2)
    e_r = ufl.as_vector((x[0] / r, x[1] / r, 0.0))
    e_z = ufl.as_vector((0.0, 0.0, 1.0))
    n_c = ufl.as_vector((x[1] / r, -x[0] / r, 0.0))
    c, s = math.cos(math.radians(theta)), math.sin(math.radians(theta))
    return {"n_l": e_z, "n_c": n_c, "n_r": e_r, "n_d1": c * n_c - s * e_z, "n_d2": c * n_c + s * e_z}


def convergence(sizes=(0.5, 0.25, 0.125, 0.0625)):
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for h in sizes:
            geom = G.build_colon(length=2.0, mesh_size=h, cache_dir=tmp)
            f = compute_fibres(geom)
            dx = ufl.Measure("dx", domain=geom.mesh, metadata={"quadrature_degree": 4})
            vol = dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx))
            err = {}
            for k, e in exact_fields(geom.mesh, f.theta).items():
                d = getattr(f, k) - e
                err[k] = math.sqrt(dolfinx.fem.assemble_scalar(dolfinx.fem.form(ufl.inner(d, d) * dx)) / vol)
            rows.append(dict(h=h, vertices=geom.mesh.geometry.x.shape[0], **err))
            print(rows[-1], flush=True)
    return rows


def inner_faces(geom):
    """Triangles (vertex coords) of the inner-surface facets and the tag of the cell behind each."""
    mesh = geom.mesh
    mesh.topology.create_connectivity(2, 3)
    f2c = mesh.topology.connectivity(2, 3)
    facets = geom.facet_tags.find(G.TAGS["inner"])
    ctag = np.zeros(mesh.topology.index_map(3).size_local, dtype=np.int32)
    ctag[geom.cell_tags.indices] = geom.cell_tags.values
    tri = mesh.geometry.x[dolfinx.mesh.entities_to_geometry(mesh, 2, facets)[:, :3]]  # vertices (curved: first 3)
    tags = np.array([ctag[f2c.links(f)[0]] for f in facets])
    return tri, tags


def unroll(p, ri, phi_c=0.0):
    """(arc length at r_i from the patch centre angle, z) of points p (..., 3)."""
    phi = np.angle(np.exp(1j * (np.arctan2(p[..., 1], p[..., 0]) - phi_c)))
    return np.stack([ri * phi, p[..., 2]], axis=-1)


def ellipse(patch, n=200):
    t = np.linspace(0, 2 * np.pi, n)
    return patch.r_min * np.sin(t), patch.center_z + patch.r_max * np.cos(t)


def cross_section(geom, z0):
    """Polygons of the tetrahedra cut by the plane z = z0, with their cell tags."""
    x = geom.mesh.geometry.x[geom.mesh.geometry.dofmaps[0][:, :4]]  # the vertices (curved cells: first 4 nodes)
    ctag = np.zeros(len(x), dtype=np.int32)
    ctag[geom.cell_tags.indices] = geom.cell_tags.values
    polys, tags = [], []
    s = x[..., 2] - z0
    cut = np.where((s.min(axis=1) < 0) & (s.max(axis=1) > 0))[0]
    for c in cut:
        pts = []
        for a in range(4):
            for b in range(a + 1, 4):
                if s[c, a] * s[c, b] < 0:
                    t = s[c, a] / (s[c, a] - s[c, b])
                    pts.append(x[c, a] + t * (x[c, b] - x[c, a]))
        pts = np.array(pts)[:, :2]
        m = pts.mean(axis=0)
        pts = pts[np.argsort(np.arctan2(pts[:, 1] - m[1], pts[:, 0] - m[0]))]
        polys.append(pts)
        tags.append(ctag[c])
    return polys, np.array(tags)


def figure_mesh(geom, path):
    p, ri = geom.patch, geom.inner_radius
    tri, tags = inner_faces(geom)
    uv = unroll(tri, ri)
    keep = np.ptp(uv[..., 0], axis=1) < math.pi * ri  # drop the triangles across the cut at phi_c + pi
    uv, tags = uv[keep], tags[keep]
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2), gridspec_kw={"width_ratios": [2.2, 1.3, 1.2]})
    colours = np.where(tags == G.TAGS["patch"], "#d62728", "#c6dbef")
    for ax, lim in ((axes[0], None), (axes[1], (p.r_min + 2.5, p.r_max + 3.0))):
        ax.add_collection(PolyCollection(uv[..., ::-1], facecolors=colours, edgecolors="k", linewidths=0.2))
        ex, ez = ellipse(p)
        ax.plot(ez, ex, "k--", lw=1.0)
        ax.set_aspect("equal")
        if lim is None:
            ax.set_xlim(0, geom.length), ax.set_ylim(-math.pi * ri, math.pi * ri)
            ax.set_title(f"inner surface unrolled (mesh_size {geom.mesh_size:g} cm), patch faces in red")
        else:
            ax.set_xlim(p.center_z - lim[1], p.center_z + lim[1]), ax.set_ylim(-lim[0], lim[0])
            ax.set_title("around the patch (dashed: exact outline)")
        ax.set_xlabel("z (cm)"), ax.set_ylabel(r"$r_i\,(\varphi-\varphi_c)$ (cm)")
    polys, ptags = cross_section(geom, p.center_z)
    axes[2].add_collection(PolyCollection(polys, facecolors=np.where(ptags == G.TAGS["patch"], "#d62728", "#c6dbef"),
                                          edgecolors="k", linewidths=0.2))
    th = np.linspace(0, 2 * np.pi, 400)
    for r in (ri, ri + p.thickness, geom.outer_radius):
        axes[2].plot(r * np.cos(th), r * np.sin(th), "k:", lw=0.6)
    axes[2].set_xlim(1.5, 3.2), axes[2].set_ylim(-1.9, 1.9), axes[2].set_aspect("equal")
    axes[2].set_title(f"cross-section z = {p.center_z:g} cm (conforming patch)")
    axes[2].set_xlabel("x (cm)"), axes[2].set_ylabel("y (cm)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def figure_fibres(geom, path):
    p, ri = geom.patch, geom.inner_radius
    f = compute_fibres(geom)
    X = f.n_l.function_space.tabulate_dof_coordinates()
    r = np.hypot(X[:, 0], X[:, 1])
    on_inner = np.isclose(r, ri, rtol=1e-6)
    uv = unroll(X, ri)
    near = on_inner & (np.abs(uv[:, 0]) < p.r_min + 1.5) & (np.abs(uv[:, 1] - p.center_z) < p.r_max + 1.5)
    e_t = np.stack([-X[:, 1] / r, X[:, 0] / r, 0 * r], axis=1)
    fig, axes = plt.subplots(2, 3, figsize=(15, 9))
    ex, ez = ellipse(p)
    for ax, name, colour in zip(axes.flat, ("n_l", "n_c", "n_d1", "n_d2"), ("C0", "C1", "C2", "C3")):
        v = getattr(f, name).x.array.reshape(-1, 3)
        ax.quiver(uv[near, 1], uv[near, 0], v[near, 2], np.sum(v * e_t, axis=1)[near], color=colour,
                  angles="xy", scale_units="xy", scale=2.5, width=0.003, headwidth=2.5, pivot="mid")
        ax.plot(ez, ex, "k--", lw=1.0)
        ax.set_aspect("equal")
        ax.set_title(f"{name} on the inner surface (unrolled)")
        ax.set_xlabel("z (cm)"), ax.set_ylabel(r"$r_i\,\varphi$ (cm)")
    # cross-section: n_r and n_c at nodes near z = z_c
    ax = axes.flat[4]
    sl = np.abs(X[:, 2] - p.center_z) < 0.5 * geom.patch_mesh_size
    for name, colour in (("n_r", "C4"), ("n_c", "C1")):
        v = getattr(f, name).x.array.reshape(-1, 3)
        ax.quiver(X[sl, 0], X[sl, 1], v[sl, 0], v[sl, 1], color=colour, angles="xy", scale_units="xy", scale=6,
                  width=0.003, label=name)
    th = np.linspace(0, 2 * np.pi, 400)
    for rr in (ri, geom.outer_radius):
        ax.plot(rr * np.cos(th), rr * np.sin(th), "k:", lw=0.6)
    ax.set_aspect("equal"), ax.legend(loc="upper right")
    ax.set_title(f"n_r and n_c near z = {p.center_z:g} cm"), ax.set_xlabel("x (cm)"), ax.set_ylabel("y (cm)")
    ax = axes.flat[5]
    v_l, v_r = f.n_l.x.array.reshape(-1, 3), f.n_r.x.array.reshape(-1, 3)
    e_r = np.stack([X[:, 0] / r, X[:, 1] / r, 0 * r], axis=1)
    ax.hist(np.degrees(np.arccos(np.clip(v_l[:, 2], -1, 1))), bins=60, alpha=0.7, label=r"$\angle(n_l, e_z)$")
    ax.hist(np.degrees(np.arccos(np.clip(np.sum(v_r * e_r, axis=1), -1, 1))), bins=60, alpha=0.7,
            label=r"$\angle(n_r, e_r)$")
    ax.set_yscale("log"), ax.set_xlabel("angle to the analytic direction (deg), all nodes"), ax.legend()
    ax.set_title("nodal deviation from the straight-tube directions")
    fig.suptitle(rf"rule-based fibres, $\theta$ = {f.theta:g} deg: n_c = n_r x n_l, n_d1,2 = rotation of n_c by "
                 r"$\pm\theta$ about n_r")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def figure_convergence(rows, path):
    h = np.array([r["h"] for r in rows])
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for k in ("n_l", "n_c", "n_r", "n_d1", "n_d2"):
        ax.loglog(h, [r[k] for r in rows], "o-", label=k)
    ax.loglog(h, rows[0]["n_r"] * h / h[0], "k:", label="O(h)")
    ax.loglog(h, rows[0]["n_l"] * (h / h[0]) ** 2, "k--", label="O(h^2)")
    ax.set_xlabel("mesh_size h (cm)"), ax.set_ylabel("relative L2 error vs analytic direction")
    ax.set_title("fibres on a straight tube (L = 2, r_i = 2.5, wall 0.5 cm)")
    ax.legend(), ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def write_markdown(rows, conv):
    lines = [
        "# Geometry presets and fibre accuracy",
        "",
        "Measured with `benchmarks/geometry_presets.py` on the shared build machine "
        "(2 cores shared with other jobs, so times are indicative), gmsh "
        f"{G.gmsh.__version__}, DOLFINx {dolfinx.__version__}, serial.",
        "All presets: L = 50, r_i = 2.5, wall 0.5 cm, patch r_min = 2, r_max = 3, h = 0.3 cm at z = 25 cm.",
        "`build` is gmsh from an empty cache (geometry, meshing, Netgen optimisation, write) plus the read;",
        "`load` is the cache hit; `fibres` is `compute_fibres` (two Laplace solves, CG + GAMG).",
        "Quality q = 6 sqrt(2) V / l_max^3 (1 for the regular tetrahedron) of the straight cell on each cell's "
        "vertices. The presets have curved (second-order) cells: building them costs 2.5-3x the straight mesh "
        "(1.5 / 3.8 / 26 s before the switch), loading ~3x (more nodes), the cells and vertices are the same.",
        "",
        "| preset | mesh_size | patch size | vertices | cells | patch cells | patch volume (cm^3) | exact | build (s) "
        "| load (s) | fibres (s) | q min | q 1 % | mean edge patch / far (cm) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['name']} | {r['mesh_size']:g} | {r['patch_mesh_size']:g} | {r['vertices']} | {r['cells']} | "
            f"{r['patch_cells']} | {r['patch_volume']:.4f} | {r['patch_volume_exact']:.4f} | {r['t_build']:.1f} | "
            f"{r['t_load']:.2f} | {r['t_fib']:.2f} | {r['q_min']:.3f} | {r['q_p1']:.3f} | "
            f"{r['edge_patch']:.3f} / {r['edge_far']:.3f} |")
    flat = math.pi * 2.0 * 3.0 * 0.3
    lines += [
        "",
        f"pi r_min r_max h = {flat:.4f} cm^3; the exact patch volume with the wall curvature is "
        f"pi r_min r_max h (1 + h / (2 r_i)) = {flat * 1.06:.4f} cm^3 (+6 %). The curved cells mesh it to "
        "within 1e-5 (straight cells fell 0.03-0.2 % below it: their faceted outer patch face is inscribed in its "
        "cylinder).",
        "",
        "## Fibre convergence on a straight tube",
        "",
        "Relative L2 error sqrt(int |n_h - n|^2 dx / |Omega|) against e_z, -e_theta, e_r and the +-theta rotations,",
        "tube L = 2 cm (short to stay cheap; the fibres do not depend on L).",
        "",
        "| mesh_size | vertices | n_l | n_c | n_r | n_d1 | n_d2 |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in conv:
        lines.append(f"| {r['h']:g} | {r['vertices']} | " + " | ".join(f"{r[k]:.2e}" for k in
                                                                    ("n_l", "n_c", "n_r", "n_d1", "n_d2")) + " |")
    orders = {k: math.log2(conv[-2][k] / conv[-1][k]) for k in ("n_l", "n_r", "n_d1")}
    lines += [
        "",
        f"Observed orders on the last halving: n_l {orders['n_l']:.2f}, n_r {orders['n_r']:.2f}, "
        f"n_d1 {orders['n_d1']:.2f}. n_l converges at second order: P1 would reproduce zeta_l = z / L exactly, "
        "only the faceted zero-flux walls perturb it. n_r (and with it n_c, n_d1, n_d2) is first order, limited by "
        "the one-sided gradient recovery at the inner and outer surface nodes.",
        "",
        "![mesh](../figures/geometry_mesh.png)",
        "",
        "![fibres](../figures/geometry_fibres.png)",
        "",
        "![convergence](../figures/geometry_fibre_convergence.png)",
        "",
    ]
    write_part("geometry", "\n".join(lines))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--skip-fine", action="store_true", help="leave out the fine preset (about 30 s)")
    ap.add_argument("--figures-only", action="store_true", help="only redraw the mesh and fibre figures")
    args = ap.parse_args()
    FIG.mkdir(parents=True, exist_ok=True)
    if args.figures_only:
        with tempfile.TemporaryDirectory() as tmp:
            geom = G.build_preset("default", cache_dir=tmp)
            figure_mesh(geom, FIG / "geometry_mesh.png")
            figure_fibres(geom, FIG / "geometry_fibres.png")
        return
    rows = presets(["quick", "default"] + ([] if args.skip_fine else ["fine"]))
    conv = convergence()
    with tempfile.TemporaryDirectory() as tmp:
        geom = G.build_preset("default", cache_dir=tmp)
        figure_mesh(geom, FIG / "geometry_mesh.png")
        figure_fibres(geom, FIG / "geometry_fibres.png")
    figure_convergence(conv, FIG / "geometry_fibre_convergence.png")
    write_markdown(rows, conv)
    print(f"wrote {part_path('geometry')}")


if __name__ == "__main__":
    main()
