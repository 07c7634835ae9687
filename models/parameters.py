"""Vehicle parameter sets: data files under ``models/data/`` loaded into frozen dataclasses.

A parameter file is TOML; every value is a table ``{ value, unit, source }``. The
loader converts units to SI and, for ``hydrodynamics.system = "prime"``, turns the
SNAME prime (non-dimensional) coefficients into dimensional ones with 1/2 rho L^k
(design §3.1):

=====================  ==========================================================
group                  k, and what the dimensional coefficient multiplies
=====================  ==========================================================
``added_mass``         3 + [moment] + [angular]; the acceleration
``linear``             2 + [moment] + [angular]; U * nu_j, U = |(u_r, v_r, w_r)|
``quadratic``          2 + [moment] + 2 [angular]; nu_j |nu_j|
``control``            2 + [moment]; u_r |u_r| * delta  (or delta|delta|, delta^2)
``products``           2 + [moment] + [angular a] + [angular b]; nu_a nu_b (``X_wq``,
                       ``Y_uv``, ``M_rp``: cross-flow, body-lift and added-mass cross terms)
=====================  ==========================================================

[moment] is 1 for K, M, N and [angular] is 1 for p, q, r. So K_pdot = K'_pdot 1/2 rho L^5
and K_p(U) = K'_p 1/2 rho L^4 U, the paper's -645.85 kg m^2 and -2050.3 |U| kg m^2/s.
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from .errors import ParameterError, number_text
from .files import InputFileError, read_toml_file

DATA_DIR = Path(__file__).resolve().parent / "data"

#: Names of the generalised forces, in the order of tau = [X, Y, Z, K, M, N].
FORCE_NAMES = "XYZKMN"
#: Names of the body velocities, in the order of nu = [u, v, w, p, q, r].
VELOCITY_NAMES = "uvwpqr"
#: Names of the control surfaces, in the order of the command vector after thrust.
SURFACE_NAMES = ("ds", "dr")

#: Accepted units: name -> (SI unit, factor to SI).
_UNITS: dict[str, tuple[str, float]] = {
    "kg": ("kg", 1.0), "m": ("m", 1.0), "mm": ("m", 1e-3), "s": ("s", 1.0), "N": ("N", 1.0),
    "rad": ("rad", 1.0), "deg": ("rad", math.pi / 180.0),
    "rad/s": ("rad/s", 1.0), "deg/s": ("rad/s", math.pi / 180.0),
    "kg.m2": ("kg.m2", 1.0), "kg/m": ("kg/m", 1.0), "kg.m": ("kg.m", 1.0), "kg/m3": ("kg/m3", 1.0),
    "m/s2": ("m/s2", 1.0), "-": ("-", 1.0),
}

_HYDRO_PATTERNS = {
    "added_mass": re.compile(r"^([XYZKMN])_([uvwpqr])dot$"),
    "linear": re.compile(r"^([XYZKMN])_([uvwpqr])$"),
    "quadratic": re.compile(r"^([XYZKMN])_([uvwpqr])\|([uvwpqr])\|$"),
    "control": re.compile(r"^([XYZKMN])_(ds|dr)(ds|dr)?$"),
    "products": re.compile(r"^([XYZKMN])_([uvwpqr])([uvwpqr])$"),
}
HYDRO_GROUPS = tuple(_HYDRO_PATTERNS)


def parse_coefficient_name(group: str, name: str) -> tuple[int, int, bool]:
    """Split a coefficient name into (force index, velocity/surface index, quadratic flag).

    ``X_udot`` -> (0, 0, False); ``N_v|v|`` -> (5, 1, True); ``M_dsds`` -> (4, 0, True).
    For ``control`` the second index is the surface (0 stern ``ds``, 1 rudder ``dr``).
    """
    match = _HYDRO_PATTERNS[group].match(name)
    if match is None:
        raise ParameterError(f"hydrodynamics.{group}: '{name}' is not a coefficient name of this group")
    force = FORCE_NAMES.index(match.group(1))
    if group == "control":
        if match.group(3) is not None and match.group(3) != match.group(2):
            raise ParameterError(f"hydrodynamics.control: '{name}' mixes two surfaces")
        return force, SURFACE_NAMES.index(match.group(2)), match.group(3) is not None
    if group == "quadratic" and match.group(3) != match.group(2):
        raise ParameterError(f"hydrodynamics.quadratic: '{name}' must be of the form F_v|v|")
    if group == "products":
        return force, VELOCITY_NAMES.index(match.group(3)), False
    return force, VELOCITY_NAMES.index(match.group(2)), group == "quadratic"


def product_indices(name: str) -> tuple[int, int, int]:
    """(force, a, b) of a product coefficient ``F_ab``: the force term is F_ab nu_a nu_b."""
    match = _HYDRO_PATTERNS["products"].match(name)
    if match is None:
        raise ParameterError(f"hydrodynamics.products: '{name}' is not a coefficient name of this group")
    return (FORCE_NAMES.index(match.group(1)), VELOCITY_NAMES.index(match.group(2)),
            VELOCITY_NAMES.index(match.group(3)))


def prime_exponent(group: str, name: str) -> int:
    """The k of 1/2 rho L^k that makes a prime coefficient dimensional (design §3.1)."""
    force, index, _ = parse_coefficient_name(group, name)
    moment = int(force >= 3)
    angular = int(group != "control" and index >= 3)
    if group == "added_mass":
        return 3 + moment + angular
    if group == "linear":
        return 2 + moment + angular
    if group == "quadratic":
        return 2 + moment + 2 * angular
    if group == "products":
        _, a, b = product_indices(name)
        return 2 + moment + int(a >= 3) + int(b >= 3)
    return 2 + moment


#: SI unit of a dimensional coefficient whose prime exponent is k: kg m^(k - 3).
_DIMENSIONAL_UNITS = {2: "kg/m", 3: "kg", 4: "kg.m", 5: "kg.m2"}


def dimensional_unit(group: str, name: str) -> str:
    """The SI unit of a dimensional coefficient, kg m^(k - 3) with k its prime exponent
    (angles in rad count as 1): ``X_u|u|`` kg/m, ``M_qdot`` kg.m2, ``Y_uv`` kg/m."""
    return _DIMENSIONAL_UNITS[prime_exponent(group, name)]


def _finite(name: str, value: float, *, positive: bool = False, nonnegative: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{name} = {number_text(value)}: must be a finite number")
    if positive and not value > 0:
        raise ParameterError(f"{name} = {number_text(value)}: must be positive")
    if nonnegative and not value >= 0:
        raise ParameterError(f"{name} = {number_text(value)}: must not be negative")


@dataclass(frozen=True)
class ActuatorParameters:
    """Actuator limits and dynamics (design §3): first-order lag, saturation, surface rate limit.

    A time constant of 0 s makes that actuator ideal (its state follows the saturated
    command at once).
    """

    thrust_max: float = 1000.0             #: thrust saturation |T| (N)
    thrust_time_constant: float = 0.2      #: thrust lag (s)
    surface_max: float = math.radians(25.0)  #: stern/rudder saturation |delta| (rad)
    surface_time_constant: float = 0.2     #: surface lag (s)
    surface_rate_max: float = math.radians(100.0)  #: surface rate limit (rad/s)

    def __post_init__(self) -> None:
        for f in ("thrust_max", "surface_max", "surface_rate_max"):
            _finite(f"actuators.{f}", getattr(self, f), positive=True)
        for f in ("thrust_time_constant", "surface_time_constant"):
            _finite(f"actuators.{f}", getattr(self, f), nonnegative=True)


@dataclass(frozen=True)
class VehicleParameters:
    """A vehicle's rigid-body, hydrodynamic and actuator parameters, all dimensional SI.

    Hydrodynamic coefficient mappings use SNAME names (``X_udot``, ``Y_v``, ``N_v|v|``,
    ``M_dsds``); their meaning is given in the module docstring.
    """

    name: str
    rho: float        #: water density (kg/m3)
    g: float          #: acceleration of gravity (m/s2)
    m: float          #: mass (kg)
    L: float          #: length (m)
    r_G: tuple[float, float, float]   #: centre of gravity in body frame (m)
    r_B: tuple[float, float, float]   #: centre of buoyancy in body frame (m)
    I_g: tuple[tuple[float, ...], ...]  #: inertia tensor about the CG (kg m2)
    B: float          #: buoyancy (N)
    added_mass: Mapping[str, float]
    linear: Mapping[str, float]
    quadratic: Mapping[str, float]
    control: Mapping[str, float]
    products: Mapping[str, float] = field(default_factory=dict)
    actuators: ActuatorParameters = ActuatorParameters()
    #: propeller roll moment per unit thrust (m): K = thrust_roll_arm * T
    thrust_roll_arm: float = 0.0
    #: include C_A(nu_r) (Munk moments) in C(nu) (eq. 2). False models a set whose
    #: measured (PMM) derivatives already contain the ideal-fluid terms.
    added_mass_coriolis: bool = True
    sources: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for f in ("rho", "g", "m", "L"):
            _finite(f, getattr(self, f), positive=True)
        _finite("B", self.B, nonnegative=True)
        for f in ("r_G", "r_B"):
            vec = getattr(self, f)
            if len(vec) != 3:
                raise ParameterError(f"{f} = {vec!r}: must have 3 components")
            for i, v in enumerate(vec):
                _finite(f"{f}[{i}]", v)
        I_g = np.asarray(self.I_g, dtype=float)
        if I_g.shape != (3, 3) or not np.all(np.isfinite(I_g)):
            raise ParameterError(f"I_g = {self.I_g!r}: must be a finite 3x3 matrix")
        if not np.allclose(I_g, I_g.T) or np.linalg.eigvalsh(I_g).min() <= 0:
            raise ParameterError(f"I_g = {self.I_g!r}: must be symmetric positive definite")
        for group in HYDRO_GROUPS:
            coeffs = getattr(self, group)
            for name, value in coeffs.items():
                parse_coefficient_name(group, name)
                _finite(f"hydrodynamics.{group}.{name}", value)
            object.__setattr__(self, group, MappingProxyType(dict(coeffs)))
        _finite("propulsion.thrust_roll_arm", self.thrust_roll_arm)
        if not isinstance(self.added_mass_coriolis, bool):
            raise ParameterError(f"hydrodynamics.added_mass_coriolis = {self.added_mass_coriolis!r}: "
                                 "must be true or false")
        object.__setattr__(self, "sources", MappingProxyType(dict(self.sources)))

    @property
    def W(self) -> float:
        """Weight W = m g (N)."""
        return self.m * self.g

    def replace(self, **changes: Any) -> "VehicleParameters":
        """A copy with some fields changed (validated like the original)."""
        return dataclasses.replace(self, **changes)

    def with_buoyancy_excess(self, excess_mass: float) -> "VehicleParameters":
        """A copy with B = (m + excess_mass) g, e.g. 5 kg for the paper's B = 14391.27 N."""
        _finite("buoyancy_excess_mass", excess_mass)
        return self.replace(B=(self.m + excess_mass) * self.g)

    def scaled(self, *, added_mass: float = 1.0, damping: float = 1.0,
               control: float = 1.0) -> "VehicleParameters":
        """A copy with the hydrodynamic coefficient groups multiplied by factors.

        ``damping`` scales the linear, quadratic and product terms. Used for the
        model mismatch of the model-based controller (e.g. 1.2 for +20 %).
        """
        for label, factor in (("added_mass", added_mass), ("damping", damping),
                              ("control", control)):
            _finite(f"scale factor {label}", factor, positive=True)
        def scale(group: Mapping[str, float], factor: float) -> dict[str, float]:
            return {k: v * factor for k, v in group.items()}
        return self.replace(added_mass=scale(self.added_mass, added_mass),
                            linear=scale(self.linear, damping),
                            quadratic=scale(self.quadratic, damping),
                            products=scale(self.products, damping),
                            control=scale(self.control, control))


