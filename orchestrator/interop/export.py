"""Export the system description as SSP 1.0 and as OSP configuration, and read SSP back
(design §10). One :class:`SystemDescription` serves the fmpy master, the SSP file and the
OSP configuration.

SSP: ``SystemStructure.ssd`` (components with their connectors and units, the scenario's
parameter values as inline parameter bindings, connections, unit definitions, a
DefaultExperiment with the step size as an OSP fixed-step annotation, which libcosim
needs) and the FMUs under ``resources/``, zipped into one ``.ssp``. Every component's
parameter set has the same name, :data:`PARAMETER_SET`: hosts that group parameter sets
by name across the components (Ecos applies one only when ``init(parameter_set=NAME)``
names it) apply all of them with that one name; libcosim applies them without one.

OSP: ``OspSystemStructure.xml`` beside the FMUs, and one ``<FMU>_OspModelDescription.xml``
per FMU (OSP-IS unit definitions and variable groups: linear and angular position and
velocity, force and torque), so that OSP tools can check the connections.
"""
from __future__ import annotations

import shutil
import zipfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from auv_cosim.models.errors import AuvCosimError

from ..engine.master import VariableInfo, read_variables, resolve_connections
from ..engine.system import Component, Connection, SystemDescription, SystemError_

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP_ANNOTATION = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_STRUCTURE = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
OSP_MODEL = "https://open-simulation-platform.com/OspModelDescription/1.0.0"
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: The name of every component's parameter set in an exported SSD: the scenario's values.
PARAMETER_SET = "parameters"

for prefix, uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("osp", OSP_ANNOTATION)):
    ET.register_namespace(prefix, uri)


class ExportError(AuvCosimError, ValueError):
    """The system cannot be exported or an SSP file cannot be read."""


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _value_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _variables(system: SystemDescription, fmu_dir: Path) -> dict[str, tuple[object, dict[str, VariableInfo]]]:
    return {c.name: read_variables(Path(fmu_dir) / f"{c.fmu}.fmu") for c in system.components}


def _units(models: dict) -> dict[str, dict[str, float]]:
    units: dict[str, dict[str, float]] = {}
    for md, _ in models.values():
        for u in md.unitDefinitions:
            base = u.baseUnit
            units[u.name] = {k: getattr(base, k) for k in _BASE_UNITS if base is not None and getattr(base, k)}
    return units


# --------------------------------------------------------------------------- SSP

