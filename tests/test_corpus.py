"""The hostile corpus: bad files, bad archives, bad folders, signals and bad cluster
addresses, each given to the command line as a user gives it (a fresh process of
``python -m auv_cosim.cli``, under a timeout, so that a hang fails the case).

Every case must end in exit code 2 with one line on stderr and nothing created, or in a
clean partial result (exit 128 + the signal, a summary marked interrupted); never a
traceback, a hang or a crash (a negative return code). The families and their counts
are the README's reliability table (``FAMILIES`` below is checked against it).
"""
from __future__ import annotations

import hashlib
import json
import os
import resource
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import zipfile
from pathlib import Path

import pytest

from auv_cosim.inputs.scenario import parse_scenario
from auv_cosim.interop.export import write_ssp

TIMEOUT_S = 90.0


def _cli(*args, timeout=TIMEOUT_S, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "auv_cosim.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, **kwargs)


def _clean(proc: subprocess.CompletedProcess) -> None:
    """No traceback, no crash (a negative code is a death by signal)."""
    assert proc.returncode >= 0, f"crashed: {proc.returncode}\n{proc.stderr[-2000:]}"
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr[-3000:]


def _refused(proc: subprocess.CompletedProcess, *, contains: str = "", nothing: Path | None = None) -> None:
    """Exit code 2, one line naming the problem, and (if given) nothing created at ``nothing``."""
    _clean(proc)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("auv-cosim: error: "), proc.stderr
    assert contains in lines[0], lines[0]
    if nothing is not None:
        assert not nothing.exists(), f"{nothing} was created"


def _special(tmp_path: Path, kind: str, suffix: str) -> Path:
    """A path that is not an ordinary text file: a FIFO, a device, a folder, a loop, binary, huge."""
    path = tmp_path / f"input{suffix}"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dev-zero":
        path.symlink_to("/dev/zero")
    elif kind == "dev-null":
        path.symlink_to("/dev/null")
    elif kind == "folder":
        path.mkdir()
    elif kind == "symlink-loop":
        path.symlink_to(path)
    elif kind == "binary":
        path.write_bytes(bytes(range(256)) * 40)
    elif kind == "latin-1":
        path.write_bytes("[scenario]\nname = \"caf\xe9\"\n".encode("latin-1"))
    elif kind == "huge":
        path.write_bytes(b"# " + b"x" * (3 << 20) + b"\n")
    elif kind == "missing":
        pass
    else:
        raise ValueError(kind)
    return path


SPECIAL = ["fifo", "dev-zero", "dev-null", "folder", "symlink-loop", "binary", "latin-1", "huge", "missing"]

# --------------------------------------------------------------------------- scenario files

_DEEP = 3000
SCENARIOS = {
    "deep-array": "x = " + "[" * _DEEP + "]" * _DEEP,
    "deep-inline-table": "x = " + "{ a = " * _DEEP + "1" + " }" * _DEEP,
    "deep-dotted-table": "[" + ".".join(["a"] * 2000) + "]",
    "unit-array": '[vehicle_parameters]\n"eta0.x" = { value = 1.0, unit = ["m"] }',
    "unit-table": '[vehicle_parameters]\n"eta0.x" = { value = 1.0, unit = { m = 1 } }',
    "unit-number": '[vehicle_parameters]\n"eta0.x" = { value = 1.0, unit = 3 }',
    "duration-1e9": "[scenario]\nduration = 1e9",
    "duration-1e300": "[scenario]\nduration = 1e300",
    "duration-1e308": "[scenario]\nduration = 1e308",
    "duration-inf": "[scenario]\nduration = inf",
    "duration-nan": "[scenario]\nduration = nan",
    "duration-5e-10": "[scenario]\nduration = 5e-10",
    "duration-half-step": "[scenario]\nduration = 0.005",
    "duration-negative": "[scenario]\nduration = -3.0",
    "duration-text": '[scenario]\nduration = "' + "9" * 200000 + '"',
    "duration-array": "[scenario]\nduration = [1.0]",
    "name-nul": '[scenario]\nname = "a\\u0000b"',
    "name-parent": '[scenario]\nname = "../../escaped"',
    "name-absolute": '[scenario]\nname = "/tmp/escaped"',
    "name-space": '[scenario]\nname = "a b"',
    "name-empty": '[scenario]\nname = ""',
    "name-dot": '[scenario]\nname = "."',
    "name-long": '[scenario]\nname = "' + "a" * 65 + '"',
    "name-backslash": '[scenario]\nname = "a\\\\b"',
    "description-long": '[scenario]\ndescription = "' + "d" * 1001 + '"',
    "description-nul": '[scenario]\ndescription = "a\\u0000b"',
    "seed-2^32": "[scenario]\nseed = 4294967296",
    "seed-2^31": "[scenario]\nseed = 2147483648",
    "seed-int64": "[scenario]\nseed = 9223372036854775807",
    "seed-negative": "[scenario]\nseed = -1",
    "seed-float": "[scenario]\nseed = 1.5",
    "offset-x-1e308": "[initial]\nx = 1e308",
    "offset-psi-1e308": "[initial]\npsi_deg = 1e308",
    "offset-theta-89": "[initial]\ntheta_deg = 89.0",
    "speed-u-1e308": "[initial]\nu = 1e308",
    "current-V_c-1e308": "[current]\nV_c = 1e308",
    "current-sigma_V-1e308": "[current]\nsigma_V = 1e308",
    "current-alpha-1e308": "[current]\nalpha_deg = 1e308",
    "current-force-1e308": "[current]\nforce_amplitude = 1e308",
    "current-moment-1e308": "[current]\nmoment_amplitude = 1e308",
    "current-time-constant-0": "[current]\ntime_constant = 0.0",
    "guidance-lookahead-1e308": "[guidance]\nlookahead = 1e308",
    "gain-1e308": '[controller_parameters.mbc]\n"K_P.x" = 1e308',
    "gain-integer-huge": '[controller_parameters.mbc]\n"K_P.x" = 9223372036854775807',
    "gain-negative": '[controller_parameters.mbc]\n"K_P.x" = -1.0',
    "gain-string": '[controller_parameters.mbc]\n"K_P.x" = "high"',
    "gain-bool": '[controller_parameters.mbc]\n"K_P.x" = true',
    "thrust-limit-negative": '[vehicle_parameters]\n"actuators.thrust_max" = -5.0',
    "parameter-unknown": '[vehicle_parameters]\n"no.such" = 1.0',
    "parameter-string-long": '[vehicle_parameters]\nvehicle = "' + "v" * 5000 + '"',
    "form-unknown": '[controller_parameters.mbc]\nform = "magic"',
    "trajectory-unknown": '[scenario]\ntrajectory = "circle9"',
    "controller-unknown": '[scenario]\ncontroller = "lqr"',
    "section-unknown": "[junk]\na = 1",
}
# a scenario file needs a [scenario] table: give one to those that test another section
SCENARIOS = {case: doc if doc.startswith("[scenario]") else '[scenario]\nname = "bad"\n' + doc
             for case, doc in SCENARIOS.items()}
#: Scenario files naming a vehicle parameter file that is not an ordinary file.
VEHICLE_KINDS = ["fifo", "dev-zero", "binary", "folder", "missing"]


@pytest.mark.parametrize("case", sorted(SCENARIOS))
def test_scenario_file(case, tmp_path, fmu_dir):
    path = tmp_path / "bad.toml"
    path.write_text(SCENARIOS[case])
    _refused(_cli("run", path, "--fmus", fmu_dir, "--out", tmp_path / "out", "--quiet"), nothing=tmp_path / "out")


@pytest.mark.parametrize("kind", SPECIAL)
def test_scenario_special_file(kind, tmp_path, fmu_dir):
    path = _special(tmp_path, kind, ".toml")
    _refused(_cli("run", path, "--fmus", fmu_dir, "--out", tmp_path / "out", "--quiet", timeout=30),
             nothing=tmp_path / "out")


@pytest.mark.parametrize("kind", VEHICLE_KINDS)
def test_scenario_naming_a_vehicle_file_that_is_not_a_file(kind, tmp_path, fmu_dir):
    vehicle = _special(tmp_path, kind, ".toml")
    scen = tmp_path / "s.toml"
    scen.write_text(f'[scenario]\nvehicle = "{vehicle}"\nduration = 1.0\n')
    _refused(_cli("run", scen, "--fmus", fmu_dir, "--out", tmp_path / "out", "--quiet", timeout=30),
             nothing=tmp_path / "out")


def test_every_bad_scenario_value_names_the_key_and_the_limit(tmp_path, fmu_dir):
    path = tmp_path / "bad.toml"
    path.write_text(SCENARIOS["duration-1e308"])
    _refused(_cli("run", path, "--out", tmp_path / "out"), contains="scenario.duration = 1e+308: must be at most 86400")
    path.write_text(SCENARIOS["name-parent"])
    _refused(_cli("run", path, "--out", tmp_path / "out"), contains="scenario.name = '../../escaped': must be")
    path.write_text(SCENARIOS["seed-2^32"])
    _refused(_cli("run", path), contains="scenario.seed = 4294967296: must be at most 2147483647")
    path.write_text(SCENARIOS["gain-negative"])
    _refused(_cli("run", path, "--fmus", fmu_dir, "--out", tmp_path / "out"),
             contains="controller (MBC): MBC K_P[x] = -1:", nothing=tmp_path / "out")


# --------------------------------------------------------------------------- levels, vehicle and design files

LEVELS = {
    "deep": "x = " + "[" * _DEEP + "]" * _DEEP,
    "not-numbers": '[[factor]]\nname = "kp"\nparameters = ["K_P.x"]\nlevels = ["a", "b", "c"]',
    "level-1e308": '[[factor]]\nname = "kp"\nparameters = ["K_P.x"]\nlevels = [1e308, 2.0, 3.0]',
    "level-negative": '[[factor]]\nname = "kp"\nparameters = ["K_P.x"]\nlevels = [-1.0, 2.0, 3.0]',
    "parameter-unknown": '[[factor]]\nname = "kp"\nparameters = ["K_Q.x"]\nlevels = [1.0, 2.0, 3.0]',
    "no-factors": "a = 1",
    "level-counts": '[[factor]]\nname = "a"\nparameters = ["K_P.x"]\nlevels = [1.0, 2.0, 3.0]\n'
                    '[[factor]]\nname = "b"\nparameters = ["K_D.x"]\nlevels = [1.0, 2.0]',
}


@pytest.mark.parametrize("case", sorted(LEVELS) + [f"special-{k}" for k in SPECIAL])
def test_levels_file(case, tmp_path, fmu_dir):
    if case.startswith("special-"):
        path = _special(tmp_path, case.removeprefix("special-"), ".toml")
    else:
        path = tmp_path / "levels.toml"
        path.write_text(LEVELS[case])
    scen = tmp_path / "s.toml"
    scen.write_text('[scenario]\nname = "s"\nduration = 1.0\n')
    _refused(_cli("tune", scen, "--controller", "mbc", "--levels", path, "--workers", "0", "--fmus", fmu_dir,
                  "--out", tmp_path / "out", "--quiet", timeout=30), nothing=tmp_path / "out")


VEHICLES = {
    "deep": "x = " + "[" * _DEEP + "]" * _DEEP,
    "unit-array": '[vehicle]\nname = "v"\n[environment]\nrho = { value = 1000.0, unit = ["kg/m3"] }',
    "group-not-table": '[vehicle]\nname = "v"\n[environment]\nrho = { value = 1000.0, unit = "kg/m3" }\n'
                       'g = { value = 9.81, unit = "m/s2" }\n[rigid_body]\nm = { value = 1.0, unit = "kg" }',
    "empty": "",
}


@pytest.mark.parametrize("case", sorted(VEHICLES) + [f"special-{k}" for k in SPECIAL])
def test_vehicle_file(case, tmp_path):
    if case.startswith("special-"):
        path = _special(tmp_path, case.removeprefix("special-"), ".toml")
    else:
        path = tmp_path / "vehicle.toml"
        path.write_text(VEHICLES[case])
    _refused(_cli("roll", "--vehicle", path, timeout=30))


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "binary", "huge", "folder"])
def test_design_csv_file(kind, tmp_path):
    _refused(_cli("taguchi", "analyze", _special(tmp_path, kind, ".csv"), timeout=30))


