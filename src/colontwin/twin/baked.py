"""The colon mesh baked into an FMU's resources (``resources/colon.msh`` + ``colon.json``, written by
``colontwin.geometry``) and the constants that describe it, shared by the colon adapters in ``fmus/``.

No physics: the solvers come from :mod:`colontwin.twin.components`. :func:`ep_component` and
:func:`mechanics_component` are the adapters' component factories (:class:`colontwin.fmi.component.ComponentFactory`
names them by module and function): they build the component on a communicator, in process (serial) or on every
rank of an FMU's worker group (``ranks`` > 1), from the mesh file and plain values.
"""

from __future__ import annotations

import json
import weakref
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from colontwin.manometry.sensors import sensor_z
from colontwin.parameters import SECTION_MODELS


def mesh_meta(slave) -> dict:
    """The mesh description ``resources/colon.json`` (length, radii, patch) without reading the mesh itself."""
    return json.loads(BakedMesh._find(slave, "colon.json").read_text())


class BakedMesh:
    """The colon mesh of an FMU; registers the discretisation constants on ``slave`` (``n_nodes``, ``length``,
    ``inner_radius``, ``wall_thickness``, ``patch_center_z``, ``sensor_z[1..36]``, ``preset``)."""

    def __init__(self, slave):
        self.msh = self._find(slave, "colon.msh")
        meta = mesh_meta(slave)
        self.meta = meta
        self._geometry = None
        self.n_nodes = int(self.geometry().mesh.topology.index_map(0).size_local)
        self.sensor_z = sensor_z(meta["length"])
        patch = meta.get("patch") or {}
        slave.register_constant("n_nodes", self.n_nodes, description="mesh nodes N (field blocks: N or 3N values)")
        slave.register_constant("length", float(meta["length"]), unit="cm", description="tube length L")
        slave.register_constant("inner_radius", float(meta["inner_radius"]), unit="cm", description="inner radius")
        slave.register_constant("wall_thickness", float(meta["wall_thickness"]), unit="cm", description="wall")
        slave.register_constant("patch_center_z", float(patch.get("center_z", float("nan"))), unit="cm",
                                description="axial position of the patch centre (NaN: no patch)")
        slave.register_constant("sensor_z", self.sensor_z, unit="cm", description="HRM sensor axial position")
        slave.register_constant("preset", str(slave.config.get("preset", meta.get("preset", "custom"))),
                                description="discretisation preset baked into this FMU")
        #: lumen stations (cell centres, cm) when the FMU was built for a scene with a lumen, else empty
        self.n_profile = int(slave.config.get("n_profile") or 0)
        if self.n_profile:
            from colontwin.lumen import cell_centres

            self.z_profile = cell_centres(float(meta["length"]), self.n_profile)
            slave.register_constant("n_profile", self.n_profile, description="lumen stations M")
            slave.register_constant("z_profile", self.z_profile, unit="cm", description="lumen station position")
        else:
            self.z_profile = None

    @staticmethod
    def _find(slave, name: str) -> Path:
        path = slave.resource_path(name, must_exist=False)
        if not path.is_file():
            raise FileNotFoundError(f"{name} is not in the FMU resources ({slave.resources_dir()}); build the FMU "
                                    "with build_fmus.py")
        return path

    def geometry(self):
        """The :class:`colontwin.geometry.ColonGeometry` (read once, serial)."""
        if self._geometry is None:
            self._geometry = load_geometry(self.msh)
        return self._geometry


#: Serial geometries read so far, by mesh file (held while a BakedMesh or a component uses them).
_SERIAL = weakref.WeakValueDictionary()


def load_geometry(msh: str | Path, comm=None):
    """The colon geometry of ``msh`` on ``comm`` (None: serial, read once per file while in use)."""
    from mpi4py import MPI

    from colontwin.geometry import load_colon

    if comm is not None and comm.size > 1:
        return load_colon(msh, comm)
    key = str(Path(msh).resolve())
    geometry = _SERIAL.get(key)
    if geometry is None:
        geometry = load_colon(msh, MPI.COMM_SELF)
        _SERIAL[key] = geometry
    return geometry


def ep_component(comm=None, buffers: Mapping[str, np.ndarray] | None = None, *, msh: str,
                 params: Mapping[str, Any], patch_enabled: bool, warmup: float, sensor_z, ep_msh: str | None = None,
                 axial_cells: int | None = None, u_s_axial: bool = False, window_msh: str | None = None,
                 window_z=None):
    """:class:`colontwin.twin.components.EPComponent` on the mesh ``msh`` (ColonEP's factory); with ``ep_msh`` (the
    scene's ``[ep] mesh_preset``) :class:`colontwin.twin.transfer.TransferredEP` on that mesh, exchanging at the
    nodes of ``msh`` (serial: the node transfer is); with ``axial_cells`` (``mesh_preset = 'axial'``)
    :class:`colontwin.twin.axial.AxialEPComponent`, exchanging at its own nodes (``u_s_axial``) or at msh's; with
    ``window_msh`` (``mesh_preset = 'window'``) :class:`colontwin.twin.ep_window.WindowEPComponent` on that mesh at
    ``window_z`` = (z_a, z_b) (cm)."""
    from colontwin.twin.components import EPComponent
    from colontwin.twin.transfer import TransferredEP

    kw = {"patch_enabled": bool(patch_enabled), "warmup": float(warmup),
          "sensor_z": np.asarray(sensor_z, dtype=float), "buffers": buffers}
    if window_msh:
        from colontwin.transfer import p1_nodes
        from colontwin.twin.ep_window import WindowEPComponent

        geometry = load_geometry(msh)
        _, perm = p1_nodes(geometry)
        return WindowEPComponent(load_geometry(window_msh), dict(params), window=tuple(window_z),
                                 length=geometry.length, cells=int(axial_cells), n_nodes=perm.size,
                                 warmup=float(warmup), sensor_z=kw["sensor_z"], patch_enabled=bool(patch_enabled),
                                 buffers=buffers)
    if axial_cells:
        from colontwin.transfer import node_coordinates, p1_nodes
        from colontwin.twin.axial import AxialEPComponent, axial_nodes

        geometry = load_geometry(msh)
        V, perm = p1_nodes(geometry)
        exchange = (axial_nodes(geometry.length, axial_cells) if u_s_axial
                    else node_coordinates(V, perm)[:, 2])
        return AxialEPComponent(geometry.length, dict(params), cells=int(axial_cells), exchange_z=exchange,
                                n_nodes=perm.size, warmup=float(warmup), sensor_z=kw["sensor_z"], buffers=buffers)
    if ep_msh is None:
        return EPComponent(load_geometry(msh, comm), dict(params), **kw)
    if comm is not None and comm.size > 1:
        raise ValueError("ColonEP on its own mesh ([ep] mesh_preset) runs on one rank: the node transfer is serial")
    return TransferredEP(load_geometry(ep_msh), load_geometry(msh), dict(params), **kw)


def mechanics_component(comm=None, buffers: Mapping[str, np.ndarray] | None = None, *, msh: str,
                        params: Mapping[str, Any], sensor_z, z_profile=None, lumen_load: bool = False,
                        u_s_z=None, u_s_window_msh: str | None = None, u_s_window_z_a: float | None = None):
    """ColonMechanics' factory: :class:`colontwin.twin.components.MechanicsComponent` on the mesh ``msh``, or with
    ``params['model']`` 'axisymmetric' or 'window' (:func:`mechanics_class`) the (r, z) section of its tube (with the
    3-D window around its patch; the same blocks at ``msh``'s nodes, u_s at the axial stations ``u_s_z`` when given;
    one rank)."""
    from colontwin.twin.components import MechanicsComponent

    kw = {"sensor_z": np.asarray(sensor_z, dtype=float), "lumen_load": bool(lumen_load), "buffers": buffers,
          "z_profile": None if z_profile is None else np.asarray(z_profile, dtype=float)}
    model = dict(params).get("model", "full")
    if model in SECTION_MODELS:
        if comm is not None and comm.size > 1:
            raise ValueError(f"ColonMechanics with model = {model!r} runs on one rank (ranks = 1): the (r, z) "
                             "section is serial")
        if u_s_window_msh:  # the window EP's exchange (colontwin.twin.ep_window)
            kw["u_s_window"] = (load_geometry(u_s_window_msh), float(u_s_window_z_a))
        return mechanics_class(model)(load_geometry(msh), dict(params), **kw,
                                      u_s_z=None if u_s_z is None else np.asarray(u_s_z, dtype=float))
    return MechanicsComponent(load_geometry(msh, comm), dict(params), **kw)


def mechanics_class(model: str):
    """The mechanics block component class of ``[mechanics] model``: 'full' MechanicsComponent (3-D),
    'axisymmetric' the (r, z) section's (:mod:`colontwin.twin.section`), 'window' the section with the 3-D window
    around the patch (:mod:`colontwin.twin.window`)."""
    if model == "axisymmetric":
        from colontwin.twin.section import AxisymmetricMechanicsComponent

        return AxisymmetricMechanicsComponent
    if model == "window":
        from colontwin.twin.window import WindowMechanicsComponent

        return WindowMechanicsComponent
    from colontwin.twin.components import MechanicsComponent

    return MechanicsComponent
