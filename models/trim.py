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
few starting attitudes (the multistart); the surfaces may be allowed beyond their limits
(``surface_bound``) to tell how far beyond the limit the flight would need them.

A warm start replaces the multistart where it solves the equations: one least-squares
start from a nearby trim (:func:`steady_trims`, continuation along a sequence of
velocities) or from the attitude that heads into the flow (:func:`flow_start`); only where
that start leaves a residual the full multistart runs. The trim is equivariant in yaw: the
restoring force g(eta) does not depend on psi, so the trim at a relative velocity turned by
d_psi about the vertical is the same commands at the heading psi + d_psi (what
:func:`turned_start` uses to carry a trim along a turning path).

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
from typing import Callable, Sequence

import numpy as np

from .dynamics import VehicleModel, m2c
from .kinematics import Rzyx

#: Residual (N, N m) below which a least-squares solution is a trim (-).
TRIM_TOLERANCE = 1e-6
#: Bound of the attitude search: |phi| <= 60 deg, |theta| <= 80 deg, |psi| <= 90 deg (rad).
_ATTITUDE_BOUNDS = (math.radians(60.0), math.radians(80.0), math.radians(90.0))
#: Starting pitch and yaw angles of the multistart (rad).
_STARTS = tuple((math.radians(th), math.radians(ps)) for th in (-30.0, 0.0, 30.0) for ps in (-40.0, 0.0, 40.0))
#: Least-squares starts of the full multistart (-).
MULTISTART_STARTS = len(_STARTS)
#: Distance kept from a bound by a start that is clipped into the box (rad, N).
_START_MARGIN = 1e-9
#: Residual (N, N m) at which the warm start's Newton iteration stops: well within TRIM_TOLERANCE.
_NEWTON_TOLERANCE = 1e-4 * TRIM_TOLERANCE
#: Residual evaluations the warm start's Newton iteration may take (-).
_NEWTON_EVALS = 40
#: Residual evaluations a warm start's Levenberg-Marquardt solve may take (-; it needs about 40 where it converges).
_LM_EVALS = 300
#: Relative step of the forward-difference Jacobian (-): about the square root of the float epsilon.
_FD_STEP = 1.5e-8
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
    starts: int = MULTISTART_STARTS  #: least-squares starts it took (1: a warm start that solved)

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


def _search_box(model: VehicleModel, surface_bound: float | None) -> tuple[np.ndarray, np.ndarray, float]:
    """Bounds of z = [T, delta_s, delta_r, phi, theta, psi] and the residual's scale (N)."""
    act = model.params.actuators
    bound = act.surface_max if surface_bound is None else float(surface_bound)
    scale = max(1.0, float(model.params.W)) * 1e-3  # N: balance the equations' sizes
    lower = np.array([-act.thrust_max, -bound, -bound, *(-a for a in _ATTITUDE_BOUNDS)])
    return lower, -lower, scale


