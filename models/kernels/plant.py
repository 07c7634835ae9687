"""The plant step in plain floats: :func:`auv_cosim.models.plant.step` (derivative, RK4, actuators)
and the Vehicle's outputs, without numpy in the per-step path.

The state is a list of 15 floats ``[eta (6), nu (6), a (3)]`` as in :mod:`auv_cosim.models.plant`.
Every operation is the reference's, in the reference's order, so that a step gives the
same bits as :func:`auv_cosim.models.plant.step` (checked on the states of real runs by the tests).
A model of a shipped structure steps through a written-out form of the same step
(:mod:`auv_cosim.models.kernels.plant_forms`, written by :mod:`auv_cosim.models.kernels.plant_codegen`: the
loops unrolled, the products of +0.0 coefficients left out without changing a bit); any
other model, and any step in which a form meets an infinity or a refusal, goes through
:meth:`PlantKernel.derivative` and its RK4 step, the reference's operations one by one.
The only exception is :meth:`PlantKernel.outputs`' ``eta_dot = J(eta) nu``, whose
reference is a numpy matrix product (BLAS, which may fuse multiply-adds): it differs from
the reference by at most :data:`ETA_DOT_ULPS` units in the last place of the sum of the
magnitudes of each row's terms. ``eta_dot`` is an output only; no state depends on it.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

from ..dynamics import VehicleModel, _coriolis, _mv6
from ..errors import NonFiniteError, number_text
from ..kinematics import COS_THETA_MIN, check_pitch
from .plant_forms import FORMS

#: Bound of :meth:`PlantKernel.outputs`' eta_dot against the reference, in units in the last
#: place of sum_k |J_ik nu_k| for each row i (-): two sums of three products, each within
#: 2 u sum_k |J_ik nu_k| (u = 2^-53) of the exact value.
ETA_DOT_ULPS = 4.0
STATE_SIZE = 15
#: The coefficients whose products a written-out form may leave out where they are +0.0.
DROPPABLE = frozenset(("M_inv", "M_C", "M_RB", "M_A_C", "M_A_lin", "surfaces"))


def is_positive_zero(value: float) -> bool:
    """True for +0.0 only (a product with -0.0 keeps its place: its sign is not that of 0.0 * x)."""
    return value == 0.0 and math.copysign(1.0, value) > 0.0


def restoring_coefficients(model: VehicleModel) -> tuple[float, ...]:
    """The coefficients of g(eta) (N, N m), each formed as in ``VehicleModel._restoring``:
    (W - B, -(W - B), -(y_G W - y_B B), z_G W - z_B B, x_G W - x_B B, -(x_G W - x_B B), y_G W - y_B B)."""
    p = model.params
    W, B = p.W, p.B
    xg, yg, zg = p.r_G
    xb, yb, zb = p.r_B
    return (W - B, -(W - B), -(yg * W - yb * B), zg * W - zb * B, xg * W - xb * B, -(xg * W - xb * B),
            yg * W - yb * B)


def coefficients(model: VehicleModel) -> dict[str, tuple[float, ...]]:
    """Every coefficient the plant step reads, by group, flat: the 6x6 matrices row-major,
    ``M_A_lin`` 6x3, one value per damping term, six per control-surface row, g(eta)'s seven,
    the thrust roll arm, the actuators' (thrust lag, surface lag, surface rate limit)."""
    k = model.kernel
    act = model.params.actuators
    return {"M_inv": k.M_inv, "M_C": k.M_C, "M_RB": k.M_RB, "M_A_C": k.M_A_C,
            "M_A_lin": tuple(v for row in k.M_A_lin for v in row),
            "linear": tuple(c for _, _, c in k.linear), "quadratic": tuple(c for _, _, c in k.quadratic),
            "products": tuple(c for *_, c in k.products),
            "surfaces": tuple(v for _, *row in k.surfaces for v in row),
            "restoring": restoring_coefficients(model), "arm": (k.thrust_roll_arm,),
            "actuators": (act.thrust_time_constant, act.surface_time_constant, act.surface_rate_max)}


