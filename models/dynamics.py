"""6-DOF rigid-body and hydrodynamic model (paper eq. 1-2, 6-8, 32-33; Fossen 2011 ch. 3-8).

Body frame, relative velocity ``nu_r = nu - nu_c`` with ``nu_c = [R^T v_c^e, 0]``:

    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau

(Fossen eq. 10.2 and 8.?). With a current constant in the earth frame,
``nu_c_dot = [-omega x v_c^b, 0]``, so ``M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r
- D(nu_r) nu_r - g(eta) + M_A nu_c_dot`` with ``M = M_RB + M_A`` (eq. 2).

The damping ``D(nu_r) = -(U D_L + D_Q |nu_r|)`` holds the linear velocity derivatives
multiplied by the speed ``U = |(u_r, v_r, w_r)|`` and the quadratic (``nu_j |nu_j|``)
terms, as in the paper's eq. 2 and the prime system of its Table 3.

Control forces (the paper's ``tau = B f``, eq. 1) from ``f = [T, delta_s, delta_r]``:
thrust along body x, and for each surface ``u_r |u_r| (C_d delta + C_dd h(delta))`` with
``h(delta) = delta |delta|`` in Y, Z, K, M, N and ``h(delta) = delta^2`` in X (drag is even
in the deflection). ``B`` is the Jacobian of this map; it grows with ``u_r |u_r|``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .kinematics import J_dot, J_inv, Rzyx, Smtrx, Tzyx
from .parameters import VehicleParameters, parse_coefficient_name


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (cheaper than ``np.cross`` for one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1],
                     a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def m2c(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Coriolis-centripetal matrix C(nu) from a 6x6 mass matrix (Fossen eq. 3.46 / 6.43).

    C(nu) = [[0, -S(M11 nu1 + M12 nu2)], [-S(M11 nu1 + M12 nu2), -S(M21 nu1 + M22 nu2)]],
    skew-symmetric for every nu, so that nu^T C(nu) nu = 0.
    """
    M = 0.5 * (M + M.T)
    nu1, nu2 = nu[:3], nu[3:]
    S1 = Smtrx(M[:3, :3] @ nu1 + M[:3, 3:] @ nu2)
    S2 = Smtrx(M[3:, :3] @ nu1 + M[3:, 3:] @ nu2)
    C = np.zeros((6, 6))
    C[:3, 3:] = -S1
    C[3:, :3] = -S1
    C[3:, 3:] = -S2
    return C


