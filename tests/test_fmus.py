"""The FMUs, built with PythonFMU into a temp folder and driven through fmpy (design §2).

Integration tier: real FMUs, fmpy's FMU2Slave, model-description validation on.
Each FMU is compared with the same ``models`` calls made in-process.
"""
import json
import math
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from auv_cosim.models import current, plant
from auv_cosim.models.control import MBC, PID, SMC
from auv_cosim.models.current import CurrentParameters
from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.trajectory import get_trajectory, reference
from auv_cosim.engine.build import (FMUS, build_all, built_binary, built_hash, bundle_names, source_hash,
                                    validate)
from auv_cosim.engine import build
from auv_cosim.engine.master import Instance, _extract
from auv_cosim.engine.system import Component

H = 0.01


class Driver:
    """An FMU instance driven step by step through fmpy, with its log."""

    def __init__(self, fmu_dir, fmu, name="i", parameters=None):
        self.inst = Instance(Component(name, fmu, parameters or {}), fmu_dir / f"{fmu}.fmu", True)
        self.v = self.inst.variables
        self.s = self.inst.slave

    def init(self, inputs=None):
        self.s.setupExperiment(startTime=0.0)
        self.inst.set_parameters()
        self.s.enterInitializationMode()
        if inputs:
            self.set(inputs)
        self.s.exitInitializationMode()

    def set(self, values):
        names = list(values)
        self.s.setReal([self.v[n].value_reference for n in names], [float(values[n]) for n in names])

    def get(self, names):
        return np.array(self.s.getReal([self.v[n].value_reference for n in names]))

    def step(self, n):
        self.s.doStep(n * H, H)

    def errors(self):
        return [text for status, text in self.inst.messages if status == "error"]

    def close(self):
        self.inst.close()


@pytest.fixture
def drive(fmu_dir):
    drivers = []

    def make(fmu, name="i", parameters=None):
        d = Driver(fmu_dir, fmu, name, parameters)
        drivers.append(d)
        return d
    yield make
    for d in drivers:
        d.close()


ETA = [f"eta.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")]
NU = [f"nu.{c}" for c in "uvwpqr"]
CMD = ["cmd.thrust", "cmd.stern", "cmd.rudder"]
ENV = [f"current.{c}" for c in "uvw"] + [f"disturbance.{c}" for c in "XYZKMN"]
REF = ([f"ref.{c}" for c in ("x", "theta", "psi")] + [f"ref_dot.{c}" for c in ("x", "theta", "psi")]
       + [f"ref_ddot.{c}" for c in ("x", "theta", "psi")])
PATH_REF = ["path_" + name for name in REF]


# --------------------------------------------------------------------------- build and describe

def test_all_fmus_build_and_validate_without_problems(fmu_dir):
    for spec in FMUS:
        fmu = fmu_dir / f"{spec.name}.fmu"
        assert validate(fmu) == [], spec.name
        md = read_model_description(str(fmu), validate=True)
        assert md.coSimulation.needsExecutionTool is False
        assert md.coSimulation.canGetAndSetFMUstate is True


def test_build_is_cached_by_source_hash(fmu_dir):
    digest = source_hash()
    assert built_hash(fmu_dir / "Vehicle.fmu") == digest
    before = (fmu_dir / "Vehicle.fmu").stat().st_mtime_ns
    build_all(fmu_dir)
    assert (fmu_dir / "Vehicle.fmu").stat().st_mtime_ns == before


def test_every_variable_has_a_description_and_every_physical_real_a_unit(fmu_dir):
    dimensionless = {"model.added_mass_scale", "model.damping_scale", "model.control_scale", "phi", "filter.zeta",
                     "saturation.thrust", "saturation.stern", "saturation.rudder"}
    for spec in FMUS:
        md = read_model_description(str(fmu_dir / f"{spec.name}.fmu"))
        units = {u.name for u in md.unitDefinitions}
        for v in md.modelVariables:
            assert v.description, f"{spec.name}.{v.name} has no description"
            if v.type == "Real" and v.name not in dimensionless:
                assert v.unit in units, f"{spec.name}.{v.name} has no declared unit"
        angles = [v for v in md.modelVariables if v.unit == "rad"]
        assert all(v.displayUnit == "deg" for v in angles)


