"""Scenario files (TOML): which vehicle, controller, trajectory, current, disturbances,
initial errors, duration, seed and parameter overrides (design §7).

Keys ending in ``_deg`` are in degrees (the file says so); everything else is SI. A
parameter override is the FMU parameter's name and either a value in SI units or a
table ``{ value = ..., unit = "deg" }`` (``deg``, ``deg/s`` or the SI unit itself).

Every problem in a file (unknown key, wrong type, out-of-range value) is refused with a
:class:`ScenarioError` naming the file, the key and the value.
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from auv_cosim.fmus.support import parameter_set_values as fmu_set_values
from auv_cosim.models.control import CONTROLLERS
from auv_cosim.models.errors import AuvCosimError, ParameterError, number_text
from auv_cosim.models.guidance import GUIDANCE_MODES, PATH_SPEED_MAX
from auv_cosim.models.parameters import load_vehicle
from auv_cosim.models.trajectory import TRAJECTORIES

from ..engine.system import SystemDescription, standard_system
from . import bounds
from .files import InputFileError, read_toml_file

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
_DEG = math.pi / 180.0
_UNIT_FACTORS = {"deg": _DEG, "deg/s": _DEG, "deg/s2": _DEG, "rad": 1.0, "rad/s": 1.0, "rad/s2": 1.0,
                 "m": 1.0, "m/s": 1.0, "m/s2": 1.0, "N": 1.0, "N.m": 1.0, "s": 1.0, "kg": 1.0, "1/s": 1.0,
                 "1/s2": 1.0, "-": 1.0}


class ScenarioError(AuvCosimError, ValueError):
    """A scenario file is missing, malformed or holds a bad value."""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario, in SI units."""

    name: str
    description: str
    vehicle: str
    controller: str
    trajectory: str
    duration: float | None                 #: s; None: the trajectory's
    seed: int
    initial_error: tuple[float, ...]       #: tracking error at t = 0, desired minus actual (eta tilde)
    initial_velocity: tuple[float, ...]    #: nu0 [u v w p q r]
    current: Mapping[str, float]           #: OceanCurrent parameters
    guidance: Mapping[str, Any]            #: Guidance FMU parameters
    vehicle_parameters: Mapping[str, Any]
    controller_parameters: Mapping[str, Mapping[str, Any]]
    source: str = ""
    notes: str = ""
    current_aware: bool = False            #: the controller measures the current (ideal sensor)
    drift: bool = False                    #: start moving with the water: nu0 relative to the current
    evaluate_from: float | None = None     #: s; start of the evaluation window (None: the cruise part)

    def __post_init__(self) -> None:
        for name in ("current", "guidance", "vehicle_parameters"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))
        object.__setattr__(self, "controller_parameters", MappingProxyType(
            {k: MappingProxyType(dict(v)) for k, v in self.controller_parameters.items()}))

    def __reduce__(self):  # read-only mappings do not pickle; send plain dicts (Dask workers)
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for name in ("current", "guidance", "vehicle_parameters"):
            fields[name] = dict(fields[name])
        fields["controller_parameters"] = {k: dict(v) for k, v in fields["controller_parameters"].items()}
        return (_rebuild_scenario, (fields,))

    @property
    def path_following(self) -> bool:
        """Whether the guidance follows the path at a speed of its own (``mode = "path"``)."""
        return self.guidance.get("mode") == "path"

    def path_speed(self) -> float:
        """The ground speed along the path (m/s): the speed law's in path following, the
        trajectory's cruise speed otherwise."""
        from auv_cosim.models.guidance import PATH_SPEED_DEFAULT
        from auv_cosim.models.trajectory import get_trajectory
        if self.path_following:
            return float(self.guidance.get("speed", PATH_SPEED_DEFAULT))
        return get_trajectory(self.trajectory).speed.U_max

    def with_parameters(self, controller_parameters: Mapping[str, Any] | None = None,
                        vehicle_parameters: Mapping[str, Any] | None = None, **fields: Any) -> "Scenario":
        """A copy with overrides added to the current controller's or the vehicle's parameters,
        and other fields replaced (e.g. ``seed``, ``current``)."""
        cp = {k: dict(v) for k, v in self.controller_parameters.items()}
        cp.setdefault(self.controller, {}).update(controller_parameters or {})
        vp = {**self.vehicle_parameters, **(vehicle_parameters or {})}
        return dataclasses.replace(self, controller_parameters=cp, vehicle_parameters=vp, **fields)

    def with_controller(self, controller: str) -> "Scenario":
        """The same scenario with another controller (its overrides, if any, apply)."""
        check_controller(controller, f"controller {controller!r}")
        return dataclasses.replace(self, controller=controller)

    def with_current(self, **values: float) -> "Scenario":
        """A copy with the given OceanCurrent parameters replaced and the others kept.

        The names are the OceanCurrent FMU's, in SI units: ``V_c`` (m/s), ``alpha`` and
        ``beta`` (rad: the angle of attack and the side-slip angle of the current, eq. 31),
        ``sigma_V`` (m/s), ``sigma_alpha``, ``sigma_beta`` (rad), ``time_constant`` (s),
        ``force_amplitude`` (N), ``moment_amplitude`` (N m), ``ramp_time`` (s). The ranges
        of a scenario file's ``[current]`` table apply; a value outside them, or an unknown
        name, raises `ScenarioError`.
        """
        current = dict(self.current)
        allowed = {target: key for key, (target, _) in _CURRENT.items()}
        for name, value in values.items():
            if name not in allowed:
                raise ScenarioError(f"{self.name}: current.{name}: unknown key (allowed: {', '.join(allowed)})")
            key = allowed[name]
            current[name] = _number(self.name, "current", name, value, **_si_limits(bounds.CURRENT[key],
                                                                                    _CURRENT[key][1]))
        return dataclasses.replace(self, current=current)

    def with_guidance(self, *, lateral: Mapping[str, Any] | None = None, vertical: Mapping[str, Any] | None = None,
                      **values: Any) -> "Scenario":
        """A copy with Guidance FMU parameters replaced, as a scenario file's ``[guidance]``
        table sets them, in SI units: the plane keys ``law`` (none, los, ilos, alos),
        ``lookahead`` (m), ``sigma`` (ILOS gain, m/s), ``gamma`` (ALOS gain, rad/(m s)),
        ``max_estimate`` and ``max_correction`` (rad) set both planes, and ``lateral`` and
        ``vertical`` (mappings of the same keys) one plane; ``filter_omega`` (rad/s),
        ``filter_zeta`` (-), ``rate_max`` (rad/s), ``accel_max`` (rad/s2),
        ``feedforward_min_speed`` (m/s) and ``current_feedforward`` (bool) set the
        reference filter and the feedforward. The file's ranges apply
        (`ScenarioError` otherwise)."""
        plane_keys = {key.removesuffix("_deg"): key for key in _GUIDANCE_PLANE}
        filter_keys = {key.removesuffix("_deg"): key for key in _GUIDANCE_FILTER}
        guidance = dict(self.guidance)
        for name, value in values.items():
            if name in filter_keys:
                key = filter_keys[name]
                target, factor = _GUIDANCE_FILTER[key]
                guidance[target] = _number(self.name, "guidance", name, value, positive=True,
                                           maximum=bounds.GUIDANCE_MAX[key] * factor)
            elif name == "current_feedforward":
                if not isinstance(value, bool):
                    raise ScenarioError(f"{self.name}: guidance.current_feedforward = {bounds.show(value)}: "
                                        "must be true or false")
                guidance[name] = value
            elif name not in plane_keys and name != "law":
                raise ScenarioError(f"{self.name}: guidance.{name}: unknown key (allowed: "
                                    f"{', '.join(['law', *plane_keys, *filter_keys, 'current_feedforward'])}, "
                                    "lateral, vertical)")
        common = {k: v for k, v in values.items() if k == "law" or k in plane_keys}
        for plane, own in zip(_PLANES, (lateral or {}, vertical or {})):
            for name, value in {**common, **own}.items():
                section = "guidance" if name in common and name not in own else f"guidance.{plane}"
                guidance[f"{plane}.{name}"] = _plane_value(self.name, section, name, value, plane_keys)
        return dataclasses.replace(self, guidance=guidance)

    def with_gains(self, values: Mapping[str, Any], *, controller: str | None = None) -> "Scenario":
        """A copy with controller FMU parameters set (``{"K_P.x": 10.0}``, SI units, or
        ``{"value": 20, "unit": "deg"}`` as in a scenario file) for ``controller`` (default:
        the scenario's); the values are checked as a file's ``[controller_parameters]``."""
        controller = self.controller if controller is None else check_controller(controller,
                                                                                   f"controller {controller!r}")
        section = f"controller_parameters.{controller}"
        checked = {k: _override(self.name, section, str(k), v) for k, v in values.items()}
        cp = {k: dict(v) for k, v in self.controller_parameters.items()}
        cp.setdefault(controller, {}).update(checked)
        return dataclasses.replace(self, controller_parameters=cp)

    def system(self, step_size: float = 0.01) -> SystemDescription:
        """The co-simulation system of this scenario.

        The Reference and the Guidance get the scenario's trajectory (the Guidance follows its
        path in path following, also where ``-p guidance.mode=path`` turns that mode on).

        The Vehicle and controller FMUs' actuator, buoyancy and C_A parameters start at the
        flat-fish values; for another parameter set they are set to that set's values
        (`parameter_set_values`), and the scenario's overrides come on top.
        """
        plant_set, model_set = parameter_set_values(self.vehicle)
        vehicle = {"vehicle": self.vehicle, **plant_set,
                   **{f"eta0.{c}": v for c, v in zip(("x", "y", "z", "phi", "theta", "psi"),
                                                     self.initial_pose())},
                   **{f"nu0.{c}": v for c, v in zip("uvwpqr", self.initial_nu())},
                   **self.vehicle_parameters}
        controller = {"model.vehicle": self.vehicle, **model_set,
                      **({"current_aware": True} if self.current_aware else {}),
                      **self.controller_parameters.get(self.controller, {})}
        return standard_system(self.controller, vehicle=vehicle, current={**self.current, "seed": self.seed},
                               reference={"trajectory": self.trajectory},
                               guidance={"trajectory": self.trajectory, **self.guidance},
                               controller_parameters=controller, step_size=step_size)

    def initial_nu(self) -> tuple[float, ...]:
        """nu0: the initial velocity; with ``drift`` the given linear velocity is relative to
        the water and the current at t = 0 is added (rotated into the body frame), so that a
        vehicle given no velocity starts drifting with the water."""
        if not self.drift:
            return tuple(self.initial_velocity)
        from auv_cosim.models.current import CurrentParameters
        from auv_cosim.models.kinematics import Rzyx
        p = CurrentParameters(**self.current)
        v_c = p.mean_velocity * (0.0 if p.ramp_time > 0.0 else 1.0)
        eta0 = self.initial_pose()
        nu_c = Rzyx(eta0[3], eta0[4], eta0[5]).T @ v_c
        return tuple(float(a + b) for a, b in zip(self.initial_velocity, (*nu_c, 0.0, 0.0, 0.0)))

    def initial_pose(self) -> tuple[float, ...]:
        """eta0: the desired pose at t = 0 (path point, level, path tangent) minus the
        initial tracking error, eta(0) = eta_d(0) - eta_tilde(0) (the paper's error sign)."""
        from auv_cosim.models.trajectory import get_trajectory, reference
        r = reference(get_trajectory(self.trajectory), 0.0)
        desired = (r.path[0], r.path[1], r.path[2], 0.0, r.eta_d[1], r.eta_d[2])
        return tuple(float(a - b) for a, b in zip(desired, self.initial_error))

    def steps(self, step_size: float = 0.01) -> int:
        from auv_cosim.models.trajectory import get_trajectory
        duration = self.duration if self.duration is not None else get_trajectory(self.trajectory).speed.duration
        return round(duration / step_size)


