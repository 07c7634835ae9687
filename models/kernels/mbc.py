"""The model-based controller (:class:`models.control.MBC`, eq. 13) in plain floats.

The same law as the reference, every form (``paper``, ``rows``, ``full``), both damping
velocities, with and without a current measurement; the matrix products of the reference
are replaced by products of vectors that use only what the actuated rows need:

* ``P = S_a J^-T`` has the rows [R_0, 0], [0, T^-1 e_2] and [0, T^-1 e_3] (column 2 and 3
  of T^-1 = T^-1 e_k), so ``M_eta^a = P M P^T`` and ``g_eta^a = P g``;
* ``(C_eta + D_eta)^a v = P (C + D - M J^-1 J_dot) J^-1 w`` for the velocity w whose
  actuated part is v (the other part zero in the paper form, the measured one in
  ``rows``), evaluated from the right as vectors; J^-1 J_dot on the linear block is
  R^T R S(omega) = S(omega);
* ``full``: ``P = (J M^-1)^a`` from the rows of M^-1, and (J_dot nu)^a row by row.

The order of the floating-point operations differs from the reference's matrix products
(which BLAS may also evaluate with fused multiply-adds), so the command agrees with the
reference to rounding, not to the bit: the tests bound the difference on the states of
real runs by :data:`COMMAND_RTOL` relative to the command's limits. ``bandwidth_scaling``
(a saturation remedy that is off by default) is evaluated by the reference's
:func:`models.control._bandwidth_scale` on arrays made from the kernel's floats. The
force-to-command mapping is the controllers' shared :class:`models.kernels.mapping.CommandMap`.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple, Sequence

import numpy as np

from ..control import MBC, _bandwidth_scale
from ..dynamics import _coriolis
from ..kinematics import check_pitch, ssa
from .mapping import CommandMap

#: Bound of the kernel's command against the reference's on the states of real runs,
#: relative to the actuator limit of each channel (-). Sums are taken in another order,
#: and the mapping's Newton iteration and the saturation amplify differences of rounding.
COMMAND_RTOL = 1e-9


class KernelOutput(NamedTuple):
    """One evaluation of a control law in floats (the fields of
    :class:`models.control.ControlOutput`, as lists)."""

    f: list[float]
    f_raw: list[float]
    saturated: list[bool]
    target: list[float]
    e: list[float]
    e_dot: list[float]


def _cross(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


def _dot3(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _rows6(m: Sequence[float]) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(m[6 * i:6 * i + 6]) for i in range(6))


def _matvec(rows: Sequence[Sequence[float]], x: Sequence[float]) -> list[float]:
    return [_dot(row, x) for row in rows]


class MBCKernel:
    """:class:`models.control.MBC` (and its model) in floats; ``command`` as the law's."""

    __slots__ = ("law", "_M", "_M_C", "_M_C_rows", "_M_RB", "_M_A_C", "_M_inv", "_M_A_lin", "_lin", "_quad",
                 "_prod", "_restoring", "_K_P", "_K_D", "_omega_n",
                 "_form", "_desired", "_scaling", "_mapping", "_map")

    def __init__(self, law: MBC) -> None:
        from .plant import PlantKernel
        model = law.model
        k = model.kernel
        self.law = law
        self._M = _rows6(tuple(float(v) for v in np.asarray(model.M).ravel()))
        self._M_inv = _rows6(k.M_inv)
        self._M_C, self._M_RB, self._M_A_C = k.M_C, k.M_RB, k.M_A_C
        self._M_C_rows = _rows6(k.M_C)
        self._M_A_lin = k.M_A_lin
        self._lin = tuple(tuple((j, c) for i_, j, c in k.linear if i_ == i) for i in range(6))
        self._quad = tuple(tuple((j, c) for i_, j, c in k.quadratic if i_ == i) for i in range(6))
        self._prod = tuple(tuple((a, b, c) for i_, a, b, c in k.products if i_ == i) for i in range(6))
        self._restoring = PlantKernel(model)._restoring
        self._K_P = tuple(float(v) for v in law.gains.K_P)
        self._K_D = tuple(float(v) for v in law.gains.K_D)
        self._omega_n = np.sqrt(np.asarray(law.gains.K_P, dtype=float))
        self._form = law.form
        self._desired = law.damping_velocity == "desired"
        self._scaling = law.bandwidth_scaling
        self._mapping = law.mapping
        self._map = CommandMap(model, law.mapping)

    def initial_state(self) -> Any:
        return self.law.initial_state()

    def advance(self, state: Any, output: Any, h: float) -> Any:
        return state  # memoryless

    # ------------------------------------------------------------------ model terms
    def _damping_times(self, nu_r: Sequence[float], w: Sequence[float]) -> list[float]:
        """D(nu_r) w (VehicleModel.damping_matrix times w)."""
        U = math.sqrt(nu_r[0] * nu_r[0] + nu_r[1] * nu_r[1] + nu_r[2] * nu_r[2])
        out = []
        for lin, quad, prod in zip(self._lin, self._quad, self._prod):
            acc = 0.0
            for j, c in lin:
                acc -= U * c * w[j]
            for j, c in quad:
                acc -= c * abs(nu_r[j]) * w[j]
            for a, b, c in prod:
                acc -= c * nu_r[a] * w[b]
            out.append(acc)
        return out

    def _restoring_force(self, cphi: float, sphi: float, cth: float, sth: float) -> list[float]:
        wb, n_wb, n_y, z_, x_, n_x, y_ = self._restoring
        return [wb * sth, n_wb * cth * sphi, n_wb * cth * cphi, n_y * cth * cphi + z_ * cth * sphi,
                z_ * sth + x_ * cth * cphi, n_x * cth * sphi - y_ * sth]

    # ------------------------------------------------------------------ the law
    def command(self, eta: Sequence[float], nu: Sequence[float], eta_d: Sequence[float],
                eta_d_dot: Sequence[float], eta_d_ddot: Sequence[float], state: Any = None,
                v_c: Sequence[float] | None = None) -> KernelOutput:
        """:meth:`models.control.TrackingController.command` of the MBC, in floats."""
        phi, theta, psi = eta[3], eta[4], eta[5]
        u, v, w, p, q, r = nu
        cth = check_pitch(theta)
        cphi, sphi, sth = math.cos(phi), math.sin(phi), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        R = ((cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth),
             (spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi),
             (-sth, cth * sphi, cth * cphi))
        tth, sec = sth / cth, 1.0 / cth
        T = ((1.0, sphi * tth, cphi * tth), (0.0, cphi, -sphi), (0.0, sphi * sec, cphi * sec))
        T_inv = ((1.0, 0.0, -sth), (0.0, cphi, cth * sphi), (0.0, -sphi, cth * cphi))
        omega = (p, q, r)
        lin = (u, v, w)
        eta_dot = [R[0][0] * u + R[0][1] * v + R[0][2] * w, R[1][0] * u + R[1][1] * v + R[1][2] * w,
                   R[2][0] * u + R[2][1] * v + R[2][2] * w,
                   p + T[0][1] * q + T[0][2] * r, T[1][1] * q + T[1][2] * r, T[2][1] * q + T[2][2] * r]
        if v_c is None:
            nu_r, v_r = list(nu), eta_dot
        else:
            cx, cy, cz = v_c
            nu_c = (R[0][0] * cx + R[1][0] * cy + R[2][0] * cz, R[0][1] * cx + R[1][1] * cy + R[2][1] * cz,
                    R[0][2] * cx + R[1][2] * cy + R[2][2] * cz)  # R^T v_c
            nu_r = [u - nu_c[0], v - nu_c[1], w - nu_c[2], p, q, r]
            v_r = [eta_dot[0] - cx, eta_dot[1] - cy, eta_dot[2] - cz, eta_dot[3], eta_dot[4], eta_dot[5]]
        e = [eta_d[0] - eta[0], ssa(eta_d[1] - theta), ssa(eta_d[2] - psi)]
        e_dot = [eta_d_dot[0] - eta_dot[0], eta_d_dot[1] - eta_dot[4], eta_d_dot[2] - eta_dot[5]]
        kp, kd = self._K_P, self._K_D
        d = [kd[0] * e_dot[0], kd[1] * e_dot[1], kd[2] * e_dot[2]]
        pp = [kp[0] * e[0], kp[1] * e[1], kp[2] * e[2]]
        # T_dot (models.kinematics.jacobians)
        phi_dot = p + (sphi * q + cphi * r) * tth
        theta_dot = cphi * q - sphi * r
        sec2 = sec * sec
        T_dot = ((0.0, cphi * tth * phi_dot + sphi * sec2 * theta_dot, -sphi * tth * phi_dot + cphi * sec2 * theta_dot),
                 (0.0, -sphi * phi_dot, -cphi * phi_dot),
                 (0.0, cphi * sec * phi_dot + sphi * sth * sec2 * theta_dot,
                  -sphi * sec * phi_dot + cphi * sth * sec2 * theta_dot))
        g = self._restoring_force(cphi, sphi, cth, sth)
        if self._form == "full":
            Mi = self._M_inv
            P = [[R[0][0] * a + R[0][1] * b + R[0][2] * c for a, b, c in zip(Mi[0], Mi[1], Mi[2])],
                 [cphi * a - sphi * b for a, b in zip(Mi[4], Mi[5])],
                 [T[2][1] * a + T[2][2] * b for a, b in zip(Mi[4], Mi[5])]]
            G = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
            n = self._full_inverse_terms(nu, nu_r, omega, v_c is not None, g)
            wv = _cross(omega, lin)  # (J_dot nu)^a: R S(omega) v, T_dot omega
            jd = (R[0][0] * wv[0] + R[0][1] * wv[1] + R[0][2] * wv[2],
                  T_dot[1][1] * q + T_dot[1][2] * r, T_dot[2][1] * q + T_dot[2][2] * r)
            base = [eta_d_ddot[i] - jd[i] + _dot(P[i], n) for i in range(3)]
        else:
            # P = S_a J^-T: [R_0, 0], [0, column 2 of T^-1], [0, column 3 of T^-1]
            r0 = R[0]
            t1 = (T_inv[0][1], T_inv[1][1], T_inv[2][1])
            t2 = (T_inv[0][2], T_inv[1][2], T_inv[2][2])
            P = [[r0[0], r0[1], r0[2], 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, *t1], [0.0, 0.0, 0.0, *t2]]
            # G = M_eta^a = P M P^T from the blocks of M (P's rows are zero in half their entries)
            M = self._M
            m0 = [row[0] * r0[0] + row[1] * r0[1] + row[2] * r0[2] for row in M]  # M P_0^T
            m1 = [row[3] * t1[0] + row[4] * t1[1] + row[5] * t1[2] for row in M]
            m2 = [row[3] * t2[0] + row[4] * t2[1] + row[5] * t2[2] for row in M]
            G = ((_dot3(r0, m0[:3]), _dot3(r0, m1[:3]), _dot3(r0, m2[:3])),
                 (_dot3(t1, m0[3:]), _dot3(t1, m1[3:]), _dot3(t1, m2[3:])),
                 (_dot3(t2, m0[3:]), _dot3(t2, m1[3:]), _dot3(t2, m2[3:])))
            if self._desired:
                vel = list(eta_d_dot) if v_c is None else [eta_d_dot[0] - v_c[0], eta_d_dot[1], eta_d_dot[2]]
            else:
                vel = [v_r[0], v_r[4], v_r[5]]
            # the earth-frame velocity the coupling multiplies, and w = J^-1 of it
            if self._form == "paper":
                ev = [vel[0], 0.0, 0.0, 0.0, vel[1], vel[2]]
            else:
                ev = [vel[0], v_r[1], v_r[2], v_r[3], vel[1], vel[2]]
            wl = (R[0][0] * ev[0] + R[1][0] * ev[1] + R[2][0] * ev[2], R[0][1] * ev[0] + R[1][1] * ev[1]
                  + R[2][1] * ev[2], R[0][2] * ev[0] + R[1][2] * ev[1] + R[2][2] * ev[2])
            wa = (T_inv[0][0] * ev[3] + T_inv[0][1] * ev[4] + T_inv[0][2] * ev[5],
                  T_inv[1][0] * ev[3] + T_inv[1][1] * ev[4] + T_inv[1][2] * ev[5],
                  T_inv[2][0] * ev[3] + T_inv[2][1] * ev[4] + T_inv[2][2] * ev[5])
            wfull = (*wl, *wa)
            # (C + D) w - M J^-1 J_dot w
            cw = self._coriolis_matrix_times(nu_r, wfull)
            dw = self._damping_times(nu_r, wfull)
            top = _cross(omega, wl)  # J^-1 J_dot on the linear block: R^T R S(omega) w = omega x w
            td = [T_dot[i][1] * wa[1] + T_dot[i][2] * wa[2] for i in range(3)]
            bottom = [T_inv[i][0] * td[0] + T_inv[i][1] * td[1] + T_inv[i][2] * td[2] for i in range(3)]
            y = [cw[i] + dw[i] for i in range(6)]
            z = (*top, *bottom)
            # P y - P M z, with P M = (M P^T)^T (M is symmetric): the columns m0, m1, m2 again
            py = (_dot3(r0, y[:3]) - _dot(m0, z), _dot3(t1, y[3:]) - _dot(m1, z), _dot3(t2, y[3:]) - _dot(m2, z))
            pg = (_dot3(r0, g[:3]), _dot3(t1, g[3:]), _dot3(t2, g[3:]))
            base = [G[i][0] * eta_d_ddot[0] + G[i][1] * eta_d_ddot[1] + G[i][2] * eta_d_ddot[2] + py[i] + pg[i]
                    for i in range(3)]
        fb = [d[i] + pp[i] for i in range(3)]
        target = [base[i] + G[i][0] * fb[0] + G[i][1] * fb[1] + G[i][2] * fb[2] for i in range(3)]
        relative = v_c is not None
        if self._scaling:
            alpha = _bandwidth_scale(self.law.model, np.array(P), np.array(G), np.array(target), np.array(d),
                                     np.array(pp), nu_r[0], self._mapping, relative=relative,
                                     omega_n=self._omega_n).tolist()
            fb = [alpha[i] * d[i] + alpha[i] * alpha[i] * pp[i] for i in range(3)]
            target = [base[i] + G[i][0] * fb[0] + G[i][1] * fb[1] + G[i][2] * fb[2] for i in range(3)]
        if self._form == "full":
            f_raw, f, saturated = self._map.command(P, target, nu_r[0], relative)
        else:
            f_raw, f, saturated = self._map.command_rows(r0, t1, t2, target, nu_r[0], relative)
        return KernelOutput(f=f, f_raw=f_raw, saturated=saturated, target=target, e=e, e_dot=e_dot)

    def _coriolis_matrix_times(self, nu_r: Sequence[float], w: Sequence[float]) -> list[float]:
        """m2c(M_C, nu_r) w = [w2 x a, w1 x a + w2 x b] with (a, b) = M_C nu_r."""
        ab = _matvec(self._M_C_rows, nu_r)
        a, b = ab[:3], ab[3:]
        w1, w2 = w[:3], w[3:]
        top = _cross(w2, a)
        x1, x2 = _cross(w1, a), _cross(w2, b)
        return [top[0], top[1], top[2], x1[0] + x2[0], x1[1] + x2[1], x1[2] + x2[2]]

    def _full_inverse_terms(self, nu, nu_r, omega, current: bool, g) -> list[float]:
        """n(eta, nu) of models.control._full_inverse_terms: M nu_dot = tau - n."""
        if not current:
            c = _coriolis(self._M_C, *nu)
            dn = self._damping_times(nu, nu)
            return [c[i] + dn[i] + g[i] for i in range(6)]
        c_rb = _coriolis(self._M_RB, *nu)
        c_a = _coriolis(self._M_A_C, *nu_r)
        dn = self._damping_times(nu_r, nu_r)
        nu_c = (nu[0] - nu_r[0], nu[1] - nu_r[1], nu[2] - nu_r[2])
        ncd = _cross(omega, nu_c)  # nu_c_dot = -omega x nu_c: M_A nu_c_dot = -M_A[:, :3] (omega x nu_c)
        return [c_rb[i] + c_a[i] + dn[i] + g[i] + (m0 * ncd[0] + m1 * ncd[1] + m2 * ncd[2])
                for i, (m0, m1, m2) in enumerate(self._M_A_lin)]


__all__ = ["COMMAND_RTOL", "KernelOutput", "MBCKernel"]
