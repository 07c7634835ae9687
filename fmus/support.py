"""What every FMU of the project shares: variable declarations with units, storage,
error handling, FMU state and a conformant modelDescription (design §2).

A slave declares its variables as :class:`Var` tuples (``PARAMETERS``, ``INPUTS``,
``OUTPUTS``) and implements four hooks that call ``models``:

``configure(params)``
    check the parameter values and build the model objects (raise ``ValueError`` with a
    message naming the variable and value to refuse them);
``initial_outputs(inputs)``
    the outputs at the start time from the parameters and the current inputs;
    called whenever outputs are read in Initialization Mode, so it must not change state;
``start(inputs)``
    set the internal state at the end of Initialization Mode; returns the outputs;
``step(t_next, h, inputs)``
    advance over one communication step; returns the outputs at ``t_next`` (an array or
    a list; ``inputs`` is an array, or a list of floats where ``FLOAT_INPUTS`` is set);
and ``get_state``/``set_state`` for everything that is not a variable.

Values: the project's FMI binary keeps C copies of the inputs and outputs in Step Mode
(``fmi_io``: both are runs of Real value references) and calls :meth:`AuvSlave.fmi_step`
(the inputs in, ``do_step``, the outputs out) once per step instead of ``set_real``,
``do_step`` and ``get_real``; once a step of a size has passed the checks,
:meth:`AuvSlave.fmi_hook` lets it take the next steps of that size itself up to the
``step`` hook (the same checks of the values, the same time). Every other call reaches the
slave as before.

Timing: an output read after ``doStep(t, h)`` is the value at ``t + h``. Outputs are
computed in ``do_step`` only, so they do not depend directly on the inputs during
stepping (``<Outputs>`` lists no dependencies); in Initialization Mode they are
calculated from the parameters and inputs (``<InitialUnknowns>``).

Errors. Every FMI entry point checks its arguments before it changes anything: value
references (known, of the call's type, settable now), the step (positive, finite, after
initialisation, before terminate), the call order (one Initialization Mode), FMU states
(shape and content). A refusal is an :class:`FmiRefusal` (a ValueError) whose message
names the call and the argument; the project's FMI binary (``fmus/native``) returns
fmi2Error for it and logs the message, and the instance stays as it was. A bad
parameter or input value is such a refusal of ``fmi2ExitInitializationMode``. Under
PythonFMU's prebuilt binary, where an exception in most calls would crash the host, the
slave logs the refusal with status error instead and the call has no effect (a refused
``doStep`` returns discard; a refused parameter makes every later ``doStep`` return
discard). A failure while stepping (a non-finite input, the plant leaving its domain) is
logged with status error, ``doStep`` returns discard, and every later step is refused.
The message always names the variable and the value.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import numbers
from dataclasses import dataclass
from operator import attrgetter
from pathlib import Path
from typing import Any, Callable, ClassVar, Sequence
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

# Load every module of the physics package now: FMUs of one build share this copy, and
# the folder it came from (the first FMU's extracted resources) may be removed later.
from auv_cosim.models import (actuators, control, current, dynamics, errors, guidance,  # noqa: F401
                              integrator, kernels, kinematics, parameters, plant, roll, trajectory)
from auv_cosim.models.compiled import fallback_notice
from auv_cosim.models.errors import number_text

#: Unit definitions: name -> (SI base-unit exponents, display unit, factor to display).
UNITS: dict[str, tuple[dict[str, int], str | None, float]] = {
    "m": ({"m": 1}, None, 1.0),
    "m/s": ({"m": 1, "s": -1}, None, 1.0),
    "m/s2": ({"m": 1, "s": -2}, None, 1.0),
    "rad": ({"rad": 1}, "deg", 180.0 / math.pi),
    "rad/s": ({"rad": 1, "s": -1}, "deg/s", 180.0 / math.pi),
    "rad/s2": ({"rad": 1, "s": -2}, "deg/s2", 180.0 / math.pi),
    "N": ({"kg": 1, "m": 1, "s": -2}, None, 1.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, None, 1.0),
    "s": ({"s": 1}, None, 1.0),
    "kg": ({"kg": 1}, None, 1.0),
    "1/s": ({"s": -1}, None, 1.0),
    "1/s2": ({"s": -2}, None, 1.0),
    "rad/(m.s)": ({"rad": 1, "m": -1, "s": -1}, None, 1.0),
    "N.s/m": ({"kg": 1, "s": -1}, None, 1.0),
    "N/m": ({"kg": 1, "s": -2}, None, 1.0),
    "N.m/rad": ({"kg": 1, "m": 2, "s": -2, "rad": -1}, None, 1.0),
    "N.m.s/rad": ({"kg": 1, "m": 2, "s": -1, "rad": -1}, None, 1.0),
    "N/(m.s)": ({"kg": 1, "s": -3}, None, 1.0),
    "N.m/(rad.s)": ({"kg": 1, "m": 2, "s": -3, "rad": -1}, None, 1.0),
}

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}

#: The communication step the FMUs are made for (s): the paper's 0.01 s, one RK4 step of
#: the plant and one draw of the white disturbances. Declared as the FMUs' DefaultExperiment.
COMMUNICATION_STEP = 0.01
#: Relative tolerance within which t + h is snapped to the step-index grid (-). Hosts
#: that accumulate time (Ecos: t += h) drift by about 3e-10 s over 20,000 steps.
GRID_TOLERANCE = 1e-6
#: Significant digits of a nominal communication step (-). libcosim passes the step as
#: the difference of two double time points, off by about 2e-16 t (9e-15 s at t = 64 s).
STEP_DIGITS = 9


def nominal_step(current_time: float, step_size: float) -> tuple[float, float]:
    """The step size and the end time of a step, on the grid the master intends.

    Hosts compute time differently: fmpy masters pass t_n = n h; libcosim converts
    integer nanoseconds to seconds and passes the step as the difference of two such
    times (0.0099999999999909 at t = 64.01 s). The step is rounded to 9 significant
    digits and the end time snapped to n h when it lies within 1e-6 h of that grid, so
    that every host integrates with the same h and sees the same times.
    """
    h = float(f"{step_size:.{STEP_DIGITS}g}")
    return h, snap_time(current_time + step_size, h)


def snap_time(t: float, h: float) -> float:
    """t, or n h if t lies within GRID_TOLERANCE h of the grid (see :func:`nominal_step`)."""
    n = round(t / h)
    return n * h if abs(n * h - t) <= GRID_TOLERANCE * h else t


@dataclass(frozen=True)
class Var:
    """One FMU variable: structured name, causality, type, unit, start value, description."""

    name: str
    causality: str
    description: str
    start: Any = 0.0
    unit: str | None = None
    type: str = "Real"

    def __post_init__(self) -> None:
        if self.causality not in _CAUSALITY:
            raise ValueError(f"{self.name}: unknown causality {self.causality!r}")
        if self.type not in _TYPES:
            raise ValueError(f"{self.name}: unknown type {self.type!r}")
        if self.unit is not None and self.unit not in UNITS:
            raise ValueError(f"{self.name}: unit {self.unit!r} has no definition")


def vector(prefix: str, components: Sequence[str], causality: str, units: Sequence[str] | str,
           description: str, starts: Sequence[float] | None = None) -> tuple[Var, ...]:
    """Variables ``prefix.c`` for each component c (e.g. ``eta.x`` ... ``eta.psi``)."""
    if isinstance(units, str):
        units = [units] * len(components)
    starts = [0.0] * len(components) if starts is None else starts
    return tuple(Var(f"{prefix}.{c}", causality, f"{description}: {c}", float(s), u)
                 for c, u, s in zip(components, units, starts))


ETA = ("x", "y", "z", "phi", "theta", "psi")
NU = ("u", "v", "w", "p", "q", "r")
ETA_UNITS = ("m", "m", "m", "rad", "rad", "rad")
NU_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")
CMD = ("thrust", "stern", "rudder")
CMD_UNITS = ("N", "rad", "rad")
ACTUATED = ("x", "theta", "psi")

#: Units of the actuated reference and its derivatives.
ACTUATED_UNITS = (("m", "rad", "rad"), ("m/s", "rad/s", "rad/s"), ("m/s2", "rad/s2", "rad/s2"))


def actuated_reference(prefix: str, causality: str, what: str) -> tuple[Var, ...]:
    """``prefix.x/theta/psi`` with ``prefix_dot.*`` and ``prefix_ddot.*`` (m, rad and derivatives)."""
    return (vector(prefix, ACTUATED, causality, ACTUATED_UNITS[0], what)
            + vector(f"{prefix}_dot", ACTUATED, causality, ACTUATED_UNITS[1], f"first time derivative of {what}")
            + vector(f"{prefix}_ddot", ACTUATED, causality, ACTUATED_UNITS[2], f"second time derivative of {what}"))


#: The actuator fields, each an FMU parameter ``actuators.<field>`` of the Vehicle FMU.
ACTUATOR_FIELDS = tuple(f.name for f in dataclasses.fields(parameters.ActuatorParameters))
_DEFAULT_ACTUATORS = parameters.ActuatorParameters()


def _buoyancy_excess(p: Any) -> float:
    return p.B / p.g - p.m


#: Per role, the Vehicle FMU ("plant") and the controller FMUs' model of the vehicle
#: ("model"): FMU parameter -> (the parameter-set value it stands for, its start value).
#: The start values are the flat-fish set's (neutral buoyancy, C_A on, the default
#: actuators); the slaves declare the parameters with them.
_SET_PARAMETERS: dict[str, dict[str, tuple[Any, Any]]] = {
    "plant": {"buoyancy_excess_mass": (_buoyancy_excess, 0.0),
              "added_mass_coriolis": (attrgetter("added_mass_coriolis"), True),
              **{f"actuators.{k}": (attrgetter(f"actuators.{k}"), getattr(_DEFAULT_ACTUATORS, k))
                 for k in ACTUATOR_FIELDS}},
    "model": {"model.buoyancy_excess_mass": (_buoyancy_excess, 0.0),
              "model.added_mass_coriolis": (attrgetter("added_mass_coriolis"), True),
              **{f"limits.{k}": (attrgetter(f"actuators.{k}"), getattr(_DEFAULT_ACTUATORS, k))
                 for k in ("thrust_max", "surface_max", "surface_rate_max")}},
}
#: Start values of those parameters, per role.
SET_STARTS: dict[str, dict[str, Any]] = {
    role: {name: start for name, (_, start) in table.items()} for role, table in _SET_PARAMETERS.items()}
#: Relative difference below which a parameter equals the set's value.
_SET_TOLERANCE = 1e-9


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return bool(a) == bool(b)
    return math.isclose(float(a), float(b), rel_tol=_SET_TOLERANCE, abs_tol=_SET_TOLERANCE)


def parameter_set_values(params: Any, role: str) -> dict[str, Any]:
    """The FMU parameters of ``role`` ("plant" or "model") that carry the parameter set's own
    actuator limits, buoyancy and C_A switch, where they differ from the start values."""
    values = {name: (get(params), start) for name, (get, start) in _SET_PARAMETERS[role].items()}
    return {name: value for name, (value, start) in values.items() if not _same(value, start)}


def unset_parameter_set_values(params: Any, role: str, given: dict[str, Any]) -> list[str]:
    """Parameters left at their (flat-fish) start value where the set ``params`` differs."""
    start = SET_STARTS[role]
    return [f"{name} = {number_text(given[name])} is its start value, but parameter set '{params.name}' has "
            f"{number_text(value)}"
            for name, value in parameter_set_values(params, role).items() if _same(given[name], start[name])]


class FmiRefusal(ValueError):
    """An FMI call refused before it changed anything; the message names the call and the
    argument (see the module docstring)."""


#: build_info.json ``binary`` of FMUs that carry PythonFMU's prebuilt library.
STOCK_BINARY = "pythonfmu"


def carried_binary(resources: str | None) -> str | None:
    """The FMI binary of the FMU whose resources folder this is (from its build_info.json),
    or None outside an FMU."""
    if not resources:
        return None
    try:
        info = json.loads((Path(resources) / "build_info.json").read_text())
    except (OSError, ValueError):
        return None
    return info.get("binary", STOCK_BINARY) if isinstance(info, dict) else None


def state_array(state: dict[str, Any], key: str, shape: tuple[int, ...], dtype: type = float) -> np.ndarray:
    """``state[key]`` as an array of ``shape`` (finite if float), or ValueError naming the key."""
    try:
        value = np.array(state[key], dtype=dtype)
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"state entry {key!r} is missing or not numeric") from None
    if value.shape != shape:
        raise ValueError(f"state entry {key!r} has shape {value.shape}, not {shape}")
    if dtype is float and not np.all(np.isfinite(value)):
        raise ValueError(f"state entry {key!r} is not finite")
    return value


#: Whether refusals are raised (the project's binary, or in-process) or logged (PythonFMU's
#: binary, which crashes the host on most exceptions). The FMUs of one build share this
#: module (under the build's package name, which covers the binary) and its resources folder
#: holds the build's build_info.json.
REFUSALS_RAISE = carried_binary(str(Path(__file__).resolve().parents[1])) != STOCK_BINARY

_PYTHON_TYPE = {"Integer": int, "Boolean": bool, "String": str}


def _a(type_name: str) -> str:
    """'a Real', 'an Integer'."""
    return f"{'an' if type_name[0] in 'AEIOU' else 'a'} {type_name}"


def source_hash(folder: Path) -> str:
    """SHA-256 over the .py and .toml files of a package folder (names and contents)."""
    digest = hashlib.sha256()
    for path in sorted(Path(folder).rglob("*")):
        if path.suffix in (".py", ".toml") and "__pycache__" not in path.parts:
            digest.update(path.relative_to(folder).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


class AuvSlave(Fmi2Slave):
    """Base class of the project's FMUs (see the module docstring)."""

    PARAMETERS: ClassVar[tuple[Var, ...]] = ()
    INPUTS: ClassVar[tuple[Var, ...]] = ()
    OUTPUTS: ClassVar[tuple[Var, ...]] = ()
    #: Outputs whose Initialization Mode value depends on the inputs.
    INITIAL_DEPENDS_ON_INPUTS: ClassVar[bool] = False
    #: ``step`` takes the inputs as a list of floats (the FMUs that step plain-float
    #: kernels); otherwise as an array.
    FLOAT_INPUTS: ClassVar[bool] = False
    description: ClassVar[str] = ""
    author = "auv-cosim"
    license = "MIT"
    #: ``<DefaultExperiment startTime="0" stepSize="0.01">``: what hosts use unless told otherwise.
    default_experiment = DefaultExperiment(start_time=0, step_size=COMMUNICATION_STEP)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._decl = self.PARAMETERS + self.INPUTS + self.OUTPUTS
        self._by_name = {v.name: i for i, v in enumerate(self._decl)}
        #: Every variable's Real value by value reference (0.0 for the other types), a list
        #: of floats: for the 10-30 values of one call, slices of a list are cheaper than numpy.
        self._real: list[float] = [0.0] * len(self._decl)
        self._other: dict[int, Any] = {}
        for vr, var in enumerate(self._decl):
            if var.type == "Real":
                self._real[vr] = float(var.start)
            else:
                self._other[vr] = var.start
            self.register_variable(self._scalar(var), nested=False)
        n_par, n_in = len(self.PARAMETERS), len(self.INPUTS)
        self._in = slice(n_par, n_par + n_in)
        self._out = slice(n_par + n_in, len(self._decl))
        self._n_out = len(self.OUTPUTS)
        #: The project's FMI binary keeps C copies of the inputs and outputs when they are
        #: runs of Real value references (first input, count, first output, count) and
        #: calls :meth:`fmi_step` once per step instead of set_real, do_step and get_real.
        all_real = all(v.type == "Real" for v in self.INPUTS + self.OUTPUTS)
        self.fmi_io = (n_par, n_in, n_par + n_in, self._n_out) if all_real else None
        self._init_mode = False
        self._started = False
        self._terminated = False
        self._failed: str | None = None
        self._last_step, self._nominal = None, None
        #: The step size whose checks passed in the current state (see :meth:`do_step`).
        self._checked_step: float | None = None
        self._index: dict[tuple[int, ...], slice | tuple[int, ...]] = {}  # fmi2GetReal
        self._set_index: tuple[dict, dict] = ({}, {})  # fmi2SetReal before / after initialisation
        #: The last value-reference tuple of each call and its index, by identity (a tuple
        #: cannot change; the project's FMI binary passes the same tuple while the host
        #: passes the same array): fmi2GetReal, fmi2SetReal before / after initialisation.
        self._get_last: tuple[Any, Any] = (None, None)
        self._set_last: list[tuple[Any, Any]] = [(None, None), (None, None)]
        #: PythonFMU's binary turns an exception into a crash of the host: refusals are logged
        self._refusals_raise = REFUSALS_RAISE and carried_binary(self.resources) != STOCK_BINARY
        notice = fallback_notice()  # compiled kernels that did not load: said once per instance
        if notice:
            self.log(f"{self.instance_name}: {notice}", Fmi2Status.warning)

    # ------------------------------------------------------------------ declarations
    def _scalar(self, var: Var):
        kwargs: dict[str, Any] = dict(causality=_CAUSALITY[var.causality], description=var.description,
                                      getter=lambda: None, setter=lambda value: None)
        if var.causality == "parameter":
            kwargs["variability"] = Fmi2Variability.fixed
        elif var.type == "Real":
            kwargs["variability"] = Fmi2Variability.continuous
        else:
            kwargs["variability"] = Fmi2Variability.discrete
        if var.causality == "output":
            kwargs["initial"] = Fmi2Initial.calculated
        else:
            kwargs["start"] = var.start
        return _TYPES[var.type](var.name, **kwargs)

    def to_xml(self, model_options: dict[str, str] = None) -> Element:  # noqa: B006 (PythonFMU API)
        """PythonFMU's description plus units, initial unknowns and output dependencies."""
        root = super().to_xml(model_options or {})
        if self.description:
            root.set("description", self.description)
        used = sorted({v.unit for v in self._decl if v.unit})
        units = Element("UnitDefinitions")
        for name in used:
            exponents, display, factor = UNITS[name]
            unit = SubElement(units, "Unit", name=name)
            SubElement(unit, "BaseUnit", {k: str(e) for k, e in exponents.items()})
            if display:
                SubElement(unit, "DisplayUnit", name=display, factor=repr(factor))
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, units)
        for sv in root.find("ModelVariables"):
            var = self._decl[int(sv.get("valueReference"))]
            typed = sv[0]
            if var.unit:
                typed.set("unit", var.unit)
                if UNITS[var.unit][1]:
                    typed.set("displayUnit", UNITS[var.unit][1])
            if var.type == "Boolean" and "start" in typed.attrib:
                typed.set("start", "true" if var.start else "false")
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        input_indices = " ".join(str(self._by_name[v.name] + 1) for v in self.INPUTS)
        for var in self.OUTPUTS:
            index = str(self._by_name[var.name] + 1)
            SubElement(outputs, "Unknown", index=index, dependencies="")
            deps = input_indices if self.INITIAL_DEPENDS_ON_INPUTS else ""
            SubElement(initial, "Unknown", index=index, dependencies=deps)
        return root

    # ------------------------------------------------------------------ hooks
    def configure(self, params: dict[str, Any]) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def initial_outputs(self, inputs: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def start(self, inputs: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def step(self, t_next: float, h: float, inputs: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def get_state(self) -> dict[str, Any]:
        return {}

    def set_state(self, state: dict[str, Any]) -> None:
        pass

    # ------------------------------------------------------------------ helpers
    @property
    def data_dir(self) -> Path | None:
        """The parameter-set folder bundled in this FMU's resources (None in-process)."""
        if not self.resources:
            return None
        folder = Path(self.resources) / parameters.__name__.split(".")[0] / "data"
        return folder if folder.is_dir() else None

    def parameters(self) -> dict[str, Any]:
        """Current parameter values by name."""
        out = {}
        for vr, var in enumerate(self.PARAMETERS):
            out[var.name] = self._real[vr] if var.type == "Real" else self._other[vr]
        return out

    def warn(self, message: str) -> None:
        """Log a warning (the run goes on)."""
        self.log(f"{self.instance_name}: {message}", Fmi2Status.warning)

    def fail(self, message: str) -> None:
        """Log an error and refuse every later step."""
        self._failed = message
        self._checked_step = None
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)

    def _check_inputs(self, inputs: Sequence[float]) -> str | None:
        """Why the inputs cannot be used (the first non-finite or non-numeric one), or None."""
        try:
            if math.isfinite(sum(inputs)):
                return None  # the cheap test first; a sum that overflows falls through to the test of each
        except TypeError:
            pass
        for var, value in zip(self.INPUTS, inputs):
            if not isinstance(value, numbers.Real):
                return f"input {var.name} = {value!r} is not a number"
            if not math.isfinite(value):
                return f"input {var.name} = {number_text(value)} [{var.unit}] is not finite"
        return None

    def _output_list(self, outputs: Any) -> list[float]:
        """The outputs a hook returned (a list, or an array) as a list, refused unless it has
        one value per output variable."""
        if not isinstance(outputs, list):
            outputs = np.asarray(outputs, dtype=float).tolist()
        if len(outputs) != len(self.OUTPUTS):
            raise ValueError(f"{len(outputs)} outputs computed for {len(self.OUTPUTS)} output variables")
        return outputs

    def _input_array(self) -> np.ndarray:
        """The inputs as a new array (what the Initialization Mode hooks receive)."""
        return np.array(self._real[self._in], dtype=float)

    # ------------------------------------------------------------------ FMI
    def _refuse(self, message: str, result: Any = None) -> Any:
        """Refuse a call (``message`` names the call and the argument): raise
        :class:`FmiRefusal`, or under PythonFMU's binary log it and return ``result``."""
        if self._refusals_raise:
            raise FmiRefusal(message)
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)
        return result

    def enter_initialization_mode(self) -> None:
        if self._started or self._init_mode:
            return self._refuse("fmi2EnterInitializationMode: the instance was initialised already (a second "
                                "Initialization Mode would reset it; use fmi2Reset)")
        self._init_mode = True

    def exit_initialization_mode(self) -> None:
        if not self._init_mode:
            return self._refuse("fmi2ExitInitializationMode: the instance is not in Initialization Mode")
        self._init_mode = False
        self._checked_step = None
        try:
            for var in self.PARAMETERS:
                value = self._real[self._by_name[var.name]] if var.type == "Real" else None
                if value is not None and not math.isfinite(value):
                    raise ValueError(f"parameter {var.name} = {number_text(value)}: must be finite")
            self.configure(self.parameters())
            inputs = self._input_array()
            problem = self._check_inputs(inputs.tolist())
            if problem:
                raise ValueError(problem)
            self._real[self._out] = self._output_list(self.start(inputs))
            self._started = True
        except Exception as exc:  # noqa: BLE001 - nothing may escape an FMI call unannounced
            if self._refusals_raise:
                self._init_mode = True  # still in Initialization Mode: the host may correct and retry
                raise FmiRefusal(f"fmi2ExitInitializationMode refused: {exc}") from None
            self.fail(f"fmi2ExitInitializationMode refused: {exc}")

    def terminate(self) -> None:
        self._terminated = True
        self._checked_step = None

    def step_refusal(self, h: float) -> str | None:
        """Why a step of ``h`` (positive, finite) is refused, or None (a hook for subclasses)."""
        return None

    def _step_refusal(self, current_time: float, step_size: float) -> str | None:
        if not self._started:
            return "the instance is not initialised (fmi2ExitInitializationMode first)"
        if self._terminated:
            return "the instance was terminated"
        if not (math.isfinite(current_time) and math.isfinite(step_size)):
            return "the time and the step size must be finite"
        if step_size <= 0.0:
            return "the step size must be positive"
        return self.step_refusal(step_size)

    def do_step(self, current_time: float, step_size: float) -> bool:
        return self.fmi_step(current_time, step_size, None) is not False

    def fmi_step(self, current_time: float, step_size: float, inputs: list[float] | None) -> list[float] | bool:
        """``set_real`` of every input (``inputs``, one float per input; None: as they are),
        then the step (what :meth:`do_step` does): the outputs at t + h, or False where the
        step is refused or fails (logged, or raised as a refusal)."""
        if inputs is None:
            values = self._real[self._in]
        else:
            self._real[self._in] = values = inputs
        # The checks of the instance's state and of the step size are made once per state
        # and step size: every change of state (initialisation, failure, termination, a
        # restored FMU state) forgets the checked step size. The time is checked every call.
        if step_size != self._checked_step or not math.isfinite(current_time):
            if self._failed is not None:
                self.log(f"{self.instance_name}: refusing to step after an earlier error: {self._failed}",
                         Fmi2Status.error)
                return False
            problem = self._step_refusal(current_time, step_size)
            if problem:
                return self._refuse(f"fmi2DoStep(t = {current_time!r} s, h = {step_size!r} s): {problem}", False)
            if step_size != self._last_step:
                self._last_step, self._nominal = step_size, nominal_step(0.0, step_size)[0]
            self._checked_step = step_size
        try:
            try:
                finite = math.isfinite(sum(values))  # the cheap test first (see _check_inputs)
            except TypeError:
                finite = False
            if not finite:
                problem = self._check_inputs(values)
                if problem:
                    self.fail(f"t = {current_time:.6g} s: {problem}")
                    return False
            h = self._nominal
            t_next = current_time + step_size  # snap_time, written out (once per step of every FMU)
            n = round(t_next / h)
            if abs(n * h - t_next) <= GRID_TOLERANCE * h:
                t_next = n * h
            outputs = self.step(t_next, h, values if self.FLOAT_INPUTS else np.array(values))
        except Exception as exc:  # noqa: BLE001 - nothing may escape an FMI call
            return self.fmi_step_failed(current_time, exc)
        return self.fmi_outputs(current_time, outputs)

    def fmi_outputs(self, current_time: float, outputs: Any) -> list[float] | bool:
        """The end of a step of ``current_time`` whose hook returned ``outputs``: the
        outputs as a list of floats, kept as the output values, or False where they are
        refused (the wrong number, a value that is not finite: the step fails)."""
        try:
            if type(outputs) is not list or len(outputs) != self._n_out:
                outputs = self._output_list(outputs)
            if not math.isfinite(sum(outputs)):  # one test of the sum; a sum that overflows looks at each
                bad = next((k for k, v in enumerate(outputs) if not math.isfinite(v)), None)
                if bad is not None:
                    raise ValueError(f"output {self.OUTPUTS[bad].name} became {number_text(outputs[bad])}")
            self._real[self._out] = outputs
            return outputs
        except Exception as exc:  # noqa: BLE001 - nothing may escape an FMI call
            return self.fmi_step_failed(current_time, exc)

    def fmi_step_failed(self, current_time: float, exc: Exception) -> bool:
        """A step of ``current_time`` failed with ``exc``: logged, every later step refused; False."""
        self.fail(f"t = {current_time:.6g} s: {exc}")
        return False

    def fmi_hook(self, step_size: float) -> tuple[Callable, float, float, list[float]] | None:
        """What the project's FMI binary may do itself for the next steps of ``step_size``
        (s), after a step of that size passed its checks: None (every step calls
        :meth:`fmi_step`), or ``(hook, h, tolerance, real)``: the ``step`` hook, the
        nominal step h (s), the grid tolerance (s) and the list of Real values.

        For a step of ``step_size`` whose inputs are all finite, the binary may then do
        what :meth:`fmi_step` does without entering it: store the inputs into ``real``,
        snap the end time to the grid of h (within the tolerance), call the hook, and
        where it returns a list of finite floats (one per output) store them into
        ``real``; any other result goes to :meth:`fmi_outputs`, an ``Exception`` to
        :meth:`fmi_step_failed`. Any call that may change the instance (every FMI call
        but fmi2DoStep and fmi2GetXXX) forgets what this returned. So a ``step`` hook
        reports a failure only by raising (it never calls :meth:`fail` itself), and
        only the FMI calls change what is returned here."""
        if step_size != self._checked_step or not self.FLOAT_INPUTS:
            return None
        return self.step, self._nominal, GRID_TOLERANCE * self._nominal, self._real

    # ------------------------------------------------------------------ values
    def _vr_refusal(self, call: str, vrs: Sequence[int], kind: str, setting: bool) -> str | None:
        """Why a list of value references is refused for ``call``, or None."""
        n = len(self._decl)
        for vr in vrs:
            if isinstance(vr, bool) or not isinstance(vr, (int, np.integer)) or not 0 <= vr < n:
                return f"{call}: value reference {vr!r} is not a variable of {type(self).__name__} (0..{n - 1})"
            var = self._decl[vr]
            if var.type != kind:
                return f"{call}: value reference {vr} ({var.name}) is {_a(var.type)}, not {_a(kind)}"
            if setting and var.causality == "output":
                return f"{call}: value reference {vr} ({var.name}) is an output; it cannot be set"
            if setting and var.causality == "parameter" and self._started:
                return (f"{call}: value reference {vr} ({var.name}) is a fixed parameter; it can only be set "
                        "before fmi2ExitInitializationMode")
        return None

    def _where(self, call: str, vrs: Sequence[int], cache: dict, setting: bool) -> slice | tuple[int, ...] | None:
        """The index of checked Real value references: a slice for a contiguous run, else a
        tuple of ints; cached by the tuple of the references (hosts ask for the same lists
        every step); None after a logged refusal."""
        key = vrs if type(vrs) is tuple else tuple(vrs)
        where = cache.get(key)
        if where is None:
            problem = self._vr_refusal(call, key, "Real", setting)
            if problem:
                return self._refuse(problem)
            first = int(key[0]) if key else 0
            contiguous = key == tuple(range(first, first + len(key)))
            where = slice(first, first + len(key)) if contiguous else tuple(int(vr) for vr in key)
            cache[key] = where
        return where

    def get_real(self, vrs: Sequence[int]) -> list[float]:
        if vrs is self._get_last[0]:  # the same tuple as the last call: checked then
            where = self._get_last[1]
        else:
            where = self._where("fmi2GetReal", vrs, self._index, False)
            if where is None:
                return [0.0] * len(vrs)  # refused and logged (PythonFMU's binary)
            if type(vrs) is tuple:
                self._get_last = (vrs, where)
        if self._init_mode:
            try:
                self._real[self._out] = self._output_list(self.initial_outputs(self._input_array()))
            except Exception as exc:  # noqa: BLE001
                self.log(f"{self.instance_name}: initial outputs not available yet: {exc}",
                         Fmi2Status.warning)
        real = self._real
        if type(where) is slice:
            return real[where]
        return [real[vr] for vr in where]

    def set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        last = self._set_last[self._started]
        if vrs is last[0]:  # the same tuple as the last call in this state: checked then
            where = last[1]
        else:
            where = self._where("fmi2SetReal", vrs, self._set_index[self._started], True)
            if where is None:
                return None
            if type(vrs) is tuple:
                self._set_last[self._started] = (vrs, where)
        if len(values) != len(vrs):
            return self._refuse(f"fmi2SetReal: {len(values)} values for {len(vrs)} value references")
        real = self._real
        if type(where) is slice:
            real[where] = values  # the lengths are equal: the list keeps its size
        else:
            for vr, value in zip(where, values):
                real[vr] = value
        return None

    def _get_other(self, call: str, vrs: list[int], kind: str) -> list[Any]:
        problem = self._vr_refusal(call, vrs, kind, False)
        if problem:
            return self._refuse(problem, [_PYTHON_TYPE[kind]()] * len(vrs))
        return [_PYTHON_TYPE[kind](self._other[vr]) for vr in vrs]

    def _set_other(self, call: str, vrs: list[int], values: list[Any], kind: str) -> None:
        problem = self._vr_refusal(call, vrs, kind, True)
        if problem is None and len(values) != len(vrs):
            problem = f"{call}: {len(values)} values for {len(vrs)} value references"
        if problem is None:
            python_type = _PYTHON_TYPE[kind]
            bad = [(vr, v) for vr, v in zip(vrs, values)
                   if not isinstance(v, python_type) or (python_type is int and isinstance(v, bool))]
            if bad:
                problem = f"{call}: value {bad[0][1]!r} of value reference {bad[0][0]} is not {_a(kind)}"
        if problem:
            return self._refuse(problem)
        for vr, value in zip(vrs, values):
            self._other[vr] = value
        return None

    def get_integer(self, vrs):
        return self._get_other("fmi2GetInteger", vrs, "Integer")

    def get_boolean(self, vrs):
        return self._get_other("fmi2GetBoolean", vrs, "Boolean")

    def get_string(self, vrs):
        return self._get_other("fmi2GetString", vrs, "String")

    def set_integer(self, vrs, values):
        self._set_other("fmi2SetInteger", vrs, values, "Integer")

    def set_boolean(self, vrs, values):
        self._set_other("fmi2SetBoolean", vrs, values, "Boolean")

    def set_string(self, vrs, values):
        self._set_other("fmi2SetString", vrs, values, "String")

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict[str, Any]:
        try:
            return {"real": [float(v) for v in self._real],
                    "other": {str(k): v for k, v in self._other.items()},
                    "started": self._started, "failed": self._failed, "init_mode": self._init_mode,
                    "internal": self.get_state() if self._started else {}}
        except Exception as exc:  # noqa: BLE001
            return self._refuse(f"fmi2GetFMUstate: the state cannot be saved: {exc}", {})

    def _state_refusal(self, state: Any) -> str | None:
        """Why ``state`` is not an FMU state of this FMU (shape and types), or None."""
        if not isinstance(state, dict):
            return f"the state is a {type(state).__name__}, not a state of {type(self).__name__}"
        if "corrupted" in state:
            return f"the serialized state is corrupted: {state['corrupted']}"
        missing = {"real", "other", "started", "failed", "internal"} - set(state)
        if missing:
            return f"the state lacks {', '.join(sorted(missing))}"
        real = state["real"]
        if (not isinstance(real, list) or len(real) != len(self._decl)
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in real)):
            return f"state entry 'real' is not a list of {len(self._decl)} numbers"
        other = state["other"]
        if not isinstance(other, dict) or set(other) != {str(vr) for vr in self._other}:
            return f"state entry 'other' does not hold the variables {sorted(self._other)}"
        for vr in self._other:
            kind = _PYTHON_TYPE[self._decl[vr].type]
            value = other[str(vr)]
            if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
                return f"state entry 'other' has {value!r} for {self._decl[vr].name} ({self._decl[vr].type})"
        if (not isinstance(state["started"], bool) or not isinstance(state["failed"], (str, type(None)))
                or not isinstance(state.get("init_mode", False), bool)):
            return "state entries 'started', 'init_mode' and 'failed' must be bools and a message or null"
        if not isinstance(state["internal"], dict):
            return "state entry 'internal' is not a table"
        return None

    def _apply_state(self, state: dict[str, Any]) -> None:
        self._real[:] = [float(v) for v in state["real"]]
        self._checked_step = None
        self._other = {int(k): v for k, v in state["other"].items()}
        self._started = state["started"]
        self._failed = state["failed"]
        self._init_mode = state.get("init_mode", False)
        self._terminated = False  # a restored state is one that can go on
        if self._started:
            self.configure(self.parameters())
            self.set_state(state["internal"])

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        problem = self._state_refusal(state)
        if problem:
            return self._refuse(f"fmi2SetFMUstate: {problem}")
        saved = self._get_fmu_state(), self._terminated
        try:
            self._apply_state(state)
        except Exception as exc:  # noqa: BLE001 - the instance goes back to where it was
            self._apply_state(saved[0])
            self._terminated = saved[1]
            return self._refuse(f"fmi2SetFMUstate: the state cannot be restored: {exc}")
        return None

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        """The state from its bytes; corrupted bytes are refused (under PythonFMU's binary they
        become a state that fmi2SetFMUstate refuses)."""
        try:
            return json.loads(bytes(state).decode("utf-8"))
        except (TypeError, ValueError) as exc:
            message = f"fmi2DeSerializeFMUstate: the bytes are not a serialized state: {exc}"
            if REFUSALS_RAISE:
                raise FmiRefusal(message) from None
            return {"corrupted": message}