def _rebuild_scenario(fields: dict) -> "Scenario":
    return Scenario(**fields)


def check_controller(name: str, where: str) -> str:
    if name not in CONTROLLERS:
        raise ScenarioError(f"{where}: unknown controller (known: {', '.join(CONTROLLERS)})")
    return name


# --------------------------------------------------------------------------- validation

def _where(origin: str, section: str, key: str) -> str:
    return f"{origin}: {section}.{key}" if section else f"{origin}: {key}"


def _number(origin, section, key, value, *, minimum=None, positive=False, maximum=None) -> float:
    where = _where(origin, section, key)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where} = {bounds.show(value)}: must be a number")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(f"{where} = {number_text(value)}: must be finite")
    if positive and not value > 0:
        raise ScenarioError(f"{where} = {number_text(value)}: must be positive")
    if minimum is not None and value < minimum:
        raise ScenarioError(f"{where} = {number_text(value)}: must be at least {number_text(minimum)}")
    if maximum is not None and value > maximum:
        raise ScenarioError(f"{where} = {number_text(value)}: must be at most {number_text(maximum)}")
    return value


def _string(origin, section, key, value) -> str:
    if not isinstance(value, str):
        raise ScenarioError(f"{_where(origin, section, key)} = {bounds.show(value)}: must be a string")
    return value


