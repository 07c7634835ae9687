"""A controller FMU of the user's own in place of the project's (``--controller-fmu``).

Components are connected by name (:mod:`auv_cosim.engine.system`), so any FMI 2.0
co-simulation FMU that declares the controller's variables can take the ``controller``
component's place. What it must declare:

* the Real outputs ``cmd.thrust`` (N), ``cmd.stern`` (rad) and ``cmd.rudder`` (rad);
* at least one ``eta.*`` input (the measured pose);
* only inputs that another component of the system outputs (``eta.*``, ``nu.*``,
  ``eta_dot.*`` of the Vehicle, ``ref.*``, ``ref_dot.*``, ``ref_ddot.*`` of the Guidance,
  ``current.*`` of the OceanCurrent, ...), all Real; an input that nothing feeds is a
  misspelt name far more often than a wish to hold a start value;
* no output that another component outputs too.

A declared unit must be the unit of the variable it connects to; a variable without a unit
(PythonFMU declares none) is taken to be in that unit (SI). The FMU gets none of the
scenario's controller parameters (they belong to the project's controllers): its parameters
keep their start values unless ``-p controller.NAME=VALUE`` sets them. Its file name may not
be one of the project's FMUs' (``MBC.fmu`` ...). Anything else is refused with one line
naming the file, before anything runs.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterator

from auv_cosim.models.errors import AuvCosimError

from ..inputs import bounds
from .build import FMUS
from .master import MasterError, VariableSource, fmu_variables, read_variables
from .system import CONTROLLER, Component, SystemDescription

#: The outputs a controller FMU must have, with their units.
REQUIRED_OUTPUTS = (("cmd.thrust", "N"), ("cmd.stern", "rad"), ("cmd.rudder", "rad"))


class ControllerFmuError(AuvCosimError, ValueError):
    """A controller FMU given on the command line cannot take the controller's place."""


@dataclass(frozen=True)
class ControllerFmu:
    """A checked controller FMU: its file and the name it runs under (its file name's stem)."""

    path: Path
    name: str


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def check_controller_fmu(path: str | Path, system: SystemDescription,
                         fmu_dir: Path | VariableSource) -> ControllerFmu:
    """Check that the FMU at ``path`` can replace the controller of ``system`` (whose other
    components' FMUs are in ``fmu_dir``, or whose variables it gives); raises
    :class:`ControllerFmuError`."""
    variables_of = fmu_variables(fmu_dir)
    where = f"--controller-fmu {str(path)!r}"
    path = Path(path)
    if not path.exists():
        raise ControllerFmuError(f"{where}: not found")
    if not path.is_file():
        raise ControllerFmuError(f"{where}: not a file")
    name = path.stem if path.suffix == ".fmu" else path.name
    if not bounds.is_safe_name(name):  # it names the run and its folder
        raise ControllerFmuError(f"{where}: the file name must be NAME.fmu with a NAME of {bounds.NAME_RULE}")
    taken = {spec.name.lower() for spec in FMUS}
    if name.lower() in taken:
        raise ControllerFmuError(f"{where}: {name} is the name of one of this project's FMUs; give your FMU "
                                 "another file name")
    try:
        md, variables = read_variables(path)
    except MasterError as exc:
        raise ControllerFmuError(f"{where}: {_one_line(exc)}") from None
    if str(md.fmiVersion) != "2.0":
        raise ControllerFmuError(f"{where}: an FMI {md.fmiVersion} FMU; an FMI 2.0 co-simulation FMU is needed")
    if md.coSimulation is None:
        raise ControllerFmuError(f"{where}: not a co-simulation FMU")
    for output, unit in REQUIRED_OUTPUTS:
        var = variables.get(output)
        if var is None or var.causality != "output" or var.type != "Real":
            raise ControllerFmuError(f"{where}: no Real output {output}; a controller FMU must have the outputs "
                                     + ", ".join(f"{n} [{u}]" for n, u in REQUIRED_OUTPUTS))
        if var.unit and var.unit != unit:
            raise ControllerFmuError(f"{where}: output {output} is in {var.unit!r}; it must be in {unit!r} "
                                     "(or declare no unit)")
    produced = {}  # the other components' outputs: name -> (component, unit)
    for comp in system.components:
        if comp.name != CONTROLLER:
            for var in variables_of(comp).values():
                if var.causality == "output":
                    produced[var.name] = (comp.name, var.unit)
    inputs = [v for v in variables.values() if v.causality == "input"]
    if not any(v.name.startswith("eta.") for v in inputs):
        raise ControllerFmuError(f"{where}: no input eta.*; a controller needs the measured pose "
                                 "(eta.x, eta.y, eta.z, eta.phi, eta.theta, eta.psi)")
    for var in inputs:
        if var.name not in produced:
            raise ControllerFmuError(f"{where}: input {var.name} is not an output of the other components "
                                     f"({', '.join(c.name for c in system.components if c.name != CONTROLLER)}); "
                                     "see auv-cosim's guide for the variables they give")
        source, unit = produced[var.name]
        if var.type != "Real":
            raise ControllerFmuError(f"{where}: input {var.name} is a {var.type}; it must be a Real")
        if var.unit and unit and var.unit != unit:
            raise ControllerFmuError(f"{where}: input {var.name} is in {var.unit!r}, but {source}.{var.name} "
                                     f"is in {unit!r}")
    for var in variables.values():
        if var.causality == "output" and var.name in produced:
            raise ControllerFmuError(f"{where}: output {var.name} is an output of {produced[var.name][0]} "
                                     "already")
    return ControllerFmu(path.resolve(), name)


def with_controller_fmu(system: SystemDescription, controller: ControllerFmu) -> SystemDescription:
    """The system with the FMU in the controller's place (no parameters: its start values)."""
    components = tuple(Component(CONTROLLER, controller.name, {}) if c.name == CONTROLLER else c
                       for c in system.components)
    return replace(system, components=components, connections=())


@contextlib.contextmanager
def fmu_folder(system: SystemDescription, fmu_dir: Path, controller: ControllerFmu) -> Iterator[Path]:
    """A temporary folder holding every FMU of ``system`` (with the controller FMU in it):
    links to the built FMUs in ``fmu_dir`` and to the controller FMU, removed afterwards."""
    with tempfile.TemporaryDirectory(prefix="auv_controller_fmu_") as tmp:
        folder = Path(tmp)
        for comp in system.components:
            target = controller.path if comp.fmu == controller.name else (Path(fmu_dir) / f"{comp.fmu}.fmu").resolve()
            os.symlink(target, folder / f"{comp.fmu}.fmu")
        yield folder


__all__ = ["REQUIRED_OUTPUTS", "ControllerFmu", "ControllerFmuError", "check_controller_fmu", "with_controller_fmu",
           "fmu_folder"]
