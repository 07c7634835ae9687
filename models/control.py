"""Tracking control laws of the paper: MBC (eq. 13), PID (eq. 28), SMC (eq. 29).

All three act on the actuated earth-frame states ``eta^a = [x, theta, psi]`` (eq. 9-11)
and share one interface and one force-to-command mapping:

1. the law gives a desired generalised force as a linear condition on the body force
   tau, ``P tau = t`` (P is 3x6; for the paper's form P = S_a J^-T, the actuated rows of
   ``B_eta = J^-T B``, eq. 7);
2. :func:`force_to_command` solves ``P tau(f) = t`` for ``f = [T, delta_s, delta_r]``
   (``tau(f) = B f`` plus the surfaces' quadratic terms, so the solve is a few Newton
   steps on ``P B(f)``), with the surfaces' ``u|u|`` effectiveness floored at a documented
   speed, because ``B`` is singular at zero speed;
3. the command is saturated at the controller model's actuator limits.

Errors: ``e = eta_d^a - eta^a`` with the angle errors wrapped to (-pi, pi], and
``e_dot = eta_d_dot^a - eta_dot^a`` with ``eta_dot = J(eta) nu`` (the paper's eta tilde).
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar, Sequence

import numpy as np

from .actuators import limits
from .dynamics import VehicleModel, earth_frame_terms, m2c
from .errors import ModelError, ParameterError, number_text
from .kinematics import jacobians, ssa

#: Indices of the actuated states x, theta, psi in eta (eq. 9).
ACTUATED = (0, 4, 5)
_A = np.array(ACTUATED)
_IX = np.ix_(_A, _A)  # the actuated block of a 6x6 matrix


def _gain_vector(name: str, values, *, positive: bool = True) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (3,):
        raise ParameterError(f"{name} = {values!r}: must be 3 diagonal values (x, theta, psi)")
    for label, v in zip(("x", "theta", "psi"), arr):
        if not math.isfinite(v) or (v <= 0 if positive else v < 0):
            kind = "positive" if positive else "non-negative"
            raise ParameterError(f"{name}[{label}] = {number_text(v)}: must be finite and {kind}")
    arr.setflags(write=False)
    return arr


def _positive(name: str, value: float, *, strict: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or (value <= 0 if strict else value < 0):
        kind = "positive" if strict else "non-negative"
        raise ParameterError(f"{name} = {number_text(value)}: must be finite and {kind}")
    return float(value)


class ControlError(ModelError):
    """The control law cannot produce a command (e.g. the input matrix is singular)."""


# --------------------------------------------------------------------------- mapping

@dataclass(frozen=True)
class CommandMapping:
    """Options of the force-to-command mapping shared by the three controllers.

    ``speed_floor``: the surfaces' effectiveness ``u|u|`` is taken as at least
    ``speed_floor^2`` when the mapping is inverted (forward motion assumed), so that the
    inverse exists at zero speed; below that speed the commands are smaller than an exact
    inverse would give (and would saturate anyway).
    ``recompute_thrust``: after the surfaces are saturated, the thrust is solved again from
    the surge row with the surfaces at their limited angles, so that it compensates the
    drag the surfaces really make (the surge row is the only one that thrust drives).
    """

    speed_floor: float = 0.3        #: m/s
    recompute_thrust: bool = True
    max_iterations: int = 20        #: Newton iterations (-)
    tolerance: float = 1e-12        #: relative step size that ends the iteration (-)

    def __post_init__(self) -> None:
        _positive("mapping.speed_floor", self.speed_floor)
        _positive("mapping.tolerance", self.tolerance)
        if isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, int) \
                or self.max_iterations < 1:
            raise ParameterError(f"mapping.max_iterations = {self.max_iterations!r}: must be a positive integer")


def effective_speed(u: float, mapping: CommandMapping, *, signed: bool = False) -> float:
    """Surge speed at which the inverse evaluates the surfaces.

    Unsigned (the ground speed, direction of the flow unknown): sqrt(max(u|u|, floor^2)),
    never below the floor, so the fins are always taken as acting forward and a wrong sign
    of u can never reverse the commanded polarity. Signed (the water-relative speed u_r,
    known from a current measurement): the magnitude floored, the sign of u_r kept, so
    that the polarity of the fins is right at any u_r (reversed when the water flows past
    them from behind).
    """
    if signed:
        return math.copysign(math.sqrt(max(u * u, mapping.speed_floor ** 2)), u)
    return math.sqrt(max(u * abs(u), mapping.speed_floor ** 2))


def _solve3(A: Sequence[Sequence[float]], b: Sequence[float]) -> list[float] | None:
    """Solve a 3x3 system by Cramer's rule in plain floats; None if it is singular."""
    (a, b1, c), (d, e, f), (g, h, i) = A
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + b1 * co1 + c * co2
    scale = max(abs(a), abs(b1), abs(c)) * max(abs(d), abs(e), abs(f)) * max(abs(g), abs(h), abs(i))
    if not abs(det) > 1e-14 * scale:
        return None
    r0, r1, r2 = b
    x0 = (r0 * co0 + b1 * (f * r2 - r1 * i) + c * (r1 * h - e * r2)) / det
    x1 = (a * (r1 * i - f * r2) + r0 * co1 + c * (d * r2 - r1 * g)) / det
    x2 = (a * (e * r2 - r1 * h) + b1 * (r1 * g - d * r2) + r0 * co2) / det
    return [x0, x1, x2]


