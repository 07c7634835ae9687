"""Line-of-sight path-following guidance and its reference filter.

The paper controls only the actuated states x, theta and psi; nothing feeds back the
sway and heave errors, so in a current the vehicle drifts with the water. Guidance
closes those loops through the pitch and yaw references:

* along-, cross- and vertical-track errors in the path's tangent frame at the
  reference point p_d (:func:`track_errors`), the frame rotated by the path's yaw
  angle psi_p about z and then by its pitch angle theta_p about the new y axis
  (Fossen 2021, ch. 12), ``[x_e, y_e, z_e] = R_y(theta_p)^T R_z(psi_p)^T (p - p_d)``:
  y_e > 0 to starboard of the path, z_e > 0 below it;
* per plane a law for the correction of the path angle (:class:`PlaneGuidance`):

  - ``none``: no correction (the paper: the path-tangent angles);
  - ``los``, proportional line of sight: ``c_h = -atan(y_e / Delta_h)``,
    ``c_v = atan(z_e / Delta_v)``. In a current whose component across the path is
    V_x at speed U it leaves the offset ``Delta tan(asin(V_x / U))``;
  - ``ilos``, integral LOS (Borhaug, Pavlov and Pettersen 2008; Caharija et al.
    2016): ``c_h = -atan((y_e + sigma y_int) / Delta)``, with
    ``y_int_dot = Delta y_e / ((y_e + sigma y_int)^2 + Delta^2)``;
  - ``alos``, adaptive LOS (Fossen and Aguiar, Automatica 163, 2024):
    ``c_h = -beta_hat - atan(y_e / Delta)``, with
    ``beta_hat_dot = gamma Delta y_e / sqrt(Delta^2 + y_e^2)``, projected onto
    ``|beta_hat| <= M``; beta_hat estimates the crab angle the current needs;

  and the same with z_e and the signs of the vertical plane (nose up when below the
  path);
* optionally, with a measured current (an ideal current sensor, as the controllers may
  have), a feedforward of the crab angles: the direction in which the vehicle must move
  through the water so that its ground velocity follows the path. In the path frame the
  current is (c_a, c_x, c_v) (along, across, vertical) and the path speed U_p; with
  U_a = max(U_p - c_a, U_min), the yaw offset is ``atan2(-c_x, U_a)`` and the pitch
  offset ``atan2(c_v, sqrt(U_a^2 + c_x^2))``; the LOS terms and the ALOS/ILOS states
  then only correct what the feedforward misses;
* the correction, bounded by ``max_correction``, passes a third-order reference
  filter with rate and acceleration limits (:class:`ReferenceFilter`; Fossen 2021,
  sec. 12.1): ``x''' = w^3 (r - x) - (2 zeta + 1) w^2 x' - (2 zeta + 1) w x''``. The
  path's own angles and their analytic derivatives are fed forward and the filtered
  correction is added with its states as derivatives:
  ``ref = path + x_f``, ``ref_dot = path_dot + x_f'``, ``ref_ddot = path_ddot + x_f''``,
  never a finite difference.

Two modes (:data:`GUIDANCE_MODES`):

* ``trajectory`` (the default): the path point p_d is the trajectory's time-parametrised
  point x_d(t) (the Reference FMU's), so the along-path speed is the trajectory's;
* ``path``, path following with a speed law of its own (:class:`PathFollowing`; the law
  itself is :mod:`auv_cosim.models.kernels.path`): the path point is the vehicle's
  projection onto the geometric path (the path parameter, the path's x, advances with the
  projection, not with time), and the along-path ground speed is the speed law's
  commanded U_d(t); the LOS laws above then act on the errors at the projection, where
  the along-track error is zero and y_e, z_e are the cross- and vertical-track
  distances. The along-track lag is the arc length by which the vehicle's projection
  trails a point that moves along the path at U_d(t) from the start.

Timing (the same as the controllers'): :meth:`Guidance.evaluate` gives the reference of
t_n from the state of t_n and the measurement of t_n; :meth:`Guidance.advance`
integrates the state over one step with the errors and corrections of t_n (forward
Euler for the integral and adaptive states and the filter).

Units: m, s, rad. NED frame; theta positive nose up, psi positive to starboard.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError, number_text
from .trajectory import Trajectory

#: The guidance laws of a plane.
GUIDANCE_LAWS = ("none", "los", "ilos", "alos")

#: Default look-ahead distance (m): about 4.5 vehicle lengths, 13 s at 1.5 m/s.
LOOKAHEAD_DEFAULT = 20.0
#: Default ILOS integral gain sigma (m/s).
SIGMA_DEFAULT = 0.6
#: Default ALOS adaptation gain gamma (rad/(m s)).
GAMMA_DEFAULT = 0.002
#: Default bound of the ALOS estimate (rad): 35 deg, above the 20 deg crab angle of a
#: 1-knot beam current at 1.5 m/s.
MAX_ESTIMATE_DEFAULT = math.radians(35.0)
#: Default bound of the correction angle (rad): 45 deg.
MAX_CORRECTION_DEFAULT = math.radians(45.0)
#: Default reference filter: natural frequency (rad/s), relative damping (-), rate
#: limit (rad/s) and acceleration limit (rad/s^2).
FILTER_OMEGA_DEFAULT = 0.5
FILTER_ZETA_DEFAULT = 1.0
FILTER_RATE_DEFAULT = math.radians(3.0)
FILTER_ACCEL_DEFAULT = math.radians(1.0)

#: Default smallest along-path speed through the water of the crab feedforward (m/s).
FEEDFORWARD_MIN_SPEED_DEFAULT = 0.5

#: The modes of the guidance: track the trajectory's time-parametrised point, or follow the path.
GUIDANCE_MODES = ("trajectory", "path")
#: Default commanded ground speed along the path of path following (m/s): the paper's cruise speed.
PATH_SPEED_DEFAULT = 1.5
#: Default duration of the speed law's raised-cosine ramp from its start speed (s): the paper's ramp.
PATH_SPEED_RAMP_DEFAULT = 20.0
#: Largest commanded ground speed along the path (m/s): far above any vehicle of this kind.
PATH_SPEED_MAX = 20.0

#: Layout of the guidance state vector.
STATE_SIZE = 8
_INT_H, _INT_V = 0, 1            # ILOS integral (s) or ALOS estimate (rad), per plane
_FILTER_H, _FILTER_V = 2, 5      # filter states (x_f, x_f', x_f'') of the corrections

__all__ = ["GUIDANCE_LAWS", "GUIDANCE_MODES", "PlaneGuidance", "ReferenceFilter", "Guidance", "GuidanceOutput",
           "PathFollowing", "PathReference", "track_errors", "STATE_SIZE"]


def _real(owner: str, name: str, value: object, *, positive: bool = False, nonnegative: bool = False,
          below: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ParameterError(f"{owner}.{name} = {value!r}: must be a real number")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"{owner}.{name} = {number_text(v)}: must be finite")
    if positive and not v > 0.0:
        raise ParameterError(f"{owner}.{name} = {number_text(v)}: must be positive")
    if nonnegative and v < 0.0:
        raise ParameterError(f"{owner}.{name} = {number_text(v)}: must not be negative")
    if below is not None and not v < below:
        raise ParameterError(f"{owner}.{name} = {number_text(v)}: must be below {number_text(below)}")
    return v


@dataclass(frozen=True)
class PlaneGuidance:
    """The guidance law of one plane (lateral: psi; vertical: theta)."""

    law: str = "none"
    lookahead: float = LOOKAHEAD_DEFAULT            #: Delta (m)
    sigma: float = SIGMA_DEFAULT                    #: ILOS integral gain (m/s)
    gamma: float = GAMMA_DEFAULT                    #: ALOS adaptation gain (rad/(m s))
    max_estimate: float = MAX_ESTIMATE_DEFAULT      #: ALOS projection bound M (rad)
    max_correction: float = MAX_CORRECTION_DEFAULT  #: bound of the correction (rad)
    plane: str = "lateral"                          #: for messages: "lateral" or "vertical"

    def __post_init__(self) -> None:
        owner = f"guidance.{self.plane}"
        if self.law not in GUIDANCE_LAWS:
            raise ParameterError(f"{owner}.law = {self.law!r}: must be one of {', '.join(GUIDANCE_LAWS)}")
        set_ = object.__setattr__
        set_(self, "lookahead", _real(owner, "lookahead", self.lookahead, positive=True))
        set_(self, "sigma", _real(owner, "sigma", self.sigma, nonnegative=True))
        set_(self, "gamma", _real(owner, "gamma", self.gamma, nonnegative=True))
        set_(self, "max_estimate", _real(owner, "max_estimate", self.max_estimate, positive=True,
                                         below=0.5 * math.pi))
        set_(self, "max_correction", _real(owner, "max_correction", self.max_correction, positive=True,
                                           below=0.5 * math.pi))

    def correction(self, e: float, integral: float, sign: float, offset: float = 0.0) -> float:
        """The correction angle of the plane (rad): ``sign`` times ``atan(e / Delta)`` for
        los, plus the estimate for alos, ``atan((e + sigma y_int) / Delta)`` for ilos, 0 for
        none; plus the feedforward ``offset``; bounded by max_correction."""
        if self.law == "none":
            return 0.0
        if self.law == "ilos":
            c = math.atan((e + self.sigma * integral) / self.lookahead)
        else:
            c = math.atan(e / self.lookahead)
            if self.law == "alos":
                c += integral
        c = sign * c + offset
        return min(max(c, -self.max_correction), self.max_correction)

    def integral_rate(self, e: float, integral: float) -> float:
        """d/dt of the plane's integral (ILOS, s/s) or estimate (ALOS, rad/s) state."""
        if self.law == "ilos":
            s = e + self.sigma * integral
            return self.lookahead * e / (s * s + self.lookahead * self.lookahead)
        if self.law == "alos":
            rate = self.gamma * self.lookahead * e / math.sqrt(self.lookahead * self.lookahead + e * e)
            if abs(integral) >= self.max_estimate and integral * rate > 0.0:
                return 0.0  # projection onto |estimate| <= M
            return rate
        return 0.0


