"""The one definition of every model parameter: default, unit, admissible range, meaning.

The solvers (``colontwin.ep``, ``colontwin.mechanics``), the scene validator and the FMU variable lists all read this
table, so a parameter's default or range is changed here and nowhere else.

Defaults are the paper's: Table 1 (electrophysiology), Table tm/T2 (passive mechanics), Table 2 (active strain).
Potentials are dimensionless (0..1), lengths cm, times s, stresses kPa, angles degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping


@dataclass(frozen=True)
class Param:
    """One scalar parameter.

    ``lo``/``hi`` are bounds; ``lo_open``/``hi_open`` make them strict. ``kind`` is ``"real"``, ``"int"``,
    ``"bool"`` or ``"enum"`` (then ``choices`` lists the admissible strings).
    """

    name: str
    default: Any
    unit: str
    doc: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    kind: str = "real"
    choices: tuple[str, ...] = ()
    why: str = ""  # why the range is what it is, added to an out-of-range error

    def check(self, value: Any) -> Any:
        """Return ``value`` converted to the parameter's kind, or raise ValueError naming the parameter."""
        if self.kind == "bool":
            if isinstance(value, (bool, int)) and value in (0, 1, True, False):
                return bool(value)
            raise ValueError(f"parameter {self.name!r} must be a boolean, got {value!r}")
        if self.kind == "enum":
            if value not in self.choices:
                raise ValueError(f"parameter {self.name!r} must be one of {self.choices}, got {value!r}")
            return value
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"parameter {self.name!r} must be a number, got {value!r}") from None
        if not math.isfinite(x):
            raise ValueError(f"parameter {self.name!r} must be finite, got {value!r}")
        unit = "" if self.unit == "-" else f" {self.unit}"
        why = f" ({self.why})" if self.why else ""
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            op = ">" if self.lo_open else ">="
            raise ValueError(f"parameter {self.name!r} must be {op} {self.lo}{unit}, got {x}{why}")
        if self.hi is not None and (x > self.hi or (self.hi_open and x == self.hi)):
            op = "<" if self.hi_open else "<="
            raise ValueError(f"parameter {self.name!r} must be {op} {self.hi}{unit}, got {x}{why}")
        if self.kind == "int":
            if x != int(x):
                raise ValueError(f"parameter {self.name!r} must be an integer, got {value!r}")
            return int(x)
        return x


def _table(*params: Param) -> dict[str, Param]:
    return {p.name: p for p in params}


