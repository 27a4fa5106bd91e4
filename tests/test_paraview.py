"""ParaView field output: nodal arrays in the exchanged (input) node order land on the right mesh nodes."""

import dolfinx_solver  # noqa: F401

import numpy as np
from mpi4py import MPI

from colontwin.coupling.paraview import FieldWriter
from colontwin.geometry import build_preset, input_node_order


def test_input_order_fields_land_on_their_nodes(tmp_path):
    geo = build_preset("quick")
    w = FieldWriter(geo.msh_path, tmp_path / "fields")
    # input order = gmsh node order: node k's coordinates, from the writer's own mesh and permutation
    x_dof = w.u_s.function_space.tabulate_dof_coordinates()
    x_in = np.empty_like(x_dof)
    x_in[w.perm] = x_dof
    w.write(0.5, x_in[:, 2], x_in)  # u_s = z, displacement = position
    assert np.allclose(w.u_s.x.array, x_dof[:, 2])
    assert np.allclose(w.displacement.x.array.reshape(-1, 3), x_dof)
    w.close()
    # the permutation agrees with the one computed on an independently loaded mesh of the same file
    import dolfinx

    V = dolfinx.fem.functionspace(geo.mesh, ("Lagrange", 1))
    xs = V.tabulate_dof_coordinates()
    x_in2 = np.empty_like(xs)
    x_in2[input_node_order(V)] = xs
    assert np.allclose(x_in2, x_in)
    assert (tmp_path / "fields" / "u_s.bp").is_dir() and (tmp_path / "fields" / "displacement.bp").is_dir()
    assert MPI.COMM_WORLD.size == 1
