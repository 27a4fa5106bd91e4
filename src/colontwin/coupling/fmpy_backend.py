"""The FMI backend of the loop: FMUs of an SSP package, instantiated with fmpy, as :class:`~.loop.Stepper` objects.

:func:`load_system` reads the package (:func:`colontwin.fmi.ssp.read_ssd`): its components in order, their
parameter values, and its element-wise connections grouped back into block links. :class:`FmuStepper` wraps one
``FMU2Slave``: field blocks are exchanged through fmpy's ctypes entry points with preallocated buffers (one
``fmi2GetReal``/``fmi2SetReal`` per block), states with ``fmi2GetFMUstate``/``SetFMUstate`` (as bytes for a
checkpoint: ``fmi2SerializeFMUstate``/``DeSerializeFMUstate``), and a step that the
FMU refuses (fmi2Discard/fmi2Error) becomes :class:`~.loop.StepFailed` with the FMU's ``last_error``.
"""

from __future__ import annotations

import ctypes
import re
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from colontwin.coupling.loop import Link, StepFailed


def import_solvers_first() -> None:
    """Load PETSc (through dolfinx) before any FMU does: the measured work-around of pythonfmu hosts aborting at
    exit (docs/model.md, FMI); the FMUs also fix it themselves (``colontwin.fmi.lifecycle``)."""
    import dolfinx_solver  # noqa: F401

    import dolfinx  # noqa: F401


