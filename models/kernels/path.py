"""Path following (the ``path`` mode of :mod:`auv_cosim.models.guidance`) in plain floats: the
vehicle's projection onto the geometric path, the path parameter that advances with it, the
speed law and the path reference handed to the line-of-sight guidance. This is the one
implementation of these laws: the Guidance FMU and the in-process loop both run it.

The path is the trajectory's graph over earth x, p(w) = (w, y_d(w), z_d(w)) with the path
parameter w (m, the path's x; the shapes of :mod:`auv_cosim.models.trajectory`, continued
straight beyond them). Symbols (Fossen 2021, sec. 12.4, path following with a path
parameter; Breivik and Fossen 2005):

* projection: the path parameter w_p of the point nearest the vehicle's position p, the
  root of ``D'(w) = (w - x) + (y_d - y) y_d' + (z_d - z) z_d'`` (D(w) = |p(w) - p|^2 / 2),
  found by Newton's method ``w <- w - D'(w) / D''(w)`` with
  ``D'' = 1 + y_d'^2 + z_d'^2 + (y_d - y) y_d'' + (z_d - z) z_d''``, started from the
  previous step's w_p (from the vehicle's x at the start); where the exact D'' falls
  below half the Gauss-Newton term ``g = 1 + y_d'^2 + z_d'^2`` (the vehicle near or beyond
  a centre of curvature) the step uses g. At the root p - p(w_p) is normal to the path, so
  the along-track error at the projection is zero and the cross- and vertical-track
  errors are the distances from the path (exactly where the path bends in one plane at a
  time; where it climbs and turns at once the tangent frame of the angles below is turned
  from the tangent by a fraction of a degree, and a small along-track error remains);
* arc length: s_p advances by ``integral of sqrt(g(w)) dw`` from the previous w_p to the
  new one (Simpson's rule);
* speed law: the commanded ground speed along the path ``U_d(t) = U_0 + (U - U_0) r(t)``,
  ``r = (1 - cos(pi t / T)) / 2`` for 0 <= t < T, 1 after (U_0 before t = 0); its
  integral ``s_d(t)`` is where a point moving along the path at U_d from the start would be
  (closed form);
* reference: the path point p(w_p), the tangent angles ``theta_p = atan(-z_d')``,
  ``psi_p = atan(y_d')`` and the actuated reference of x: ``x_d = w_p``,
  ``x_d_dot = w_dot = U_d t_x`` with ``t_x = 1 / sqrt(g)`` (the x component of the unit
  tangent), ``x_d_ddot = U_d_dot t_x + U_d t_x' w_dot`` with
  ``t_x' = -(y_d' y_d'' + z_d' z_d'') / g^(3/2)``; the angles' derivatives by the chain rule
  with w_dot and w_ddot = x_d_ddot (:func:`auv_cosim.models.trajectory.path_point_floats`).
  The position error of x is then zero up to the projection's offset and the controller's
  x loop becomes a loop on the along-path ground speed;
* along-track lag: ``s_d(t) - s_p``, the arc length by which the projection trails the
  speed law's point (m; positive behind).

State: ``[w_p, s_p]`` (m, m). Units: m, s, rad.
"""
from __future__ import annotations

import math
from typing import Sequence

from ..errors import ModelError, number_text
from ..guidance import PathFollowing
from ..trajectory import path_axis, path_point_floats

#: Length of the path-following state [w_p, s_p].
PATH_STATE_SIZE = 2
#: The projection has converged when Newton's step is below this (m).
PROJECTION_TOLERANCE = 1e-10
#: Newton iterations after which the projection is refused as not converging (-).
PROJECTION_ITERATIONS = 50
#: Fraction of the Gauss-Newton term below which the exact second derivative is not used (-).
CURVATURE_FLOOR = 0.5