def force_to_command(model: VehicleModel, P: np.ndarray, target: np.ndarray, u: float,
                     mapping: CommandMapping, *, relative: bool = False
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve ``P tau(f) = target`` for f = [T, delta_s, delta_r].

    Returns (f, f_saturated, saturated): the exact solution, the command within the
    actuator limits, and per channel whether the limit was hit. ``tau(f)`` is the
    model's control force (:meth:`VehicleModel.control_force`) at the floored surge
    speed (see :class:`CommandMapping` and :func:`effective_speed`; ``relative``: u is the
    water-relative u_r and its sign is kept): thrust along ``model.thrust_axis`` plus, per
    surface, q (C_d delta + C_dd h(delta)) with q = u|u|. Projected through P, each row is
    ``(P thrust_axis)_i T + sum_s (a_is delta_s + b_is delta_s|delta_s| + c_is delta_s^2)``;
    Newton's method on these three equations converges in a few steps from zero. Raises
    :class:`ControlError` if the Jacobian ``P B`` is singular.
    """
    u_eff = effective_speed(u, mapping, signed=relative)
    q = u_eff * abs(u_eff)
    p0 = (P @ model.thrust_axis).tolist()
    rows = (q * (P @ model.C_all)).tolist()  # [a_s, a_r, b_s, b_r, c_s, c_r] per row
    f_raw, f, saturated = solve_command(p0, rows, [float(v) for v in target], u, mapping, model.params.actuators)
    return np.array(f_raw), np.array(f), np.array(saturated)


def solve_command(p0: list[float], rows: list[list[float]], target: list[float], u: float,
                  mapping: CommandMapping, act) -> tuple[list[float], list[float], list[bool]]:
    """The float core of :func:`force_to_command`: solve the three projected rows
    ``p0_i T + sum_s (a_is delta_s + b_is delta_s|delta_s| + c_is delta_s^2) = target_i``
    (``rows[i] = [a_s, a_r, b_s, b_r, c_s, c_r]``) and saturate at the actuator limits
    ``act``; returns (f_raw, f, saturated) as lists. ``u`` names the speed in errors.
    """
    t0, t1, t2 = target
    (p00, p10, p20) = p0
    (a00, a01, b00, b01, c00, c01), (a10, a11, b10, b11, c10, c11), (a20, a21, b20, b21, c20, c21) = rows

    def residual(T: float, d0: float, d1: float) -> tuple[float, float, float]:
        q0, q1 = d0 * abs(d0), d1 * abs(d1)
        s0, s1 = d0 * d0, d1 * d1
        return (p00 * T + a00 * d0 + b00 * q0 + c00 * s0 + a01 * d1 + b01 * q1 + c01 * s1 - t0,
                p10 * T + a10 * d0 + b10 * q0 + c10 * s0 + a11 * d1 + b11 * q1 + c11 * s1 - t1,
                p20 * T + a20 * d0 + b20 * q0 + c20 * s0 + a21 * d1 + b21 * q1 + c21 * s1 - t2)

    def jacobian(d0: float, d1: float) -> list[list[float]]:
        g0, g1 = 2.0 * abs(d0), 2.0 * abs(d1)
        e0, e1 = 2.0 * d0, 2.0 * d1
        return [[p00, a00 + b00 * g0 + c00 * e0, a01 + b01 * g1 + c01 * e1],
                [p10, a10 + b10 * g0 + c10 * e0, a11 + b11 * g1 + c11 * e1],
                [p20, a20 + b20 * g0 + c20 * e0, a21 + b21 * g1 + c21 * e1]]

    # start from the linear solution, with each surface moved to where its own row's
    # a d + b d|d| gives what the linear solution's a d gives (far fewer Newton steps
    # when the demand is far beyond the limits)
    start = _solve3(jacobian(0.0, 0.0), [t0, t1, t2])
    if start is None:
        raise ControlError(f"the actuated input matrix P B is singular at u = {u!r} m/s")
    T, d0, d1 = start
    guess = []
    for d, lins, quads in ((d0, (a00, a10, a20), (b00, b10, b20)), (d1, (a01, a11, a21), (b01, b11, b21))):
        row = 0  # the row where the surface acts most (the first of equals)
        if abs(lins[1]) > abs(lins[row]):
            row = 1
        if abs(lins[2]) > abs(lins[row]):
            row = 2
        lin, quad = lins[row], quads[row]
        if quad != 0.0 and lin * quad > 0.0:
            demand = abs(lin * d)
            d = math.copysign((-abs(lin) + math.sqrt(lin * lin + 4.0 * abs(quad) * demand)) / (2.0 * abs(quad)), d)
        guess.append(d)
    d0, d1 = guess
    tol = mapping.tolerance
    for _ in range(mapping.max_iterations):
        step = _solve3(jacobian(d0, d1), residual(T, d0, d1))
        if step is None:
            raise ControlError(f"the actuated input matrix P B is singular at u = {u!r} m/s")
        T, d0, d1 = T - step[0], d0 - step[1], d1 - step[2]
        if (abs(step[0]) <= tol * (1.0 + abs(T)) and abs(step[1]) <= tol * (1.0 + abs(d0))
                and abs(step[2]) <= tol * (1.0 + abs(d1))):
            break
    if not (math.isfinite(T) and math.isfinite(d0) and math.isfinite(d1)):
        raise ControlError(f"the force-to-command mapping gave a non-finite command {[T, d0, d1]!r}")
    t_max, s_max = act.thrust_max, act.surface_max
    sat = [abs(T) > t_max, abs(d0) > s_max, abs(d1) > s_max]
    T_sat, s0, s1 = min(max(T, -t_max), t_max), min(max(d0, -s_max), s_max), min(max(d1, -s_max), s_max)
    if mapping.recompute_thrust and (sat[1] or sat[2]) and p00 != 0.0:
        # the surge row again, with the surfaces at their limited angles
        thrust = -residual(0.0, s0, s1)[0] / p00  # residual = surface terms - t_0
        sat[0] = abs(thrust) > t_max
        T_sat = min(max(thrust, -t_max), t_max)
    return [T, d0, d1], [T_sat, s0, s1], sat


# --------------------------------------------------------------------------- controllers

@dataclass(frozen=True, eq=False)
class ControlOutput:
    """One evaluation of a control law."""

    f: np.ndarray        #: command within the limits [T, delta_s, delta_r] (N, rad, rad)
    f_raw: np.ndarray    #: exact solution of the mapping, before saturation
    saturated: np.ndarray  #: per channel, True where the limit was hit
    target: np.ndarray   #: the desired generalised force t of P tau = t
    e: np.ndarray        #: position error [x, theta, psi] (m, rad, rad)
    e_dot: np.ndarray    #: velocity error (m/s, rad/s, rad/s)


def tracking_errors(eta: np.ndarray, eta_dot: np.ndarray, eta_d: np.ndarray,
                    eta_d_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """e = eta_d^a - eta^a (angles wrapped) and e_dot = eta_d_dot^a - eta_dot^a."""
    e = np.array([eta_d[0] - eta[0], ssa(eta_d[1] - eta[4]), ssa(eta_d[2] - eta[5])])
    e_dot = np.asarray(eta_d_dot, dtype=float) - eta_dot[_A]
    return e, e_dot


@dataclass(frozen=True, eq=False)
class Measurement:
    """What a control law sees at one instant: the measured state, its kinematics and,
    when the controller measures the current, the water-relative velocities.

    Without a current measurement ``v_c`` is None and ``nu_r``, ``v_r`` are the ground
    velocities ``nu`` and ``eta_dot``.
    """

    eta: np.ndarray       #: [x, y, z, phi, theta, psi] (m, rad)
    nu: np.ndarray        #: [u, v, w, p, q, r] (m/s, rad/s)
    kin: tuple[np.ndarray, np.ndarray, np.ndarray]  #: (J, J^-1, J_dot) at (eta, nu)
    eta_dot: np.ndarray   #: J nu (m/s, rad/s)
    v_c: np.ndarray | None = None  #: earth-frame current (m/s), None when not measured
    nu_r: np.ndarray | None = None  #: nu - [R^T v_c, 0]
    v_r: np.ndarray | None = None   #: J nu_r = eta_dot - [v_c, 0]

    @classmethod
    def of(cls, eta: np.ndarray, nu: np.ndarray, v_c: np.ndarray | None = None) -> "Measurement":
        """The measurement of (eta, nu), with the earth-frame current v_c if it is known."""
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        kin = jacobians(eta, nu)  # raises at the Euler-angle limit
        eta_dot = kin[0] @ nu
        if v_c is None:
            return cls(eta=eta, nu=nu, kin=kin, eta_dot=eta_dot, nu_r=nu, v_r=eta_dot)
        v_c = np.asarray(v_c, dtype=float)
        nu_r = nu.copy()
        nu_r[:3] -= kin[1][:3, :3] @ v_c  # R^T v_c: the current in the body frame
        v_r = eta_dot.copy()
        v_r[:3] -= v_c
        return cls(eta=eta, nu=nu, kin=kin, eta_dot=eta_dot, v_c=v_c, nu_r=nu_r, v_r=v_r)

    @property
    def surge_speed(self) -> float:
        """The surge speed the surfaces act with as far as the controller knows: u_r with a
        current measurement, else the ground speed u."""
        return float(self.nu_r[0])

    def actuated_current(self) -> np.ndarray:
        """The current's part of the actuated earth-frame velocity [x_dot, theta_dot, psi_dot]."""
        return np.zeros(3) if self.v_c is None else np.array([self.v_c[0], 0.0, 0.0])


@dataclass(frozen=True, eq=False)
class TrackingController(ABC):
    """Interface of the three control laws.

    ``model`` is the controller's own internal model (the plant's by default; a
    different parameter set models a mismatch); it also defines the force-to-command
    mapping and the actuator limits. Controller state (the PID integral) is passed in
    and returned, never kept: ``command`` evaluates the law at one instant and
    ``advance`` integrates the state over one step with the error of that instant.

    With a current measurement (``v_c`` given to :meth:`command`), the model terms use
    the water-relative velocity nu_r (eq. 32-33) and the force-to-command mapping the
    water-relative surge speed u_r, with its sign (see :func:`effective_speed`).
    """

    model: VehicleModel
    mapping: CommandMapping = field(default_factory=CommandMapping)
    name: ClassVar[str] = ""

    def initial_state(self) -> np.ndarray:
        """Controller state at t = 0 (empty for memoryless laws)."""
        return np.zeros(0)

    def advance(self, state: np.ndarray, output: ControlOutput, h: float) -> np.ndarray:
        """State after one step of length h that began with ``output``."""
        return state

    @abstractmethod
    def law(self, m: Measurement, e: np.ndarray, e_dot: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray,
            eta_d_ddot: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (P, target) of the condition P tau = target on the body force."""

    def command(self, eta: np.ndarray, nu: np.ndarray, eta_d: np.ndarray, eta_d_dot: np.ndarray,
                eta_d_ddot: np.ndarray, state: np.ndarray | None = None,
                v_c: np.ndarray | None = None) -> ControlOutput:
        """Evaluate the law at measured (eta, nu) and reference (eta_d, eta_d_dot, eta_d_ddot)
        of the actuated states [x, theta, psi]; ``v_c`` is the measured earth-frame current
        (None: the controller does not know it, the paper's case)."""
        m = Measurement.of(eta, nu, v_c)
        e, e_dot = tracking_errors(m.eta, m.eta_dot, eta_d, eta_d_dot)
        P, target = self.law(m, e, e_dot, np.asarray(eta_d, dtype=float),
                             np.asarray(eta_d_dot, dtype=float), np.asarray(eta_d_ddot, dtype=float),
                             self.initial_state() if state is None else state)
        f_raw, f, saturated = force_to_command(self.model, P, target, m.surge_speed, self.mapping,
                                               relative=m.v_c is not None)
        return ControlOutput(f=f, f_raw=f_raw, saturated=saturated, target=target, e=e, e_dot=e_dot)


def _coupling(terms, form: str, vel_a: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """The (C_eta + D_eta) term of the actuated rows, multiplying the velocity vel_a.

    ``"paper"``: the actuated block only (eq. 11), (C + D)^a vel_a. ``"rows"``: the full
    actuated rows times the velocity whose actuated part is vel_a and whose non-actuated
    part (y_dot, z_dot, phi_dot) is that of the measured ``velocity``. In the earth frame
    the coupling of the yaw row with x_dot and with y_dot nearly cancel when the vehicle
    is turned; the block keeps one and drops the other.
    """
    if form == "paper":
        return (terms.C_eta[_IX] + terms.D_eta[_IX]) @ vel_a
    w = velocity.copy()
    w[_A] = vel_a
    return (terms.C_eta[_A] + terms.D_eta[_A]) @ w


def _model_terms(model: VehicleModel, m: Measurement):
    """The earth-frame terms of eq. 7 at the measured state: at nu without a current
    measurement, at the water-relative nu_r with one (eq. 33: C_eta and D_eta act on the
    relative velocity v_r = eta_dot - v_c; J_dot depends on the angular rates only)."""
    return earth_frame_terms(model, m.eta, m.nu_r, m.kin)


def _full_inverse_terms(model: VehicleModel, m: Measurement) -> np.ndarray:
    """n(eta, nu) with M nu_dot = tau - n: the plant's own equation of motion (eq. 1, 32-33).

    Without a current measurement C(nu) nu + D(nu) nu + g(eta); with one
    C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) - M_A nu_c_dot, with
    nu_c_dot = [-omega x nu_c, 0] for a current constant in the earth frame.
    """
    nu = m.nu
    if m.v_c is None:
        return model.coriolis_matrix(nu) @ nu + model.damping_force(nu) + model.restoring_force(m.eta)
    nu_r = m.nu_r
    nu_c = nu[:3] - nu_r[:3]
    nu_c_dot = np.concatenate((-np.cross(nu[3:], nu_c), np.zeros(3)))
    return (m2c(model.M_RB, nu) @ nu + m2c(model.M_A_C, nu_r) @ nu_r + model.damping_force(nu_r)
            + model.restoring_force(m.eta) - model.M_A @ nu_c_dot)


def _actuated_rows_JinvT(J_inv: np.ndarray) -> np.ndarray:
    """S_a J^-T: the actuated rows of J^-T, so that B_eta^a f = S_a J^-T B f (eq. 7)."""
    return J_inv.T[_A]


@dataclass(frozen=True)
class MBCGains:
    """Gains of the model-based controller (eq. 13); paper section 4 values by default.

    ``epsilon`` is the constant of the Lyapunov function (eq. 12); the closed loop is
    well-posed only if ``lambda_min(K_D) > epsilon > 0``.
    """

    K_P: tuple[float, float, float] = (16.0, 20.0, 20.0)  #: 1/s^2
    K_D: tuple[float, float, float] = (4.0, 2.0, 10.0)    #: 1/s
    epsilon: float = 0.1                                  #: 1/s

    def __post_init__(self) -> None:
        _gain_vector("MBC K_P", self.K_P)
        K_D = _gain_vector("MBC K_D", self.K_D)
        _positive("MBC epsilon", self.epsilon)
        if not K_D.min() > self.epsilon:
            raise ParameterError(f"MBC gains: lambda_min(K_D) = {number_text(K_D.min())} must exceed "
                                 f"epsilon = {number_text(self.epsilon)} > 0 (eq. 12)")


@dataclass(frozen=True, eq=False)
class MBC(TrackingController):
    """Model-based control (eq. 13): tau^a = M^a (eta_d_ddot + K_D e_dot + K_P e) + C^a v + D^a v + g^a.

    ``form = "paper"``: the actuated rows/columns of the earth-frame terms of eq. 6-7
    (eq. 11 neglects the coupling with the non-actuated states), mapped through
    B_eta^a. ``form = "rows"``: the C and D terms use the full actuated rows, with the
    measured non-actuated velocities (see :func:`_coupling`). ``form = "full"``: an exact inverse of the full 6-DOF model for the
    actuated accelerations (collocated partial feedback linearisation): the command makes
    ``(J nu_dot + J_dot nu)^a = eta_d_ddot + K_D e_dot + K_P e`` hold exactly for the
    controller's model, so the error obeys eq. 15 when the model is exact.
    ``damping_velocity``: the velocity v that multiplies C^a and D^a, the measured
    ``eta_dot^a`` (the exact cancellation that the proof, eq. 14, assumes) or the
    desired ``eta_d_dot^a`` (eq. 13 as printed). Applies to the paper form.

    ``bandwidth_scaling`` (off by default, the paper has none): a remedy for gains that
    ask more than the actuators can give. Per actuated axis i the feedback's bandwidth is
    scaled by the largest alpha_i in (0, 1] for which the axis' demand stays within what its
    own actuator (thrust, stern, rudder) can produce at full deflection:
    K_P,i -> alpha_i^2 K_P,i, K_D,i -> alpha_i K_D,i, the damping ratio unchanged. Small errors
    see the paper's gains; large ones a bandwidth the actuator can follow, and the linear
    switching line e_dot = -(K_P/K_D) e of the saturated law becomes the parabola
    e_dot = -sign(e) sqrt(2 a |e|) / (2 zeta) (a: the axis' acceleration authority,
    zeta: the damping ratio), the shape of the time-optimal switching curve. For the
    surface axes (pitch, yaw) alpha_i also respects the surfaces' rate limit: the share rho
    of full deflection that the feedback asks for swings at the scaled natural frequency
    alpha_i sqrt(K_P,i), which the surfaces can follow only if
    alpha_i sqrt(K_P,i) rho delta_max <= rate_max (for a full swing of a 25 deg/s servo
    with 25 deg travel: 1 rad/s). The rate limit is the controller model's
    (``limits.surface_rate_max`` of the controller FMUs).
    """

    gains: MBCGains = field(default_factory=MBCGains)
    form: str = "paper"
    damping_velocity: str = "measured"
    bandwidth_scaling: bool = False
    name: ClassVar[str] = "mbc"

    def __post_init__(self) -> None:
        if self.form not in ("paper", "rows", "full"):
            raise ParameterError(f"MBC form = {self.form!r}: must be 'paper', 'rows' or 'full'")
        if self.damping_velocity not in ("measured", "desired"):
            raise ParameterError(f"MBC damping_velocity = {self.damping_velocity!r}: "
                                 "must be 'measured' or 'desired'")

    def law(self, m, e, e_dot, eta_d, eta_d_dot, eta_d_ddot, state):
        model = self.model
        d = np.asarray(self.gains.K_D) * e_dot  # the derivative and proportional feedback
        p = np.asarray(self.gains.K_P) * e
        if self.form == "full":
            Jm, _, Jd = m.kin
            JMinv = Jm @ model.M_inv
            P, G = JMinv[_A], np.eye(3)
            base = eta_d_ddot - (Jd @ m.nu)[_A] + (JMinv @ _full_inverse_terms(model, m))[_A]
        else:
            terms = _model_terms(model, m)
            if self.damping_velocity == "measured":
                vel = m.v_r[_A]
            else:
                vel = eta_d_dot if m.v_c is None else eta_d_dot - m.actuated_current()
            P, G = terms.J_inv.T[_A], terms.M_eta[_IX]
            base = G @ eta_d_ddot + _coupling(terms, self.form, vel, m.v_r) + terms.g_eta[_A]
        if self.bandwidth_scaling:
            alpha = _bandwidth_scale(model, P, G, base + G @ (d + p), d, p, m.surge_speed, self.mapping,
                                     relative=m.v_c is not None, omega_n=np.sqrt(np.asarray(self.gains.K_P)))
            d, p = alpha * d, alpha * alpha * p
        return P, base + G @ (d + p)


def surface_frequency_limit(model: VehicleModel) -> float:
    """rate_max / delta_max: the highest frequency of a full-deflection swing the surfaces
    can follow (rad/s; 4 rad/s for 100 deg/s over 25 deg)."""
    act = model.params.actuators
    return act.surface_rate_max / act.surface_max


#: Relative margin inside the actuator authority that the bandwidth scaling aims at (-).
_AUTHORITY_MARGIN = 1e-9


def _bandwidth_scale(model: VehicleModel, P: np.ndarray, G: np.ndarray, target: np.ndarray,
                     d: np.ndarray, p: np.ndarray, u: float, mapping: CommandMapping, *,
                     relative: bool = False, omega_n: np.ndarray | None = None) -> np.ndarray:
    """Per axis, the largest alpha in [0, 1] that keeps the demand within the authority of
    the axis' own actuator (see :class:`MBC`, ``bandwidth_scaling``).

    Axis i's demand with scaled feedback is target_i + G_ii (alpha y_i(alpha) - y_i(1)) with
    y(alpha) = alpha d_i + alpha^2 p_i; its authority is P_i tau at full deflection of
    actuator i either way, at the mapping's floored speed. Where the rest of the demand
    alone is beyond the authority, scaling cannot help and alpha_i stays 1.

    With ``omega_n`` (the axes' natural frequencies sqrt(K_P), rad/s) the surface axes are
    also kept within the surfaces' rate limit: the feedback's share rho of the full
    deflection (|G_ii y_i(alpha)| over half the authority range, at most 1) swings at
    alpha omega_n, which needs alpha omega_n rho delta_max <= rate_max; alpha is lowered
    to rate_max / (delta_max omega_n rho(alpha)), which meets the condition because rho
    falls with alpha. Small errors (small rho) keep their bandwidth.
    """
    u_eff = effective_speed(u, mapping, signed=relative)
    lim = limits(model.params.actuators)
    alpha = np.ones(3)
    for i in range(3):
        full = np.zeros(3)
        full[i] = lim[i]
        ends = sorted((P[i] @ model.control_force(u_eff, full), P[i] @ model.control_force(u_eff, -full)))
        ends = [(1.0 - _AUTHORITY_MARGIN) * v for v in ends]  # land inside the limits despite rounding
        g = G[i, i]
        rest = target[i] - g * (d[i] + p[i])  # the demand without the axis' own feedback
        low, high = (ends[0] - rest) / g, (ends[1] - rest) / g
        if not low <= d[i] + p[i] <= high:
            if not low <= 0.0 <= high:
                continue  # the rest of the demand alone exceeds the authority: no scaling helps
            roots = []
            for bound in (low, high):  # p a^2 + d a - bound = 0
                if abs(p[i]) > 1e-300:
                    disc = d[i] * d[i] + 4.0 * p[i] * bound
                    if disc >= 0.0:
                        sq = math.sqrt(disc)
                        roots += [(-d[i] + sq) / (2.0 * p[i]), (-d[i] - sq) / (2.0 * p[i])]
                elif d[i] != 0.0:
                    roots.append(bound / d[i])
            inside = [r for r in roots if 0.0 < r <= 1.0]
            alpha[i] = min(inside) if inside else 0.0
        if omega_n is not None and i > 0 and alpha[i] > 0.0:
            a = alpha[i]
            rho = min(1.0, abs(g * (a * d[i] + a * a * p[i])) / (0.5 * (ends[1] - ends[0])))
            w_max = surface_frequency_limit(model)
            if a * omega_n[i] * rho > w_max:
                alpha[i] = w_max / (omega_n[i] * rho)
    return alpha


@dataclass(frozen=True)
class PIDGains:
    """Gains of the PID controller (eq. 28): K_P = 250 I, K_I = 0.1 I, K_D = 500 I (section 4)."""

    K_P: tuple[float, float, float] = (250.0, 250.0, 250.0)  #: N/m, N m/rad
    K_I: tuple[float, float, float] = (0.1, 0.1, 0.1)        #: N/(m s), N m/(rad s)
    K_D: tuple[float, float, float] = (500.0, 500.0, 500.0)  #: N s/m, N m s/rad

    def __post_init__(self) -> None:
        _gain_vector("PID K_P", self.K_P)
        _gain_vector("PID K_I", self.K_I, positive=False)
        _gain_vector("PID K_D", self.K_D, positive=False)


@dataclass(frozen=True, eq=False)
class PID(TrackingController):
    """PID control (eq. 28): B_eta^a f = K_P e + K_D e_dot + K_I int e dt.

    The integral is the controller state; it is advanced by forward Euler, z[n+1] =
    z[n] + h e[n], so the command at t_n uses the integral of the errors before t_n.
    """

    gains: PIDGains = field(default_factory=PIDGains)
    name: ClassVar[str] = "pid"

    def initial_state(self) -> np.ndarray:
        return np.zeros(3)

    def advance(self, state: np.ndarray, output: ControlOutput, h: float) -> np.ndarray:
        return state + h * output.e

    def law(self, m, e, e_dot, eta_d, eta_d_dot, eta_d_ddot, state):
        g = self.gains
        target = np.asarray(g.K_P) * e + np.asarray(g.K_D) * e_dot + np.asarray(g.K_I) * state
        return _actuated_rows_JinvT(m.kin[1]), target


@dataclass(frozen=True)
class SMCGains:
    """Gains of the sliding-mode controller (eq. 29); section 4 values by default."""

    lam: float = 0.3                                   #: bandwidth lambda (1/s)
    phi: float = 15.0                                  #: boundary layer thickness (m/s, rad/s)
    K_s: tuple[float, float, float] = (120.0, 120.0, 120.0)  #: N s/m, N m s/rad
    K: tuple[float, float, float] = (20.0, 20.0, 20.0)       #: N, N m

    def __post_init__(self) -> None:
        _positive("SMC lambda", self.lam)
        _positive("SMC phi", self.phi)
        _gain_vector("SMC K_s", self.K_s)
        _gain_vector("SMC K", self.K, positive=False)


@dataclass(frozen=True, eq=False)
class SMC(TrackingController):
    """Sliding-mode control (eq. 29) in the Slotine-Li form.

    s = e_dot + lambda e, eta_r_dot = eta_d_dot + lambda e, eta_r_ddot = eta_d_ddot + lambda e_dot,
    tau^a = M^a eta_r_ddot + C^a eta_r_dot + D^a eta_r_dot + K_s s + K sat(s / phi).

    Eq. 29 as printed, f = -B^-1 (K_s s + K sat(s/phi) + Lambda) with
    Lambda = M eta_r_ddot - C eta_r_dot - D eta_r_dot, has signs that no single error
    convention makes consistent; this is the standard form with the paper's terms (no
    restoring term, as in the paper's Lambda). M^a, C^a, D^a as in the MBC's paper form,
    evaluated at the measured velocity. ``form`` as for the MBC: ``"rows"`` (the default: the
    full actuated rows of C and D, see :func:`_coupling`) or ``"paper"`` (the actuated 3x3
    block of eq. 11 literally). The block keeps the earth-frame coupling of the yaw row
    with x_dot and drops the nearly cancelling one with y_dot: about 3,100 N m/rad of
    positive feedback when the vehicle is turned 11 deg, against a yaw stiffness of about
    570 N m/rad with the paper's gains, and the vehicle turns round on the Fig. 4 path.
    """

    gains: SMCGains = field(default_factory=SMCGains)
    form: str = "rows"
    name: ClassVar[str] = "smc"

    def __post_init__(self) -> None:
        if self.form not in ("paper", "rows"):
            raise ParameterError(f"SMC form = {self.form!r}: must be 'paper' or 'rows'")

    def law(self, m, e, e_dot, eta_d, eta_d_dot, eta_d_ddot, state):
        g = self.gains
        s = e_dot + g.lam * e
        r_dot = eta_d_dot + g.lam * e
        r_ddot = eta_d_ddot + g.lam * e_dot
        terms = _model_terms(self.model, m)
        if m.v_c is not None:
            r_dot = r_dot - m.actuated_current()  # the reference velocity relative to the water
        target = (terms.M_eta[_IX] @ r_ddot + _coupling(terms, self.form, r_dot, m.v_r)
                  + np.asarray(g.K_s) * s + np.asarray(g.K) * np.clip(s / g.phi, -1.0, 1.0))
        return terms.J_inv.T[_A], target


CONTROLLERS: dict[str, type[TrackingController]] = {"mbc": MBC, "pid": PID, "smc": SMC}


def controller_class(name: str) -> type[TrackingController]:
    """The controller class registered under ``name`` (mbc, pid, smc)."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ParameterError(f"unknown controller {name!r} (known: {', '.join(CONTROLLERS)})") from None
