"""SSP and OSP export, and the exported systems in OSP libcosim and in Ecos (design §10).

Both third-party co-simulators step all components on the outputs of the previous
communication point (Jacobi); each must reproduce the fmpy master in Jacobi mode to 1e-9
in every recorded signal, on fig4 (the FMUs' start values) and on the scenarios whose
parameters differ from them (fig10: initial errors; fig11: current and disturbances;
fig13: another vehicle, String and Boolean parameters), so that a host that ignored a
parameter binding fails the comparison.
"""
import subprocess
import sys
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from auv_cosim.engine.build import FMUS
from auv_cosim.engine.master import VariableInfo, read_variables, resolve_connections, run_system
from auv_cosim.engine.system import SystemDescription
from auv_cosim.engine.timeseries import TimeSeries
from auv_cosim.inputs.scenario import load_scenario
from auv_cosim.interop.export import PARAMETER_SET, SSD, SSV, read_ssp, write_osp, write_ssp

#: Simulated seconds per scenario: fig4 past t = 64 s, where libcosim's step (the difference of
#: two time points) is already off by 9e-15 s; the others across their first transients.
SECONDS = {"fig4": 100.0, "fig10": 30.0, "fig11": 30.0, "fig13": 30.0}
#: The scenarios whose parameters differ from the FMUs' start values.
WITH_PARAMETERS = ("fig10", "fig11", "fig13")
TOLERANCE = 1e-9
#: A run that ignored the scenario's parameters differs from it by at least this much.
IGNORED = 1e-3


@dataclass(frozen=True)
class Case:
    """One exported scenario: the system, its SSP and OSP forms, and our Jacobi run."""

    name: str
    system: SystemDescription
    steps: int
    ssp: Path
    unpacked: Path
    osp: Path
    outputs: tuple[tuple[str, VariableInfo], ...]   #: (component, Real output) in the master's order
    variables: dict[str, dict[str, VariableInfo]]  #: component -> its FMU's variables
    ours: TimeSeries


def _variables(system: SystemDescription, fmu_dir: Path) -> dict[str, dict[str, VariableInfo]]:
    return {c.name: read_variables(Path(fmu_dir) / f"{c.fmu}.fmu")[1] for c in system.components}


def _real_outputs(system: SystemDescription, variables) -> tuple[tuple[str, VariableInfo], ...]:
    """Every Real output of every component, read from the model descriptions."""
    return tuple((c.name, v) for c in system.components for v in variables[c.name].values()
                 if v.causality == "output" and v.type == "Real")


def _jacobi(system: SystemDescription, fmu_dir: Path, steps: int) -> TimeSeries:
    result = run_system(system, fmu_dir, steps, coupling="jacobi")
    assert result.failure is None, result.failure
    return result.series


@pytest.fixture(scope="module", params=list(SECONDS))
def case(request, fmu_dir, tmp_path_factory) -> Case:
    name = request.param
    scenario = load_scenario(name)
    system = scenario.system()
    steps = round(SECONDS[name] / system.step_size)
    folder = tmp_path_factory.mktemp(name)
    ssp = write_ssp(system, fmu_dir, folder / f"{name}.ssp", name=name, stop_time=SECONDS[name])
    with zipfile.ZipFile(ssp) as z:
        z.extractall(folder / "unpacked")
    write_osp(system, fmu_dir, folder / "osp")
    variables = _variables(system, fmu_dir)
    return Case(name, system, steps, ssp, folder / "unpacked", folder / "osp",
                _real_outputs(system, variables), variables, _jacobi(system, fmu_dir, steps))


def _assert_equal_to_ours(case: Case, recorded: np.ndarray, first_row: int) -> None:
    """recorded: one row per communication point from ``first_row`` on, one column per output."""
    names = [f"{component}.{v.name}" for component, v in case.outputs]
    assert list(case.ours.names[1:]) == names  # the master records exactly these outputs, instance.variable
    assert recorded.shape == (case.steps + 1 - first_row, len(names))
    ours = case.ours.data[first_row:, 1:]
    difference = np.abs(recorded - ours)
    worst = int(np.argmax(difference))
    row, col = divmod(worst, len(names))
    assert difference.flat[worst] <= TOLERANCE, (
        f"{case.name}: {names[col]} at t = {(row + first_row) * case.system.step_size:g} s: "
        f"host {recorded[row, col]!r}, ours {ours[row, col]!r}")