# --------------------------------------------------------------------------- SSP archives

@pytest.fixture(scope="module")
def base_ssp(fmu_dir, tmp_path_factory):
    """A short exported scenario with a Boolean parameter (MBC bandwidth scaling on) and a current."""
    scenario = parse_scenario({"scenario": {"name": "short", "duration": 2.0}, "controller_parameters": {"mbc": {"bandwidth_scaling": True}},
                               "current": {"V_c": 0.2}}, origin="short.toml")
    path = tmp_path_factory.mktemp("ssp") / "short.ssp"
    return write_ssp(scenario.system(), fmu_dir, path, name="short", stop_time=2.0)


def _rewrite(base: Path, target: Path, ssd=None, members=None, method=zipfile.ZIP_DEFLATED) -> Path:
    """A copy of ``base`` with the SSD text edited and/or the member bytes edited (None drops one)."""
    with zipfile.ZipFile(base) as z, zipfile.ZipFile(target, "w", method) as out:
        for item in z.infolist():
            data = z.read(item.filename)
            if item.filename == "SystemStructure.ssd" and ssd is not None:
                data = ssd(data.decode()).encode()
            if members is not None:
                data = members(item.filename, data)
            if data is not None:
                out.writestr(item.filename, data)
    return target


def _patch_central(path: Path, offset: int, fmt: str, value: int, local_offset: int | None = None) -> Path:
    """Patch a field of the first central directory entry (and of its local header)."""
    data = bytearray(path.read_bytes())
    cd = data.find(b"PK\x01\x02")
    struct.pack_into(fmt, data, cd + offset, value)
    if local_offset is not None:
        struct.pack_into(fmt, data, local_offset, value)
    path.write_bytes(bytes(data))
    return path