# --- electrophysiology: Table 1 (two-layer SMC/ICC model, eqs. 5-6) --------------------------------------------
EP = _table(
    Param("k_s", 10.0, "1/s", "SMC cubic reaction rate", lo=0, lo_open=True),
    Param("a_s", 0.06, "-", "SMC excitation threshold", lo=0, hi=1, lo_open=True, hi_open=True),
    Param("beta_s", 0.0, "-", "SMC recovery offset"),
    Param("lambda_s", 8.0, "-", "SMC recovery coupling factor", lo=0),
    Param("eps_s", 0.15, "1/s", "SMC recovery rate", lo=0, lo_open=True),
    Param("alpha_s", 1.0, "-", "SMC gap-junction coupling sign/scale: F_s = alpha_s D_si (u_i - u_s)"),
    Param("D_si", 0.3, "1/s", "SMC<-ICC gap-junction coupling strength", lo=0),
    Param("D_s", 0.4, "cm^2/s", "SMC diffusivity (isotropic)", lo=0),
    Param("k_i", 7.0, "1/s", "ICC cubic reaction rate", lo=0, lo_open=True),
    Param("a_i", 0.5, "-", "ICC threshold", lo=0, hi=1, lo_open=True, hi_open=True),
    Param("beta_i", 0.5, "-", "ICC recovery offset (Table 1 prints it as a second beta_s)"),
    Param("lambda_i", 8.0, "-", "ICC recovery coupling factor", lo=0),
    Param("alpha_i", -1.0, "-", "ICC gap-junction coupling sign/scale: F_i = alpha_i D_is (u_i - u_s)"),
    Param("D_is", 0.3, "1/s", "ICC<-SMC gap-junction coupling strength", lo=0),
    Param("D_i", 0.04, "cm^2/s", "ICC diffusivity (isotropic)", lo=0),
    # eps_i(z): the ICC recovery rate (intrinsic frequency) falls linearly from the proximal end (z = 0).
    # Defaults (docs/model/ep.md): intrinsic 0-D frequency of a coupled SMC/ICC node 6.05 cpm at z = 0, 5.40 cpm at
    # z = L; the tube locks to the proximal frequency in about 500 s and the SMC conducts everywhere.
    Param("eps_i_proximal", 0.08, "1/s", "ICC recovery rate eps_i at z = 0", lo=0, lo_open=True),
    Param("eps_i_distal", 0.057, "1/s", "ICC recovery rate eps_i at z = L", lo=0, lo_open=True),
    Param("D_patch_factor", 1.0, "-", "diffusivity factor inside the patch (D^p = f_D D)", lo=0),
    Param("reaction_patch_factor", 1.0, "-", "factor on the reaction terms inside the patch", lo=0),
    Param("dt", 0.1, "s", "EP time step (stability limit colontwin.ep.solver.max_stable_dt)", lo=0, lo_open=True),
    Param("scheme", "strang", "-", "EP time scheme (colontwin.ep.solver): 'strang' (second order: RK4 reaction over "
          "dt/2, Crank-Nicolson diffusion, RK4 over dt/2) or 'paper' (eq. 18: explicit Euler reaction, implicit Euler "
          "diffusion, first order)", kind="enum", choices=("strang", "paper")),
    Param("mechano_electric_feedback", False, "-", "pull diffusion back with the deformation (D J C^-1)", kind="bool"),
    Param("mass_lumping", False, "-", "lumped (vertex-rule) instead of consistent mass matrix", kind="bool"),
    # a discretisation choice, not a model change (docs/model/coupling.md, 'EP on its own mesh'); the presets are
    # colontwin.geometry.PRESETS (not imported here: this table has no dolfinx)
    Param("mesh_preset", "same", "-", "geometry preset of the EP mesh ('same': the mechanics mesh); u_s is "
          "interpolated to the mechanics nodes each step (colontwin.twin.transfer); 'axial': the EP on the tube's "
          "axis, exact where it does not depend on the angle (colontwin.twin.axial); 'window': the axial EP and a 3-D "
          "EP of the mechanics' window around a patch that changes the EP (colontwin.ep.window; mechanics.model = "
          "'window')", kind="enum", choices=("same", "quick", "default", "fine", "axial", "window")),
    Param("axial_cells", 1600, "-", "P1 cells of the axial EP mesh over the tube length (mesh_preset = 'axial' or "
          "'window'; baked into the FMUs at build time)", lo=1, kind="int"),
    # the window EP's mesh (mesh_preset = 'window'; baked at build time): docs/benchmarks/ep_window.md
    Param("window_mesh_size", 0.125, "cm", "the window EP's cell size along z and around (mesh_preset = 'window')",
          lo=0, lo_open=True),
    Param("window_layers", 4, "-", "the window EP's cells through the wall (mesh_preset = 'window')", lo=2,
          kind="int"),
    Param("window_overlap", 0.5, "cm", "the window EP's end zones, where the axial EP's state is imposed "
          "(mesh_preset = 'window')", lo=0, lo_open=True),
    Param("window_distal", 100.0, "cm", "how far the window EP reaches past the mechanics' window distally, at most to "
          "the tube's distal end (the default: the patch's wake does not decay within 10 cm, docs/benchmarks/ep_window.md; "
          "mesh_preset = 'window')", lo=0),
)

#: why alpha < 1: the singular F_a (eq. 3); the literal activation's tighter limit is checked with gamma_max
_F_A = ("F_a = I - gamma alpha n (x) n is singular where 1 - gamma alpha = 0, and the smooth gamma tends to 1; "
        "the literal one reaches 2.95 with Table 2 and is checked against its own maximum")