def _table(origin: str, doc: Mapping[str, Any], section: str, allowed: set[str]) -> Mapping[str, Any]:
    table = doc.get(section, {})
    if not isinstance(table, dict):
        raise ScenarioError(f"{origin}: [{section}] must be a table")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ScenarioError(f"{_where(origin, section, unknown[0])}: unknown key "
                            f"(allowed: {', '.join(sorted(allowed))})")
    return table


def _override(origin: str, section: str, key: str, value: Any) -> Any:
    where = _where(origin, section, key)
    if isinstance(value, dict):
        if set(value) != {"value", "unit"}:
            dotted = ".".join([key, *_first_path(value)])
            raise ScenarioError(f"{where}: a table must be {{ value = ..., unit = ... }}; for the FMU parameter "
                                f"{dotted!r} quote the name: \"{dotted}\" = ...")
        unit = value["unit"]
        if not isinstance(unit, str) or unit not in _UNIT_FACTORS:
            raise ScenarioError(f"{where}: unit {bounds.show(unit)} not understood (known: {', '.join(_UNIT_FACTORS)})")
        return _number(origin, section, key, value["value"], **bounds.PARAMETER) * _UNIT_FACTORS[unit]
    if isinstance(value, str):
        if len(value) > bounds.MAX_STRING_PARAMETER_CHARS or "\0" in value:
            raise ScenarioError(f"{where} = {bounds.show(value)}: must be at most "
                                f"{bounds.MAX_STRING_PARAMETER_CHARS} characters, without NUL")
        return value
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        _number(origin, section, key, value, **bounds.PARAMETER)
        return value
    return _number(origin, section, key, value, **bounds.PARAMETER)


