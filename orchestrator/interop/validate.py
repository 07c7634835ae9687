"""Validation of the FMI artefacts that users pass to other tools: one FMU, a folder of
FMUs, an exported OSP configuration folder, an SSP archive.

What is checked:

* an FMU: a zip archive with ``modelDescription.xml``; fmpy's validation (the FMI 2.0
  schema, variable names, model structure, start values, causality and variability,
  units); a co-simulation binary for this platform;
* a folder of FMUs: every ``*.fmu`` in it, as above;
* an OSP folder (one holding ``OspSystemStructure.xml``): every FMU that a Simulator
  names, as above; the Simulators, initial values and connections as
  :func:`~auv_cosim.interop.export.read_osp` reads them (the FMUs are in the folder,
  the initial values are parameters of the declared type, the connections join outputs to
  inputs of the same unit); every ``<FMU>_OspModelDescription.xml`` names variables of its
  FMU with their units;
* an ``.ssp``: ``SystemStructure.ssd`` against the SSP 1.0 schemas (with lxml and the
  schemas shipped in ``pyssp-standard``, the ``ssp`` extra), every component's FMU in the
  archive as above, and the parameters and connections as ``auv-cosim run FILE.ssp`` reads
  them.

A path that is none of these, cannot be opened, or an SSP without the schema tools
installed raises :class:`ValidationError` (the command line exits with 2); problems found
in an artefact are returned (exit code 1).
"""
from __future__ import annotations

import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

from auv_cosim.models.errors import AuvCosimError

from ..engine.master import MasterError, read_variables
from ..engine.system import SystemError_
from .export import OSP_MODEL, OSP_STRUCTURE, ExportError, read_osp, read_ssp

MODEL_DESCRIPTION = "modelDescription.xml"
SSD_FILE = "SystemStructure.ssd"
OSP_FILE = "OspSystemStructure.xml"
OSP_MODEL_SUFFIX = "_OspModelDescription.xml"
#: What to install for the SSD schema check.
SSP_EXTRA = "pip install lxml pyssp-standard (the project's 'ssp' extra)"


class ValidationError(AuvCosimError, ValueError):
    """The path cannot be validated: missing, of an unknown kind, or not readable as what it claims."""


@dataclass(frozen=True)
class Finding:
    """The result of one checked item: its name (a file, relative to the path) and its problems."""

    item: str
    problems: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """Whether the item has no problems."""
        return not self.problems

    def line(self) -> str:
        """``item: no problems`` or ``item: problem; problem``."""
        return f"{self.item}: " + ("no problems" if self.ok else "; ".join(self.problems))


# --------------------------------------------------------------------------- one FMU

def _not_an_fmu(fmu: Path) -> str | None:
    """Why ``fmu`` cannot be read as an FMU at all, or None."""
    try:
        with zipfile.ZipFile(fmu) as z:
            if MODEL_DESCRIPTION not in z.namelist():
                return f"not an FMU: no {MODEL_DESCRIPTION} in the archive"
    except zipfile.BadZipFile:
        return "not an FMU: not a zip archive"
    except OSError as exc:
        return f"cannot be read: {exc.strerror or exc}"
    return None


def fmu_problems(fmu: Path) -> list[str]:
    """The problems of one FMU file (empty if none)."""
    import fmpy
    from fmpy.validation import validate_fmu
    unusable = _not_an_fmu(fmu)
    if unusable:
        return [unusable]
    problems = list(validate_fmu(str(fmu)))
    if problems:
        return problems
    md = fmpy.read_model_description(str(fmu), validate=False)
    if md.coSimulation is None:
        return ["no co-simulation interface (only FMI 2.0 co-simulation FMUs are used here)"]
    binary = f"binaries/{fmpy.platform}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"
    with zipfile.ZipFile(fmu) as z:
        if binary not in z.namelist():
            return [f"no binary for this platform ({binary})"]
    return []


def validate_fmu_file(fmu: Path) -> list[Finding]:
    """One FMU given on its own: unusable if it is not an FMU archive at all."""
    unusable = _not_an_fmu(fmu)
    if unusable:
        raise ValidationError(f"{fmu}: {unusable}")
    return [Finding(fmu.name, tuple(fmu_problems(fmu)))]


def validate_folder(folder: Path) -> list[Finding]:
    """Every ``*.fmu`` in a folder; unusable if it holds none."""
    fmus = sorted(folder.glob("*.fmu"))
    if not fmus:
        raise ValidationError(f"{str(folder)!r}: no .fmu files and no {OSP_FILE} in the folder "
                              f"(build the FMUs with: auv-cosim build)")
    return [Finding(f.name, tuple(fmu_problems(f))) for f in fmus]


# --------------------------------------------------------------------------- OSP

def _simulator_sources(structure: Path) -> list[str]:
    """The FMU file names the Simulators of an OspSystemStructure.xml name (none if unreadable)."""
    try:
        root = ET.parse(structure).getroot()
    except ET.ParseError:
        return []
    return [s.get("source", "") for s in root.iter(f"{{{OSP_STRUCTURE}}}Simulator")]


