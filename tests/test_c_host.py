"""The FMUs in a host that is not Python: a small C program (tests/native/c_host.c, compiled
here) loads the Vehicle and MBC FMUs with dlopen, couples them on fig4's reference for a
few hundred steps, frees and unloads them and exits; its outputs must equal fmpy's bit
for bit, with every legal form of the resource URI, in an environment that holds only
what ``auv-cosim host-env`` prints, also with another python3 first on PATH."""
from __future__ import annotations

import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from native_support import (URI_FORMS, compile_c_host, minimal_env, parse_rows, run_in_fmpy,
                            vehicle_mbc_plan)
from auv_cosim.engine.build import built_binary

STEPS = 300
RUNS = 20
#: A folder name with characters that a file URI must percent-encode.
AWKWARD = "fmu#dir+%25x"


@pytest.fixture(scope="module")
def setup(fmu_dir, tmp_path_factory):
    if built_binary(fmu_dir / "Vehicle.fmu") != "native":
        pytest.skip("the FMUs carry PythonFMU's binary (no C compiler at build time)")
    root = tmp_path_factory.mktemp("c_host")
    exe = compile_c_host(root)
    plan = vehicle_mbc_plan(fmu_dir, root / AWKWARD, STEPS)
    return exe, plan, root, run_in_fmpy(plan)


def host_env_lines(fmu_dir: Path) -> dict[str, str]:
    """The variables ``auv-cosim host-env`` sets for this environment (sh syntax)."""
    proc = subprocess.run([sys.executable, "-m", "auv_cosim.cli", "host-env", "--fmus", str(fmu_dir)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    env = {}
    for line in proc.stdout.splitlines():
        if line.startswith("export "):
            name, _, value = line[len("export "):].partition("=")
            env[name] = shlex.split(value)[0]
    return env


def _run(exe: Path, plan_file: Path, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([str(exe), "run", str(plan_file)], capture_output=True, text=True, env=env,
                          timeout=300, cwd=plan_file.parent)


@pytest.mark.parametrize("form", URI_FORMS)
def test_c_host_equals_fmpy_bit_for_bit_and_exits_cleanly_20_times(setup, fmu_dir, form):
    exe, plan, root, expected = setup
    env = minimal_env(host_env_lines(fmu_dir))
    assert set(env) <= {"TMPDIR"}, f"the native binary should need nothing, host-env prints {env}"
    plan_file = plan.write(root / f"plan_{form}.txt", form)
    first = _run(exe, plan_file, env)
    assert first.returncode == 0, first.stderr
    rows = parse_rows(first.stdout)
    assert rows.shape == (STEPS + 1, expected.shape[1])
    assert np.array_equal(rows, expected)  # bit for bit (%.17g round-trips doubles)
    assert rows[-1, 2] > rows[0, 2] + 0.5  # the vehicle moved along x (eta.x, the first output)
    for run in range(RUNS - 1):
        again = _run(exe, plan_file, env)
        assert again.returncode == 0, f"run {run + 2}: exit {again.returncode}: {again.stderr[-2000:]}"
        assert again.stdout == first.stdout


def test_c_host_with_another_python3_first_on_path(setup, fmu_dir, tmp_path):
    exe, plan, root, expected = setup
    other = Path("/usr/bin/python3")
    if not other.is_file() or other.resolve() == Path(sys.base_prefix, "bin", "python3").resolve():
        pytest.skip("no second python3 on this machine")
    shadow = tmp_path / "bin"
    shadow.mkdir()
    (shadow / "python3").symlink_to(other)
    env = minimal_env({**host_env_lines(fmu_dir), "PATH": f"{shadow}:/usr/bin:/bin"})
    plan_file = plan.write(root / "plan_path.txt", "triple")
    for run in range(RUNS):
        proc = _run(exe, plan_file, env)
        assert proc.returncode == 0, f"run {run + 1}: {proc.stderr[-2000:]}"
        assert np.array_equal(parse_rows(proc.stdout), expected)


def test_pythonhome_overrides_the_recorded_home(setup, tmp_path):
    """A PYTHONHOME without the standard library: fmi2Instantiate refuses (NULL, a message),
    the host is not aborted by Python's initialisation."""
    exe, plan, root, _ = setup
    env = minimal_env({"PYTHONHOME": str(tmp_path)})
    proc = _run(exe, plan.write(root / "plan_home.txt", "triple"), env)
    assert proc.returncode == 1, proc.stderr
    assert "standard library is not at" in proc.stderr and str(tmp_path) in proc.stderr
    assert "fmi2Instantiate of vehicle" in proc.stderr and "returned NULL" in proc.stderr


PYTHON_HOST = """
import sys
from fmpy import simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy import extract, read_model_description
for name in ("Vehicle", "MBC"):  # loaded, run, freed and unloaded by fmpy
    result = simulate_fmu(sys.argv[1] + "/" + name + ".fmu", stop_time=0.5, step_size=0.01)
    assert abs(result["time"][-1] - 0.5) < 1e-9
md = read_model_description(sys.argv[1] + "/Vehicle.fmu")  # and one the host never frees
slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(sys.argv[1] + "/Vehicle.fmu"),
                  modelIdentifier="Vehicle", instanceName="kept")
slave.instantiate()
slave.setupExperiment(startTime=0.0)
slave.enterInitializationMode()
slave.exitInitializationMode()
slave.doStep(0.0, 0.01)
"""


def test_a_python_host_exits_cleanly_20_times(fmu_dir):
    """fmpy unloads the FMUs, or leaves one instance alive, and the interpreter then ends as
    usual (no os._exit): the exit code is the host's in every run."""
    if built_binary(fmu_dir / "Vehicle.fmu") != "native":
        pytest.skip("the FMUs carry PythonFMU's binary, which can crash at exit")
    for run in range(RUNS):
        proc = subprocess.run([sys.executable, "-c", PYTHON_HOST, str(fmu_dir)], capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, f"run {run + 1}: exit {proc.returncode}: {proc.stderr[-2000:]}"