def _si_limits(limits: Mapping[str, Any], factor: float) -> dict[str, Any]:
    """The range of a scenario file's key (in the file's unit) in SI units (``factor``: SI per file unit)."""
    return {k: v * factor if k in ("minimum", "maximum") else v for k, v in limits.items()}


def _plane_value(origin: str, section: str, name: str, value: Any, plane_keys: Mapping[str, str]) -> Any:
    """One Guidance plane parameter given in SI units (:meth:`Scenario.with_guidance`), checked
    as the file's key."""
    from auv_cosim.models.guidance import GUIDANCE_LAWS
    if name == "law":
        if value not in GUIDANCE_LAWS:
            raise ScenarioError(f"{_where(origin, section, 'law')} = {bounds.show(value)}: unknown "
                                f"(known: {', '.join(GUIDANCE_LAWS)})")
        return value
    if name not in plane_keys:
        raise ScenarioError(f"{_where(origin, section, name)}: unknown key (allowed: law, {', '.join(plane_keys)})")
    key = plane_keys[name]
    target, factor = _GUIDANCE_PLANE[key]
    return _number(origin, section, target, value, positive=key not in ("sigma", "gamma"), minimum=0.0,
                   maximum=bounds.GUIDANCE_MAX[key] * factor)


def _first_path(table: Mapping[str, Any]) -> list[str]:
    """The keys down to the first non-table value (TOML reads ``nu0.q = 1`` as {"nu0": {"q": 1}})."""
    if not table:
        return []
    key, value = next(iter(table.items()))
    return [key, *(_first_path(value) if isinstance(value, dict) else [])]


