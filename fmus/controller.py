"""What the three controller FMUs share: the interface and the controller's model (design §2, §6).

The three have identical inputs and outputs, so swapping one for another is a change of
one FMU file. The controller's own model of the vehicle (the plant's parameter set by
default, with optional mismatch factors) defines the force-to-command mapping and the
saturation limits.
"""
from __future__ import annotations

import dataclasses


from auv_cosim.fmus.support import (ACTUATED, CMD, CMD_UNITS, ETA, ETA_UNITS, NU, NU_UNITS, SET_STARTS, AuvSlave,
                                    Var, actuated_reference, state_array, unset_parameter_set_values, vector)
from auv_cosim.models.control import CommandMapping
from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.kernels import controller_kernel
from auv_cosim.models.parameters import load_vehicle

_MAP = CommandMapping()
_START = SET_STARTS["model"]

COMMON_PARAMETERS = (
    Var("model.vehicle", "parameter", "the controller's parameter set (name or TOML path); model.buoyancy_"
        "excess_mass, model.added_mass_coriolis and limits.* start at the flatfish values", "flatfish",
        type="String"),
    Var("model.buoyancy_excess_mass", "parameter", "buoyancy of the controller's model: B = (m + this) g",
        _START["model.buoyancy_excess_mass"], "kg"),
    Var("model.added_mass_coriolis", "parameter", "the controller's model includes C_A(nu)",
        _START["model.added_mass_coriolis"], type="Boolean"),
    Var("model.added_mass_scale", "parameter", "mismatch factor on the model's added mass", 1.0),
    Var("model.damping_scale", "parameter", "mismatch factor on the model's damping", 1.0),
    Var("model.control_scale", "parameter", "mismatch factor on the model's control-surface terms", 1.0),
    Var("limits.thrust_max", "parameter", "command saturation of thrust", _START["limits.thrust_max"], "N"),
    Var("limits.surface_max", "parameter", "command saturation of the surface angles",
        _START["limits.surface_max"], "rad"),
    Var("limits.surface_rate_max", "parameter", "the controller's model of the surfaces' rate limit (used by "
        "the MBC's bandwidth scaling)", _START["limits.surface_rate_max"], "rad/s"),
    Var("mapping.speed_floor", "parameter", "surface effectiveness u|u| floored at this speed",
        _MAP.speed_floor, "m/s"),
    Var("mapping.recompute_thrust", "parameter", "re-solve thrust for the drag of saturated surfaces",
        _MAP.recompute_thrust, type="Boolean"),
    Var("current_aware", "parameter", "use the current input: model terms at the water-relative velocity and "
        "fin effectiveness from the water-relative surge speed (off: the paper's controller)", False,
        type="Boolean"),
)

INPUTS = (
    vector("eta", ETA, "input", ETA_UNITS, "measured earth-fixed position and attitude")
    + vector("nu", NU, "input", NU_UNITS, "measured body velocity")
    + actuated_reference("ref", "input", "reference of the actuated states")
    + vector("current", ("u", "v", "w"), "input", "m/s", "measured ocean current velocity, earth frame "
             "(used only with current_aware)")
)

OUTPUTS = (
    vector("cmd", CMD, "output", CMD_UNITS, "commanded thrust and control-surface angles (saturated)")
    + vector("saturation", CMD, "output", (None, None, None), "1 where the command hit its limit, else 0")
)


class ControllerSlave(AuvSlave):
    """A tracking controller FMU; subclasses add their gains and build the law."""

    INITIAL_DEPENDS_ON_INPUTS = True
    FLOAT_INPUTS = True
    INPUTS = INPUTS
    OUTPUTS = OUTPUTS

    def build_law(self, model: VehicleModel, mapping: CommandMapping, p: dict):  # pragma: no cover
        raise NotImplementedError

    def configure(self, p):
        params = load_vehicle(p["model.vehicle"], self.data_dir)
        for message in unset_parameter_set_values(params, "model", p):
            self.warn(message)
        params = params.with_buoyancy_excess(float(p["model.buoyancy_excess_mass"]))
        params = params.scaled(added_mass=float(p["model.added_mass_scale"]),
                               damping=float(p["model.damping_scale"]),
                               control=float(p["model.control_scale"]))
        params = params.replace(
            added_mass_coriolis=bool(p["model.added_mass_coriolis"]),
            actuators=dataclasses.replace(params.actuators, thrust_max=float(p["limits.thrust_max"]),
                                          surface_max=float(p["limits.surface_max"]),
                                          surface_rate_max=float(p["limits.surface_rate_max"])))
        mapping = CommandMapping(speed_floor=float(p["mapping.speed_floor"]),
                                 recompute_thrust=bool(p["mapping.recompute_thrust"]))
        self.law = self.build_law(VehicleModel.from_parameters(params), mapping, p)
        self.kernel = controller_kernel(self.law)
        self.current_aware = bool(p["current_aware"])

    def _evaluate(self, inputs, state):
        x = inputs if isinstance(inputs, list) else inputs.tolist()
        out = self.kernel.command(x[0:6], x[6:12], x[12:15], x[15:18], x[18:21], state,
                                  x[21:24] if self.current_aware else None)
        f, saturated = out.f, out.saturated
        return out, [float(f[0]), float(f[1]), float(f[2]),
                     float(saturated[0]), float(saturated[1]), float(saturated[2])]

    def initial_outputs(self, inputs):
        self.configure(self.parameters())
        return self._evaluate(inputs, self.kernel.initial_state())[1]

    def start(self, inputs):
        self.state = self.kernel.initial_state()
        self.out, y = self._evaluate(inputs, self.state)
        return y

    def step(self, t_next, h, inputs):
        self.state = self.kernel.advance(self.state, self.out, h)
        self.out, y = self._evaluate(inputs, self.state)
        return y

    def get_state(self):
        o = self.out
        return {"state": [float(v) for v in self.state],
                "out": {**{k: [float(v) for v in getattr(o, k)] for k in ("f", "f_raw", "target", "e", "e_dot")},
                        "saturated": [bool(v) for v in o.saturated]}}

    def set_state(self, state):
        from auv_cosim.models.control import ControlOutput
        state_vector = state_array(state, "state", self.law.initial_state().shape)
        o = state.get("out")
        if not isinstance(o, dict):
            raise ValueError("state entry 'out' is not a table")
        fields = {k: state_array(o, k, (len(CMD),)) for k in ("f", "f_raw", "target", "e", "e_dot")}
        saturated = state_array(o, "saturated", (len(CMD),), bool)
        self.state = tuple(state_vector.tolist())
        self.out = ControlOutput(saturated=saturated, **fields)


def gain_vector(p: dict, name: str) -> tuple[float, float, float]:
    """The three diagonal values ``name.x``, ``name.theta``, ``name.psi``."""
    return tuple(float(p[f"{name}.{c}"]) for c in ACTUATED)
