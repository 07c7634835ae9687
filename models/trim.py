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
few starting attitudes, or first from a given neighbouring solution; the surfaces may
be allowed beyond their limits (``surface_bound``) to tell how far beyond the limit the
flight would need them.

Speed envelope (:func:`speed_envelope`): along a path direction (unit tangent t_p) at
the ground speed U the relative velocity is ``v_r = U t_p - v_c``; scanning U and
refining every change of verdict by bisection gives the ranges of ground speeds along
the path at which the steady flight is within the limits, and why it is not elsewhere
(:data:`VERDICTS`). A path that bends is held quasi-steadily: each of its tangents as a
straight flight (the turn rates of the path's curvature are left out).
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
#: Largest surface angle the speed envelope searches, to say how far beyond the limit a flight
#: would need the fins (rad).
ENVELOPE_SURFACE_BOUND = math.radians(60.0)
#: Ground speeds along the path the envelope scans (m/s): 0.25 to 5 m/s in steps of 0.25 m/s.
ENVELOPE_SPEEDS = tuple(0.25 * k for k in range(1, 21))
#: Width to which the envelope's boundaries are refined by bisection (m/s).
ENVELOPE_TOLERANCE = 1e-3
#: The verdicts of a steady flight in the speed envelope.
VERDICTS = ("within the limits", "stern beyond its limit", "rudder beyond its limit",
            "stern and rudder beyond their limits", "thrust beyond its limit",
            "no steady flight even with the fins at 60 deg")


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


def steady_trim(model: VehicleModel, v_r: np.ndarray, *, surface_bound: float | None = None,
                start: Trim | None = None) -> Trim:
    """The steady flight at the earth-frame relative velocity ``v_r`` (m/s).

    ``surface_bound`` (rad): the largest surface angle the search may use; the vehicle's
    own limit by default. With a larger bound the solution shows how much deflection the
    flight needs; ``within_limits`` always judges against the vehicle's own limits.
    ``start``: a neighbouring trim (e.g. at a nearby speed) to search from first; the
    starting attitudes are searched too where it does not lead to a solution.
    """
    from scipy.optimize import least_squares

    act = model.params.actuators
    bound = act.surface_max if surface_bound is None else float(surface_bound)
    scale = max(1.0, float(model.params.W)) * 1e-3  # N: balance the equations' sizes
    lower = np.array([-act.thrust_max, -bound, -bound, *(-a for a in _ATTITUDE_BOUNDS)])
    upper = -lower

    def solve(z0: np.ndarray):
        return least_squares(lambda z: steady_forces(model, z[:3], z[3:], v_r) / scale, np.clip(z0, lower, upper),
                             bounds=(lower, upper), xtol=1e-14, ftol=1e-14, gtol=1e-14)

    best = None
    if start is not None:
        best = solve(np.concatenate((start.command, start.attitude)))
    if best is None or np.linalg.norm(best.fun) * scale > TRIM_TOLERANCE:
        for theta0, psi0 in _STARTS:
            sol = solve(np.array([0.0, 0.0, 0.0, 0.0, theta0, psi0]))
            if best is None or sol.cost < best.cost:
                best = sol
    command, attitude = best.x[:3].copy(), best.x[3:].copy()
    residual = float(np.linalg.norm(steady_forces(model, command, attitude, v_r)))
    within = residual <= TRIM_TOLERANCE and abs(command[0]) <= act.thrust_max and \
        max(abs(command[1]), abs(command[2])) <= act.surface_max * (1.0 + 1e-9)
    return Trim(command=command, attitude=attitude, residual=residual, within_limits=bool(within))


def steady_trim_at_pitch(model: VehicleModel, path_velocity: np.ndarray, current: np.ndarray, theta: float, *,
                         surface_bound: float | None = None) -> tuple[Trim, float]:
    """The steady flight at a given pitch angle theta that keeps the path's horizontal
    velocity but lets the vehicle rise or sink: unknowns thrust, surfaces, roll, yaw and
    the earth-frame vertical speed w (m/s, down positive). Returns (trim, w); where no
    steady flight holds even the attitude, no controller can keep that pitch."""
    from scipy.optimize import least_squares

    act = model.params.actuators
    bound = act.surface_max if surface_bound is None else float(surface_bound)
    scale = max(1.0, float(model.params.W)) * 1e-3
    v_path = np.asarray(path_velocity, dtype=float)
    v_c = np.asarray(current, dtype=float)

    def forces(z: np.ndarray) -> np.ndarray:
        v_r = np.array([v_path[0], v_path[1], z[5]]) - v_c
        return steady_forces(model, z[:3], np.array([z[3], theta, z[4]]), v_r)

    speed = float(np.linalg.norm(v_path)) + float(np.linalg.norm(v_c))
    lower = np.array([-act.thrust_max, -bound, -bound, -_ATTITUDE_BOUNDS[0], -_ATTITUDE_BOUNDS[2], -speed])
    best = None
    for _, psi0 in _STARTS:
        for w0 in (-0.5 * speed, 0.0, 0.5 * speed):
            sol = least_squares(lambda z: forces(z) / scale, np.array([0.0, 0.0, 0.0, 0.0, psi0, w0]),
                                bounds=(lower, -lower), xtol=1e-14, ftol=1e-14, gtol=1e-14)
            if best is None or sol.cost < best.cost:
                best = sol
    z = best.x
    residual = float(np.linalg.norm(forces(z)))
    command = z[:3].copy()
    within = residual <= TRIM_TOLERANCE and abs(command[0]) <= act.thrust_max and \
        max(abs(command[1]), abs(command[2])) <= act.surface_max * (1.0 + 1e-9)
    return Trim(command=command, attitude=np.array([z[3], theta, z[4]]), residual=residual,
                within_limits=bool(within)), float(z[5])


def verdict(model: VehicleModel, trim: Trim) -> str:
    """Why a trim of the speed envelope (searched with the fins to
    :data:`ENVELOPE_SURFACE_BOUND`) is or is not a flight within the limits (:data:`VERDICTS`)."""
    act = model.params.actuators
    if trim.within_limits:
        return VERDICTS[0]
    if not trim.solved:  # the search's bounds stopped it: the thrust's own limit, or the fins at 60 deg
        if abs(trim.command[0]) >= act.thrust_max * (1.0 - 1e-9) and \
                max(abs(trim.command[1]), abs(trim.command[2])) < ENVELOPE_SURFACE_BOUND * (1.0 - 1e-6):
            return VERDICTS[4]
        return VERDICTS[5]
    stern, rudder = (abs(trim.command[k]) > act.surface_max * (1.0 + 1e-9) for k in (1, 2))
    return VERDICTS[3] if stern and rudder else VERDICTS[1] if stern else VERDICTS[2]


@dataclass(frozen=True, eq=False)
class SpeedBand:
    """A range of ground speeds along a path direction with one verdict (m/s), and the
    trims at its ends (the fins searched to :data:`ENVELOPE_SURFACE_BOUND`)."""

    low: float
    high: float
    verdict: str
    low_trim: Trim
    high_trim: Trim

    @property
    def holdable(self) -> bool:
        """The steady flight is within the limits across the band."""
        return self.verdict == VERDICTS[0]


def speed_envelope(model: VehicleModel, direction: np.ndarray, current: np.ndarray, *,
                   speeds: tuple[float, ...] = ENVELOPE_SPEEDS,
                   tolerance: float = ENVELOPE_TOLERANCE) -> list[SpeedBand]:
    """The bands of ground speed U along the unit ``direction`` (earth frame) in the constant
    ``current`` (m/s) with their verdicts: the steady trim at v_r = U t_p - v_c on the scanned
    ``speeds``, each change of verdict between two of them refined by bisection to
    ``tolerance`` (m/s). The bands cover speeds[0] to speeds[-1]; a band narrower than the
    scan's step can be missed."""
    t_p = np.asarray(direction, dtype=float)
    v_c = np.asarray(current, dtype=float)

    def trim_at(u: float, start: Trim | None) -> tuple[Trim, str]:
        trim = steady_trim(model, u * t_p - v_c, surface_bound=ENVELOPE_SURFACE_BOUND, start=start)
        return trim, verdict(model, trim)

    scanned = []
    previous = None
    for u in speeds:
        trim, what = trim_at(float(u), previous)
        scanned.append((float(u), trim, what))
        previous = trim if trim.solved else None
    bands: list[SpeedBand] = []
    low, low_trim, what = scanned[0]
    for (u0, trim0, what0), (u1, trim1, what1) in zip(scanned, scanned[1:]):
        if what1 == what0:
            continue
        a, b, trim_a, trim_b = u0, u1, trim0, trim1
        while b - a > tolerance:  # what0 at a, what1 at b
            mid = 0.5 * (a + b)
            trim_m, what_m = trim_at(mid, trim_a if trim_a.solved else None)
            if what_m == what0:
                a, trim_a = mid, trim_m
            else:
                b, trim_b = mid, trim_m
        bands.append(SpeedBand(low, a, what, low_trim, trim_a))
        low, low_trim, what = b, trim_b, what1
    bands.append(SpeedBand(low, scanned[-1][0], what, low_trim, scanned[-1][1]))
    return bands
