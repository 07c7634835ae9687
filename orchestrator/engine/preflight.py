"""The check of a system's parameter values before a run: each component of the project's
FMUs is configured in this process by its own slave class, exactly as the FMU does at the
end of its Initialization Mode, so that a value the FMU would refuse (a negative thrust
limit, an unknown trajectory, a parameter file that is a FIFO) is refused before any FMU
is loaded and before any result folder is created.

The same configured slaves give the in-process loop its models
(:func:`auv_cosim.engine.runner.inprocess_setup`). Components of FMUs the project
does not build (in an SSP file of another origin) are left to their FMU.
"""
from __future__ import annotations

import importlib
import math
from pathlib import Path
from typing import Any, Mapping

from .build import FMUS
from .master import MasterError, VariableInfo, VariableSource, read_variables
from .system import Component, SystemDescription

#: The range of an FMI Integer (fmi2Integer is a 32-bit signed integer).
_INT32 = (-2**31, 2**31 - 1)


class ParameterCheckError(MasterError):
    """A component's parameter value is refused by its FMU's own checks."""


def slave_class(fmu: str) -> type | None:
    """The slave class of one of the project's FMUs (by model name), or None."""
    for spec in FMUS:
        if spec.name == fmu:
            return getattr(importlib.import_module(f"auv_cosim.fmus.{spec.module}"), spec.name)
    return None


def declared_variables(fmu: str) -> dict[str, VariableInfo] | None:
    """The variables of one of the project's FMUs (by model name) as its slave class declares
    them, which is what its model description lists (value reference = declaration index),
    read without building it; None for an FMU that is not one of the project's."""
    cls = slave_class(fmu)
    if cls is None:
        return None
    declared = cls.PARAMETERS + cls.INPUTS + cls.OUTPUTS
    return {v.name: VariableInfo(v.name, vr, v.type, v.causality, v.unit or "") for vr, v in enumerate(declared)}


def declared_or_read(others: Mapping[str, Path] | None = None) -> VariableSource:
    """The variables of the project's FMUs from their declarations (nothing built), and of
    the other FMUs (``others``: model name -> file) from their model descriptions."""
    files = dict(others or {})

    def variables_of(comp: Component) -> dict[str, VariableInfo]:
        declared = declared_variables(comp.fmu)
        if declared is not None:
            return declared
        if comp.fmu not in files:
            raise MasterError(f"{comp.name}: {comp.fmu} is not one of this project's FMUs and no file was given")
        return read_variables(files[comp.fmu])[1]
    return variables_of


def _typed(slave: Any, comp: Component, name: str, value: Any) -> None:
    where = f"{comp.name} ({comp.fmu}): parameter {name}"
    vr = slave._by_name.get(name)
    if vr is None or slave._decl[vr].causality != "parameter":
        raise ParameterCheckError(f"{where}: {comp.fmu} has no such parameter")
    kind = slave._decl[vr].type
    ok = {"Real": isinstance(value, (int, float)) and not isinstance(value, bool),
          "Integer": isinstance(value, int) and not isinstance(value, bool) and _INT32[0] <= value <= _INT32[1],
          "Boolean": isinstance(value, bool), "String": isinstance(value, str)}[kind]
    if not ok:
        raise ParameterCheckError(f"{where} = {value!r}: must be a{'n' if kind == 'Integer' else ''} {kind}"
                                  + (" (32-bit)" if kind == "Integer" else ""))
    if kind == "Real":
        if not math.isfinite(float(value)):
            raise ParameterCheckError(f"{where} = {float(value)!r}: must be finite")
        slave._real[vr] = float(value)
    else:
        slave._other[vr] = value


def configured_slave(comp: Component) -> Any | None:
    """A slave of the component's FMU with its parameters set and configured, or None for an
    FMU that is not one of the project's; raises :class:`ParameterCheckError`."""
    cls = slave_class(comp.fmu)
    if cls is None:
        return None
    slave = cls(instance_name=comp.name)
    for name, value in comp.parameters.items():
        _typed(slave, comp, name, value)
    try:
        slave.configure(slave.parameters())
    except Exception as exc:  # noqa: BLE001 - the FMU refuses on any exception as well
        raise ParameterCheckError(f"{comp.name} ({comp.fmu}): {exc}") from None
    return slave


def configured_slaves(system: SystemDescription) -> dict[str, Any]:
    """The configured slaves of the system's components by name (see :func:`configured_slave`)."""
    slaves = {}
    for comp in system.components:
        slave = configured_slave(comp)
        if slave is not None:
            slaves[comp.name] = slave
    return slaves


def check_system(system: SystemDescription) -> None:
    """Refuse the system if a component's FMU would refuse its parameter values."""
    configured_slaves(system)


__all__ = ["ParameterCheckError", "slave_class", "declared_variables", "declared_or_read", "configured_slave", "configured_slaves",
           "check_system"]
