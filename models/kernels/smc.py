"""The sliding-mode controller (:class:`auv_cosim.models.control.SMC`, eq. 29) in plain floats.

The same law as the reference, both forms (``rows``, the default, and ``paper``), with and
without a current measurement:

    s = e_dot + lambda e, eta_r_dot = eta_d_dot + lambda e, eta_r_ddot = eta_d_ddot + lambda e_dot,
    tau^a = M^a eta_r_ddot + (C^a + D^a) eta_r_dot + K_s s + K sat(s / phi),

with the earth-frame terms of the actuated rows from :class:`auv_cosim.models.kernels.actuated.Frame`
(shared with the MBC) and the controllers' force-to-command mapping
:class:`auv_cosim.models.kernels.mapping.CommandMap`. The element-wise parts are the reference's
operations in its order; the matrix products are taken in another order than the
reference's BLAS products, so the command agrees to rounding (bounded, like the MBC's, by
:data:`auv_cosim.models.kernels.mbc.COMMAND_RTOL` relative to the actuator limits on the states of
real runs).
"""
from __future__ import annotations

from typing import Any, Sequence

from ..control import SMC
from .actuated import Frame, Memoryless
from .mapping import CommandMap
from .mbc import KernelOutput


class SMCKernel(Memoryless):
    """:class:`auv_cosim.models.control.SMC` (and its model) in floats; ``command`` as the law's."""

    __slots__ = ("law", "_frame", "_map", "_lam", "_phi", "_K_s", "_K", "_rows")

    def __init__(self, law: SMC) -> None:
        g = law.gains
        self.law = law
        self._frame = Frame(law.model)
        self._map = CommandMap(law.model, law.mapping)
        self._lam, self._phi = float(g.lam), float(g.phi)
        self._K_s = tuple(float(v) for v in g.K_s)
        self._K = tuple(float(v) for v in g.K)
        self._rows = law.form == "rows"

    def command(self, eta: Sequence[float], nu: Sequence[float], eta_d: Sequence[float],
                eta_d_dot: Sequence[float], eta_d_ddot: Sequence[float], state: Any = None,
                v_c: Sequence[float] | None = None) -> KernelOutput:
        """:meth:`auv_cosim.models.control.TrackingController.command` of the SMC, in floats."""
        frame = self._frame
        m = frame.measure(eta, nu, eta_d, eta_d_dot, v_c)
        cphi, sphi, cth, sth, tth, sec, R, _, nu_r, _, e, e_dot = m
        lam = self._lam
        e0, e1, e2 = e
        ed0, ed1, ed2 = e_dot
        s0, s1, s2 = ed0 + lam * e0, ed1 + lam * e1, ed2 + lam * e2
        rd0 = eta_d_dot[0] + lam * e0
        if v_c is not None:
            rd0 = rd0 - v_c[0]  # the reference velocity relative to the water
        rd = (rd0, eta_d_dot[1] + lam * e1, eta_d_dot[2] + lam * e2)
        a0, a1, a2 = eta_d_ddot[0] + lam * ed0, eta_d_ddot[1] + lam * ed1, eta_d_ddot[2] + lam * ed2
        td = frame.t_dot(cphi, sphi, sth, tth, sec, nu[3], nu[4], nu[5])
        t1, t2, G, py = frame.rows_terms(m, td, rd, self._rows)
        (G00, G01, G02), (G10, G11, G12), (G20, G21, G22) = G
        Ks, K, phi = self._K_s, self._K, self._phi
        target = [G00 * a0 + G01 * a1 + G02 * a2 + py[0] + Ks[0] * s0 + K[0] * min(max(s0 / phi, -1.0), 1.0),
                  G10 * a0 + G11 * a1 + G12 * a2 + py[1] + Ks[1] * s1 + K[1] * min(max(s1 / phi, -1.0), 1.0),
                  G20 * a0 + G21 * a1 + G22 * a2 + py[2] + Ks[2] * s2 + K[2] * min(max(s2 / phi, -1.0), 1.0)]
        f_raw, f, saturated = self._map.command_rows(R[0], t1, t2, target, nu_r[0], v_c is not None)
        return KernelOutput(f, f_raw, saturated, target, e, e_dot)


__all__ = ["SMCKernel"]
