"""The twin's solvers as block components: what ``fmus/ColonEP.py`` and ``fmus/ColonMechanics.py`` wrap as FMUs and
what the in-process loop drives directly, so both run the very same code.

Blocks are float64, nodes in the mesh's input order (the gmsh node order of the .msh file,
:func:`colontwin.transfer.node_permutation`): ``u_s[1..N]`` (SMC potential, -), ``displacement[1..3N]`` (cm, x y z
per node), per HRM sensor (``colontwin.manometry.N_SENSORS``) ``p_sensor`` (kPa), ``r_inner``/``r_outer`` (cm),
``u_s_sensor``/``u_i_sensor``, and at the M lumen stations z_profile (cell centres,
:func:`colontwin.lumen.cell_centres`) ``r_profile`` (cm, the ring-averaged deformed inner radius), ``p_profile``
(kPa) and ``flow`` (cm^3/s); with two-way lumen coupling the mechanics also reads ``p_lumen_profile`` (kPa, the
lumen's pressure at the stations: a follower load on the wall).

**Parallel contract** (the mesh distributed over the K ranks of its communicator, e.g. under ``mpiexec -n K``):
every component is built, stepped, saved, restored and closed on all K ranks together (each method is collective:
call it on every rank, in the same order). Every block holds the *full global* block on every rank (all N nodes in
the global input order, the same values on every rank): a component reads its local owned + ghost dofs from the
global input blocks (:class:`colontwin.transfer.NodeOrder`) and, after each step, gathers the owned part of each
nodal output into the global block (one ``Allgatherv``); sensor and profile outputs are reduced over the ranks (a
point is evaluated by the one rank owning its cell, :class:`colontwin.sampling.PointSampler`). So whoever drives the
components (the in-process loop on every rank, an FMU adapter on its worker group) exchanges whole blocks exactly as
on one rank. ``get_state``/``set_state`` are this rank's part of the solver state (local arrays: restore on the same
ranks and partition). The lumen (1-D) holds no mesh and runs redundantly on every rank.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from colontwin.fmi.component import Block, BlockComponent, Scalar
from colontwin.manometry.sensor_interface import WALL_OUTPUTS, Catheter
from colontwin.manometry.sensors import N_SENSORS
from colontwin.transfer import NodeOrder


def ep_interface(n_nodes: int, n_u_s: int | None = None) -> list[Block | Scalar]:
    """ColonEP's blocks for a mesh of ``n_nodes`` nodes; ``n_u_s``: u_s's length when it is exchanged at other
    points than the nodes (the axial EP's nodes with the section mechanics, :mod:`colontwin.twin.axial`)."""
    return [Block("displacement", 3 * n_nodes, "input", "cm", "nodal displacement (x, y, z per node)"),
            Block("u_s", n_nodes if n_u_s is None else int(n_u_s), "output", None,
                  "SMC transmembrane potential at the nodes" if n_u_s is None else
                  "SMC transmembrane potential at the axial EP's nodes"),
            Block("u_s_sensor", N_SENSORS, "output", None, "u_s ring mean at the sensors"),
            Block("u_i_sensor", N_SENSORS, "output", None, "u_i ring mean at the sensors")]


def mechanics_interface(n_nodes: int, n_profile: int = 0, lumen_load: bool = False,
                        rest: tuple[float, float] = (0.0, 0.0), n_u_s: int | None = None) -> list[Block | Scalar]:
    """ColonMechanics' blocks and scalars for a mesh of ``n_nodes`` nodes (and ``r_profile`` at ``n_profile``
    lumen stations when there is a lumen; with ``lumen_load`` (two-way) also the input ``p_lumen_profile``).
    ``rest``: the rest inner and outer radius (cm), the start values of ``r_inner`` and ``r_profile``, ``r_outer``
    (what they read before the solver exists: a host may pass them on in the FMI initialization mode). ``n_u_s``: as
    :func:`ep_interface`."""
    if lumen_load and not n_profile:
        raise ValueError("parameter 'lumen_load' needs lumen stations (n_profile > 0)")
    r_i, r_o = (float(r) for r in rest)
    profile = [Block("r_profile", n_profile, "output", "cm", "deformed inner radius at the lumen stations", r_i)]
    if lumen_load:
        profile.append(Block("p_lumen_profile", n_profile, "input", "kPa",
                             "lumen pressure at the stations: a follower load on the inner wall, added to p0"))
    u_s = (Block("u_s", n_nodes, "input", None, "SMC potential at the nodes") if n_u_s is None else
           Block("u_s", int(n_u_s), "input", None, "SMC potential at the axial EP's nodes"))
    return [u_s, *(profile if n_profile else []),
            Block("displacement", 3 * n_nodes, "output", "cm", "nodal displacement (x, y, z per node)"),
            Block("p_sensor", N_SENSORS, "output", "kPa", "intraluminal pressure (Lame)"),
            Block("r_inner", N_SENSORS, "output", "cm", "deformed inner radius", r_i),
            Block("r_outer", N_SENSORS, "output", "cm", "deformed outer radius", r_o),
            Scalar("newton_iterations", 0, "int", "Newton iterations of the last step"),
            Scalar("skipped", False, "bool", "last solve skipped (rest state)")]


def lumen_interface(n_profile: int, r0: float) -> list[Block | Scalar]:
    """ColonLumen's blocks for ``n_profile`` stations of a lumen of rest radius ``r0`` (cm: the start value of
    ``r_profile``)."""
    return [Block("r_profile", n_profile, "input", "cm", "deformed inner radius at the stations", float(r0)),
            Block("p_profile", n_profile, "output", "kPa", "luminal pressure at the stations"),
            Block("p_sensor", N_SENSORS, "output", "kPa", "luminal pressure at the HRM sensors (catheter)"),
            Block("flow", n_profile, "output", "cm^3/s", "axial flow of the content at the stations")]


class EPDelegate:
    """What an EP block component hands to its solver ``self.ep`` (a :class:`colontwin.ep.EPSolver`): its time step,
    the step (H in substeps of dt, then ``self._publish()``), state (``set_state`` republishes) and closing."""

    @property
    def dt(self) -> float:
        """EP time step (s)."""
        return self.ep.dt

    def step(self, t: float, H: float) -> None:
        self.ep.advance(self.ep.t + H)
        self._publish()

    def get_state(self) -> dict:
        return self.ep.get_state()

    def set_state(self, state: dict) -> None:
        self.ep.set_state(state)
        self._publish()

    def close(self) -> None:
        if self.ep is not None:
            self.ep.close()
            self.ep = None


class EPComponent(EPDelegate, BlockComponent):
    """The two-layer SMC/ICC electrophysiology (:class:`colontwin.ep.EPSolver`) on ``geometry``.

    ``params``: the EP parameter group; ``warmup`` (s): EP-only entrainment from rest before t = 0 (cached on disk);
    ``sensor_z`` (cm): where ``u_s_sensor``/``u_i_sensor`` are sampled (ring means at mid-wall). Each ``step(t, H)``
    advances by H in substeps of ``dt`` (H a multiple of dt), reading ``displacement`` only with feedback."""

    def __init__(self, geometry, params: Mapping[str, Any], *, patch_enabled: bool, warmup: float,
                 sensor_z: np.ndarray, buffers: Mapping[str, np.ndarray] | None = None):
        from colontwin.ep import EPSolver
        from colontwin.sampling import PointSampler, ring_points

        self.ep = EPSolver.from_geometry(geometry, dict(params), patch_enabled=bool(patch_enabled))
        n = self.ep.V.dofmap.index_map.size_global
        super().__init__(ep_interface(n), buffers)
        self.nodes = NodeOrder(self.ep.V, n)
        self.perm = self.nodes.perm
        r_mid = geometry.inner_radius + 0.5 * geometry.wall_thickness
        self.sampler = PointSampler(self.ep.V, ring_points(np.asarray(sensor_z, dtype=float), r_mid))
        if warmup > 0:
            self.ep.warm_up(float(warmup))
        self._publish()

    def step(self, t: float, H: float) -> None:
        if self.ep.mechano_electric_feedback:
            self.ep.set_displacement(self.nodes.local(self.blocks["displacement"], 3))
        super().step(t, H)

    def _publish(self) -> None:
        self.nodes.gather(self.ep.u_s.x.array[: self.ep.n_nodes], self.blocks["u_s"])
        values = self.ep.sample(self.sampler)
        self.blocks["u_s_sensor"][:] = values["u_s"].mean(axis=1)
        self.blocks["u_i_sensor"][:] = values["u_i"].mean(axis=1)


class MechanicsDelegate:
    """What a mechanics block component hands to its solver ``self.mech`` (a
    :class:`colontwin.mechanics.MechanicsSolver` or the section's): the step and the start (both
    ``self.equilibrium()``), parameter updates, state (``set_state`` republishes the blocks through
    ``self._publish``) and closing.

    The wall is quasi-static (no inertia, no viscosity): its state at t is the equilibrium for the inputs at t, so a
    step from t by H is the solve for the inputs of t + H, and the start (``initialize``) is the solve for the inputs
    at the start time (the warmed-up EP's u_s, p0): the wall enters the first step in equilibrium with the EP's
    start state, not undeformed (docs/model/coupling.md, 'Start-up')."""

    def step(self, t: float, H: float) -> None:
        self.equilibrium()

    def initialize(self) -> None:
        self.equilibrium()

    def update_params(self, values: Mapping[str, Any]) -> None:
        self.mech.update_params(dict(values))
        if getattr(self, "activation_mean", None) is not None:  # what the section reads of a 3-D u_s follows gamma
            self.activation_mean.update(values)

    def get_state(self) -> dict:
        return self.mech.get_state()

    def set_state(self, state: dict) -> None:
        self.mech.set_state(state)
        self._publish()

    def close(self) -> None:
        if self.mech is not None:
            self.mech.close()
            self.mech = None

    def _publish_sensors(self) -> None:
        """The wall's readings into the blocks: ``p_sensor``, ``r_inner``, ``r_outer`` of ``self.sensors`` and
        ``r_profile`` of ``self.profile`` (when there is a lumen), both
        :class:`colontwin.manometry.sensor_interface.WallSensors` (the rest-state zeroing is theirs)."""
        m = self.sensors.measure()
        for name in WALL_OUTPUTS:
            self.blocks[name][:] = m[name]
        if self.profile is not None:
            self.blocks["r_profile"][:] = self.profile.r_profile()


class MechanicsComponent(MechanicsDelegate, BlockComponent):
    """Active-strain mechanics (:class:`colontwin.mechanics.MechanicsSolver`) and Lame manometry at ``sensor_z``
    (cm) on ``geometry``; ``params``: the mechanics and patch groups merged. A Newton failure (after the solver's
    own step cutting) raises :class:`colontwin.mechanics.MechanicsSolveError` and leaves the last converged state.

    ``z_profile`` (cm): the lumen stations where ``r_profile`` is sampled; ``lumen_load`` (two-way coupling): the
    input ``p_lumen_profile`` (kPa at those stations) is a follower pressure on the inner surface, linear in the
    reference z between the stations, added to p0 (:meth:`colontwin.mechanics.model.MechanicsModel.set_lumen_pressure`).
    ``fibres``: the fibre field (default: computed from the geometry, ``colontwin.fibres``)."""

    def __init__(self, geometry, params: Mapping[str, Any], *, sensor_z: np.ndarray,
                 z_profile: np.ndarray | None = None, lumen_load: bool = False, fibres=None,
                 buffers: Mapping[str, np.ndarray] | None = None):
        from colontwin.manometry import RingSensors
        from colontwin.mechanics import MechanicsSolver

        z_profile = np.zeros(0) if z_profile is None else np.asarray(z_profile, dtype=float)
        if lumen_load and not z_profile.size:
            raise ValueError("parameter 'lumen_load' needs the lumen stations 'z_profile'")
        if params.get("model", "full") != "full":  # the section: colontwin.twin.section
            raise ValueError(f"mechanics.model = {params['model']!r} is not the 3-D MechanicsComponent's")
        self.mech = MechanicsSolver.from_geometry(geometry, fibres, dict(params), lumen_load=bool(lumen_load))
        n = self.mech.V_us.dofmap.index_map.size_global
        self.z_profile, self.lumen_load = z_profile, bool(lumen_load)
        super().__init__(mechanics_interface(n, z_profile.size, self.lumen_load,
                                             (geometry.inner_radius, geometry.outer_radius)), buffers)
        self.nodes = NodeOrder(self.mech.V_us, n)
        self.perm = self.nodes.perm
        # r_profile is zeroed like a catheter at the rest state (the sensors are built before the first solve)
        self.sensors = RingSensors(self.mech, np.asarray(sensor_z, dtype=float), geometry.inner_radius,
                                   geometry.outer_radius)
        self.profile = (RingSensors(self.mech, z_profile, geometry.inner_radius, geometry.outer_radius)
                        if z_profile.size else None)
        self._publish()

    def equilibrium(self) -> None:
        """The wall for the current inputs (u_s, with two-way coupling p_lumen_profile), published."""
        if self.lumen_load:
            self.mech.model.set_lumen_pressure(self.z_profile, self.blocks["p_lumen_profile"])
        report = self.mech.solve(self.nodes.local(self.blocks["u_s"]))
        self.scalars["newton_iterations"] = int(report.iterations)
        self.scalars["skipped"] = bool(report.skipped)
        self._publish()

    def _publish(self) -> None:
        self.nodes.gather(self.mech.displacement_at_nodes(), self.blocks["displacement"])
        self._publish_sensors()


class LumenComponent(BlockComponent):
    """The luminal content (:class:`colontwin.lumen.LubricationLumen`) in the deformed lumen of a tube of ``length``
    (cm) and rest inner radius ``r0`` (cm), read at the HRM sensors ``sensor_z`` (cm): the catheter's reading.
    ``params``: the lumen parameter group. Each ``step(t, H)`` solves the lubrication equation for the wall radii
    ``r_profile`` at t + H (one tridiagonal solve, Newtonian). ``initialize()``: the content at rest in the lumen
    of the input ``r_profile`` (the wall's start state), so that the first step's dA/dt is the wall's motion from
    there (its start value, the rest radius r0, when the host sets none)."""

    def __init__(self, length: float, r0: float, params: Mapping[str, Any], *, sensor_z: np.ndarray,
                 buffers: Mapping[str, np.ndarray] | None = None):
        from colontwin.lumen import lumen_from_parameters

        self.length, self.params = float(length), dict(params)
        self.lumen = lumen_from_parameters(float(r0), self.params, length=self.length)
        self.z_profile = self.lumen.z
        super().__init__(lumen_interface(self.z_profile.size, r0), buffers)
        self.sensor_z = np.asarray(sensor_z, dtype=float)
        #: the catheter's reading (p_sensor) of the current lumen (``initialize`` replaces it)
        self.catheter = Catheter(self.sensor_z, lambda z: self.lumen.pressure_at(z))
        self._publish(None)

    def initialize(self) -> None:
        from colontwin.lumen import lumen_from_parameters

        self.lumen = lumen_from_parameters(self.blocks["r_profile"], self.params, length=self.length,
                                           t0=self.lumen.t)
        self._publish(None)

    def step(self, t: float, H: float) -> None:
        self._publish(self.lumen.step(self.blocks["r_profile"], H))

    def _publish(self, res) -> None:
        self.blocks["p_sensor"][:] = self.catheter.measure()["p_sensor"]
        self.blocks["p_profile"][:] = 0.0 if res is None else res.p
        self.blocks["flow"][:] = 0.0 if res is None else res.q

    def get_state(self) -> dict:
        return {"lumen": self.lumen.get_state(), "p_profile": self.blocks["p_profile"].copy(),
                "flow": self.blocks["flow"].copy()}

    def set_state(self, state: dict) -> None:
        self.lumen.set_state(state["lumen"])
        self.blocks["p_sensor"][:] = self.catheter.measure()["p_sensor"]
        self.blocks["p_profile"][:], self.blocks["flow"][:] = state["p_profile"], state["flow"]
