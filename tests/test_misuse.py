"""Misuse of the FMUs by a host: each probe runs in its own process (through fmpy's
FMU2Slave and raw FMI calls; where a Python host is beside the point, through the C host),
under a timeout, so that a crash shows as a signal and a hang as a timeout. Every probe
must end without either, every refusal must be an error status with a message that says
what was wrong, and the instance must stay usable for fmi2Terminate/fmi2FreeInstance.
"""
from __future__ import annotations

import subprocess

import pytest

from native_support import PROBE_TIMEOUT, compile_c_host, extract, minimal_env, run_probe
from auv_cosim.engine.build import FMUS, built_binary

OK, DISCARD, ERROR = 0, 2, 3

#: The Vehicle initialised at 1 m/s.
_START_MOVING = """
c = inst(); init(c, {"nu0.u": 1.0})
"""
#: Ten steps of 20000 s from step number ``first``, a SIGINT 0.1 s after they start.
_INTERRUPTED_STEPS = """
threading.Timer(0.1, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
try:
    for k in range({first}, {first} + 10):  # 79,492 RK4 sub-steps each: the signal comes during a step
        step(c, 20000.0 * k, 20000.0)
    time.sleep(2.0)
    out["interrupt"] = "none"
except KeyboardInterrupt:
    out["interrupt"] = "raised in the host"
finish(c)
"""
#: name -> (FMU, probe body, expected values in ``out``, substrings expected in the error messages
#: (``stderr:...`` in the standard error, where no instance can take a message))
PROBES: dict[str, tuple[str, str, dict, list[str]]] = {
    # ---------------------------------------------------------------- call sequence
    "step before initialisation": ("Vehicle", """
c = inst(); rec("step", step(c)); rec("reset", F["fmi2Reset"](c)); F["fmi2FreeInstance"](c); out["freed"] = True
""", {"step": ERROR, "reset": OK, "freed": True}, ["fmi2DoStep is not allowed in state Instantiated"]),
    "step in initialization mode": ("Vehicle", """
c = inst(); F["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0); F["fmi2EnterInitializationMode"](c)
rec("step", step(c)); rec("exit", F["fmi2ExitInitializationMode"](c)); rec("step2", step(c)); finish(c)
""", {"step": ERROR, "exit": OK, "step2": OK, "terminate": OK}, ["not allowed in state Initialization Mode"]),
    "second initialization mode": ("Vehicle", """
c = inst(); init(c, {"nu0.u": 1.0}); step(c)
before = get_real(c, VR["eta.x"])[1]
rec("enter2", F["fmi2EnterInitializationMode"](c)); rec("exit2", F["fmi2ExitInitializationMode"](c))
rec("unchanged", get_real(c, VR["eta.x"])[1] == before and before[0] > 0.0); finish(c)
""", {"enter2": ERROR, "exit2": ERROR, "unchanged": True, "terminate": OK},
        ["fmi2EnterInitializationMode is not allowed in state Step Mode"]),
    "setup experiment after initialisation": ("Reference", """
c = inst(); init(c); rec("setup2", F["fmi2SetupExperiment"](c, 0, 0.0, 5.0, 0, 0.0)); finish(c)
""", {"setup2": ERROR, "terminate": OK}, ["fmi2SetupExperiment is not allowed"]),
    "terminate before initialisation": ("MBC", """
c = inst(); rec("terminate0", F["fmi2Terminate"](c)); F["fmi2FreeInstance"](c); out["freed"] = True
""", {"terminate0": ERROR, "freed": True}, ["fmi2Terminate is not allowed in state Instantiated"]),
    "step after terminate": ("Vehicle", """
c = inst(); init(c); F["fmi2Terminate"](c); rec("step", step(c)); rec("set", set_real(c, [VR["cmd.thrust"]], [1.0]))
rec("get", get_real(c, VR["eta.x"])[0]); F["fmi2FreeInstance"](c); out["freed"] = True
""", {"step": ERROR, "set": ERROR, "get": OK, "freed": True}, ["fmi2DoStep is not allowed in state Terminated"]),
    "get before initialisation": ("Vehicle", """
c = inst(); rec("get", get_real(c, VR["eta.x"])[0]); F["fmi2FreeInstance"](c); out["freed"] = True
""", {"get": ERROR, "freed": True}, ["fmi2GetReal is not allowed in state Instantiated"]),
    "reset and reuse": ("OceanCurrent", """
c = inst(); init(c, {"V_c": 0.5}); step(c); first = get_real(c, VR["current.u"])[1]
rec("reset", F["fmi2Reset"](c)); init(c, {"V_c": 0.5}); step(c)
rec("same", get_real(c, VR["current.u"])[1] == first); finish(c)
""", {"reset": OK, "exit": OK, "same": True, "terminate": OK}, []),
    "cancel step and status": ("PID", """
c = inst(); init(c); step(c)
rec("cancel", F["fmi2CancelStep"](c))
t = ctypes.c_double(); rec("last_time", F["fmi2GetRealStatus"](c, 2, ctypes.byref(t))); rec("t", t.value)
s = ctypes.c_int(); rec("status", F["fmi2GetStatus"](c, 0, ctypes.byref(s))); finish(c)
""", {"cancel": ERROR, "last_time": OK, "t": 0.01, "status": ERROR, "terminate": OK},
        ["no asynchronous step is in progress"]),
    "directional derivative": ("MBC", """
c = inst(); init(c)
rec("dd", F["fmi2GetDirectionalDerivative"](c, vrs(0), 1, vrs(1), 1, (ctypes.c_double * 1)(), (ctypes.c_double * 1)()))
finish(c)
""", {"dd": ERROR, "terminate": OK}, ["fmi2GetDirectionalDerivative is not supported"]),
    "double free": ("Vehicle", """
c = inst(); init(c); F["fmi2Terminate"](c); F["fmi2FreeInstance"](c); F["fmi2FreeInstance"](c); out["freed"] = True
""", {"freed": True}, ["stderr:was freed already"]),
    "calls after free": ("Vehicle", """
c = inst(); F["fmi2FreeInstance"](c)
rec("get", get_real(c, 0)[0]); rec("step", step(c)); rec("terminate", F["fmi2Terminate"](c)); out["freed"] = True
""", {"get": ERROR, "step": ERROR, "terminate": ERROR, "freed": True}, ["stderr:was freed already"]),
    "null instance": ("Vehicle", """
rec("step", step(None)); rec("get", get_real(None, 0)[0]); F["fmi2FreeInstance"](None); out["freed"] = True
""", {"step": ERROR, "get": ERROR, "freed": True}, ["stderr:the instance is NULL"]),
    # ---------------------------------------------------------------- value references and types
    "one invalid value reference": ("Vehicle", """
c = inst(); init(c); rec("get", get_real(c, 99999)[0]); rec("step", step(c)); finish(c)
""", {"get": ERROR, "step": OK, "terminate": OK}, ["value reference 99999 is not a variable of Vehicle"]),
    "a run past the end": ("Vehicle", """
c = inst(); init(c); last = N_VARS - 1
rec("get", get_real(c, last - 1, last, last + 1, last + 2)[0]); rec("step", step(c)); finish(c)
""", {"get": ERROR, "step": OK, "terminate": OK}, ["is not a variable of Vehicle"]),
    "set an invalid value reference": ("MBC", """
c = inst(); init(c); rec("set", set_real(c, [VR["eta.x"], 123456], [1.0, 2.0])); rec("step", step(c)); finish(c)
""", {"set": ERROR, "step": OK, "terminate": OK}, ["value reference 123456 is not a variable of MBC"]),
    "get integer of a real": ("Vehicle", """
c = inst(); init(c); v = (ctypes.c_int * 1)()
rec("get", F["fmi2GetInteger"](c, vrs(VR["eta.x"]), 1, v)); rec("step", step(c)); finish(c)
""", {"get": ERROR, "step": OK, "terminate": OK}, ["(eta.x) is a Real, not an Integer"]),
    "get string of a real": ("Vehicle", """
c = inst(); init(c); v = (ctypes.c_char_p * 1)()
rec("get", F["fmi2GetString"](c, vrs(VR["eta.x"]), 1, v)); finish(c)
""", {"get": ERROR, "terminate": OK}, ["(eta.x) is a Real, not a String"]),
    "set boolean on a real": ("Vehicle", """
c = inst(); rec("set", F["fmi2SetBoolean"](c, vrs(VR["nu0.u"]), 1, (ctypes.c_int * 1)(1))); init(c); finish(c)
""", {"set": ERROR, "exit": OK, "terminate": OK}, ["(nu0.u) is a Real, not a Boolean"]),
    "set string with invalid UTF-8": ("Vehicle", """
c = inst(); rec("set", F["fmi2SetString"](c, vrs(VR["vehicle"]), 1, (ctypes.c_char_p * 1)(b"flat\\xff\\xfefish")))
init(c); finish(c)
""", {"set": ERROR, "exit": OK, "terminate": OK}, ["is not valid UTF-8"]),
    "set string NULL": ("Vehicle", """
c = inst(); rec("set", F["fmi2SetString"](c, vrs(VR["vehicle"]), 1, (ctypes.c_char_p * 1)(None))); init(c); finish(c)
""", {"set": ERROR, "exit": OK, "terminate": OK}, ["is NULL"]),
    "set an output": ("Vehicle", """
c = inst(); init(c); rec("set", set_real(c, [VR["eta.x"]], [5.0])); rec("x", get_real(c, VR["eta.x"])[1][0]); finish(c)
""", {"set": ERROR, "x": 0.0, "terminate": OK}, ["(eta.x) is an output; it cannot be set"]),
    "set a fixed parameter while stepping": ("Vehicle", """
c = inst(); init(c); rec("set", set_real(c, [VR["nu0.u"]], [5.0])); rec("step", step(c)); finish(c)
""", {"set": ERROR, "step": OK, "terminate": OK}, ["(nu0.u) is a fixed parameter"]),
    "NULL arrays": ("Vehicle", """
c = inst(); init(c); rec("get", F["fmi2GetReal"](c, None, 3, None)); rec("set", F["fmi2SetReal"](c, None, 2, None))
finish(c)
""", {"get": ERROR, "set": ERROR, "terminate": OK}, ["array is NULL"]),
    "unknown log category": ("Vehicle", """
c = inst(); cats = (ctypes.c_char_p * 2)(b"logAll", b"noSuchCategory")
rec("debug", F["fmi2SetDebugLogging"](c, 1, 2, cats)); rec("debug_ok", F["fmi2SetDebugLogging"](c, 1, 1, cats))
init(c); finish(c)
""", {"debug": ERROR, "debug_ok": OK, "terminate": OK}, ["category 'noSuchCategory'"]),
    # ---------------------------------------------------------------- FMU states
    "corrupted serialized state": ("Vehicle", """
c = inst(); init(c, {"nu0.u": 1.0}); data = state_bytes(c)
status, s = deserialize(c, data[:9] + b"{broken" + data[16:]); rec("deserialize", status)
rec("step", step(c)); finish(c)
""", {"deserialize": ERROR, "step": OK, "terminate": OK}, ["fmi2DeSerializeFMUstate: the bytes are not a serialized state"]),
    "truncated serialized state": ("MBC", """
c = inst(); init(c); data = state_bytes(c); status, s = deserialize(c, data[:len(data) // 2])
rec("deserialize", status); rec("step", step(c)); finish(c)
""", {"deserialize": ERROR, "step": OK, "terminate": OK}, ["not a serialized state"]),
    "garbage as a serialized state": ("Vehicle", """
c = inst(); init(c); status, s = deserialize(c, b"\\x00\\x01garbage" * 5); rec("deserialize", status); finish(c)
""", {"deserialize": ERROR, "terminate": OK}, ["are not a serialized state of this FMU"]),
    "state of the wrong shape": ("Vehicle", """
c = inst(); init(c, {"nu0.u": 1.0}); step(c); before = get_real(c, VR["eta.x"])
data = state_bytes(c); bad = json.loads(data[9:]); bad["real"] = bad["real"][:5]
status, s = deserialize(c, data[:9] + json.dumps(bad).encode()); rec("deserialize", status)
rec("set", F["fmi2SetFMUstate"](c, s)); rec("unchanged", get_real(c, VR["eta.x"]) == before)
rec("step", step(c, 0.01)); finish(c)
""", {"deserialize": OK, "set": ERROR, "unchanged": True, "step": OK, "terminate": OK},
        ["state entry 'real' is not a list of"]),
    "state with a bad internal part": ("Vehicle", """
c = inst(); init(c, {"nu0.u": 1.0}); step(c); before = get_real(c, VR["eta.x"], VR["nu.u"])
data = state_bytes(c); bad = json.loads(data[9:]); bad["internal"]["x"] = [1.0, 2.0]
status, s = deserialize(c, data[:9] + json.dumps(bad).encode())
rec("set", F["fmi2SetFMUstate"](c, s)); rec("unchanged", get_real(c, VR["eta.x"], VR["nu.u"]) == before)
rec("step", step(c, 0.01)); finish(c)
""", {"set": ERROR, "unchanged": True, "step": OK, "terminate": OK}, ["state entry 'x' has shape (2,)"]),
    "state of another FMU": ("Vehicle", """
import ctypes as _c
other = os.path.join(os.path.dirname(folder), "MBC")
omd = read_model_description(os.path.join(other, "modelDescription.xml"))
o = FMU2Slave(guid=omd.guid, unzipDirectory=other, modelIdentifier="MBC", instanceName="o")
oc = o._functions["fmi2Instantiate"](b"o", 1, omd.guid.encode(), ("file://" + other + "/resources").encode(),
                                      ctypes.byref(callbacks), 0, 0)
for f in ("fmi2SetupExperiment",):
    o._functions[f](oc, 0, 0.0, 0.0, 0, 0.0)
o._functions["fmi2EnterInitializationMode"](oc); o._functions["fmi2ExitInitializationMode"](oc)
st = ctypes.c_void_p(); o._functions["fmi2GetFMUstate"](oc, ctypes.byref(st)); size = ctypes.c_size_t()
o._functions["fmi2SerializedFMUstateSize"](oc, st, ctypes.byref(size)); buf = (ctypes.c_char * size.value)()
o._functions["fmi2SerializeFMUstate"](oc, st, buf, size)
c = inst(); init(c); status, s = deserialize(c, bytes(buf)); rec("set", F["fmi2SetFMUstate"](c, s))
rec("step", step(c)); finish(c)
""", {"set": ERROR, "step": OK, "terminate": OK}, ["fmi2SetFMUstate: state entry"]),
    "state pointer of another instance": ("PID", """
a = inst(name=b"a"); b = inst(name=b"b"); init(a); init(b); s = ctypes.c_void_p()
F["fmi2GetFMUstate"](a, ctypes.byref(s)); rec("set", F["fmi2SetFMUstate"](b, s))
rec("free_other", F["fmi2FreeFMUstate"](b, ctypes.byref(s))); rec("free_own", F["fmi2FreeFMUstate"](a, ctypes.byref(s)))
rec("set_freed", F["fmi2SetFMUstate"](a, ctypes.c_void_p(12345))); finish(a); finish(b)
""", {"set": ERROR, "free_other": ERROR, "free_own": OK, "set_freed": ERROR, "terminate": OK},
        ["is not an FMU state of this instance"]),
    "state restore after an error": ("Vehicle", """
c = inst(); init(c, {"nu0.u": 1.0}); s = ctypes.c_void_p(); F["fmi2GetFMUstate"](c, ctypes.byref(s))
set_real(c, [VR["cmd.stern"]], [float("nan")]); rec("step", step(c))
rec("restore", F["fmi2SetFMUstate"](c, s)); set_real(c, [VR["cmd.stern"]], [0.0]); rec("step2", step(c)); finish(c)
""", {"step": DISCARD, "restore": OK, "step2": OK, "terminate": OK}, ["input cmd.stern = nan"]),
    # ---------------------------------------------------------------- instantiation
    "resource location NULL": ("Vehicle", """
rec("null", inst(resource=None) is None)
""", {"null": True}, ["no resource location given (NULL)"]),
    "resource location empty": ("Vehicle", """
rec("null", inst(resource=b"") is None)
""", {"null": True}, ["no resource location given (empty string)"]),
    "resource location missing": ("Vehicle", """
rec("null", inst(resource=b"file:///no/such/folder/resources") is None)
""", {"null": True}, ["does not exist"]),
    "resource location of another kind": ("Vehicle", """
rec("http", inst(resource=b"http://example.org/resources") is None)
rec("remote", inst(resource=b"file://server/share/resources") is None)
rec("relative", inst(resource=b"resources") is None)
""", {"http": True, "remote": True, "relative": True}, ["is not a file URI", "names another host"]),
    "resource location in every legal form": ("Vehicle", """
for key, uri in (("triple", "file://" + RESOURCES), ("single", "file:" + RESOURCES),
                 ("localhost", "file://localhost" + RESOURCES), ("escaped", "file://" + RESOURCES.replace("resources", "%72esources")),
                 ("slash", "file://" + RESOURCES + "/")):
    c = inst(resource=uri.encode()); rec(key, c is not None and init(c) == 0)
    if c: finish(c)
""", {"triple": True, "single": True, "localhost": True, "escaped": True, "slash": True}, []),
    "wrong GUID": ("Vehicle", """
rec("null", inst(guid=b"{not-the-guid}") is None); rec("none", inst(guid=None) is None)
""", {"null": True, "none": True}, ["GUID '{not-the-guid}' is not this FMU's"]),
    "model exchange requested": ("MBC", """
rec("null", inst(kind=0) is None)
""", {"null": True}, ["supports co-simulation only"]),
    "instance name NULL": ("MBC", """
rec("null", inst(name=None) is None)
""", {"null": True}, ["the instance name is NULL"]),
    "callbacks NULL": ("MBC", """
rec("null", inst(cb=False) is None)
""", {"null": True}, ["stderr:no callback functions given"]),
    # ---------------------------------------------------------------- step sizes
    "negative step": ("Vehicle", """
c = inst(); init(c, {"nu0.u": 1.0}); rec("step", step(c, 0.0, -0.01)); rec("x", get_real(c, VR["eta.x"])[1][0])
rec("step2", step(c)); finish(c)
""", {"step": ERROR, "x": 0.0, "step2": OK, "terminate": OK}, ["the step size finite and positive"]),
    "zero step": ("Reference", """
c = inst(); init(c); rec("step", step(c, 0.0, 0.0)); finish(c)
""", {"step": ERROR, "terminate": OK}, ["communicationStepSize=0"]),
    "not-a-number step and time": ("MBC", """
c = inst(); init(c); rec("step", step(c, 0.0, float("nan"))); rec("time", step(c, float("inf"), 0.01)); finish(c)
""", {"step": ERROR, "time": ERROR, "terminate": OK}, ["must be finite"]),
    "an hour in one step": ("Vehicle", """
c = inst(); init(c, {"nu0.u": 1.0}); rec("step", step(c, 0.0, 3600.0))
x = get_real(c, VR["eta.x"], VR["nu.u"])[1]; rec("bounded", 0.0 < x[0] < 1000.0 and abs(x[1]) < 1.0); finish(c)
""", {"step": OK, "bounded": True, "terminate": OK}, []),
    "a step too long to sub-step": ("Vehicle", """
c = inst(); init(c); rec("step", step(c, 0.0, 1e9)); rec("step2", step(c)); finish(c)
""", {"step": ERROR, "step2": OK, "terminate": OK}, ["RK4 sub-steps"]),
    # ---------------------------------------------------------------- parameters
    "initial pitch beyond the limit": ("Vehicle", """
import math
c = inst(); rec("exit", init(c, {"eta0.theta": math.radians(91.0)})); rec("step", step(c))
rec("reexit", F["fmi2ExitInitializationMode"](c)); F["fmi2FreeInstance"](c); out["freed"] = True
""", {"exit": ERROR, "step": ERROR, "reexit": ERROR, "freed": True}, ["parameter eta0.theta = 1.588"]),
    "parameter file is a FIFO": ("Vehicle", """
fifo = os.path.join(os.environ["PROBE_TMP"], "vehicle.toml"); os.mkfifo(fifo)
c = inst(); rec("exit", init(c, strings={"vehicle": fifo.encode()})); F["fmi2FreeInstance"](c); out["freed"] = True
""", {"exit": ERROR, "freed": True}, ["is not a regular file"]),
    "parameter file is a device": ("MBC", """
c = inst(); rec("exit", init(c, strings={"model.vehicle": b"/dev/zero"})); F["fmi2FreeInstance"](c); out["freed"] = True
""", {"exit": ERROR, "freed": True}, ["/dev/zero"]),
    "non-finite parameter": ("SMC", """
c = inst(); rec("exit", init(c, {"phi": float("inf")})); F["fmi2FreeInstance"](c); out["freed"] = True
""", {"exit": ERROR, "freed": True}, ["parameter phi = inf: must be finite"]),
    # ---------------------------------------------------------------- interrupts
    "SIGINT during a step": ("Vehicle", _START_MOVING + _INTERRUPTED_STEPS.format(first=0),
                             {"interrupt": "raised in the host", "terminate": OK, "freed": True}, []),
    "SIGINT during a step that the binary takes without fmi_step": (
        "Vehicle", _START_MOVING + 'rec("first", step(c, 0.0, 20000.0))  # the steps of this size are armed\n'
        + _INTERRUPTED_STEPS.format(first=1),
        {"first": OK, "interrupt": "raised in the host", "terminate": OK, "freed": True}, []),
}


