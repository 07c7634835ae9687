"""Bad input, faults and long runs (what users' own files and FMUs will do to the tool)."""
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from auv_cosim.engine.inprocess import run
from auv_cosim.engine.master import CoSimulation, read_variables, run_system
from auv_cosim.engine.runner import inprocess_setup
from auv_cosim.inputs.scenario import SCENARIO_DIR, ScenarioError, load_scenario, parse_scenario, scenario_names
from auv_cosim.engine.system import Component

SECTIONS = ["scenario", "initial", "current", "guidance", "evaluation", "vehicle_parameters",
            "controller_parameters", "junk"]
KEYS = ["name", "duration", "controller", "trajectory", "seed", "vehicle", "x", "psi_deg", "V_c", "alpha_deg",
        "enabled", "lookahead", "K_P.x", "mbc", "pid", "actuators.surface_max", "u", "junk"]
VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.sampled_from(KEYS + ["value", "unit"]), inner,
                                                                 max_size=3),
    max_leaves=8)
DOCS = st.dictionaries(st.sampled_from(SECTIONS), st.dictionaries(st.sampled_from(KEYS), VALUES, max_size=5),
                       max_size=5)


def _clean(doc):
    """TOML has no None: drop those, as a TOML file could not hold them."""
    if isinstance(doc, dict):
        return {k: _clean(v) for k, v in doc.items() if v is not None}
    if isinstance(doc, list):
        return [_clean(v) for v in doc if v is not None]
    return doc


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(DOCS)
def test_random_scenarios_are_valid_or_refused_with_one_clear_error(doc):
    try:
        scenario = parse_scenario(_clean(doc), origin="random.toml")
    except ScenarioError as exc:
        assert str(exc).startswith("random.toml: ")
        assert "\n" not in str(exc)
    else:
        assert scenario.steps() > 0
        scenario.system()  # a valid scenario also gives a system description


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(scenario_names()), st.data())
def test_mutated_shipped_scenarios_are_valid_or_refused(name, data):
    doc = tomllib.loads((SCENARIO_DIR / f"{name}.toml").read_text())
    section = data.draw(st.sampled_from(sorted(doc)))
    if doc[section]:
        key = data.draw(st.sampled_from(sorted(doc[section])))
        doc[section][key] = _clean(data.draw(VALUES))
    try:
        parse_scenario(doc, origin=f"{name}.toml")
    except ScenarioError as exc:
        assert str(exc).startswith(f"{name}.toml: ")


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=200))
def test_random_text_files_are_refused_or_parsed(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("t") / "random.toml"
    path.write_text(text)
    try:
        load_scenario(path)
    except ScenarioError as exc:
        assert "random.toml" in str(exc)


# --------------------------------------------------------------------------- parameter fuzzing

FUZZ_REAL = [float("nan"), float("inf"), -float("inf"), -1.0, 0.0, 1e300]


def _init_and_step(fmu_dir, fmu, name, value):
    from auv_cosim.engine.master import Instance
    inst = Instance(Component("i", fmu, {name: value}), fmu_dir / f"{fmu}.fmu", True)
    try:
        s = inst.slave
        s.setupExperiment(startTime=0.0)
        inst.set_parameters()
        s.enterInitializationMode()
        try:  # the project's binary refuses a bad parameter here with fmi2Error
            s.exitInitializationMode()
        except FMICallException as exc:
            assert exc.status == 3, f"{fmu}.{name} = {value!r}: status {exc.status} (not error)"
            return False, [t for status, t in inst.messages if status in ("error", "fatal")]
        try:  # a failed step is discarded; the project's binary may also refuse a step (error)
            for n in range(3):
                s.doStep(n * 0.01, 0.01)
            stepped = True
        except FMICallException as exc:
            assert exc.status in (2, 3), f"{fmu}.{name} = {value!r}: status {exc.status} (not discard or error)"
            stepped = False
        errors = [t for status, t in inst.messages if status in ("error", "fatal")]
        return stepped, errors
    finally:
        inst.close()


@pytest.mark.parametrize("fmu", ["Vehicle", "OceanCurrent", "Reference", "MBC", "PID", "SMC"])
def test_every_real_parameter_fuzzed_gives_ok_or_an_error_status_with_a_message(fmu_dir, fmu):
    _, variables = read_variables(fmu_dir / f"{fmu}.fmu")
    refused = 0
    for var in variables.values():
        if var.causality != "parameter":
            continue
        values = {"Real": FUZZ_REAL, "Integer": [-1, 2**31 - 1], "String": ["", "no such thing"],
                  "Boolean": [True, False]}[var.type]
        for value in values:
            stepped, errors = _init_and_step(fmu_dir, fmu, var.name, value)
            if stepped:
                assert not errors, f"{fmu}.{var.name} = {value!r} stepped but logged {errors}"
            else:
                refused += 1
                assert errors, f"{fmu}.{var.name} = {value!r} refused without a message"
            if isinstance(value, float) and not math.isfinite(value):
                assert not stepped, f"{fmu}.{var.name} = {value!r} was accepted"
                assert f"parameter {var.name} = {value!r}: must be finite" in errors[0], errors
    assert refused > 0


def test_the_master_names_fmu_and_variable_for_a_refused_parameter(fmu_dir):
    system = load_scenario("fig4").system()
    comps = tuple(Component(c.name, c.fmu, {**c.parameters, "nu0.q": float("nan")}) if c.name == "vehicle" else c
                  for c in system.components)
    result = run_system(dataclasses.replace(system, components=comps), fmu_dir, 10)
    assert result.failure.component == "vehicle"
    assert "nu0.q = nan: must be finite" in result.failure.message


# --------------------------------------------------------------------------- faults mid-run

class _Fault(CoSimulation):
    """Makes the named instance's doStep return ``status`` at step ``at``."""

    def __init__(self, *args, victim, at, status, **kwargs):
        super().__init__(*args, **kwargs)
        self.victim, self.at, self.status = victim, at, status

    def _step(self, t, h):
        if round(t / h) == self.at:
            inst = next(i for i in self.instances if i.name == self.victim)
            inst.messages.append(("error", f"{inst.name}: injected fault"))
            inst._check(self.status, "fmi2DoStep")
        super()._step(t, h)


@pytest.mark.parametrize("status, name", [(2, "discard"), (3, "error")])
def test_an_fmu_returning_discard_or_error_mid_run_stops_it_with_its_name(fmu_dir, status, name):
    with _Fault(load_scenario("fig4").system(), fmu_dir, victim="reference", at=123, status=status) as sim:
        result = sim.run(500)
    assert result.failure.component == "reference" and result.failure.time == pytest.approx(1.23)
    assert "injected fault" in result.failure.message
    assert result.series.rows == 124 and np.all(np.isfinite(result.series.data))


# --------------------------------------------------------------------------- Dask worker death

def test_a_worker_killed_mid_sweep_loses_no_run(short_spec_factory):
    from distributed import Client, LocalCluster
    from auv_cosim.studies.sweep import RETRIES, execute
    specs = short_spec_factory(6)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=50) as cluster, Client(cluster) as client:
        futures = client.map(execute, specs, pure=False, retries=RETRIES)
        deadline = time.monotonic() + 120
        while not any(f.done() for f in futures) and time.monotonic() < deadline:
            time.sleep(0.02)
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy and not all(f.done() for f in futures)  # the sweep is under way
        pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
        os.kill(pid, signal.SIGKILL)  # a worker dies while it runs a task
        outcomes = client.gather(futures)
    assert [o.label for o in outcomes] == [s.label for s in specs]
    assert all(o.ok for o in outcomes), [o.error for o in outcomes]
    serial = [execute(s) for s in specs[:2]]
    assert [o.summary["total_sae"] for o in outcomes[:2]] == [o.summary["total_sae"] for o in serial]


