"""Guidance FMU: line-of-sight guidance and its reference filter, tracking the trajectory's point
or following the path at a speed of its own (auv_cosim.models.guidance, auv_cosim.models.kernels.path)."""
from __future__ import annotations

from auv_cosim.fmus.support import ETA, ETA_UNITS, AuvSlave, Var, actuated_reference, state_array, vector
from auv_cosim.models.guidance import (GUIDANCE_LAWS, GUIDANCE_MODES, PATH_SPEED_DEFAULT, PATH_SPEED_RAMP_DEFAULT,
                                       Guidance as GuidanceLaw, PathFollowing, PlaneGuidance, ReferenceFilter)
from auv_cosim.models.kernels import GuidanceKernel, floats
from auv_cosim.models.trajectory import TRAJECTORIES, get_trajectory

_PLANE = PlaneGuidance()
_FILTER = ReferenceFilter()
_LAW = GuidanceLaw()


def _split(inputs: list[float]) -> tuple[list[float], list[float], list[float]]:
    """The inputs as (eta, the path reference of 12 floats, the current)."""
    return inputs[0:6], inputs[6:18], inputs[18:21]


def _plane_parameters(plane: str, angle: str) -> tuple[Var, ...]:
    return (
        Var(f"{plane}.law", "parameter", f"guidance law of the {plane} plane ({angle}): "
            + ", ".join(GUIDANCE_LAWS), "none", type="String"),
        Var(f"{plane}.lookahead", "parameter", "look-ahead distance Delta", _PLANE.lookahead, "m"),
        Var(f"{plane}.sigma", "parameter", "ILOS integral gain sigma", _PLANE.sigma, "m/s"),
        Var(f"{plane}.gamma", "parameter", "ALOS adaptation gain gamma", _PLANE.gamma, "rad/(m.s)"),
        Var(f"{plane}.max_estimate", "parameter", "ALOS bound of the crab-angle estimate", _PLANE.max_estimate,
            "rad"),
        Var(f"{plane}.max_correction", "parameter", "bound of the LOS correction of the path angle",
            _PLANE.max_correction, "rad"),
    )