def _replace(old: str, new: str):
    def edit(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, 1)
    return edit


SSD_EDITS = {
    "stop-time-text": _replace('stopTime="2.0"', 'stopTime="abc"'),
    "stop-time-nan": _replace('stopTime="2.0"', 'stopTime="NaN"'),
    "stop-before-start": _replace('stopTime="2.0"', 'stopTime="-1.0"'),
    "start-time-text": _replace('startTime="0.0"', 'startTime="soon"'),
    "start-time-negative": _replace('startTime="0.0"', 'startTime="-5.0"'),
    "step-zero": _replace('baseStepSize="0.01"', 'baseStepSize="0"'),
    "step-nan": _replace('baseStepSize="0.01"', 'baseStepSize="NaN"'),
    "step-negative": _replace('baseStepSize="0.01"', 'baseStepSize="-0.01"'),
    "step-tiny": _replace('baseStepSize="0.01"', 'baseStepSize="1e-300"'),
    "too-many-steps": _replace('stopTime="2.0"', 'stopTime="1e9"'),
    "not-whole-steps": _replace('stopTime="2.0"', 'stopTime="2.005"'),
    "boolean-yes": _replace('<ssv:Boolean value="true"', '<ssv:Boolean value="yes"'),
    "real-nan": _replace('<ssv:Real value="0.2"', '<ssv:Real value="NaN"'),
    "real-underscore": _replace('<ssv:Real value="0.2"', '<ssv:Real value="0_2"'),
    "real-wrong-unit": _replace('<ssv:Real value="0.2" unit="m/s"', '<ssv:Real value="0.2" unit="km/h"'),
    "integer-overflow": _replace('<ssv:Integer value="0"', '<ssv:Integer value="99999999999"'),
    "parameter-twice": _replace("</ssv:Parameters>", '<ssv:Parameter name="eta0.x"><ssv:Real value="0.5" unit="m" />'
                                                   "</ssv:Parameter></ssv:Parameters>"),
    "parameter-unknown": _replace('<ssv:Parameter name="V_c">', '<ssv:Parameter name="V_z">'),
    "two-sources": _replace("</ssd:Connections>",
                            '<ssd:Connection startElement="vehicle" startConnector="eta.x" endElement="controller" '
                            'endConnector="eta.x" /></ssd:Connections>'),
    "connection-incomplete": _replace("</ssd:Connections>",
                                      '<ssd:Connection startElement="vehicle" /></ssd:Connections>'),
    "external-binding": _replace("<ssd:ParameterBinding>", '<ssd:ParameterBinding source="params.ssv">'),
    "source-outside": _replace('source="resources/MBC.fmu"', 'source="resources/../MBC.fmu"'),
    "component-type": _replace('type="application/x-fmu-sharedlibrary"', 'type="application/x-ssp-definition"'),
    "entity": lambda t: t.replace("?>", "?><!DOCTYPE a [<!ENTITY e 'x'>]>", 1),
    "not-xml": lambda t: t[:len(t) // 2],
    "no-system": lambda t: t.replace("ssd:System ", "ssd:Sys ").replace("</ssd:System>", "</ssd:Sys>"),
    "bad-value-for-the-fmu": _replace('<ssv:Real value="0.2"', '<ssv:Real value="-3.0"'),
}


@pytest.mark.parametrize("case", sorted(SSD_EDITS))
def test_ssp_document(case, base_ssp, tmp_path):
    ssp = _rewrite(base_ssp, tmp_path / "bad.ssp", ssd=SSD_EDITS[case])
    _refused(_cli("run", ssp, "--out", tmp_path / "out", "--quiet"), nothing=tmp_path / "out")


def _bomb_declared(path: Path) -> Path:
    """A small archive whose directory declares a member of 4 GiB."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", b"<a/>")
    data = bytearray(path.read_bytes())
    cd = data.find(b"PK\x01\x02")
    struct.pack_into("<I", data, cd + 24, 0xFFFFFFFE)
    path.write_bytes(bytes(data))
    return path


def _lying_size(path: Path) -> Path:
    """A member that inflates to 8 MiB although the directory says 100 bytes."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", b"\0" * (8 << 20))
    data = bytearray(path.read_bytes())
    struct.pack_into("<I", data, data.find(b"PK\x01\x02") + 24, 100)
    struct.pack_into("<I", data, 22, 100)
    path.write_bytes(bytes(data))
    return path