@pytest.fixture
def short_spec_factory(fmu_dir):
    from auv_cosim.studies.sweep import RunSpec

    def make(n):
        base = parse_scenario({"scenario": {"name": "s", "duration": 200.0},
                               "current": {"V_c": 0.3, "force_amplitude": 20.0}}, origin="s.toml")
        return [RunSpec(f"seed {k}", dataclasses.replace(base, seed=k), str(fmu_dir)) for k in range(n)]
    return make


# --------------------------------------------------------------------------- determinism

def _cli(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "auv_cosim.cli", *args], capture_output=True, text=True,
                          **kwargs)


def test_two_runs_of_a_scenario_give_bit_identical_csv(fmu_dir, tmp_path):
    scen = tmp_path / "noisy.toml"
    scen.write_text('[scenario]\nname = "noisy"\nduration = 20.0\nseed = 5\n'
                    '[current]\nV_c = 0.5\nbeta_deg = 40.0\nforce_amplitude = 50.0\nmoment_amplitude = 50.0\n'
                    'sigma_V = 0.1\ntime_constant = 20.0\n')
    for out in ("a", "b"):
        assert _cli("run", str(scen), "--fmus", str(fmu_dir), "--out", str(tmp_path / out), "--quiet").returncode == 0
    assert (tmp_path / "a" / "results.csv").read_bytes() == (tmp_path / "b" / "results.csv").read_bytes()


