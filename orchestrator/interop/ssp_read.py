"""Reading an SSP 1.0 archive (``.ssp``) back into a system description, refusing anything
this master cannot run as the file says, with one line naming the file and the element.

Checked before anything runs: the archive (a regular file, its member count and
uncompressed size before extracting, no encrypted members, no unknown compression, no
member outside the target folder: :func:`auv_cosim.inputs.files.extract_archive`);
the SSD (at most 16 MiB, well-formed XML without a DTD or entities); every component
(an FMU in the archive's ``resources/``); every parameter (a parameter of its FMU, of the
declared type, in the lexical space of its XML Schema type: ``xs:double``, ``xs:int``,
``xs:boolean`` is ``true``/``false``/``1``/``0``; Reals finite and in the FMU's unit);
every connection (an output to an input of the same unit, one source per input); and
the DefaultExperiment (``startTime``, ``stopTime``, ``baseStepSize`` finite, the step
positive, at least one and at most :data:`MAX_STEPS` steps from start to stop).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from ..engine.master import read_variables, resolve_connections
from ..engine.system import Component, Connection, SystemDescription, SystemError_, end_text
from ..inputs import bounds
from ..inputs.files import ArchiveError, extract_archive, read_input_file
from .export import OSP_ANNOTATION, SSD, SSV, ExportError, _parameter_value

#: Largest SystemStructure.ssd (bytes).
MAX_SSD_BYTES = 16 << 20
#: Most communication steps of a run from an SSP file (-): a day at 0.01 s.
MAX_STEPS = round(bounds.MAX_DURATION_S / bounds.STEP_S)
#: Smallest communication step (s).
MIN_STEP_S = 1e-6
#: The stop time when the DefaultExperiment gives none (s).
DEFAULT_STOP_S = 200.0
#: The step when the DefaultExperiment gives none (s).
DEFAULT_STEP_S = bounds.STEP_S
_FMU_TYPE = "application/x-fmu-sharedlibrary"

_DOUBLE = re.compile(r"[+-]?((\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?|INF)|NaN")
_INT = re.compile(r"[+-]?\d+")
_BOOLEAN = {"true": True, "false": False, "1": True, "0": False}
_INT32 = (-2**31, 2**31 - 1)


@dataclass(frozen=True)
class SspFile:
    """What an SSP archive describes: the system, where its FMUs are, the experiment."""

    system: SystemDescription
    fmu_dir: Path
    start_time: float
    stop_time: float
    name: str

    @property
    def steps(self) -> int:
        return round((self.stop_time - self.start_time) / self.system.step_size)


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _xs_double(text: str | None) -> float | None:
    """An xs:double (whitespace collapsed), or None if the text is not one."""
    if text is None:
        return None
    text = text.strip()
    if not _DOUBLE.fullmatch(text):
        return None
    return float(text.replace("INF", "inf"))


def typed_value(kind: str, text: str | None, where: str, unit: str | None, var_unit: str) -> Any:
    """A parameter value from its XML text, by the variable's FMI type and the XML Schema
    type of its element (``where`` names it in messages; ``unit`` is the element's unit
    attribute, which must be the variable's ``var_unit`` when given)."""
    shown = bounds.show(text)
    if text is None:
        raise ExportError(f"{where}: no value attribute")
    if kind == "Real":
        value = _xs_double(text)
        if value is None:
            raise ExportError(f"{where} = {shown} is not an xs:double")
        if not math.isfinite(value):
            raise ExportError(f"{where} = {shown}: must be finite")
        if unit is not None and unit != var_unit:
            raise ExportError(f"{where}: unit {unit!r} differs from the FMU's unit {var_unit!r} (no conversion)")
        return value
    if kind == "Integer":
        if not _INT.fullmatch(text.strip()) or not _INT32[0] <= int(text) <= _INT32[1]:
            raise ExportError(f"{where} = {shown} is not a 32-bit xs:int")
        return int(text)
    if kind == "Boolean":
        value = _BOOLEAN.get(text.strip())
        if value is None:
            raise ExportError(f"{where} = {shown} is not an xs:boolean (true, false, 1 or 0)")
        return value
    if len(text) > bounds.MAX_STRING_PARAMETER_CHARS:
        raise ExportError(f"{where}: a string of {len(text)} characters, more than "
                          f"{bounds.MAX_STRING_PARAMETER_CHARS}")
    return text


def _parse_ssd(ssd: Path, where: str) -> ET.Element:
    try:
        data = read_input_file(ssd, "SystemStructure.ssd", MAX_SSD_BYTES)
    except ValueError as exc:
        raise ExportError(f"{where}: {exc}") from None
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise ExportError(f"{where}: SystemStructure.ssd declares a DTD or entities (not accepted)")
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        raise ExportError(f"{where}: SystemStructure.ssd is not valid XML: {exc}") from None
    except (ValueError, RecursionError) as exc:
        raise ExportError(f"{where}: SystemStructure.ssd cannot be parsed: {type(exc).__name__}") from None


def _component(el: ET.Element, extract_to: Path, where: str) -> Component:
    cname, source = el.get("name"), el.get("source", "")
    if not cname:
        raise ExportError(f"{where}: a component has no name")
    here = f"{where}: component {cname!r}"
    if el.get("type") not in (None, _FMU_TYPE):
        raise ExportError(f"{here}: type {el.get('type')!r} is not {_FMU_TYPE}")
    parts = source.split("/")
    if len(parts) != 2 or parts[0] != "resources" or not parts[1].endswith(".fmu") or parts[1] in (".fmu",):
        raise ExportError(f"{here}: source {source!r} is not resources/<name>.fmu")
    fmu_file = extract_to / "resources" / parts[1]
    if not fmu_file.is_file():
        raise ExportError(f"{here}: FMU {source!r} is missing from the archive")
    _, variables = read_variables(fmu_file)
    params: dict[str, Any] = {}
    for binding in el.iterfind(f".//{_q(SSD, 'ParameterBinding')}"):
        if binding.get("source"):
            raise ExportError(f"{here}: parameter binding from {binding.get('source')!r}: only inline "
                              "parameter values are read")
    for p in el.iterfind(f".//{_q(SSV, 'Parameter')}"):
        pname = p.get("name")
        if pname in params:
            raise ExportError(f"{here}: parameter {pname!r} is given twice")
        params[pname] = _parameter_value(here, fmu_file, variables, pname, next(iter(p), None), SSV)
    return Component(cname, fmu_file.stem, params)


def _connections(system_el: ET.Element, where: str) -> tuple[Connection, ...]:
    out = []
    for k, c in enumerate(system_el.iterfind(f"{_q(SSD, 'Connections')}/{_q(SSD, 'Connection')}"), 1):
        ends = [c.get(a) for a in ("startElement", "startConnector", "endElement", "endConnector")]
        if not all(ends):
            raise ExportError(f"{where}: connection {k} lacks startElement, startConnector, endElement or "
                              "endConnector")
        out.append(Connection(*ends))
    return tuple(out)


def _one_source_per_input(connections: tuple[Connection, ...], where: str) -> None:
    seen: dict[tuple[str, str], Connection] = {}
    for con in connections:
        key = (con.target, con.target_variable)
        if key in seen:
            first = seen[key]
            raise ExportError(f"{where}: input {end_text(con.target, con.target_variable)} has two sources "
                              f"({end_text(first.source, first.source_variable)} and "
                              f"{end_text(con.source, con.source_variable)})")
        seen[key] = con


def _experiment(root: ET.Element, where: str) -> tuple[float, float, float]:
    """(start, stop, step) of the DefaultExperiment, checked."""
    start, stop, step = 0.0, DEFAULT_STOP_S, DEFAULT_STEP_S
    de = root.find(_q(SSD, "DefaultExperiment"))
    if de is not None:
        for attr in ("startTime", "stopTime"):
            text = de.get(attr)
            if text is None:
                continue
            value = _xs_double(text)
            if value is None or not math.isfinite(value):
                raise ExportError(f"{where}: DefaultExperiment {attr} = {bounds.show(text)} is not a finite xs:double")
            if attr == "startTime":
                start = value
            else:
                stop = value
        if de.get("stopTime") is None:
            stop = start + DEFAULT_STOP_S
        fs = de.find(f".//{_q(OSP_ANNOTATION, 'FixedStepAlgorithm')}")
        if fs is not None:
            text = fs.get("baseStepSize")
            value = _xs_double(text)
            if value is None or not math.isfinite(value) or value < MIN_STEP_S:
                raise ExportError(f"{where}: baseStepSize = {bounds.show(text)}: must be a finite xs:double of at "
                                  f"least {MIN_STEP_S:g} s")
            step = value
    if not 0.0 <= start <= bounds.MAX_DURATION_S:
        raise ExportError(f"{where}: DefaultExperiment startTime = {start!r}: must be between 0 and "
                          f"{bounds.MAX_DURATION_S:g} s")
    if not stop > start:
        raise ExportError(f"{where}: DefaultExperiment stopTime = {stop!r} must be after startTime = {start!r}")
    steps = round((stop - start) / step)
    if steps < 1 or steps > MAX_STEPS:
        raise ExportError(f"{where}: from startTime {start!r} to stopTime {stop!r} in steps of {step!r} s are "
                          f"{steps} steps; must be 1 to {MAX_STEPS}")
    if abs(steps * step - (stop - start)) > 1e-6 * step:
        raise ExportError(f"{where}: stopTime - startTime = {stop - start!r} s is not a whole number of "
                          f"{step!r} s steps")
    return start, stop, step


def read_ssp_file(path: Path, extract_to: Path) -> SspFile:
    """Read an .ssp archive written by :func:`auv_cosim.interop.export.write_ssp` (or of
    the same subset of SSP 1.0), extracting it into ``extract_to`` (see the module docstring)."""
    path, extract_to = Path(path), Path(extract_to)
    where = path.name
    try:
        extract_archive(path, extract_to, "SSP file")
    except ArchiveError as exc:
        raise ExportError(str(exc)) from None
    ssd = extract_to / "SystemStructure.ssd"
    if not ssd.is_file():
        raise ExportError(f"{where}: no SystemStructure.ssd in the archive")
    root = _parse_ssd(ssd, where)
    system_el = root.find(_q(SSD, "System"))
    if system_el is None:
        raise ExportError(f"{where}: <ssd:System> missing")
    components = tuple(_component(el, extract_to, where)
                       for el in system_el.iterfind(f"{_q(SSD, 'Elements')}/{_q(SSD, 'Component')}"))
    if not components:
        raise ExportError(f"{where}: the system has no components")
    connections = _connections(system_el, where)
    start, stop, step = _experiment(root, where)
    fmu_dir = extract_to / "resources"
    try:
        system = resolve_connections(SystemDescription(components, connections, step), fmu_dir)
    except SystemError_ as exc:
        raise ExportError(f"{where}: {exc}") from None
    _one_source_per_input(system.connections, where)
    return SspFile(system, fmu_dir, start, stop, root.get("name") or path.stem)


def read_ssp(path: Path, extract_to: Path) -> tuple[SystemDescription, Path, float | None]:
    """(system, folder of its FMUs, stop time) of an .ssp archive (:func:`read_ssp_file`)."""
    ssp = read_ssp_file(path, extract_to)
    return ssp.system, ssp.fmu_dir, ssp.stop_time


__all__ = ["MAX_SSD_BYTES", "MAX_STEPS", "SspFile", "typed_value", "read_ssp_file", "read_ssp"]
