"""The FMUs' binary: the project's FMI layer compiled at build time, PythonFMU's prebuilt one
where no compiler works (with a warning), what each records, and ``auv-cosim host-env``."""
from __future__ import annotations

import json
import shlex
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import pythonfmu
from fmpy import read_model_description

from native_support import (compile_c_host, minimal_env, parse_rows, run_in_fmpy, run_probe, extract,
                            vehicle_mbc_plan)
from auv_cosim.engine import native
from auv_cosim.engine.build import build_all, built_binary, source_hash, validate
from auv_cosim.engine.hostenv import host_environment, shell_lines

STOCK_LIBRARY = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"


def _library(fmu: Path) -> bytes:
    with zipfile.ZipFile(fmu) as z:
        return z.read(f"binaries/linux64/{fmu.stem}.so")


@pytest.fixture(scope="module")
def stock_dir(tmp_path_factory):
    """Vehicle and MBC built as on a machine without a C compiler."""
    out = tmp_path_factory.mktemp("stock")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CC", "/nonexistent/cc")
        with pytest.warns(native.NativeBuildWarning, match="no C compiler found"):
            build_all(out, names=("Vehicle", "MBC"))
    return out


def test_without_a_compiler_the_fmus_keep_pythonfmus_binary_and_say_so(stock_dir):
    for name in ("Vehicle", "MBC"):
        fmu = stock_dir / f"{name}.fmu"
        assert built_binary(fmu) == native.STOCK
        assert _library(fmu) == STOCK_LIBRARY.read_bytes()
        assert f"resources/{native.CONFIG_NAME}" not in zipfile.ZipFile(fmu).namelist()
        assert validate(fmu) == []


def test_the_native_binary_replaces_it_and_records_the_guid_and_the_python(fmu_dir):
    fmu = fmu_dir / "Vehicle.fmu"
    if native.intended_binary() != native.NATIVE:
        pytest.skip("no C compiler: the FMUs carry PythonFMU's binary")
    assert built_binary(fmu) == native.NATIVE
    assert _library(fmu) != STOCK_LIBRARY.read_bytes()
    with zipfile.ZipFile(fmu) as z:
        config = dict(line.split("=", 1) for line in z.read(f"resources/{native.CONFIG_NAME}").decode().splitlines()
                      if "=" in line and not line.startswith("#"))
        info = json.loads(z.read("resources/build_info.json"))
    assert config["guid"] == read_model_description(str(fmu)).guid
    where = native.python_locations()
    assert config["home"] == where.home == sys.base_prefix and config["libpython"] == where.libpython
    assert info["binary"] == native.NATIVE
    # no Python symbol is linked: the library loads in any host
    nm = subprocess.run(["nm", "-D", "--undefined-only", str(extract(fmu, fmu_dir / "nm") / "binaries" / "linux64"
                                                               / "Vehicle.so")], capture_output=True, text=True)
    if nm.returncode == 0:
        assert " Py" not in nm.stdout and "_Py" not in nm.stdout


def test_the_build_hash_covers_the_c_source(tmp_path, monkeypatch):
    before = source_hash()
    changed = tmp_path / "fmi2_python.c"
    changed.write_bytes(native.SOURCE.read_bytes() + b"\n/* changed */\n")
    monkeypatch.setattr(native, "SOURCE", changed)
    assert source_hash() != before


def test_a_compiler_that_fails_falls_back_with_the_reason(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "false")  # exists, fails
    if native.platform_folder() is None:
        pytest.skip("the native layer is built on 64-bit Linux only")
    with pytest.warns(native.NativeBuildWarning, match="compiling fmi2_python.c failed"):
        built = build_all(tmp_path, names=("Reference",))
    assert built_binary(built["Reference"]) == native.STOCK


# --------------------------------------------------------------------------- host-env

def _cli(*args):
    return subprocess.run([sys.executable, "-m", "auv_cosim.cli", *args], capture_output=True, text=True)


def test_host_env_says_the_native_binary_needs_nothing(fmu_dir):
    if built_binary(fmu_dir / "Vehicle.fmu") != native.NATIVE:
        pytest.skip("the FMUs carry PythonFMU's binary")
    proc = _cli("host-env", "--fmus", str(fmu_dir))
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert all(line.startswith("#") for line in lines)  # nothing to set
    assert "needs nothing" in lines[0]
    where = native.python_locations()
    assert any(f"PYTHONHOME={shlex.quote(where.home)}" in line for line in lines)
    assert any(f"AUV_COSIM_LIBPYTHON={shlex.quote(where.libpython)}" in line for line in lines)
    csh = _cli("host-env", "--fmus", str(fmu_dir), "--shell", "csh").stdout
    assert f"setenv PYTHONHOME {shlex.quote(where.home)}" in csh


