"""Helpers of the C-host and misuse tests: the C host (tests/native/c_host.c) compiled at
test time, extracted FMUs, plans of coupled runs and the same runs through fmpy."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from auv_cosim.engine import native

HERE = Path(__file__).resolve().parent
C_HOST = HERE / "native" / "c_host.c"
URI_FORMS = ("triple", "single", "localhost")
#: One probe may take this long before it counts as a hang (s).
PROBE_TIMEOUT = 120


def compile_c_host(out: Path) -> Path:
    """The C host built with the system C compiler (the test is skipped without one)."""
    cc = native.compiler()
    if cc is None:
        pytest.skip("no C compiler ($CC, cc, gcc or clang): the C host cannot be built")
    exe = out / "c_host"
    proc = subprocess.run([*cc, "-std=c99", "-O1", "-g", "-Wall", f"-I{native.fmi_headers()}", str(C_HOST),
                           "-o", str(exe), "-ldl"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe


def extract(fmu: Path, folder: Path) -> Path:
    from fmpy import extract as fmpy_extract
    folder.mkdir(parents=True, exist_ok=True)
    return Path(fmpy_extract(str(fmu), unzipdir=str(folder)))


@dataclass
class Unit:
    """One FMU of a plan: label, extracted folder, model description."""

    label: str
    folder: Path
    md: object
    outputs: list[int] = field(default_factory=list)
    parameters: dict[int, float] = field(default_factory=dict)
    table: list[int] = field(default_factory=list)

    @property
    def vr(self) -> dict[str, int]:
        return {v.name: v.valueReference for v in self.md.modelVariables}


@dataclass
class Plan:
    """A Gauss-Seidel run of FMUs with connections and tabled inputs (see c_host.c)."""

    units: list[Unit]
    connections: list[tuple[str, int, str, int]]
    rows: np.ndarray
    steps: int
    h: float = 0.01

    def write(self, path: Path, uri_form: str) -> Path:
        lines = [f"uri {uri_form}", f"steps {self.steps}", f"step {self.h!r}"]
        for u in self.units:
            lines.append(f"fmu {u.label} {u.folder} {u.md.coSimulation.modelIdentifier} {u.md.guid}")
        for u in self.units:
            lines += [f"real {u.label} {vr} {value!r}" for vr, value in u.parameters.items()]
            lines += [f"out {u.label} {vr}" for vr in u.outputs]
        lines += [f"connect {s} {svr} {d} {dvr}" for s, svr, d, dvr in self.connections]
        for u in self.units:
            lines += [f"table {u.label} {vr}" for vr in u.table]
        lines += ["row " + " ".join(repr(float(v)) for v in row) for row in self.rows]
        path.write_text("\n".join(lines) + "\n")
        return path


def vehicle_mbc_plan(fmu_dir: Path, folder: Path, steps: int) -> Plan:
    """Vehicle and MBC coupled, the MBC's reference the fig4 trajectory (tabled)."""
    from fmpy import read_model_description

    from auv_cosim.models.trajectory import get_trajectory, reference
    units = []
    for label, name in (("vehicle", "Vehicle"), ("mbc", "MBC")):
        unzipped = extract(fmu_dir / f"{name}.fmu", folder / name)
        md = read_model_description(str(unzipped / "modelDescription.xml"))
        unit = Unit(label, unzipped, md)
        unit.outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        units.append(unit)
    vehicle, mbc = units
    vehicle.parameters = {vehicle.vr["nu0.u"]: 1.0}
    connections = [("mbc", mbc.vr[f"cmd.{c}"], "vehicle", vehicle.vr[f"cmd.{c}"]) for c in ("thrust", "stern", "rudder")]
    for name in [f"eta.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")] + [f"nu.{c}" for c in "uvwpqr"]:
        connections.append(("vehicle", vehicle.vr[name], "mbc", mbc.vr[name]))
    refs = [f"{kind}.{c}" for kind in ("ref", "ref_dot", "ref_ddot") for c in ("x", "theta", "psi")]
    mbc.table = [mbc.vr[name] for name in refs]
    traj = get_trajectory("fig4")
    rows = []
    for n in range(steps + 1):
        r = reference(traj, n * 0.01)
        rows.append(np.concatenate((r.eta_d, r.eta_d_dot, r.eta_d_ddot)))
    return Plan(units, connections, np.array(rows), steps)