@pytest.mark.parametrize("name", scenario_names())
def test_gauss_seidel_equals_in_process_on_every_shipped_scenario(fmu_dir, name):
    scenario = dataclasses.replace(load_scenario(name), duration=40.0)
    cosim = run_system(scenario.system(), fmu_dir, scenario.steps())
    inproc = run(inprocess_setup(scenario))
    assert cosim.series.rows == inproc.series.rows == 4001
    worst = max(float(np.max(np.abs(inproc.series[n] - cosim.series[n]))) for n in inproc.series.names)
    assert worst <= 1e-12


# --------------------------------------------------------------------------- output safety

def test_out_never_overwrites_another_runs_results_without_force(fmu_dir, tmp_path):
    scen = tmp_path / "short.toml"
    scen.write_text('[scenario]\nname = "short"\nduration = 5.0\n')
    out = tmp_path / "out"
    assert _cli("run", str(scen), "--fmus", str(fmu_dir), "--out", str(out), "--quiet").returncode == 0
    before = (out / "results.csv").read_bytes()
    other = _cli("run", str(scen), "--controller", "pid", "--fmus", str(fmu_dir), "--out", str(out), "--quiet")
    assert other.returncode == 2 and "holds the results of another run" in other.stderr
    assert (out / "results.csv").read_bytes() == before
    again = _cli("run", str(scen), "--fmus", str(fmu_dir), "--out", str(out), "--quiet")  # the same run: rerun
    assert again.returncode == 0
    forced = _cli("run", str(scen), "--controller", "pid", "--fmus", str(fmu_dir), "--out", str(out), "--quiet",
                  "--force")
    assert forced.returncode == 0
    assert json.loads((out / "summary.json").read_text())["controller"] == "pid"


def test_ctrl_c_leaves_a_readable_partial_csv(fmu_dir, tmp_path):
    out = tmp_path / "interrupted"
    scen = tmp_path / "long.toml"  # 3000 s of simulated time: far longer than the 5 s wait on any machine
    scen.write_text('[scenario]\nname = "long"\nduration = 3000.0\n')
    proc = subprocess.Popen([sys.executable, "-m", "auv_cosim.cli", "run", str(scen), "--fmus", str(fmu_dir),
                             "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    time.sleep(5.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted by the user" in err and "Traceback" not in err
    import pandas as pd
    frame = pd.read_csv(out / "results.csv")
    assert 10 < len(frame) < 300001 and frame["time"].is_monotonic_increasing
    assert json.loads((out / "summary.json").read_text())["failure"]["component"] == "master"


# --------------------------------------------------------------------------- parameter-set documents

@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["flatfish", "remus100"]), st.data())
def test_mutated_parameter_sets_are_valid_or_refused_with_one_clear_error(name, data):
    from auv_cosim.models.errors import ParameterError
    from auv_cosim.models.parameters import DATA_DIR, parse_vehicle
    doc = tomllib.loads((DATA_DIR / f"{name}.toml").read_text())

    def paths(table, prefix=()):
        for key, value in table.items():
            yield prefix + (key,)
            if isinstance(value, dict):
                yield from paths(value, prefix + (key,))

    path = data.draw(st.sampled_from(sorted(paths(doc))))
    node = doc
    for key in path[:-1]:
        node = node[key]
    value = data.draw(st.none() | VALUES)
    if value is None:
        del node[path[-1]]
    else:
        node[path[-1]] = _clean(value)
    try:
        parse_vehicle(doc, origin=f"{name}.toml")
    except ParameterError as exc:
        assert str(exc).startswith(f"{name}.toml: ") and "\n" not in str(exc)


# --------------------------------------------------------------------------- SSP documents

