"""The mixed displacement-pressure residual of eq. (16)/(17) with the follower luminal pressure.

    R_u = int_Omega0 P : Grad du dX + int_Gamma_in p0 J F^{-T} N . du dA
    R_p = int_Omega0 (J - 1) dp dX + int_Omega0 zeta Grad p . Grad dp dX

N is the outward unit normal of the wall (pointing into the lumen on the inner surface), so the traction on the
wall is t = -p0 cof(F) N: a positive luminal pressure p0 (kPa) pushes the wall away from the lumen and inflates the
tube. (The paper's eqs. 12b and 16 carry the opposite sign, which with N outward would deflate the tube for p0 > 0;
read there N as the lumen's normal.) The pressure stabilisation zeta = zeta_stab h_K^2 / (2 mu) (cm^2/kPa,
zeta_stab dimensionless, h_K the cell diameter, 2 mu the matrix shear modulus) is used with P1/P1 only: it vanishes
as O(h^2), so the method stays consistent; the inf-sup stable P2/P1 pair needs none (zeta = 0).
"""

from __future__ import annotations

import dolfinx
import numpy as np
import ufl

from colontwin.mechanics.energy import first_piola


def _native_cache_dir() -> str:
    """DOLFINx's JIT cache folder with one subfolder per CPU (model name and instruction-set flags hashed): kernels
    built with -march=native must not be loaded on another CPU sharing the same home (a cluster's nodes)."""
    import hashlib
    import platform
    from pathlib import Path

    import dolfinx.jit

    try:
        lines = [ln for ln in Path("/proc/cpuinfo").read_text().splitlines() if ln.startswith(("model name", "flags"))]
        cpu = "\n".join(dict.fromkeys(lines))
    except OSError:
        cpu = platform.processor() or platform.machine()
    base = Path(dolfinx.jit.DOLFINX_DEFAULT_JIT_OPTIONS["cache_dir"][0])
    return str(base / f"native-{hashlib.sha256(cpu.encode()).hexdigest()[:12]}")


#: CFFI compile flags of the mechanics kernels (residual, Jacobian, its action): DOLFINx's default is -O2. On the 3-D
#: window's P2/P1 Jacobian (0.27 M dofs) -O3 -march=native -ffast-math assembles 1.3x faster, the kernels' results
#: equal to rounding (docs/benchmarks/window_solvers.md). The kernels are compiled where they run (the FMUs compile at
#: load) into a cache folder of this CPU's own (_native_cache_dir), so -march=native is safe; the flags reach the
#: compiler only, not the linker (no crtfastmath, the process' floating-point mode is untouched).
JIT_OPTIONS = {"cffi_extra_compile_args": ["-O3", "-march=native", "-ffast-math"], "cache_dir": _native_cache_dir()}


def residual_forms(u, p, F_a_inv, directions, mat, p0, ds_inner, dx, zeta=None):
    """(R_u, R_p) UFL forms (see module doc); ``zeta`` None or a UFL scalar (cm^2/kPa)."""
    du = ufl.TestFunction(u.function_space)
    dp = ufl.TestFunction(p.function_space)
    mesh = u.function_space.mesh
    I = ufl.Identity(len(u))
    F = I + ufl.grad(u)
    J = ufl.det(F)
    P = first_piola(F, F_a_inv, p, directions, mat)
    N = ufl.FacetNormal(mesh)
    R_u = ufl.inner(P, ufl.grad(du)) * dx
    if ds_inner is not None:
        R_u += p0 * J * ufl.dot(ufl.inv(F).T * N, du) * ds_inner
    R_p = (J - 1.0) * dp * dx
    if zeta is not None:
        R_p += zeta * ufl.dot(ufl.grad(p), ufl.grad(dp)) * dx
    return R_u, R_p


def cell_diameter(mesh):
    """h_K (cm): ufl.CellDiameter on straight cells; on curved cells (which UFL cannot measure) a DG0 Function
    holding the largest vertex-to-vertex distance, i.e. the diameter of the straight cell on the same vertices."""
    if mesh.geometry.cmaps[0].degree == 1:
        return ufl.CellDiameter(mesh)
    tdim = mesh.topology.dim
    n = mesh.topology.index_map(tdim).size_local + mesh.topology.index_map(tdim).num_ghosts
    nv = {"hexahedron": 8, "quadrilateral": 4}.get(mesh.topology.cell_type.name, tdim + 1)
    x = mesh.geometry.x[mesh.geometry.dofmaps[0][:n, :nv]]  # vertices come first
    d = [np.linalg.norm(x[:, a] - x[:, b], axis=1) for a in range(nv) for b in range(a)]
    Q0 = dolfinx.fem.functionspace(mesh, ("DG", 0))
    h = dolfinx.fem.Function(Q0, name="h_K")
    h.x.array[Q0.dofmap.list[:n, 0]] = np.max(d, axis=0)
    return h


def stabilisation(mesh, zeta_stab, mu):
    """zeta = zeta_stab h_K^2 / (2 mu) (cm^2/kPa)."""
    h = cell_diameter(mesh)
    return zeta_stab * h**2 / (2.0 * mu)
