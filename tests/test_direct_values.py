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

from auv_cosim.engine import native

PROBE = '''
import math
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Integer, Real

INPUTS, OUTPUTS = [1, 2, 3], [4, 5]
TOLERANCE = 1e-6  # of the end time's snap to the grid, in steps


class Probe(Fmi2Slave):
    \"\"\"y1 = k a + b t, y2 = c - a, the Real values in one list; a NaN input discards the
    step, a > 1e6 fails it, c = 4.5 returns the outputs as a tuple, c = -4.5 an infinite y2.

    Instances named "plain..." have no fmi_io (every value call through Python, do_step),
    "direct..." have fmi_io and an fmi_hook that declines, "hooked..." one that arms the
    binary's steps without fmi_step: one logic, three paths through the binary.\"\"\"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.real = [2.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self.python_values = self.python_steps = 0
        self.checked = self.failed = None
        for vr, (name, causality) in enumerate([("k", "parameter"), ("a", "input"), ("b", "input"),
                                                ("c", "input"), ("y1", "output"), ("y2", "output")]):
            kind = {"parameter": dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed),
                    "input": dict(causality=Fmi2Causality.input),
                    "output": dict(causality=Fmi2Causality.output, initial=Fmi2Initial.calculated)}[causality]
            start = {"start": self.real[vr]} if causality != "output" else {}
            self.register_variable(Real(name, getter=lambda vr=vr: self.real[vr],
                                        setter=lambda v, vr=vr: self.real.__setitem__(vr, v), **kind, **start))
        for name in ("python_values", "python_steps"):
            self.register_variable(Integer(name, causality=Fmi2Causality.output,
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
        return self.fmi_step(current_time, step_size, None) is not False

    def fmi_step(self, current_time, step_size, inputs):
        self.python_steps += 1
        if inputs is not None:
            self.real[1:4] = inputs
        if step_size != self.checked:
            if self.failed:
                self.log(f"refusing to step after: {self.failed}", Fmi2Status.error)
                return False
            self.checked = step_size
        if not all(math.isfinite(v) for v in self.real[1:4]):
            self.log(f"input not finite at t = {current_time!r}", Fmi2Status.warning)
            return False
        t_next = current_time + step_size
        n = round(t_next / step_size)
        if abs(n * step_size - t_next) <= TOLERANCE * step_size:
            t_next = n * step_size
        try:
            outputs = self.hook(t_next, step_size, self.real[1:4])
        except Exception as exc:
            return self.fmi_step_failed(current_time, exc)
        return self.fmi_outputs(current_time, outputs)

    def hook(self, t_next, h, inputs):
        a, b, c = inputs
        if a > 1e6:
            raise ValueError(f"a = {a!r} is too large")
        y = [self.real[0] * a + b * t_next, c - a]
        return tuple(y) if c == 4.5 else [y[0], math.inf] if c == -4.5 else y

    def fmi_outputs(self, current_time, outputs):
        outputs = list(outputs)
        if not all(math.isfinite(v) for v in outputs):
            return self.fmi_step_failed(current_time, ValueError(f"outputs {outputs!r} are not finite"))
        self.real[4:6] = outputs
        return outputs

    def fmi_step_failed(self, current_time, exc):
        self.failed, self.checked = f"t = {current_time!r}: {exc}", None
        self.log(self.failed, Fmi2Status.error)
        return False

    def fmi_hook(self, step_size):
        if not self.instance_name.startswith("hooked") or step_size != self.checked:
            return None
        return self.hook, step_size, TOLERANCE * step_size, self.real

    def _get_fmu_state(self):
        return {"values": list(self.real), "started": self.started, "checked": self.checked,
                "failed": self.failed}

    def _set_fmu_state(self, state):
        self.real = list(state["values"])  # a new list: what the binary was armed with is stale
        self.started, self.checked, self.failed = state["started"], None, state["failed"]
'''