def _many_members(path: Path) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for k in range(10_001):
            z.writestr(f"m{k}", b"")
    return path


def _member_outside(path: Path) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("../../outside.txt", b"x")
    return path


ARCHIVES = {
    "not-a-zip": lambda base, p: (p.write_text("not a zip"), p)[1],
    "truncated": lambda base, p: (p.write_bytes(base.read_bytes()[:len(base.read_bytes()) // 2]), p)[1],
    "corrupt-deflate": lambda base, p: (p.write_bytes(bytes(b ^ 0xFF if 2000 <= k < 2100 else b
                                                              for k, b in enumerate(base.read_bytes()))), p)[1],
    "encrypted-member": lambda base, p: _patch_central(_rewrite(base, p), 8, "<H", 1, 6),
    "bzip2-member": lambda base, p: _rewrite(base, p, method=zipfile.ZIP_BZIP2),
    "unknown-method": lambda base, p: _patch_central(_rewrite(base, p), 10, "<H", 99, 8),
    "bomb-declared-4GiB": lambda base, p: _bomb_declared(p),
    "lying-member-size": lambda base, p: _lying_size(p),
    "too-many-members": lambda base, p: _many_members(p),
    "member-outside": lambda base, p: _member_outside(p),
    "no-ssd": lambda base, p: _rewrite(base, p, members=lambda n, d: None if n.endswith(".ssd") else d),
    "fmu-missing": lambda base, p: _rewrite(base, p, members=lambda n, d: None if n.endswith("MBC.fmu") else d),
    "fmu-not-a-zip": lambda base, p: _rewrite(base, p, members=lambda n, d: b"text" if n.endswith("MBC.fmu") else d),
    "fmu-binary-broken": lambda base, p: _rewrite(base, p, members=_break_fmu_binary),
    "vehicle-parameter-fifo": lambda base, p: _rewrite(base, p, ssd=_vehicle_fifo(p.parent)),
}


def _break_fmu_binary(name: str, data: bytes) -> bytes:
    """The MBC FMU with its shared library replaced by text: loading it fails."""
    if not name.endswith("MBC.fmu"):
        return data
    import io
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as fmu, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as new:
        for item in fmu.infolist():
            new.writestr(item.filename, b"not a library" if item.filename.startswith("binaries/")
                         else fmu.read(item.filename))
    return out.getvalue()


def _vehicle_fifo(folder: Path):
    fifo = folder / "vehicle.toml"
    os.mkfifo(fifo)
    return _replace('<ssv:String value="flatfish"', f'<ssv:String value="{fifo}"')


@pytest.mark.parametrize("case", sorted(ARCHIVES) + [f"special-{k}" for k in ("fifo", "dev-zero", "folder")])
def test_ssp_archive(case, base_ssp, tmp_path):
    if case.startswith("special-"):
        ssp = _special(tmp_path, case.removeprefix("special-"), ".ssp")
    else:
        ssp = ARCHIVES[case](base_ssp, tmp_path / "bad.ssp")
    _refused(_cli("run", ssp, "--out", tmp_path / "out", "--quiet"), nothing=tmp_path / "out")
    assert not (tmp_path.parent / "outside.txt").exists()


def test_a_deflate_bomb_is_refused_before_any_byte_is_extracted(tmp_path, monkeypatch):
    """A real deflate bomb (zeros), refused from the directory's sizes; the limit is lowered
    here so that the bomb stays small to build."""
    from auv_cosim.inputs import files
    bomb = tmp_path / "bomb.ssp"
    info = zipfile.ZipInfo("resources/zeros.bin")
    info.compress_type = zipfile.ZIP_DEFLATED
    with zipfile.ZipFile(bomb, "w") as z, z.open(info, "w") as member:
        for _ in range(64):
            member.write(b"\0" * (1 << 20))
    assert bomb.stat().st_size < 200_000
    monkeypatch.setattr(files, "MAX_EXTRACTED_BYTES", 32 << 20)
    with pytest.raises(files.ArchiveError, match="would extract to 67108864 bytes, more than the limit"):
        files.extract_archive(bomb, tmp_path / "x", "SSP file")
    assert not (tmp_path / "x").exists()


def test_ssp_values_read_per_the_schema(base_ssp, tmp_path):
    """xs:boolean "1" is true, and startTime is honoured: the run goes from start to stop."""
    ssp = _rewrite(base_ssp, tmp_path / "ok.ssp", ssd=lambda t: _replace('<ssv:Boolean value="true"',
                                                                        '<ssv:Boolean value=" 1 "')(
        _replace('startTime="0.0"', 'startTime="1.0"')(_replace('stopTime="2.0"', 'stopTime="3.0"')(t))))
    from auv_cosim.interop.ssp_read import read_ssp_file
    read = read_ssp_file(ssp, tmp_path / "x")
    assert read.system.component("controller").parameters["bandwidth_scaling"] is True
    assert (read.start_time, read.stop_time, read.steps) == (1.0, 3.0, 200)
    proc = _cli("run", ssp, "--out", tmp_path / "out", "--quiet")
    _clean(proc)
    assert proc.returncode == 0, proc.stderr
    import pandas as pd
    frame = pd.read_csv(tmp_path / "out" / "results.csv")
    assert frame["time"].iloc[0] == 1.0 and frame["time"].iloc[-1] == pytest.approx(3.0) and len(frame) == 201


# --------------------------------------------------------------------------- output folders

def _digests(folder: Path) -> dict[str, str]:
    """SHA-256 of the result files (not of the lock file, which holds the last writer's pid)."""
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())
            if p.is_file() and p.name != ".auv-cosim.lock"}


@pytest.fixture
def scenario_file(tmp_path):
    def make(duration: float, name: str = "out", extra: str = "") -> Path:
        path = tmp_path / f"{name}-{duration:g}.toml"
        path.write_text(f'[scenario]\nname = "{name}"\nduration = {duration}\n{extra}')
        return path
    return make


def test_out_that_is_a_file_or_below_a_file(tmp_path, scenario_file, fmu_dir):
    target = tmp_path / "afile"
    target.write_text("mine")
    _refused(_cli("run", scenario_file(1.0), "--fmus", fmu_dir, "--out", target), contains="is not a folder")
    _refused(_cli("run", scenario_file(1.0), "--fmus", fmu_dir, "--out", target / "sub"),
             contains="cannot write into")
    assert target.read_text() == "mine"


@pytest.mark.parametrize("command", ["tune", "sweep", "ssp"])
def test_every_command_guards_its_out(command, tmp_path, scenario_file, fmu_dir, base_ssp):
    """--out holding a run's results: refused by tune, sweep and .ssp runs, before running."""
    out = tmp_path / "run"
    scen = scenario_file(1.0)
    assert _cli("run", scen, "--fmus", fmu_dir, "--out", out, "--quiet").returncode == 0
    before = _digests(out)
    args = {"tune": ("tune", scen, "--controller", "pid", "--workers", "0", "--fmus", fmu_dir),
            "sweep": ("sweep", scen, "--workers", "0", "--fmus", fmu_dir),
            "ssp": ("run", base_ssp)}[command]
    _refused(_cli(*args, "--out", out, "--quiet"), contains="holds the results of another")
    assert _digests(out) == before


def test_two_processes_on_one_out(tmp_path, scenario_file, fmu_dir):
    out = tmp_path / "out"
    first = subprocess.Popen([sys.executable, "-m", "auv_cosim.cli", "run", str(scenario_file(1000.0)),
                              "--fmus", str(fmu_dir), "--out", str(out), "--quiet"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not ((out / ".auv-cosim.lock").exists() and (out / ".auv-cosim.lock").read_text().strip()):
            assert time.monotonic() < deadline and first.poll() is None
            time.sleep(0.1)
        second = _cli("run", scenario_file(1000.0), "--fmus", fmu_dir, "--out", out, "--quiet", "--force")
        _refused(second, contains=f"is being written by another auv-cosim process (pid {first.pid})")
    finally:
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=60)
    assert first.returncode == 143, err
    assert json.loads((out / "summary.json").read_text())["interrupted"] is True


def test_a_full_disk_keeps_the_previous_results(tmp_path, scenario_file, fmu_dir):
    """A file-size limit (what a full disk does to a write: ENOSPC, here EFBIG) while the
    CSV is written (of a longer run: ``--force``): exit 1, one line naming the folder, the
    previous run untouched."""
    out = tmp_path / "out"
    assert _cli("run", scenario_file(2.0), "--fmus", fmu_dir, "--out", out, "--quiet").returncode == 0
    before = _digests(out)

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 20, 1 << 20))

    proc = subprocess.run([sys.executable, "-m", "auv_cosim.cli", "run", str(scenario_file(60.0)), "--fmus",
                           str(fmu_dir), "--out", str(out), "--quiet", "--force"], capture_output=True,
                          text=True, timeout=TIMEOUT_S, preexec_fn=limit)
    _clean(proc)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.strip() == (f"auv-cosim: error: cannot write the results to {out}: File too large "
                                   "(the folder keeps its previous results)")
    assert _digests(out) == before
    assert not [p for p in tmp_path.iterdir() if "staging" in p.name]