class Guidance(AuvSlave):
    """Corrects the path's pitch and yaw references by line-of-sight guidance on the cross- and
    vertical-track errors (none, proportional, integral or adaptive LOS); the corrections pass
    a third-order filter with rate and acceleration limits whose states are the derivatives.
    Mode ``trajectory`` (default): the path reference is the Reference's, the trajectory's
    time-parametrised point. Mode ``path``: path following; the path point is the vehicle's
    projection onto the trajectory's geometric path and the along-path ground speed is the
    speed law's (the Reference's inputs are not used). The output after doStep(t, h) is the
    reference of t + h from the inputs of t + h; the integral, adaptive, filter and
    path-following states are part of the FMU state."""

    description = ("Line-of-sight guidance (LOS, ILOS, ALOS) of pitch and yaw from the cross- and "
                   "vertical-track errors, with a rate- and acceleration-limited reference filter; "
                   "trajectory tracking or path following with a speed law")
    INITIAL_DEPENDS_ON_INPUTS = True
    FLOAT_INPUTS = True
    PARAMETERS = (_plane_parameters("lateral", "yaw psi") + _plane_parameters("vertical", "pitch theta") + (
        Var("filter.omega", "parameter", "natural frequency of the correction filter", _FILTER.omega, "rad/s"),
        Var("filter.zeta", "parameter", "relative damping of the correction filter", _FILTER.zeta),
        Var("filter.rate_max", "parameter", "rate limit of the filtered correction", _FILTER.rate_max, "rad/s"),
        Var("filter.accel_max", "parameter", "acceleration limit of the filtered correction", _FILTER.accel_max,
            "rad/s2"),
        Var("current_feedforward", "parameter", "feed the crab angles forward from the current input (an ideal "
            "current measurement)", False, type="Boolean"),
        Var("feedforward_min_speed", "parameter", "smallest along-path speed through the water the feedforward "
            "assumes", _LAW.feedforward_min_speed, "m/s"),
        Var("mode", "parameter", "what the path point is: " + ", ".join(GUIDANCE_MODES) + " (the trajectory's "
            "time-parametrised point, or the vehicle's projection onto the path, followed at the speed law's speed)",
            "trajectory", type="String"),
        Var("trajectory", "parameter", f"path mode: the shipped trajectory whose path is followed: "
            f"{', '.join(TRAJECTORIES)}", "fig4", type="String"),
        Var("speed", "parameter", "path mode: commanded ground speed along the path after the ramp",
            PATH_SPEED_DEFAULT, "m/s"),
        Var("speed_start", "parameter", "path mode: commanded ground speed along the path at the start",
            0.0, "m/s"),
        Var("speed_ramp", "parameter", "path mode: duration of the raised-cosine ramp of the speed",
            PATH_SPEED_RAMP_DEFAULT, "s"),
    ))
    INPUTS = (vector("eta", ETA, "input", ETA_UNITS, "measured earth-fixed position and attitude")
              + actuated_reference("path_ref", "input", "the path's reference of the actuated states")
              + vector("path", ("x", "y", "z"), "input", "m", "desired 3-D path point")
              + vector("current", ("u", "v", "w"), "input", "m/s", "measured ocean current velocity, earth frame "
                       "(used only with current_feedforward)"))
    OUTPUTS = (actuated_reference("ref", "output", "reference of the actuated states")
               + vector("track", ("along", "cross", "vertical"), "output", "m",
                        "track errors in the path's tangent frame")
               + vector("los", ("theta", "psi"), "output", "rad", "LOS correction before the filter")
               + (Var("track.lag", "output", "along-track lag: how far the vehicle trails the point of the "
                      "trajectory (trajectory mode) or of the speed law (path mode) along the path", 0.0, "m"),)
               + vector("point", ("x", "y", "z"), "output", "m", "the path point the track errors are measured "
                        "from (the trajectory's point, or the vehicle's projection in path mode)")
               + vector("point", ("theta", "psi"), "output", "rad", "the path's tangent angles at the point"))

    def configure(self, p):
        planes = {plane: PlaneGuidance(law=p[f"{plane}.law"], lookahead=float(p[f"{plane}.lookahead"]),
                                       sigma=float(p[f"{plane}.sigma"]), gamma=float(p[f"{plane}.gamma"]),
                                       max_estimate=float(p[f"{plane}.max_estimate"]),
                                       max_correction=float(p[f"{plane}.max_correction"]), plane=plane)
                  for plane in ("lateral", "vertical")}
        self.law = GuidanceLaw(lateral=planes["lateral"], vertical=planes["vertical"],
                               filter=ReferenceFilter(omega=float(p["filter.omega"]), zeta=float(p["filter.zeta"]),
                                                      rate_max=float(p["filter.rate_max"]),
                                                      accel_max=float(p["filter.accel_max"])),
                               current_feedforward=bool(p["current_feedforward"]),
                               feedforward_min_speed=float(p["feedforward_min_speed"]),
                               path_following=_path_following(p))
        self.kernel = GuidanceKernel(self.law)

    _start_time = 0.0  #: s, set by setupExperiment

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def initial_outputs(self, inputs):
        self.configure(self.parameters())
        eta, path, v_c = _split(floats(inputs))
        return self.kernel.start(eta, path, v_c, self._start_time)[1]

    def start(self, inputs):
        eta, path, v_c = _split(floats(inputs))
        self.state, self.out = self.kernel.start(eta, path, v_c, self._start_time)
        return self.out

    def step(self, t_next, h, inputs):
        eta, path, v_c = _split(inputs)
        self.state, self.out = self.kernel.step(self.state, self.out, h, eta, path, v_c, t_next)
        return self.out

    def get_state(self):
        return {"state": list(self.state), "errors": self.out[9:12], "corrections": self.out[12:14]}

    def set_state(self, state):
        from auv_cosim.models.kernels.guidance import GUIDANCE_STATE_SIZE
        vector_state = state_array(state, "state", (GUIDANCE_STATE_SIZE,))
        errors, corrections = state_array(state, "errors", (3,)), state_array(state, "corrections", (2,))
        self.state = vector_state.tolist()
        self.out = [0.0] * 9 + errors.tolist() + corrections.tolist()  # advance reads the errors and corrections


def _path_following(p) -> PathFollowing | None:
    """The path following of the parameters, None in trajectory mode."""
    mode = p["mode"]
    if mode not in GUIDANCE_MODES:
        raise ValueError(f"guidance.mode = {mode!r}: must be one of {', '.join(GUIDANCE_MODES)}")
    if mode == "trajectory":
        return None
    return PathFollowing(path=get_trajectory(p["trajectory"]), speed=float(p["speed"]),
                         speed_start=float(p["speed_start"]), speed_ramp=float(p["speed_ramp"]))
