"""The force-to-command mapping shared by the three controllers, in plain floats.

:func:`auv_cosim.models.control.force_to_command` (the documented reference) solves ``P tau(f) = t``
for ``f = [T, delta_s, delta_r]`` by Newton's method on the three projected rows and
saturates the result; its float core :func:`auv_cosim.models.control.solve_command` is evaluated
here with the same operations in the same order (bit-identical, tested), written out
without per-call closures, lists or loops over the three rows.

:class:`CommandMap` holds the model's constants, bound once: the thrust axis' roll arm,
the surfaces' coefficients ``C_all`` (rows X..N, columns a_s, a_r, b_s, b_r, c_s, c_r),
the mapping's options and the actuator limits. Two entry points project the coefficients
through P: :meth:`CommandMap.command_rows` for ``P = S_a J^-T`` (first row [R_0, 0] on the
forces, the others [0, t] on the moments: the paper's and the ``rows`` forms of every
controller) and :meth:`CommandMap.command` for a full 3x6 P (the MBC's ``full`` form).
"""
from __future__ import annotations

import math
from typing import Sequence

from ..control import CommandMapping, ControlError
from ..dynamics import VehicleModel

Vector3 = Sequence[float]
Command = tuple[list[float], list[float], list[bool]]


def _solve3(a: float, b: float, c: float, d: float, e: float, f: float, g: float, h: float, i: float,
            r0: float, r1: float, r2: float) -> tuple[float, float, float] | None:
    """:func:`auv_cosim.models.control._solve3` on the rows (a, b, c), (d, e, f), (g, h, i): Cramer's
    rule, None where the system is singular."""
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + b * co1 + c * co2
    m0, x, y = abs(a), abs(b), abs(c)  # max(|a|, |b|, |c|) as the built-in takes it (the first of equals, NaN kept)
    if x > m0:
        m0 = x
    if y > m0:
        m0 = y
    m1, x, y = abs(d), abs(e), abs(f)
    if x > m1:
        m1 = x
    if y > m1:
        m1 = y
    m2, x, y = abs(g), abs(h), abs(i)
    if x > m2:
        m2 = x
    if y > m2:
        m2 = y
    if not abs(det) > 1e-14 * (m0 * m1 * m2):
        return None
    return ((r0 * co0 + b * (f * r2 - r1 * i) + c * (r1 * h - e * r2)) / det,
            (a * (r1 * i - f * r2) + r0 * co1 + c * (d * r2 - r1 * g)) / det,
            (a * (e * r2 - r1 * h) + b * (r1 * g - d * r2) + r0 * co2) / det)


def _start_surface(d: float, l0: float, l1: float, l2: float, q0: float, q1: float, q2: float) -> float:
    """The Newton start of one surface: moved to where the a d + b d|d| of the row it acts
    on most gives what the linear solution's a d gives (see :func:`auv_cosim.models.control.solve_command`)."""
    lin, quad = l0, q0  # the row where the surface acts most (the first of equals)
    if abs(l1) > abs(lin):
        lin, quad = l1, q1
    if abs(l2) > abs(lin):
        lin, quad = l2, q2
    if quad != 0.0 and lin * quad > 0.0:
        demand = abs(lin * d)
        return math.copysign((-abs(lin) + math.sqrt(lin * lin + 4.0 * abs(quad) * demand)) / (2.0 * abs(quad)), d)
    return d


def _full_row(qq: float, row: Sequence[float], C: Sequence[Sequence[float]]) -> tuple[float, ...]:
    """q (row C[:, j]) for the six columns j of the surfaces' coefficients."""
    a0, a1, a2, a3, a4, a5 = row
    (X0, X1, X2, X3, X4, X5), (Y0, Y1, Y2, Y3, Y4, Y5), (Z0, Z1, Z2, Z3, Z4, Z5), \
        (K0, K1, K2, K3, K4, K5), (M0, M1, M2, M3, M4, M5), (N0, N1, N2, N3, N4, N5) = C
    return (qq * (a0 * X0 + a1 * Y0 + a2 * Z0 + a3 * K0 + a4 * M0 + a5 * N0),
            qq * (a0 * X1 + a1 * Y1 + a2 * Z1 + a3 * K1 + a4 * M1 + a5 * N1),
            qq * (a0 * X2 + a1 * Y2 + a2 * Z2 + a3 * K2 + a4 * M2 + a5 * N2),
            qq * (a0 * X3 + a1 * Y3 + a2 * Z3 + a3 * K3 + a4 * M3 + a5 * N3),
            qq * (a0 * X4 + a1 * Y4 + a2 * Z4 + a3 * K4 + a4 * M4 + a5 * N4),
            qq * (a0 * X5 + a1 * Y5 + a2 * Z5 + a3 * K5 + a4 * M5 + a5 * N5))


