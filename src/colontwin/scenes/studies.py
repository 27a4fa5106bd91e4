"""The studies a scene may run instead of the twin: the paper's appendix tests as catalogue scenes.

A study scene says ``[run] mode = NAME`` with NAME a key of :data:`STUDIES`; its settings are the section ``[NAME]``
(the table of :data:`STUDIES`), and it reads only the sections its :class:`Study` lists (``reads``) and the run keys
it lists (``run_keys``): setting any other section or run key is an error, as is a study section in a scene that
does not run that study. A key ``quick_KEY`` is the value of ``KEY`` under ``--quick`` (``--preset quick``).

The studies run their solvers in process (no FMU): ``colontwin.studies``. Units as everywhere: cm, s, kPa,
degrees.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from colontwin.parameters import Param, _table


@dataclass(frozen=True)
class ListParam(Param):
    """A non-empty list of numbers (``kind`` 'int_list' or 'real_list', each entry within ``lo``/``hi`` and, when
    ``choices`` is given, one of them) or of strings (``kind`` 'enum_list': each one of ``choices``); entries unique."""

    def check(self, value: Any) -> Any:
        if not isinstance(value, (list, tuple)) or not value:
            raise ValueError(f"parameter {self.name!r} must be a non-empty list, got {value!r}")
        if self.kind == "enum_list":
            bad = [v for v in value if v not in self.choices]
            if bad:
                raise ValueError(f"parameter {self.name!r}: entries must be among {self.choices}, got {bad[0]!r}")
            out = list(value)
        else:
            entry = Param(self.name, None, self.unit, self.doc, self.lo, self.hi, self.lo_open, self.hi_open,
                          "int" if self.kind == "int_list" else "real")
            out = []
            for v in value:
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ValueError(f"parameter {self.name!r}: entries must be numbers, got {v!r}")
                out.append(entry.check(v))
            if self.choices and any(v not in self.choices for v in out):
                bad = next(v for v in out if v not in self.choices)
                raise ValueError(f"parameter {self.name!r}: entries must be among {self.choices}, got {bad!r}")
        if len(set(out)) != len(out):
            raise ValueError(f"parameter {self.name!r}: an entry is given twice in {list(value)!r}")
        return out


# Appendix A, Fig. A3: the CV of the entrained slow wave on the 2-D axial section, against the mesh.
CONDUCTION_VELOCITY = _table(
    ListParam("n", [50, 100, 150, 200, 250, 300, 350, 400, 450], "-", "axial subdivisions N of the 50 cm section "
              "(N x N/10 square cells of right-diagonal triangles, h = 50/N cm): multiples of 10", lo=10,
              kind="int_list"),
    ListParam("quick_n", [50, 70, 100], "-", "N under --quick", lo=10, kind="int_list"),
    Param("quick_t_end", 600.0, "s", "simulated time from rest under --quick (the scene's is run.t_end; an explicit "
          "--t-end wins): the CV at z = 20-30 cm settles by ~500 s (docs/model/scenes.md)", lo=0, lo_open=True),
    Param("z_a", 20.0, "cm", "first probe on the mid-line (the wave's upstroke there)", lo=0, hi=50),
    Param("z_b", 30.0, "cm", "second probe on the mid-line, z_b > z_a: CV = (z_b - z_a) / delay", lo=0, hi=50),
    Param("n_last", 3, "-", "the CV is the mean over the last n_last waves reaching z_b", lo=1, kind="int"),
)

# Appendix B, Fig. B1: homogeneous uniaxial tension of a cube, FE against the semi-analytic solution.
CALIBRATION_UNIAXIAL = _table(
    ListParam("sets", ["max", "min"], "-", "Table B1 parameter sets (colontwin.mechanics.analytic.TABLE_B1)",
              kind="enum_list", choices=("max", "min")),
    ListParam("beta", [90.0, 0.0], "deg", "load angle from the longitudinal fibres: 90 (load along the "
              "circumferential fibres n_c) and/or 0 (along n_l)", kind="real_list", choices=(90.0, 0.0)),
    Param("stretch_max", 1.5, "-", "largest stretch along the load", lo=1, lo_open=True, hi=3),
    Param("n_fe", 5, "-", "FE points, evenly spaced in (1, stretch_max]", lo=1, hi=50, kind="int"),
    Param("n_analytic", 26, "-", "points of the semi-analytic curve in [1, stretch_max]", lo=2, hi=1000, kind="int"),
    Param("element", "P1P1", "-", "FE pair of the cube (the solution is homogeneous: P1/P1 is exact)",
          kind="enum", choices=("P1P1", "P2P1")),
    Param("cells", 2, "-", "cube subdivisions per edge (n x n x n cubes of 6 tetrahedra, 1 cm edge)", lo=1, hi=16,
          kind="int"),
)

# Appendix B, Fig. B2: inflation of a short tube with clamped ends, pressure against outer radius.
CALIBRATION_INFLATION = _table(
    Param("length", 3.5, "cm", "tube length", lo=0, lo_open=True),
    Param("inner_radius", 2.5, "cm", "reference inner radius R_i", lo=0, lo_open=True),
    Param("wall_thickness", 0.5, "cm", "reference wall thickness", lo=0, lo_open=True),
    Param("p_max", 2.0, "kPa", "largest luminal pressure p0 (ramped from 0)", lo=0, lo_open=True, hi=10),
    Param("n_pressures", 11, "-", "pressures evenly spaced in [0, p_max] (p0 = 0 included)", lo=2, hi=200,
          kind="int"),
    Param("quick_n_pressures", 3, "-", "n_pressures under --quick", lo=2, hi=200, kind="int"),
    Param("n_r", 2, "-", "radial cells of the structured tube", lo=1, hi=16, kind="int"),
    Param("n_theta", 32, "-", "circumferential cells", lo=8, hi=256, kind="int"),
    Param("n_z", 8, "-", "axial cells", lo=1, hi=128, kind="int"),
)


@dataclass(frozen=True)
class Study:
    """One study: which solver it runs (``kind`` 'ep' or 'mechanics'), its settings table, the scene sections it
    reads besides its own and ``[run]`` (``reads``), the run keys it reads besides ``mode`` (``run_keys``)."""

    kind: str
    table: dict[str, Param]
    reads: tuple[str, ...]
    run_keys: tuple[str, ...]
    doc: str


STUDIES: dict[str, Study] = {
    "conduction_velocity": Study("ep", CONDUCTION_VELOCITY, ("ep",), ("t_end",),
                                 "EP alone on the 2-D section, CV against N (Appendix A)"),
    "calibration_uniaxial": Study("mechanics", CALIBRATION_UNIAXIAL, (), (),
                                  "uniaxial tension, Table B1 sets (Appendix B)"),
    "calibration_inflation": Study("mechanics", CALIBRATION_INFLATION, ("mechanics",), (),
                                   "inflation of a clamped tube, Table B2 = [mechanics] (Appendix B)"),
}


def _where(scene, section: str, key: str) -> str:
    where = scene.origin(section, key)
    return "default" if where is None else ("scene file" if where == scene.source else where)


def _whole(a: float, b: float) -> bool:
    n = round(a / b)
    return n >= 1 and abs(a - n * b) <= 1e-9 * abs(a)


def problem(scene) -> str | None:
    """What breaks the study rules of the module docstring or a study's own checks (the message names the key and
    where it was set; the caller raises it as a SceneError), None when nothing does. A scene that runs no study may
    not set a study's section."""
    mode = scene.run.mode
    study = STUDIES.get(mode)
    set_keys = [(s, k) for s, keys in scene.origins.items() for k in keys]
    if study is None:
        for s, k in set_keys:
            if s in STUDIES:
                return (f"{s}.{k} ({_where(scene, s, k)}) is a setting of the {s} study, which runs only with "
                        f"run.mode = '{s}' (this scene: run.mode = '{mode}', {_where(scene, 'run', 'mode')})")
        return None
    reads = [mode, *study.reads]
    for s, k in set_keys:
        if (s == "run" and k not in ("mode", *study.run_keys)) or s not in ("run", *reads):
            what = ", ".join(f"[{r}]" for r in reads) + "".join(f", run.{k}" for k in study.run_keys)
            return (f"{s}.{k} ({_where(scene, s, k)}) does not apply: run.mode = '{mode}' "
                    f"({_where(scene, 'run', 'mode')}) runs the {mode} study, which reads {what} only")
    settings = scene.section(mode)
    if mode == "conduction_velocity":
        for key in ("n", "quick_n"):
            bad = [n for n in getattr(settings, key) if n % 10]
            if bad:
                return (f"{mode}.{key} = {getattr(settings, key)} ({_where(scene, mode, key)}): N = {bad[0]} "
                        f"gives N/10 = {bad[0] / 10:g} transverse cells; N must be a multiple of 10")
        if settings.z_b <= settings.z_a:
            return (f"{mode}.z_b = {settings.z_b:g} cm ({_where(scene, mode, 'z_b')}) must lie downstream "
                    f"of {mode}.z_a = {settings.z_a:g} cm ({_where(scene, mode, 'z_a')})")
        dt = float(scene.ep.dt)
        for sec, key in (("run", "t_end"), (mode, "quick_t_end")):
            t = float(scene.section(sec).values[key])
            if not _whole(t, dt):
                return (f"{sec}.{key} = {t:g} s ({_where(scene, sec, key)}) is not a whole number of EP "
                        f"steps ep.dt = {dt:g} s ({_where(scene, 'ep', 'dt')})")
        if bool(scene.ep.mechano_electric_feedback):
            return (f"ep.mechano_electric_feedback = true ({_where(scene, 'ep', 'mechano_electric_feedback')})"
                    f": the {mode} study runs EP alone, without a displacement; switch it off")
    if mode == "calibration_inflation" and scene.origin("mechanics", "p0") is not None:
        return (f"mechanics.p0 ({_where(scene, 'mechanics', 'p0')}) does not apply: the {mode} study "
                f"ramps p0 from 0 to {mode}.p_max")
    return None
