"""The model-based controller (:class:`auv_cosim.models.control.MBC`, eq. 13) in plain floats.

The same law as the reference, every form (``paper``, ``rows``, ``full``), both damping
velocities, with and without a current measurement; the matrix products of the reference
are replaced by products of vectors that use only what the actuated rows need: the
``paper`` and ``rows`` forms through :class:`auv_cosim.models.kernels.actuated.Frame` (shared with the
SMC), ``full`` with ``P = (J M^-1)^a`` from the rows of M^-1 and (J_dot nu)^a row by row.

The order of the floating-point operations differs from the reference's matrix products
(which BLAS may also evaluate with fused multiply-adds), so the command agrees with the
reference to rounding, not to the bit: the tests bound the difference on the states of
real runs by :data:`COMMAND_RTOL` relative to the command's limits. ``bandwidth_scaling``
(a saturation remedy that is off by default) is :class:`BandwidthScale`, the reference's
:func:`auv_cosim.models.control._bandwidth_scale` in floats (bit-identical in the paper's and the
``rows`` forms, to rounding in ``full``). The force-to-command mapping is the controllers'
shared :class:`auv_cosim.models.kernels.mapping.CommandMap`.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple, Sequence

from ..control import _AUTHORITY_MARGIN, MBC, surface_frequency_limit
from ..dynamics import VehicleModel, _coriolis
from .actuated import Frame, Memoryless
from .mapping import CommandMap

#: Bound of the kernel's command against the reference's on the states of real runs,
#: relative to the actuator limit of each channel (-). Sums are taken in another order,
#: and the mapping's Newton iteration and the saturation amplify differences of rounding.
COMMAND_RTOL = 1e-9

_IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))  #: G of the full form


class KernelOutput(NamedTuple):
    """One evaluation of a control law in floats (the fields of
    :class:`auv_cosim.models.control.ControlOutput`, as sequences of three)."""

    f: Sequence[float]
    f_raw: Sequence[float]
    saturated: Sequence[bool]
    target: Sequence[float]
    e: Sequence[float]
    e_dot: Sequence[float]


class BandwidthScale:
    """:func:`auv_cosim.models.control._bandwidth_scale` (the MBC's ``bandwidth_scaling``) in floats.

    The authority of each axis' own actuator at full deflection either way, P_i tau(+-f_i),
    is q times a constant vector of the model plus the thrust part, both bound here once;
    the rest (the bounds of the demand, the roots of p a^2 + d a = bound, the surfaces' rate
    limit) is the reference's scalar code in its order. Only the products P_i tau are
    summed in another order than the reference's BLAS dot products; where P_i tau has one
    non-zero term (the paper's and the ``rows`` forms of both shipped vehicles) that order
    cannot matter.
    """

    __slots__ = ("_map", "_ends", "_scale", "_omega_n", "_w_max")

    def __init__(self, model: VehicleModel, command_map: CommandMap, K_P: Sequence[float]) -> None:
        act = model.params.actuators
        C_lin, C_odd, C_even = model.C_lin.tolist(), model.C_odd.tolist(), model.C_even.tolist()
        axis = model.thrust_axis.tolist()
        ends = []
        for i, limit in enumerate((act.thrust_max, act.surface_max, act.surface_max)):
            pair = []
            for f_i in (limit, -limit):  # control_force(u, f) = q (C_lin d + C_odd d|d| + C_even d^2) + f_0 axis
                f = [0.0, 0.0, 0.0]
                f[i] = f_i
                if f_i < 0.0:
                    f = [-0.0 if v == 0.0 else v for v in f]  # -full: the reference negates the zeros too
                d0, d1 = f[1], f[2]
                lin = [row[0] * d0 + row[1] * d1 for row in C_lin]
                odd = [row[0] * (d0 * abs(d0)) + row[1] * (d1 * abs(d1)) for row in C_odd]
                even = [row[0] * (d0 * d0) + row[1] * (d1 * d1) for row in C_even]
                pair.append((tuple(lin[k] + odd[k] + even[k] for k in range(6)),
                             tuple(f[0] * axis[k] for k in range(6))))
            ends.append(tuple(pair))
        self._map = command_map
        self._ends = tuple(ends)
        self._scale = 1.0 - _AUTHORITY_MARGIN  # land inside the limits despite rounding
        self._omega_n = tuple(math.sqrt(float(k)) for k in K_P)
        self._w_max = surface_frequency_limit(model)

    def alpha(self, P: Sequence[Sequence[float]], G: Sequence[Sequence[float]], target: Sequence[float],
              d: Sequence[float], p: Sequence[float], u: float, relative: bool) -> list[float]:
        """Per axis, the largest alpha in [0, 1] that keeps the demand within the authority of
        the axis' own actuator and, for the surfaces, within their rate limit."""
        q = self._map.pressure(u, relative)
        scale = self._scale
        alpha = [1.0, 1.0, 1.0]
        for i in range(3):
            (c0, c1, c2, c3, c4, c5), (h0, h1, h2, h3, h4, h5) = self._ends[i][0]
            (n0, n1, n2, n3, n4, n5), (k0, k1, k2, k3, k4, k5) = self._ends[i][1]
            P0, P1, P2, P3, P4, P5 = P[i]
            e_plus = (P0 * (q * c0 + h0) + P1 * (q * c1 + h1) + P2 * (q * c2 + h2) + P3 * (q * c3 + h3)
                      + P4 * (q * c4 + h4) + P5 * (q * c5 + h5))
            e_minus = (P0 * (q * n0 + k0) + P1 * (q * n1 + k1) + P2 * (q * n2 + k2) + P3 * (q * n3 + k3)
                       + P4 * (q * n4 + k4) + P5 * (q * n5 + k5))
            lo, hi = (e_minus, e_plus) if e_minus < e_plus else (e_plus, e_minus)  # sorted()
            lo, hi = scale * lo, scale * hi
            g = G[i][i]
            di, pi = d[i], p[i]
            rest = target[i] - g * (di + pi)  # the demand without the axis' own feedback
            low, high = (lo - rest) / g, (hi - rest) / g
            if not low <= di + pi <= high:
                if not low <= 0.0 <= high:
                    continue  # the rest of the demand alone exceeds the authority: no scaling helps
                best = None
                for bound in (low, high):  # p a^2 + d a - bound = 0
                    if abs(pi) > 1e-300:
                        disc = di * di + 4.0 * pi * bound
                        if disc >= 0.0:
                            sq = math.sqrt(disc)
                            for root in ((-di + sq) / (2.0 * pi), (-di - sq) / (2.0 * pi)):
                                if 0.0 < root <= 1.0 and (best is None or root < best):
                                    best = root
                    elif di != 0.0:
                        root = bound / di
                        if 0.0 < root <= 1.0 and (best is None or root < best):
                            best = root
                alpha[i] = 0.0 if best is None else best
            if i > 0 and alpha[i] > 0.0:
                a = alpha[i]
                share = abs(g * (a * di + a * a * pi)) / (0.5 * (hi - lo))
                rho = share if share < 1.0 else 1.0
                w = self._omega_n[i]
                if a * w * rho > self._w_max:
                    alpha[i] = self._w_max / (w * rho)
        return alpha


class MBCKernel(Memoryless):
    """:class:`auv_cosim.models.control.MBC` (and its model) in floats; ``command`` as the law's."""

    __slots__ = ("law", "_frame", "_M_C", "_M_RB", "_M_A_C", "_K_P", "_K_D", "_full", "_rows",
                 "_desired", "_scaling", "_map")

    def __init__(self, law: MBC) -> None:
        model = law.model
        k = model.kernel
        self.law = law
        self._frame = Frame(model)
        self._M_C, self._M_RB, self._M_A_C = k.M_C, k.M_RB, k.M_A_C  # flat, for _coriolis
        self._K_P = tuple(float(v) for v in law.gains.K_P)
        self._K_D = tuple(float(v) for v in law.gains.K_D)
        self._full = law.form == "full"
        self._rows = law.form == "rows"
        self._desired = law.damping_velocity == "desired"
        self._map = CommandMap(model, law.mapping)
        self._scaling = BandwidthScale(model, self._map, self._K_P) if law.bandwidth_scaling else None

    def command(self, eta: Sequence[float], nu: Sequence[float], eta_d: Sequence[float],
                eta_d_dot: Sequence[float], eta_d_ddot: Sequence[float], state: Any = None,
                v_c: Sequence[float] | None = None) -> KernelOutput:
        """:meth:`auv_cosim.models.control.TrackingController.command` of the MBC, in floats."""
        frame = self._frame
        m = frame.measure(eta, nu, eta_d, eta_d_dot, v_c)
        cphi, sphi, cth, sth, tth, sec, R, eta_dot, nu_r, v_r, e, e_dot = m
        kp, kd = self._K_P, self._K_D
        d0, d1, d2 = kd[0] * e_dot[0], kd[1] * e_dot[1], kd[2] * e_dot[2]
        p0, p1, p2 = kp[0] * e[0], kp[1] * e[1], kp[2] * e[2]
        p, q, r = nu[3], nu[4], nu[5]
        td = frame.t_dot(cphi, sphi, sth, tth, sec, p, q, r)
        g = frame.restoring_force(cphi, sphi, cth, sth)
        a0, a1, a2 = eta_d_ddot
        if self._full:
            R0 = R[0]
            r00, r01, r02 = R0
            (x0, x1, x2, x3, x4, x5), (y0, y1, y2, y3, y4, y5), (z0, z1, z2, z3, z4, z5), _, \
                (k0, k1, k2, k3, k4, k5), (l0, l1, l2, l3, l4, l5) = frame.M_inv
            T21, T22 = sphi * sec, cphi * sec
            P = ((r00 * x0 + r01 * y0 + r02 * z0, r00 * x1 + r01 * y1 + r02 * z1, r00 * x2 + r01 * y2 + r02 * z2,
                  r00 * x3 + r01 * y3 + r02 * z3, r00 * x4 + r01 * y4 + r02 * z4, r00 * x5 + r01 * y5 + r02 * z5),
                 (cphi * k0 - sphi * l0, cphi * k1 - sphi * l1, cphi * k2 - sphi * l2, cphi * k3 - sphi * l3,
                  cphi * k4 - sphi * l4, cphi * k5 - sphi * l5),
                 (T21 * k0 + T22 * l0, T21 * k1 + T22 * l1, T21 * k2 + T22 * l2, T21 * k3 + T22 * l3,
                  T21 * k4 + T22 * l4, T21 * k5 + T22 * l5))  # (J M^-1)^a
            n = self._full_inverse_terms(nu, nu_r, v_c is not None, g)
            u, v, w = nu[0], nu[1], nu[2]
            wv0, wv1, wv2 = q * w - r * v, r * u - p * w, p * v - q * u  # (J_dot nu)^a: R S(omega) v, T_dot omega
            jd = (R0[0] * wv0 + R0[1] * wv1 + R0[2] * wv2, td[2] * q + td[3] * r, td[4] * q + td[5] * r)
            n0, n1, n2, n3, n4, n5 = n
            A, B, C = P
            base = (a0 - jd[0] + (A[0] * n0 + A[1] * n1 + A[2] * n2 + A[3] * n3 + A[4] * n4 + A[5] * n5),
                    a1 - jd[1] + (B[0] * n0 + B[1] * n1 + B[2] * n2 + B[3] * n3 + B[4] * n4 + B[5] * n5),
                    a2 - jd[2] + (C[0] * n0 + C[1] * n1 + C[2] * n2 + C[3] * n3 + C[4] * n4 + C[5] * n5))
            G = _IDENTITY
            (G00, G01, G02), (G10, G11, G12), (G20, G21, G22) = G
        else:
            if self._desired:
                vel = eta_d_dot if v_c is None else (eta_d_dot[0] - v_c[0], eta_d_dot[1], eta_d_dot[2])
            else:
                vel = (v_r[0], v_r[4], v_r[5])
            t1, t2, G, py = frame.rows_terms(m, td, vel, self._rows)
            r00, r01, r02 = R[0]
            pg = (r00 * g[0] + r01 * g[1] + r02 * g[2], t1[0] * g[3] + t1[1] * g[4] + t1[2] * g[5],
                  t2[0] * g[3] + t2[1] * g[4] + t2[2] * g[5])
            (G00, G01, G02), (G10, G11, G12), (G20, G21, G22) = G
            base = (G00 * a0 + G01 * a1 + G02 * a2 + py[0] + pg[0], G10 * a0 + G11 * a1 + G12 * a2 + py[1] + pg[1],
                    G20 * a0 + G21 * a1 + G22 * a2 + py[2] + pg[2])
        f0, f1, f2 = d0 + p0, d1 + p1, d2 + p2
        target = [base[0] + G00 * f0 + G01 * f1 + G02 * f2, base[1] + G10 * f0 + G11 * f1 + G12 * f2,
                  base[2] + G20 * f0 + G21 * f1 + G22 * f2]
        relative = v_c is not None
        if self._scaling is not None:
            alpha = self._scaling.alpha(P if self._full else self._rows_P(R[0], t1, t2), G, target, (d0, d1, d2),
                                        (p0, p1, p2), nu_r[0], relative)
            f0 = alpha[0] * d0 + alpha[0] * alpha[0] * p0
            f1 = alpha[1] * d1 + alpha[1] * alpha[1] * p1
            f2 = alpha[2] * d2 + alpha[2] * alpha[2] * p2
            target = [base[0] + G00 * f0 + G01 * f1 + G02 * f2, base[1] + G10 * f0 + G11 * f1 + G12 * f2,
                      base[2] + G20 * f0 + G21 * f1 + G22 * f2]
        if self._full:
            f_raw, f, saturated = self._map.command(P, target, nu_r[0], relative)
        else:
            f_raw, f, saturated = self._map.command_rows(R[0], t1, t2, target, nu_r[0], relative)
        return KernelOutput(f, f_raw, saturated, target, e, e_dot)

    @staticmethod
    def _rows_P(r0, t1, t2) -> list[list[float]]:
        return [[r0[0], r0[1], r0[2], 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, *t1], [0.0, 0.0, 0.0, *t2]]

    def _full_inverse_terms(self, nu, nu_r, current: bool, g) -> tuple[float, ...]:
        """n(eta, nu) of auv_cosim.models.control._full_inverse_terms: M nu_dot = tau - n."""
        frame = self._frame
        if not current:
            c = _coriolis(self._M_C, *nu)
            dn = frame.damping_times(nu, nu)
            return (c[0] + dn[0] + g[0], c[1] + dn[1] + g[1], c[2] + dn[2] + g[2], c[3] + dn[3] + g[3],
                    c[4] + dn[4] + g[4], c[5] + dn[5] + g[5])
        c_rb = _coriolis(self._M_RB, *nu)
        c_a = _coriolis(self._M_A_C, *nu_r)
        dn = frame.damping_times(nu_r, nu_r)
        p, q, r = nu[3], nu[4], nu[5]
        nc0, nc1, nc2 = nu[0] - nu_r[0], nu[1] - nu_r[1], nu[2] - nu_r[2]
        # nu_c_dot = -omega x nu_c: M_A nu_c_dot = -M_A[:, :3] (omega x nu_c)
        x0, x1, x2 = q * nc2 - r * nc1, r * nc0 - p * nc2, p * nc1 - q * nc0
        A0, A1, A2, A3, A4, A5 = frame.M_A_lin
        return (c_rb[0] + c_a[0] + dn[0] + g[0] + (A0[0] * x0 + A0[1] * x1 + A0[2] * x2),
                c_rb[1] + c_a[1] + dn[1] + g[1] + (A1[0] * x0 + A1[1] * x1 + A1[2] * x2),
                c_rb[2] + c_a[2] + dn[2] + g[2] + (A2[0] * x0 + A2[1] * x1 + A2[2] * x2),
                c_rb[3] + c_a[3] + dn[3] + g[3] + (A3[0] * x0 + A3[1] * x1 + A3[2] * x2),
                c_rb[4] + c_a[4] + dn[4] + g[4] + (A4[0] * x0 + A4[1] * x1 + A4[2] * x2),
                c_rb[5] + c_a[5] + dn[5] + g[5] + (A5[0] * x0 + A5[1] * x1 + A5[2] * x2))


__all__ = ["COMMAND_RTOL", "KernelOutput", "MBCKernel"]