# --------------------------------------------------------------------------- loading

def vehicle_names(data_dir: Path | None = None) -> list[str]:
    """Names of the parameter sets shipped under ``models/data`` (or ``data_dir``)."""
    return sorted(p.stem for p in (data_dir or DATA_DIR).glob("*.toml"))


def _entry(doc: Mapping[str, Any], section: str, key: str, origin: str,
           expected_unit: str | None) -> tuple[Any, str]:
    """Read ``{value, unit, source}`` and return (value in SI, source)."""
    where = f"{origin}: {section}.{key}"
    table = doc.get(section)
    if not isinstance(table, Mapping) or key not in table:
        raise ParameterError(f"{where}: missing")
    item = table[key]
    if not isinstance(item, Mapping) or "value" not in item or "unit" not in item:
        raise ParameterError(f"{where}: must be a table {{ value = ..., unit = ..., source = ... }}")
    unknown = set(item) - {"value", "unit", "source"}
    if unknown:
        raise ParameterError(f"{where}: unknown field(s) {sorted(unknown)}")
    unit = item["unit"]
    if not isinstance(unit, str) or unit not in _UNITS:
        raise ParameterError(f"{where}: unit {unit!r} not understood (known: {sorted(_UNITS)})")
    si_unit, factor = _UNITS[unit]
    if expected_unit is not None and si_unit != expected_unit:
        raise ParameterError(f"{where}: unit {unit!r} is not a unit of {expected_unit}")
    value = item["value"]
    if isinstance(value, list):
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise ParameterError(f"{where}: value {value!r} must be a list of numbers")
        value = tuple(float(v) * factor for v in value)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        value = float(value) * factor
    else:
        raise ParameterError(f"{where}: value {value!r} must be a number")
    return value, str(item.get("source", ""))


