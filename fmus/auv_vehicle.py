"""Vehicle FMU: the 6-DOF plant (auv_cosim.models.plant) with its actuators (design §2, §3)."""
from __future__ import annotations

import math

import numpy as np

from auv_cosim.fmus.support import (ACTUATOR_FIELDS, CMD, CMD_UNITS, ETA, ETA_UNITS, NU, NU_UNITS, SET_STARTS,
                                    AuvSlave, Var, state_array, unset_parameter_set_values, vector)
from auv_cosim.models import plant
from auv_cosim.models.kernels import PlantKernel
from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.kinematics import PITCH_LIMIT
from auv_cosim.models.parameters import ActuatorParameters, load_vehicle

_START = SET_STARTS["plant"]
#: A sub-step is at most this fraction of the plant's stable RK4 step (-): accuracy, not only
#: stability. The 0.01 s communication step is one sub-step for both shipped vehicles.
SUBSTEP_FRACTION = 0.5
#: At most this many sub-steps in one doStep (-); a longer step is refused.
MAX_SUBSTEPS = 100_000


class Vehicle(AuvSlave):
    """Under-actuated AUV plant: RK4 over each step, commands, current and disturbance held."""

    FLOAT_INPUTS = True

    description = ("6-DOF AUV plant (Santhakumar & Asokan; Fossen 2011): RK4 at the communication "
                   "step, actuator lag, rate limit and saturation, ocean current through nu_r")
    PARAMETERS = (
        Var("vehicle", "parameter", "parameter set: a name under models/data (flatfish, remus100) or a "
            "TOML path; the buoyancy, C_A and actuator parameters below start at the flatfish values",
            "flatfish", type="String"),
        Var("buoyancy_excess_mass", "parameter", "B = (m + this) g; 5 kg is the paper's B = 14391.27 N",
            _START["buoyancy_excess_mass"], "kg"),
        Var("added_mass_coriolis", "parameter", "include C_A(nu_r) (Munk moments) in C(nu)",
            _START["added_mass_coriolis"], type="Boolean"),
        Var("actuators.thrust_max", "parameter", "thrust saturation", _START["actuators.thrust_max"], "N"),
        Var("actuators.thrust_time_constant", "parameter", "thrust lag (0: ideal)",
            _START["actuators.thrust_time_constant"], "s"),
        Var("actuators.surface_max", "parameter", "stern and rudder saturation",
            _START["actuators.surface_max"], "rad"),
        Var("actuators.surface_time_constant", "parameter", "stern and rudder lag (0: ideal)",
            _START["actuators.surface_time_constant"], "s"),
        Var("actuators.surface_rate_max", "parameter", "stern and rudder rate limit",
            _START["actuators.surface_rate_max"], "rad/s"),
    ) + vector("eta0", ETA, "parameter", ETA_UNITS, "initial earth-fixed position and attitude") \
      + vector("nu0", NU, "parameter", NU_UNITS, "initial body velocity")
    INPUTS = (
        vector("cmd", CMD, "input", CMD_UNITS, "commanded thrust and control-surface angles")
        + vector("current", ("u", "v", "w"), "input", "m/s", "ocean current velocity, earth frame")
        + vector("disturbance", ("X", "Y", "Z"), "input", "N", "disturbance force, body frame")
        + vector("disturbance", ("K", "M", "N"), "input", "N.m", "disturbance moment, body frame")
    )
    OUTPUTS = (
        vector("eta", ETA, "output", ETA_UNITS, "earth-fixed position and Euler angles")
        + vector("nu", NU, "output", NU_UNITS, "body-fixed linear and angular velocity")
        + vector("eta_dot", ETA, "output", tuple(u + "/s" for u in ETA_UNITS), "earth-frame velocity J(eta) nu")
        + vector("act", CMD, "output", CMD_UNITS, "actuator states (actual thrust and angles)")
    )

    def configure(self, p):
        theta0 = float(p["eta0.theta"])
        if not abs(theta0) <= PITCH_LIMIT:
            raise ValueError(f"parameter eta0.theta = {theta0!r} rad ({math.degrees(theta0):.2f} deg): the "
                             f"initial pitch must be within +/-{math.degrees(PITCH_LIMIT):g} deg (the Euler-angle "
                             "kinematics are singular at 90 deg)")
        params = load_vehicle(p["vehicle"], self.data_dir)
        for message in unset_parameter_set_values(params, "plant", p):
            self.warn(message)
        params = params.with_buoyancy_excess(float(p["buoyancy_excess_mass"]))
        actuators = ActuatorParameters(**{k: float(p[f"actuators.{k}"]) for k in ACTUATOR_FIELDS})
        params = params.replace(actuators=actuators, added_mass_coriolis=bool(p["added_mass_coriolis"]))
        self.model = VehicleModel.from_parameters(params)
        self.kernel = PlantKernel(self.model)
        self.max_substep = SUBSTEP_FRACTION * plant.stable_step(self.model)
        self.x0 = plant.initial_state(np.array([p[f"eta0.{c}"] for c in ETA]),
                                      np.array([p[f"nu0.{c}"] for c in NU]))

    def initial_outputs(self, inputs):
        self.configure(self.parameters())
        return self.kernel.outputs(self.x0.tolist())

    def start(self, inputs):
        self.x = self.x0.tolist()
        return self.kernel.outputs(self.x)

    def _substeps(self, h: float) -> int:
        return max(1, math.ceil(h / self.max_substep)) if math.isfinite(self.max_substep) else 1

    def step_refusal(self, h):
        n = self._substeps(h)
        if n > MAX_SUBSTEPS:
            return (f"a step of {h!r} s needs {n} RK4 sub-steps of at most {self.max_substep:.3g} s (half the "
                    f"plant's stable step); at most {MAX_SUBSTEPS} are done in one doStep")
        return None

    def step(self, t_next, h, inputs):
        """One RK4 step, or n equal sub-steps where h exceeds the sub-step bound (inputs held)."""
        n = self._substeps(h)
        cmd, v_c, tau_d = inputs[0:3], inputs[3:6], inputs[6:12]
        step = self.kernel.step
        if n == 1:
            self.x = step(self.x, cmd, h, v_c, tau_d)
        else:
            for _ in range(n):
                self.x = step(self.x, cmd, h / n, v_c, tau_d)
        return self.kernel.outputs(self.x)

    def get_state(self):
        return {"x": list(self.x)}

    def set_state(self, state):
        self.x = state_array(state, "x", (plant.STATE_SIZE,)).tolist()
