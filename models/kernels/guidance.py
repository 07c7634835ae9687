"""The line-of-sight guidance (:mod:`auv_cosim.models.guidance`) in plain floats: every law (none, los,
ilos, alos), the crab-angle feedforward and the reference filter, with the reference's
operations in the reference's order (bit-identical, tested on the states of real runs).

The path reference is one sequence of 12 floats, ``[eta_d (3), eta_d_dot (3), eta_d_ddot (3),
p_d (3)]`` (the Reference FMU's outputs, :func:`auv_cosim.models.trajectory.reference_floats`); an
evaluation is one list of 14 floats, ``[eta_d (3), eta_d_dot (3), eta_d_ddot (3), errors
(x_e, y_e, z_e), corrections (theta, psi)]`` (the Guidance FMU's outputs); the state is the
8 floats of :data:`auv_cosim.models.guidance.STATE_SIZE` in the reference's layout.

The whole Guidance, as the FMU and the in-process loop step it (:meth:`GuidanceKernel.start`,
:meth:`GuidanceKernel.step`), in either mode: its state is the 8 floats above and the 2 of
path following (:mod:`auv_cosim.models.kernels.path`; zeros in trajectory tracking), and its
outputs are the 20 floats of :data:`OUTPUTS`: the evaluation, the along-track lag (m; in
trajectory tracking ``-x_e``, the distance by which the vehicle trails the trajectory's point
along its tangent), the path point the errors are measured from (m) and the path's tangent
angles there (rad): the trajectory's point in trajectory tracking, the vehicle's projection
in path following, whose path reference replaces the Reference FMU's.
"""
from __future__ import annotations

import math
from typing import Sequence

from ..guidance import STATE_SIZE, Guidance, PlaneGuidance
from .path import PATH_STATE_SIZE, PathFollowingKernel

#: Length of an evaluation (:meth:`GuidanceKernel.evaluate`).
OUTPUT_SIZE = 14
#: The Guidance's outputs (:meth:`GuidanceKernel.start`, :meth:`GuidanceKernel.step`), in order.
OUTPUTS = (tuple(f"ref{d}.{c}" for d in ("", "_dot", "_ddot") for c in ("x", "theta", "psi"))
           + ("track.along", "track.cross", "track.vertical", "los.theta", "los.psi", "track.lag",
              "point.x", "point.y", "point.z", "point.theta", "point.psi"))
#: Length of the Guidance's state (:meth:`GuidanceKernel.start`): line of sight, then path following.
GUIDANCE_STATE_SIZE = STATE_SIZE + PATH_STATE_SIZE


def track_errors(dx: float, dy: float, dz: float, theta_p: float, psi_p: float) -> tuple[float, float, float]:
    """:func:`auv_cosim.models.guidance.track_errors` of the offset (dx, dy, dz) = p - p_d (m)."""
    cpsi, spsi = math.cos(psi_p), math.sin(psi_p)
    cth, sth = math.cos(theta_p), math.sin(theta_p)
    a = cpsi * dx + spsi * dy
    return cth * a - sth * dz, -spsi * dx + cpsi * dy, sth * a + cth * dz


class _Plane:
    """One :class:`~auv_cosim.models.guidance.PlaneGuidance` in floats."""

    __slots__ = ("law", "lookahead", "sigma", "gamma", "max_estimate", "max_correction")

    def __init__(self, plane: PlaneGuidance) -> None:
        self.law = plane.law
        self.lookahead, self.sigma, self.gamma = plane.lookahead, plane.sigma, plane.gamma
        self.max_estimate, self.max_correction = plane.max_estimate, plane.max_correction

    def correction(self, e: float, integral: float, sign: float, offset: float) -> float:
        """:meth:`PlaneGuidance.correction`."""
        law = self.law
        if law == "none":
            return 0.0
        if law == "ilos":
            c = math.atan((e + self.sigma * integral) / self.lookahead)
        else:
            c = math.atan(e / self.lookahead)
            if law == "alos":
                c += integral
        c = sign * c + offset
        return min(max(c, -self.max_correction), self.max_correction)

    def integral_rate(self, e: float, integral: float) -> float:
        """:meth:`PlaneGuidance.integral_rate`."""
        law = self.law
        if law == "ilos":
            s = e + self.sigma * integral
            return self.lookahead * e / (s * s + self.lookahead * self.lookahead)
        if law == "alos":
            rate = self.gamma * self.lookahead * e / math.sqrt(self.lookahead * self.lookahead + e * e)
            if abs(integral) >= self.max_estimate and integral * rate > 0.0:
                return 0.0
            return rate
        return 0.0


