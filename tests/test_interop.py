"""SSP and OSP export, and the exported system in OSP libcosim and in Ecos (SPEC 10).

Both third-party co-simulators step all components on the outputs of the previous
communication point (Jacobi); they must reproduce the fmpy master in Jacobi mode on
fig4 with the MBC to 1e-9 in every recorded signal.
"""
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from orchestrator.interop.export import SSD, read_ssp, write_osp, write_ssp
from orchestrator.engine.master import read_variables, run_system
from orchestrator.inputs.scenario import load_scenario

STEPS = 20000  # fig4: 200 s
TOLERANCE = 1e-9


@pytest.fixture(scope="module")
def fig4_ssp(fmu_dir, tmp_path_factory):
    path = tmp_path_factory.mktemp("ssp") / "fig4.ssp"
    return write_ssp(load_scenario("fig4").system(), fmu_dir, path, name="fig4", stop_time=200.0)


@pytest.fixture(scope="module")
def unpacked(fig4_ssp, tmp_path_factory):
    folder = tmp_path_factory.mktemp("unpacked")
    with zipfile.ZipFile(fig4_ssp) as z:
        z.extractall(folder)
    return folder


@pytest.fixture(scope="module")
def jacobi_fig4(fmu_dir):
    result = run_system(load_scenario("fig4").system(), fmu_dir, STEPS, coupling="jacobi")
    assert result.failure is None
    return result.series


def _outputs(folder: Path) -> dict[str, list]:
    fmus = {"vehicle": "Vehicle", "current": "OceanCurrent", "reference": "Reference", "guidance": "Guidance",
            "controller": "MBC"}
    out = {}
    for name, fmu in fmus.items():
        _, variables = read_variables(folder / f"{fmu}.fmu")
        out[name] = [v for v in variables.values() if v.causality == "output" and v.type == "Real"]
    return out


def _assert_equal_to_ours(recorded: dict[str, np.ndarray], ours, first_row: int) -> None:
    assert len(recorded) == len(ours.names) - 1  # every output of every component (all but time)
    worst = max(float(np.max(np.abs(values - ours[name][first_row:first_row + len(values)])))
                for name, values in recorded.items())
    assert worst <= TOLERANCE


def test_ssd_validates_against_the_ssp_1_0_schemas(unpacked):
    lxml = pytest.importorskip("lxml.etree")
    import pyssp_standard
    schema_file = Path(pyssp_standard.__file__).parent / "resources" / "SystemStructureDescription.xsd"
    schema = lxml.XMLSchema(lxml.parse(str(schema_file)))
    doc = lxml.parse(str(unpacked / "SystemStructure.ssd"))
    assert schema.validate(doc), schema.error_log
    root = doc.getroot()
    assert root.nsmap["osp"] == "http://opensimulationplatform.com/SSP/OSPAnnotations"
    fixed = root.find(".//{http://opensimulationplatform.com/SSP/OSPAnnotations}FixedStepAlgorithm")
    assert fixed is not None and float(fixed.get("baseStepSize")) == 0.01
    connectors = root.findall(f".//{{{SSD}}}Connector")
    units = {c.get("name"): c[0].get("unit") for c in connectors if len(c) and c[0].get("unit")}
    assert units["eta.theta"] == "rad" and units["disturbance.K"] == "N.m"