@dataclass(frozen=True)
class ReferenceFilter:
    """Third-order reference filter of a correction angle with rate and acceleration limits."""

    omega: float = FILTER_OMEGA_DEFAULT        #: natural frequency (rad/s)
    zeta: float = FILTER_ZETA_DEFAULT          #: relative damping (-)
    rate_max: float = FILTER_RATE_DEFAULT      #: |x_f'| limit (rad/s)
    accel_max: float = FILTER_ACCEL_DEFAULT    #: |x_f''| limit (rad/s^2)

    def __post_init__(self) -> None:
        for name in ("omega", "zeta", "rate_max", "accel_max"):
            object.__setattr__(self, name, _real("guidance.filter", name, getattr(self, name), positive=True))

    def step(self, x: float, v: float, a: float, r: float, h: float) -> tuple[float, float, float]:
        """(x_f, x_f', x_f'') one step of length h later, with input r held (forward Euler;
        the rate and the acceleration saturate, and an acceleration that would push a
        saturated rate further is set to zero so that x_f'' stays the derivative of x_f')."""
        w, k = self.omega, 2.0 * self.zeta + 1.0
        jerk = w * w * w * (r - x) - k * w * w * v - k * w * a
        x_next = x + h * v
        v_next = v + h * a
        a_next = min(max(a + h * jerk, -self.accel_max), self.accel_max)
        if abs(v_next) >= self.rate_max:
            v_next = math.copysign(self.rate_max, v_next)
            if a_next * v_next > 0.0:
                a_next = 0.0
        return x_next, v_next, a_next


