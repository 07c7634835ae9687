"""The FMI binary's direct values: a slave that declares ``fmi_io`` has its inputs and
outputs kept in C copies in Step Mode (fmi2SetReal and fmi2GetReal without Python, one
Python call per fmi2DoStep). Two instances of one probe FMU, one with ``fmi_io`` and one
without, get the same random sequence of FMI calls (partial and repeated sets, reads of
inputs, outputs and parameters, refused sets, NaN inputs and the discards they cause, FMU
states saved and restored, resets); every status, value and logged message must agree."""
from __future__ import annotations

import json
import math
import random
import struct
import sys
from pathlib import Path

import pytest

from orchestrator.engine import native

PROBE = '''
import math
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Integer, Real

INPUTS, OUTPUTS = [1, 2, 3], [4, 5]


class Probe(Fmi2Slave):
    """y1 = k a + b t, y2 = c - a; a NaN input discards the step, a > 1e6 refuses it."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k, self.a, self.b, self.c, self.y1, self.y2, self.python_values = 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                    start=2.0))
        for name in ("a", "b", "c"):
            self.register_variable(Real(name, causality=Fmi2Causality.input, start=0.0))
        for name in ("y1", "y2"):
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.calculated))
        self.register_variable(Integer("python_values", causality=Fmi2Causality.output,
                                       variability=Fmi2Variability.discrete, initial=Fmi2Initial.calculated))
        self.fmi_io = None if self.instance_name.startswith("plain") else (1, 3, 4, 2)
        self.started = False

    def exit_initialization_mode(self):
        self.started = True

    def get_real(self, vrs):
        self.python_values += 1
        return super().get_real(vrs)

    def set_real(self, vrs, values):
        self.python_values += 1
        for vr in vrs:
            if vr in OUTPUTS:
                raise ValueError(f"fmi2SetReal: value reference {vr} is an output")
            if vr == 0 and self.started:
                raise ValueError(f"fmi2SetReal: value reference {vr} is a fixed parameter")
        return super().set_real(vrs, values)

    def do_step(self, current_time, step_size):
        if not math.isfinite(self.a + self.b + self.c):
            self.log(f"input not finite at t = {current_time!r}", Fmi2Status.warning)
            return False
        if self.a > 1e6:
            raise ValueError(f"a = {self.a!r} is too large")
        self.y1 = self.k * self.a + self.b * (current_time + step_size)
        self.y2 = self.c - self.a
        return True

    def fmi_step(self, current_time, step_size, inputs):
        if inputs is not None:
            Fmi2Slave.set_real(self, INPUTS, inputs)
        if not self.do_step(current_time, step_size):
            return False
        return Fmi2Slave.get_real(self, OUTPUTS)

    def _get_fmu_state(self):
        return {"values": [self.k, self.a, self.b, self.c, self.y1, self.y2], "started": self.started}

    def _set_fmu_state(self, state):
        self.k, self.a, self.b, self.c, self.y1, self.y2 = state["values"]
        self.started = state["started"]
'''

H = 0.01
ALL_REAL = list(range(6))


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    """The probe FMU with the project's FMI binary, extracted."""
    from fmpy import extract, read_model_description
    from pythonfmu.builder import FmuBuilder

    from orchestrator.engine import build
    if native.intended_binary() != native.NATIVE:
        pytest.skip("no C compiler: the FMUs carry PythonFMU's binary, which has no direct values")
    tmp = tmp_path_factory.mktemp("probe")
    script = tmp / "probe.py"
    script.write_text(PROBE)
    info = tmp / "build_info.json"
    info.write_text(json.dumps({"fmu": "Probe", "binary": native.NATIVE}))
    fmu = Path(FmuBuilder.build_FMU(script, dest=tmp, project_files=[info], needsExecutionTool=False))
    sys.modules.pop("probe", None)
    library, why = native.compile_library(tmp / "native")
    assert library is not None, why
    build._install_native(fmu, library)
    folder = Path(extract(str(fmu), unzipdir=str(tmp / "unzipped")))
    return folder, read_model_description(str(fmu))