def _assert_parameters_applied(case: Case, read) -> None:
    """read(component, variable) -> the host's value of a parameter after initialisation."""
    for comp in case.system.components:
        for pname, value in comp.parameters.items():
            expected = float(value) if case.variables[comp.name][pname].type == "Real" else value
            assert read(comp.name, case.variables[comp.name][pname]) == expected, f"{comp.name}.{pname}"


@pytest.mark.parametrize("case", WITH_PARAMETERS, indirect=True)
def test_the_scenarios_parameters_change_the_run(case, fmu_dir):
    """The host comparisons below see an ignored parameter binding: without the scenario's
    parameters (every FMU at its start values) the run differs from ours."""
    bare = replace(case.system, components=tuple(replace(c, parameters={}) for c in case.system.components))
    series = run_system(bare, fmu_dir, case.steps, coupling="jacobi").series
    assert float(np.max(np.abs(series.data[:, 1:] - case.ours.data[:series.rows, 1:]))) > IGNORED


def test_ssd_validates_against_the_ssp_1_0_schemas(case):
    lxml = pytest.importorskip("lxml.etree")
    import pyssp_standard
    schema_file = Path(pyssp_standard.__file__).parent / "resources" / "SystemStructureDescription.xsd"
    schema = lxml.XMLSchema(lxml.parse(str(schema_file)))
    doc = lxml.parse(str(case.unpacked / "SystemStructure.ssd"))
    assert schema.validate(doc), schema.error_log
    root = doc.getroot()
    assert root.nsmap["osp"] == "http://opensimulationplatform.com/SSP/OSPAnnotations"
    fixed = root.find(".//{http://opensimulationplatform.com/SSP/OSPAnnotations}FixedStepAlgorithm")
    assert fixed is not None and float(fixed.get("baseStepSize")) == case.system.step_size
    connectors = root.findall(f".//{{{SSD}}}Connector")
    units = {c.get("name"): c[0].get("unit") for c in connectors if len(c) and c[0].get("unit")}
    assert units["eta.theta"] == "rad" and units["disturbance.K"] == "N.m"
    sets = root.findall(f".//{{{SSV}}}ParameterSet")
    assert len(sets) == sum(1 for c in case.system.components if c.parameters)
    assert {s.get("name") for s in sets} == {PARAMETER_SET}


def test_ecos_runs_the_ssp_like_our_jacobi_master(case):
    from ecospy import EcosSimulation
    sim = EcosSimulation(step_size=case.system.step_size, ssp_path=str(case.ssp))
    assert sim.init(parameter_set=PARAMETER_SET)
    getters = {"Real": sim.get_real, "Integer": sim.get_integer, "Boolean": sim.get_bool, "String": sim.get_string}
    _assert_parameters_applied(case, lambda comp, var: getters[var.type](f"{comp}::{var.name}"))
    ids = [f"{comp}::{v.name}" for comp, v in case.outputs]
    recorded = np.empty((case.steps + 1, len(ids)))
    for n in range(case.steps + 1):
        if n:
            sim.step(1)
        recorded[n] = [sim.get_real(i) for i in ids]
    sim.terminate()
    _assert_equal_to_ours(case, recorded, first_row=0)


def _libcosim_run(case: Case, execution) -> None:
    """Step a libcosim execution, check its parameters and every output against ours."""
    from libcosimpy.CosimObserver import CosimObserver
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    assert set(index) == {c.name for c in case.system.components}
    groups = [(index[c.name], [v.value_reference for comp, v in case.outputs if comp == c.name])
              for c in case.system.components]
    recorded = np.empty((case.steps, len(case.outputs)))
    for n in range(case.steps):
        assert execution.step(1)
        if n == 0:
            readers = {"Real": observer.last_real_values, "Integer": observer.last_integer_values,
                       "Boolean": observer.last_boolean_values, "String": observer.last_string_values}

            def read(comp, var):
                value = readers[var.type](index[comp], [var.value_reference])[0]
                return value.decode() if var.type == "String" else value
            _assert_parameters_applied(case, read)
        recorded[n] = [x for slave, refs in groups for x in observer.last_real_values(slave, refs)]
    _assert_equal_to_ours(case, recorded, first_row=1)


