"""Declaring a :class:`~colontwin.fmi.fields.FieldSlave`'s FMI interface (in the adapter's ``__init__``) and reading
it (adapter side): field blocks ``name[1..N]`` backed by one float64 buffer, scalars, constants of the baked
discretisation, and parameters from a table of :class:`~colontwin.fmi.variables.ParameterSpec` (FMI type from the
kind, start = default, unit, min/max from the range; every value set is checked, a rejected one makes the next step
fail).
"""

from __future__ import annotations

import weakref
from typing import Any, Iterable, Mapping

import numpy as np
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Variability

from colontwin.fmi.variables import CAUSALITY, KIND, REAL, VARIABILITY, FieldBlock, ParameterSpec, fmi_unit, readonly


class InterfaceDeclarations:
    """Mixin of FieldSlave: needs ``blocks``, ``scalars``, ``_vr_owner``, ``_block_list``, ``_params``,
    ``_param_info``, ``_set_param`` and pythonfmu's ``register_variable``."""

    # --- declaring the interface (call in the adapter's __init__) ------------------------------------------------

    def _register(self, var, owner: int) -> int:
        self.register_variable(var, nested=False)
        if var.value_reference != len(self._vr_owner):
            raise RuntimeError("value references are not sequential")
        self._vr_owner.append(owner)
        return var.value_reference

    def _check_name(self, name: str) -> None:
        if name in self.blocks or name in self.scalars or name in self._params:
            raise ValueError(f"FMI variable {name!r} declared twice")

    def register_field(self, name: str, size: int, *, causality: str = "output", start: Any = 0.0,
                       unit: str | None = None, description: str | None = None,
                       variability: str | None = None) -> np.ndarray:
        """Declare ``name[1..size]`` and return its buffer (float64, length ``size``, filled with ``start``).

        ``causality``: "input", "output", "parameter" or "local"; ``variability`` defaults to "continuous"
        ("fixed" for parameters); an output block with variability "constant" is a constant array."""
        self._check_name(name)
        size = int(size)
        if size < 1:
            raise ValueError(f"field {name!r} needs at least one element, got size {size}")
        variability = variability or ("fixed" if causality == "parameter" else "continuous")
        values = np.zeros(size, dtype=np.float64)
        values[:] = start
        index = len(self._block_list)
        caus, var = CAUSALITY[causality], VARIABILITY[variability]
        initial = Fmi2Initial.exact if variability == "constant" else None
        settable = causality in ("input", "parameter") and variability != "constant"
        vr0 = len(self._vr_owner)
        for i in range(size):
            desc = None if description is None else f"{description} ({i + 1}/{size})"
            v = REAL(f"{name}[{i + 1}]", causality=caus, variability=var, initial=initial, description=desc,
                      unit=fmi_unit(unit), getter=lambda a=values, i=i: a[i],
                      setter=(lambda x, a=values, i=i: a.__setitem__(i, x)) if settable else readonly(name))
            self._register(v, index)
        block = FieldBlock(name, size, vr0, values, causality, variability, list(range(vr0, vr0 + size)))
        self._block_list.append(block)
        self.blocks[name] = block
        return values

    def register_scalar(self, name: str, value: Any, *, causality: str = "output", kind: str = "real",
                        unit: str | None = None, description: str | None = None,
                        variability: str | None = None) -> None:
        """Declare one scalar variable held in ``self.scalars[name]`` (kind "real", "int", "bool", "string")."""
        self._check_name(name)
        if variability is None:
            variability = "continuous" if kind == "real" else "discrete"
            if causality == "parameter":
                variability = "fixed"
        settable = causality in ("input", "parameter") and variability != "constant"
        self.scalars[name] = value
        initial = Fmi2Initial.exact if variability == "constant" else None
        kw = {"unit": fmi_unit(unit)} if kind == "real" else {}
        v = KIND[kind](name, causality=CAUSALITY[causality], variability=VARIABILITY[variability],
                        initial=initial, description=description,
                        getter=lambda s=self.scalars, n=name: s[n],
                        setter=(lambda x, s=self.scalars, n=name: s.__setitem__(n, x)) if settable
                        else readonly(name), **kw)
        self._register(v, -1)

    def register_constant(self, name: str, value: Any, *, unit: str | None = None,
                          description: str | None = None) -> None:
        """A constant output describing the baked discretisation: an array becomes the block ``name[1..n]``."""
        if isinstance(value, (list, tuple, np.ndarray)):
            self.register_field(name, len(value), causality="output", variability="constant", start=value,
                                unit=unit, description=description)
            return
        kind = ("bool" if isinstance(value, (bool, np.bool_)) else "int" if isinstance(value, (int, np.integer))
                else "string" if isinstance(value, str) else "real")
        if kind == "real":
            value = float(value)
        self.register_scalar(name, value, causality="output", kind=kind, unit=unit, description=description,
                             variability="constant")

    def register_parameters(self, table: Mapping[str, ParameterSpec], names: Iterable[str] | None = None, *,
                            tunable: Iterable[str] = (), group: str = "custom") -> None:
        """Declare the parameters of ``table`` (name -> :class:`ParameterSpec`) under ``group``.

        ``names`` selects some (default: all); the ones in ``tunable`` may change between steps, the others are
        fixed after initialisation; :meth:`parameter_values` returns a group's current values."""
        tunable = set(tunable)
        selected = list(table) if names is None else list(names)
        unknown = (set(selected) | tunable) - set(table)
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)} in group {group!r}")
        ref = weakref.ref(self)
        for name in selected:
            p = table[name]
            self._check_name(name)
            value = p.check(p.default)
            self._params[name] = value
            self._param_info[name] = (p, group, name in tunable)
            kw = {"min": p.lo, "max": p.hi} if p.kind in ("real", "int") else {}
            if p.kind == "real":
                kw["unit"] = fmi_unit(p.unit)
            description = p.doc if fmi_unit(p.unit) is None else f"{p.doc} [{p.unit}]"
            if p.kind == "enum":
                description += f" (one of: {', '.join(p.choices)})"
            v = KIND[p.kind](name, causality=Fmi2Causality.parameter,
                              variability=Fmi2Variability.tunable if name in tunable else Fmi2Variability.fixed,
                              initial=Fmi2Initial.exact, description=description,
                              getter=lambda d=self._params, n=name: d[n],
                              setter=lambda x, n=name: ref()._set_param(n, x), **kw)
            self._register(v, -1)

    # --- reading the interface (adapter side) --------------------------------------------------------------------

    def field(self, name: str) -> np.ndarray:
        """The buffer of block ``name`` (read inputs, write outputs in place)."""
        return self.blocks[name].values

    def param(self, name: str) -> Any:
        """Current (validated) value of parameter ``name``."""
        return self._params[name]

    def parameter_values(self, group: str) -> dict[str, Any]:
        """Current (validated) values of the parameters registered under ``group``."""
        return {n: v for n, v in self._params.items() if self._param_info[n][1] == group}
