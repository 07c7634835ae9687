"""Steady trim: the commands and attitude that hold a steady straight flight through the water.

A vehicle that follows a straight path at constant speed in a constant current flies
with a constant attitude Theta = (phi, theta, psi), no rotation (omega = 0) and a
constant velocity relative to the water, ``v_r`` in the earth frame (its ground
velocity minus the current). Then nu_r = [R(Theta)^T v_r, 0] and the equations of
motion (eq. 1, 32-33) reduce to

    0 = tau(f; u_r) - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta)

(C_RB(nu) nu and M_A nu_c_dot vanish with omega = 0): six equations for the thrust,
the two surface angles and the three attitude angles. If no solution lies within the
actuator limits, no controller can hold that flight: the trim is an authority bound
that depends only on the vehicle, the relative velocity and the limits.

The solution is found by bounded least squares (scipy, imported when called) from a
few starting attitudes; the surfaces may be allowed beyond their limits
(``surface_bound``) to tell how far beyond the limit the flight would need them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .dynamics import VehicleModel, m2c
from .kinematics import Rzyx

#: Residual (N, N m) below which a least-squares solution is a trim (-).
TRIM_TOLERANCE = 1e-6
#: Bound of the attitude search: |phi| <= 60 deg, |theta| <= 80 deg, |psi| <= 90 deg (rad).
_ATTITUDE_BOUNDS = (math.radians(60.0), math.radians(80.0), math.radians(90.0))
#: Starting pitch and yaw angles of the search (rad).
_STARTS = tuple((math.radians(th), math.radians(ps)) for th in (-30.0, 0.0, 30.0) for ps in (-40.0, 0.0, 40.0))


@dataclass(frozen=True, eq=False)
class Trim:
    """A steady flight: commands [T, delta_s, delta_r] (N, rad, rad), attitude (rad), and
    whether it solves the equations within the actuator limits."""

    command: np.ndarray    #: [T, delta_s, delta_r]
    attitude: np.ndarray   #: [phi, theta, psi]
    residual: float        #: norm of the unbalanced force and moment (N, N m)
    within_limits: bool    #: a solution with every command within the vehicle's limits

    @property
    def solved(self) -> bool:
        """True if the equations are balanced (whatever the limits)."""
        return self.residual <= TRIM_TOLERANCE


def steady_forces(model: VehicleModel, command: np.ndarray, attitude: np.ndarray, v_r: np.ndarray) -> np.ndarray:
    """The unbalanced body force and moment of a steady flight (N, N m): zero at a trim."""
    phi, theta, psi = attitude
    R = Rzyx(phi, theta, psi)
    nu_r = np.concatenate((R.T @ np.asarray(v_r, dtype=float), np.zeros(3)))
    tau = model.control_force(nu_r[0], np.asarray(command, dtype=float))
    return (tau - m2c(model.M_A_C, nu_r) @ nu_r - model.damping_force(nu_r)
            - model.restoring_force(np.array([0.0, 0.0, 0.0, phi, theta, psi])))


def steady_trim(model: VehicleModel, v_r: np.ndarray, *, surface_bound: float | None = None) -> Trim:
    """The steady flight at the earth-frame relative velocity ``v_r`` (m/s).

    ``surface_bound`` (rad): the largest surface angle the search may use; the vehicle's
    own limit by default. With a larger bound the solution shows how much deflection the
    flight needs; ``within_limits`` always judges against the vehicle's own limits.
    """
    from scipy.optimize import least_squares

    act = model.params.actuators
    bound = act.surface_max if surface_bound is None else float(surface_bound)
    scale = max(1.0, float(model.params.W)) * 1e-3  # N: balance the equations' sizes
    lower = np.array([-act.thrust_max, -bound, -bound, *(-a for a in _ATTITUDE_BOUNDS)])
    upper = -lower
    best = None
    for theta0, psi0 in _STARTS:
        z0 = np.array([0.0, 0.0, 0.0, 0.0, theta0, psi0])
        sol = least_squares(lambda z: steady_forces(model, z[:3], z[3:], v_r) / scale, z0,
                            bounds=(lower, upper), xtol=1e-14, ftol=1e-14, gtol=1e-14)
        if best is None or sol.cost < best.cost:
            best = sol
    command, attitude = best.x[:3].copy(), best.x[3:].copy()
    residual = float(np.linalg.norm(steady_forces(model, command, attitude, v_r)))
    within = residual <= TRIM_TOLERANCE and abs(command[0]) <= act.thrust_max and \
        max(abs(command[1]), abs(command[2])) <= act.surface_max * (1.0 + 1e-9)
    return Trim(command=command, attitude=attitude, residual=residual, within_limits=bool(within))