@pytest.fixture(scope="module")
def unpacked(fmu_dir, tmp_path_factory):
    if built_binary(fmu_dir / "Vehicle.fmu") != "native":
        pytest.skip("the FMUs carry PythonFMU's binary (no C compiler at build time): these probes crash it")
    root = tmp_path_factory.mktemp("misuse")
    for spec in FMUS:
        extract(fmu_dir / f"{spec.name}.fmu", root / spec.name)
    return root


@pytest.mark.parametrize("name", list(PROBES))
def test_misuse_is_refused_with_a_message_never_a_crash(unpacked, tmp_path, name):
    fmu, body, expected, phrases = PROBES[name]
    proc, out = run_probe(unpacked / fmu, body, tmp_path)
    for key, value in expected.items():
        assert out.get(key) == pytest.approx(value) if isinstance(value, float) else out.get(key) == value, \
            f"{key}: {out.get(key)!r}, expected {value!r}; messages {out['messages']}"
    errors = [text for status, text in out["messages"] if status >= ERROR]
    for phrase in phrases:
        if phrase.startswith("stderr:"):
            assert phrase[len("stderr:"):] in proc.stderr, proc.stderr
        else:
            assert any(phrase in text for text in errors), f"no error message with {phrase!r}: {out['messages']}"
    refusals = [k for k, v in expected.items() if v == ERROR]
    if refusals:  # every refusal says why
        assert errors or proc.stderr.strip(), f"{refusals} refused without a message"


