"""The co-simulation master on fmpy (design §7): loads the system's FMUs, initialises them
and steps them at a fixed communication step.

Timing. t_n = n h from the step index. After ``doStep(t_n, h)`` an output is the value
at t_n+1. Gauss-Seidel (default) steps the components in the system's order, Vehicle,
OceanCurrent, Reference, Guidance, controller, each on the newest outputs of the others:

* the Vehicle integrates [t_n, t_n+1] with the command c_n and the environment w_n
  that the controller and the current output at t_n;
* the Reference outputs the path reference of t_n+1 (time only), the Guidance corrects
  it from eta_n+1;
* the controller gets eta_n+1, nu_n+1, that reference and the current of the next step,
  and outputs c_n+1.

So the command applied over [t_n, t_n+1] is computed from the measurement and the
reference of t_n: no step of delay, exactly the in-process loop
(:mod:`auv_cosim.engine.inprocess`). Initialization Mode computes c_0 from eta_0 the same
way (outputs are calculated from the inputs there).

Jacobi (what OSP libcosim does) steps every component on the outputs of t_n: the
controller's output after the step, c_n+1, is computed from eta_n, and the Vehicle
applies it over [t_n+1, t_n+2]: one step of delay between measurement and actuation
(and the Guidance adds one more to the reference path).

A component that fails (an error or discard status, a non-finite output, an error in
its log) stops the run with its name, the time and its message; the rows recorded up
to then are kept.
"""
from __future__ import annotations

import ctypes
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from auv_cosim.models.errors import AuvCosimError, number_text

from . import scratch, signals
from . import stepper as _stepper
from .inprocess import Failure
from .system import Component, SystemDescription, SystemError_, connect_by_name, end_text
from .timeseries import Signal, TimeSeries

COUPLINGS = ("gauss-seidel", "jacobi")
_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
_EXTRACTED: dict[tuple[Path, int, int], Path] = {}  # (FMU file, mtime ns, size) -> extracted folder
_DESCRIPTIONS: dict[tuple[Path, int, int, bool], tuple] = {}  # (FMU file, mtime ns, size, validated) -> read
_LOADED_LIBRARIES: dict[int, object] = {}  # FMU libraries stay loaded for the life of the process


#: How the master makes a step: in C where it can (``auto``), or from Python.
STEPPERS = ("auto", "python")
#: fmi2Warning: a status above it fails the call.
_WARNING = 1


def _raise(function: str, status: int) -> None:
    from fmpy.fmi1 import FMICallException
    raise FMICallException(function=function, status=status)


class MasterError(AuvCosimError, ValueError):
    """The system cannot be loaded or set up (missing FMU, unknown variable, bad value)."""


@dataclass(frozen=True)
class VariableInfo:
    name: str
    value_reference: int
    type: str
    causality: str
    unit: str


#: Where the variables of a component's FMU come from: the component -> its variables by name.
VariableSource = Callable[[Component], dict[str, VariableInfo]]


def fmu_variables(fmu_dir: Path | VariableSource) -> VariableSource:
    """The variables of the FMUs in the folder ``fmu_dir``, read from their model
    descriptions (a :data:`VariableSource` is returned as it is)."""
    if callable(fmu_dir):
        return fmu_dir
    folder = Path(fmu_dir)
    return lambda comp: read_variables(folder / f"{comp.fmu}.fmu", validate=False)[1]


def read_variables(fmu: Path, *, validate: bool = True) -> tuple[object, dict[str, VariableInfo]]:
    """The model description of an FMU and its variables by name (a new dict each call; the
    model description is read and validated once per version of the file and process:
    validating the seven FMUs of a system takes about a second, as long as a short run)."""
    fmu = Path(fmu)
    if not fmu.is_file():
        raise MasterError(f"FMU {str(fmu)!r} not found")
    info = os.stat(fmu)
    key = (fmu.resolve(), info.st_mtime_ns, info.st_size, validate)
    if key not in _DESCRIPTIONS:
        _DESCRIPTIONS[key] = _read_description(fmu, validate)
    md, variables = _DESCRIPTIONS[key]
    return md, dict(variables)