def parse_vehicle(doc: Mapping[str, Any], origin: str = "<parameters>") -> VehicleParameters:
    """Build a :class:`VehicleParameters` from a parsed parameter document."""
    sources: dict[str, str] = {}

    def read(section: str, key: str, unit: str | None, *, vector: bool = False) -> Any:
        value, source = _entry(doc, section, key, origin, unit)
        if vector != isinstance(value, tuple):
            kind = "a list of 3 numbers" if vector else "a number"
            raise ParameterError(f"{origin}: {section}.{key}: value must be {kind}")
        sources[f"{section}.{key}"] = source
        return value

    vehicle = doc.get("vehicle", {})
    name = vehicle.get("name") if isinstance(vehicle, Mapping) else None
    if not isinstance(name, str) or not name:
        raise ParameterError(f"{origin}: vehicle.name: missing")
    rho = read("environment", "rho", "kg/m3")
    g = read("environment", "g", "m/s2")
    m = read("rigid_body", "m", "kg")
    L = read("rigid_body", "L", "m")
    r_G = read("rigid_body", "r_G", "m", vector=True)
    r_B = read("rigid_body", "r_B", "m", vector=True)
    Ix, Iy, Iz = (read("rigid_body", k, "kg.m2") for k in ("Ix", "Iy", "Iz"))
    rb = doc["rigid_body"]
    Ixy, Ixz, Iyz = (read("rigid_body", k, "kg.m2") if k in rb else 0.0
                     for k in ("Ixy", "Ixz", "Iyz"))
    excess = read("rigid_body", "buoyancy_excess_mass", "kg")

    hydro = doc.get("hydrodynamics")
    if not isinstance(hydro, Mapping):
        raise ParameterError(f"{origin}: hydrodynamics: missing")
    system = hydro.get("system")
    if system not in ("prime", "dimensional"):
        raise ParameterError(f"{origin}: hydrodynamics.system = {system!r}: must be 'prime' or 'dimensional'")
    unknown_groups = set(hydro) - {"system", "added_mass_coriolis", *HYDRO_GROUPS}
    if unknown_groups:
        raise ParameterError(f"{origin}: hydrodynamics: unknown group(s) {sorted(unknown_groups)}")
    groups: dict[str, dict[str, float]] = {}
    for group in HYDRO_GROUPS:
        table = hydro.get(group, {})
        if not isinstance(table, Mapping):
            raise ParameterError(f"{origin}: hydrodynamics.{group} must be a table")
        coeffs: dict[str, float] = {}
        for key in table:
            try:
                parse_coefficient_name(group, key)
            except ParameterError as exc:
                raise ParameterError(f"{origin}: {exc}") from None
            value, source = _entry(hydro, group, key, f"{origin}: hydrodynamics",
                                   "-" if system == "prime" else dimensional_unit(group, key))
            if not isinstance(value, float):
                raise ParameterError(f"{origin}: hydrodynamics.{group}.{key}: value must be a number")
            if system == "prime":
                value *= 0.5 * rho * L ** prime_exponent(group, key)
            coeffs[key] = value
            sources[f"hydrodynamics.{group}.{key}"] = source
        groups[group] = coeffs

    propulsion = doc.get("propulsion", {})
    if not isinstance(propulsion, Mapping) or set(propulsion) - {"thrust_roll_arm"}:
        raise ParameterError(f"{origin}: [propulsion] may hold only thrust_roll_arm")
    arm = read("propulsion", "thrust_roll_arm", "m") if "thrust_roll_arm" in propulsion else 0.0
    act_fields = {f.name for f in dataclasses.fields(ActuatorParameters)}
    act_units = {"thrust_max": "N", "thrust_time_constant": "s", "surface_max": "rad",
                 "surface_time_constant": "s", "surface_rate_max": "rad/s"}
    act_table = doc.get("actuators", {})
    if not isinstance(act_table, Mapping):
        raise ParameterError(f"{origin}: [actuators] must be a table")
    unknown = set(act_table) - act_fields
    if unknown:
        raise ParameterError(f"{origin}: actuators: unknown key(s) {sorted(unknown)}")
    act = {k: read("actuators", k, act_units[k]) for k in act_table}
    try:
        return VehicleParameters(
            name=name, rho=rho, g=g, m=m, L=L, r_G=r_G, r_B=r_B,
            I_g=((Ix, -Ixy, -Ixz), (-Ixy, Iy, -Iyz), (-Ixz, -Iyz, Iz)),
            B=(m + excess) * g, actuators=ActuatorParameters(**act),
            added_mass_coriolis=hydro.get("added_mass_coriolis", True), thrust_roll_arm=arm,
            sources=sources, **groups)
    except ParameterError as exc:
        raise ParameterError(f"{origin}: {exc}") from None


def load_vehicle(name_or_path: str | Path, data_dir: Path | None = None) -> VehicleParameters:
    """Load a parameter set by name (``flatfish``) or from a TOML file path.

    Names are looked up in ``data_dir`` (default: ``models/data``); an FMU passes its own
    resources folder here.
    """
    text = str(name_or_path)
    path = Path(text)
    if not (text.endswith(".toml") or path.is_file() or (os.path.lexists(text) and not path.is_dir())):
        path = (data_dir or DATA_DIR) / f"{text}.toml"
        if not path.is_file():
            raise ParameterError(f"unknown vehicle {text!r} (known: {', '.join(vehicle_names(data_dir))})")
    try:
        doc = read_toml_file(path, "parameter file")  # regular files only, bounded, UTF-8
    except InputFileError as exc:
        raise ParameterError(str(exc)) from None
    return parse_vehicle(doc, origin=path.name)
