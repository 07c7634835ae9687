"""Start values given on the command line, ``COMPONENT.NAME=VALUE`` (as FMPy's, OMSimulator's
and cosim-cli's ``--start-value`` / ``-p``), set on top of a scenario's or an SSP's values.

``COMPONENT`` is an instance of the system (``vehicle``, ``current``, ``reference``,
``controller``), ``NAME`` a parameter of its FMU (``K_P.x``). The value is read as the
variable's type in its model description (Real, Integer, Boolean, String) and is in the
variable's unit, SI (rad, not deg). Anything else is refused with one line naming it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Sequence

from auv_cosim.models.errors import AuvCosimError

from ..engine.master import VariableSource, fmu_variables
from ..engine.system import Component, SystemDescription

_BOOLEAN = {"true": True, "1": True, "false": False, "0": False}


class StartValueError(AuvCosimError, ValueError):
    """A start value on the command line names no parameter, or has the wrong type."""


@dataclass(frozen=True)
class StartValue:
    """One ``COMPONENT.NAME=VALUE`` item, not yet typed."""

    component: str
    name: str
    text: str

    @property
    def item(self) -> str:
        return f"{self.component}.{self.name}={self.text}"


def parse_start_value(item: str) -> StartValue:
    """Split ``COMPONENT.NAME=VALUE`` (the name may hold dots; the value may not be empty
    unless the parameter is a String)."""
    target, sep, text = item.partition("=")
    component, dot, name = target.strip().partition(".")
    if not sep or not dot or not component or not name:
        raise StartValueError(f"start value {item!r}: must be COMPONENT.NAME=VALUE, e.g. controller.K_P.x=10")
    return StartValue(component, name.strip(), text.strip())


def typed_value(var_type: str, text: str, where: str) -> Any:
    """The text as a value of the FMI type ``var_type``."""
    try:
        if var_type == "Real":
            value = float(text)
            if not math.isfinite(value):
                raise ValueError
            return value
        if var_type == "Integer":
            return int(text)
        if var_type == "Boolean":
            return _BOOLEAN[text.lower()]
    except (ValueError, KeyError):
        kind = {"Real": "a finite number", "Integer": "an integer", "Boolean": "true or false"}[var_type]
        raise StartValueError(f"{where}: {text!r} is not {kind} (the parameter is a {var_type})") from None
    return text


def apply_start_values(system: SystemDescription, fmu_dir: Path | VariableSource, items: Sequence[str]) -> tuple[
        SystemDescription, dict[str, Any]]:
    """The system with the start values set, and the typed values by ``component.name``.

    The FMUs' model descriptions (in ``fmu_dir``, or the variables a
    :data:`~auv_cosim.engine.master.VariableSource` gives: the project's FMUs before they
    are built) say which variables exist, which are parameters and their types.
    """
    variables_of = fmu_variables(fmu_dir)
    names = [c.name for c in system.components]
    parameters = {c.name: dict(c.parameters) for c in system.components}
    variables: dict[str, dict] = {}
    applied: dict[str, Any] = {}
    for item in items:
        sv = parse_start_value(item)
        if sv.component not in parameters:
            raise StartValueError(f"start value {item!r}: no component {sv.component!r} in the system "
                                  f"(components: {', '.join(names)})")
        comp = system.component(sv.component)
        if sv.component not in variables:
            variables[sv.component] = variables_of(comp)
        var = variables[sv.component].get(sv.name)
        if var is None:
            raise StartValueError(f"start value {item!r}: {comp.fmu} ({sv.component}) has no variable {sv.name!r} "
                                  f"(its parameters: auv-cosim list parameters {comp.fmu})")
        if var.causality != "parameter":
            raise StartValueError(f"start value {item!r}: {sv.name} of {comp.fmu} is an {var.causality}, "
                                  "not a parameter")
        value = typed_value(var.type, sv.text, f"start value {item!r}")
        parameters[sv.component][sv.name] = value
        applied[f"{sv.component}.{sv.name}"] = value
    components = tuple(Component(c.name, c.fmu, parameters[c.name]) for c in system.components)
    return replace(system, components=components), applied


__all__ = ["StartValue", "StartValueError", "apply_start_values", "parse_start_value", "typed_value"]