C_PROBES = {  # probe of tests/native/c_host.c -> expected lines "what status"
    "null-resources": {"instance_null": 1},
    "empty-resources": {"instance_null": 1},
    "missing-resources": {"instance_null": 1},
    "wrong-guid": {"instance_null": 1},
    "model-exchange": {"instance_null": 1},
    "null-callbacks": {"instance_null": 1},
    "double-free": {"freed_twice": 1},
    "call-after-free": {"get_real": ERROR, "do_step": ERROR, "terminate": ERROR},
    "bad-vr": {"enter": OK, "exit": OK, "get_real": ERROR, "set_real": ERROR, "get_integer": ERROR,
               "do_step": OK, "terminate": OK},
    "corrupt-state": {"enter": OK, "exit": OK, "deserialize": ERROR, "set_foreign": ERROR, "do_step": OK,
                      "terminate": OK},
    "step-before-init": {"do_step": ERROR, "reset": OK},
}


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    return compile_c_host(tmp_path_factory.mktemp("c_host_probe"))


@pytest.mark.parametrize("name", list(C_PROBES))
def test_misuse_in_a_c_host_is_refused_never_a_crash(unpacked, c_host, name):
    from fmpy import read_model_description
    folder = unpacked / "Vehicle"
    md = read_model_description(str(folder / "modelDescription.xml"))
    try:
        proc = subprocess.run([str(c_host), "probe", name, str(folder), "Vehicle", md.guid], capture_output=True,
                              text=True, timeout=PROBE_TIMEOUT, env=minimal_env())
    except subprocess.TimeoutExpired:
        pytest.fail(f"the probe hung (no end within {PROBE_TIMEOUT} s)")
    assert proc.returncode == 0, f"exit {proc.returncode} ({proc.stderr[-3000:]})"
    got = dict(line.split() for line in proc.stdout.splitlines())
    assert {k: int(v) for k, v in got.items()} == C_PROBES[name], proc.stderr
    assert proc.stderr.strip(), "a refusal without a message"