def test_libcosim_runs_the_ssp_like_our_jacobi_master(case):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    _libcosim_run(case, CosimExecution.from_ssp_file(str(case.unpacked / "SystemStructure.ssd")))


def test_libcosim_runs_the_osp_configuration_like_our_jacobi_master(case):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    for comp in case.system.components:
        groups = ET.parse(case.osp / f"{comp.fmu}_OspModelDescription.xml").getroot()
        assert groups.find("{https://open-simulation-platform.com/OspModelDescription/1.0.0}UnitDefinitions") is not None
    execution = CosimExecution.from_osp_config_file(str(case.osp))
    assert execution.num_slaves() == len(case.system.components)
    _libcosim_run(case, execution)


def test_our_master_reads_the_ssp_back_exactly(case, fmu_dir, tmp_path):
    system, folder, stop = read_ssp(case.ssp, tmp_path)
    expected = resolve_connections(case.system, fmu_dir)
    assert stop == SECONDS[case.name] and system.step_size == expected.step_size
    assert system.connections == expected.connections
    for got, want in zip(system.components, expected.components, strict=True):
        assert (got.name, got.fmu) == (want.name, want.fmu)
        assert {k: (v, type(v)) for k, v in got.parameters.items()} == \
               {k: (float(v) if case.variables[want.name][k].type == "Real" else v,
                    float if case.variables[want.name][k].type == "Real" else type(v))
                for k, v in want.parameters.items()}


@pytest.mark.parametrize("case", ["fig13"], indirect=True)  # String and Boolean parameters
def test_auv_cosim_run_of_the_ssp_equals_our_jacobi_run(case, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "auv_cosim.cli", "run", str(case.ssp), "--coupling", "jacobi",
                           "--quiet", "--out", str(tmp_path / "out")], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    table = np.genfromtxt(tmp_path / "out" / "results.csv", delimiter=",", names=True, deletechars="")
    assert list(table.dtype.names) == list(case.ours.names)
    recorded = np.column_stack([table[f"{component}.{v.name}"] for component, v in case.outputs])
    _assert_equal_to_ours(case, recorded, first_row=0)


def test_every_fmu_declares_the_default_experiment(fmu_dir):
    """fmpy (and any host that is not told a step) runs the FMUs at 0.01 s from t = 0."""
    from fmpy import read_model_description, simulate_fmu
    for spec in FMUS:
        experiment = read_model_description(str(fmu_dir / f"{spec.name}.fmu")).defaultExperiment
        assert experiment is not None, spec.name
        assert (float(experiment.startTime), float(experiment.stepSize)) == (0.0, 0.01), spec.name
    result = simulate_fmu(str(fmu_dir / "Vehicle.fmu"), stop_time=0.1)
    np.testing.assert_allclose(np.diff(result["time"]), 0.01, rtol=0, atol=1e-12)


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
    assert set(mbc) == set(smc)
    for name in set(mbc) - {"controller"}:
        assert ET.tostring(mbc[name]) == ET.tostring(smc[name])
    connections = [ET.tostring(e) for e in mroot.iter(f"{{{SSD}}}Connection")]
    assert connections == [ET.tostring(e) for e in sroot.iter(f"{{{SSD}}}Connection")]


@pytest.fixture(scope="module")
def fig4_ssp(fmu_dir, tmp_path_factory):
    path = tmp_path_factory.mktemp("ssp") / "fig4.ssp"
    return write_ssp(load_scenario("fig4").system(), fmu_dir, path, name="fig4", stop_time=200.0)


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
    proc = subprocess.run([sys.executable, "-m", "auv_cosim.cli", "run", str(bad), "--quiet"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and "Traceback" not in proc.stderr


def test_an_input_with_two_sources_named_with_a_newline_is_refused_in_one_line():
    from auv_cosim.engine.system import Connection
    from auv_cosim.interop.export import ExportError
    from auv_cosim.interop.ssp_read import _one_source_per_input
    twice = (Connection("controller", "cmd.thrust", "vehicle", "cmd\nthrust"),
             Connection("current", "v\tc", "vehicle", "cmd\nthrust"))
    with pytest.raises(ExportError) as refused:
        _one_source_per_input(twice, "x.ssp")
    assert str(refused.value) == ("x.ssp: input 'vehicle.cmd\\nthrust' has two sources (controller.cmd.thrust and "
                                  "'current.v\\tc')")
