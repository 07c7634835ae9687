"""What every FMU of the project shares: variable declarations with units, storage,
error handling, FMU state and a conformant modelDescription (SPEC 2).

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
    advance over one communication step; returns the outputs at ``t_next``;
and ``get_state``/``set_state`` for everything that is not a variable.

Timing: an output read after ``doStep(t, h)`` is the value at ``t + h``. Outputs are
computed in ``do_step`` only, so they do not depend directly on the inputs during
stepping (``<Outputs>`` lists no dependencies); in Initialization Mode they are
calculated from the parameters and inputs (``<InitialUnknowns>``).

Errors: a Python exception never leaves an FMI call. A bad parameter is logged with
status error at the end of Initialization Mode (PythonFMU cannot return an error
status from an initialization call) and every later ``doStep`` returns discard; a
non-finite input or a failing step is logged with status error and ``doStep`` returns
discard. The message always names the variable and the value.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from operator import attrgetter
from pathlib import Path
from typing import Any, ClassVar, Sequence
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

# Load every module of the physics package now: FMUs of one build share this copy, and
# the folder it came from (the first FMU's extracted resources) may be removed later.
from models import (actuators, control, current, dynamics, errors, guidance,  # noqa: F401
                    integrator, kinematics, parameters, plant, roll, trajectory)
from models.errors import number_text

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
    description: ClassVar[str] = ""
    author = "auv-cosim"
    license = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._decl = self.PARAMETERS + self.INPUTS + self.OUTPUTS
        self._by_name = {v.name: i for i, v in enumerate(self._decl)}
        self._real = np.zeros(len(self._decl))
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
        self._init_mode = False
        self._started = False
        self._failed: str | None = None
        self._last_step, self._nominal = None, None
        self._index: dict[tuple[int, ...], np.ndarray | slice] = {}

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
        self.log(f"{self.instance_name}: {message}", Fmi2Status.error)

    def _check_inputs(self, inputs: np.ndarray) -> str | None:
        if math.isfinite(float(inputs.sum())) if inputs.size else True:
            return None  # the sum of finite numbers this size is finite: the cheap test first
        bad = np.flatnonzero(~np.isfinite(inputs))
        if bad.size:
            var = self.INPUTS[int(bad[0])]
            return f"input {var.name} = {number_text(inputs[bad[0]])} [{var.unit}] is not finite"
        return None

    # ------------------------------------------------------------------ FMI
    def enter_initialization_mode(self) -> None:
        self._init_mode = True

    def exit_initialization_mode(self) -> None:
        self._init_mode = False
        try:
            for var in self.PARAMETERS:
                value = self._real[self._by_name[var.name]] if var.type == "Real" else None
                if value is not None and not math.isfinite(value):
                    raise ValueError(f"parameter {var.name} = {number_text(value)}: must be finite")
            self.configure(self.parameters())
            inputs = self._real[self._in].copy()
            problem = self._check_inputs(inputs)
            if problem:
                raise ValueError(problem)
            self._real[self._out] = self.start(inputs)
            self._started = True
        except Exception as exc:  # noqa: BLE001 - nothing may escape an FMI call
            self.fail(f"initialization refused: {exc}")

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._failed is not None:
            self.log(f"{self.instance_name}: refusing to step after an earlier error: {self._failed}",
                     Fmi2Status.error)
            return False
        try:
            if not self._started:
                raise RuntimeError("doStep called before exitInitializationMode")
            inputs = self._real[self._in].copy()
            problem = self._check_inputs(inputs)
            if problem:
                self.fail(f"t = {current_time:.6g} s: {problem}")
                return False
            if step_size != self._last_step:
                self._last_step, self._nominal = step_size, nominal_step(0.0, step_size)[0]
            h, t_next = self._nominal, snap_time(current_time + step_size, self._nominal)
            outputs = self.step(t_next, h, inputs)
            if not math.isfinite(float(outputs.sum())) and not np.all(np.isfinite(outputs)):
                bad = int(np.flatnonzero(~np.isfinite(outputs))[0])
                raise ValueError(f"output {self.OUTPUTS[bad].name} became {number_text(outputs[bad])}")
            self._real[self._out] = outputs
            return True
        except Exception as exc:  # noqa: BLE001 - nothing may escape an FMI call
            self.fail(f"t = {current_time:.6g} s: {exc}")
            return False

    def get_real(self, vrs: list[int]) -> list[float]:
        if self._init_mode:
            try:
                self._real[self._out] = self.initial_outputs(self._real[self._in].copy())
            except Exception as exc:  # noqa: BLE001
                self.log(f"{self.instance_name}: initial outputs not available yet: {exc}",
                         Fmi2Status.warning)
        return self._real[self._where(vrs)].tolist()

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._real[self._where(vrs)] = values

    def _where(self, vrs: list[int]) -> np.ndarray | slice:
        """An index for a list of value references, cached (hosts ask for the same lists every
        step); a contiguous run becomes a slice."""
        key = tuple(vrs)
        where = self._index.get(key)
        if where is None:
            contiguous = key and key == tuple(range(key[0], key[0] + len(key)))
            where = slice(key[0], key[0] + len(key)) if contiguous else np.array(key, dtype=int)
            self._index[key] = where
        return where

    def _get_other(self, vrs: list[int], kind: type) -> list[Any]:
        return [kind(self._other[vr]) for vr in vrs]

    def _set_other(self, vrs: list[int], values: list[Any], kind: type) -> None:
        for vr, value in zip(vrs, values):
            self._other[vr] = kind(value)

    def get_integer(self, vrs):
        return self._get_other(vrs, int)

    def get_boolean(self, vrs):
        return self._get_other(vrs, bool)

    def get_string(self, vrs):
        return self._get_other(vrs, str)

    def set_integer(self, vrs, values):
        self._set_other(vrs, values, int)

    def set_boolean(self, vrs, values):
        self._set_other(vrs, values, bool)

    def set_string(self, vrs, values):
        self._set_other(vrs, values, str)

    def _get_fmu_state(self) -> dict[str, Any]:
        try:
            return {"real": self._real.tolist(),
                    "other": {str(k): v for k, v in self._other.items()},
                    "started": self._started, "failed": self._failed,
                    "internal": self.get_state() if self._started else {}}
        except Exception as exc:  # noqa: BLE001
            self.log(f"{self.instance_name}: cannot save the FMU state: {exc}", Fmi2Status.error)
            return {}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        try:
            self._real[:] = state["real"]
            self._other = {int(k): v for k, v in state["other"].items()}
            self._started = state["started"]
            self._failed = state["failed"]
            if self._started:
                self.configure(self.parameters())
                self.set_state(state["internal"])
        except Exception as exc:  # noqa: BLE001
            self.fail(f"cannot restore the FMU state: {exc}")

    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        return json.dumps(state).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> dict[str, Any]:
        return json.loads(state.decode("utf-8"))