def _read_description(fmu: Path, validate: bool) -> tuple[object, dict[str, VariableInfo]]:
    from fmpy import read_model_description
    try:
        md = read_model_description(str(fmu), validate=validate)
    except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions on bad files
        raise MasterError(f"FMU {fmu.name}: invalid model description: {exc}") from None
    variables = {}
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if getattr(v, "declaredType", None) is not None else None)
        variables[v.name] = VariableInfo(v.name, v.valueReference, v.type, v.causality, unit or "")
    return md, variables


#: The group of :mod:`~auv_cosim.engine.scratch` folders the FMUs are extracted to.
_EXTRACTION = "extracted"


def cleanup_extracted() -> None:
    """Remove the folders the FMUs were extracted to (also done at interpreter exit)."""
    scratch.cleanup(_EXTRACTION)
    _EXTRACTED.clear()


def _extract(fmu: Path) -> Path:
    """The folder an FMU is extracted to, extracted once per version of the file; a folder
    that vanished since (a cleaner of the temporary folder) is extracted again."""
    from ..inputs.files import ArchiveError, extract_archive
    fmu = Path(fmu).resolve()
    info = os.stat(fmu)
    key = (fmu, info.st_mtime_ns, info.st_size)
    folder = _EXTRACTED.get(key)
    if folder is None or not (folder / "modelDescription.xml").is_file():
        target = scratch.folder(f"auv_{fmu.stem}_", _EXTRACTION)
        try:
            extract_archive(fmu, target, "FMU")
        except ArchiveError as exc:
            raise MasterError(str(exc)) from None
        folder = _EXTRACTED[key] = target
    return folder