def test_a_rerun_that_fails_at_t0_leaves_no_plots_of_the_old_run(tmp_path, scenario_file, fmu_dir):
    """A gain the FMU refuses (what used to fail at t = 0): refused before the run, the old
    run stays whole. A rerun that writes no plots (one recorded row; another run, as the CSV
    differs: ``--force``): the old plots go."""
    out = tmp_path / "out"
    assert _cli("run", scenario_file(2.0), "--fmus", fmu_dir, "--out", out, "--quiet").returncode == 0
    before = _digests(out)
    assert "errors.png" in before
    bad = scenario_file(2.0, name="out", extra='[controller_parameters.mbc]\n"K_P.x" = -1.0\n')
    _refused(_cli("run", bad, "--fmus", fmu_dir, "--out", out, "--quiet"), contains="K_P[x] = -1:")
    assert _digests(out) == before
    again = ("run", scenario_file(2.0), "--fmus", fmu_dir, "--out", out, "--quiet", "--decimate", "1000")
    _refused(_cli(*again), contains="holds the results of another run")
    proc = _cli(*again, "--force")
    _clean(proc)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["files"]) == {"results.csv", "units.json"} == set(_digests(out)) - {"summary.json"}


# --------------------------------------------------------------------------- signals

@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 130)])
def test_a_signal_during_a_run_writes_a_partial_run(sig, code, tmp_path, scenario_file, fmu_dir):
    out = tmp_path / "out"
    env = {**os.environ, "TMPDIR": str(tmp_path / "tmp")}
    (tmp_path / "tmp").mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "auv_cosim.cli", "run", str(scenario_file(3000.0)), "--fmus",
                             str(fmu_dir), "--out", str(out), "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(5.0)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "Traceback" not in err and f"interrupted by {'the user' if sig == signal.SIGINT else sig.name}" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["signal"] == sig.name
    assert 0 < summary["stopped_at_s"] < 3000.0 and summary["steps"] == round(summary["stopped_at_s"] / 0.01)
    assert list((tmp_path / "tmp").iterdir()) == []  # the extracted FMUs are removed