def ssd_document(system: SystemDescription, fmu_dir: Path, *, name: str = "auv",
                 stop_time: float | None = None) -> ET.ElementTree:
    """The SystemStructure.ssd of a system."""
    system = resolve_connections(system, fmu_dir)
    models = _variables(system, fmu_dir)
    root = ET.Element(_q(SSD, "SystemStructureDescription"), {"version": "1.0", "name": name})
    sys_el = ET.SubElement(root, _q(SSD, "System"), {"name": name})
    elements = ET.SubElement(sys_el, _q(SSD, "Elements"))
    for comp in system.components:
        _, variables = models[comp.name]
        el = ET.SubElement(elements, _q(SSD, "Component"), {
            "name": comp.name, "source": f"resources/{comp.fmu}.fmu",
            "type": "application/x-fmu-sharedlibrary"})
        connectors = ET.SubElement(el, _q(SSD, "Connectors"))
        for v in variables.values():
            if v.causality not in ("input", "output", "parameter"):
                continue
            con = ET.SubElement(connectors, _q(SSD, "Connector"), {"name": v.name, "kind": v.causality})
            attrs = {"unit": v.unit} if v.type == "Real" and v.unit else {}
            ET.SubElement(con, _q(SSC, v.type), attrs)
        if comp.parameters:
            bindings = ET.SubElement(el, _q(SSD, "ParameterBindings"))
            binding = ET.SubElement(bindings, _q(SSD, "ParameterBinding"))
            values = ET.SubElement(binding, _q(SSD, "ParameterValues"))
            pset = ET.SubElement(values, _q(SSV, "ParameterSet"), {"version": "1.0", "name": PARAMETER_SET})
            params = ET.SubElement(pset, _q(SSV, "Parameters"))
            for pname, value in comp.parameters.items():
                var = variables.get(pname)
                if var is None or var.causality != "parameter":
                    raise ExportError(f"{comp.name}: {comp.fmu} has no parameter {pname!r}")
                p = ET.SubElement(params, _q(SSV, "Parameter"), {"name": pname})
                attrs = {"value": _value_text(float(value) if var.type == "Real" else value)}
                if var.type == "Real" and var.unit:
                    attrs["unit"] = var.unit
                ET.SubElement(p, _q(SSV, var.type), attrs)
    connections = ET.SubElement(sys_el, _q(SSD, "Connections"))
    for con in system.connections:
        ET.SubElement(connections, _q(SSD, "Connection"), {
            "startElement": con.source, "startConnector": con.source_variable,
            "endElement": con.target, "endConnector": con.target_variable})
    units = ET.SubElement(root, _q(SSD, "Units"))
    for uname, exps in sorted(_units(models).items()):
        u = ET.SubElement(units, _q(SSC, "Unit"), {"name": uname})
        ET.SubElement(u, _q(SSC, "BaseUnit"), {k: str(int(e)) for k, e in exps.items()})
    experiment = {"startTime": "0.0"} | ({"stopTime": repr(float(stop_time))} if stop_time else {})
    de = ET.SubElement(root, _q(SSD, "DefaultExperiment"), experiment)
    ann = ET.SubElement(ET.SubElement(de, _q(SSD, "Annotations")), _q(SSC, "Annotation"),
                        {"type": "com.opensimulationplatform"})
    alg = ET.SubElement(ann, _q(OSP_ANNOTATION, "Algorithm"))
    ET.SubElement(alg, _q(OSP_ANNOTATION, "FixedStepAlgorithm"), {"baseStepSize": repr(system.step_size)})
    ET.indent(root)
    return ET.ElementTree(root)


def write_ssp(system: SystemDescription, fmu_dir: Path, path: Path, *, name: str = "auv",
              stop_time: float | None = None) -> Path:
    """Write an .ssp archive: SystemStructure.ssd and the FMUs under resources/."""
    path = Path(path)
    tree = ssd_document(system, fmu_dir, name=name, stop_time=stop_time)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ET.tostring(tree.getroot(), encoding="utf-8", xml_declaration=True))
        for fmu in sorted({c.fmu for c in system.components}):
            z.write(Path(fmu_dir) / f"{fmu}.fmu", f"resources/{fmu}.fmu")
    return path


def _parameter_value(where: str, fmu: Path, variables: dict[str, VariableInfo], name: str | None,
                     typed: ET.Element | None, ns: str) -> Any:
    """The value of a parameter binding: ``typed`` is its ``<Real value="...">`` (or Integer,
    Boolean, String) element in namespace ``ns``; the FMU must have that parameter of that type.
    The value is read by its XML Schema type (:func:`auv_cosim.interop.ssp_read.typed_value`)."""
    from .ssp_read import typed_value
    var = variables.get(name)
    if var is None or var.causality != "parameter":
        raise ExportError(f"{where}: parameter {name!r} is not a parameter of {fmu.name}")
    if typed is None or typed.tag != _q(ns, var.type):
        raise ExportError(f"{where}: parameter {name!r} must be a {var.type}")
    return typed_value(var.type, typed.get("value"), f"{where}: parameter {name!r}", typed.get("unit"), var.unit)