def test_libcosim_runs_the_ssp_like_our_jacobi_master(unpacked, jacobi_fig4):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(unpacked / "SystemStructure.ssd"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    outputs = _outputs(unpacked / "resources")
    recorded = {v.name: np.empty(STEPS) for vs in outputs.values() for v in vs}
    for n in range(STEPS):
        assert execution.step(1)
        for comp, variables in outputs.items():
            values = observer.last_real_values(index[comp], [v.value_reference for v in variables])
            for v, value in zip(variables, values):
                recorded[v.name][n] = value
    _assert_equal_to_ours(recorded, jacobi_fig4, first_row=1)


def test_libcosim_opens_the_osp_configuration(fmu_dir, tmp_path, jacobi_fig4):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    write_osp(load_scenario("fig4").system(), fmu_dir, tmp_path)
    for fmu in ("Vehicle", "OceanCurrent", "Reference", "Guidance", "MBC"):
        groups = ET.parse(tmp_path / f"{fmu}_OspModelDescription.xml").getroot()
        assert groups.find("{https://open-simulation-platform.com/OspModelDescription/1.0.0}UnitDefinitions") is not None
    execution = CosimExecution.from_osp_config_file(str(tmp_path))
    assert execution.num_slaves() == 5
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    _, variables = read_variables(tmp_path / "Vehicle.fmu")
    vr = [variables[f"eta.{c}"].value_reference for c in ("x", "y", "psi")]
    steps = 3000
    assert execution.step(steps)
    eta = observer.last_real_values(index["vehicle"], vr)
    np.testing.assert_allclose(eta, [jacobi_fig4[f"eta.{c}"][steps] for c in ("x", "y", "psi")],
                               rtol=0, atol=TOLERANCE)


def test_ecos_runs_the_ssp_like_our_jacobi_master(fig4_ssp, unpacked, jacobi_fig4):
    from ecospy import EcosSimulation
    outputs = _outputs(unpacked / "resources")
    ids = [(comp, v.name) for comp, vs in outputs.items() for v in vs]
    sim = EcosSimulation(step_size=0.01, ssp_path=str(fig4_ssp))
    sim.init()
    recorded = {name: np.empty(STEPS + 1) for _, name in ids}
    for n in range(STEPS + 1):
        if n:
            sim.step(1)
        for comp, name in ids:
            recorded[name][n] = sim.get_real(f"{comp}::{name}")
    sim.terminate()
    _assert_equal_to_ours(recorded, jacobi_fig4, first_row=0)


def test_swapping_the_controller_is_one_components_source(fmu_dir, tmp_path):
    def ssd(controller):
        path = write_ssp(load_scenario("fig4").with_controller(controller).system(), fmu_dir,
                         tmp_path / f"{controller}.ssp")
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("SystemStructure.ssd"))
        return {c.get("name"): c for c in root.iter(f"{{{SSD}}}Component")}, root
    (mbc, mroot), (smc, sroot) = ssd("mbc"), ssd("smc")
    assert mbc["controller"].get("source") == "resources/MBC.fmu"
    assert smc["controller"].get("source") == "resources/SMC.fmu"
    for name in ("vehicle", "current", "reference", "guidance"):
        assert ET.tostring(mbc[name]) == ET.tostring(smc[name])
    connections = [ET.tostring(e) for e in mroot.iter(f"{{{SSD}}}Connection")]
    assert connections == [ET.tostring(e) for e in sroot.iter(f"{{{SSD}}}Connection")]


def test_our_master_runs_an_ssp_file(fig4_ssp, tmp_path):
    system, fmu_dir, stop = read_ssp(fig4_ssp, tmp_path)
    assert stop == 200.0 and [c.fmu for c in system.components] == ["Vehicle", "OceanCurrent", "Reference",
                                                                     "Guidance", "MBC"]
    assert len(system.connections) == 54


def _rewrite(ssp: Path, target: Path, edit) -> Path:
    with zipfile.ZipFile(ssp) as z, zipfile.ZipFile(target, "w") as out:
        for item in z.infolist():
            data = z.read(item.filename)
            result = edit(item.filename, data)
            if result is not None:
                out.writestr(item, result)
    return target


@pytest.mark.parametrize("edit, message", [
    (lambda name, data: None if name == "resources/MBC.fmu" else data,
     "component 'controller': FMU 'resources/MBC.fmu' is missing from the archive"),
    (lambda name, data: data.replace(b'endConnector="eta.theta"', b'endConnector="eta.tilt"', 1)
     if name.endswith(".ssd") else data,
     "guidance.eta.tilt is not an input"),
    (lambda name, data: data.replace(b'startConnector="eta.theta" endElement="controller" endConnector="eta.theta"',
                                     b'startConnector="eta.theta" endElement="controller" endConnector="eta.x"', 1)
     if name.endswith(".ssd") else data,
     "[rad] -> controller.eta.x [m]: units differ"),
])
def test_bad_ssp_is_refused_by_run_naming_the_element(fig4_ssp, tmp_path, edit, message):
    bad = _rewrite(fig4_ssp, tmp_path / "bad.ssp", edit)
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(bad), "--quiet"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr
