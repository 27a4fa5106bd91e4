"""ColonEP: the two-layer SMC/ICC electrophysiology (``colontwin.twin.components.EPComponent``) as an FMI 2.0
co-simulation FMU.

Thin adapter, no physics. Interface (1-based flattened blocks, nodes in the mesh's input order = gmsh node order of
``resources/colon.msh``):

* input ``displacement[1..3N]`` (cm, x y z per node): read only with ``mechano_electric_feedback``;
* outputs ``u_s[1..N]`` (SMC potential, -; built for the axial EP with the section mechanics: at the axial EP's
  ``ep_axial_cells + 1`` nodes, ``colontwin.twin.axial``; for the window EP those, then the window EP's nodes of
  ``resources/ep_window.msh``, ``colontwin.twin.ep_window``), ``u_s_sensor[1..36]``, ``u_i_sensor[1..36]`` (ring
  means at mid-wall);
* parameters: the EP group of ``colontwin.parameters`` (Table 1, eps_i(z), patch factors, dt, feedback switch),
  ``patch_enabled``, and ``warmup`` (s, EP-only entrainment from rest before t = 0; cached on disk);
* constants: ``n_nodes``, ``length``, ``inner_radius``, ``wall_thickness``, ``patch_center_z``, ``sensor_z[1..36]``,
  ``preset``;
* ``ranks`` (1: the solver runs in the host process; K > 1: on its own MPI worker group of K ranks,
  ``colontwin.fmi.remote``) and ``worker`` (a worker group even with one rank).
Each ``doStep(t, H)`` advances the solver by H in substeps of ``dt`` (H must be a multiple of dt).
"""

from __future__ import annotations

from colontwin.fmi.component import ComponentSlave


class ColonEP(ComponentSlave):
    description = "colontwin electrophysiology: two-layer SMC/ICC slow waves (P1, IMEX)"
    author = "colontwin"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from colontwin.parameters import EP, PATCH, WARMUP
        from colontwin.twin.baked import BakedMesh
        from colontwin.twin.components import ep_interface

        self.baked = BakedMesh(self)
        self.register_parameters(EP, group="ep")
        self.register_parameters({"patch_enabled": PATCH["patch_enabled"]}, group="patch")
        self.register_parameters({"warmup": WARMUP}, group="init")
        self.register_ranks()
        #: the axial EP (scene [ep] mesh_preset = 'axial', colontwin.twin.axial): its cells, baked in at build time
        self.axial_cells = int(self.config.get("ep_axial_cells") or 0)
        self.u_s_axial = bool(self.config.get("u_s_axial", False))
        n_u_s = self.axial_cells + 1 if self.u_s_axial else None
        #: the window EP (scene [ep] mesh_preset = 'window', colontwin.twin.ep_window): its mesh, baked in
        self.window_msh = self.config.get("ep_window")
        if self.window_msh:
            from colontwin.twin.ep_window import window_exchange_size

            n_u_s = window_exchange_size(self.axial_cells, int(self.config["ep_window_nodes"]))
        self.register_interface(ep_interface(self.baked.n_nodes, n_u_s))

    def component_factory(self):
        from colontwin.fmi.component import ComponentFactory
        from colontwin.parameters import resolve

        ep_mesh = self.config.get("ep_mesh")
        return ComponentFactory("colontwin.twin.baked", "ep_component", {
            "msh": str(self.baked.msh), "params": resolve("ep", self.parameter_values("ep")).as_dict(),
            "ep_msh": str(self.resource_path(ep_mesh)) if ep_mesh else None,
            "patch_enabled": self.param("patch_enabled"), "warmup": self.param("warmup"),
            "sensor_z": self.baked.sensor_z, "axial_cells": self.axial_cells or None, "u_s_axial": self.u_s_axial,
            "window_msh": str(self.resource_path(self.window_msh)) if self.window_msh else None,
            "window_z": self.config.get("ep_window_z")})