@dataclass(frozen=True)
class PathFollowing:
    """Path following: the geometric path of a trajectory (its shapes; its speed profile is
    not used) and the speed law, a commanded ground speed along the path that rises from
    ``speed_start`` to ``speed`` along a raised-cosine ramp of ``speed_ramp`` seconds:
    ``U_d(t) = U_0 + (U - U_0) (1 - cos(pi t / T)) / 2`` for 0 <= t < T, ``U`` after
    (``U_0`` before t = 0)."""

    path: Trajectory                               #: whose geometric path is followed
    speed: float = PATH_SPEED_DEFAULT              #: U, ground speed along the path (m/s)
    speed_start: float = 0.0                       #: U_0 at t = 0 (m/s)
    speed_ramp: float = PATH_SPEED_RAMP_DEFAULT    #: T (s)

    def __post_init__(self) -> None:
        if not isinstance(self.path, Trajectory):
            raise ParameterError(f"guidance.trajectory = {self.path!r}: must be a Trajectory")
        set_ = object.__setattr__
        set_(self, "speed", _real("guidance", "speed", self.speed, positive=True))
        if self.speed > PATH_SPEED_MAX:
            raise ParameterError(f"guidance.speed = {number_text(self.speed)}: must be at most "
                                 f"{number_text(PATH_SPEED_MAX)} m/s")
        set_(self, "speed_start", _real("guidance", "speed_start", self.speed_start, nonnegative=True))
        if self.speed_start > PATH_SPEED_MAX:
            raise ParameterError(f"guidance.speed_start = {number_text(self.speed_start)}: must be at most "
                                 f"{number_text(PATH_SPEED_MAX)} m/s")
        set_(self, "speed_ramp", _real("guidance", "speed_ramp", self.speed_ramp, positive=True))