def coriolis_force(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(nu) nu for C = m2c(M, nu), without forming the matrix.

    With p = M nu: C(nu) nu = [omega x p1, v x p1 + omega x p2] (Kirchhoff's equations).
    M must be symmetric.
    """
    p = M @ nu
    v, omega = nu[:3], nu[3:]
    p1, p2 = p[:3], p[3:]
    return np.concatenate((cross(omega, p1), cross(v, p1) + cross(omega, p2)))


@dataclass(frozen=True, eq=False)
class VehicleModel:
    """Matrices of the 6-DOF model built once from a :class:`VehicleParameters`.

    Arrays are read-only. Build with :meth:`from_parameters`.
    """

    params: VehicleParameters
    M_RB: np.ndarray     #: rigid-body mass matrix (Fossen eq. 3.44)
    M_A: np.ndarray      #: added mass matrix, symmetric
    M: np.ndarray        #: M_RB + M_A (eq. 2)
    M_inv: np.ndarray    #: M^-1
    M_A_C: np.ndarray    #: the added mass that C_A is built from (zero if the set excludes C_A)
    M_C: np.ndarray      #: M_RB + M_A_C: C(nu) = m2c(M_C, nu) when there is no current
    D_L: np.ndarray      #: linear derivatives per unit speed: D(nu) contains -U D_L
    D_Q: np.ndarray      #: quadratic terms: D(nu)_ij contains -D_Q_ij |nu_j|
    C_lin: np.ndarray    #: 6x2 linear surface coefficients (per u|u|)
    C_odd: np.ndarray    #: 6x2 coefficients of delta|delta| (rows Y..N)
    C_even: np.ndarray   #: 6x2 coefficients of delta^2 (row X)

    @classmethod
    def from_parameters(cls, p: VehicleParameters) -> "VehicleModel":
        r_G = np.asarray(p.r_G)
        S_G = Smtrx(r_G)
        I_o = np.asarray(p.I_g) - p.m * S_G @ S_G  # parallel-axis theorem (Fossen eq. 3.37)
        M_RB = np.zeros((6, 6))
        M_RB[:3, :3] = p.m * np.eye(3)
        M_RB[:3, 3:] = -p.m * S_G
        M_RB[3:, :3] = p.m * S_G
        M_RB[3:, 3:] = I_o

        M_A = np.zeros((6, 6))
        given = np.zeros((6, 6), dtype=bool)
        for name, value in p.added_mass.items():
            i, j, _ = parse_coefficient_name("added_mass", name)
            M_A[i, j] = -value
            given[i, j] = True
        for i in range(6):
            for j in range(i + 1, 6):
                if given[i, j] and given[j, i]:
                    if not math.isclose(M_A[i, j], M_A[j, i], rel_tol=1e-6, abs_tol=1e-9):
                        raise ParameterError(
                            f"{p.name}: added mass must be symmetric: entries ({i},{j}) = "
                            f"{-M_A[i, j]} and ({j},{i}) = {-M_A[j, i]} differ")
                elif given[i, j]:
                    M_A[j, i] = M_A[i, j]
                elif given[j, i]:
                    M_A[i, j] = M_A[j, i]
        M = M_RB + M_A
        if np.linalg.eigvalsh(0.5 * (M + M.T)).min() <= 0:
            raise ParameterError(f"{p.name}: M = M_RB + M_A is not positive definite")

        D_L = np.zeros((6, 6))
        for name, value in p.linear.items():
            i, j, _ = parse_coefficient_name("linear", name)
            D_L[i, j] += value
        D_Q = np.zeros((6, 6))
        for name, value in p.quadratic.items():
            i, j, _ = parse_coefficient_name("quadratic", name)
            D_Q[i, j] += value
        C_lin, C_odd, C_even = np.zeros((6, 2)), np.zeros((6, 2)), np.zeros((6, 2))
        for name, value in p.control.items():
            i, s, quad = parse_coefficient_name("control", name)
            target = C_lin if not quad else (C_even if i == 0 else C_odd)
            target[i, s] += value
        return cls(params=p, M_RB=_readonly(M_RB), M_A=_readonly(M_A), M=_readonly(M),
                   M_inv=_readonly(np.linalg.inv(M)),
                   M_A_C=_readonly(M_A if p.added_mass_coriolis else np.zeros((6, 6))),
                   M_C=_readonly(M_RB + (M_A if p.added_mass_coriolis else 0.0)), D_L=_readonly(D_L), D_Q=_readonly(D_Q),
                   C_lin=_readonly(C_lin), C_odd=_readonly(C_odd), C_even=_readonly(C_even))

    # ------------------------------------------------------------------ terms
    def damping_matrix(self, nu_r: np.ndarray) -> np.ndarray:
        """D(nu_r) = -(U D_L + D_Q |nu_r|), U = |(u_r, v_r, w_r)| (paper eq. 2)."""
        U = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2)
        return -(U * self.D_L + self.D_Q * np.abs(nu_r))

    def damping_force(self, nu_r: np.ndarray) -> np.ndarray:
        """D(nu_r) nu_r, the damping force on the left-hand side of eq. 1."""
        U = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2)
        return -(U * (self.D_L @ nu_r) + self.D_Q @ (np.abs(nu_r) * nu_r))

    def restoring_force(self, eta: np.ndarray) -> np.ndarray:
        """g(eta): gravity and buoyancy in the body frame (Fossen eq. 4.6)."""
        p = self.params
        W, B = p.W, p.B
        xg, yg, zg = p.r_G
        xb, yb, zb = p.r_B
        cphi, sphi = math.cos(eta[3]), math.sin(eta[3])
        cth, sth = math.cos(eta[4]), math.sin(eta[4])
        return np.array([
            (W - B) * sth,
            -(W - B) * cth * sphi,
            -(W - B) * cth * cphi,
            -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi,
            (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi,
            -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth])

    def potential_energy(self, eta: np.ndarray) -> float:
        """Potential of gravity and buoyancy, V = -W z_CG + B z_CB in NED (J)."""
        p = self.params
        R3 = Rzyx(eta[3], eta[4], eta[5])[2]
        return -p.W * (eta[2] + R3 @ np.asarray(p.r_G)) + p.B * (eta[2] + R3 @ np.asarray(p.r_B))

    def coriolis_matrix(self, nu: np.ndarray, nu_r: np.ndarray | None = None) -> np.ndarray:
        """C(nu) = C_RB(nu) + C_A(nu_r) (eq. 2; nu_r = nu without current)."""
        if nu_r is None:
            return m2c(self.M_C, nu)  # m2c is linear in the mass matrix
        return m2c(self.M_RB, nu) + m2c(self.M_A_C, nu_r)

    def control_force(self, u_r: float, f: np.ndarray) -> np.ndarray:
        """tau from f = [T, delta_s, delta_r] at surge speed u_r (the paper's B f, eq. 1)."""
        q = u_r * abs(u_r)
        d = f[1:3]
        tau = q * (self.C_lin @ d + self.C_odd @ (d * np.abs(d)) + self.C_even @ (d * d))
        tau[0] += f[0]
        return tau

    def control_jacobian(self, u_r: float, f: np.ndarray) -> np.ndarray:
        """B = d tau / d f (6x3) at surge speed u_r and command f."""
        q = u_r * abs(u_r)
        d = f[1:3]
        B = np.zeros((6, 3))
        B[0, 0] = 1.0
        B[:, 1:] = q * (self.C_lin + self.C_odd * (2.0 * np.abs(d)) + self.C_even * (2.0 * d))
        return B

    def acceleration(self, eta: np.ndarray, nu: np.ndarray, tau: np.ndarray,
                     v_c_e: np.ndarray | None = None, R: np.ndarray | None = None) -> np.ndarray:
        """nu_dot of the body-frame equations of motion (eq. 1 with eq. 32-33).

        ``tau`` is the total external force (control plus disturbance), ``v_c_e`` the
        current velocity in the earth frame (constant over the step), or None; ``R`` is
        R(Theta) of eta if the caller has it already.
        """
        if v_c_e is None:
            nu_r = nu
            rhs = tau - coriolis_force(self.M_C, nu)
        else:
            if R is None:
                R = Rzyx(eta[3], eta[4], eta[5])
            v_c_b = R.T @ v_c_e
            nu_r = nu.copy()
            nu_r[:3] -= v_c_b
            nu_c_dot = np.zeros(6)
            nu_c_dot[:3] = -cross(nu[3:], v_c_b)
            rhs = (tau - coriolis_force(self.M_RB, nu) - coriolis_force(self.M_A_C, nu_r)
                   + self.M_A @ nu_c_dot)
        rhs -= self.damping_force(nu_r) + self.restoring_force(eta)
        return self.M_inv @ rhs


@dataclass(frozen=True, eq=False)
class EarthFrameTerms:
    """The earth-frame model of eq. 6-7 at one (eta, nu), for the model-based controllers."""

    J: np.ndarray
    J_inv: np.ndarray
    M_eta: np.ndarray   #: J^-T M J^-1
    C_eta: np.ndarray   #: J^-T (C(nu) - M J^-1 J_dot) J^-1
    D_eta: np.ndarray   #: J^-T D(nu) J^-1
    g_eta: np.ndarray   #: J^-T g(eta)
    eta_dot: np.ndarray  #: J nu


def earth_frame_terms(model: VehicleModel, eta: np.ndarray, nu: np.ndarray) -> EarthFrameTerms:
    """M_eta, C_eta, D_eta, g_eta of eq. 7 at the measured state (no current: nu_r = nu)."""
    Jinv = J_inv(eta)  # raises at theta = +/-90 deg
    Jm = np.zeros((6, 6))
    Jm[:3, :3] = Rzyx(eta[3], eta[4], eta[5])
    Jm[3:, 3:] = Tzyx(eta[3], eta[4])
    JinvT = Jinv.T
    M_Jinv = model.M @ Jinv
    C = model.coriolis_matrix(nu)
    return EarthFrameTerms(
        J=Jm, J_inv=Jinv,
        M_eta=JinvT @ M_Jinv,
        C_eta=JinvT @ (C - M_Jinv @ J_dot(eta, nu)) @ Jinv,
        D_eta=JinvT @ model.damping_matrix(nu) @ Jinv,
        g_eta=JinvT @ model.restoring_force(eta),
        eta_dot=Jm @ nu)
