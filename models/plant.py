"""The vehicle plant: 6-DOF dynamics, kinematics and actuators integrated together.

State ``x = [eta (6), nu (6), a (3)]`` (SI): earth-fixed position and Euler angles,
body velocities, actuator states [T, delta_s, delta_r]. Over one step of length h the
command, the earth-frame current and the disturbance force are held constant
(zero-order hold) and the state advances by one RK4 step (design §3).
"""
from __future__ import annotations


import math

import numpy as np

from .actuators import actuator_rate, is_ideal, saturate
from .dynamics import VehicleModel
from .errors import NonFiniteError, number_text
from .integrator import rk4_step
from .kinematics import Rzyx, Tzyx, check_pitch, rotation_rows

STATE_SIZE = 15
ETA = slice(0, 6)
NU = slice(6, 12)
ACT = slice(12, 15)


def initial_state(eta0: np.ndarray, nu0: np.ndarray, a0: np.ndarray | None = None) -> np.ndarray:
    """Assemble the plant state from initial eta, nu and (optionally) actuator states."""
    x = np.zeros(STATE_SIZE)
    x[ETA] = eta0
    x[NU] = nu0
    if a0 is not None:
        x[ACT] = a0
    check_finite("initial state", x)
    return x


def check_finite(what: str, values: np.ndarray) -> None:
    """Raise :class:`NonFiniteError` naming ``what`` and the first bad index."""
    values = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(values)):
        bad = int(np.flatnonzero(~np.isfinite(values))[0])
        raise NonFiniteError(f"{what}[{bad}] = {number_text(values[bad])}: must be finite")


def derivative(model: VehicleModel, x: np.ndarray, c_sat: np.ndarray,
               v_c_e: np.ndarray | None, tau_d: np.ndarray | None) -> np.ndarray:
    """x_dot of the plant: eta_dot = J(eta) nu (eq. 3), nu_dot (eq. 1, 33), a_dot.

    Computed in plain floats (this is the innermost loop of every run).
    """
    _, _, _, phi, theta, psi, u, v, w, p, q, r, thrust, d_s, d_r = x.tolist()
    cth = check_pitch(theta)  # raises at theta beyond the Euler-angle limit
    cphi, sphi, sth = math.cos(phi), math.sin(phi), math.sin(theta)
    R = rotation_rows(cphi, sphi, cth, sth, math.cos(psi), math.sin(psi))
    current = None if v_c_e is None else v_c_e.tolist()
    u_r = u if current is None else u - (R[0] * current[0] + R[3] * current[1] + R[6] * current[2])
    tau = model.control_force_floats(u_r, thrust, d_s, d_r)
    if tau_d is not None:
        tau = [a + b for a, b in zip(tau, tau_d.tolist())]
    rows = None if current is None else (R[0:3], R[3:6], R[6:9])
    nu_dot = model.acceleration_floats(phi, theta, (u, v, w, p, q, r), tau, current, rows)
    a = actuator_rate((thrust, d_s, d_r), c_sat, model.params.actuators)
    sq_cr = sphi * q + cphi * r
    return np.array([
        R[0] * u + R[1] * v + R[2] * w,
        R[3] * u + R[4] * v + R[5] * w,
        R[6] * u + R[7] * v + R[8] * w,
        p + sq_cr * sth / cth,            # T(Theta) omega (Fossen eq. 2.29)
        cphi * q - sphi * r,
        sq_cr / cth,
        *nu_dot, *a])


def step(model: VehicleModel, x: np.ndarray, cmd: np.ndarray, h: float,
         v_c_e: np.ndarray | None = None, tau_d: np.ndarray | None = None) -> np.ndarray:
    """Advance the plant state by one RK4 step of length h; returns a new state.

    ``cmd`` = [T, delta_s, delta_r] (N, rad, rad) is saturated here; ``v_c_e`` is the
    earth-frame current (m/s), ``tau_d`` a body-frame disturbance force/moment (N, N m).
    """
    check_finite("command", cmd)
    if v_c_e is not None:
        check_finite("current velocity", v_c_e)
    if tau_d is not None:
        check_finite("disturbance", tau_d)
    act = model.params.actuators
    c_sat = saturate(np.asarray(cmd, dtype=float), act)
    x0 = np.array(x, dtype=float)
    ideal = is_ideal(act)
    if ideal.any():
        x0[12:15][ideal] = c_sat[ideal]
    x1 = rk4_step(lambda s: derivative(model, s, c_sat, v_c_e, tau_d), x0, h)
    if not np.all(np.isfinite(x1)):
        raise NonFiniteError("vehicle state diverged (non-finite after the integration step)")
    return x1


#: RK4's stability limit on the negative real axis, |lambda h| <= 2.785 (-).
RK4_STABILITY_LIMIT = 2.785
#: Surge speeds at which the plant is linearised for its stable step (m/s): at rest and at
#: twice the shipped vehicles' cruise speed (the damping, so the fastest rate, grows with speed).
STABILITY_SPEEDS = (0.0, 3.0)
#: Relative perturbation of the numerical Jacobian (-).
_JACOBIAN_STEP = 1e-6


def stable_step(model: VehicleModel) -> float:
    """The largest RK4 step (s) that is stable for the plant linearised about straight runs
    at :data:`STABILITY_SPEEDS` with the actuators at rest: 2.785 / max |eigenvalue| of
    the Jacobian of :func:`derivative` (central differences). The actuator lags are the
    fastest modes of the shipped vehicles (1/0.2 s and 1/0.05 s). ``inf`` where the
    linearisation is not finite (parameters the integration refuses anyway)."""
    fastest = 0.0
    zero = np.zeros(3)
    for speed in STABILITY_SPEEDS:
        x = initial_state(np.zeros(6), np.array([speed, 0.0, 0.0, 0.0, 0.0, 0.0]))
        jacobian = np.empty((STATE_SIZE, STATE_SIZE))
        for i in range(STATE_SIZE):
            dx = np.zeros(STATE_SIZE)
            dx[i] = _JACOBIAN_STEP * max(1.0, abs(x[i]))
            jacobian[:, i] = (derivative(model, x + dx, zero, None, None)
                              - derivative(model, x - dx, zero, None, None)) / (2.0 * dx[i])
        if not np.all(np.isfinite(jacobian)):
            return math.inf
        fastest = max(fastest, float(np.max(np.abs(np.linalg.eigvals(jacobian)))))
    return RK4_STABILITY_LIMIT / fastest if fastest > 0.0 else math.inf


def outputs_eta_dot(x: np.ndarray) -> np.ndarray:
    """eta_dot = J(eta) nu of a plant state."""
    eta, nu = x[ETA], x[NU]
    return np.concatenate((Rzyx(eta[3], eta[4], eta[5]) @ nu[:3], Tzyx(eta[3], eta[4]) @ nu[3:]))


def kinetic_energy(model: VehicleModel, x: np.ndarray) -> float:
    """Kinetic energy 1/2 nu^T M nu, rigid body plus added mass (J)."""
    nu = x[NU]
    return 0.5 * float(nu @ model.M @ nu)


def total_energy(model: VehicleModel, x: np.ndarray) -> float:
    """Kinetic plus potential energy of a plant state (J); conserved without damping."""
    return kinetic_energy(model, x) + model.potential_energy(x[ETA])


__all__ = ["STATE_SIZE", "ETA", "NU", "ACT", "initial_state", "check_finite", "derivative",
           "step", "outputs_eta_dot", "kinetic_energy", "total_energy"]