H = 0.01
ALL_REAL = list(range(6))


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    """The probe FMU with the project's FMI binary, extracted."""
    from fmpy import extract, read_model_description
    from pythonfmu.builder import FmuBuilder

    from auv_cosim.engine import build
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
        values = [rng.choice([rng.uniform(-5, 5), math.nan, 2e6, 4.5, -4.5])
                  if rng.random() < 0.05 else rng.uniform(-5, 5) for _ in vrs]
        return ("setReal", vrs, values)
    if kind == "set_bad":
        return ("setReal", rng.sample([0, 1, 4, 5], 2), [1.0, 2.0])
    if kind == "get":
        return ("getReal", rng.sample(ALL_REAL, rng.randint(1, 6)))
    if kind == "step":  # now and then another step size (re-armed; snapped to another grid)
        return ("doStep", t, 2 * H if rng.random() < 0.05 else H)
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
    direct, plain, hooked = Instance(probe, "direct"), Instance(probe, "plain"), Instance(probe, "hooked")
    assert _start(direct) == _start(plain) == _start(hooked) == [0, 0, 0]
    t = 0.0
    steps = [0, 0]  # fmi_step calls of plain and hooked (a reset makes a new slave)

    def count_steps() -> None:
        for i, inst in enumerate((plain, hooked)):
            steps[i] += inst.call("getInteger", [7])[1][0]

    for k in range(600):
        op = _random_op(rng, t)
        if op[0] == "reset":
            count_steps()
        got = _apply(direct, op), _apply(plain, op), _apply(hooked, op)
        assert got[0] == got[1], f"call {k} {op}: direct {got[0]}, through Python {got[1]}"
        assert got[2] == got[1], f"call {k} {op}: without fmi_step {got[2]}, through Python {got[1]}"
        if op[0] == "doStep" and got[0][0] == 0:
            t += op[2]
        if op[0] == "reset" and got[0][0] == 0:
            t = 0.0
    assert direct.messages == plain.messages == hooked.messages
    assert any("refused" in m or "output" in m for m in direct.messages)
    final = [inst.call("getReal", ALL_REAL) for inst in (direct, plain, hooked)]
    assert _bits(final[0][1]) == _bits(final[1][1]) == _bits(final[2][1])
    count_steps()
    assert steps[1] < steps[0] / 2, f"fmi_step calls: through Python {steps[0]}, hooked {steps[1]}"
    for inst in (direct, plain, hooked):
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


def test_a_hooked_slave_steps_without_fmi_step_until_a_result_needs_it(probe):
    hooked = Instance(probe, "hooked")
    _start(hooked)

    def step(k: int, c: float) -> tuple[list[int], int]:
        hooked.call("setReal", [1, 2, 3], [1.0, 2.0, c])
        assert hooked.call("doStep", k * H, H)[0] == 0
        return _bits(hooked.call("getReal", [4, 5])[1]), hooked.call("getInteger", [6, 7])[1]

    counts = [step(k, 3.0)[1] for k in range(10)]
    assert counts[-1][1] - counts[0][1] == 0, "the first step armed the binary; the others skip fmi_step"
    assert counts[-1][0] == counts[0][0], "and make no Python value calls"
    values, after_tuple = step(10, 4.5)  # the hook's tuple goes to fmi_outputs, which disarms
    assert values == _bits([2.0 + 2.0 * 11 * H, 3.5])
    assert step(11, 3.0)[1][1] == after_tuple[1] + 1, "the next step goes through fmi_step and re-arms"
    assert step(12, 3.0)[1][1] == after_tuple[1] + 1
    hooked.call("setReal", [1, 2, 3], [2e6, 0.0, 0.0])  # the hook raises: fmi_step_failed, a discard
    assert hooked.call("doStep", 13 * H, H)[0] == 2
    assert any("a = 2000000.0 is too large" in m for m in hooked.messages)
    hooked.fmu.freeInstance()


def test_a_call_that_changes_the_slave_disarms_the_steps_without_fmi_step(probe):
    """An FMU state restored while the binary is armed (the probe's restore makes a new list
    of values): the next steps are those of the restored slave, as through Python."""
    results = []
    for name in ("plain", "hooked"):
        inst = Instance(probe, name)
        _start(inst)
        ops = [("setReal", [1, 2, 3], [1.0, 2.0, 3.0]), ("doStep", 0.0, H), ("save",), ("doStep", H, H),
               ("doStep", 2 * H, H), ("restore",), ("setReal", [2], [5.0]), ("doStep", H, H),
               ("doStep", 2 * H, H), ("getReal", ALL_REAL), ("save",), ("restore",), ("getReal", ALL_REAL)]
        results.append(([_apply(inst, op) for op in ops], inst.messages))
        inst.fmu.freeInstance()
    assert results[1] == results[0]
    assert results[0][0][-1] == (0, _bits([2.0, 1.0, 5.0, 3.0, 2.0 + 5.0 * 3 * H, 2.0]))