# --- passive mechanics: Table tm (= Table T2), energy of eq. 7-9 -----------------------------------------------
MECHANICS = _table(
    Param("mu", 2.5, "kPa", "isotropic Neo-Hookean stiffness, Psi_iso = mu (I1 - 3)", lo=0, lo_open=True),
    Param("k1_l", 5.43, "kPa", "longitudinal SMC fibre stiffness", lo=0),
    Param("k2_l", 1.19, "-", "longitudinal SMC fibre exponent", lo=0, lo_open=True),
    Param("k1_c", 0.78, "kPa", "circumferential SMC fibre stiffness", lo=0),
    Param("k2_c", 0.02, "-", "circumferential SMC fibre exponent", lo=0, lo_open=True),
    Param("k1_d", 3.65, "kPa", "helical collagen (d1, d2) stiffness", lo=0),
    Param("k2_d", 0.31, "-", "helical collagen (d1, d2) exponent", lo=0, lo_open=True),
    Param("theta", 39.5, "deg", "helical collagen angle from the circumferential direction", lo=0, hi=90),
    # active strain: Table 2 and eqs. 2-4
    Param("alpha_c", 0.2, "-", "circumferential contraction amplitude", lo=0, hi=1, hi_open=True, why=_F_A),
    Param("alpha_l", 0.2, "-", "longitudinal contraction amplitude", lo=0, hi=1, hi_open=True, why=_F_A),
    Param("beta1", 10.0, "-", "activation shape parameter 1", lo=0, lo_open=True),
    Param("beta2", 10.0, "-", "activation shape parameter 2", lo=0, lo_open=True),
    Param("V_th", 0.5, "-", "activation threshold on u_s (Table 2: 50 % of the upstroke)", lo=0, hi=1),
    Param("activation", "smooth", "-", "gamma(V): 'smooth' (monotone, in [0,1)) or 'literal' (eq. 4 as printed)",
          kind="enum", choices=("smooth", "literal")),
    Param("p0", 0.0, "kPa", "luminal follower pressure on the inner surface (positive inflates)"),
    Param("zeta_stab", 0.01, "-", "P1/P1 pressure stabilisation of eq. 16: zeta = zeta_stab h_K^2 / (2 mu) (cm^2/kPa)",
          lo=0),
    Param("element", "P2P1", "-", "displacement/pressure pair: 'P2P1' (paper) or 'P1P1' (stabilised)",
          kind="enum", choices=("P2P1", "P1P1")),
    Param("solver", "default", "-", "named nonlinear-solver configuration (colontwin.mechanics.configurations): "
          "'default' (GMRES on the lagged LU for re-solves), 'paper' (full Newton, a fresh LU every iteration), 'chord' "
          "(the lagged LU as the Jacobian), 'matfree' (default's GMRES on the Jacobian's action, no "
          "Jacobian matrix between factorisations) or 'fieldsplit' (FGMRES + Schur fieldsplit with GAMG, no LU)",
          kind="enum", choices=("default", "paper", "chord", "matfree", "fieldsplit")),
    Param("skip_tolerance", 0.0, "-", "a solve is skipped (the state kept) when max |u_s - u_s of the last solve| <= "
          "skip_tolerance and p0 is unchanged; 0: never skip", lo=0),
    Param("quadrature_degree", 0, "-", "quadrature degree of the mechanics forms; 0: the element's default (3 for "
          "P2/P1, 2 for P1/P1; docs/model.md, mechanics: q = 3 is not converged, the reference uses 4)",
          kind="int", lo=0, hi=8),
    Param("fibre_switch_width", 0.0, "-", "width eps of a smoothed tension-only fibre switch (a model change, "
          "docs/model.md, mechanics); 0: the exact (I4 - 1)_+ of eq. 8", lo=0, hi=0.1),
    Param("model", "full", "-", "mechanics model: 'full' (3-D), 'axisymmetric' (the (r, z) section: scenes without "
          "a patch or feedback, one rank) or 'window' (the section and a 3-D window around the patch, one rank; "
          "docs/model.md, mechanics)", kind="enum", choices=("full", "axisymmetric", "window")),
    Param("section_cells", 4, "-", "models 'axisymmetric' and 'window': cells through the wall of the (r, z) section "
          "(square cells along z; 4: 0.084, 8: 0.015 rel L2 of the Lame map from 16, docs/benchmarks.md)",
          kind="int", lo=1, hi=64),
    Param("window_margin", 2.5, "cm", "model 'window': the window's length past the patch's axial edge on each side "
          "(the patch's stress effect decays to 1 % within 2.5 cm, docs/benchmarks/mechanics_window.md)", lo=0),
    Param("window_cells", 6, "-", "model 'window': P2/P1 tetrahedral layers through the wall (6: the patch front's "
          "fastest level within 5 % of the patch reference, docs/benchmarks/patch_window.md)", kind="int", lo=1, hi=16),
    Param("window_mesh_size", 0.125, "cm", "model 'window': the window's cell size along z", lo=0.02, hi=1.0),
    Param("window_aspect", 8.0, "-", "model 'window': the window's cell size around the tube over its size along z",
          lo=1.0, hi=32.0),
    Param("window_mirror", False, "-", "model 'window': mesh and solve only the half of the window on one side of the "
          "patch's mirror plane (through the axis and the patch centre; the patch's angle a multiple of 90 deg), "
          "u . n = 0 on the cut faces (docs/model.md, mechanics)", kind="bool"),
)

#: the mechanics parameters that place and mesh the 3-D window (``model = 'window'``, colontwin.twin.window)
WINDOW_KEYS = ("window_margin", "window_cells", "window_mesh_size", "window_aspect", "window_mirror")
#: the mechanics models that hold the (r, z) section of the whole tube (one rank; ``section_cells`` applies)
SECTION_MODELS = ("axisymmetric", "window")

# --- the bio-printed patch (Section 4.1) -----------------------------------------------------------------------
PATCH = _table(
    Param("patch_enabled", True, "-", "give the patch its own properties (False: host material and EP)", kind="bool"),
    Param("mu_patch", 2.5, "kPa", "patch Neo-Hookean stiffness mu_p", lo=0, lo_open=True),
    Param("alpha_patch_factor", 1.0, "-", "factor on alpha_c, alpha_l inside the patch", lo=0, hi=1),
)