@pytest.fixture(scope="module")
def ssp_parts(fmu_dir, tmp_path_factory):
    """The SSD and FMUs of an exported short scenario with every parameter type."""
    import zipfile
    from auv_cosim.interop.export import write_ssp
    scenario = parse_scenario({"scenario": {"name": "short", "duration": 2.0}, "controller_parameters": {"mbc": {"bandwidth_scaling": True}},
                               "current": {"V_c": 0.2}}, origin="short.toml")
    path = write_ssp(scenario.system(), fmu_dir, tmp_path_factory.mktemp("ssp") / "short.ssp", stop_time=2.0)
    with zipfile.ZipFile(path) as z:
        return z.read("SystemStructure.ssd").decode(), {n: z.read(n) for n in z.namelist() if n.endswith(".fmu")}


SSD_VALUES = (st.sampled_from(["", " ", "0", "1", "-1", "true", "false", "NaN", "INF", "-INF", "1e308", "1e-300",
                               "0.01", "2.0", "abc", "resources/MBC.fmu", "resources/../x.fmu", "/etc/passwd",
                               "eta.x", "vehicle", "controller", "m/s", "rad", "99999999999", "1_0", "0x10"])
              | st.text(max_size=10))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(st.data())
def test_mutated_ssp_documents_are_read_or_refused_with_one_clear_error(ssp_parts, tmp_path, data):
    """An attribute set to a random value, an element removed or doubled: the archive is
    read (and then every value is of its type and the experiment is sound) or refused with
    one ExportError line naming the file; never another exception."""
    import copy
    import tempfile
    import zipfile
    from xml.etree import ElementTree as ET
    from auv_cosim.interop.export import ExportError
    from auv_cosim.interop.ssp_read import MAX_STEPS, read_ssp_file
    text, fmus = ssp_parts
    root = ET.fromstring(text)
    elements = list(root.iter())
    for _ in range(data.draw(st.integers(1, 3))):
        el = data.draw(st.sampled_from(elements))
        action = data.draw(st.sampled_from(["attribute", "remove", "double"]))
        parent = next((p for p in elements if el in list(p)), None)
        if action == "attribute" or parent is None:
            attr = data.draw(st.sampled_from(sorted(el.attrib) or ["name"]))
            el.set(attr, data.draw(SSD_VALUES))
        elif action == "remove":
            parent.remove(el)
        else:
            parent.append(copy.deepcopy(el))
    with tempfile.TemporaryDirectory(dir=tmp_path) as work:
        archive = Path(work) / "fuzz.ssp"
        with zipfile.ZipFile(archive, "w") as z:
            z.writestr("SystemStructure.ssd", ET.tostring(root))
            for name, blob in fmus.items():
                z.writestr(name, blob)
        try:
            read = read_ssp_file(archive, Path(work) / "x")
        except ExportError as exc:
            event("refused")
            assert str(exc).startswith("fuzz.ssp: ") and "\n" not in str(exc), str(exc)
        else:
            event("read")
            assert 1 <= read.steps <= MAX_STEPS and read.stop_time > read.start_time >= 0.0
            targets = [(c.target, c.target_variable) for c in read.system.connections]
            assert len(targets) == len(set(targets))
            for comp in read.system.components:
                for value in comp.parameters.values():
                    assert isinstance(value, (bool, int, float, str))
                    assert not isinstance(value, float) or math.isfinite(value)


# --------------------------------------------------------------------------- the extraction cache

def test_a_vanished_extraction_folder_is_extracted_again(fmu_dir, tmp_path):
    """What a cleaner of a shared /tmp does under a running session: the FMUs' extracted
    folders disappear; the next run extracts them again and runs."""
    import shutil
    from auv_cosim.engine import master
    scenario = dataclasses.replace(load_scenario("fig4"), duration=0.5)
    assert run_system(scenario.system(), fmu_dir, scenario.steps()).failure is None
    folders = set(master._EXTRACTED.values())
    assert folders
    for folder in folders:
        shutil.rmtree(folder)
    result = run_system(scenario.system(), fmu_dir, scenario.steps())
    assert result.failure is None and result.steps_done == 50
    assert all((f / "modelDescription.xml").is_file() for f in master._EXTRACTED.values() if f not in folders)
    copy = tmp_path / "Vehicle.fmu"  # a rebuilt FMU at the same path (another mtime): extracted anew
    shutil.copy2(fmu_dir / "Vehicle.fmu", copy)
    first = master._extract(copy)
    os.utime(copy, ns=(1, 1))
    assert master._extract(copy) != first