class Instance:
    """One loaded FMU instance with prepared value-reference arrays."""

    def __init__(self, component: Component, fmu: Path, validate: bool) -> None:
        from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE,
                               fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE, free)
        self.name = component.name
        self.component = component
        self.md, self.variables = read_variables(fmu, validate=validate)
        self.messages: list[tuple[str, str]] = []

        def logger(env, instance, status, category, message):
            text = message.decode("utf-8", "replace") if message else ""
            self.messages.append((_STATUS.get(status, str(status)), text))

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        if self.md.coSimulation is None:
            raise MasterError(f"{component.name}: {fmu.name} is not a co-simulation FMU")
        try:
            self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=str(_extract(fmu)),
                                   modelIdentifier=self.md.coSimulation.modelIdentifier,
                                   instanceName=component.name)
        except MasterError:
            raise
        except Exception as exc:  # noqa: BLE001 - fmpy raises plain exceptions (a missing or bad binary)
            raise MasterError(f"{component.name}: {fmu.name} cannot be loaded: {exc}") from None
        try:
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        except Exception as exc:  # noqa: BLE001 - fmpy raises a plain Exception when instantiate fails
            logged = "; ".join(text for status, text in self.messages if status in ("error", "fatal"))
            raise MasterError(f"{component.name}: {fmu.name} cannot be instantiated: {exc}"
                              + (f" ({logged})" if logged else "")) from None
        self.outputs = [v for v in self.variables.values() if v.causality == "output" and v.type == "Real"]
        self._out_vr = (ctypes.c_uint * len(self.outputs))(*[v.value_reference for v in self.outputs])
        self.bind_outputs(np.zeros(len(self.outputs)), 0)
        # the C functions themselves for the three calls of every step (fmpy's wrapper adds
        # more than the call costs); their status is checked in _check
        functions = self.slave._functions
        self._c_set_real = functions["fmi2SetReal"]
        self._c_get_real = functions["fmi2GetReal"]
        self._c_do_step = functions["fmi2DoStep"]
        self.inputs_vr: ctypes.Array | None = None
        self._in_val: ctypes.Array | None = None
        self.in_view: np.ndarray | None = None
        self.gather: np.ndarray | None = None

    def bind_outputs(self, Y: np.ndarray, offset: int) -> None:
        """Let fmi2GetReal write the outputs straight into ``Y[offset:offset + n]`` (no copy)."""
        n = len(self.outputs)
        self.out_view = Y[offset:offset + n]
        self._out_val = (ctypes.c_double * n).from_buffer(self.out_view) if n else (ctypes.c_double * 0)()

    def step_plan(self) -> tuple:
        """What one step needs, for the master's loop: (C functions, instance handle,
        value-reference arrays and buffers, the gather index)."""
        n_in = len(self.in_view) if self.in_view is not None else 0
        return (self, self._c_set_real, self._c_do_step, self._c_get_real, self.slave.component, self.inputs_vr,
                n_in, self._in_val, self.in_view, self.gather, self._out_vr, len(self.outputs), self._out_val)

    def connect_inputs(self, names: list[str], gather: np.ndarray) -> None:
        n = len(names)
        self.inputs_vr = (ctypes.c_uint * n)(*[self.variables[v].value_reference for v in names])
        self._in_val = (ctypes.c_double * n)()
        self.in_view = np.ctypeslib.as_array(self._in_val) if n else np.zeros(0)
        self.gather = gather

    def set_parameters(self) -> None:
        for name, value in self.component.parameters.items():
            var = self.variables.get(name)
            if var is None or var.causality != "parameter":
                raise MasterError(f"{self.name}: {self.component.fmu} has no parameter {name!r}")
            s = self.slave
            try:
                if var.type == "Real":
                    if isinstance(value, bool) or not isinstance(value, (int, float)):
                        raise TypeError
                    s.setReal([var.value_reference], [float(value)])
                elif var.type == "Integer":
                    if isinstance(value, bool) or not isinstance(value, int):
                        raise TypeError
                    s.setInteger([var.value_reference], [value])
                elif var.type == "Boolean":
                    if not isinstance(value, bool):
                        raise TypeError
                    s.setBoolean([var.value_reference], [value])
                else:
                    if not isinstance(value, str):
                        raise TypeError
                    s.setString([var.value_reference], [value])
            except TypeError:
                raise MasterError(f"{self.name}: parameter {name} = {number_text(value)} is not a {var.type}") from None

    @staticmethod
    def _check(status: int, function: str) -> None:
        if status > _WARNING:
            _raise(function, status)

    def set_inputs(self, values: np.ndarray) -> None:
        if self.in_view is not None and len(self.in_view):
            self.in_view[:] = values
            self._check(self._c_set_real(self.slave.component, self.inputs_vr, len(self.in_view), self._in_val),
                        "fmi2SetReal")

    def get_outputs(self) -> np.ndarray:
        self._check(self._c_get_real(self.slave.component, self._out_vr, len(self.outputs), self._out_val),
                    "fmi2GetReal")
        return self.out_view

    def last_error(self) -> str:
        for status, text in reversed(self.messages):
            if status in ("error", "fatal", "discard"):
                return text
        return ""

    def close(self) -> None:
        """Terminate and free the instance, but keep the FMU's library loaded.

        fmpy's ``freeInstance`` also unloads the shared library; PythonFMU's library holds
        process-wide state (its Python-interpreter guard) whose static destructors then run
        and are set up again at the next load, and its logger keeps a pointer to our
        callbacks. Keeping every loaded library for the life of the process avoids that
        cycle (a heap corruption was seen once at exit after 27 long runs without it).
        """
        if self.slave.component is None:
            return
        try:
            self.slave.terminate()
        except Exception:  # noqa: BLE001 - best effort after a failure
            pass
        _LOADED_LIBRARIES.setdefault(self.slave.dll._handle, self.slave.dll)
        self.slave.fmi2FreeInstance(self.slave.component)
        self.slave.component = None


@dataclass(frozen=True, eq=False)
class MasterResult:
    """The record of a co-simulation run, and how it ended."""

    series: TimeSeries
    steps: int
    steps_done: int
    wall_s: float
    coupling: str
    failure: Failure | None = None
    #: The signal that stopped the run between two steps (``SIGINT`` ...), or None.
    interrupted_by: str | None = None


def _interrupted(received: list[int], t: float) -> Failure:
    return Failure("master", t, f"interrupted by {signals.describe(received[0])}")


