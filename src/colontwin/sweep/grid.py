"""The runs of a sweep: scenes times the Cartesian product of ``--grid SECTION.KEY=V1,V2,...``, each validated.

Every run is ``colontwin run SCENE`` with the common ``--set`` overrides, then its grid values (a key may not be in
both). Its folder is named by its values, ``KEY=V,KEY=V`` (the key without its section unless two grid keys share
it; the scene's name first when the sweep has several scenes). A run whose scene has the patch enabled gets a
healthy reference: the same scene and values with ``patch.patch_enabled = false`` and without the grid keys that act
only inside the patch (those named ``*patch*``), so the patch grid points on one mesh share one reference; its
folder is ``healthy`` (``healthy,KEY=V`` for the mesh's values). Every run, references included, is loaded by
:func:`colontwin.scenes.load` before anything is submitted: bad input is a :class:`colontwin.scenes.SceneError`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

from colontwin import scenes
from colontwin.sweep.errors import SweepError

REFERENCE = "healthy"


@dataclass(frozen=True)
class Axis:
    """One ``--grid SECTION.KEY=V1,V2`` axis: ``key`` is ``SECTION.KEY``, ``values`` TOML scalars, ``texts`` as
    given (for folder names and ``--set``)."""

    key: str
    texts: tuple[str, ...]

    @property
    def values(self) -> tuple:
        return tuple(scenes.parse_value(t) for t in self.texts)


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: its folder ``name``, ``scene`` (as given), the ``--set`` texts (common, then grid),
    the grid values by key, and the name of its healthy reference run (None: none)."""

    name: str
    scene: str
    sets: tuple[str, ...]
    values: dict[str, str] = field(default_factory=dict)
    reference: str | None = None
    role: str = "grid"  # "grid" or "reference"

    def as_dict(self) -> dict:
        return {"scene": self.scene, "sets": list(self.sets), "values": dict(self.values),
                "reference": self.reference, "role": self.role}

    @classmethod
    def from_dict(cls, name: str, d: dict) -> RunSpec:
        return cls(name, d["scene"], tuple(d["sets"]), dict(d["values"]), d.get("reference"), d.get("role", "grid"))


def parse_axis(text: str) -> Axis:
    """``SECTION.KEY=V1,V2,...`` -> :class:`Axis`; SweepError when the text does not have that shape."""
    lhs, eq, rhs = text.partition("=")
    section, dot, key = lhs.strip().partition(".")
    texts = tuple(v.strip() for v in rhs.split(","))
    if not eq or not dot or not section or not key or not all(texts):
        raise SweepError(f"--grid {text}: expected SECTION.KEY=V1,V2,... (e.g. --grid patch.mu_patch=1.25,2.5,5)")
    if len(set(texts)) != len(texts):
        raise SweepError(f"--grid {text}: a value given twice")
    return Axis(f"{section.strip()}.{key.strip()}", texts)


def _short_keys(axes: list[Axis]) -> dict[str, str]:
    """SECTION.KEY -> KEY, or SECTION.KEY where two axes share the KEY."""
    keys = [a.key.split(".", 1)[1] for a in axes]
    return {a.key: (k if keys.count(k) == 1 else a.key) for a, k in zip(axes, keys)}


def _folder(parts: list[str]) -> str:
    return ",".join(parts).replace("/", "_").replace(" ", "_")


def _load(scene: str, sets: tuple[str, ...]) -> scenes.Scene:
    return scenes.load(scene, [scenes.parse_set(t) for t in sets])


def validate(spec: RunSpec) -> None:
    """Load the run's scene with its overrides (SceneError on bad input)."""
    _load(spec.scene, spec.sets)


def check_ranks(specs: list[RunSpec], driver: str, k: int, preset: str = "quick") -> None:
    """SweepError naming the first run that cannot run on ``k > 1`` MPI ranks on ``preset``
    (:func:`colontwin.coupling.scene.serial_reason` of the run's plan)."""
    from colontwin.coupling.scene import serial_reason

    for spec in specs:
        scene = _load(spec.scene, spec.sets)
        why = serial_reason(scenes.resolve_plan(scene, preset), driver, k)
        if why:
            raise SweepError(f"--ranks {k}: run {spec.name}: {why}")


def plan(scene_args: list[str], axis_texts: list[str], sets: list[str]) -> list[RunSpec]:
    """The runs of ``scene_args`` x the grid ``axis_texts``, with the common ``sets`` (``SECTION.KEY=VALUE``
    texts), each validated (SceneError / SweepError); the healthy references first for each scene."""
    axes = [parse_axis(t) for t in axis_texts]
    dup = [k for k in {a.key for a in axes} if sum(a.key == k for a in axes) > 1]
    if dup:
        raise SweepError(f"--grid {dup[0]} given twice; give each key once with all its values")
    common = [scenes.parse_set(t) for t in sets]
    both = sorted({f"{o.section}.{o.key}" for o in common} & {a.key for a in axes})
    if both:
        raise SweepError(f"{both[0]} is both in --set and in --grid; give it in one of them")
    short = _short_keys(axes)
    runs: dict[str, RunSpec] = {}
    for scene_arg in scene_args:
        base = _load(scene_arg, tuple(sets))  # the scene with the common overrides (errors name the --set)
        prefix = [base.name] if len(scene_args) > 1 else []
        for combo in itertools.product(*(a.texts for a in axes)) if axes else [()]:
            values = dict(zip((a.key for a in axes), combo))
            grid_sets = tuple(f"{k}={v}" for k, v in values.items())
            scene = _load(scene_arg, (*sets, *grid_sets)) if axes else base
            name = _folder(prefix + [f"{short[k]}={v}" for k, v in values.items()]) if axes else base.name
            ref = None
            if scene.patch.patch_enabled and scene.run.mode == "coupled":
                ref = _reference(scene_arg, prefix, sets, values, short, runs)
            if name in runs:
                raise SweepError(f"scenes {runs[name].scene!r} and {scene_arg!r} would both write {name}/; "
                                 "give each scene once (a copy of a scene file under another name for variants)")
            runs[name] = RunSpec(name, scene_arg, (*sets, *grid_sets), values, ref)
    return sorted(runs.values(), key=lambda r: r.role != "reference")


def _reference(scene_arg: str, prefix: list[str], sets: list[str], values: dict[str, str], short: dict[str, str],
               runs: dict[str, RunSpec]) -> str:
    """The name of the healthy reference of a patch run (added to ``runs`` when new, validated)."""
    kept = {k: v for k, v in values.items() if "patch" not in k}
    name = _folder(prefix + [REFERENCE] + [f"{short[k]}={v}" for k, v in kept.items()])
    if name not in runs:
        ref_sets = (*(t for t in sets if "patch" not in t.partition("=")[0]), "patch.patch_enabled=false",
                    *(f"{k}={v}" for k, v in kept.items()))
        _load(scene_arg, ref_sets)
        runs[name] = RunSpec(name, scene_arg, ref_sets, kept, None, "reference")
    return name
