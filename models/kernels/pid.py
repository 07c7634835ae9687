"""The PID controller (:class:`auv_cosim.models.control.PID`, eq. 28) in plain floats.

``B_eta^a f = K_P e + K_D e_dot + K_I z`` with the integral z of the errors as the state,
advanced by forward Euler (z[n+1] = z[n] + h e[n]), and the controllers' force-to-command
mapping :class:`auv_cosim.models.kernels.mapping.CommandMap` for ``P = S_a J^-T``. The law, the
errors and the integral are the reference's operations in its order; only the measured
``eta_dot`` (three sums that the reference takes with BLAS, where a fused multiply-add may
round once instead of twice) and the mapping's projection ``P C`` can differ by rounding:
the command agrees with the reference within :data:`auv_cosim.models.kernels.mbc.COMMAND_RTOL`
relative to the actuator limits on the states of real runs (tested).
"""
from __future__ import annotations

import math
from typing import Any, Sequence

from ..control import PID
from ..kinematics import check_pitch
from .mapping import CommandMap
from .mbc import KernelOutput

_PI = math.pi
_TWO_PI = 2.0 * math.pi  #: the period of ssa (rad)


class PIDKernel:
    """:class:`auv_cosim.models.control.PID` (and its model) in floats; ``command`` and ``advance`` as the law's."""

    __slots__ = ("law", "_map", "_K_P", "_K_I", "_K_D")

    def __init__(self, law: PID) -> None:
        g = law.gains
        self.law = law
        self._map = CommandMap(law.model, law.mapping)
        self._K_P = tuple(float(v) for v in g.K_P)
        self._K_I = tuple(float(v) for v in g.K_I)
        self._K_D = tuple(float(v) for v in g.K_D)

    def initial_state(self) -> tuple[float, float, float]:
        """The integral of the errors [x, theta, psi] at t = 0 (m s, rad s)."""
        return (0.0, 0.0, 0.0)

    def advance(self, state: Sequence[float], output: Any, h: float) -> tuple[float, float, float]:
        """z + h e: the integral after one step of length h that began with ``output``."""
        e = output.e
        return (state[0] + h * e[0], state[1] + h * e[1], state[2] + h * e[2])

    def command(self, eta: Sequence[float], nu: Sequence[float], eta_d: Sequence[float],
                eta_d_dot: Sequence[float], eta_d_ddot: Sequence[float], state: Sequence[float] | None = None,
                v_c: Sequence[float] | None = None) -> KernelOutput:
        """:meth:`auv_cosim.models.control.TrackingController.command` of the PID, in floats."""
        theta, psi = eta[4], eta[5]
        u, v, w, _, q, r = nu
        cth = check_pitch(theta)
        phi = eta[3]
        cphi, sphi, sth = math.cos(phi), math.sin(phi), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        r0 = (cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth)  # R's first row
        sec = 1.0 / cth
        e = [eta_d[0] - eta[0], _PI - (_PI - (eta_d[1] - theta)) % _TWO_PI, _PI - (_PI - (eta_d[2] - psi)) % _TWO_PI]
        e_dot = [eta_d_dot[0] - (r0[0] * u + r0[1] * v + r0[2] * w), eta_d_dot[1] - (cphi * q + -sphi * r),
                 eta_d_dot[2] - (sphi * sec * q + cphi * sec * r)]
        if v_c is not None:  # u_r = u - (R^T v_c)_x
            u = u - (r0[0] * v_c[0] + spsi * cth * v_c[1] + -sth * v_c[2])
        z = (0.0, 0.0, 0.0) if state is None else state
        kp, kd, ki = self._K_P, self._K_D, self._K_I
        target = [kp[0] * e[0] + kd[0] * e_dot[0] + ki[0] * z[0], kp[1] * e[1] + kd[1] * e_dot[1] + ki[1] * z[1],
                  kp[2] * e[2] + kd[2] * e_dot[2] + ki[2] * z[2]]
        f_raw, f, saturated = self._map.command_rows(r0, (0.0, cphi, -sphi), (-sth, cth * sphi, cth * cphi), target,
                                                     u, v_c is not None)
        return KernelOutput(f, f_raw, saturated, target, e, e_dot)


__all__ = ["PIDKernel"]
