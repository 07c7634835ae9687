"""Kinematics of a marine craft in 6 DOF (paper eq. 3-5; Fossen 2011, ch. 2).

Conventions: NED earth frame, body frame x forward, y starboard, z down;
``eta = [x, y, z, phi, theta, psi]`` (m, m, m, rad, rad, rad) and
``nu = [u, v, w, p, q, r]`` (m/s, m/s, m/s, rad/s, rad/s, rad/s).
Euler angles in the zyx convention (Fossen eq. 2.18 and 2.29).

The Euler-angle transformation T(theta) is singular at theta = +/-90 deg; every
function that needs 1/cos(theta) raises :class:`KinematicSingularityError` there
instead of returning inf or NaN.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import KinematicSingularityError, number_text

#: Largest |pitch| at which the Euler-angle kinematics are used (rad). Near +/-90 deg
#: 1/cos(theta) grows without bound and a fixed-step integrator would step across the
#: singularity with meaningless roll and yaw rates, so 89 deg is the margin.
PITCH_LIMIT = math.radians(89.0)
#: Smallest |cos(theta)| accepted, cos(PITCH_LIMIT) (-).
COS_THETA_MIN = math.cos(PITCH_LIMIT)


def ssa(angle):
    """Smallest signed angle: map an angle (rad) to (-pi, pi] (Fossen eq. 9.?, ``ssa``).

    Works on floats and on numpy arrays.
    """
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def Smtrx(a: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix S(a) with S(a) b = a x b (Fossen eq. 2.11)."""
    return np.array([[0.0, -a[2], a[1]],
                     [a[2], 0.0, -a[0]],
                     [-a[1], a[0], 0.0]])


def check_pitch(theta: float) -> float:
    """Return cos(theta), or raise if the Euler-angle kinematics are singular there."""
    c = math.cos(theta)
    if not abs(c) > COS_THETA_MIN:  # also catches NaN
        theta = float(theta)
        deg = f" ({math.degrees(theta):.2f} deg)" if math.isfinite(theta) else ""
        raise KinematicSingularityError(
            f"Euler-angle kinematics: pitch theta = {number_text(theta)} rad{deg} is beyond the limit of "
            f"{math.degrees(PITCH_LIMIT):g} deg (singular at +/-90 deg)")
    return c


def rotation_rows(cphi: float, sphi: float, cth: float, sth: float, cpsi: float, spsi: float
                  ) -> tuple[float, float, float, float, float, float, float, float, float]:
    """The nine entries of R(Theta), row by row, from the sines and cosines (Fossen eq. 2.18)."""
    return (cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth,
            spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi,
            -sth, cth * sphi, cth * cphi)


def Rzyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation matrix R(Theta) from body to NED (Fossen eq. 2.18)."""
    return np.array(rotation_rows(math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                  math.cos(psi), math.sin(psi))).reshape(3, 3)


def Tzyx(phi: float, theta: float) -> np.ndarray:
    """Angular-velocity transformation T(Theta): Theta_dot = T omega (Fossen eq. 2.29).

    Raises KinematicSingularityError at theta = +/-90 deg.
    """
    cth = check_pitch(theta)
    cphi, sphi = math.cos(phi), math.sin(phi)
    tth = math.sin(theta) / cth
    return np.array([[1.0, sphi * tth, cphi * tth],
                     [0.0, cphi, -sphi],
                     [0.0, sphi / cth, cphi / cth]])


def Tzyx_inv(phi: float, theta: float) -> np.ndarray:
    """Closed-form inverse of T(Theta): omega = T^-1 Theta_dot (Fossen eq. 2.28)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, -sth],
                     [0.0, cphi, cth * sphi],
                     [0.0, -sphi, cth * cphi]])


def J(eta: np.ndarray) -> np.ndarray:
    """Kinematic transformation J(eta) = diag(R, T), eta_dot = J(eta) nu (paper eq. 3-4)."""
    out = np.zeros((6, 6))
    out[:3, :3] = Rzyx(eta[3], eta[4], eta[5])
    out[3:, 3:] = Tzyx(eta[3], eta[4])
    return out


def J_inv(eta: np.ndarray) -> np.ndarray:
    """Closed-form inverse J(eta)^-1 = diag(R^T, T^-1) (used in paper eq. 5 and 7).

    Defined for every eta, but J itself is singular at theta = +/-90 deg, so this
    raises there too: the earth-frame model of eq. 6-7 does not exist at that pitch.
    """
    check_pitch(eta[4])
    out = np.zeros((6, 6))
    out[:3, :3] = Rzyx(eta[3], eta[4], eta[5]).T
    out[3:, 3:] = Tzyx_inv(eta[3], eta[4])
    return out


def jacobians(eta: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """J(eta), J(eta)^-1 and J_dot(eta, nu) together, from one evaluation of the trigonometry.

    J_dot: R_dot = R S(omega) (Fossen eq. 2.56) and T_dot = dT/dphi phi_dot +
    dT/dtheta theta_dot, with [phi_dot, theta_dot, psi_dot] = T omega.
    """
    phi, theta = float(eta[3]), float(eta[4])
    cth = check_pitch(theta)  # raises at the Euler-angle limit
    cphi, sphi, sth = math.cos(phi), math.sin(phi), math.sin(theta)
    R = np.array(rotation_rows(cphi, sphi, cth, sth, math.cos(eta[5]), math.sin(eta[5]))).reshape(3, 3)
    tth, sec = sth / cth, 1.0 / cth
    T = np.array([[1.0, sphi * tth, cphi * tth], [0.0, cphi, -sphi], [0.0, sphi * sec, cphi * sec]])
    p, q, r = float(nu[3]), float(nu[4]), float(nu[5])
    phi_dot = p + (sphi * q + cphi * r) * tth
    theta_dot = cphi * q - sphi * r
    sec2 = sec * sec
    T_dot = np.array([[0.0, cphi * tth * phi_dot + sphi * sec2 * theta_dot,
                       -sphi * tth * phi_dot + cphi * sec2 * theta_dot],
                      [0.0, -sphi * phi_dot, -cphi * phi_dot],
                      [0.0, cphi * sec * phi_dot + sphi * sth * sec2 * theta_dot,
                       -sphi * sec * phi_dot + cphi * sth * sec2 * theta_dot]])
    Jm, Jinv, Jd = np.zeros((6, 6)), np.zeros((6, 6)), np.zeros((6, 6))
    Jm[:3, :3], Jm[3:, 3:] = R, T
    Jinv[:3, :3] = R.T
    Jinv[3:, 3:] = [[1.0, 0.0, -sth], [0.0, cphi, cth * sphi], [0.0, -sphi, cth * cphi]]
    Jd[:3, :3] = R @ np.array([[0.0, -r, q], [r, 0.0, -p], [-q, p, 0.0]])
    Jd[3:, 3:] = T_dot
    return Jm, Jinv, Jd


def J_dot(eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Time derivative of J(eta) along the motion (needed by C_eta, paper eq. 7)."""
    return jacobians(eta, nu)[2]


def eta_dot(eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Earth-frame velocity eta_dot = J(eta) nu (paper eq. 3)."""
    R = Rzyx(eta[3], eta[4], eta[5])
    T = Tzyx(eta[3], eta[4])
    return np.concatenate((R @ nu[:3], T @ nu[3:]))