class GuidanceKernel:
    """One :class:`~auv_cosim.models.guidance.Guidance` in floats: states and evaluations as lists."""

    __slots__ = ("law", "_lateral", "_vertical", "_filter", "_feedforward", "_min_speed", "_active",
                 "_vertical_on", "_lateral_on", "_path")

    def __init__(self, law: Guidance) -> None:
        self.law = law
        self._path = None if law.path_following is None else PathFollowingKernel(law.path_following)
        self._lateral, self._vertical = _Plane(law.lateral), _Plane(law.vertical)
        f = law.filter
        self._filter = (f.omega, 2.0 * f.zeta + 1.0, f.rate_max, f.accel_max)
        self._feedforward, self._min_speed = law.current_feedforward, law.feedforward_min_speed
        self._active = law.active
        self._vertical_on, self._lateral_on = law.vertical.law != "none", law.lateral.law != "none"

    def _crab(self, path: Sequence[float], v_c: Sequence[float]) -> tuple[float, float]:
        """:meth:`Guidance.crab_feedforward` with a current: the (pitch, yaw) offsets (rad)."""
        theta_p, psi_p = path[1], path[2]
        c_a, c_x, c_v = track_errors(v_c[0] - 0.0, v_c[1] - 0.0, v_c[2] - 0.0, theta_p, psi_p)
        # math.pow: the pow of ** (a typed compiled module has no **, Cython would compute it in C)
        u_p = path[3] * math.sqrt(1.0 + math.pow(math.tan(psi_p), 2) + math.pow(math.tan(theta_p), 2))
        u_a = max(u_p - c_a, self._min_speed)
        return math.atan2(c_v, math.hypot(u_a, c_x)), math.atan2(-c_x, u_a)

    def _evaluation(self, int_h: float, int_v: float, eta: Sequence[float], path: Sequence[float],
                    v_c: Sequence[float] | None) -> tuple[float, float, float, float, float]:
        """The errors and the corrections before the filter (``Guidance.errors`` and ``Guidance._raw``):
        (x_e, y_e, z_e, c_theta, c_psi); to starboard (y_e > 0) turn to port, below (z_e > 0) nose up."""
        x_e, y_e, z_e = track_errors(eta[0] - path[9], eta[1] - path[10], eta[2] - path[11], path[1], path[2])
        ff_theta, ff_psi = self._crab(path, v_c) if self._feedforward and v_c is not None else (0.0, 0.0)
        return (x_e, y_e, z_e, self._vertical.correction(z_e, int_v, 1.0, ff_theta),
                self._lateral.correction(y_e, int_h, -1.0, ff_psi))

    def initial_state(self, eta: Sequence[float], path: Sequence[float], v_c: Sequence[float] | None = None
                      ) -> list[float]:
        """:meth:`Guidance.initial_state`: integrals zero, each filter at rest at its correction."""
        *_, c_theta, c_psi = self._evaluation(0.0, 0.0, eta, path, v_c)
        return [0.0, 0.0, c_psi, 0.0, 0.0, c_theta, 0.0, 0.0]

    def evaluate(self, state: Sequence[float], eta: Sequence[float], path: Sequence[float],
                 v_c: Sequence[float] | None = None) -> list[float]:
        """:meth:`Guidance.evaluate` as the 14 floats of an evaluation (see the module docstring)."""
        out = path[0:9] if isinstance(path, list) else list(path[0:9])
        if self._active:
            if self._vertical_on:
                out[1] += state[5]
                out[4] += state[6]
                out[7] += state[7]
            if self._lateral_on:
                out[2] += state[2]
                out[5] += state[3]
                out[8] += state[4]
        out += self._evaluation(state[0], state[1], eta, path, v_c)
        return out

    def _filter_step(self, x: float, v: float, a: float, r: float, h: float) -> tuple[float, float, float]:
        """:meth:`ReferenceFilter.step`."""
        w, k, rate_max, accel_max = self._filter
        jerk = w * w * w * (r - x) - k * w * w * v - k * w * a
        x_next = x + h * v
        v_next = v + h * a
        a_next = min(max(a + h * jerk, -accel_max), accel_max)
        if abs(v_next) >= rate_max:
            v_next = math.copysign(rate_max, v_next)
            if a_next * v_next > 0.0:
                a_next = 0.0
        return x_next, v_next, a_next

    def advance(self, state: Sequence[float], out: Sequence[float], h: float) -> list[float]:
        """:meth:`Guidance.advance`: the state one step of length h later, from the errors and
        corrections of the evaluation ``out`` at the start of the step; a new list."""
        if not self._active:
            return list(state)
        y_e, z_e, c_theta, c_psi = out[10], out[11], out[12], out[13]  # the errors and corrections
        int_h, int_v = state[0], state[1]
        return [int_h + h * self._lateral.integral_rate(y_e, int_h),
                int_v + h * self._vertical.integral_rate(z_e, int_v),
                *self._filter_step(state[2], state[3], state[4], c_psi, h),
                *self._filter_step(state[5], state[6], state[7], c_theta, h)]

    def _outputs(self, state: Sequence[float], eta: Sequence[float], path: Sequence[float],
                 v_c: Sequence[float] | None, lag: float | None) -> list[float]:
        """The Guidance's outputs (:data:`OUTPUTS`) from the evaluation on ``path``."""
        out = self.evaluate(state, eta, path, v_c)
        out.append(0.0 - out[9] if lag is None else lag)
        out += path[9:12]
        out.append(path[1])
        out.append(path[2])
        return out

    def start(self, eta: Sequence[float], path: Sequence[float] | None, v_c: Sequence[float] | None,
              t: float) -> tuple[list[float], list[float]]:
        """The Guidance at its start time t (s): its state and its outputs (:data:`OUTPUTS`), from
        the measured pose, the path reference of the Reference (``path``; not used in path
        following) and the measured current."""
        follower = self._path
        if follower is None:
            state = self.initial_state(eta, path, v_c)
            return state + [0.0, 0.0], self._outputs(state, eta, path, v_c, None)
        path_state = follower.initial_state(eta)
        path, lag = follower.reference(path_state, t)
        state = self.initial_state(eta, path, v_c)
        return state + path_state, self._outputs(state, eta, path, v_c, lag)

    def step(self, state: Sequence[float], out: Sequence[float], h: float, eta: Sequence[float],
             path: Sequence[float] | None, v_c: Sequence[float] | None, t: float) -> tuple[list[float], list[float]]:
        """The Guidance one step of length h later, at time t (s): the line-of-sight state
        advanced with the errors and corrections of ``out`` (the outputs at the start of the
        step), the projection moved to the measured pose, and the outputs there."""
        los = self.advance(state[0:STATE_SIZE], out, h)
        follower = self._path
        if follower is None:
            return los + [0.0, 0.0], self._outputs(los, eta, path, v_c, None)
        path_state = follower.follow(state[STATE_SIZE:GUIDANCE_STATE_SIZE], eta)
        path, lag = follower.reference(path_state, t)
        return los + path_state, self._outputs(los, eta, path, v_c, lag)


__all__ = ["GUIDANCE_STATE_SIZE", "OUTPUTS", "OUTPUT_SIZE", "GuidanceKernel", "track_errors"]