def resolve_connections(system: SystemDescription, fmu_dir: Path, *, validate: bool = True
                        ) -> SystemDescription:
    """Fill in the connections by the naming rule if the description has none, and check them:
    an output to an input of the same unit (an end that declares no unit, as PythonFMU's
    variables, is taken to be in the unit of the other end)."""
    variables = {}
    for comp in system.components:
        _, v = read_variables(Path(fmu_dir) / f"{comp.fmu}.fmu", validate=validate)
        variables[comp.name] = v
    connections = system.connections or connect_by_name(
        system.components, {name: {k: x.causality for k, x in v.items()} for name, v in variables.items()})
    for con in connections:
        src = variables[con.source].get(con.source_variable)
        dst = variables[con.target].get(con.target_variable)
        source, target = end_text(con.source, con.source_variable), end_text(con.target, con.target_variable)
        if src is None or src.causality != "output":
            raise SystemError_(f"connection source {source} is not an output")
        if dst is None or dst.causality != "input":
            raise SystemError_(f"connection target {target} is not an input")
        if src.unit and dst.unit and src.unit != dst.unit:
            raise SystemError_(f"connection {source} [{src.unit}] -> {target} [{dst.unit}]: units differ")
    return SystemDescription(system.components, tuple(connections), system.step_size)


