"""ColonLumen: the luminal content, axisymmetric lubrication flow in the deformed lumen
(``colontwin.twin.components.LumenComponent``), as an FMI 2.0 co-simulation FMU: what a manometry catheter reads.

Thin adapter, no physics. Interface:

* input ``r_profile[1..M]`` (cm, the wall's deformed inner radius at the stations, from ColonMechanics; start
  value the rest radius; the value set in initialization mode is the lumen's at the start time);
* outputs ``p_profile[1..M]`` (kPa), ``p_sensor[1..36]`` (kPa, at the HRM sensors), ``flow[1..M]`` (cm^3/s);
* parameters: the lumen group of ``colontwin.parameters`` (viscosity in Pa s, rheology, flow_index, catheter_radius,
  end conditions, ...);
* constants: ``n_profile`` (M, fixed at build time), ``z_profile[1..M]``, ``sensor_z[1..36]`` (cm), ``length``,
  ``inner_radius`` (cm).
"""

from __future__ import annotations

from colontwin.fmi.component import ComponentSlave


class ColonLumen(ComponentSlave):
    description = "colontwin luminal content: 1-D lubrication flow in the deformed lumen (catheter pressure)"
    author = "colontwin"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        from colontwin.lumen import cell_centres
        from colontwin.manometry.sensors import sensor_z
        from colontwin.parameters import LUMEN
        from colontwin.twin.baked import mesh_meta
        from colontwin.twin.components import lumen_interface

        meta = mesh_meta(self)
        self.length, self.inner_radius = float(meta["length"]), float(meta["inner_radius"])
        self.n_profile = int(self.config.get("n_profile") or LUMEN["n_profile"].default)
        self.z_profile, self.sensor_z = cell_centres(self.length, self.n_profile), sensor_z(self.length)
        self.register_constant("n_profile", self.n_profile, description="lumen stations M")
        self.register_constant("z_profile", self.z_profile, unit="cm", description="lumen station axial position")
        self.register_constant("sensor_z", self.sensor_z, unit="cm", description="HRM sensor axial position")
        self.register_constant("length", self.length, unit="cm", description="tube length L")
        self.register_constant("inner_radius", self.inner_radius, unit="cm", description="rest inner radius")
        self.register_parameters({k: p for k, p in LUMEN.items() if k != "n_profile"}, group="lumen")
        self.register_interface(lumen_interface(self.n_profile, self.inner_radius))

    def make_component(self, buffers):
        from colontwin.parameters import resolve
        from colontwin.twin.components import LumenComponent

        params = {**self.parameter_values("lumen"), "n_profile": self.n_profile}
        return LumenComponent(self.length, self.inner_radius, resolve("lumen", params).as_dict(),
                              sensor_z=self.sensor_z, buffers=buffers)