def __getattr__(name: str) -> Any:
    """``read_ssp`` lives in :mod:`auv_cosim.interop.ssp_read` (imported on first use)."""
    if name in ("read_ssp", "read_ssp_file"):
        from . import ssp_read
        return getattr(ssp_read, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# --------------------------------------------------------------------------- OSP



def _osp_groups(variables: dict[str, VariableInfo]) -> list[tuple[str, str, list[str]]]:
    """(group element, group name, variable names) for the signals an FMU has."""
    groups = []

    def add(kind: str, name: str, names: list[str]) -> None:
        if all(n in variables for n in names):
            groups.append((kind, name, names))

    for prefix, what in (("eta", "position"), ("eta_dot", "velocity_earth")):
        add("LinearDisplacement" if what == "position" else "LinearVelocity", f"{prefix}_linear",
            [f"{prefix}.{c}" for c in "xyz"])
        add("AngularDisplacement" if what == "position" else "AngularVelocity", f"{prefix}_angular",
            [f"{prefix}.{c}" for c in ("phi", "theta", "psi")])
    add("LinearVelocity", "nu_linear", ["nu.u", "nu.v", "nu.w"])
    add("AngularVelocity", "nu_angular", ["nu.p", "nu.q", "nu.r"])
    add("LinearVelocity", "current", ["current.u", "current.v", "current.w"])
    add("Force", "disturbance_force", ["disturbance.X", "disturbance.Y", "disturbance.Z"])
    add("Torque", "disturbance_torque", ["disturbance.K", "disturbance.M", "disturbance.N"])
    add("LinearDisplacement", "path", ["path.x", "path.y", "path.z"])
    add("LinearDisplacement", "point", ["point.x", "point.y", "point.z"])
    return groups


def osp_model_description(fmu: Path) -> ET.ElementTree:
    """An OSP-IS ``<FMU>_OspModelDescription.xml``: unit definitions and variable groups."""
    md, variables = read_variables(fmu)
    root = ET.Element("OspModelDescription", {"xmlns": OSP_MODEL, "version": "1.0"})
    units = ET.SubElement(root, "UnitDefinitions")
    for u in md.unitDefinitions:
        unit = ET.SubElement(units, "Unit", {"name": u.name})
        base = u.baseUnit
        attrs = {k: str(int(getattr(base, k))) for k in _BASE_UNITS if base is not None and getattr(base, k)}
        ET.SubElement(unit, "BaseUnit", attrs)
    groups = ET.SubElement(root, "VariableGroups")
    for kind, name, names in _osp_groups(variables):
        g = ET.SubElement(groups, kind, {"name": name})
        for n in names:
            ET.SubElement(g, "Variable", {"ref": n, "unit": variables[n].unit})
    ET.indent(root)
    return ET.ElementTree(root)


def write_osp(system: SystemDescription, fmu_dir: Path, folder: Path) -> Path:
    """Write ``OspSystemStructure.xml``, the FMUs and their OSP model descriptions to ``folder``."""
    system = resolve_connections(system, fmu_dir)
    models = _variables(system, fmu_dir)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    root = ET.Element("OspSystemStructure", {"xmlns": OSP_STRUCTURE, "version": "0.1"})
    ET.SubElement(root, "StartTime").text = "0.0"
    ET.SubElement(root, "BaseStepSize").text = repr(system.step_size)
    ET.SubElement(root, "Algorithm").text = "fixedStep"
    sims = ET.SubElement(root, "Simulators")
    for comp in system.components:
        _, variables = models[comp.name]
        sim = ET.SubElement(sims, "Simulator", {"name": comp.name, "source": f"{comp.fmu}.fmu",
                                                "stepSize": repr(system.step_size)})
        if comp.parameters:
            init = ET.SubElement(sim, "InitialValues")
            for pname, value in comp.parameters.items():
                var = variables[pname]
                iv = ET.SubElement(init, "InitialValue", {"variable": pname})
                ET.SubElement(iv, var.type, {"value": _value_text(float(value) if var.type == "Real" else value)})
    cons = ET.SubElement(root, "Connections")
    for con in system.connections:
        vc = ET.SubElement(cons, "VariableConnection")
        ET.SubElement(vc, "Variable", {"simulator": con.source, "name": con.source_variable})
        ET.SubElement(vc, "Variable", {"simulator": con.target, "name": con.target_variable})
    ET.indent(root)
    ET.ElementTree(root).write(folder / "OspSystemStructure.xml", encoding="utf-8", xml_declaration=True)
    for fmu in sorted({c.fmu for c in system.components}):
        shutil.copy2(Path(fmu_dir) / f"{fmu}.fmu", folder / f"{fmu}.fmu")
        osp_model_description(Path(fmu_dir) / f"{fmu}.fmu").write(
            folder / f"{fmu}_OspModelDescription.xml", encoding="utf-8", xml_declaration=True)
    return folder / "OspSystemStructure.xml"


def read_osp(folder: Path) -> SystemDescription:
    """Read an OSP configuration folder written by :func:`write_osp` (or of the same subset):
    ``OspSystemStructure.xml`` with its Simulators (each an FMU file in the folder, named
    ``<model>.fmu``), their initial values and the variable connections; returns the system
    description, whose FMUs are in ``folder``.

    Every Simulator's FMU must be there, every initial value must be a parameter of its FMU
    with the declared type, and every connection must join an output to an input (in
    either order) of the same unit; anything else is refused naming the element. Other connection kinds
    (signal, variable-group connections) are not read.
    """
    folder = Path(folder)
    where = f"{folder.name}/OspSystemStructure.xml"
    try:
        root = ET.parse(folder / "OspSystemStructure.xml").getroot()
    except FileNotFoundError:
        raise ExportError(f"{where}: not found") from None
    except ET.ParseError as exc:
        raise ExportError(f"{where}: not valid XML: {exc}") from None
    if root.tag != _q(OSP_STRUCTURE, "OspSystemStructure"):
        raise ExportError(f"{where}: the root element is {root.tag!r}, not OspSystemStructure in {OSP_STRUCTURE}")
    step_text = root.findtext(_q(OSP_STRUCTURE, "BaseStepSize"))
    try:
        step = float(step_text)
    except (TypeError, ValueError):
        raise ExportError(f"{where}: BaseStepSize {step_text!r} is not a number") from None
    if not step > 0:
        raise ExportError(f"{where}: BaseStepSize {step_text!r} must be positive")
    components, causality = [], {}
    for sim in root.iterfind(f"{_q(OSP_STRUCTURE, 'Simulators')}/{_q(OSP_STRUCTURE, 'Simulator')}"):
        name, source = sim.get("name"), sim.get("source", "")
        fmu = folder / source
        if Path(source).name != source or not source.endswith(".fmu"):
            raise ExportError(f"{where}: simulator {name!r}: source {source!r} is not an FMU file in the folder")
        if not fmu.is_file():
            raise ExportError(f"{where}: simulator {name!r}: FMU {source!r} not found")
        _, variables = read_variables(fmu)
        causality[name] = {v.name: v.causality for v in variables.values()}
        at = f"{where}: simulator {name!r}"
        params = {iv.get("variable"): _parameter_value(at, fmu, variables, iv.get("variable"), next(iter(iv), None),
                                                       OSP_STRUCTURE)
                  for iv in sim.iterfind(f"{_q(OSP_STRUCTURE, 'InitialValues')}/{_q(OSP_STRUCTURE, 'InitialValue')}")}
        components.append(Component(name, fmu.stem, params))
    connections = []
    for vc in root.iterfind(f"{_q(OSP_STRUCTURE, 'Connections')}/{_q(OSP_STRUCTURE, 'VariableConnection')}"):
        ends = [(v.get("simulator"), v.get("name")) for v in vc.iterfind(_q(OSP_STRUCTURE, "Variable"))]
        if len(ends) != 2:
            raise ExportError(f"{where}: a VariableConnection has {len(ends)} variables instead of 2")
        first, second = ends
        if causality.get(first[0], {}).get(first[1]) == "input":  # OSP does not fix the order
            first, second = second, first
        connections.append(Connection(*first, *second))
    try:
        system = SystemDescription(tuple(components), tuple(connections), step)
        return resolve_connections(system, folder)
    except SystemError_ as exc:
        raise ExportError(f"{where}: {exc}") from None
