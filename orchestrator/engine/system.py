"""The system as data: components (FMU, instance name, parameter values) and connections.

One description serves the fmpy master, the SSP file and the OSP configuration.
Connections follow the project's naming rule: an input is fed by the output of the
same name in another component ("same name, output to input"), so a controller is
swapped by changing one component's FMU and nothing else.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

from auv_cosim.models.errors import AuvCosimError


class SystemError_(AuvCosimError, ValueError):
    """A system description is inconsistent (unknown component, variable or connection)."""


def end_text(component: str, variable: str) -> str:
    """``component.variable`` for a message: as written, or quoted with escapes where it holds
    characters that are not printable (names read from a file may; a newline would split a
    one-line message)."""
    text = f"{component}.{variable}"
    return text if text.isprintable() else repr(text)


@dataclass(frozen=True)
class Component:
    """One FMU instance of the system."""

    name: str                   #: instance name, unique in the system
    fmu: str                    #: FMU model name (file ``<fmu>.fmu``)
    parameters: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))

    def __reduce__(self):  # read-only mappings do not pickle; send a dict (Dask workers)
        return (Component, (self.name, self.fmu, dict(self.parameters)))


@dataclass(frozen=True)
class Connection:
    """Output ``source_variable`` of component ``source`` feeds input ``target_variable`` of ``target``."""

    source: str
    source_variable: str
    target: str
    target_variable: str


@dataclass(frozen=True)
class SystemDescription:
    """Components in Gauss-Seidel order and their connections, at one communication step."""

    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    step_size: float = 0.01

    def __post_init__(self) -> None:
        names = [c.name for c in self.components]
        if len(set(names)) != len(names):
            raise SystemError_(f"component names must be unique: {names}")
        for con in self.connections:
            for end in (con.source, con.target):
                if end not in names:
                    raise SystemError_(f"connection {con} names an unknown component {end!r}")

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise SystemError_(f"no component {name!r} in the system")

    def with_parameters(self, name: str, values: Mapping[str, Any]) -> "SystemDescription":
        """A copy with these parameter values set on component ``name`` (a new system; this
        one is unchanged)."""
        self.component(name)
        return dataclasses.replace(self, components=tuple(
            Component(c.name, c.fmu, {**c.parameters, **values}) if c.name == name else c for c in self.components))


def connect_by_name(components: tuple[Component, ...],
                    variables: Mapping[str, Mapping[str, str]]) -> tuple[Connection, ...]:
    """Connect every input to the output of the same name in another component.

    ``variables`` maps a component name to {variable name: causality}. An input with no
    output of its name stays unconnected (it keeps its start value); an output name
    found in two components is an error.
    """
    producers: dict[str, str] = {}
    for comp in components:
        for var, causality in variables[comp.name].items():
            if causality == "output":
                if var in producers:
                    raise SystemError_(f"output {var!r} is produced by both {producers[var]!r} "
                                       f"and {comp.name!r}")
                producers[var] = comp.name
    connections = []
    for comp in components:
        for var, causality in variables[comp.name].items():
            if causality == "input" and var in producers and producers[var] != comp.name:
                connections.append(Connection(producers[var], var, comp.name, var))
    return tuple(connections)


#: Component names of the standard system, in Gauss-Seidel order (see auv_cosim.engine.master).
VEHICLE, CURRENT, REFERENCE, GUIDANCE, CONTROLLER = "vehicle", "current", "reference", "guidance", "controller"
CONTROLLER_FMUS = {"mbc": "MBC", "pid": "PID", "smc": "SMC"}


def standard_system(controller: str = "mbc", *, vehicle: Mapping[str, Any] | None = None,
                    current: Mapping[str, Any] | None = None, reference: Mapping[str, Any] | None = None,
                    guidance: Mapping[str, Any] | None = None,
                    controller_parameters: Mapping[str, Any] | None = None,
                    step_size: float = 0.01) -> SystemDescription:
    """The paper's system: Vehicle, OceanCurrent, Reference, Guidance and one controller
    FMU, connected by name. Swapping the controller (or the guidance law) changes only
    that component."""
    if controller not in CONTROLLER_FMUS:
        raise SystemError_(f"unknown controller {controller!r} (known: {', '.join(CONTROLLER_FMUS)})")
    return SystemDescription(
        components=(Component(VEHICLE, "Vehicle", vehicle or {}),
                    Component(CURRENT, "OceanCurrent", current or {}),
                    Component(REFERENCE, "Reference", reference or {}),
                    Component(GUIDANCE, "Guidance", guidance or {}),
                    Component(CONTROLLER, CONTROLLER_FMUS[controller], controller_parameters or {})),
        connections=(), step_size=step_size)