def test_host_env_of_pythonfmus_binary_is_what_a_c_host_needs(stock_dir, tmp_path):
    """Without the printed lines fmi2Instantiate fails; with them (and nothing else) the C host
    computes fmpy's results bit for bit. PythonFMU's binary may still abort at unload."""
    env = host_environment(stock_dir)
    assert set(env.needed) == {"LD_PRELOAD", "PYTHONHOME", "PYTHONPATH"}
    lines = shell_lines(env, "sh")
    exe = compile_c_host(tmp_path)
    plan = vehicle_mbc_plan(stock_dir, tmp_path / "fmus", 100)
    plan_file = plan.write(tmp_path / "plan.txt", "triple")
    bare = subprocess.run([str(exe), "run", str(plan_file)], capture_output=True, text=True, env=minimal_env(),
                          timeout=300)
    assert bare.returncode == 1 and "undefined symbol" in bare.stderr  # its library does not even load
    script = "\n".join(lines + [f"exec {shlex.quote(str(exe))} run {shlex.quote(str(plan_file))}"])
    proc = subprocess.run(["/bin/sh", "-c", script], capture_output=True, text=True, env=minimal_env(), timeout=300)
    rows = parse_rows(proc.stdout)
    assert np.array_equal(rows, run_in_fmpy(plan)), proc.stderr[-2000:]
    assert proc.returncode in (0, -6, 134, -11, 139), proc.stderr[-2000:]  # 134/139: the unload crash


def test_host_env_without_fmus_is_one_line_and_exit_2(tmp_path):
    proc = _cli("host-env", "--fmus", str(tmp_path))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no FMUs" in proc.stderr


# --------------------------------------------------------------------------- the fallback is no worse

STOCK_PROBES = {  # misuse that used to crash PythonFMU's binary or return garbage: now logged, no crash
    "invalid value reference": ("""
c = inst(); init(c); status, values = get_real(c, 99999, 0); rec("values", values); rec("step", step(c)); finish(c)
""", {"values": [0.0, 0.0], "step": 0, "terminate": 0}, "value reference 99999 is not a variable of Vehicle"),
    "integer of a real": ("""
c = inst(); init(c); v = (ctypes.c_int * 1)(); F["fmi2GetInteger"](c, vrs(VR["eta.x"]), 1, v); rec("step", step(c))
finish(c)
""", {"step": 0, "terminate": 0}, "(eta.x) is a Real, not an Integer"),
    "corrupted state": ("""
c = inst(); init(c, {"nu0.u": 1.0}); data = state_bytes(c); status, s = deserialize(c, data[:5] + b"{broken")
rec("set", F["fmi2SetFMUstate"](c, s)); rec("step", step(c)); finish(c)
""", {"step": 0, "terminate": 0}, "the serialized state is corrupted"),
    "second initialization mode": ("""
c = inst(); init(c, {"nu0.u": 1.0}); step(c); before = get_real(c, VR["eta.x"])[1]
F["fmi2EnterInitializationMode"](c); F["fmi2ExitInitializationMode"](c)
rec("unchanged", get_real(c, VR["eta.x"])[1] == before); finish(c)
""", {"unchanged": True, "terminate": 0}, "a second Initialization Mode would reset it"),
    "negative step": ("""
c = inst(); init(c); rec("step", step(c, 0.0, -0.01)); rec("step2", step(c)); finish(c)
""", {"step": 2, "step2": 0, "terminate": 0}, "the step size must be positive"),
}


@pytest.mark.parametrize("name", list(STOCK_PROBES))
def test_pythonfmus_binary_is_no_worse_than_before(stock_dir, tmp_path, name):
    body, expected, phrase = STOCK_PROBES[name]
    folder = extract(stock_dir / "Vehicle.fmu", tmp_path / "Vehicle")
    # PythonFMU's binary logs only with loggingOn, and its teardown can crash
    proc, out = run_probe(folder, body, tmp_path, hard_exit=True, logging_on=True)
    for key, value in expected.items():
        assert out.get(key) == value, (key, out)
    assert any(phrase in text for status, text in out["messages"] if status >= 3), out["messages"]