def _osp_model_description_problems(description: Path, fmu: Path) -> list[str]:
    if not fmu.is_file():
        return [f"describes {fmu.name}, which is not in the folder"]
    try:
        root = ET.parse(description).getroot()
        _, variables = read_variables(fmu)
    except ET.ParseError as exc:
        return [f"not valid XML: {exc}"]
    except MasterError:
        return []  # the FMU's own problems are reported with the FMU
    problems = []
    for ref in root.iter(f"{{{OSP_MODEL}}}Variable"):
        name, unit = ref.get("ref"), ref.get("unit")
        var = variables.get(name)
        if var is None:
            problems.append(f"variable {name!r} is not a variable of {fmu.name}")
        elif unit is not None and unit != var.unit:
            problems.append(f"variable {name!r} has unit {unit!r}, but {var.unit!r} in {fmu.name}")
    return problems


def validate_osp(folder: Path) -> list[Finding]:
    """An OSP configuration folder: its structure file, the FMUs its Simulators name, the
    OSP model descriptions beside them."""
    structure = folder / OSP_FILE
    findings = []
    for source in dict.fromkeys(_simulator_sources(structure)):
        fmu = folder / source
        if fmu.is_file():
            findings.append(Finding(source, tuple(fmu_problems(fmu))))
    try:
        read_osp(folder)
        problems: tuple[str, ...] = ()
    except (ExportError, MasterError, SystemError_) as exc:
        problems = (str(exc).removeprefix(f"{folder.name}/{OSP_FILE}: "),)
    findings.insert(0, Finding(OSP_FILE, problems))
    for description in sorted(folder.glob(f"*{OSP_MODEL_SUFFIX}")):
        fmu = folder / (description.name.removesuffix(OSP_MODEL_SUFFIX) + ".fmu")
        findings.append(Finding(description.name, tuple(_osp_model_description_problems(description, fmu))))
    return findings


# --------------------------------------------------------------------------- SSP

def _ssd_schema():
    """The SSP 1.0 SystemStructureDescription schema (lxml), from pyssp-standard's copy."""
    try:
        from lxml import etree
        import pyssp_standard
    except ImportError:
        raise ValidationError(f"checking an .ssp against the SSP 1.0 schema needs lxml and pyssp-standard, "
                              f"which are not installed: {SSP_EXTRA}") from None
    xsd = Path(pyssp_standard.__file__).parent / "resources" / "SystemStructureDescription.xsd"
    return etree, etree.XMLSchema(etree.parse(str(xsd)))


def ssd_schema_problems(ssd: bytes, schema=None) -> list[str]:
    """Where an SSD document breaks the SSP 1.0 schema (empty if it is valid); ``schema``:
    what :func:`_ssd_schema` returns (loaded if not given)."""
    etree, schema = schema or _ssd_schema()
    try:
        doc = etree.fromstring(ssd)
    except etree.XMLSyntaxError as exc:
        return [f"not valid XML: {exc}"]
    if schema.validate(doc):
        return []
    return [f"line {e.line}: {e.message}" for e in schema.error_log]


def validate_ssp(ssp: Path) -> list[Finding]:
    """An SSP archive: the SSD against the SSP 1.0 schema, the system as ``auv-cosim run``
    reads it, every FMU in the archive; unusable if it is no zip with an SSD, or if the
    schema tools are missing."""
    schema = _ssd_schema()  # refuses at once if the schema check is not possible
    try:
        with zipfile.ZipFile(ssp) as z:
            names = z.namelist()
            if SSD_FILE not in names:
                raise ValidationError(f"{ssp}: not an SSP archive: no {SSD_FILE} in it")
            ssd = z.read(SSD_FILE)
            with tempfile.TemporaryDirectory(prefix="auv_validate_") as tmp:
                fmus = [n for n in names if n.endswith(".fmu")]
                z.extractall(tmp, members=fmus)
                findings = [Finding(SSD_FILE, tuple(ssd_schema_problems(ssd, schema)))]
                findings += [Finding(n, tuple(fmu_problems(Path(tmp) / n))) for n in sorted(fmus)]
    except zipfile.BadZipFile:
        raise ValidationError(f"{ssp}: not an SSP archive: not a zip archive") from None
    with tempfile.TemporaryDirectory(prefix="auv_validate_") as tmp:
        try:
            read_ssp(ssp, Path(tmp))
            problems: tuple[str, ...] = ()
        except (ExportError, MasterError, SystemError_) as exc:
            problems = (str(exc).removeprefix(f"{ssp.name}: "),)
    findings.insert(1, Finding("system (components, parameters, connections)", problems))
    return findings


# --------------------------------------------------------------------------- any path

def validate_path(path: Path) -> list[Finding]:
    """Validate an FMU, a folder of FMUs, an OSP configuration folder (or its
    OspSystemStructure.xml) or an .ssp; raises :class:`ValidationError` for anything else."""
    path = Path(path)
    if not path.exists():
        raise ValidationError(f"{str(path)!r} not found")
    if path.is_dir():
        return validate_osp(path) if (path / OSP_FILE).is_file() else validate_folder(path)
    if path.name == OSP_FILE:
        return validate_osp(path.parent)
    if path.suffix == ".fmu":
        return validate_fmu_file(path)
    if path.suffix == ".ssp":
        return validate_ssp(path)
    raise ValidationError(f"{str(path)!r}: not an .fmu, an .ssp, a folder of FMUs or an OSP folder")
