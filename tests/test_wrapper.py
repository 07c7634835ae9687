"""The FMU wrapper's per-step paths (``AuvSlave`` in fmus/support.py and the FMI binary in
fmus/native): value references checked once and then found by the identity of the tuple
the binary passes again, every other list checked, and the step checks made once per state
and step size. In-process on the slave classes, and through the binary in a probe process."""
from __future__ import annotations

import math

import numpy as np
import pytest

from auv_cosim.fmus.auv_current import OceanCurrent
from auv_cosim.fmus.auv_vehicle import Vehicle
from auv_cosim.fmus.support import FmiRefusal
from native_support import extract, run_probe
from auv_cosim.engine.build import built_binary


def started(cls=Vehicle):
    slave = cls(instance_name="probe")
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert slave._started and slave._failed is None
    return slave


def refs(slave, variables):
    return tuple(slave._by_name[v.name] for v in variables)


def counting_checks(slave, monkeypatch):
    """The value-reference lists that go through the check and the index cache (``_where``)."""
    calls = []
    where = slave._where

    def counted(call, vrs, cache, setting):
        calls.append(tuple(vrs))
        return where(call, vrs, cache, setting)
    monkeypatch.setattr(slave, "_where", counted)
    return calls


# --------------------------------------------------------------------------- in-process

def test_a_reused_tuple_is_checked_once_then_found_by_identity(monkeypatch):
    slave = started()
    calls = counting_checks(slave, monkeypatch)
    outputs, inputs = refs(slave, slave.OUTPUTS), refs(slave, slave.INPUTS)
    first = slave.get_real(outputs)
    for _ in range(3):
        assert slave.get_real(outputs) == first
        slave.set_real(inputs, [0.0] * len(inputs))
    assert calls == [outputs, inputs]  # one look-up per tuple, none again


def test_a_list_is_checked_by_its_content_every_call(monkeypatch):
    slave = started()
    outputs = list(refs(slave, slave.OUTPUTS))
    expected = slave.get_real(outputs)
    outputs[0] = len(slave._decl) + 5  # the same list object, changed
    with pytest.raises(FmiRefusal, match=f"value reference {outputs[0]} is not a variable"):
        slave.get_real(outputs)
    outputs[0] = slave._by_name[slave.OUTPUTS[0].name]
    assert slave.get_real(outputs) == expected


def test_another_tuple_is_checked_even_after_a_valid_one():
    slave = started()
    inputs = refs(slave, slave.INPUTS)
    slave.set_real(inputs, [0.0] * len(inputs))
    bad = inputs[:-1] + (slave._by_name[slave.OUTPUTS[0].name],)  # an output in place of the last input
    before = list(slave._real)
    with pytest.raises(FmiRefusal, match="is an output; it cannot be set"):
        slave.set_real(bad, [1.0] * len(bad))
    assert slave._real == before  # refused: nothing changed


def test_a_parameter_tuple_accepted_before_initialisation_is_refused_after():
    slave = Vehicle(instance_name="probe")
    speed = (slave._by_name["nu0.u"],)
    slave.set_real(speed, [1.0])
    slave.enter_initialization_mode()
    slave.set_real(speed, [1.0])
    slave.exit_initialization_mode()
    with pytest.raises(FmiRefusal, match="is a fixed parameter"):
        slave.set_real(speed, [2.0])  # the same tuple object: checked again in the new state
    assert slave._real[speed[0]] == 1.0


def test_a_wrong_number_of_values_is_refused_and_the_storage_keeps_its_size():
    slave = started()
    inputs = refs(slave, slave.INPUTS)
    slave.set_real(inputs, [0.0] * len(inputs))
    before = list(slave._real)
    for values in ([1.0] * (len(inputs) + 3), [1.0]):
        with pytest.raises(FmiRefusal, match=f"{len(values)} values for {len(inputs)} value references"):
            slave.set_real(inputs, values)
        assert slave._real == before


def test_references_out_of_order_are_read_and_written_where_they_belong():
    slave = started()
    inputs = refs(slave, slave.INPUTS)
    scattered = (inputs[5], inputs[0], inputs[3])
    slave.set_real(list(scattered), [3.0, 1.0, 2.0])
    assert [slave._real[vr] for vr in (inputs[0], inputs[3], inputs[5])] == [1.0, 2.0, 3.0]
    assert slave.get_real(scattered) == [3.0, 1.0, 2.0]
    assert slave.get_real([inputs[3], inputs[3]]) == [2.0, 2.0]


def test_a_checked_step_size_is_checked_again_after_termination():
    slave = started()
    assert slave.do_step(0.0, 0.01) is True
    slave.terminate()
    with pytest.raises(FmiRefusal, match="the instance was terminated"):
        slave.do_step(0.01, 0.01)


def test_a_checked_step_size_is_checked_again_after_a_failure():
    slave = started()
    thrust = [slave._by_name["cmd.thrust"]]
    assert slave.do_step(0.0, 0.01) is True
    slave.set_real(thrust, [math.nan])
    assert slave.do_step(0.01, 0.01) is False
    assert "input cmd.thrust = nan [N] is not finite" in slave._failed
    slave.set_real(thrust, [0.0])
    before = list(slave._real)
    assert slave.do_step(0.02, 0.01) is False  # refused after the error, inputs corrected or not
    assert slave._real == before
    assert "refusing to step after an earlier error" in slave.log_queue[-1].msg


def test_a_non_finite_time_is_refused_with_a_checked_step_size():
    slave = started()
    assert slave.do_step(0.0, 0.01) is True
    before = list(slave._real)
    with pytest.raises(FmiRefusal, match="must be finite"):
        slave.do_step(math.inf, 0.01)
    assert slave._real == before