class Instance:
    """One instance of the probe through fmpy, with its statuses and messages recorded."""

    def __init__(self, probe, name: str) -> None:
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        folder, md = probe
        self.name = name
        self.messages: list[str] = []
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier="Probe",
                             instanceName=name)
        callbacks = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        callbacks.logger = self._logger
        self.fmu.instantiate(callbacks=callbacks)
        self.state = None

    def _log(self, env, instance, status, category, message):
        self.messages.append(f"{status} {message.decode().replace(self.name, '<instance>')}")

    def call(self, function: str, *args):
        """(status, result): 0 and the result, or the status of the refused call."""
        from fmpy.fmi1 import FMICallException
        try:
            return 0, getattr(self.fmu, function)(*args)
        except FMICallException as exc:
            return exc.status, None


def _bits(values) -> list[int] | None:
    return None if values is None else [struct.unpack("<q", struct.pack("<d", v))[0] for v in values]


def _start(inst: Instance) -> list:
    return [inst.call("setupExperiment", None, 0.0)[0], inst.call("enterInitializationMode")[0],
            inst.call("exitInitializationMode")[0]]


def _random_op(rng: random.Random, t: float) -> tuple:
    kind = rng.choices(["set", "get", "step", "save", "restore", "reset", "set_bad"],
                       weights=[30, 25, 30, 4, 4, 1, 3])[0]
    if kind == "set":
        vrs = rng.sample([1, 2, 3], rng.randint(1, 3))
        if rng.random() < 0.2:
            vrs.append(rng.choice(vrs))  # a reference twice: the last value counts
        values = [rng.choice([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-5, 5), math.nan, 2e6])
                  if rng.random() < 0.05 else rng.uniform(-5, 5) for _ in vrs]
        return ("setReal", vrs, values)
    if kind == "set_bad":
        return ("setReal", rng.sample([0, 1, 4, 5], 2), [1.0, 2.0])
    if kind == "get":
        return ("getReal", rng.sample(ALL_REAL, rng.randint(1, 6)))
    if kind == "step":
        return ("doStep", t, H)
    return (kind,)


def _apply(inst: Instance, op: tuple):
    if op[0] == "save":
        status, state = inst.call("getFMUstate")
        if status == 0:
            if inst.state is not None:
                inst.call("freeFMUstate", inst.state)
            inst.state = state
        return status, None
    if op[0] == "restore":
        return (inst.call("setFMUstate", inst.state)[0], None) if inst.state is not None else (0, None)
    if op[0] == "reset":  # frees the instance's FMU states
        inst.state = None
        return inst.call("reset")[0], _start(inst)
    status, result = inst.call(*op)
    return status, _bits(result) if op[0] == "getReal" else None


@pytest.mark.parametrize("seed", range(6))
def test_direct_values_behave_as_the_calls_through_python(probe, seed):
    rng = random.Random(seed)
    direct, plain = Instance(probe, "direct"), Instance(probe, "plain")
    assert _start(direct) == _start(plain) == [0, 0, 0]
    t = 0.0
    for k in range(600):
        op = _random_op(rng, t)
        got = _apply(direct, op), _apply(plain, op)
        assert got[0] == got[1], f"call {k} {op}: direct {got[0]}, through Python {got[1]}"
        if op[0] == "doStep" and got[0][0] == 0:
            t += H
        if op[0] == "reset" and got[0][0] == 0:
            t = 0.0
    assert direct.messages == plain.messages
    assert any("refused" in m or "output" in m for m in direct.messages)
    final = [direct.call("getReal", ALL_REAL), plain.call("getReal", ALL_REAL)]
    assert _bits(final[0][1]) == _bits(final[1][1])
    for inst in (direct, plain):
        inst.call("terminate")
        inst.fmu.freeInstance()


def test_a_slave_without_fmi_io_is_called_for_every_value(probe):
    plain = Instance(probe, "plain")
    _start(plain)
    before = plain.call("getInteger", [6])[1][0]
    for k in range(10):
        plain.call("setReal", [1, 2, 3], [1.0, 2.0, 3.0])
        plain.call("doStep", k * H, H)
        plain.call("getReal", [4, 5])
    assert plain.call("getInteger", [6])[1][0] - before == 20
    direct = Instance(probe, "direct")
    _start(direct)
    before = direct.call("getInteger", [6])[1][0]
    for k in range(10):
        direct.call("setReal", [1, 2, 3], [1.0, 2.0, 3.0])
        direct.call("doStep", k * H, H)
        assert _bits(direct.call("getReal", [4, 5])[1]) == _bits([2.0 + 2.0 * (k + 1) * H, 2.0])
    assert direct.call("getInteger", [6])[1][0] - before == 0