def test_outputs_have_no_direct_feedthrough_and_are_initial_unknowns(fmu_dir):
    for spec in FMUS:
        md = read_model_description(str(fmu_dir / f"{spec.name}.fmu"))
        outputs = [v for v in md.modelVariables if v.causality == "output"]
        assert [u.variable for u in md.outputs] == outputs
        assert all(u.dependencies == [] for u in md.outputs)
        assert {u.variable.name for u in md.initialUnknowns} == {v.name for v in outputs}


def test_fmpy_info_lists_units_and_descriptions(fmu_dir):
    out = subprocess.run([sys.executable, "-m", "fmpy.command_line", "info", str(fmu_dir / "Vehicle.fmu")],
                         capture_output=True, text=True)
    if out.returncode != 0:  # older fmpy layouts
        out = subprocess.run([sys.executable, "-c", "import fmpy,sys; fmpy.dump(sys.argv[1])",
                              str(fmu_dir / "Vehicle.fmu")], capture_output=True, text=True)
    assert "eta.theta" in out.stdout and "rad" in out.stdout and "earth-fixed" in out.stdout


# --------------------------------------------------------------------------- each FMU against models

def test_vehicle_equals_the_plant_model(drive, flatfish, rng):
    d = drive("Vehicle", parameters={"eta0.psi": 0.3, "nu0.u": 1.2})
    d.init()
    model = VehicleModel.from_parameters(flatfish)
    x = plant.initial_state(np.array([0, 0, 0, 0, 0, 0.3]), np.array([1.2, 0, 0, 0, 0, 0]))
    for n in range(100):
        cmd = rng.uniform([-300, -0.5, -0.5], [300, 0.5, 0.5])
        env = rng.normal(size=9) * [0.3, 0.3, 0.1, 20, 20, 20, 5, 5, 5]
        d.set(dict(zip(CMD + ENV, np.concatenate((cmd, env)))))
        d.step(n)
        x = plant.step(model, x, cmd, H, env[:3], env[3:])
        np.testing.assert_allclose(d.get(ETA + NU), x[:12], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.get(["act.thrust", "act.stern", "act.rudder"]), x[12:], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(d.get([f"eta_dot.{c}" for c in ("x", "y", "z", "phi", "theta", "psi")]),
                                   plant.outputs_eta_dot(x), rtol=1e-12, atol=1e-12)


def test_current_equals_the_current_model_and_is_seeded(drive):
    params = {"V_c": 1.0, "alpha": math.radians(30), "beta": math.radians(30), "sigma_V": 0.1,
              "sigma_beta": 0.05, "time_constant": 20.0, "force_amplitude": 50.0, "moment_amplitude": 50.0}
    a = drive("OceanCurrent", "a", {**params, "seed": 11})
    b = drive("OceanCurrent", "b", {**params, "seed": 11})
    c = drive("OceanCurrent", "c", {**params, "seed": 12})
    for d in (a, b, c):
        d.init()
    p = CurrentParameters(**params, seed=11)
    rng, dev = current.make_generator(p), current.initial_deviation()
    env, dev = current.sample(p, dev, rng, H)
    np.testing.assert_allclose(a.get(ENV), np.concatenate((env.v_c_e, env.tau_d)), rtol=1e-12, atol=1e-12)
    differs = False
    for n in range(200):
        for d in (a, b, c):
            d.step(n)
        env, dev = current.sample(p, dev, rng, H)
        expected = np.concatenate((env.v_c_e, env.tau_d))
        np.testing.assert_allclose(a.get(ENV), expected, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(a.get(ENV), b.get(ENV))  # same seed: bit-identical
        differs |= not np.array_equal(a.get(ENV), c.get(ENV))
    assert differs


def test_reference_equals_the_trajectory_model(drive):
    d = drive("Reference")
    traj = get_trajectory("fig4")
    d.init()
    r = reference(traj, 0.0)
    np.testing.assert_array_equal(d.get(PATH_REF), np.concatenate((r.eta_d, r.eta_d_dot, r.eta_d_ddot)))
    for n in range(0, 12000, 37):
        d.s.doStep(n * H, H)
        r = reference(traj, (n + 1) * H)
        expected = np.concatenate((r.eta_d, r.eta_d_dot, r.eta_d_ddot, r.path))
        np.testing.assert_array_equal(d.get(PATH_REF + ["path.x", "path.y", "path.z"]), expected)


@pytest.mark.parametrize("params", [
    {},
    {"lateral.law": "los", "vertical.law": "los", "lateral.lookahead": 8.0},
    {"lateral.law": "ilos", "vertical.law": "ilos", "lateral.sigma": 0.9},
    {"lateral.law": "alos", "vertical.law": "alos", "vertical.gamma": 0.002},
    {"lateral.law": "alos", "vertical.law": "ilos", "current_feedforward": True},
])
def test_guidance_equals_the_guidance_law_bit_for_bit(drive, rng, params):
    from auv_cosim.fmus.auv_guidance import Guidance as GuidanceSlave
    from auv_cosim.models.guidance import PathReference
    d = drive("Guidance", parameters=params)
    slave = GuidanceSlave(instance_name="g")
    for name, value in params.items():
        vr = slave._by_name[name]
        if slave._decl[vr].type == "Real":
            slave._real[vr] = value
        else:
            slave._other[vr] = value
    slave.configure(slave.parameters())
    law, traj = slave.law, get_trajectory("fig4")

    v_c = np.array([0.3, -0.4, 0.1])

    def inputs(t, eta):
        r = reference(traj, t)
        values = {**dict(zip(ETA, eta)), **dict(zip(PATH_REF, np.concatenate((r.eta_d, r.eta_d_dot, r.eta_d_ddot)))),
                  "path.x": r.path[0], "path.y": r.path[1], "path.z": r.path[2],
                  **dict(zip(("current.u", "current.v", "current.w"), v_c))}
        return values, PathReference(point=r.path, eta_d=r.eta_d, eta_d_dot=r.eta_d_dot, eta_d_ddot=r.eta_d_ddot)

    eta = np.array([0.0, 0.8, -0.5, 0.0, 0.05, -0.1])
    values, path = inputs(0.0, eta)
    d.init(values)
    state = law.initial_state(path, eta, v_c)
    out = law.evaluate(state, path, eta, v_c)
    outputs = [f"{p}.{c}" for p in ("ref", "ref_dot", "ref_ddot") for c in ("x", "theta", "psi")]
    outputs += ["track.along", "track.cross", "track.vertical", "los.theta", "los.psi"]

    def expected(o):
        return np.concatenate((o.eta_d, o.eta_d_dot, o.eta_d_ddot, o.errors, o.corrections))

    np.testing.assert_array_equal(d.get(outputs), expected(out))
    for n in range(3000):
        eta = np.array([1.5 * (n + 1) * H, 0.8 + 0.3 * math.sin(0.01 * n), -0.5 + 0.1 * rng.normal(), 0.0,
                        0.05, -0.1])
        values, path = inputs((n + 1) * H, eta)
        d.set(values)
        d.s.doStep(n * H, H)
        state = law.advance(state, out, H)
        out = law.evaluate(state, path, eta, v_c)
        if n % 97 == 0:
            np.testing.assert_array_equal(d.get(outputs), expected(out))
    np.testing.assert_array_equal(d.get(outputs), expected(out))


@pytest.mark.parametrize("law, fmu, params", [
    (lambda m: MBC(model=m), "MBC", {}),
    (lambda m: MBC(model=m, form="full"), "MBC", {"form": "full"}),
    (lambda m: PID(model=m), "PID", {}),
    (lambda m: SMC(model=m, form="rows"), "SMC", {"form": "rows"}),
])
def test_controllers_equal_their_control_laws(drive, model, rng, law, fmu, params):
    d = drive(fmu, parameters=params)
    ctrl = law(model)
    state = ctrl.initial_state()

    def random_inputs():
        eta = rng.normal(size=6) * [1, 1, 1, 0.1, 0.2, 0.3]
        nu = np.array([rng.uniform(0.5, 1.6), *(rng.normal(size=5) * 0.05)])
        ref = rng.normal(size=9) * [1, 0.1, 0.1, 0.3, 0.02, 0.02, 0.01, 0.01, 0.01]
        return np.concatenate((eta, nu, ref))

    u = random_inputs()
    d.init(dict(zip(ETA + NU + REF, u)))
    out = ctrl.command(u[:6], u[6:12], u[12:15], u[15:18], u[18:21], state)
    np.testing.assert_allclose(d.get(CMD), out.f, rtol=1e-12, atol=1e-12)
    for n in range(50):
        u = random_inputs()
        d.set(dict(zip(ETA + NU + REF, u)))
        d.step(n)
        state = ctrl.advance(state, out, H)
        out = ctrl.command(u[:6], u[6:12], u[12:15], u[15:18], u[18:21], state)
        np.testing.assert_allclose(d.get(CMD), out.f, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(d.get(["saturation.thrust", "saturation.stern", "saturation.rudder"]),
                                      out.saturated.astype(float))


# --------------------------------------------------------------------------- instances, state, determinism

def test_two_vehicle_instances_keep_independent_state(drive, model):
    a = drive("Vehicle", "a", {"nu0.u": 1.0})
    b = drive("Vehicle", "b", {"nu0.u": 1.0})
    a.init()
    b.init()
    xa = xb = plant.initial_state(np.zeros(6), np.array([1.0, 0, 0, 0, 0, 0]))
    for n in range(300):
        a.set({"cmd.rudder": 0.2, "cmd.thrust": 150})
        b.set({"cmd.rudder": -0.2, "cmd.thrust": 150})
        a.step(n)
        b.step(n)
        xa = plant.step(model, xa, np.array([150, 0, 0.2]), H)
        xb = plant.step(model, xb, np.array([150, 0, -0.2]), H)
    psi_a, psi_b = a.get(["eta.psi"])[0], b.get(["eta.psi"])[0]
    assert psi_a < -0.01 and psi_b > 0.01  # opposite turns
    np.testing.assert_allclose(a.get(ETA + NU), xa[:12], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(b.get(ETA + NU), xb[:12], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("fmu, params, inputs", [
    ("Vehicle", {"nu0.u": 1.0}, {"cmd.thrust": 150.0, "cmd.rudder": 0.1, "current.u": 0.3}),
    ("OceanCurrent", {"V_c": 0.5, "sigma_V": 0.1, "force_amplitude": 50.0, "seed": 3}, {}),
    ("PID", {}, {"eta.x": -1.0, "nu.u": 1.0, "ref.psi": 0.1, "ref_dot.x": 1.0}),
    ("Guidance", {"mode": "path", "speed": 2.0, "lateral.law": "ilos", "vertical.law": "los"},
     {"eta.x": 85.0, "eta.y": 1.0, "eta.z": -0.5}),
])
@pytest.mark.parametrize("serialize", [False, True])
def test_state_restore_and_repeat_is_bit_identical(drive, fmu, params, inputs, serialize):
    d = drive(fmu, parameters=params)
    d.init(inputs)
    outputs = [v.name for v in d.inst.outputs]
    for n in range(20):
        d.step(n)
    state = d.s.getFMUstate()
    if serialize:
        state = d.s.deSerializeFMUstate(d.s.serializeFMUstate(state))
    first = []
    for n in range(20, 50):
        d.step(n)
        first.append(d.get(outputs))
    d.s.setFMUstate(state)
    for k, n in enumerate(range(20, 50)):
        d.step(n)
        np.testing.assert_array_equal(d.get(outputs), first[k])


# --------------------------------------------------------------------------- refusals

@pytest.mark.parametrize("fmu, params, message", [
    ("MBC", {"K_D.theta": 0.05}, "lambda_min(K_D) = 0.05 must exceed epsilon"),
    ("MBC", {"K_P.x": float("nan")}, "parameter K_P.x = nan: must be finite"),
    ("MBC", {"form": "exact"}, "MBC form = 'exact'"),
    ("Vehicle", {"actuators.thrust_max": -5.0}, "actuators.thrust_max = -5:"),
    ("Vehicle", {"vehicle": "submarine"}, "unknown vehicle 'submarine'"),
    ("Vehicle", {"buoyancy_excess_mass": float("inf")}, "buoyancy_excess_mass = inf"),
    ("OceanCurrent", {"V_c": -1.0}, "current.V_c = -1:"),
    ("OceanCurrent", {"seed": -4}, "current.seed = -4"),
    ("Reference", {"trajectory": "circle"}, "unknown trajectory 'circle'"),
    ("Guidance", {"lateral.law": "pure"}, "guidance.lateral.law = 'pure'"),
    ("Guidance", {"vertical.lookahead": -2.0}, "guidance.vertical.lookahead = -2:"),
    ("Guidance", {"filter.rate_max": 0.0}, "guidance.filter.rate_max = 0:"),
    ("Guidance", {"mode": "carrot"}, "guidance.mode = 'carrot': must be one of trajectory, path"),
    ("Guidance", {"mode": "path", "speed": 0.0}, "guidance.speed = 0: must be positive"),
    ("Guidance", {"mode": "path", "trajectory": "circle"}, "unknown trajectory 'circle'"),
    ("PID", {"K_P.psi": 0.0}, "PID K_P[psi] = 0:"),
    ("SMC", {"phi": 0.0}, "SMC phi = 0:"),
    ("SMC", {"mapping.speed_floor": -1.0}, "mapping.speed_floor = -1:"),
])
def test_bad_parameter_is_refused_with_a_message_naming_it(drive, fmu_dir, fmu, params, message):
    d = drive(fmu, parameters=params)
    if built_binary(fmu_dir / f"{fmu}.fmu") == "native":  # fmi2ExitInitializationMode returns fmi2Error
        with pytest.raises(FMICallException, match="error"):
            d.init()
        with pytest.raises(FMICallException, match="error"):  # still in Initialization Mode
            d.step(0)
    else:  # PythonFMU's binary cannot return an error there: every later step is discarded
        d.init()
        with pytest.raises(FMICallException, match="discard"):
            d.step(0)
    errors = d.errors()
    assert errors and message in errors[0] and "fmi2ExitInitializationMode refused" in errors[0], errors


def test_nan_input_is_refused_with_a_message(drive):
    d = drive("Vehicle")
    d.init()
    d.set({"cmd.stern": float("nan")})
    with pytest.raises(FMICallException, match="discard"):
        d.step(0)
    assert "input cmd.stern = nan [rad] is not finite" in d.errors()[0]
    with pytest.raises(FMICallException):  # and it stays refused
        d.step(1)


def test_a_python_exception_inside_a_step_is_logged_not_raised(drive):
    # pitch beyond the Euler-angle limit makes the plant raise inside do_step
    d = drive("Vehicle", parameters={"eta0.theta": math.radians(88.9), "nu0.q": 2.0})
    d.init()
    with pytest.raises(FMICallException, match="discard"):
        for n in range(10):
            d.step(n)
    assert any("pitch theta" in e for e in d.errors())


# --------------------------------------------------------------------------- self-contained

def test_fmus_run_in_a_fresh_process_from_their_bundled_models(fmu_dir, tmp_path):
    """The project is made unimportable in the child; the FMUs must bring their own code."""
    script = textwrap.dedent(f"""
        import importlib.abc, importlib.machinery, json, sys
        from pathlib import Path
        BLOCKED = {{"auv_cosim", "models", "fmus", "orchestrator"}}
        class OnlyFromFMUs(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] not in BLOCKED:
                    return None
                if "." in name:
                    return None  # submodules follow their package's location
                dirs = [p for p in sys.path if (Path(p) / "slavemodule.txt").is_file()]
                spec = importlib.machinery.PathFinder.find_spec(name, dirs)
                if spec is None:
                    raise ModuleNotFoundError(f"{{name}} is only allowed from an FMU's resources")
                return spec
        sys.meta_path.insert(0, OnlyFromFMUs())
        for project in sorted(BLOCKED):
            try:
                __import__(project)
                raise SystemExit(f"the project is importable in the child: {{project}}")
            except ModuleNotFoundError:
                pass
        from fmpy import simulate_fmu
        results = {{}}
        for name in {[spec.name for spec in FMUS]!r}:
            res = simulate_fmu(r"{fmu_dir}/" + name + ".fmu", stop_time=0.5, step_size=0.01,
                               validate=True)
            results[name] = float(res[res.dtype.names[1]][-1])
        bundled = [m for m in sys.modules if m.startswith("auv_models_") and "." not in m]
        results["models_file"] = sys.modules[bundled[0]].__file__
        results["project_loaded"] = any(m.split(".")[0] in BLOCKED for m in sys.modules)
        print(json.dumps(results))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "resources" in results.pop("models_file")
    assert results.pop("project_loaded") is False
    assert all(math.isfinite(v) for v in results.values())


def test_extracted_fmu_contains_its_own_copy_of_models_under_the_build_name(fmu_dir):
    resources = _extract(fmu_dir / "MBC.fmu") / "resources"
    names = bundle_names(source_hash())
    assert (resources / names["models"] / "control.py").is_file()
    assert (resources / names["models"] / "data" / "flatfish.toml").is_file()
    assert (resources / names["fmus"] / "support.py").is_file()
    slaves = [p.name for p in resources.glob("auv_*.py")]
    assert slaves == [f"auv_mbc_{source_hash()[:10]}.py"]  # only its own slave
    code = (resources / names["fmus"] / "controller.py").read_text()
    assert f"from {names['models']}.control import" in code and f"from {names['fmus']}.support import" in code
    project = re.compile(r"^\s*(from|import) (auv_cosim|models|fmus|orchestrator)\b", re.MULTILINE)
    bundled = sorted(resources.rglob("*.py"))
    assert len(bundled) > 20 and [p.name for p in bundled if project.search(p.read_text())] == []


def test_the_build_renames_the_bundled_imports_and_refuses_any_other_import_of_the_project(tmp_path):
    names = {"models": "auv_models_0123456789", "fmus": "auv_fmus_0123456789"}
    code = ("from auv_cosim.models.control import MBC\nimport auv_cosim.fmus.support as support\n"
            "def f():\n    from auv_cosim.models import plant\n")
    assert build._rename_imports(code, names, tmp_path / "x.py") == (
        "from auv_models_0123456789.control import MBC\nimport auv_fmus_0123456789.support as support\n"
        "def f():\n    from auv_models_0123456789 import plant\n")
    for other in ("from auv_cosim import models\n", "x = 1\n    import auv_cosim.engine.build\n",
                  "from auv_cosim.inputs import scenario\n"):
        with pytest.raises(build.BuildError, match=r"x.py:\d imports auv_cosim other than"):
            build._rename_imports(other, names, tmp_path / "x.py")


# --------------------------------------------------------------------------- a second vehicle

@pytest.mark.parametrize("fmu, vehicle_parameter", [("Vehicle", "vehicle"), ("MBC", "model.vehicle")])
def test_another_vehicle_with_flatfish_start_values_is_warned_about(drive, fmu, vehicle_parameter):
    d = drive(fmu, parameters={vehicle_parameter: "remus100"})
    d.init()
    warnings = [text for status, text in d.inst.messages if status == "warning"]
    limit = "actuators.surface_max" if fmu == "Vehicle" else "limits.surface_max"
    assert any(limit in w and "parameter set 'remus100' has 0.237" in w for w in warnings), warnings
    assert not d.errors()
    d.step(0)  # a warning, not a refusal


def test_the_parameter_set_values_leave_no_warning(drive):
    from auv_cosim.fmus.support import parameter_set_values
    from auv_cosim.models.parameters import load_vehicle
    values = parameter_set_values(load_vehicle("remus100"), "plant")
    d = drive("Vehicle", parameters={"vehicle": "remus100", **values})
    d.init()
    assert not [text for status, text in d.inst.messages if status == "warning"]


def test_the_declared_start_values_are_the_shared_ones(fmu_dir):
    from auv_cosim.fmus.support import SET_STARTS
    for fmu, role in (("Vehicle", "plant"), ("MBC", "model"), ("PID", "model"), ("SMC", "model")):
        start = {v.name: v.start for v in read_model_description(str(fmu_dir / f"{fmu}.fmu")).modelVariables}
        for name, value in SET_STARTS[role].items():
            if isinstance(value, bool):
                assert (start[name] in ("true", "1", True)) is value, (fmu, name)
            else:
                assert float(start[name]) == pytest.approx(value, rel=1e-9), (fmu, name)