def test_a_restored_state_forgets_the_checked_step_size():
    slave = started()
    fresh = Vehicle(instance_name="fresh")
    saved = fresh._get_fmu_state()  # instantiated, not initialised
    assert slave.do_step(0.0, 0.01) is True
    slave._set_fmu_state(saved)
    with pytest.raises(FmiRefusal, match="not initialised"):
        slave.do_step(0.01, 0.01)


def test_a_non_numeric_input_fails_the_step_naming_the_input():
    slave = started()
    slave.set_real([slave._by_name["cmd.stern"]], ["abc"])
    assert slave.do_step(0.0, 0.01) is False
    assert "input cmd.stern = 'abc' is not a number" in slave._failed


def test_a_step_hook_with_the_wrong_number_of_outputs_fails_the_step(monkeypatch):
    slave = started(OceanCurrent)
    n = len(slave.OUTPUTS)
    monkeypatch.setattr(slave, "step", lambda t_next, h, inputs: [0.0] * (n - 1))
    size = len(slave._real)
    assert slave.do_step(0.0, 0.01) is False
    assert f"{n - 1} outputs computed for {n} output variables" in slave._failed
    assert len(slave._real) == size


def test_the_saved_state_holds_plain_floats():
    slave = started()
    slave._real[slave._by_name["eta.x"]] = np.float64(1.5)
    state = slave._get_fmu_state()
    assert all(type(v) is float for v in state["real"])


# --------------------------------------------------------------------------- through the binary

PROBE = r"""
import gc
inputs = [VR[f"cmd.{c}"] for c in ("thrust", "stern", "rudder")] + [VR[f"current.{c}"] for c in "uvw"]
outputs = [VR[f"eta.{c}"] for c in ("x", "y", "z", "phi", "theta", "psi")]
c = inst()
rec("setup", F["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0))
set_real(c, [VR["nu0.u"]], [1.0])
rec("enter", F["fmi2EnterInitializationMode"](c))
slave = next(o for o in gc.get_objects() if type(o).__name__ == "Vehicle" and getattr(o, "instance_name", "") == "probe")
checked = []
where = slave._where
slave._where = lambda call, vrs, *rest: checked.append(len(vrs)) or where(call, vrs, *rest)
# Initialization Mode: every value call goes to the slave
rec("set", set_real(c, inputs, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
first_set = slave._set_last[False][0]
rec("set_again", set_real(c, inputs, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
rec("same_set_tuple", slave._set_last[False][0] is first_set)
status, x = get_real(c, *outputs); rec("get", status)
first_get = slave._get_last[0]
status, x2 = get_real(c, *outputs); rec("get_again", status); rec("same_values", x2 == x)
rec("same_get_tuple", slave._get_last[0] is first_get)
rec("checked", list(checked))
bad = outputs[:-1] + [N_VARS + 7]  # the same length, one reference changed
status, _ = get_real(c, *bad); rec("get_bad", status)
status, x3 = get_real(c, *outputs); rec("get_after_bad", status); rec("values_after_bad", x3 == x)
rec("exit", F["fmi2ExitInitializationMode"](c))
# Step Mode: the binary keeps copies of the inputs and outputs; the other inputs are read once
rec("set_step", set_real(c, inputs, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
rec("step", step(c))
status, y = get_real(c, *outputs); rec("get_step", status)
rec("set_again_step", set_real(c, inputs, [10.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
rec("checked_step", list(checked))
rec("set_output", set_real(c, inputs[:-1] + [VR["eta.x"]], [0.0] * len(inputs)))
rec("x_unchanged", get_real(c, VR["eta.x"])[1][0] == y[0])
rec("step2", step(c, 0.01)); rec("n_vars", N_VARS); rec("n_inputs", len(slave.INPUTS))
rec("all_checked", checked); finish(c)
"""


def test_the_binary_passes_one_tuple_while_the_references_repeat_and_keeps_step_values_in_c(
        fmu_dir, tmp_path):
    if built_binary(fmu_dir / "Vehicle.fmu") != "native":
        pytest.skip("the FMUs carry PythonFMU's binary (no C compiler at build time)")
    folder = extract(fmu_dir / "Vehicle.fmu", tmp_path / "Vehicle")
    _, out = run_probe(folder, PROBE, tmp_path)
    OK, ERROR = 0, 3
    calls = ("set", "set_again", "get", "get_again", "get_after_bad", "exit", "set_step", "step", "get_step",
             "set_again_step", "step2")
    assert {k: out[k] for k in calls} == dict.fromkeys(calls, OK)
    assert out["same_set_tuple"] and out["same_get_tuple"] and out["same_values"]
    assert out["checked"] == [6, 6]  # the inputs and the outputs, each looked up once
    n_in = out["n_inputs"]
    # in Step Mode the slave saw one call for the inputs the host did not set (all of them,
    # read once), none for the set inputs and the outputs, which the binary keeps
    assert out["checked_step"] == [6, 6, 6, 6, n_in]
    # every changed array is looked up (and checked); so are the outputs' references after them;
    # a refused set goes to the slave, after the inputs set since the step (all of them, as the
    # binary keeps them), and the read after it too (the copies are forgotten)
    assert out["all_checked"] == [6, 6, 6, 6, n_in, n_in, 6, 1]
    assert out["get_bad"] == ERROR and out["values_after_bad"]
    assert out["set_output"] == ERROR and out["x_unchanged"]
    messages = " ".join(text for _, text in out["messages"])
    assert f"value reference {out['n_vars'] + 7} is not a variable" in messages
    assert "is an output; it cannot be set" in messages