def parameter_set_values(vehicle: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """FMU parameters (Vehicle, controller) that carry the parameter set's own actuator
    limits, buoyancy and C_A switch, where they differ from the FMUs' start values (the
    flat-fish set's)."""
    p = load_vehicle(vehicle)
    return fmu_set_values(p, "plant"), fmu_set_values(p, "model")


_TOP = {"scenario", "initial", "current", "guidance", "evaluation", "vehicle_parameters",
        "controller_parameters"}
_SCENARIO_KEYS = {"name", "description", "vehicle", "controller", "trajectory", "duration", "seed", "source",
                  "notes", "current_aware"}
_INITIAL = {"x": 0, "y": 1, "z": 2, "phi_deg": 3, "theta_deg": 4, "psi_deg": 5}
_VELOCITY = {"u": 0, "v": 1, "w": 2}
_CURRENT = {"V_c": ("V_c", 1.0), "alpha_deg": ("alpha", _DEG), "beta_deg": ("beta", _DEG),
            "sigma_V": ("sigma_V", 1.0), "sigma_alpha_deg": ("sigma_alpha", _DEG),
            "sigma_beta_deg": ("sigma_beta", _DEG), "time_constant": ("time_constant", 1.0),
            "force_amplitude": ("force_amplitude", 1.0), "moment_amplitude": ("moment_amplitude", 1.0),
            "ramp_time": ("ramp_time", 1.0)}
#: [guidance] keys of each plane (also in [guidance.lateral] / [guidance.vertical]): FMU name, factor.
_GUIDANCE_PLANE = {"lookahead": ("lookahead", 1.0), "sigma": ("sigma", 1.0), "gamma": ("gamma", 1.0),
                   "max_estimate_deg": ("max_estimate", _DEG), "max_correction_deg": ("max_correction", _DEG)}
_GUIDANCE_FILTER = {"filter_omega": ("filter.omega", 1.0), "filter_zeta": ("filter.zeta", 1.0),
                    "rate_max_deg": ("filter.rate_max", _DEG), "accel_max_deg": ("filter.accel_max", _DEG),
                    "feedforward_min_speed": ("feedforward_min_speed", 1.0)}
#: [guidance] keys of the speed law of path following (mode = "path"): FMU name, (minimum, maximum).
_GUIDANCE_SPEED = {"speed": ("speed", {"positive": True, "maximum": PATH_SPEED_MAX}),
                   "speed_start": ("speed_start", {"minimum": 0.0, "maximum": PATH_SPEED_MAX}),
                   "speed_ramp": ("speed_ramp", {"positive": True, "maximum": bounds.MAX_DURATION_S})}
_PLANES = ("lateral", "vertical")
_EVALUATION = {"from_s"}


def parse_scenario(doc: Mapping[str, Any], origin: str = "<scenario>") -> Scenario:
    """Validate a parsed scenario document."""
    unknown = sorted(set(doc) - _TOP)
    if unknown:
        raise ScenarioError(f"{origin}: [{unknown[0]}]: unknown section (allowed: {', '.join(sorted(_TOP))})")
    s = _table(origin, doc, "scenario", _SCENARIO_KEYS)
    name = _string(origin, "scenario", "name", s.get("name", bounds.safe_name(Path(origin).stem)))
    if not bounds.is_safe_name(name):  # it names the results folder
        raise ScenarioError(f"{origin}: scenario.name = {bounds.show(name)}: must be {bounds.NAME_RULE}")
    vehicle = _string(origin, "scenario", "vehicle", s.get("vehicle", "flatfish"))
    try:
        load_vehicle(vehicle)  # a shipped name or a parameter file; refused naming the known names
    except ParameterError as exc:
        raise ScenarioError(f"{origin}: scenario.vehicle = {vehicle!r}: {exc}") from None
    controller = check_controller(_string(origin, "scenario", "controller", s.get("controller", "mbc")),
                                  f"{origin}: scenario.controller = {s.get('controller')!r}")
    trajectory = _string(origin, "scenario", "trajectory", s.get("trajectory", "fig4"))
    if trajectory not in TRAJECTORIES:
        raise ScenarioError(f"{origin}: scenario.trajectory = {trajectory!r}: unknown "
                            f"(known: {', '.join(TRAJECTORIES)})")
    duration = None
    if "duration" in s:
        duration = _number(origin, "scenario", "duration", s["duration"], **bounds.DURATION)
        problem = bounds.duration_problem(duration)
        if problem:
            raise ScenarioError(f"{origin}: scenario.duration = {number_text(duration)}: {problem}")
    seed = s.get("seed", 0)
    problem = bounds.seed_problem(seed)
    if problem:
        raise ScenarioError(f"{origin}: scenario.seed = {bounds.show(seed)}: {problem}")

    # [initial]: the tracking errors at t = 0, desired minus actual, and the initial speed
    init = _table(origin, doc, "initial", set(_INITIAL) | set(_VELOCITY) | {"drift"})
    init_drift = init.get("drift", False)
    if not isinstance(init_drift, bool):
        raise ScenarioError(f"{origin}: initial.drift = {init_drift!r}: must be true or false")
    offset = [0.0] * 6
    for key, i in _INITIAL.items():
        if key in init:
            offset[i] = _number(origin, "initial", key, init[key], **bounds.INITIAL[key]) * (
                _DEG if key.endswith("_deg") else 1.0)
    velocity = [0.0] * 6
    for key, i in _VELOCITY.items():
        if key in init:
            velocity[i] = _number(origin, "initial", key, init[key], **bounds.INITIAL[key])
    if abs(offset[4]) >= math.radians(89.0):
        raise ScenarioError(f"{origin}: initial.theta_deg = {number_text(math.degrees(offset[4]))}: "
                            "must stay below 89 deg")

    cur = _table(origin, doc, "current", set(_CURRENT))
    current = {}
    for key, (target, factor) in _CURRENT.items():
        if key in cur:
            current[target] = _number(origin, "current", key, cur[key], **bounds.CURRENT[key]) * factor

    guidance = _guidance(origin, doc)
    ev = _table(origin, doc, "evaluation", _EVALUATION)
    evaluate_from = None
    if "from_s" in ev:
        evaluate_from = _number(origin, "evaluation", "from_s", ev["from_s"], minimum=0.0,
                                maximum=bounds.MAX_DURATION_S)
    current_aware = s.get("current_aware", False)
    if not isinstance(current_aware, bool):
        raise ScenarioError(f"{origin}: scenario.current_aware = {current_aware!r}: must be true or false")
    drift = init_drift

    vp = doc.get("vehicle_parameters", {})
    if not isinstance(vp, dict):
        raise ScenarioError(f"{origin}: [vehicle_parameters] must be a table")
    vehicle_parameters = {k: _override(origin, "vehicle_parameters", k, v) for k, v in vp.items()}
    cp = _table(origin, doc, "controller_parameters", set(CONTROLLERS))
    controller_parameters = {}
    for ctrl, table in cp.items():
        if not isinstance(table, dict):
            raise ScenarioError(f"{origin}: [controller_parameters.{ctrl}] must be a table")
        controller_parameters[ctrl] = MappingProxyType(
            {k: _override(origin, f"controller_parameters.{ctrl}", k, v) for k, v in table.items()})
    for key in ("description", "source", "notes"):
        problem = bounds.text_problem(_string(origin, "scenario", key, s.get(key, "")))
        if problem:
            raise ScenarioError(f"{origin}: scenario.{key}: {problem}")
    if "scenario" not in doc:
        raise ScenarioError(f"{origin}: no [scenario] table; a scenario file needs at least [scenario] "
                            "(with, e.g., name = ... and trajectory = ...)")
    return Scenario(name=name, description=_string(origin, "scenario", "description", s.get("description", "")),
                    vehicle=vehicle, controller=controller, trajectory=trajectory, duration=duration, seed=seed,
                    initial_error=tuple(offset), initial_velocity=tuple(velocity),
                    current=MappingProxyType(current), guidance=MappingProxyType(guidance),
                    vehicle_parameters=MappingProxyType(vehicle_parameters),
                    controller_parameters=MappingProxyType(controller_parameters),
                    source=_string(origin, "scenario", "source", s.get("source", "")),
                    notes=_string(origin, "scenario", "notes", s.get("notes", "")),
                    current_aware=current_aware, drift=drift, evaluate_from=evaluate_from)


def _guidance(origin: str, doc: Mapping[str, Any]) -> dict[str, Any]:
    """The Guidance FMU parameters of the [guidance] table: ``law`` and the plane keys apply
    to both planes, [guidance.lateral] and [guidance.vertical] override them per plane;
    ``mode = "path"`` follows the path of the scenario's trajectory (:meth:`Scenario.system`
    gives the Guidance the trajectory's name) with the speed law of the ``speed`` keys (which
    only that mode takes)."""
    from auv_cosim.models.guidance import GUIDANCE_LAWS
    gui = _table(origin, doc, "guidance", {"law", "current_feedforward", "mode"} | set(_GUIDANCE_PLANE)
                 | set(_GUIDANCE_FILTER) | set(_GUIDANCE_SPEED) | set(_PLANES))

    def plane_keys(table: Mapping[str, Any], section: str) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if "law" in table:
            law = _string(origin, section, "law", table["law"])
            if law not in GUIDANCE_LAWS:
                raise ScenarioError(f"{_where(origin, section, 'law')} = {law!r}: unknown "
                                    f"(known: {', '.join(GUIDANCE_LAWS)})")
            out["law"] = law
        for key, (name, factor) in _GUIDANCE_PLANE.items():
            if key in table:
                out[name] = _number(origin, section, key, table[key], positive=key != "sigma" and key != "gamma",
                                    minimum=0.0, maximum=bounds.GUIDANCE_MAX[key]) * factor
        return out

    common = plane_keys(gui, "guidance")
    params: dict[str, Any] = {}
    for plane in _PLANES:
        section = f"guidance.{plane}"
        own = _table(origin, {section: gui[plane]}, section, {"law"} | set(_GUIDANCE_PLANE)) if plane in gui else {}
        section_keys = plane_keys(own, section)
        for name, value in {**common, **section_keys}.items():
            params[f"{plane}.{name}"] = value
    for key, (name, factor) in _GUIDANCE_FILTER.items():
        if key in gui:
            params[name] = _number(origin, "guidance", key, gui[key], positive=True,
                                   maximum=bounds.GUIDANCE_MAX[key]) * factor
    if "current_feedforward" in gui:
        if not isinstance(gui["current_feedforward"], bool):
            raise ScenarioError(f"{origin}: guidance.current_feedforward = {gui['current_feedforward']!r}: "
                                "must be true or false")
        params["current_feedforward"] = gui["current_feedforward"]
    mode = _string(origin, "guidance", "mode", gui.get("mode", "trajectory"))
    if mode not in GUIDANCE_MODES:
        raise ScenarioError(f"{origin}: guidance.mode = {mode!r}: unknown (known: {', '.join(GUIDANCE_MODES)})")
    for key, (name, limits) in _GUIDANCE_SPEED.items():
        if key in gui:
            if mode != "path":
                raise ScenarioError(f"{origin}: guidance.{key}: only path following has a speed law of its own "
                                    f"(mode = \"path\"; this scenario tracks the trajectory)")
            params[name] = _number(origin, "guidance", key, gui[key], **limits)
    if mode == "path":
        params["mode"] = mode
    return params


def scenario_names() -> list[str]:
    """The scenarios shipped with the package."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (``fig4``) or a scenario file by path."""
    text = str(name_or_path)
    path = Path(text)
    if not (text.endswith(".toml") or path.is_file() or (os.path.lexists(text) and not path.is_dir())):
        path = SCENARIO_DIR / f"{text}.toml"
        if not path.is_file():
            raise ScenarioError(f"unknown scenario {text!r} (shipped: {', '.join(scenario_names())})")
    try:
        doc = read_toml_file(path, "scenario file")  # regular files only, bounded, UTF-8
    except InputFileError as exc:
        raise ScenarioError(str(exc)) from None
    return parse_scenario(doc, origin=path.name)
