"""The model-based controller (:class:`models.control.MBC`, eq. 13) in plain floats.

The same law as the reference, every form (``paper``, ``rows``, ``full``), both damping
velocities, with and without a current measurement; the matrix products of the reference
are replaced by products of vectors that use only what the actuated rows need: the
``paper`` and ``rows`` forms through :class:`models.kernels.actuated.Frame` (shared with the
SMC), ``full`` with ``P = (J M^-1)^a`` from the rows of M^-1 and (J_dot nu)^a row by row.

The order of the floating-point operations differs from the reference's matrix products
(which BLAS may also evaluate with fused multiply-adds), so the command agrees with the
reference to rounding, not to the bit: the tests bound the difference on the states of
real runs by :data:`COMMAND_RTOL` relative to the command's limits. ``bandwidth_scaling``
(a saturation remedy that is off by default) is evaluated by the reference's
:func:`models.control._bandwidth_scale` on arrays made from the kernel's floats. The
force-to-command mapping is the controllers' shared :class:`models.kernels.mapping.CommandMap`.
"""
from __future__ import annotations

from typing import Any, NamedTuple, Sequence

import numpy as np

from ..control import MBC, _bandwidth_scale
from ..dynamics import _coriolis
from .actuated import Frame, Memoryless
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


class MBCKernel(Memoryless):
    """:class:`models.control.MBC` (and its model) in floats; ``command`` as the law's."""

    __slots__ = ("law", "_frame", "_M_C", "_M_RB", "_M_A_C", "_K_P", "_K_D", "_omega_n", "_full", "_rows",
                 "_desired", "_scaling", "_mapping", "_map")

    def __init__(self, law: MBC) -> None:
        model = law.model
        k = model.kernel
        self.law = law
        self._frame = Frame(model)
        self._M_C, self._M_RB, self._M_A_C = k.M_C, k.M_RB, k.M_A_C  # flat, for _coriolis
        self._K_P = tuple(float(v) for v in law.gains.K_P)
        self._K_D = tuple(float(v) for v in law.gains.K_D)
        self._omega_n = np.sqrt(np.asarray(law.gains.K_P, dtype=float))
        self._full = law.form == "full"
        self._rows = law.form == "rows"
        self._desired = law.damping_velocity == "desired"
        self._scaling = law.bandwidth_scaling
        self._mapping = law.mapping
        self._map = CommandMap(model, law.mapping)

    def command(self, eta: Sequence[float], nu: Sequence[float], eta_d: Sequence[float],
                eta_d_dot: Sequence[float], eta_d_ddot: Sequence[float], state: Any = None,
                v_c: Sequence[float] | None = None) -> KernelOutput:
        """:meth:`models.control.TrackingController.command` of the MBC, in floats."""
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
            Mi0, Mi1, Mi2, _, Mi4, Mi5 = frame.M_inv
            T21, T22 = sphi * sec, cphi * sec
            P = ([R0[0] * x + R0[1] * y + R0[2] * z for x, y, z in zip(Mi0, Mi1, Mi2)],
                 [cphi * x - sphi * y for x, y in zip(Mi4, Mi5)],
                 [T21 * x + T22 * y for x, y in zip(Mi4, Mi5)])
            G = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
            n = self._full_inverse_terms(nu, nu_r, v_c is not None, g)
            u, v, w = nu[0], nu[1], nu[2]
            wv0, wv1, wv2 = q * w - r * v, r * u - p * w, p * v - q * u  # (J_dot nu)^a: R S(omega) v, T_dot omega
            jd = (R0[0] * wv0 + R0[1] * wv1 + R0[2] * wv2, td[2] * q + td[3] * r, td[4] * q + td[5] * r)
            base = [eta_d_ddot[i] - jd[i] + (P[i][0] * n[0] + P[i][1] * n[1] + P[i][2] * n[2] + P[i][3] * n[3]
                                             + P[i][4] * n[4] + P[i][5] * n[5]) for i in range(3)]
        else:
            if self._desired:
                vel = eta_d_dot if v_c is None else (eta_d_dot[0] - v_c[0], eta_d_dot[1], eta_d_dot[2])
            else:
                vel = (v_r[0], v_r[4], v_r[5])
            t1, t2, G, py = frame.rows_terms(m, td, vel, self._rows)
            r00, r01, r02 = R[0]
            pg = (r00 * g[0] + r01 * g[1] + r02 * g[2], t1[0] * g[3] + t1[1] * g[4] + t1[2] * g[5],
                  t2[0] * g[3] + t2[1] * g[4] + t2[2] * g[5])
            base = [G[i][0] * a0 + G[i][1] * a1 + G[i][2] * a2 + py[i] + pg[i] for i in range(3)]
        f0, f1, f2 = d0 + p0, d1 + p1, d2 + p2
        target = [base[i] + G[i][0] * f0 + G[i][1] * f1 + G[i][2] * f2 for i in range(3)]
        relative = v_c is not None
        if self._scaling:
            alpha = _bandwidth_scale(self.law.model, np.array(P if self._full else self._rows_P(R[0], t1, t2)),
                                     np.array(G), np.array(target), np.array([d0, d1, d2]), np.array([p0, p1, p2]),
                                     nu_r[0], self._mapping, relative=relative, omega_n=self._omega_n).tolist()
            f0 = alpha[0] * d0 + alpha[0] * alpha[0] * p0
            f1 = alpha[1] * d1 + alpha[1] * alpha[1] * p1
            f2 = alpha[2] * d2 + alpha[2] * alpha[2] * p2
            target = [base[i] + G[i][0] * f0 + G[i][1] * f1 + G[i][2] * f2 for i in range(3)]
        if self._full:
            f_raw, f, saturated = self._map.command(P, target, nu_r[0], relative)
        else:
            f_raw, f, saturated = self._map.command_rows(R[0], t1, t2, target, nu_r[0], relative)
        return KernelOutput(f=f, f_raw=f_raw, saturated=saturated, target=target, e=list(e), e_dot=list(e_dot))

    @staticmethod
    def _rows_P(r0, t1, t2) -> list[list[float]]:
        return [[r0[0], r0[1], r0[2], 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, *t1], [0.0, 0.0, 0.0, *t2]]

    def _full_inverse_terms(self, nu, nu_r, current: bool, g) -> list[float]:
        """n(eta, nu) of models.control._full_inverse_terms: M nu_dot = tau - n."""
        frame = self._frame
        if not current:
            c = _coriolis(self._M_C, *nu)
            dn = frame.damping_times(nu, nu)
            return [c[i] + dn[i] + g[i] for i in range(6)]
        c_rb = _coriolis(self._M_RB, *nu)
        c_a = _coriolis(self._M_A_C, *nu_r)
        dn = frame.damping_times(nu_r, nu_r)
        p, q, r = nu[3], nu[4], nu[5]
        nc0, nc1, nc2 = nu[0] - nu_r[0], nu[1] - nu_r[1], nu[2] - nu_r[2]
        # nu_c_dot = -omega x nu_c: M_A nu_c_dot = -M_A[:, :3] (omega x nu_c)
        x0, x1, x2 = q * nc2 - r * nc1, r * nc0 - p * nc2, p * nc1 - q * nc0
        return [c_rb[i] + c_a[i] + dn[i] + g[i] + (m0 * x0 + m1 * x1 + m2 * x2)
                for i, (m0, m1, m2) in enumerate(frame.M_A_lin)]


__all__ = ["COMMAND_RTOL", "KernelOutput", "MBCKernel"]