def _wait_until_signals_are_taken(pid: int, timeout: float = 30.0) -> None:
    """Until the process takes SIGTERM: the first line of the project's code does that (the
    interpreter itself takes only SIGINT), so the imports come after this moment."""
    bit = 1 << (signal.SIGTERM - 1)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        status = Path(f"/proc/{pid}/status").read_text()
        caught = next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:"))
        if int(caught, 16) & bit:
            return
        time.sleep(0.001)
    raise AssertionError("the process never took SIGTERM")


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads the signal mask from /proc")
@pytest.mark.parametrize("delay", [0.0, 0.05, 0.2, 0.5, 1.0, 2.0])
def test_ctrl_c_at_any_moment_of_start_up_is_one_line(delay, tmp_path, scenario_file, fmu_dir):
    """From the first line of the project's code on, during the imports and the start of the
    run (the interpreter's own start-up before that line is out of the project's reach)."""
    proc = subprocess.Popen([sys.executable, "-m", "auv_cosim.cli", "run", str(scenario_file(1000.0)), "--fmus",
                             str(fmu_dir), "--out", str(tmp_path / "out"), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_until_signals_are_taken(proc.pid)
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def _interrupted_sweep(tmp_path: Path, scenario: Path, fmu_dir: Path, workers: int, runs: int,
                       group: bool) -> tuple[subprocess.Popen, list[str], dict]:
    """Start a sweep, send SIGINT once two runs are done while it still runs (however fast the
    runs are on the machine), to the CLI alone or to its whole process group as a terminal's
    Ctrl-C does; return the process, its stderr lines and its sweep.json."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "auv_cosim.cli", "sweep", str(scenario), "--vary",
                             "seed=" + ",".join(str(k) for k in range(1, runs + 1)), "--workers", str(workers),
                             "--fmus", str(fmu_dir), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=group)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True)
    reader.start()
    deadline = time.monotonic() + 180
    while not any(f": 2/{runs} runs done" in line for line in lines) and time.monotonic() < deadline:
        assert proc.poll() is None, "".join(lines)
        time.sleep(0.05)
    assert proc.poll() is None, f"the sweep ended before it could be interrupted: {''.join(lines)}"
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    reader.join(timeout=10)
    err = "".join(lines)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "sweep interrupted by the user (Ctrl-C) after" in lines[-1], err
    assert all("runs done" in line for line in lines[:-1]), err  # nothing but progress before the one message
    return proc, lines, json.loads((out / "sweep.json").read_text())


def test_ctrl_c_in_a_serial_sweep_stops_the_whole_sweep(tmp_path, scenario_file, fmu_dir):
    _, _, record = _interrupted_sweep(tmp_path, scenario_file(300.0), fmu_dir, workers=0, runs=8, group=False)
    assert record["interrupted"] is True and 2 <= record["runs_done"] < 8
    assert all(not r["error"] for r in record["runs"])  # no interrupted run is reported as a result


def test_ctrl_c_to_the_process_group_of_a_dask_sweep(tmp_path, scenario_file, fmu_dir):
    """Ctrl-C in a terminal reaches the client, the scheduler and the workers at once."""
    _, _, record = _interrupted_sweep(tmp_path, scenario_file(300.0), fmu_dir, workers=2, runs=16, group=True)
    assert record["interrupted"] is True and 2 <= record["runs_done"] == len(record["runs"]) < 16


def test_a_signal_in_the_confirmation_run_reports_no_confirmation(tmp_path, fmu_dir, monkeypatch, capsys):
    """A real SIGINT arrives when the confirmation run starts: exit 130, the array's analysis
    is written, and no confirmation SAE is made up."""
    from auv_cosim import cli
    from auv_cosim.studies import sweep
    real = sweep.execute

    def execute(spec):
        if spec.label.startswith("confirmation"):
            os.kill(os.getpid(), signal.SIGINT)
        return real(spec)

    monkeypatch.setattr(sweep, "execute", execute)
    scen = tmp_path / "s.toml"
    scen.write_text('[scenario]\nname = "s"\nduration = 5.0\n')
    code = cli.main(["tune", str(scen), "--controller", "pid", "--workers", "0", "--fmus", str(fmu_dir),
                     "--out", str(tmp_path / "t"), "--json"])
    assert code == 130
    report = json.loads(capsys.readouterr().out)
    assert report["confirmation_response"] is None and report["interrupted"] is True and len(report["runs"]) == 9
    assert json.loads((tmp_path / "t" / "tune.json").read_text())["confirmation_response"] is None


# --------------------------------------------------------------------------- Dask

@pytest.mark.parametrize("address, message", [
    ("not an address", "not an address of the form tcp://host:port"),
    ("udp://127.0.0.1:8786", "unknown scheme 'udp'"),
    ("tls://127.0.0.1:8786", "tls:// needs TLS certificates"),
    ("inproc://192.0.2.2/1/1", "inproc:// is only reachable inside the process"),
    ("", "give an address such as tcp://host:8786"),
    ("tcp://127.0.0.1:99999", "port 99999 is not between 1 and 65535"),
    ("tcp://127.0.0.1", "not an address of the form"),
])
def test_bad_scheduler_address(address, message, tmp_path, scenario_file, fmu_dir):
    _refused(_cli("sweep", scenario_file(1.0), "--scheduler", address, "--fmus", fmu_dir, "--out", tmp_path / "o",
                  "--quiet", timeout=30), contains=message)


def test_a_scheduler_that_accepts_and_never_answers(tmp_path, scenario_file, fmu_dir):
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)
    accepted = []
    threading.Thread(target=lambda: accepted.append(listener.accept()), daemon=True).start()
    start = time.monotonic()
    try:
        proc = _cli("sweep", scenario_file(1.0), "--scheduler", f"tcp://127.0.0.1:{listener.getsockname()[1]}",
                    "--fmus", fmu_dir, "--out", tmp_path / "o", "--quiet", timeout=40)
    finally:
        listener.close()
    assert time.monotonic() - start < 25.0
    _refused(proc, contains="did not answer within 10 s")
    assert accepted  # it did connect: the wait was for the handshake


def test_more_workers_than_cores_are_capped_with_a_warning(tmp_path, scenario_file, fmu_dir):
    from auv_cosim.studies.cluster import usable_cores
    proc = _cli("sweep", scenario_file(1.0), "--vary", "seed=1,2", "--workers", "64", "--fmus", fmu_dir,
                "--out", tmp_path / "o", "--quiet")
    _clean(proc)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == (f"auv-cosim: warning: --workers 64 is more than the {usable_cores()} cores of "
                                   f"this machine: using {usable_cores()} workers")


#: The families of this corpus and the tests that make them up (the README's table).
FAMILIES = {
    "scenario files": ["test_scenario_file", "test_scenario_special_file",
                       "test_scenario_naming_a_vehicle_file_that_is_not_a_file",
                       "test_every_bad_scenario_value_names_the_key_and_the_limit"],
    "levels, parameter-set and design files": ["test_levels_file", "test_vehicle_file", "test_design_csv_file"],
    "SSP archives": ["test_ssp_document", "test_ssp_archive", "test_a_deflate_bomb_is_refused_before_any_byte_is_extracted",
                     "test_ssp_values_read_per_the_schema"],
    "output folders": ["test_out_that_is_a_file_or_below_a_file", "test_every_command_guards_its_out",
                       "test_two_processes_on_one_out", "test_a_full_disk_keeps_the_previous_results",
                       "test_a_rerun_that_fails_at_t0_leaves_no_plots_of_the_old_run"],
    "signals": ["test_a_signal_during_a_run_writes_a_partial_run", "test_ctrl_c_at_any_moment_of_start_up_is_one_line",
                "test_ctrl_c_in_a_serial_sweep_stops_the_whole_sweep", "test_ctrl_c_to_the_process_group_of_a_dask_sweep",
                "test_a_signal_in_the_confirmation_run_reports_no_confirmation"],
    "Dask": ["test_bad_scheduler_address", "test_a_scheduler_that_accepts_and_never_answers",
             "test_more_workers_than_cores_are_capped_with_a_warning"],
}


def test_every_test_of_the_corpus_is_in_a_family():
    tests = {name for name in globals() if name.startswith("test_") and name != "test_every_test_of_the_corpus_is_in_a_family"}
    listed = {t for names in FAMILIES.values() for t in names}
    assert tests == listed
