"""ColonMechanics: active-strain mechanics + Lame manometry (``colontwin.twin.components.MechanicsComponent``) as
an FMI 2.0 co-simulation FMU.

Thin adapter, no physics. Interface (1-based flattened blocks, nodes in the mesh's input order = gmsh node order of
``resources/colon.msh``):

* input ``u_s[1..N]`` (SMC potential at the nodes, -; built for the axial EP with the section mechanics: at the
  axial EP's ``ep_axial_cells + 1`` nodes, ``colontwin.twin.axial``);
* outputs ``displacement[1..3N]`` (cm, x y z per node), ``p_sensor[1..36]`` (kPa, Lame intraluminal pressure),
  ``r_inner[1..36]``, ``r_outer[1..36]`` (cm, deformed ring means), ``newton_iterations``, ``skipped`` (the solve
  was skipped: nothing active, rest state), and when built for a scene with a lumen ``r_profile[1..M]`` (cm,
  deformed inner radius at the lumen stations ``z_profile[1..M]``, constants with ``n_profile``; the radii's start
  values, read before exitInitializationMode, are the rest radii); when built for a
  two-way lumen scene (config ``lumen_load``) also the input ``p_lumen_profile[1..M]`` (kPa, the lumen pressure at
  the stations: a follower load on the inner wall added to p0);
* parameters: the mechanics group (Table tm, Table 2, p0 (tunable), zeta_stab, activation, element, solver: the
  named solver configuration; model: 'full' (3-D on the baked mesh) or 'axisymmetric' (the (r, z) section of the
  baked tube with section_cells through the wall, ``colontwin.twin.section``: same blocks, one rank, no
  patch; 'window': the section and a 3-D window around the baked patch, ``colontwin.twin.window``, placed and
  meshed by window_margin, window_cells, window_mesh_size, window_aspect, window_mirror (its half): same blocks,
  one rank)) and the patch
  group (patch_enabled, mu_patch, alpha_patch_factor) of ``colontwin.parameters``;
* constants: ``n_nodes``, ``length``, ``inner_radius``, ``wall_thickness``, ``patch_center_z``, ``sensor_z[1..36]``,
  ``preset``;
* ``ranks`` (1: the solver runs in the host process; K > 1: on its own MPI worker group of K ranks,
  ``colontwin.fmi.remote``) and ``worker`` (a worker group even with one rank).
At exitInitializationMode the wall solves its start-up equilibrium for the ``u_s`` set in initialization mode (none
set: u_s = 0, the rest state). A Newton failure (after the solver's own step cutting) makes ``doStep`` return
fmi2Discard with the SNES reason in the log and in ``last_error``; restore a saved FMU state to retry.
"""

from __future__ import annotations

from colontwin.fmi.component import ComponentSlave


class ColonMechanics(ComponentSlave):
    description = "colontwin mechanics: active-strain four-fibre hyperelasticity, mixed u-p, Lame manometry"
    author = "colontwin"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from colontwin.parameters import MECHANICS, PATCH
        from colontwin.twin.baked import BakedMesh
        from colontwin.twin.components import mechanics_interface

        self.baked = BakedMesh(self)
        self.register_parameters(MECHANICS, tunable=("p0",), group="mechanics")
        self.register_parameters(PATCH, group="patch")
        self.lumen_load = bool(self.config.get("lumen_load", False))
        self.register_ranks()
        r_i = float(self.baked.meta["inner_radius"])
        rest = (r_i, r_i + float(self.baked.meta["wall_thickness"]))
        #: u_s at the axial EP's nodes (built for the axial EP with the section mechanics, colontwin.twin.axial)
        cells = int(self.config.get("ep_axial_cells") or 0) if self.config.get("u_s_axial") else 0
        self.u_s_z = None
        #: u_s at the axial EP's nodes and then the window EP's (the window EP, colontwin.twin.ep_window)
        self.window_msh = self.config.get("ep_window")
        if self.window_msh:
            cells = int(self.config["ep_axial_cells"])
        if cells:
            from colontwin.twin.axial import axial_nodes

            self.u_s_z = axial_nodes(float(self.baked.meta["length"]), cells)
        n_u_s = None if self.u_s_z is None else self.u_s_z.size
        if self.window_msh:
            from colontwin.twin.ep_window import window_exchange_size

            n_u_s = window_exchange_size(cells, int(self.config["ep_window_nodes"]))
        self.register_interface(mechanics_interface(self.baked.n_nodes, self.baked.n_profile, self.lumen_load, rest,
                                                    n_u_s))

    def component_factory(self):
        from colontwin.fmi.component import ComponentFactory
        from colontwin.parameters import resolve

        params = {**resolve("mechanics", self.parameter_values("mechanics")).as_dict(),
                  **resolve("patch", self.parameter_values("patch")).as_dict()}
        return ComponentFactory("colontwin.twin.baked", "mechanics_component", {
            "msh": str(self.baked.msh), "params": params, "sensor_z": self.baked.sensor_z,
            "z_profile": self.baked.z_profile, "lumen_load": self.lumen_load, "u_s_z": self.u_s_z,
            "u_s_window_msh": str(self.resource_path(self.window_msh)) if self.window_msh else None,
            "u_s_window_z_a": (self.config.get("ep_window_z") or [None])[0]})
