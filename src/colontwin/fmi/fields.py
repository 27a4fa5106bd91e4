"""FieldSlave: the physics-free base of colontwin's pythonfmu co-simulation slaves.

An adapter (``fmus/ColonEP.py``, ...) subclasses :class:`FieldSlave`, declares its interface in ``__init__`` and
implements the hooks; everything FMI is here or in FieldSlave's parts (declaring the interface:
:mod:`colontwin.fmi.declarations`; block-wise get/set: :mod:`colontwin.fmi.access`; the packed resources:
:mod:`colontwin.fmi.resources`; FMU state serialisation: :mod:`colontwin.fmi.state`):

* **field blocks**: ``register_field("u_s", N)`` declares the FMI 2.0 Reals ``u_s[1]..u_s[N]`` (1-based, flattened,
  contiguous value references) backed by one float64 buffer the adapter reads or writes with numpy.
  ``get_real``/``set_real`` serve a request that is one contiguous slice of a block with a single numpy slice
  (pythonfmu's own methods call one getter/setter per variable); any other request is gathered per block.
* **parameters** from a table of parameter descriptions (``register_parameters(table, group="ep", tunable=(...))``;
  anything with the attributes of :class:`ParameterSpec`, e.g. ``colontwin.parameters.Param``): FMI type from the
  kind (enum -> String), start = default, unit, min/max from the range; every value set is checked by ``check``; a
  rejected value is logged (fmi2Error category) and makes the next step fail.
* **constants** of the baked discretisation (``register_constant``) and scalar inputs/outputs (``register_scalar``);
  every slave has the String output ``last_error`` (pythonfmu forwards log messages only with debug logging on).
* **FMU state** (``fmi2GetFMUstate``/``SetFMUstate``/serialisation) holds the blocks, scalars, parameters, time and
  the solver's own fields from the adapter's ``solver_state()``, so setting a state really rolls a step back.
* **failures never escape**: pythonfmu turns a Python exception into fmi2Fatal *and* drops its references to the
  instance, which ``fmi2FreeInstance`` then drops a second time (use after free). Every FMI entry point here
  therefore catches, logs through the FMI logger and returns a well-formed value; ``do_step`` returns False
  (fmi2Discard) when the adapter's ``step`` raises. The host should then restore a saved FMU state.
* **lifetime**: no reference cycle through the slave (getters close over buffers, parameter setters hold a weak
  reference), so ``fmi2FreeInstance`` frees it at once; ``terminate`` calls the adapter's ``close()`` (destroy PETSc
  objects) and collects garbage; the pythonfmu exit-time heap corruption is prevented in ``__init__``
  (:mod:`colontwin.fmi.lifecycle`); solver work of all slaves in a process is serialised by ``SOLVER_LOCK``.

Hooks the adapter implements: ``setup()`` (build the solver; called at exitInitializationMode, when the fixed
parameters are known), ``step(t, h)`` (advance, raise on failure), ``parameters_changed(names)`` (tunable
parameters changed after setup), ``solver_state()``/``set_solver_state(s)`` (copies of the solver's fields),
``close()``.
"""

from __future__ import annotations

import gc
import sys
import threading
import traceback
from abc import abstractmethod
from pathlib import Path
from typing import Any

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

from colontwin.fmi import lifecycle
from colontwin.fmi import state as fmu_state
from colontwin.fmi.access import BlockAccess
from colontwin.fmi.declarations import InterfaceDeclarations
from colontwin.fmi.resources import Resources
from colontwin.fmi.variables import FieldBlock, ParameterSpec

#: Serialises solver work of all FieldSlaves of the process: a host may call instances from several threads
#: (libcosim steps them from a thread pool) and PETSc/dolfinx must not run concurrently in one process.
SOLVER_LOCK = threading.RLock()



class FieldSlave(BlockAccess, InterfaceDeclarations, Resources, Fmi2Slave):
    """Base of colontwin's FMUs; see the module docstring. Abstract: an adapter implements at least ``step``.

    pythonfmu instantiates the class of the slave script with the deepest MRO through Fmi2Slave, so importing
    FieldSlave into the script is fine. The script is re-executed at every fmi2Instantiate (pythonfmu's class
    lookup): keep its top level to imports and definitions."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.steps = 0
        self.blocks: dict[str, FieldBlock] = {}
        self.scalars: dict[str, Any] = {}
        self._vr_owner: list[int] = []  # value reference -> index into _block_list, -1 for a scalar
        self._block_list: list[FieldBlock] = []
        self._params: dict[str, Any] = {}
        self._param_info: dict[str, tuple[ParameterSpec, str, bool]] = {}
        self._rejected: dict[str, str] = {}
        self._dirty: set[str] = set()
        self._initialized = False
        self._setup_error: str | None = None
        self._state_error: str | None = None
        self._closed = False
        self._config: dict | None = None
        # pythonfmu forwards log messages only when the host enabled debug logging: keep the last failure readable.
        self.register_scalar("last_error", "", kind="string",
                             description="why the last failed call failed ('' after a successful step)")
        lifecycle.release_export_pystate(self.resources, self.modelName)
        lifecycle.track(self)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        # The module body executing this class statement (at import, and again at each fmi2Instantiate, where
        # pythonfmu re-executes the slave script): compensate pythonfmu's release of its namespace.
        frame = sys._getframe(1)
        while frame is not None and not (frame.f_code.co_name == "<module>"
                                         and frame.f_globals.get("__name__") == cls.__module__):
            frame = frame.f_back
        if frame is not None:
            lifecycle.hold_namespace(frame.f_globals)

    # --- hooks (the adapter overrides these) ---------------------------------------------------------------------

    def setup(self) -> None:
        """Build the solver from the parameter values (called once, at exitInitializationMode)."""

    @abstractmethod
    def step(self, current_time: float, step_size: float) -> None:
        """Advance the solver from ``current_time`` by ``step_size`` (s); raise on failure."""

    def parameters_changed(self, names: set[str]) -> None:
        """Tunable parameters ``names`` changed after setup; called before the next step."""

    def solver_state(self) -> dict:
        """Copies of the solver's own state (arrays, scalars) that the FMI variables do not hold."""
        return {}

    def set_solver_state(self, state: dict) -> None:
        """Restore what :meth:`solver_state` returned."""

    def close(self) -> None:
        """Release solver resources (PETSc objects: ``.destroy()``); called once, at terminate or exit."""

    # --- logging ---------------------------------------------------------------------------------------------------

    def log(self, msg: str, status: Fmi2Status = Fmi2Status.ok, category: str | None = None, debug=None):
        # The FMI 2.0 logger takes the message as a printf format: escape '%' so no host formats garbage.
        super().log(str(msg).replace("%", "%%"), status, category)

    def _report(self, where: str, exc: BaseException, status: Fmi2Status = Fmi2Status.error) -> str:
        frame = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
        at = f" (at {Path(frame[0].filename).name}:{frame[0].lineno})" if frame else ""
        if getattr(exc, "remote_at", None):  # raised again from a worker group (colontwin.fmi.remote)
            at = f" (at {exc.remote_at})"
        msg = f"{self.instance_name}: {where}: {type(exc).__name__}: {exc}{at}"
        self.log(msg, status)
        self.scalars["last_error"] = msg
        return msg

    # --- FMI entry points ------------------------------------------------------------------------------------------

    def _set_param(self, name: str, value: Any) -> None:
        p, _, tunable = self._param_info[name]
        try:
            value = p.check(value)
        except ValueError as exc:
            self._rejected[name] = str(exc)
            self.scalars["last_error"] = f"{self.instance_name}: rejected: {exc}; the next step will fail"
            self.log(self.scalars["last_error"], Fmi2Status.error)
            return
        self._rejected.pop(name, None)
        if value == self._params[name]:
            return
        if self._initialized and not tunable:
            self.log(f"{self.instance_name}: parameter {name!r} is fixed after initialisation; "
                     f"{value!r} ignored", Fmi2Status.error)
            return
        self._params[name] = value
        if self._initialized:
            self._dirty.add(name)

    def setup_experiment(self, start_time: float = 0.0, stop_time: float | None = None,
                         tolerance: float | None = None):
        self.time = float(start_time or 0.0)

    def enter_initialization_mode(self, *args):
        pass

    def exit_initialization_mode(self, *args):
        if self._initialized:
            return
        try:
            with SOLVER_LOCK:
                self.setup()
            self._initialized = True
        except Exception as exc:  # noqa: BLE001 - must not reach pythonfmu (see module docstring)
            self._setup_error = self._report("setup at exitInitializationMode failed", exc)

    def do_step(self, current_time: float, step_size: float) -> bool:
        refused = ("invalid parameter values: " + "; ".join(self._rejected.values()) if self._rejected
                   else self._setup_error or self._state_error)
        if refused:
            self.scalars["last_error"] = f"{self.instance_name}: step refused: {refused}"
            self.log(self.scalars["last_error"], Fmi2Status.discard)
            return False
        try:
            with SOLVER_LOCK:
                if not self._initialized:  # a host that skipped the initialisation mode
                    self.setup()
                    self._initialized = True
                if self._dirty:
                    names = set(self._dirty)
                    self.parameters_changed(names)
                    self._dirty -= names
                self.step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001
            self._report(f"step t = {current_time:.9g} s, h = {step_size:.6g} s failed "
                         "(restore a saved FMU state to retry)", exc, Fmi2Status.discard)
            return False
        self.time = current_time + step_size
        self.steps += 1
        self.scalars["last_error"] = ""
        return True

    def terminate(self):
        self._close_once()

    def _close_once(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            with SOLVER_LOCK:
                self.close()
                gc.collect()
        except Exception as exc:  # noqa: BLE001
            self._report("close at terminate failed", exc)


    def _get_fmu_state(self) -> dict:
        try:
            return {
                "time": self.time, "steps": self.steps, "initialized": self._initialized,
                "blocks": {b.name: b.values.copy() for b in self._block_list if b.variability != "constant"},
                "scalars": fmu_state.copy_tree(self.scalars), "params": dict(self._params),
                "dirty": sorted(self._dirty),
                "solver": self._locked_solver_state() if self._initialized else None,
            }
        except Exception as exc:  # noqa: BLE001
            return {"invalid": self._report("fmi2GetFMUstate failed", exc)}

    def _locked_solver_state(self) -> dict:
        with SOLVER_LOCK:
            return fmu_state.copy_tree(self.solver_state())

    def _set_fmu_state(self, state: dict) -> None:
        try:
            if "invalid" in state:
                raise ValueError(f"the state was not captured: {state['invalid']}")
            for name, values in state["blocks"].items():
                self.blocks[name].values[:] = values
            self.scalars.update(fmu_state.copy_tree(state["scalars"]))
            changed = {n for n, v in state["params"].items() if self._params.get(n) != v}
            self._params.update(state["params"])
            self.time, self.steps = float(state["time"]), int(state["steps"])
            if self._initialized:
                self._dirty |= changed | set(state["dirty"])
                if state["solver"] is not None:
                    with SOLVER_LOCK:
                        self.set_solver_state(fmu_state.copy_tree(state["solver"]))
            self._state_error = None
        except Exception as exc:  # noqa: BLE001
            self._state_error = self._report("fmi2SetFMUstate failed; set a valid state to go on", exc)

    @staticmethod
    def _fmu_state_to_bytes(state: dict) -> bytes:
        return fmu_state.dumps(state)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict:
        try:
            return fmu_state.loads(data)
        except Exception as exc:  # noqa: BLE001
            return {"invalid": f"fmi2DeSerializeFMUstate failed: {type(exc).__name__}: {exc}"}

    # --- class-level facts for the builder ---------------------------------------------------------------------

    @classmethod
    def supports_state(cls) -> bool:
        """True when the adapter saves its solver's own fields (so canGetAndSetFMUstate may be declared)."""
        return cls.solver_state is not FieldSlave.solver_state and \
            cls.set_solver_state is not FieldSlave.set_solver_state
