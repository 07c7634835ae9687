"""What the model-based laws (the MBC, eq. 13, and the SMC, eq. 29) evaluate of the vehicle
model at the measured state, in plain floats: the kinematics, the tracking errors and the
earth-frame terms of the actuated rows (eq. 6-7, 11).

The reference forms the 6x6 matrices of :func:`auv_cosim.models.dynamics.earth_frame_terms` and takes
their actuated rows; here only what those rows need is evaluated, as products of vectors:

* ``P = S_a J^-T`` has the rows [R_0, 0], [0, t_1] and [0, t_2] (t_k: column k + 1 of T^-1),
  so ``M_eta^a = P M P^T`` from the columns ``M P^T`` and ``g_eta^a = P g``;
* ``(C_eta + D_eta)^a v = P (C + D - M J^-1 J_dot) J^-1 w`` for the velocity w whose
  actuated part is v (its other part zero in the paper's form, the measured one in the
  ``rows`` form), evaluated from the right; J^-1 J_dot on the linear block is
  R^T R S(omega) = S(omega).

:class:`Frame` holds the model's constants, bound once; :meth:`Frame.measure` gives the
kinematics of one measurement and :meth:`Frame.rows_terms` the actuated rows' terms. They
return tuples (or lists) of floats; nothing is kept between calls. Products by the exact
zeros and ones of P and T^-1 are kept where they are written out, so that the signs of
zero results are those of the full sums.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from ..dynamics import VehicleModel
from ..kinematics import check_pitch

_PI = math.pi
_TWO_PI = 2.0 * math.pi  #: the period of ssa (rad)

#: What :meth:`Frame.measure` returns, by position.
Measured = tuple


def _rows6(m: Sequence[float]) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(m[6 * i:6 * i + 6]) for i in range(6))


class Memoryless:
    """The state interface of a law without state (the MBC, the SMC)."""

    __slots__ = ()

    def initial_state(self) -> tuple[()]:
        """No state."""
        return ()

    def advance(self, state: Any, output: Any, h: float) -> Any:
        """The state after a step: unchanged."""
        return state


class Frame:
    """The controller model's constants for the actuated rows' terms (see the module docstring)."""

    __slots__ = ("M", "M_C", "M_inv", "M_A_lin", "linear", "quadratic", "products", "restoring")

    def __init__(self, model: VehicleModel) -> None:
        from .plant import PlantKernel
        k = model.kernel
        self.M = _rows6(tuple(float(v) for v in np.asarray(model.M).ravel()))
        self.M_inv = _rows6(k.M_inv)
        self.M_C = _rows6(k.M_C)
        self.M_A_lin = k.M_A_lin
        #: the non-zero terms of D(nu_r): linear (i, j, D_L[i, j]), quadratic (i, j, D_Q[i, j]), products (i, a, b, F_ab)
        self.linear, self.quadratic, self.products = k.linear, k.quadratic, k.products
        self.restoring = PlantKernel(model)._restoring

    # ------------------------------------------------------------------ kinematics and errors
    def measure(self, eta: Sequence[float], nu: Sequence[float], eta_d: Sequence[float], eta_d_dot: Sequence[float],
                v_c: Sequence[float] | None) -> Measured:
        """The kinematics of a measurement (:class:`auv_cosim.models.control.Measurement`) and the errors
        (:func:`auv_cosim.models.control.tracking_errors`): returns

        (cphi, sphi, cth, sth, tth, sec, R, eta_dot, nu_r, v_r, e, e_dot)

        with R the 3x3 rotation (rows), eta_dot = J nu, nu_r and v_r the water-relative
        velocities (nu and eta_dot without a current measurement), e and e_dot the errors of
        [x, theta, psi]."""
        theta, psi = eta[4], eta[5]
        phi = eta[3]
        u, v, w, p, q, r = nu
        cth = check_pitch(theta)
        cphi, sphi, sth = math.cos(phi), math.sin(phi), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        r00, r01, r02 = cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth  # R's rows
        r10, r11, r12 = spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi
        r20, r21, r22 = -sth, cth * sphi, cth * cphi
        tth, sec = sth / cth, 1.0 / cth
        T21, T22 = sphi * sec, cphi * sec
        eta_dot = (r00 * u + r01 * v + r02 * w, r10 * u + r11 * v + r12 * w, r20 * u + r21 * v + r22 * w,
                   p + sphi * tth * q + cphi * tth * r, cphi * q + -sphi * r, T21 * q + T22 * r)
        if v_c is None:
            nu_r, v_r = tuple(nu), eta_dot
        else:
            cx, cy, cz = v_c
            nu_r = (u - (r00 * cx + r10 * cy + r20 * cz), v - (r01 * cx + r11 * cy + r21 * cz),
                    w - (r02 * cx + r12 * cy + r22 * cz), p, q, r)  # nu - R^T v_c
            v_r = (eta_dot[0] - cx, eta_dot[1] - cy, eta_dot[2] - cz, eta_dot[3], eta_dot[4], eta_dot[5])
        e = (eta_d[0] - eta[0], _PI - (_PI - (eta_d[1] - theta)) % _TWO_PI, _PI - (_PI - (eta_d[2] - psi)) % _TWO_PI)
        e_dot = (eta_d_dot[0] - eta_dot[0], eta_d_dot[1] - eta_dot[4], eta_d_dot[2] - eta_dot[5])
        return (cphi, sphi, cth, sth, tth, sec, ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22)), eta_dot,
                nu_r, v_r, e, e_dot)

    def t_dot(self, cphi: float, sphi: float, sth: float, tth: float, sec: float, p: float, q: float, r: float
              ) -> tuple[float, float, float, float, float, float]:
        """The non-zero entries (0,1), (0,2), (1,1), (1,2), (2,1), (2,2) of T_dot
        (:func:`auv_cosim.models.kinematics.jacobians`)."""
        phi_dot = p + (sphi * q + cphi * r) * tth
        theta_dot = cphi * q - sphi * r
        sec2 = sec * sec
        return (cphi * tth * phi_dot + sphi * sec2 * theta_dot, -sphi * tth * phi_dot + cphi * sec2 * theta_dot,
                -sphi * phi_dot, -cphi * phi_dot,
                cphi * sec * phi_dot + sphi * sth * sec2 * theta_dot, -sphi * sec * phi_dot + cphi * sth * sec2 * theta_dot)

    def restoring_force(self, cphi: float, sphi: float, cth: float, sth: float) -> tuple[float, ...]:
        """g(eta) (:meth:`auv_cosim.models.dynamics.VehicleModel.restoring_force`)."""
        wb, n_wb, n_y, z_, x_, n_x, y_ = self.restoring
        return (wb * sth, n_wb * cth * sphi, n_wb * cth * cphi, n_y * cth * cphi + z_ * cth * sphi,
                z_ * sth + x_ * cth * cphi, n_x * cth * sphi - y_ * sth)

    # ------------------------------------------------------------------ model terms
    def damping_times(self, nu_r: Sequence[float], w: Sequence[float]) -> list[float]:
        """D(nu_r) w (:meth:`auv_cosim.models.dynamics.VehicleModel.damping_matrix` times w): per row, the
        linear, then the quadratic, then the product terms subtracted from 0.0, as the reference."""
        n0, n1, n2 = nu_r[0], nu_r[1], nu_r[2]
        U = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        acc = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        for i, j, c in self.linear:
            acc[i] -= U * c * w[j]
        for i, j, c in self.quadratic:
            acc[i] -= c * abs(nu_r[j]) * w[j]
        for i, a, b, c in self.products:
            acc[i] -= c * nu_r[a] * w[b]
        return acc

    def coriolis_times(self, nu_r: Sequence[float], w: Sequence[float]) -> tuple[float, ...]:
        """m2c(M_C, nu_r) w = [w2 x a, w1 x a + w2 x b] with (a, b) = M_C nu_r."""
        n0, n1, n2, n3, n4, n5 = nu_r
        (A0, A1, A2, A3, A4, A5), (B0, B1, B2, B3, B4, B5), (C0, C1, C2, C3, C4, C5), \
            (D0, D1, D2, D3, D4, D5), (E0, E1, E2, E3, E4, E5), (F0, F1, F2, F3, F4, F5) = self.M_C
        a0 = A0 * n0 + A1 * n1 + A2 * n2 + A3 * n3 + A4 * n4 + A5 * n5
        a1 = B0 * n0 + B1 * n1 + B2 * n2 + B3 * n3 + B4 * n4 + B5 * n5
        a2 = C0 * n0 + C1 * n1 + C2 * n2 + C3 * n3 + C4 * n4 + C5 * n5
        b0 = D0 * n0 + D1 * n1 + D2 * n2 + D3 * n3 + D4 * n4 + D5 * n5
        b1 = E0 * n0 + E1 * n1 + E2 * n2 + E3 * n3 + E4 * n4 + E5 * n5
        b2 = F0 * n0 + F1 * n1 + F2 * n2 + F3 * n3 + F4 * n4 + F5 * n5
        x, y, z, k, m, n = w
        return (m * a2 - n * a1, n * a0 - k * a2, k * a1 - m * a0,
                (y * a2 - z * a1) + (m * b2 - n * b1), (z * a0 - x * a2) + (n * b0 - k * b2),
                (x * a1 - y * a0) + (k * b1 - m * b0))

    def rows_terms(self, m: Measured, td: Sequence[float], vel: Sequence[float], rows: bool):
        """The actuated rows' terms for P = S_a J^-T: returns (t1, t2, G, py) with P's rows
        [R_0, 0], [0, t1], [0, t2], G = M_eta^a (rows) and py = (C_eta + D_eta)^a vel (the
        full actuated rows with the measured non-actuated velocities if ``rows``, the actuated
        block otherwise)."""
        cphi, sphi, cth, sth, _, _, (R0, R1, R2), _, nu_r, v_r, _, _ = m
        r00, r01, r02 = R0
        r10, r11, r12 = R1
        r20, r21, r22 = R2
        t1 = (0.0, cphi, -sphi)
        t2 = (-sth, cth * sphi, cth * cphi)
        t11, t12 = cphi, -sphi
        t20, t21, t22 = t2
        # M P^T: the columns m0, m1, m2 (m0k: entry k of m0; P's rows are zero in half their entries)
        (M00, M01, M02, M03, M04, M05), (M10, M11, M12, M13, M14, M15), (M20, M21, M22, M23, M24, M25), \
            (M30, M31, M32, M33, M34, M35), (M40, M41, M42, M43, M44, M45), (M50, M51, M52, M53, M54, M55) = self.M
        m00, m01, m02, m03, m04, m05 = (M00 * r00 + M01 * r01 + M02 * r02, M10 * r00 + M11 * r01 + M12 * r02,
                                        M20 * r00 + M21 * r01 + M22 * r02, M30 * r00 + M31 * r01 + M32 * r02,
                                        M40 * r00 + M41 * r01 + M42 * r02, M50 * r00 + M51 * r01 + M52 * r02)
        m10, m11, m12, m13, m14, m15 = (M03 * 0.0 + M04 * t11 + M05 * t12, M13 * 0.0 + M14 * t11 + M15 * t12,
                                        M23 * 0.0 + M24 * t11 + M25 * t12, M33 * 0.0 + M34 * t11 + M35 * t12,
                                        M43 * 0.0 + M44 * t11 + M45 * t12, M53 * 0.0 + M54 * t11 + M55 * t12)
        m20, m21, m22, m23, m24, m25 = (M03 * t20 + M04 * t21 + M05 * t22, M13 * t20 + M14 * t21 + M15 * t22,
                                        M23 * t20 + M24 * t21 + M25 * t22, M33 * t20 + M34 * t21 + M35 * t22,
                                        M43 * t20 + M44 * t21 + M45 * t22, M53 * t20 + M54 * t21 + M55 * t22)
        G = ((r00 * m00 + r01 * m01 + r02 * m02, r00 * m10 + r01 * m11 + r02 * m12,
              r00 * m20 + r01 * m21 + r02 * m22),
             (0.0 * m03 + t11 * m04 + t12 * m05, 0.0 * m13 + t11 * m14 + t12 * m15,
              0.0 * m23 + t11 * m24 + t12 * m25),
             (t20 * m03 + t21 * m04 + t22 * m05, t20 * m13 + t21 * m14 + t22 * m15,
              t20 * m23 + t21 * m24 + t22 * m25))
        # the earth-frame velocity the coupling multiplies, and w = J^-1 of it
        if rows:
            ev0, ev1, ev2, ev3, ev4, ev5 = vel[0], v_r[1], v_r[2], v_r[3], vel[1], vel[2]
        else:
            ev0, ev1, ev2, ev3, ev4, ev5 = vel[0], 0.0, 0.0, 0.0, vel[1], vel[2]
        wl0 = r00 * ev0 + r10 * ev1 + r20 * ev2
        wl1 = r01 * ev0 + r11 * ev1 + r21 * ev2
        wl2 = r02 * ev0 + r12 * ev1 + r22 * ev2
        wa0 = 1.0 * ev3 + 0.0 * ev4 + t20 * ev5
        wa1 = 0.0 * ev3 + t11 * ev4 + t21 * ev5
        wa2 = 0.0 * ev3 + t12 * ev4 + t22 * ev5
        wfull = (wl0, wl1, wl2, wa0, wa1, wa2)
        # (C + D) w - M J^-1 J_dot w
        cw = self.coriolis_times(nu_r, wfull)
        dw = self.damping_times(nu_r, wfull)
        p, q, r = nu_r[3], nu_r[4], nu_r[5]
        z0, z1, z2 = q * wl2 - r * wl1, r * wl0 - p * wl2, p * wl1 - q * wl0  # J^-1 J_dot, linear block: omega x w
        td01, td02, td11, td12, td21, td22 = td
        d0, d1, d2 = td01 * wa1 + td02 * wa2, td11 * wa1 + td12 * wa2, td21 * wa1 + td22 * wa2
        z3, z4, z5 = 1.0 * d0 + 0.0 * d1 + t20 * d2, 0.0 * d0 + t11 * d1 + t21 * d2, 0.0 * d0 + t12 * d1 + t22 * d2
        y0, y1, y2, y3, y4, y5 = cw[0] + dw[0], cw[1] + dw[1], cw[2] + dw[2], cw[3] + dw[3], cw[4] + dw[4], cw[5] + dw[5]
        # P y - P M z, with P M = (M P^T)^T (M is symmetric): the columns m0, m1, m2 again
        py = (r00 * y0 + r01 * y1 + r02 * y2
              - (m00 * z0 + m01 * z1 + m02 * z2 + m03 * z3 + m04 * z4 + m05 * z5),
              0.0 * y3 + t11 * y4 + t12 * y5
              - (m10 * z0 + m11 * z1 + m12 * z2 + m13 * z3 + m14 * z4 + m15 * z5),
              t20 * y3 + t21 * y4 + t22 * y5
              - (m20 * z0 + m21 * z1 + m22 * z2 + m23 * z3 + m24 * z4 + m25 * z5))
        return t1, t2, G, py