class CoSimulation:
    """A loaded system: FMU instances, the routing of outputs to inputs, the stepping."""

    def __init__(self, system: SystemDescription, fmu_dir: Path, *, coupling: str = "gauss-seidel",
                 validate: bool = True, stepper: str = "auto") -> None:
        if coupling not in COUPLINGS:
            raise MasterError(f"coupling {coupling!r}: must be one of {', '.join(COUPLINGS)}")
        if stepper not in STEPPERS:
            raise MasterError(f"stepper {stepper!r}: must be one of {', '.join(STEPPERS)}")
        self.coupling = coupling
        self.system = resolve_connections(system, fmu_dir, validate=validate)
        self.instances: list[Instance] = []
        try:
            for comp in self.system.components:
                self.instances.append(Instance(comp, Path(fmu_dir) / f"{comp.fmu}.fmu", validate))
        except Exception:
            self.close()
            raise
        # one flat vector of all Real outputs; each instance gathers its inputs from it
        self.offsets, self.signals = {}, [Signal("time", "s")]
        offset = 0
        for inst in self.instances:
            self.offsets[inst.name] = offset
            offset += len(inst.outputs)
            self.signals += [Signal(v.name, v.unit, inst.name) for v in inst.outputs]
        # the row of the time series: the time, then Y (the outputs are written straight into it)
        self._row = np.zeros(1 + offset)
        self.Y = self._row[1:]
        for inst in self.instances:
            inst.bind_outputs(self.Y, self.offsets[inst.name])
        index = {}
        for inst in self.instances:
            for k, v in enumerate(inst.outputs):
                index[(inst.name, v.name)] = self.offsets[inst.name] + k
        for inst in self.instances:
            cons = [c for c in self.system.connections if c.target == inst.name]
            inst.connect_inputs([c.target_variable for c in cons],
                                np.array([index[(c.source, c.source_variable)] for c in cons], dtype=np.intp))
        self._plan = [inst.step_plan() for inst in self.instances]
        self._current: Instance | None = None  # the instance whose call is being made (for failures)
        lib, why = _stepper.library() if stepper == "auto" else (None, "the Python step was asked for")
        self._c_step = None if lib is None else _stepper.CStep(lib, self._plan, self.Y, coupling)
        #: How a step is made: "c" (:mod:`auv_cosim.engine.stepper`) or "python"; and why not in C.
        self.stepper, self.stepper_note = ("c", "") if self._c_step is not None else ("python", why)

    # ------------------------------------------------------------------ phases
    def _check_log(self, t: float) -> Failure | None:
        for inst in self.instances:
            for status, text in inst.messages:
                if status in ("error", "fatal"):
                    return Failure(inst.name, t, text)
        return None

    def initialize(self, start_time: float = 0.0) -> Failure | None:
        """Set parameters, propagate the initial values in order, leave Initialization Mode."""
        for inst in self.instances:
            inst.slave.setupExperiment(startTime=start_time)
            inst.set_parameters()
        for inst in self.instances:
            inst.slave.enterInitializationMode()
        for inst in self.instances:  # in Gauss-Seidel order: each sees its sources' values
            inst.set_inputs(self.Y[inst.gather])
            inst.get_outputs()  # into Y
        for inst in self.instances:
            inst.slave.exitInitializationMode()
        for inst in self.instances:
            inst.get_outputs()
        return self._check_log(0.0)

    #: Steps per call of the C step's run loop (:meth:`_run_chunks`).
    CHUNK = 100

    def _step(self, t: float, h: float) -> None:
        """One communication step of every instance (the C functions called directly, the
        inputs gathered from Y into the instances' buffers, the outputs written into Y;
        nothing allocated): in C where it could be compiled, else here."""
        if self._c_step is not None:
            failed = self._c_step(t, h)
            if failed is not None:
                k, function, status = failed
                self._current = self.instances[k]
                _raise(function, status)
            return
        take, plan = self.Y.take, self._plan
        if self.coupling == "gauss-seidel":
            for inst, c_set, c_do, c_get, comp, in_vr, n_in, in_val, in_view, gather, out_vr, n_out, out_val in plan:
                self._current = inst
                if n_in:
                    take(gather, out=in_view, mode="clip")  # valid indices: no bounds buffer
                    if (status := c_set(comp, in_vr, n_in, in_val)) > _WARNING:
                        _raise("fmi2SetReal", status)
                if (status := c_do(comp, t, h, 1)) > _WARNING:
                    _raise("fmi2DoStep", status)
                if (status := c_get(comp, out_vr, n_out, out_val)) > _WARNING:
                    _raise("fmi2GetReal", status)
        else:
            for inst, c_set, _, _, comp, in_vr, n_in, in_val, in_view, gather, _, _, _ in plan:
                self._current = inst  # every input from the outputs of t_n first
                if n_in:
                    take(gather, out=in_view, mode="clip")
                    if (status := c_set(comp, in_vr, n_in, in_val)) > _WARNING:
                        _raise("fmi2SetReal", status)
            for inst, _, c_do, _, comp, *_ in plan:
                self._current = inst
                if (status := c_do(comp, t, h, 1)) > _WARNING:
                    _raise("fmi2DoStep", status)
            for inst, _, _, c_get, comp, _, _, _, _, _, out_vr, n_out, out_val in plan:
                self._current = inst
                if (status := c_get(comp, out_vr, n_out, out_val)) > _WARNING:
                    _raise("fmi2GetReal", status)

    def run(self, steps: int, *, record_every: int = 1,
            progress: Callable[[int, int], None] | None = None, progress_every: int = 500,
            start_time: float = 0.0) -> MasterResult:
        """Initialise and run ``steps`` communication steps from ``start_time``; never raises
        for FMU failures.

        SIGINT, SIGTERM and SIGHUP must not raise inside an FMU (a Python exception in the
        middle of PythonFMU's C++ call crashes the process): they are noted
        (:func:`auv_cosim.engine.signals.deferred`) and the run stops between two steps.
        """
        h = self.system.step_size
        series = TimeSeries(self.signals, steps // record_every + 1)
        row = self._row  # [time, Y]
        start = time.perf_counter()
        with signals.deferred() as received:
            failure, done = self._run_steps(steps, h, record_every, series, row, progress, progress_every,
                                            received, start_time)
            stopped_by = received[0] if received else None
        wall = time.perf_counter() - start
        return MasterResult(series=series, steps=steps, steps_done=done, wall_s=wall,
                            coupling=self.coupling, failure=failure,
                            interrupted_by=None if stopped_by is None else signals.name(stopped_by))

    def _run_steps(self, steps, h, record_every, series, row, progress, progress_every, received, t0):
        from fmpy.fmi1 import FMICallException
        failure, done = None, 0
        try:
            failure = self.initialize(t0)
        except FMICallException as exc:
            failure = self._failure_from(None, t0, exc)
        if failure is None:
            finite = np.zeros_like(self.Y, dtype=bool)  # the outputs' test, without a buffer per step
            row[0] = t0
            series.append(row)
            if received:  # a signal while the FMUs were loaded or initialised
                return _interrupted(received, t0), 0
            if self._c_step is not None and type(self)._step is CoSimulation._step:
                return self._run_chunks(steps, h, record_every, series, progress, progress_every, received, t0)
            for n in range(steps):
                t = t0 + n * h
                try:
                    self._step(t, h)
                except FMICallException as exc:
                    failure = self._call_failure(t, exc, received)
                    break
                if not np.isfinite(self.Y, out=finite).all():
                    failure = self._non_finite(t0 + (n + 1) * h)
                    break
                done = n + 1
                if done % record_every == 0:
                    row[0] = t0 + done * h
                    series.append(row)
                if progress is not None and done % progress_every == 0:
                    progress(done, steps)
                if received:
                    failure = _interrupted(received, t0 + done * h)
                    break
        return failure, done

    def _run_chunk(self, t0: float, h: float, first: int, count: int, record_every: int,
                   rows: np.ndarray) -> tuple[int, int, tuple[int, str, int] | None | str]:
        """Steps ``first`` .. ``first + count - 1`` in one call of the C step
        (:meth:`auv_cosim.engine.stepper.CStep.run`)."""
        return self._c_step.run(self._row, t0, h, first, count, record_every, rows)

    def _run_chunks(self, steps, h, record_every, series, progress, progress_every, received, t0):
        """The steps of :meth:`run` in C, :data:`CHUNK` steps per call: the same steps, rows and
        failures as the loop over :meth:`_step`, with signals and progress between calls."""
        from fmpy.fmi1 import FMICallException
        done = 0
        while done < steps:
            count = min(self.CHUNK, steps - done)
            rows = series.reserve((done + count) // record_every - done // record_every)
            k, recorded, outcome = self._run_chunk(t0, h, done, count, record_every, rows)
            series.commit(recorded)
            if progress is not None:
                for m in range((done // progress_every + 1) * progress_every, done + k + 1, progress_every):
                    progress(m, steps)
            done += k
            if outcome == "nonfinite":
                return self._non_finite(t0 + (done + 1) * h), done
            if outcome is not None:
                instance, function, status = outcome
                self._current = self.instances[instance]
                return self._call_failure(t0 + done * h, FMICallException(function=function, status=status),
                                          received), done
            if received:
                return _interrupted(received, t0 + done * h), done
        return None, done

    def _call_failure(self, t: float, exc: Exception, received: list[int]) -> Failure:
        """The failure of the current instance's FMI call in the step from ``t``."""
        failure = self._failure_from(self._current, t, exc)
        if "KeyboardInterrupt" in failure.message:  # a signal arrived inside an FMU
            failure = _interrupted(received or [signals.SIGNALS[0]], t)
        return failure

    def _non_finite(self, t: float) -> Failure:
        """The failure of a step after which an output is not finite (the first such one)."""
        bad = int(np.flatnonzero(~np.isfinite(self.Y))[0])
        sig = self.signals[bad + 1]
        owner = next(i.name for i in reversed(self.instances) if self.offsets[i.name] <= bad)
        return Failure(owner, t, f"output {sig.name} = {number_text(self.Y[bad])}")

    def _failure_from(self, inst: Instance | None, t: float, exc: Exception) -> Failure:
        if inst is not None and inst.last_error():
            return Failure(inst.name, t, inst.last_error())
        logged = self._check_log(t)
        if logged is not None:
            return logged
        return Failure(inst.name if inst else "master", t, str(exc))

    def close(self) -> None:
        for inst in self.instances:
            inst.close()
        self.instances = []

    def __enter__(self) -> "CoSimulation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run_system(system: SystemDescription, fmu_dir: Path, steps: int, *, coupling: str = "gauss-seidel",
               record_every: int = 1, validate: bool = True,
               progress: Callable[[int, int], None] | None = None, start_time: float = 0.0,
               stepper: str = "auto") -> MasterResult:
    """Load, run and close a system (signals are held back from loading to closing: no
    signal interrupts a call into an FMU)."""
    with signals.deferred():
        with CoSimulation(system, fmu_dir, coupling=coupling, validate=validate, stepper=stepper) as sim:
            return sim.run(steps, record_every=record_every, progress=progress, start_time=start_time)