class PathFollowingKernel:
    """One :class:`~auv_cosim.models.guidance.PathFollowing` in floats (see the module docstring)."""

    __slots__ = ("law", "_traj", "_lateral", "_vertical", "_speed", "_start", "_ramp")

    def __init__(self, law: PathFollowing) -> None:
        self.law = law
        self._traj = law.path
        self._lateral, self._vertical = law.path.lateral, law.path.vertical
        self._speed, self._start, self._ramp = law.speed, law.speed_start, law.speed_ramp

    def speed_law(self, t: float) -> tuple[float, float, float]:
        """(U_d, U_d_dot, s_d) at time t: the commanded ground speed along the path (m/s), its
        rate (m/s^2) and its integral from t = 0 (m)."""
        u0, du, ramp = self._start, self._speed - self._start, self._ramp
        if t <= 0.0:
            return u0, 0.0, 0.0
        if t < ramp:
            a = math.pi * t / ramp
            return (u0 + du * 0.5 * (1.0 - math.cos(a)), du * 0.5 * math.pi / ramp * math.sin(a),
                    u0 * t + du * 0.5 * (t - ramp / math.pi * math.sin(a)))
        return self._speed, 0.0, u0 * ramp + du * 0.5 * ramp + self._speed * (t - ramp)

    def project(self, x: float, y: float, z: float, w: float) -> float:
        """The path parameter of the vehicle's projection onto the path, by Newton's method
        from ``w`` (m)."""
        for _ in range(PROJECTION_ITERATIONS):
            yd, y1, y2, _ = path_axis(self._lateral, w)
            zd, z1, z2, _ = path_axis(self._vertical, w)
            dy, dz = yd - y, zd - z
            gauss_newton = 1.0 + y1 * y1 + z1 * z1
            curvature = gauss_newton + dy * y2 + dz * z2
            if curvature < CURVATURE_FLOOR * gauss_newton:
                curvature = gauss_newton
            step = ((w - x) + dy * y1 + dz * z1) / curvature
            w = w - step
            if abs(step) <= PROJECTION_TOLERANCE:
                return w
        raise ModelError(f"path following: the projection of the position ({number_text(x)}, {number_text(y)}, "
                         f"{number_text(z)}) m onto the path did not converge in {PROJECTION_ITERATIONS} iterations")

    def _arc_rate(self, w: float) -> float:
        """ds/dw = sqrt(1 + y_d'^2 + z_d'^2) at w (-)."""
        y1 = path_axis(self._lateral, w)[1]
        z1 = path_axis(self._vertical, w)[1]
        return math.sqrt(1.0 + y1 * y1 + z1 * z1)

    def arc_length(self, w0: float, w1: float) -> float:
        """The arc length of the path from w0 to w1 (m; negative backwards), Simpson's rule."""
        return (w1 - w0) / 6.0 * (self._arc_rate(w0) + 4.0 * self._arc_rate(0.5 * (w0 + w1)) + self._arc_rate(w1))

    def initial_state(self, eta: Sequence[float]) -> list[float]:
        """[w_p, s_p] at the start: the projection of the position from its x, arc length 0."""
        return [self.project(eta[0], eta[1], eta[2], eta[0]), 0.0]

    def follow(self, state: Sequence[float], eta: Sequence[float]) -> list[float]:
        """The state at a new measured position: the projection from the previous one and the
        arc length between them added."""
        w = self.project(eta[0], eta[1], eta[2], state[0])
        return [w, state[1] + self.arc_length(state[0], w)]

    def reference(self, state: Sequence[float], t: float) -> tuple[list[float], float]:
        """The path reference of the projection at time t (the 12 floats of a path reference,
        :func:`auv_cosim.models.trajectory.reference_floats`) and the along-track lag (m)."""
        w = state[0]
        u, u_dot, s_d = self.speed_law(t)
        y1, y2 = path_axis(self._lateral, w)[1:3]
        z1, z2 = path_axis(self._vertical, w)[1:3]
        g = 1.0 + y1 * y1 + z1 * z1
        t_x = 1.0 / math.sqrt(g)
        w_dot = u * t_x
        w_ddot = u_dot * t_x - u * (y1 * y2 + z1 * z2) / (g * math.sqrt(g)) * w_dot
        return path_point_floats(self._traj, w, w_dot, w_ddot), s_d - state[1]


__all__ = ["PATH_STATE_SIZE", "PathFollowingKernel"]
