#!/usr/bin/env python
"""Build the twin's co-simulation FMUs and SSP package.

    python build_fmus.py [--preset quick|default|fine] [--scene FILE_OR_NAME] [--out fmus/] [--force] [--no-ssp]
    python build_fmus.py --toy [--out DIR]

Writes ``ColonEP.fmu`` and ``ColonMechanics.fmu`` (from the slave scripts ``fmus/ColonEP.py`` and
``fmus/ColonMechanics.py``; a script not written yet is reported and skipped) with the preset's mesh packed in both,
and, when both exist, ``ColonTwin.ssp`` (SystemStructure.ssd naming both FMUs, every field connection, the scene's
parameter values). Up-to-date FMUs (same build stamp) are reused unless ``--force``. ``--toy`` builds the test FMU
``ToyField.fmu`` (tests/fmus/ToyField.py) and ``ToyChain.ssp`` (two toys, A.T -> B.q). Which scripts and resources
make up the twin is listed in ``colontwin.twin.specs`` (``colon_specs``, from the run plan
``colontwin.scenes.resolve_plan``). Every FMU is checked with ``fmpy.validation.validate_fmu``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent


def build_toy(out: Path, n_nodes: int = 64) -> list[Path]:
    from colontwin.fmi.build import build_fmu
    from colontwin.fmi.ssp import Component, field_connections, write_ssp

    fmu = build_fmu(ROOT / "tests" / "fmus" / "ToyField.py", out, config={"n_nodes": n_nodes, "length": 1.0})
    comps = [Component("A", fmu, {"q0": 1.0}), Component("B", fmu, {"q0": 0.0, "kappa": 0.5})]
    ssp = write_ssp(out / "ToyChain.ssp", comps, field_connections("A", "T", "B", "q", n_nodes), step_size=0.01,
                    stop_time=1.0, name="ToyChain")
    return [fmu, ssp]


def build_twin(out: Path, preset: str, scene_arg: str | None, force: bool, ssp: bool) -> list[Path]:
    from colontwin.fmi.build import ensure_fmu
    from colontwin.scenes import load, resolve_plan
    from colontwin.twin.specs import colon_specs, colon_ssp

    scene = None if scene_arg is None else load(scene_arg)
    plan = resolve_plan(scene, preset)  # no scene: the bare FMUs (EP and mechanics, their defaults)
    built = {}
    for spec in colon_specs(ROOT / "fmus", plan, scene):
        if not spec.script.is_file():
            print(f"skipped {spec.name}: {spec.script.relative_to(ROOT)} does not exist yet")
            continue
        t0 = time.perf_counter()
        built[spec.name] = ensure_fmu(spec, out, force)
        print(f"{built[spec.name]}  ({time.perf_counter() - t0:.1f} s)")
    paths = list(built.values())
    if ssp and len(built) == len(plan.components):
        paths.append(colon_ssp(built, out / "ColonTwin.ssp", plan))
        print(paths[-1])
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="quick", choices=("quick", "default", "fine"),
                        help="discretisation preset baked into the FMUs (default: quick)")
    parser.add_argument("--scene", help="scene file or catalogue name (patch shape, parameter values in the SSP)")
    parser.add_argument("--out", type=Path, default=ROOT / "fmus", help="output folder (default: fmus/)")
    parser.add_argument("--toy", action="store_true", help="build the test FMU ToyField.fmu and ToyChain.ssp")
    parser.add_argument("--force", action="store_true", help="rebuild even when the FMUs are up to date")
    parser.add_argument("--no-ssp", action="store_true", help="do not write the SSP package")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.toy:
        for path in build_toy(args.out):
            print(path)
        return 0
    paths = build_twin(args.out, args.preset, args.scene, args.force, not args.no_ssp)
    return 0 if paths else 1


if __name__ == "__main__":
    sys.exit(main())
