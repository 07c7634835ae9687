"""The master's step in C against its step from Python: the same bits, the same failures,
and the Python step where the C one cannot be compiled."""
import dataclasses
import math

import numpy as np
import pytest

from auv_cosim.engine import native, stepper
from auv_cosim.engine.master import CoSimulation, MasterError, run_system
from auv_cosim.inputs.scenario import load_scenario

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


class _PoisonedRun(_Poisoned):
    """The same poison for the C run loop: the chunk that holds step ``at`` is split there."""

    def _run_chunk(self, t0, h, first, count, record_every, rows):
        if not first <= self.at < first + count:
            return super()._run_chunk(t0, h, first, count, record_every, rows)
        done, recorded, outcome = super()._run_chunk(t0, h, first, self.at - first, record_every, rows)
        if outcome is not None:
            return done, recorded, outcome
        self.Y[self.index] = math.nan
        more, more_rows, outcome = super()._run_chunk(t0, h, self.at, first + count - self.at, record_every,
                                                      rows[recorded:])
        return done + more, recorded + more_rows, outcome


@pytest.mark.parametrize("at, record_every", [(40, 1), (250, 7), (0, 3)])
@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_a_call_that_fails_in_the_c_run_loop_is_reported_as_from_the_python_step(fmu_dir, coupling, at,
                                                                                  record_every):
    system = load_scenario("fig4").system()
    got = {}
    for cls, how in ((_PoisonedRun, "auto"), (_Poisoned, "python")):
        with cls(system, fmu_dir, coupling=coupling, stepper=how, at=at) as sim:
            result = sim.run(400, record_every=record_every)
        got[how] = (result.failure, result.steps_done, result.series.data.view(np.int64).tolist())
    assert got["auto"] == got["python"]
    failure, done, rows = got["auto"]
    assert failure.component == "vehicle" and done == at and len(rows) == 1 + at // record_every
    assert "nan" in failure.message


def test_the_c_run_loop_reports_progress_and_rows_as_the_step_loop(fmu_dir):
    system = load_scenario("fig4").system()
    got = {}
    for how in ("auto", "python"):
        seen = []
        with CoSimulation(system, fmu_dir, stepper=how) as sim:
            result = sim.run(1234, record_every=5, progress=lambda done, total: seen.append((done, total)),
                             progress_every=150)
        got[how] = (seen, result.steps_done, result.series.data.view(np.int64).tolist())
    assert got["auto"] == got["python"]
    assert got["auto"][0] == [(m, 1234) for m in range(150, 1235, 150)] and len(got["auto"][2]) == 1 + 1234 // 5


def test_a_non_finite_output_stops_the_c_run_loop_as_the_step_loop(fmu_dir, tmp_path):
    """A do-nothing FMU outputs what it holds: an output set to NaN after the start is a
    non-finite output after the next step, which the loops must catch the same way."""
    from auv_cosim.studies.bench import build_floor_fmus
    system = load_scenario("fig4").system()
    build_floor_fmus(fmu_dir, tmp_path, [c.fmu for c in system.components])

    def poison(sim):
        inst = next(i for i in sim.instances if i.name == "reference")
        inst.slave.setReal([inst.outputs[2].value_reference], [math.inf])

    class Loop(CoSimulation):
        def _step(self, t, h):
            if t == 0.0:
                poison(self)
            super()._step(t, h)

    class Chunks(CoSimulation):
        def _run_chunk(self, t0, h, first, count, record_every, rows):
            if first == 0:
                poison(self)
            return super()._run_chunk(t0, h, first, count, record_every, rows)

    got = {}
    for cls, how in ((Chunks, "auto"), (Loop, "python")):
        with cls(system, tmp_path, stepper=how, validate=False) as sim:
            result = sim.run(50)
        got[how] = (result.failure, result.steps_done, result.series.rows)
    assert got["auto"] == got["python"]
    failure, done, rows = got["auto"]
    assert failure.component == "reference" and done == 0 and rows == 1 and "= inf" in failure.message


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


def test_a_failed_compile_names_its_error_line_not_only_the_quoted_source(tmp_path):
    fake = tmp_path / "cc"
    lines = ["x.c: In function 'f':", "x.c:3:5: error: 'y' undeclared"] + [f"  {k} | quoted source" for k in range(8)]
    fake.write_text("#!/bin/sh\ncat >&2 <<'END'\n" + "\n".join(lines) + "\nEND\nexit 1\n")
    fake.chmod(0o755)
    why = native.run_tool([str(fake)], "compiling x.c", 10.0)
    assert why == ("compiling x.c failed (exit status 1): x.c:3:5: error: 'y' undeclared | "
                   + " | ".join(lines[-6:]))