def _instantiate_reason(slave) -> str:
    """Why ``slave`` failed to instantiate: a failed fmi2Instantiate tells only a host with logging on (pythonfmu
    logs the slave's exception as FATAL), so instantiate once more with logging on and a logger that keeps the
    error messages."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )
    from fmpy.logging import addLoggerProxy

    kept: list[str] = []

    def keep(env, name, status, category, message):
        if status >= 3:  # fmi2Error, fmi2Fatal
            kept.append(" ".join(message.decode(errors="replace").split()))

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(keep)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(ctypes.byref(cb))
    try:
        slave.instantiate(callbacks=cb, loggingOn=True)
    except Exception:  # noqa: BLE001 - the expected outcome: it fails again, now with the reason logged
        return "; ".join(kept)
    slave.freeInstance()
    return "; ".join(kept) or "it instantiates on a second attempt"


class FmuStepper:
    """One instantiated co-simulation FMU with named, block-wise access to its Real variables."""

    def __init__(self, path: str | Path, instance_name: str, unzip_root: Path, *, label: str | None = None,
                 log: bool = False):
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave

        from colontwin.fmi.ssp import model_description

        self.path = Path(path)
        self.name = instance_name
        self.label = label or instance_name
        self.md = model_description(self.path)
        self.unzipdir = extract(str(self.path), unzipdir=str(unzip_root / instance_name))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance_name)
        try:
            self.slave.instantiate(loggingOn=log)
        except Exception as exc:  # noqa: BLE001 - fmpy says only "Failed to instantiate model"
            raise RuntimeError(f"{instance_name}: {self.path.name} failed to instantiate: "
                               f"{_instantiate_reason(self.slave) or exc}") from None
        self._blocks: dict[str, tuple[Any, Any, int]] = {}
        self._initializing = False

    def initialize(self, parameters: dict[str, Any], stop_time: float | None = None) -> None:
        """setupExperiment, the parameter values (only those the FMU declares as parameters), initialisation with
        the inputs' start values."""
        self.enter_initialization(parameters, stop_time)
        self.exit_initialization()

    def enter_initialization(self, parameters: dict[str, Any], stop_time: float | None = None) -> None:
        """setupExperiment, initialization mode, the parameter values (only those the FMU declares as parameters);
        the host may then set inputs before :meth:`exit_initialization`."""
        self.slave.setupExperiment(startTime=0.0, stopTime=stop_time)
        self.slave.enterInitializationMode()
        self._initializing = True
        for name, value in parameters.items():
            if name in self.vars and self.vars[name].causality == "parameter":
                self.set(name, value)

    def exit_initialization(self) -> None:
        """exitInitializationMode (the FMU builds its solver and its start state for the inputs set); RuntimeError
        with the FMU's ``last_error`` when it fails. Nothing once the FMU is out of initialization."""
        from fmpy.fmi1 import FMICallException

        if not self._initializing:
            return
        self._initializing = False
        try:
            self.slave.exitInitializationMode()
        except FMICallException as exc:
            raise RuntimeError(f"{self.name}: initialisation failed: {self.get('last_error') or exc}") from exc
        error = self.get("last_error") if "last_error" in self.vars else ""
        if error:  # last_error starts with the instance name already
            raise RuntimeError(error if error.startswith(f"{self.name}: ") else f"{self.name}: {error}")

    def block(self, name: str) -> tuple[Any, Any, int]:
        """ctypes value-reference array and value buffer for ``name[1..n]`` (cached)."""
        if name not in self._blocks:
            vrs, k = [], 1
            while f"{name}[{k}]" in self.vars:
                vrs.append(self.vars[f"{name}[{k}]"].valueReference)
                k += 1
            if not vrs:
                raise KeyError(f"{self.path.name} has no block {name}[1..n]")
            n = len(vrs)
            self._blocks[name] = ((ctypes.c_uint * n)(*vrs), (ctypes.c_double * n)(), n)
        return self._blocks[name]

    def get_block(self, name: str) -> np.ndarray:
        vr, buf, n = self.block(name)
        self.slave.fmi2GetReal(self.slave.component, vr, n, buf)
        return np.frombuffer(buf, dtype=np.float64, count=n).copy()

    def set_block(self, name: str, values: np.ndarray) -> None:
        vr, buf, n = self.block(name)
        values = np.ascontiguousarray(values, dtype=np.float64).ravel()
        if values.size != n:
            raise ValueError(f"{name}: expected {n} values, got {values.size}")
        ctypes.memmove(buf, values.ctypes.data, 8 * n)
        self.slave.fmi2SetReal(self.slave.component, vr, n, buf)

    def get(self, name: str) -> Any:
        v = self.vars[name]
        getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                  "Boolean": self.slave.getBoolean, "String": self.slave.getString}[v.type]
        value = getter([v.valueReference])[0]
        return value.decode(errors="replace") if isinstance(value, bytes) else value

    get_scalar = get

    def set(self, name: str, value: Any) -> None:
        if name not in self.vars:
            raise KeyError(f"{self.path.name} has no variable {name!r}")
        v = self.vars[name]
        if v.type == "Real":
            self.slave.setReal([v.valueReference], [float(value)])
        elif v.type == "Integer":
            self.slave.setInteger([v.valueReference], [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean([v.valueReference], [bool(value)])
        else:
            self.slave.setString([v.valueReference], [str(value)])

    def do_step(self, t: float, H: float) -> None:
        from fmpy.fmi1 import FMICallException

        try:
            self.slave.doStep(t, H)
        except FMICallException as exc:
            why = self.get("last_error") if "last_error" in self.vars else ""
            raise StepFailed(why or f"{self.name}: {exc}") from exc

    def save_state(self):
        return self.slave.getFMUstate()

    def restore_state(self, state) -> None:
        self.slave.setFMUstate(state)

    def free_state(self, state) -> None:
        self.slave.freeFMUstate(state)

    def _check_error(self, what: str) -> None:
        error = self.get("last_error") if "last_error" in self.vars else ""
        if error:
            raise RuntimeError(f"{self.name}: {what}: {error}")

    def dump_state(self) -> bytes:
        """The FMU's state as bytes (fmi2GetFMUstate + fmi2SerializeFMUstate), for a checkpoint."""
        state = self.slave.getFMUstate()
        try:
            data = self.slave.serializeFMUstate(state)
        finally:
            self.slave.freeFMUstate(state)
        self._check_error("serializing the FMU state")
        return data

    def load_state(self, data: bytes) -> None:
        """Set the state :meth:`dump_state` returned (fmi2DeSerializeFMUstate + fmi2SetFMUstate)."""
        state = self.slave.deSerializeFMUstate(bytes(data))
        try:
            self.slave.setFMUstate(state)
        finally:
            self.slave.freeFMUstate(state)
        self._check_error("restoring a serialized FMU state")

    def close(self) -> None:
        try:
            self.slave.terminate()
        finally:
            self.slave.freeInstance()


_ELEMENT = re.compile(r"^(.*)\[(\d+)\]$")


def block_links(connections: list[tuple[str, str, str, str]]) -> list[Link]:
    """Group element-wise connections ``a.x[i] -> b.y[i]`` (i = 1..n, all present) into block links."""
    groups: dict[tuple[str, str, str, str], list[int]] = {}
    for a, va, b, vb in connections:
        ma, mb = _ELEMENT.match(va), _ELEMENT.match(vb)
        if not (ma and mb and ma.group(2) == mb.group(2)):
            raise ValueError(f"connection {a}.{va} -> {b}.{vb} is not element i of one block to element i")
        groups.setdefault((a, ma.group(1), b, mb.group(1)), []).append(int(ma.group(2)))
    links = []
    for (a, xa, b, xb), idx in groups.items():
        if sorted(idx) != list(range(1, len(idx) + 1)):
            raise ValueError(f"connections {a}.{xa} -> {b}.{xb} do not cover the block 1..{max(idx)}")
        links.append(Link(a, xa, b, xb))
    return links


@dataclass
class FmuSystem:
    """The components of an SSP package, instantiated and in initialization mode, with their block links."""

    components: list[FmuStepper]
    links: list[Link]
    step_size: float | None
    workdir: Path
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)

    def close(self) -> None:
        for comp in self.components:
            try:
                comp.close()
            except Exception:  # noqa: BLE001 - a dead instance cannot terminate; keep closing the others
                pass
        shutil.rmtree(self.workdir, ignore_errors=True)


def load_system(ssp: str | Path, *, labels: dict[str, str] | None = None, stop_time: float | None = None,
                log: bool = False, overrides: dict[str, dict[str, Any]] | None = None) -> FmuSystem:
    """Instantiate the FMUs of ``ssp`` in the package's order and set its parameter values (then ``overrides``,
    component -> {name: value}) in initialization mode; ``labels`` name the components' timings. The FMUs stay in
    initialization mode: the loop leaves it (:meth:`colontwin.coupling.loop.CoupledLoop.initialize`, with the
    start values of the links)."""
    from colontwin.fmi.ssp import read_ssd

    import_solvers_first()
    desc = read_ssd(ssp)
    workdir = Path(tempfile.mkdtemp(prefix="colontwin-ssp-"))
    with zipfile.ZipFile(ssp) as z:
        z.extractall(workdir / "ssp")
    system = FmuSystem([], block_links(desc["connections"]), desc["step_size"], workdir)
    try:
        for comp in desc["components"]:
            name = comp["name"]
            values = {k: v for k, (_, v) in comp["parameters"].items()}
            values.update((overrides or {}).get(name, {}))
            stepper = FmuStepper(workdir / "ssp" / comp["source"], name, workdir / "fmus",
                                 label=(labels or {}).get(name), log=log)
            system.components.append(stepper)
            stepper.enter_initialization(values, stop_time)
            system.parameters[name] = values
    except BaseException:
        system.close()
        raise
    return system