def _least_squares(residual, z0: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """One bounded least-squares solve of ``residual`` from ``z0`` (scipy's trust-region reflective)."""
    from scipy.optimize import least_squares
    return least_squares(residual, z0, bounds=(lower, upper), xtol=1e-14, ftol=1e-14, gtol=1e-14)


def _judged(model: VehicleModel, z: np.ndarray, v_r: np.ndarray, starts: int) -> Trim:
    act = model.params.actuators
    command, attitude = z[:3].copy(), z[3:].copy()
    residual = float(np.linalg.norm(steady_forces(model, command, attitude, v_r)))
    within = residual <= TRIM_TOLERANCE and abs(command[0]) <= act.thrust_max and \
        max(abs(command[1]), abs(command[2])) <= act.surface_max * (1.0 + 1e-9)
    return Trim(command=command, attitude=attitude, residual=residual, within_limits=bool(within), starts=starts)


def flow_start(v_r: np.ndarray, *, backward: bool = False) -> np.ndarray:
    """A start [T, delta_s, delta_r, phi, theta, psi] for a trim at the relative velocity
    ``v_r`` (earth frame, m/s): no command, level in roll, the body x axis along the flow
    (theta = atan2(-w, |(u, v)|), psi = atan2(v, u); z down, so a sinking flight is nose
    down), or with ``backward`` against it (-theta, psi + pi: a vehicle moving tail first)."""
    v = np.asarray(v_r, dtype=float)
    theta, psi = math.atan2(-v[2], math.hypot(v[0], v[1])), math.atan2(v[1], v[0])
    if backward:
        theta, psi = -theta, math.remainder(psi + math.pi, 2.0 * math.pi)
    return np.array([0.0, 0.0, 0.0, 0.0, theta, psi])


def _heading(v: np.ndarray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def turned_start(trim: Trim, v_r_from: np.ndarray, v_r_to: np.ndarray) -> np.ndarray:
    """A start for the trim at ``v_r_to`` from the ``trim`` at ``v_r_from``: its commands and
    attitude with the heading turned as much as the flow's heading turned (yaw equivariance;
    exact when only the flow's direction in the horizontal plane changed)."""
    turn = math.remainder(_heading(np.asarray(v_r_to)) - _heading(np.asarray(v_r_from)), 2.0 * math.pi)
    return np.concatenate((trim.command, trim.attitude + np.array([0.0, 0.0, turn])))


def _fd_jacobian(residual: Callable[[np.ndarray], np.ndarray], z: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Forward-difference Jacobian of ``residual`` at ``z`` (where it is ``f``)."""
    jac = np.empty((f.size, z.size))
    for i in range(z.size):
        h = _FD_STEP * max(1.0, abs(float(z[i])))
        dz = z.copy()
        dz[i] += h
        jac[:, i] = (residual(dz) - f) / (dz[i] - z[i])
    return jac


def _newton(residual: Callable[[np.ndarray], np.ndarray], z: np.ndarray, jac: np.ndarray | None, tolerance: float
            ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Newton's method on the square system residual(z) = 0 from ``z``, with the Jacobian
    ``jac`` carried over from a nearby solution where given (a chord step while the residual
    keeps halving, the forward-difference Jacobian of the current point once it does not).
    Returns (root, the last Jacobian), or (None, None) where it does not reach ``tolerance``
    within :data:`_NEWTON_EVALS` evaluations."""
    f = residual(z)
    evals, fresh = 1, False
    if jac is None:
        jac, fresh = _fd_jacobian(residual, z, f), True
        evals += z.size
    while evals <= _NEWTON_EVALS:
        norm = float(np.linalg.norm(f))
        if norm <= tolerance:
            return z, jac
        try:
            trial = z - np.linalg.solve(jac, f)
        except np.linalg.LinAlgError:
            trial = None
        f_trial = None if trial is None else residual(trial)
        evals += trial is not None
        if f_trial is not None and np.all(np.isfinite(f_trial)) and np.linalg.norm(f_trial) <= 0.5 * norm:
            z, f = trial, f_trial
        elif fresh:
            break
        else:
            jac, fresh = _fd_jacobian(residual, z, f), True
            evals += z.size
    return None, None


def _in_box(z: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
    """``z`` with its angles wrapped to (-pi, pi] where it then lies in the search box; else None."""
    z = np.concatenate((z[:3], [math.remainder(float(a), 2.0 * math.pi) for a in z[3:]]))
    return z if np.all((z >= lower) & (z <= upper)) else None


def _steady_trim(model: VehicleModel, v_r: np.ndarray, surface_bound: float | None, starts: Sequence[np.ndarray],
                 jac: np.ndarray | None = None) -> tuple[Trim, np.ndarray | None]:
    """:func:`steady_trim`, and the Jacobian of the warm start's last Newton step (None:
    no Newton step solved); ``jac``: a Jacobian to start Newton's method from the first
    start with."""
    lower, upper, scale = _search_box(model, surface_bound)
    v_r = np.asarray(v_r, dtype=float)

    def residual(z: np.ndarray) -> np.ndarray:
        return steady_forces(model, z[:3], z[3:], v_r) / scale

    margin = _START_MARGIN * np.maximum(1.0, upper)
    for tried, start in enumerate(starts, 1):
        z0 = np.clip(np.asarray(start, dtype=float), lower + margin, upper - margin)
        root, found = _newton(residual, z0, jac if tried == 1 else None, _NEWTON_TOLERANCE / scale)
        if root is not None and (z := _in_box(root, lower, upper)) is not None:
            trim = _judged(model, z, v_r, tried)
            if trim.solved:
                return trim, found
        from scipy.optimize import least_squares  # Levenberg-Marquardt: where Newton's steps do not converge
        sol = least_squares(residual, z0, method="lm", x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14,
                            max_nfev=_LM_EVALS)
        if (z := _in_box(sol.x, lower, upper)) is not None:
            trim = _judged(model, z, v_r, tried)
            if trim.solved:
                return trim, None
    best = None
    for theta0, psi0 in _STARTS:
        sol = _least_squares(residual, np.array([0.0, 0.0, 0.0, 0.0, theta0, psi0]), lower, upper)
        if best is None or sol.cost < best.cost:
            best = sol
    return _judged(model, best.x, v_r, len(starts) + MULTISTART_STARTS), None


def steady_trim(model: VehicleModel, v_r: np.ndarray, *, surface_bound: float | None = None,
                starts: Sequence[np.ndarray] = ()) -> Trim:
    """The steady flight at the earth-frame relative velocity ``v_r`` (m/s).

    ``surface_bound`` (rad): the largest surface angle the search may use; the vehicle's
    own limit by default. With a larger bound the solution shows how much deflection the
    flight needs; ``within_limits`` always judges against the vehicle's own limits.

    Without ``starts`` the full multistart (:data:`MULTISTART_STARTS` starting attitudes,
    bounded least squares, the solution of least cost). With ``starts`` (each [T, delta_s,
    delta_r, phi, theta, psi], clipped into the search box; e.g. :func:`flow_start`,
    :func:`turned_start`) warm starts first, in order: from each, Newton's method on the six
    equations in six unknowns, then Levenberg-Marquardt where Newton does not converge; the
    first root that lies in the search box (angles taken modulo 2 pi) and solves the
    equations (residual within :data:`TRIM_TOLERANCE`) is the trim. Only where none gives
    one the full multistart runs.
    """
    return _steady_trim(model, v_r, surface_bound, starts)[0]


def warm_starts(v_r: np.ndarray, previous: tuple[Trim, np.ndarray] | None = None) -> list[np.ndarray]:
    """The warm starts of the trim at ``v_r`` (m/s): a ``previous`` (trim, its relative
    velocity) turned with the flow (:func:`turned_start`) where given, then the flow's own
    attitude forward and backward (:func:`flow_start`)."""
    own = [flow_start(v_r), flow_start(v_r, backward=True)]
    return own if previous is None else [turned_start(previous[0], previous[1], v_r), *own]


def steady_trims(model: VehicleModel, velocities: Sequence[np.ndarray], *,
                 surface_bound: float | None = None) -> list[Trim]:
    """:func:`steady_trim` at each relative velocity of a sequence (m/s) by continuation:
    from the last solved trim turned with the flow, Newton's method starting with that
    trim's Jacobian, then from the flow's attitude (:func:`warm_starts`); the full
    multistart only where no warm start solves."""
    trims: list[Trim] = []
    base: tuple[Trim, np.ndarray] | None = None
    jac = None
    for v in velocities:
        v = np.asarray(v, dtype=float)
        trim, found = _steady_trim(model, v, surface_bound, warm_starts(v, base), jac if base else None)
        if trim.solved:
            base = (trim, v)
            jac = found if found is not None else None
        trims.append(trim)
    return trims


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
        starts = () if start is None else (np.concatenate((start.command, start.attitude)),)
        trim = steady_trim(model, u * t_p - v_c, surface_bound=ENVELOPE_SURFACE_BOUND, starts=starts)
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
