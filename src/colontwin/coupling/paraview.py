"""ParaView output of a coupled run (only when asked: ``colontwin run --fields``): the SMC potential u_s and the
displacement on the reference mesh as ADIOS2/VTX folders (``u_s.bp``, ``displacement.bp``), one time step per
recorded communication step. Open the ``.bp`` folders in ParaView (ADIOS2 VTX reader) and warp by ``displacement``.

Fields arrive as nodal arrays in the mesh's input node order (what the FMUs exchange), so the same writer serves
the FMI master and the in-process loop.
"""

from __future__ import annotations

from pathlib import Path

import dolfinx_solver  # noqa: F401

import dolfinx
import numpy as np
from mpi4py import MPI


class FieldWriter:
    """VTX writers for u_s (P1) and the displacement (vector P1) on the mesh of ``msh_path`` (a colon .msh);
    ``u_s_z`` (cm): the axial stations u_s is given at when it is not the mesh's nodes (the axial EP,
    :mod:`colontwin.twin.axial`): written at the nodes by its P1 interpolant in z."""

    def __init__(self, msh_path: str | Path, out_dir: str | Path, u_s_z: np.ndarray | None = None):
        from colontwin.geometry import input_node_order, load_colon

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        geo = load_colon(msh_path, MPI.COMM_SELF)
        V = dolfinx.fem.functionspace(geo.mesh, ("Lagrange", 1))
        W = dolfinx.fem.functionspace(geo.mesh, ("Lagrange", 1, (3,)))
        self.perm = np.asarray(input_node_order(V))
        self._from_axial = None
        if u_s_z is not None:
            from colontwin.twin.axial import interpolation

            self._from_axial = interpolation(u_s_z, V.tabulate_dof_coordinates()[:, 2])  # to the dofs directly
        self.u_s = dolfinx.fem.Function(V, name="u_s")
        self.displacement = dolfinx.fem.Function(W, name="displacement")
        self._writers = [dolfinx.io.VTXWriter(MPI.COMM_SELF, out / "u_s.bp", [self.u_s]),
                         dolfinx.io.VTXWriter(MPI.COMM_SELF, out / "displacement.bp", [self.displacement])]

    def write(self, t: float, u_s_nodes: np.ndarray, displacement_nodes: np.ndarray) -> None:
        """Append time ``t`` (s): ``u_s_nodes`` (N,) and ``displacement_nodes`` (3N,) or (N, 3), input order."""
        if self._from_axial is not None:
            # the axial part (a window EP's exchange carries its window's nodes after it: not on this mesh)
            self.u_s.x.array[:] = self._from_axial @ np.asarray(u_s_nodes)[:self._from_axial.shape[1]]
        else:
            self.u_s.x.array[:] = np.asarray(u_s_nodes)[self.perm]
        d = np.asarray(displacement_nodes).reshape(-1, 3)
        self.displacement.x.array.reshape(-1, 3)[:] = d[self.perm]
        for w in self._writers:
            w.write(float(t))

    def close(self) -> None:
        for w in self._writers:
            w.close()
        self._writers = []