@dataclass(frozen=True, eq=False)
class PathReference:
    """What the path gives at one time: the point p_d and the reference of the actuated
    states along the path tangent (x_d, theta_p, psi_p) with its time derivatives."""

    point: np.ndarray      #: [x_d, y_d, z_d] (m)
    eta_d: np.ndarray      #: [x_d, theta_p, psi_p] (m, rad, rad)
    eta_d_dot: np.ndarray  #: (m/s, rad/s, rad/s)
    eta_d_ddot: np.ndarray  #: (m/s^2, rad/s^2, rad/s^2)


@dataclass(frozen=True, eq=False)
class GuidanceOutput:
    """One evaluation of the guidance: the reference handed to the controller."""

    eta_d: np.ndarray       #: [x_d, theta_d, psi_d] (m, rad, rad)
    eta_d_dot: np.ndarray   #: (m/s, rad/s, rad/s)
    eta_d_ddot: np.ndarray  #: (m/s^2, rad/s^2, rad/s^2)
    errors: tuple[float, float, float]       #: (x_e, y_e, z_e) along/cross/vertical track (m)
    corrections: tuple[float, float]         #: raw (theta, psi) corrections before the filter (rad)


def track_errors(p: np.ndarray, p_d: np.ndarray, theta_p: float, psi_p: float) -> tuple[float, float, float]:
    """(x_e, y_e, z_e) = R_y(theta_p)^T R_z(psi_p)^T (p - p_d): along-, cross- and
    vertical-track errors of the position p from the path point p_d (m)."""
    dx, dy, dz = float(p[0] - p_d[0]), float(p[1] - p_d[1]), float(p[2] - p_d[2])
    cpsi, spsi = math.cos(psi_p), math.sin(psi_p)
    cth, sth = math.cos(theta_p), math.sin(theta_p)
    a = cpsi * dx + spsi * dy
    return cth * a - sth * dz, -spsi * dx + cpsi * dy, sth * a + cth * dz