class CommandMap:
    """:func:`auv_cosim.models.control.force_to_command` for one controller model and mapping, in floats."""

    __slots__ = ("_arm", "_arm0", "_C", "_floor2", "_tol", "_iterations", "_recompute", "_t_max", "_s_max")

    def __init__(self, model: VehicleModel, mapping: CommandMapping) -> None:
        k = model.kernel
        self._arm = k.thrust_roll_arm
        self._arm0 = self._arm * 0.0  # arm times the zero entry of P's first row
        self._C = tuple(tuple(float(v) for v in row) for row in model.C_all.tolist())
        self._floor2 = math.pow(mapping.speed_floor, 2)  # the pow of ** (a typed compiled module has no **)
        self._tol = mapping.tolerance
        self._iterations = range(mapping.max_iterations)
        self._recompute = mapping.recompute_thrust
        act = model.params.actuators
        self._t_max, self._s_max = act.thrust_max, act.surface_max

    def pressure(self, u: float, relative: bool) -> float:
        """q = u_eff |u_eff| at :func:`auv_cosim.models.control.effective_speed` of u."""
        if relative:
            x = u * u
            u_eff = math.copysign(math.sqrt(x if not self._floor2 > x else self._floor2), u)
        else:
            x = u * abs(u)
            u_eff = math.sqrt(x if not self._floor2 > x else self._floor2)
        return u_eff * abs(u_eff)

    def command_rows(self, r0: Vector3, t1: Vector3, t2: Vector3, target: Vector3, u: float,
                     relative: bool) -> Command:
        """The mapping for ``P = [[r0, 0], [0, t1], [0, t2]]`` (``S_a J^-T``: r0 the first row
        of R, t1 and t2 the second and third columns of T^-1); returns (f_raw, f, saturated)."""
        qq = self.pressure(u, relative)
        a0, a1, a2 = r0
        b0, b1, b2 = t1
        c0, c1, c2 = t2
        (X0, X1, X2, X3, X4, X5), (Y0, Y1, Y2, Y3, Y4, Y5), (Z0, Z1, Z2, Z3, Z4, Z5), \
            (K0, K1, K2, K3, K4, K5), (M0, M1, M2, M3, M4, M5), (N0, N1, N2, N3, N4, N5) = self._C
        arm = self._arm
        return self.solve(
            a0 + self._arm0, 0.0 + arm * b0, 0.0 + arm * c0,
            (qq * (a0 * X0 + a1 * Y0 + a2 * Z0), qq * (a0 * X1 + a1 * Y1 + a2 * Z1),
             qq * (a0 * X2 + a1 * Y2 + a2 * Z2), qq * (a0 * X3 + a1 * Y3 + a2 * Z3),
             qq * (a0 * X4 + a1 * Y4 + a2 * Z4), qq * (a0 * X5 + a1 * Y5 + a2 * Z5)),
            (qq * (b0 * K0 + b1 * M0 + b2 * N0), qq * (b0 * K1 + b1 * M1 + b2 * N1),
             qq * (b0 * K2 + b1 * M2 + b2 * N2), qq * (b0 * K3 + b1 * M3 + b2 * N3),
             qq * (b0 * K4 + b1 * M4 + b2 * N4), qq * (b0 * K5 + b1 * M5 + b2 * N5)),
            (qq * (c0 * K0 + c1 * M0 + c2 * N0), qq * (c0 * K1 + c1 * M1 + c2 * N1),
             qq * (c0 * K2 + c1 * M2 + c2 * N2), qq * (c0 * K3 + c1 * M3 + c2 * N3),
             qq * (c0 * K4 + c1 * M4 + c2 * N4), qq * (c0 * K5 + c1 * M5 + c2 * N5)),
            target, u)

    def command(self, P: Sequence[Sequence[float]], target: Vector3, u: float, relative: bool) -> Command:
        """The mapping for a full 3x6 P (rows of six floats); returns (f_raw, f, saturated)."""
        qq = self.pressure(u, relative)
        arm, C = self._arm, self._C
        P0, P1, P2 = P
        return self.solve(P0[0] + arm * P0[3], P1[0] + arm * P1[3], P2[0] + arm * P2[3],
                          _full_row(qq, P0, C), _full_row(qq, P1, C), _full_row(qq, P2, C), target, u)

    def solve(self, p00: float, p10: float, p20: float, row0: Sequence[float], row1: Sequence[float],
              row2: Sequence[float], target: Vector3, u: float) -> Command:
        """:func:`auv_cosim.models.control.solve_command`: the rows ``p_i0 T + sum_s (a_is delta_s +
        b_is delta_s|delta_s| + c_is delta_s^2) = target_i`` (``row_i = (a_s, a_r, b_s, b_r,
        c_s, c_r)``) solved and saturated; ``u`` names the speed in errors."""
        t0, t1, t2 = target
        a00, a01, b00, b01, c00, c01 = row0
        a10, a11, b10, b11, c10, c11 = row1
        a20, a21, b20, b21, c20, c21 = row2
        # the linear solution (the Jacobian at zero deflection), then each surface's start
        start = _solve3(p00, a00 + b00 * 0.0 + c00 * 0.0, a01 + b01 * 0.0 + c01 * 0.0,
                        p10, a10 + b10 * 0.0 + c10 * 0.0, a11 + b11 * 0.0 + c11 * 0.0,
                        p20, a20 + b20 * 0.0 + c20 * 0.0, a21 + b21 * 0.0 + c21 * 0.0, t0, t1, t2)
        if start is None:
            raise ControlError(f"the actuated input matrix P B is singular at u = {u!r} m/s")
        T = start[0]
        d0 = _start_surface(start[1], a00, a10, a20, b00, b10, b20)
        d1 = _start_surface(start[2], a01, a11, a21, b01, b11, b21)
        tol = self._tol
        for _ in self._iterations:
            q0, q1 = d0 * abs(d0), d1 * abs(d1)
            s0, s1 = d0 * d0, d1 * d1
            g0, g1 = 2.0 * abs(d0), 2.0 * abs(d1)
            e0, e1 = 2.0 * d0, 2.0 * d1
            step = _solve3(p00, a00 + b00 * g0 + c00 * e0, a01 + b01 * g1 + c01 * e1,
                           p10, a10 + b10 * g0 + c10 * e0, a11 + b11 * g1 + c11 * e1,
                           p20, a20 + b20 * g0 + c20 * e0, a21 + b21 * g1 + c21 * e1,
                           p00 * T + a00 * d0 + b00 * q0 + c00 * s0 + a01 * d1 + b01 * q1 + c01 * s1 - t0,
                           p10 * T + a10 * d0 + b10 * q0 + c10 * s0 + a11 * d1 + b11 * q1 + c11 * s1 - t1,
                           p20 * T + a20 * d0 + b20 * q0 + c20 * s0 + a21 * d1 + b21 * q1 + c21 * s1 - t2)
            if step is None:
                raise ControlError(f"the actuated input matrix P B is singular at u = {u!r} m/s")
            x0, x1, x2 = step
            T, d0, d1 = T - x0, d0 - x1, d1 - x2
            if abs(x0) <= tol * (1.0 + abs(T)) and abs(x1) <= tol * (1.0 + abs(d0)) and abs(x2) <= tol * (1.0 + abs(d1)):
                break
        if not (math.isfinite(T) and math.isfinite(d0) and math.isfinite(d1)):
            raise ControlError(f"the force-to-command mapping gave a non-finite command {[T, d0, d1]!r}")
        t_max, s_max = self._t_max, self._s_max
        sat_T, sat_s, sat_r = abs(T) > t_max, abs(d0) > s_max, abs(d1) > s_max
        T_sat = min(max(T, -t_max), t_max)  # the command within the limits
        delta_s, delta_r = min(max(d0, -s_max), s_max), min(max(d1, -s_max), s_max)
        if self._recompute and (sat_s or sat_r) and p00 != 0.0:
            # the surge row again, with the surfaces at their limited angles
            thrust = -(p00 * 0.0 + a00 * delta_s + b00 * (delta_s * abs(delta_s)) + c00 * (delta_s * delta_s)
                       + a01 * delta_r + b01 * (delta_r * abs(delta_r)) + c01 * (delta_r * delta_r) - t0) / p00
            sat_T = abs(thrust) > t_max
            T_sat = min(max(thrust, -t_max), t_max)
        return [T, d0, d1], [T_sat, delta_s, delta_r], [sat_T, sat_s, sat_r]


__all__ = ["CommandMap"]