# --- luminal content: lubrication flow (colontwin.lumen; defaults and sources in docs/model/lumen.md) -------------
LUMEN = _table(
    Param("coupling", "one_way", "-", "lumen coupling: 'off', 'one_way' (wall -> lumen) or 'two_way' (lumen "
          "pressure loads the wall)", kind="enum", choices=("off", "one_way", "two_way")),
    Param("time_scheme", "euler", "-", "the wall's rate dA/dt over a communication step: 'euler' (backward "
          "difference, first order in H, the volume balanced per step to round-off) or 'bdf2' (variable-step BDF2 "
          "of the last three radii, second order in H; docs/model/lumen.md)", kind="enum", choices=("euler", "bdf2")),
    Param("viscosity", 1.0, "Pa s", "content viscosity (power law: apparent viscosity at shear_rate_ref)",
          lo=0, lo_open=True),
    Param("rheology", "newtonian", "-", "'newtonian' or 'power_law' (shear-thinning for flow_index < 1)",
          kind="enum", choices=("newtonian", "power_law")),
    Param("flow_index", 1.0, "-", "power-law flow index n (1 = Newtonian)", lo=0, lo_open=True),
    Param("shear_rate_ref", 1.0, "1/s", "shear rate at which the power law's apparent viscosity is 'viscosity'",
          lo=0, lo_open=True),
    Param("catheter_radius", 0.15, "cm", "radius of the concentric manometry catheter (0: none)", lo=0),
    Param("h_min", 0.01, "cm", "gap below which a ring counts as occluded (conductance floor)", lo=0, lo_open=True),
    Param("p_proximal", 0.0, "kPa", "reservoir pressure of an open proximal end / start pressure of a closed one"),
    Param("p_distal", 0.0, "kPa", "reservoir pressure of an open distal end / start pressure of a closed one"),
    Param("proximal_end", "open", "-", "'open' (reservoir) or 'closed' (compliant chamber)", kind="enum",
          choices=("open", "closed")),
    Param("distal_end", "open", "-", "'open' (reservoir) or 'closed' (compliant chamber)", kind="enum",
          choices=("open", "closed")),
    Param("proximal_compliance", 0.0, "cm^3/kPa", "compliance of a closed proximal end (0: rigid)", lo=0),
    Param("distal_compliance", 0.0, "cm^3/kPa", "compliance of a closed distal end (0: rigid)", lo=0),
    Param("n_profile", 100, "-", "number of lumen stations (cell centres) over the tube length", lo=2, kind="int"),
    # two-way coupling: the (mechanics, lumen) pair iterated to a fixed point in the lumen pressure each step H
    Param("acceleration", "iqn-ils", "-", "two-way: accelerator of the wall-lumen fixed point, 'iqn-ils', 'aitken' "
          "or 'none' (plain Gauss-Seidel)", kind="enum", choices=("iqn-ils", "aitken", "none")),
    Param("coupling_tol", 1e-4, "-", "two-way: relative tolerance, ||p_new - p|| <= coupling_tol ||p_new|| over "
          "the stations", lo=0, lo_open=True, hi=1),
    Param("coupling_atol", 1e-5, "kPa", "two-way: absolute tolerance on the RMS pressure change over the stations",
          lo=0),
    Param("coupling_max_iter", 50, "-", "two-way: coupling iterations per step before the step counts as failed",
          lo=1, kind="int"),
)

#: The EP-only entrainment before coupling: a run setting (``[run] warmup``, ``colontwin.scenes.RUN``) that ColonEP
#: also declares (FMU parameter ``warmup``), defined once here, below both.
WARMUP = Param("warmup", 550.0, "s", "EP-only run before coupling (the paper entrains the ICC for 550 s); cached on "
               "disk, keyed by mesh and EP parameters", lo=0)

GROUPS: dict[str, dict[str, Param]] = {"ep": EP, "mechanics": MECHANICS, "patch": PATCH, "lumen": LUMEN}


@dataclass
class ParameterSet:
    """Validated values of one group, attribute access: ``ps.D_s``."""

    group: str
    values: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> Any:
        try:
            return self.__dict__["values"][name]
        except KeyError:
            raise AttributeError(name) from None

    def as_dict(self) -> dict[str, Any]:
        return dict(self.values)


def resolve(group: str, overrides: Mapping[str, Any] | None = None) -> ParameterSet:
    """Defaults of ``group`` updated by ``overrides``; unknown names and out-of-range values raise ValueError."""
    table = GROUPS[group]
    overrides = dict(overrides or {})
    unknown = set(overrides) - set(table)
    if unknown:
        raise ValueError(f"unknown {group} parameter(s): {sorted(unknown)}; known: {sorted(table)}")
    values = {name: p.check(overrides.get(name, p.default)) for name, p in table.items()}
    return ParameterSet(group, values)
