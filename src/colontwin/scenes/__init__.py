"""Scenes: the paper's numerical experiments as TOML data files, validated against ``colontwin.parameters``.

A scene file has an optional ``description`` and the sections of :func:`sections`: ``[geometry]`` (patch shape:
``r_min``, ``r_max``, ``thickness``, ``center_z``, ``center_angle``), one section per parameter group of
``colontwin.parameters.GROUPS`` (``[ep]``, ``[mechanics]``, ``[patch]``, ...: overrides of the group of the same name)
``[run]`` (the coupled-run settings in :data:`RUN`) and the sections of the studies (:data:`STUDIES`: a scene with
``[run] mode = NAME`` runs the study NAME in process, with the settings of section ``[NAME]``). Anything else is an error naming the file and the key.
``load`` takes a catalogue name (``catalogue/``) or a path, and overrides (``--set``) checked by the same code; it
also checks the run settings against the EP time step (:meth:`Scene.validate_run`) so that no driver starts a run
that would fail once the FMUs are built.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

from colontwin.parameters import SECTION_MODELS, ParameterSet
from colontwin.scenes import studies
from colontwin.scenes.overrides import Override, as_overrides, parse_set, parse_value
from colontwin.scenes.plan import RunPlan, resolve_plan
from colontwin.scenes.schema import (
    GEOMETRY,
    GEOMETRY_KEYS,
    RUN,
    SceneError,
    _suggest,
    check_entry,
    check_section,
    sections,
)
from colontwin.scenes.studies import STUDIES, Study

__all__ = ["CATALOGUE", "GEOMETRY", "GEOMETRY_KEYS", "RUN", "STUDIES", "Override", "RunPlan", "Scene", "SceneError",
           "Study", "catalogue", "describe", "load", "parse_set", "parse_value", "resolve_plan", "sections"]

log = logging.getLogger(__name__)

CATALOGUE = Path(__file__).with_name("catalogue")

REL_TOL = 1e-9  # relative tolerance of "H is a multiple of dt"


@dataclass(frozen=True)
class Scene:
    """A validated scene.

    ``geometry`` holds the patch-shape overrides only (``PatchSpec(**geometry)``); ``sections`` maps every section
    (geometry, each parameter group, run) to its resolved :class:`ParameterSet`; ``origins`` maps section -> key ->
    where a non-default value was set (the scene file's path or e.g. ``--set run.H=0.2``)."""

    name: str
    description: str
    geometry: dict[str, float]
    sections: dict[str, ParameterSet]
    source: str
    raw: dict[str, Any] = field(default_factory=dict, repr=False)
    origins: dict[str, dict[str, str]] = field(default_factory=dict, repr=False)

    # The sections the solvers read by name (the parameter groups and run); any other section (a group added later) by
    # attribute or section().
    @property
    def ep(self) -> ParameterSet:
        return self.sections["ep"]

    @property
    def mechanics(self) -> ParameterSet:
        return self.sections["mechanics"]

    @property
    def patch(self) -> ParameterSet:
        return self.sections["patch"]

    @property
    def lumen(self) -> ParameterSet:
        return self.sections["lumen"]

    @property
    def run(self) -> ParameterSet:
        return self.sections["run"]

    def __getattr__(self, name: str) -> Any:
        if not name.startswith("_"):
            secs = self.__dict__.get("sections") or {}
            if name in secs:
                return secs[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def section(self, name: str) -> ParameterSet:
        """The resolved values of section ``name`` (``geometry``: the full patch shape, defaults included)."""
        try:
            return self.sections[name]
        except KeyError:
            raise KeyError(f"scene {self.name} has no section [{name}]{_suggest(name, self.sections)}; "
                           f"sections: {', '.join(self.sections)}") from None

    def origin(self, section: str, key: str) -> str | None:
        """Where ``section.key`` was set (scene file path or override), None when it has its default."""
        return self.origins.get(section, {}).get(key)

    @property
    def study(self) -> Study | None:
        """The study this scene runs (``[run] mode`` names one of :data:`STUDIES`), None for the twin's modes."""
        return STUDIES.get(self.run.mode)

    def study_settings(self, preset: str = "default") -> dict[str, Any]:
        """The settings of the scene's study, ``quick_KEY`` taking the place of ``KEY`` under the quick preset
        (the ``quick_*`` keys themselves dropped); with ``run_keys`` (``t_end``) the run's value too, where
        ``quick_t_end`` applies under the quick preset unless ``run.t_end`` was set by an override."""
        if self.study is None:
            raise ValueError(f"scene {self.name} runs no study (run.mode = {self.run.mode!r})")
        values = self.section(self.run.mode).as_dict()
        for key in self.study.run_keys:
            values.setdefault(key, self.run.values[key])
            where = self.origin("run", key)
            if where is not None and where != self.source:
                values.pop(f"quick_{key}", None)  # an explicit --set / --t-end wins over the quick value
        out = {k: v for k, v in values.items() if not k.startswith("quick_")}
        if preset == "quick":
            out.update({k[len("quick_"):]: v for k, v in values.items() if k.startswith("quick_")})
        return out

    def mechanics_params(self) -> dict[str, Any]:
        """Mechanics and patch groups merged, as the mechanics solver takes them."""
        return {**self.mechanics.as_dict(), **self.patch.as_dict()}

    def patch_spec(self):
        """The patch shape (``colontwin.geometry.PatchSpec``) with this scene's overrides."""
        from colontwin.geometry import PatchSpec

        return PatchSpec(**self.geometry)

    def validate_run(self) -> list[str]:
        """Check the run settings against the EP time step; raise SceneError, return (and log) the warnings.

        Errors: ``H`` not a multiple of ``ep.dt`` (1e-9 relative), ``t_end < H``, ``mode = 'ep_only'`` with
        mechano-electric feedback; for a study (or a study's section in a scene that runs none), the rules of
        :func:`colontwin.scenes.studies.problem` instead. Warnings: ``H / 2**max_halvings``
        not a multiple of ``dt`` (a step halved that often would not be a whole number of EP steps), ``t_end`` not
        a whole number of steps ``H``."""
        trouble = studies.problem(self)
        if trouble is not None:
            raise SceneError(f"scene {self.name}: {trouble}")
        if self.study is not None:
            return []  # a study reads none of the coupled-run settings checked below
        run, dt = self.run, float(self.ep.dt)
        H, t_end, halvings = float(run.H), float(run.t_end), int(run.max_halvings)

        def said(section: str, key: str, value: float, unit: str = "s") -> str:
            where = self.origin(section, key)
            where = "default" if where is None else ("scene file" if where == self.source else where)
            return f"{section}.{key} = {value:g} {unit} ({where})"

        n = _multiple(H, dt)
        if n is None:
            lo, hi = max(1, math.floor(H / dt)) * dt, math.ceil(H / dt) * dt
            near = f"{lo:g} s" if math.isclose(lo, hi) else f"{lo:g} s or {hi:g} s"
            raise SceneError(f"scene {self.name}: {said('run', 'H', H)} is not a multiple of {said('ep', 'dt', dt)}"
                             f": H / dt = {H / dt:.6g}, the nearest multiples are {near}")
        if t_end < H * (1 - REL_TOL):
            raise SceneError(f"scene {self.name}: {said('run', 't_end', t_end)} is shorter than one communication "
                             f"step {said('run', 'H', H)}")
        if self.mechanics.model == "axisymmetric" and (self.patch.patch_enabled or self.ep.mechano_electric_feedback):
            what = "patch.patch_enabled" if self.patch.patch_enabled else "ep.mechano_electric_feedback"
            raise SceneError(f"scene {self.name}: mechanics.model = 'axisymmetric' is the (r, z) model of a tube "
                             f"without a patch and without feedback: set {what} = false")
        if self.mechanics.model in SECTION_MODELS and run.fmu_ranks > 1:
            raise SceneError(f"scene {self.name}: mechanics.model = {self.mechanics.model!r} (the (r, z) section) runs "
                             f"on one rank: set run.fmu_ranks = 1 (it is {run.fmu_ranks})")
        if self.mechanics.model == "window" and run.mode != "ep_only":
            from colontwin.mechanics.window import window_bounds
            from colontwin.scenes.plan import TUBE_LENGTH

            try:
                window_bounds(self.patch_spec(), float(self.mechanics.window_margin), TUBE_LENGTH)
                if self.mechanics.window_mirror:
                    from colontwin.mechanics.window import mirror_plane

                    mirror_plane(self.patch_spec())
            except ValueError as exc:
                raise SceneError(f"scene {self.name}: mechanics.model = 'window': {exc}") from None
        if run.mode == "ep_only" and bool(self.ep.mechano_electric_feedback):
            where = [self.origin(s, k) for s, k in (("run", "mode"), ("ep", "mechano_electric_feedback"))]
            where = ["scene file" if w == self.source else w or "default" for w in where]
            raise SceneError(f"scene {self.name}: run.mode = 'ep_only' ({where[0]}) runs EP alone, without the "
                             f"displacement that ep.mechano_electric_feedback = true ({where[1]}) reads; switch one "
                             "of them off")
        try:  # the solvers' own limits (EP explicit-reaction dt, F_a invertible), before anything is built
            from colontwin.ep.solver import check_dt
            from colontwin.mechanics.model import check_active_range, split_params

            check_dt(self.ep.as_dict(), self.ep.reaction_patch_factor if self.patch.patch_enabled else 1.0)
            if run.mode != "ep_only":
                check_active_range(*split_params(self.mechanics_params()))
        except ValueError as exc:
            raise SceneError(f"scene {self.name}: {exc}") from None
        warnings = []
        if halvings and _multiple(H / 2**halvings, dt) is None:
            k = max(j for j in range(halvings + 1) if _multiple(H / 2**j, dt) is not None)
            warnings.append(f"scene {self.name}: H / 2**max_halvings = {H:g} / 2**{halvings} = {H / 2**halvings:g} s "
                            f"is not a multiple of ep.dt = {dt:g} s, so a step halved more than {k} time(s) is not "
                            f"a whole number of EP steps (set run.max_halvings = {k}, or make H a multiple of "
                            f"2**max_halvings * dt = {2**halvings * dt:g} s)")
        if _multiple(t_end, H) is None:
            warnings.append(f"scene {self.name}: run.t_end = {t_end:g} s is not a whole number of communication "
                            f"steps H = {H:g} s (t_end / H = {t_end / H:.6g})")
        for w in warnings:
            log.warning(w)
        return warnings


def _multiple(a: float, b: float) -> int | None:
    """``n`` when ``a = n b`` (n >= 1) to ``REL_TOL`` relative, else None."""
    n = round(a / b)
    return n if n >= 1 and abs(a - n * b) <= REL_TOL * abs(a) else None


def catalogue() -> dict[str, str]:
    """Scene name -> one-line description, for every file in the catalogue."""
    out = {}
    for path in sorted(CATALOGUE.glob("*.toml")):
        out[path.stem] = str(tomllib.loads(path.read_text()).get("description", ""))
    return out


def _find(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.is_file():
        return path
    if not path.suffix and path.name == str(name_or_path) and (CATALOGUE / f"{path.name}.toml").is_file():
        return CATALOGUE / f"{path.name}.toml"
    names = sorted(p.stem for p in CATALOGUE.glob("*.toml"))
    raise SceneError(f"no scene {str(name_or_path)!r}{_suggest(str(name_or_path), names)}: not a file and not in "
                     f"the catalogue ({', '.join(names)})")


def load(name_or_path: str | Path,
         overrides: Mapping[str, Mapping[str, Any]] | Iterable[Override] | None = None) -> Scene:
    """Load and validate a scene by catalogue name or file path.

    ``overrides``: a mapping section -> {key: value}, or :class:`Override` objects (``parse_set``), applied after the
    file in order and checked by the same code. Raises :class:`SceneError` (a ValueError) naming the file or the
    override, the section and the key; logs the warnings of :meth:`Scene.validate_run`."""
    path = _find(name_or_path)
    where = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{where}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{where}: cannot read: {exc}") from None
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise SceneError(f"{where}: description must be a string, got {description!r}")

    values: dict[str, dict[str, Any]] = {}
    origins: dict[str, dict[str, str]] = {}
    for section, entries in raw.items():
        if section == "description":
            continue
        if not isinstance(entries, dict):
            homes = [s for s, table in sections().items() if section in table]
            hint = f"; put it under [{homes[0]}]" if homes else ""
            raise SceneError(f"{where}: key {section!r} is not inside a section{hint}")
        check_section(section, where)
        for key, value in entries.items():
            values.setdefault(section, {})[key] = check_entry(section, key, value, where)
            origins.setdefault(section, {})[key] = where
    merged = copy.deepcopy(raw)
    for o in as_overrides(overrides):
        values.setdefault(o.section, {})[o.key] = check_entry(o.section, o.key, o.value, o.where)
        origins.setdefault(o.section, {})[o.key] = o.where
        merged.setdefault(o.section, {})[o.key] = o.value

    resolved = {name: ParameterSet(name, {k: values.get(name, {}).get(k, p.check(p.default)) for k, p in table.items()})
                for name, table in sections().items()}
    scene = Scene(path.stem, description, dict(values.get("geometry", {})), resolved, where, merged, origins)
    scene.validate_run()
    return scene


def _toml(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def describe(scene: Scene) -> str:
    """The resolved scene as TOML (every section and value; ``# *`` marks a value not at its default and says where
    it was set), so one can see what will run, or save it as a scene file. The sections of the studies the scene
    does not run are left out; a study scene shows only what its study reads."""
    lines = [f"# scene {scene.name}: {scene.source}", "# '# *' marks a value set by the scene or an override",
             f"description = {_toml(scene.description)}"]
    study = scene.study
    for name, table in sections().items():
        if name in STUDIES and name != scene.run.mode:
            continue  # the settings of a study this scene does not run
        if study is not None and name not in ("run", scene.run.mode, *study.reads):
            continue  # a section the study does not read (setting it would be an error)
        lines += ["", f"[{name}]"]
        ps = scene.section(name)
        for key, param in table.items():
            if study is not None and name == "run" and key not in ("mode", *study.run_keys):
                continue
            value = ps.values[key]
            unit = "" if param.unit == "-" else f"{param.unit}; "
            where = scene.origin(name, key)
            mark = ""
            if where is not None:
                src = "scene" if where == scene.source else where
                mark = f"* {src}, default {_toml(param.check(param.default))}; "
            lines.append(f"{key} = {_toml(value)}  # {mark}{unit}{param.doc}")
    return "\n".join(lines) + "\n"