def structure(model: VehicleModel) -> tuple[tuple[tuple[int, ...], ...], ...]:
    """What a written-out form fixes: the (row, column) of each linear and quadratic damping
    term and the (row, a, b) of each product term in the reference's order, and the rows with
    control-surface terms."""
    k = model.kernel
    return (tuple((i, j) for i, j, _ in k.linear), tuple((i, j) for i, j, _ in k.quadratic),
            tuple((i, a, b) for i, a, b, _ in k.products), tuple(i for i, *_ in k.surfaces))


def written_form(model: VehicleModel) -> tuple[str, Callable[..., list[float]], tuple[float, ...]] | None:
    """The form of :mod:`auv_cosim.models.kernels.plant_forms` that fits the model and leaves out the
    most products: (name, step, its coefficients), or None (the model steps through
    :meth:`PlantKernel.derivative`)."""
    table, shape = coefficients(model), structure(model)
    fits = []
    for n, (name, form_structure, dropped, kept, step) in enumerate(FORMS):
        if form_structure != shape:
            continue
        left_out = [table[key][i] for key, indices in dropped for i in indices]
        if all(is_positive_zero(v) for v in left_out):
            fits.append((len(left_out), -n, name, step, kept))
    if not fits:
        return None
    _, _, name, step, kept = max(fits)  # the fitting form that leaves out the most products
    return name, step, tuple(table[key][i] for key, indices in kept for i in indices)


def _check_finite(what: str, values: Sequence[float]) -> None:
    """:func:`auv_cosim.models.plant.check_finite` on a sequence of floats."""
    if math.isfinite(sum(values)):
        return  # the cheap test first; a sum that overflows falls through to the check of each
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise NonFiniteError(f"{what}[{i}] = {number_text(v)}: must be finite")