def run_in_fmpy(plan: Plan, uri_form: str = "triple") -> np.ndarray:
    """The plan's run through fmpy's FMU2Slave, in the C host's call order (in a subprocess,
    so that this test process loads no FMU library)."""
    script = f"""
import sys, numpy as np
sys.path.insert(0, {str(HERE)!r})
from native_support import _fmpy_rows
rows = _fmpy_rows(sys.argv[1])
np.save(sys.argv[2], rows)
"""
    folder = plan.units[0].folder.parent
    plan_file = plan.write(folder / "fmpy_plan.txt", uri_form)
    out = folder / "fmpy_rows.npy"
    proc = subprocess.run([sys.executable, "-c", script, str(plan_file), str(out)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    return np.load(out)


def _fmpy_rows(plan_file: str) -> np.ndarray:
    """Runs a plan file with fmpy (the subprocess side of :func:`run_in_fmpy`)."""
    from fmpy.fmi2 import FMU2Slave
    units, params, outs, conns, table, rows = [], {}, {}, [], {}, []
    steps, h = 0, 0.01
    for line in Path(plan_file).read_text().splitlines():
        w = line.split()
        if w[0] == "steps":
            steps = int(w[1])
        elif w[0] == "step":
            h = float(w[1])
        elif w[0] == "fmu":
            units.append(w[1:])
        elif w[0] == "real":
            params.setdefault(w[1], []).append((int(w[2]), float(w[3])))
        elif w[0] == "out":
            outs.setdefault(w[1], []).append(int(w[2]))
        elif w[0] == "connect":
            conns.append((w[1], int(w[2]), w[3], int(w[4])))
        elif w[0] == "table":
            table.setdefault(w[1], []).append((int(w[2]), sum(len(v) for v in table.values())))
        elif w[0] == "row":
            rows.append([float(v) for v in w[1:]])
    slaves = {}
    for label, folder, ident, guid in units:
        s = FMU2Slave(guid=guid, unzipDirectory=folder, modelIdentifier=ident, instanceName=label)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        for vr, value in params.get(label, []):
            s.setReal([vr], [value])
        s.enterInitializationMode()
        slaves[label] = s

    def set_inputs(label, n):
        ins = [(dvr, y[src][outs[src].index(svr)]) for src, svr, dst, dvr in conns if dst == label]
        if ins:
            slaves[label].setReal([vr for vr, _ in ins], [v for _, v in ins])
        tab = table.get(label, [])
        if tab:
            slaves[label].setReal([vr for vr, _ in tab], [rows[n][col] for _, col in tab])

    labels = [u[0] for u in units]
    y = {label: [0.0] * len(outs.get(label, [])) for label in labels}  # as the C host's arrays
    for label in labels:
        set_inputs(label, 0)
        y[label] = slaves[label].getReal(outs[label])
    for label in labels:
        slaves[label].exitInitializationMode()
    for label in labels:
        y[label] = slaves[label].getReal(outs[label])
    record = [[0, 0.0] + sum((y[label] for label in labels), [])]
    for n in range(steps):
        for label in labels:
            set_inputs(label, n)
            slaves[label].doStep(n * h, h)
            y[label] = slaves[label].getReal(outs[label])
        record.append([n + 1, (n + 1) * h] + sum((y[label] for label in labels), []))
    for s in slaves.values():
        s.terminate()
        s.freeInstance()
    return np.array(record)


def parse_rows(stdout: str) -> np.ndarray:
    return np.array([[float(v) for v in line.split()] for line in stdout.strip().splitlines()])


def minimal_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """An environment with nothing but ``extra`` (and what the sanitizers of this machine need)."""
    env = dict(extra or {})
    if "TMPDIR" in os.environ:
        env.setdefault("TMPDIR", os.environ["TMPDIR"])
    return env


# --------------------------------------------------------------------------- misuse probes

PRELUDE = r'''
import ctypes, json, os, signal, sys, threading, time
# Python's own Ctrl-C handler, whatever disposition this process inherited (a process started
# while SIGINT is ignored keeps it ignored, and the SIGINT probes would see no interrupt)
signal.signal(signal.SIGINT, signal.default_int_handler)
from fmpy import read_model_description
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
folder = sys.argv[1]
md = read_model_description(os.path.join(folder, "modelDescription.xml"))
VR = {v.name: v.valueReference for v in md.modelVariables}
N_VARS = len(md.modelVariables)
GUID = md.guid.encode()
RESOURCES = os.path.join(folder, "resources")
URI = ("file://" + RESOURCES).encode()
LOGGING_ON = int(os.environ.get("PROBE_LOGGING_ON", "0"))  # errors must be logged even without it
messages = []
def _log(env, name, status, category, message):
    messages.append([int(status), message.decode("utf-8", "replace") if message else ""])
callbacks = fmi2CallbackFunctions()
callbacks.logger = fmi2CallbackLoggerTYPE(_log)
callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
_slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                   instanceName="probe")
F = _slave._functions
out = {}

def rec(key, value):
    out[key] = value if not isinstance(value, (ctypes.c_int,)) else value.value
    return value

def inst(resource=URI, guid=GUID, kind=1, name=b"probe", cb=True):
    c = F["fmi2Instantiate"](name, kind, guid, resource, ctypes.byref(callbacks) if cb else None, 0, LOGGING_ON)
    return c or None

def vrs(*refs):
    return (ctypes.c_uint * len(refs))(*refs)

def init(c, reals=None, strings=None):
    rec("setup", F["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0))
    for name, value in (reals or {}).items():
        F["fmi2SetReal"](c, vrs(VR[name]), 1, (ctypes.c_double * 1)(value))
    for name, value in (strings or {}).items():
        F["fmi2SetString"](c, vrs(VR[name]), 1, (ctypes.c_char_p * 1)(value))
    rec("enter", F["fmi2EnterInitializationMode"](c))
    return rec("exit", F["fmi2ExitInitializationMode"](c))

def get_real(c, *refs):
    values = (ctypes.c_double * len(refs))()
    return F["fmi2GetReal"](c, vrs(*refs), len(refs), values), list(values)

def set_real(c, refs, values):
    return F["fmi2SetReal"](c, vrs(*refs), len(refs), (ctypes.c_double * len(values))(*values))

def step(c, t=0.0, h=0.01):
    return F["fmi2DoStep"](c, t, h, 1)

def finish(c):
    rec("terminate", F["fmi2Terminate"](c))
    F["fmi2FreeInstance"](c)
    out["freed"] = True

def state_bytes(c):
    state = ctypes.c_void_p()
    F["fmi2GetFMUstate"](c, ctypes.byref(state))
    size = ctypes.c_size_t()
    F["fmi2SerializedFMUstateSize"](c, state, ctypes.byref(size))
    buf = (ctypes.c_char * size.value)()
    F["fmi2SerializeFMUstate"](c, state, buf, size)
    F["fmi2FreeFMUstate"](c, ctypes.byref(state))
    return bytes(buf)

def deserialize(c, data):
    state = ctypes.c_void_p()
    status = F["fmi2DeSerializeFMUstate"](c, data, len(data), ctypes.byref(state))
    return status, state
'''

EPILOGUE = r'''
out["messages"] = messages
print("PROBE-RESULT " + json.dumps(out), flush=True)
'''
#: Ends a probe without the interpreter's teardown (PythonFMU's binary can crash there).
HARD_EXIT = "sys.stderr.flush()\nos._exit(0)\n"

def run_probe(folder: Path, body: str, tmp: Path, *, hard_exit: bool = False, logging_on: bool = False
              ) -> tuple[subprocess.CompletedProcess, dict]:
    """Runs a probe body (after :data:`PRELUDE`) in its own Python process, under a timeout;
    fails on a signal or a hang; returns the process and the probe's ``out`` table."""
    script = PRELUDE + textwrap.dedent(body) + EPILOGUE + (HARD_EXIT if hard_exit else "")
    env = {**os.environ, "PROBE_TMP": str(tmp), "PROBE_LOGGING_ON": str(int(logging_on))}
    try:
        proc = subprocess.run([sys.executable, "-c", script, str(folder)], capture_output=True, text=True,
                              timeout=PROBE_TIMEOUT, env=env)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the probe hung (no end within {PROBE_TIMEOUT} s)")
    assert proc.returncode >= 0, f"the probe crashed with signal {signal.Signals(-proc.returncode).name}: " \
                                 f"{proc.stderr[-3000:]}"
    lines = [line for line in proc.stdout.splitlines() if line.startswith("PROBE-RESULT ")]
    assert proc.returncode == 0 and lines, f"exit {proc.returncode}: {proc.stderr[-3000:]}"
    return proc, json.loads(lines[-1][len("PROBE-RESULT "):])


