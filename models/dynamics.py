"""6-DOF rigid-body and hydrodynamic model (paper eq. 1-2, 6-8, 32-33; Fossen 2011 ch. 3-8).

Body frame, relative velocity ``nu_r = nu - nu_c`` with ``nu_c = [R^T v_c^e, 0]``:

    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau

(Fossen eq. 10.2 and 8.?). With a current constant in the earth frame,
``nu_c_dot = [-omega x v_c^b, 0]``, so ``M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r
- D(nu_r) nu_r - g(eta) + M_A nu_c_dot`` with ``M = M_RB + M_A`` (eq. 2).

The damping ``D(nu_r) = -(U D_L + D_Q |nu_r| + D_P(nu_r))`` holds the linear velocity
derivatives multiplied by the speed ``U = |(u_r, v_r, w_r)|`` and the quadratic
(``nu_j |nu_j|``) terms, as in the paper's eq. 2 and the prime system of its Table 3,
and, for sets that have them, the product terms ``F_ab nu_a nu_b`` (``D_P[i, b]`` holds
``F_ab nu_a``): Prestero's (2001) body lift ``Y_uv u v``, cross-flow and added-mass cross
terms ``X_wq w q``, ``M_rp r p``.

Control forces (the paper's ``tau = B f``, eq. 1) from ``f = [T, delta_s, delta_r]``:
thrust along ``thrust_axis = [1, 0, 0, l_K, 0, 0]`` (body x; ``l_K`` the propeller roll
moment per unit thrust, 0 for the flat-fish vehicle), and for each surface
``u_r |u_r| (C_d delta + C_dd h(delta))`` with ``h(delta) = delta |delta|`` in Y, Z, K, M, N and ``h(delta) = delta^2`` in X (drag is even
in the deflection). ``B`` is the Jacobian of this map; it grows with ``u_r |u_r|``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .errors import ParameterError
from .kinematics import Rzyx, Smtrx, jacobians
from .parameters import VehicleParameters, parse_coefficient_name, product_indices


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


def _flat(M: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(M).ravel())


def _mv6(m: tuple[float, ...], x: Sequence[float]) -> list[float]:
    """The 6x6 matrix m (row-major, flat) times x, in plain floats (unrolled: hot path)."""
    x0, x1, x2, x3, x4, x5 = x
    (a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5, c0, c1, c2, c3, c4, c5,
     d0, d1, d2, d3, d4, d5, e0, e1, e2, e3, e4, e5, f0, f1, f2, f3, f4, f5) = m
    return [a0 * x0 + a1 * x1 + a2 * x2 + a3 * x3 + a4 * x4 + a5 * x5,
            b0 * x0 + b1 * x1 + b2 * x2 + b3 * x3 + b4 * x4 + b5 * x5,
            c0 * x0 + c1 * x1 + c2 * x2 + c3 * x3 + c4 * x4 + c5 * x5,
            d0 * x0 + d1 * x1 + d2 * x2 + d3 * x3 + d4 * x4 + d5 * x5,
            e0 * x0 + e1 * x1 + e2 * x2 + e3 * x3 + e4 * x4 + e5 * x5,
            f0 * x0 + f1 * x1 + f2 * x2 + f3 * x3 + f4 * x4 + f5 * x5]


def _coriolis(m: tuple[float, ...], u: float, v: float, w: float, p: float, q: float, r: float) -> list[float]:
    """C(nu) nu = [omega x p1, v x p1 + omega x p2] with p = M nu (Kirchhoff), in floats."""
    P0, P1, P2, P3, P4, P5 = _mv6(m, (u, v, w, p, q, r))
    return [q * P2 - r * P1, r * P0 - p * P2, p * P1 - q * P0,
            v * P2 - w * P1 + q * P5 - r * P4, w * P0 - u * P2 + r * P3 - p * P5,
            u * P1 - v * P0 + p * P4 - q * P3]


@dataclass(frozen=True)
class _Kernel:
    """The model's matrices as plain-float tuples, for the plant's inner loop."""

    M_inv: tuple[float, ...]
    M_C: tuple[float, ...]
    M_RB: tuple[float, ...]
    M_A_C: tuple[float, ...]
    M_A_lin: tuple[tuple[float, float, float], ...]   #: rows of M_A[:, :3]
    linear: tuple[tuple[int, int, float], ...]        #: (i, j, D_L[i, j]) non-zero
    quadratic: tuple[tuple[int, int, float], ...]     #: (i, j, D_Q[i, j]) non-zero
    products: tuple[tuple[int, int, int, float], ...]  #: (i, a, b, F_ab): F_ab nu_a nu_b
    thrust_roll_arm: float                            #: l_K of thrust_axis
    surfaces: tuple[tuple[int, float, float, float, float, float, float], ...]
    #: per force row i with surface terms: (i, lin_s, lin_r, odd_s, odd_r, even_s, even_r)


def _kernel(M_inv, M_C, M_RB, M_A_C, M_A, D_L, D_Q, products, arm, C_lin, C_odd, C_even) -> _Kernel:
    def nonzero(D):
        return tuple((i, j, float(D[i, j])) for i in range(6) for j in range(6) if D[i, j] != 0.0)
    surfaces = tuple((i, *(float(v) for v in (C_lin[i, 0], C_lin[i, 1], C_odd[i, 0], C_odd[i, 1],
                                              C_even[i, 0], C_even[i, 1])))
                     for i in range(6) if np.any(C_lin[i]) or np.any(C_odd[i]) or np.any(C_even[i]))
    return _Kernel(M_inv=_flat(M_inv), M_C=_flat(M_C), M_RB=_flat(M_RB), M_A_C=_flat(M_A_C),
                   M_A_lin=tuple(tuple(float(v) for v in M_A[i, :3]) for i in range(6)),
                   linear=nonzero(D_L), quadratic=nonzero(D_Q), products=products,
                   thrust_roll_arm=float(arm), surfaces=surfaces)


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
    C_all: np.ndarray = None  #: [C_lin, C_odd, C_even] side by side (6x6), for the mapping
    thrust_axis: np.ndarray = None  #: tau per unit thrust, [1, 0, 0, l_K, 0, 0]
    kernel: _Kernel = None  #: the same matrices as float tuples (built by from_parameters)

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
        products = tuple((*product_indices(name), float(value)) for name, value in p.products.items()
                         if value != 0.0)
        thrust_axis = np.zeros(6)
        thrust_axis[0], thrust_axis[3] = 1.0, p.thrust_roll_arm
        C_lin, C_odd, C_even = np.zeros((6, 2)), np.zeros((6, 2)), np.zeros((6, 2))
        for name, value in p.control.items():
            i, s, quad = parse_coefficient_name("control", name)
            target = C_lin if not quad else (C_even if i == 0 else C_odd)
            target[i, s] += value
        M_A_C = M_A if p.added_mass_coriolis else np.zeros((6, 6))
        M_inv = np.linalg.inv(M)
        return cls(params=p, M_RB=_readonly(M_RB), M_A=_readonly(M_A), M=_readonly(M),
                   M_inv=_readonly(M_inv), M_A_C=_readonly(M_A_C), M_C=_readonly(M_RB + M_A_C),
                   D_L=_readonly(D_L), D_Q=_readonly(D_Q),
                   C_lin=_readonly(C_lin), C_odd=_readonly(C_odd), C_even=_readonly(C_even),
                   C_all=_readonly(np.hstack((C_lin, C_odd, C_even))),
                   thrust_axis=_readonly(thrust_axis),
                   kernel=_kernel(M_inv, M_RB + M_A_C, M_RB, M_A_C, M_A, D_L, D_Q, products,
                                  p.thrust_roll_arm, C_lin, C_odd, C_even))

    # ------------------------------------------------------------------ terms
    def damping_matrix(self, nu_r: np.ndarray) -> np.ndarray:
        """D(nu_r) = -(U D_L + D_Q |nu_r| + D_P(nu_r)), U = |(u_r, v_r, w_r)| (paper eq. 2).

        A product term F_ab nu_a nu_b enters as D[i, b] = -F_ab nu_a.
        """
        U = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2)
        D = -(U * self.D_L + self.D_Q * np.abs(nu_r))
        for i, a, b, c in self.kernel.products:  # (i, a, b, F_ab): F_ab nu_a nu_b
            D[i, b] -= c * nu_r[a]
        return D

    def damping_force(self, nu_r: np.ndarray) -> np.ndarray:
        """D(nu_r) nu_r, the damping force on the left-hand side of eq. 1."""
        U = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2)
        d = -(U * (self.D_L @ nu_r) + self.D_Q @ (np.abs(nu_r) * nu_r))
        for i, a, b, c in self.kernel.products:
            d[i] -= c * nu_r[a] * nu_r[b]
        return d

    def restoring_force(self, eta: np.ndarray) -> np.ndarray:
        """g(eta): gravity and buoyancy in the body frame (Fossen eq. 4.6)."""
        return np.array(self._restoring(math.cos(eta[3]), math.sin(eta[3]), math.cos(eta[4]), math.sin(eta[4])))

    def _restoring(self, cphi: float, sphi: float, cth: float, sth: float) -> list[float]:
        p = self.params
        W, B = p.W, p.B
        xg, yg, zg = p.r_G
        xb, yb, zb = p.r_B
        return [(W - B) * sth,
                -(W - B) * cth * sphi,
                -(W - B) * cth * cphi,
                -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi,
                (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi,
                -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth]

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
        return q * (self.C_lin @ d + self.C_odd @ (d * np.abs(d)) + self.C_even @ (d * d)) \
            + f[0] * self.thrust_axis

    def control_jacobian(self, u_r: float, f: np.ndarray) -> np.ndarray:
        """B = d tau / d f (6x3) at surge speed u_r and command f."""
        q = u_r * abs(u_r)
        d = f[1:3]
        B = np.zeros((6, 3))
        B[:, 0] = self.thrust_axis
        B[:, 1:] = q * (self.C_lin + self.C_odd * (2.0 * np.abs(d)) + self.C_even * (2.0 * d))
        return B

    def acceleration(self, eta: np.ndarray, nu: np.ndarray, tau: np.ndarray,
                     v_c_e: np.ndarray | None = None, R: np.ndarray | None = None) -> np.ndarray:
        """nu_dot of the body-frame equations of motion (eq. 1 with eq. 32-33).

        ``tau`` is the total external force (control plus disturbance), ``v_c_e`` the
        current velocity in the earth frame (constant over the step), or None; ``R`` is
        R(Theta) of eta if the caller has it already.
        """
        if v_c_e is not None and R is None:
            R = Rzyx(eta[3], eta[4], eta[5])
        return np.array(self.acceleration_floats(
            float(eta[3]), float(eta[4]), nu.tolist(), tau.tolist(),
            None if v_c_e is None else v_c_e.tolist(), None if R is None else R.tolist()))

    def acceleration_floats(self, phi: float, theta: float, nu: Sequence[float], tau: Sequence[float],
                            v_c_e: Sequence[float] | None, R: Sequence[Sequence[float]] | None) -> list[float]:
        """:meth:`acceleration` in plain floats (the plant's inner loop): the same equations,

            M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta) + M_A nu_c_dot,

        with C(nu) nu in Kirchhoff's form and
        D(nu_r) nu_r = -(U D_L nu_r + D_Q |nu_r| nu_r + sum F_ab nu_a nu_b).
        """
        k = self.kernel
        u, v, w, p, q, r = nu
        if v_c_e is None:
            ur, vr, wr = u, v, w
            coriolis = _coriolis(k.M_C, u, v, w, p, q, r)
            rhs = [tau[i] - coriolis[i] for i in range(6)]
        else:
            cx, cy, cz = v_c_e
            bx = R[0][0] * cx + R[1][0] * cy + R[2][0] * cz  # v_c^b = R^T v_c^e
            by = R[0][1] * cx + R[1][1] * cy + R[2][1] * cz
            bz = R[0][2] * cx + R[1][2] * cy + R[2][2] * cz
            ur, vr, wr = u - bx, v - by, w - bz
            c_rb = _coriolis(k.M_RB, u, v, w, p, q, r)
            c_a = _coriolis(k.M_A_C, ur, vr, wr, p, q, r)
            nx, ny, nz = r * by - q * bz, p * bz - r * bx, q * bx - p * by  # nu_c_dot = -omega x v_c^b
            rhs = [tau[i] - c_rb[i] - c_a[i] + k.M_A_lin[i][0] * nx + k.M_A_lin[i][1] * ny
                   + k.M_A_lin[i][2] * nz for i in range(6)]
        U = math.sqrt(ur * ur + vr * vr + wr * wr)
        nr = (ur, vr, wr, p, q, r)
        for i, j, c in k.linear:
            rhs[i] += c * U * nr[j]
        for i, j, c in k.quadratic:
            rhs[i] += c * abs(nr[j]) * nr[j]
        for i, a, b, c in k.products:
            rhs[i] += c * nr[a] * nr[b]
        g = self._restoring(math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta))
        return _mv6(k.M_inv, [rhs[i] - g[i] for i in range(6)])

    def control_force_floats(self, u_r: float, thrust: float, d_s: float, d_r: float) -> list[float]:
        """:meth:`control_force` in plain floats."""
        qq = u_r * abs(u_r)
        tau = [0.0] * 6
        tau[0] = thrust
        tau[3] = self.kernel.thrust_roll_arm * thrust
        for i, ls, lr, os_, or_, es, er in self.kernel.surfaces:
            tau[i] += qq * (ls * d_s + lr * d_r + os_ * d_s * abs(d_s) + or_ * d_r * abs(d_r)
                            + es * d_s * d_s + er * d_r * d_r)
        return tau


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


def earth_frame_terms(model: VehicleModel, eta: np.ndarray, nu: np.ndarray,
                      kinematics: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> EarthFrameTerms:
    """M_eta, C_eta, D_eta, g_eta of eq. 7 at the measured state (no current: nu_r = nu).

    ``kinematics`` is (J, J^-1, J_dot) of this state if the caller has it already.
    """
    Jm, Jinv, Jd = jacobians(eta, nu) if kinematics is None else kinematics  # raises at the pitch limit
    JinvT = Jinv.T
    M_Jinv = model.M @ Jinv
    C = model.coriolis_matrix(nu)
    return EarthFrameTerms(
        J=Jm, J_inv=Jinv,
        M_eta=JinvT @ M_Jinv,
        C_eta=JinvT @ (C - M_Jinv @ Jd) @ Jinv,
        D_eta=JinvT @ model.damping_matrix(nu) @ Jinv,
        g_eta=JinvT @ model.restoring_force(eta),
        eta_dot=Jm @ nu)