class PlantKernel:
    """One plant (a :class:`~auv_cosim.models.dynamics.VehicleModel`) stepped in plain floats."""

    __slots__ = ("model", "_M_inv", "_M_C", "_M_RB", "_M_A_C", "_M_A_lin", "_rows", "_arm", "_surfaces",
                 "_restoring", "_limits", "_tau_thrust", "_tau_surface", "_rate_max", "_ideal", "_any_ideal",
                 "form", "_form_step", "_form_coefficients")

    def __init__(self, model: VehicleModel) -> None:
        k = model.kernel
        self.model = model
        self._M_inv, self._M_C, self._M_RB, self._M_A_C = k.M_inv, k.M_C, k.M_RB, k.M_A_C
        self._M_A_lin = k.M_A_lin
        # per force row: (linear (j, c), quadratic (j, c), products (a, b, c)), in the reference's order
        self._rows = tuple((tuple((j, c) for i_, j, c in k.linear if i_ == i),
                            tuple((j, c) for i_, j, c in k.quadratic if i_ == i),
                            tuple((a, b, c) for i_, a, b, c in k.products if i_ == i)) for i in range(6))
        self._arm = k.thrust_roll_arm
        self._surfaces = k.surfaces
        self._restoring = restoring_coefficients(model)
        act = model.params.actuators
        self._limits = (act.thrust_max, act.surface_max, act.surface_max)
        self._tau_thrust, self._tau_surface = act.thrust_time_constant, act.surface_time_constant
        self._rate_max = act.surface_rate_max
        self._ideal = (act.thrust_time_constant == 0.0, act.surface_time_constant == 0.0,
                       act.surface_time_constant == 0.0)
        self._any_ideal = any(self._ideal)
        found = written_form(model)
        #: the name of the written-out form the step runs (:mod:`auv_cosim.models.kernels.plant_forms`), or None
        self.form = None if found is None else found[0]
        self._form_step = None if found is None else found[1]
        self._form_coefficients = None if found is None else found[2]

    # ------------------------------------------------------------------ derivative
    def derivative(self, x: Sequence[float], c_sat: Sequence[float], current: Sequence[float] | None,
                   tau_d: Sequence[float] | None) -> list[float]:
        """x_dot of :func:`auv_cosim.models.plant.derivative`, as a list."""
        _, _, _, phi, theta, psi, u, v, w, p, q, r, thrust, d_s, d_r = x
        cth = check_pitch(theta)
        cphi, sphi, sth = math.cos(phi), math.sin(phi), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        # R(Theta) row by row (auv_cosim.models.kinematics.rotation_rows)
        R0, R1, R2 = cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth
        R3, R4, R5 = spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi
        R6, R7, R8 = -sth, cth * sphi, cth * cphi
        if current is None:
            ur, vr, wr = u, v, w
        else:
            cx, cy, cz = current
            bx = R0 * cx + R3 * cy + R6 * cz  # v_c^b = R^T v_c^e
            by = R1 * cx + R4 * cy + R7 * cz
            bz = R2 * cx + R5 * cy + R8 * cz
            ur, vr, wr = u - bx, v - by, w - bz
        tau = self._control_force(ur, thrust, d_s, d_r)
        if tau_d is not None:
            tau = [a + b for a, b in zip(tau, tau_d)]
        if current is None:
            C = _coriolis(self._M_C, u, v, w, p, q, r)
            rhs = [tau[0] - C[0], tau[1] - C[1], tau[2] - C[2], tau[3] - C[3], tau[4] - C[4], tau[5] - C[5]]
        else:
            c_rb = _coriolis(self._M_RB, u, v, w, p, q, r)
            c_a = _coriolis(self._M_A_C, ur, vr, wr, p, q, r)
            nx, ny, nz = r * by - q * bz, p * bz - r * bx, q * bx - p * by  # nu_c_dot = -omega x v_c^b
            rhs = [tau[i] - c_rb[i] - c_a[i] + m0 * nx + m1 * ny + m2 * nz
                   for i, (m0, m1, m2) in enumerate(self._M_A_lin)]
        U = math.sqrt(ur * ur + vr * vr + wr * wr)
        nr = (ur, vr, wr, p, q, r)
        for i, (linear, quadratic, products) in enumerate(self._rows):
            acc = rhs[i]
            for j, c in linear:
                acc += c * U * nr[j]
            for j, c in quadratic:
                acc += c * abs(nr[j]) * nr[j]
            for a, b, c in products:
                acc += c * nr[a] * nr[b]
            rhs[i] = acc
        # g(eta) as VehicleModel._restoring (the cosines and sines of the same angles)
        wb, n_wb, n_y, z_, x_, n_x, y_ = self._restoring
        g0 = wb * sth
        g1 = n_wb * cth * sphi
        g2 = n_wb * cth * cphi
        g3 = n_y * cth * cphi + z_ * cth * sphi
        g4 = z_ * sth + x_ * cth * cphi
        g5 = n_x * cth * sphi - y_ * sth
        nu_dot = _mv6(self._M_inv, (rhs[0] - g0, rhs[1] - g1, rhs[2] - g2, rhs[3] - g3, rhs[4] - g4, rhs[5] - g5))
        a0 = a1 = a2 = 0.0  # auv_cosim.models.actuators.actuator_rate
        if self._tau_thrust > 0.0:
            a0 = (c_sat[0] - thrust) / self._tau_thrust
        if self._tau_surface > 0.0:
            limit, tc = self._rate_max, self._tau_surface
            a1 = min(max((c_sat[1] - d_s) / tc, -limit), limit)
            a2 = min(max((c_sat[2] - d_r) / tc, -limit), limit)
        sq_cr = sphi * q + cphi * r
        return [R0 * u + R1 * v + R2 * w, R3 * u + R4 * v + R5 * w, R6 * u + R7 * v + R8 * w,
                p + sq_cr * sth / cth, cphi * q - sphi * r, sq_cr / cth,
                *nu_dot, a0, a1, a2]

    def _control_force(self, u_r: float, thrust: float, d_s: float, d_r: float) -> list[float]:
        """:meth:`VehicleModel.control_force_floats`."""
        qq = u_r * abs(u_r)
        tau = [0.0, 0.0, 0.0, self._arm * thrust, 0.0, 0.0]
        tau[0] = thrust
        for i, ls, lr, os_, or_, es, er in self._surfaces:
            tau[i] += qq * (ls * d_s + lr * d_r + os_ * d_s * abs(d_s) + or_ * d_r * abs(d_r)
                            + es * d_s * d_s + er * d_r * d_r)
        return tau

    # ------------------------------------------------------------------ step
    def step(self, x: Sequence[float], cmd: Sequence[float], h: float, v_c_e: Sequence[float] | None = None,
             tau_d: Sequence[float] | None = None) -> list[float]:
        """:func:`auv_cosim.models.plant.step`: one RK4 step of length h; returns the new state (a list)."""
        _check_finite("command", cmd)
        if v_c_e is not None:
            _check_finite("current velocity", v_c_e)
        if tau_d is not None:
            _check_finite("disturbance", tau_d)
        t_max, s_max = self._limits[0], self._limits[1]
        # min(max(c, -limit), limit) as conditional expressions (the same result, fewer calls)
        c0, c1, c2 = cmd[0], cmd[1], cmd[2]
        c0 = -t_max if -t_max > c0 else c0
        c1 = -s_max if -s_max > c1 else c1
        c2 = -s_max if -s_max > c2 else c2
        c_sat = [t_max if t_max < c0 else c0, s_max if s_max < c1 else c1, s_max if s_max < c2 else c2]
        x0 = x
        if self._any_ideal:
            x0 = list(x)
            for i, ideal in enumerate(self._ideal):
                if ideal:
                    x0[12 + i] = c_sat[i]
        x1 = None
        if self._form_step is not None:
            try:
                x1 = self._form_step(self._form_coefficients, x0, c_sat[0], c_sat[1], c_sat[2], h, v_c_e, tau_d)
            except ValueError:  # a pitch beyond its limit, or the trigonometry of a stage gone infinite
                x1 = None
        if x1 is None or not math.isfinite(sum(x1)):
            # the general path: the reference's operations (where the form met an infinity, the
            # reference may hold 0.0 * inf = nan), its refusals and their messages
            x1 = self._rk4(x0, c_sat, h, v_c_e, tau_d)
            if not math.isfinite(sum(x1)) and not all(math.isfinite(value) for value in x1):
                raise NonFiniteError("vehicle state diverged (non-finite after the integration step)")
        return x1

    def _rk4(self, x0: Sequence[float], c_sat: Sequence[float], h: float, v_c_e: Sequence[float] | None,
             tau_d: Sequence[float] | None) -> list[float]:
        """The RK4 step over :meth:`derivative` (the general path)."""
        f = self.derivative
        half = 0.5 * h
        k1 = f(x0, c_sat, v_c_e, tau_d)
        k2 = f([a + half * b for a, b in zip(x0, k1)], c_sat, v_c_e, tau_d)
        k3 = f([a + half * b for a, b in zip(x0, k2)], c_sat, v_c_e, tau_d)
        k4 = f([a + h * b for a, b in zip(x0, k3)], c_sat, v_c_e, tau_d)
        sixth = h / 6.0
        return [a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x0, k1, k2, k3, k4)]

    # ------------------------------------------------------------------ outputs
    @staticmethod
    def eta_dot(x: Sequence[float]) -> list[float]:
        """eta_dot = J(eta) nu (:func:`auv_cosim.models.plant.outputs_eta_dot`, see :data:`ETA_DOT_ULPS`)."""
        return PlantKernel.outputs(x)[12:18]

    @staticmethod
    def outputs(x: Sequence[float]) -> list[float]:
        """The Vehicle FMU's outputs of a state: eta, nu, eta_dot = J(eta) nu, the actuator states
        (one list)."""
        x_n, y_n, z_n, phi, theta, psi, u, v, w, p, q, r, thrust, d_s, d_r = x
        cth = math.cos(theta)
        if not abs(cth) > COS_THETA_MIN:
            check_pitch(theta)  # raises, naming the pitch
        cphi, sphi, sth = math.cos(phi), math.sin(phi), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        tth = sth / cth
        return [x_n, y_n, z_n, phi, theta, psi, u, v, w, p, q, r,
                cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * v + (spsi * sphi + cpsi * cphi * sth) * w,
                spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * v + (-cpsi * sphi + sth * spsi * cphi) * w,
                -sth * u + cth * sphi * v + cth * cphi * w,
                p + sphi * tth * q + cphi * tth * r,
                cphi * q - sphi * r,
                sphi / cth * q + cphi / cth * r,
                thrust, d_s, d_r]


__all__ = ["ETA_DOT_ULPS", "STATE_SIZE", "PlantKernel"]