@dataclass(frozen=True)
class Guidance:
    """Line-of-sight guidance of the lateral (psi) and vertical (theta) planes with the
    reference filter of the corrections (see the module docstring)."""

    lateral: PlaneGuidance = field(default_factory=lambda: PlaneGuidance(plane="lateral"))
    vertical: PlaneGuidance = field(default_factory=lambda: PlaneGuidance(plane="vertical"))
    filter: ReferenceFilter = field(default_factory=ReferenceFilter)
    current_feedforward: bool = False          #: feed the crab angles forward from a measured current
    feedforward_min_speed: float = FEEDFORWARD_MIN_SPEED_DEFAULT  #: U_min of the feedforward (m/s)
    path_following: PathFollowing | None = None  #: the ``path`` mode; None: ``trajectory``

    def __post_init__(self) -> None:
        if not isinstance(self.current_feedforward, (bool, np.bool_)):
            raise ParameterError(f"guidance.current_feedforward = {self.current_feedforward!r}: must be a bool")
        if self.path_following is not None and not isinstance(self.path_following, PathFollowing):
            raise ParameterError(f"guidance.path_following = {self.path_following!r}: must be a PathFollowing")
        object.__setattr__(self, "current_feedforward", bool(self.current_feedforward))
        object.__setattr__(self, "feedforward_min_speed",
                           _real("guidance", "feedforward_min_speed", self.feedforward_min_speed, positive=True))

    @property
    def mode(self) -> str:
        """``path`` with path following, ``trajectory`` otherwise (:data:`GUIDANCE_MODES`)."""
        return "trajectory" if self.path_following is None else "path"

    @property
    def active(self) -> bool:
        """False when both planes use ``none`` (the reference is the path's own)."""
        return self.lateral.law != "none" or self.vertical.law != "none"

    def crab_feedforward(self, path: PathReference, v_c: np.ndarray | None) -> tuple[float, float]:
        """(pitch, yaw) offsets from the path angles that point the vehicle into the flow
        it must make through the water (rad; zeros without a feedforward or a current)."""
        if not self.current_feedforward or v_c is None:
            return 0.0, 0.0
        theta_p, psi_p = float(path.eta_d[1]), float(path.eta_d[2])
        c_a, c_x, c_v = track_errors(v_c, np.zeros(3), theta_p, psi_p)  # the current in the path frame
        u_p = float(path.eta_d_dot[0]) * math.sqrt(1.0 + math.tan(psi_p) ** 2 + math.tan(theta_p) ** 2)
        u_a = max(u_p - c_a, self.feedforward_min_speed)
        return math.atan2(c_v, math.hypot(u_a, c_x)), math.atan2(-c_x, u_a)

    def _raw(self, state: np.ndarray, errors: tuple[float, float, float],
             feedforward: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float]:
        _, y_e, z_e = errors
        # lateral: to starboard (y_e > 0) -> turn to port; vertical: below (z_e > 0) -> nose up
        return (self.vertical.correction(z_e, float(state[_INT_V]), 1.0, feedforward[0]),
                self.lateral.correction(y_e, float(state[_INT_H]), -1.0, feedforward[1]))

    def initial_state(self, path: PathReference, eta: np.ndarray, v_c: np.ndarray | None = None) -> np.ndarray:
        """The state at t = 0: integrals and estimates zero, each filter at rest at the
        raw correction of the initial pose (so the first reference is the LOS command)."""
        state = np.zeros(STATE_SIZE)
        c_theta, c_psi = self._raw(state, self.errors(path, eta), self.crab_feedforward(path, v_c))
        state[_FILTER_V], state[_FILTER_H] = c_theta, c_psi
        return state

    @staticmethod
    def errors(path: PathReference, eta: np.ndarray) -> tuple[float, float, float]:
        """Track errors of the pose eta from the path point, in the path's tangent frame."""
        return track_errors(eta[0:3], path.point, float(path.eta_d[1]), float(path.eta_d[2]))

    def evaluate(self, state: np.ndarray, path: PathReference, eta: np.ndarray,
                 v_c: np.ndarray | None = None) -> GuidanceOutput:
        """The reference of the actuated states from the path, the measured pose, the state
        and (used only with ``current_feedforward``) the measured earth-frame current."""
        errors = self.errors(path, eta)
        raw = self._raw(state, errors, self.crab_feedforward(path, v_c))
        eta_d, eta_d_dot, eta_d_ddot = path.eta_d, path.eta_d_dot, path.eta_d_ddot
        if self.active:
            eta_d, eta_d_dot, eta_d_ddot = eta_d.copy(), eta_d_dot.copy(), eta_d_ddot.copy()
            for k, plane, f in ((1, self.vertical, _FILTER_V), (2, self.lateral, _FILTER_H)):
                if plane.law != "none":
                    eta_d[k] += state[f]
                    eta_d_dot[k] += state[f + 1]
                    eta_d_ddot[k] += state[f + 2]
        return GuidanceOutput(eta_d=eta_d, eta_d_dot=eta_d_dot, eta_d_ddot=eta_d_ddot, errors=errors,
                              corrections=raw)

    def advance(self, state: np.ndarray, output: GuidanceOutput, h: float) -> np.ndarray:
        """The state one step of length h later, from the errors and raw corrections of
        ``output`` (the evaluation at the start of the step); a new array."""
        new = state.copy()
        if not self.active:
            return new
        _, y_e, z_e = output.errors
        c_theta, c_psi = output.corrections
        new[_INT_H] = state[_INT_H] + h * self.lateral.integral_rate(y_e, float(state[_INT_H]))
        new[_INT_V] = state[_INT_V] + h * self.vertical.integral_rate(z_e, float(state[_INT_V]))
        for f, r in ((_FILTER_H, c_psi), (_FILTER_V, c_theta)):
            new[f:f + 3] = self.filter.step(float(state[f]), float(state[f + 1]), float(state[f + 2]), r, h)
        return new
