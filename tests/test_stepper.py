"""The master's step in C against its step from Python: the same bits, the same failures,
and the Python step where the C one cannot be compiled."""
import dataclasses
import math

import numpy as np
import pytest

from orchestrator.engine import native, stepper
from orchestrator.engine.master import CoSimulation, MasterError, run_system
from orchestrator.inputs.scenario import load_scenario

pytestmark = pytest.mark.skipif(native.compiler() is None, reason="no C compiler")


@pytest.mark.parametrize("name, coupling", [("fig4", "gauss-seidel"), ("fig10", "gauss-seidel"),
                                            ("table2_guided", "gauss-seidel"), ("fig4", "jacobi")])
def test_the_c_step_gives_the_bits_of_the_python_step(fmu_dir, name, coupling):
    scenario = dataclasses.replace(load_scenario(name), duration=30.0)
    with CoSimulation(scenario.system(), fmu_dir, coupling=coupling) as sim:
        assert sim.stepper == "c" and sim.stepper_note == ""
        fast = sim.run(scenario.steps())
    slow = run_system(scenario.system(), fmu_dir, scenario.steps(), coupling=coupling, stepper="python")
    assert fast.failure is None and slow.failure is None
    assert fast.series.names == slow.series.names
    assert np.array_equal(fast.series.data.view(np.int64), slow.series.data.view(np.int64))


class _Poisoned(CoSimulation):
    """Sets the output of the controller's thrust command to NaN before step ``at``: the
    Vehicle refuses the input in its fmi2DoStep."""

    def __init__(self, *args, at, **kwargs):
        super().__init__(*args, **kwargs)
        self.at = at
        self.index = next(k for k, s in enumerate(self.signals[1:]) if s.instance == "controller"
                          and s.name == "cmd.thrust")

    def _step(self, t, h):
        if round(t / h) == self.at:
            self.Y[self.index] = math.nan
        super()._step(t, h)


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_a_call_that_fails_in_the_c_step_is_reported_as_from_the_python_step(fmu_dir, coupling):
    system = load_scenario("fig4").system()
    failures = {}
    for how in ("auto", "python"):
        with _Poisoned(system, fmu_dir, coupling=coupling, stepper=how, at=40) as sim:
            result = sim.run(100)
        failures[sim.stepper] = (result.failure, result.steps_done, result.series.rows)
    assert failures["c"] == failures["python"]
    failure, done, rows = failures["c"]
    assert failure.component == "vehicle" and failure.time == pytest.approx(0.40) and done == 40 and rows == 41
    assert "nan" in failure.message


def test_a_stepper_that_does_not_exist_is_refused(fmu_dir):
    with pytest.raises(MasterError, match="stepper 'fortran': must be one of auto, python"):
        CoSimulation(load_scenario("fig4").system(), fmu_dir, stepper="fortran")


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """The library looked up anew, with the cache in a folder of the test."""
    monkeypatch.setattr(stepper, "_STATE", {})
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path


def test_the_library_is_compiled_once_into_the_cache(fresh, monkeypatch):
    lib, why = stepper.library()
    assert lib is not None and why == ""
    built = list((fresh / "cache" / "auv-cosim").iterdir())
    assert [p.name for p in built] == [stepper._library_name()]
    monkeypatch.setattr(stepper, "_STATE", {})
    monkeypatch.setattr(native, "compiler", lambda: pytest.fail("compiled again"))
    assert stepper.library()[0] is not None  # loaded from the cache


def test_without_a_compiler_the_master_steps_from_python_and_says_why(fresh, monkeypatch, fmu_dir):
    monkeypatch.setattr(native, "compiler", lambda: None)
    with CoSimulation(load_scenario("fig4").system(), fmu_dir) as sim:
        assert sim.stepper == "python"
        assert sim.stepper_note == "no C compiler found ($CC, cc, gcc or clang)"
        assert sim.run(10).failure is None


def test_a_cache_that_cannot_be_written_compiles_into_a_folder_of_the_process(fresh, monkeypatch):
    (fresh / "cache").write_text("a file where the cache folder would be")
    lib, why = stepper.library()
    assert lib is not None and why == ""
    assert not (fresh / "cache").is_dir()


def test_a_compiler_that_fails_leaves_the_python_step_with_the_reason(fresh, monkeypatch, tmp_path):
    fake = tmp_path / "cc"
    fake.write_text("#!/bin/sh\necho 'cc: internal error' >&2\nexit 4\n")
    fake.chmod(0o755)
    monkeypatch.setattr(native, "compiler", lambda: [str(fake)])
    lib, why = stepper.library()
    assert lib is None
    assert why == "compiling stepper.c failed (exit status 4): cc: internal error"
