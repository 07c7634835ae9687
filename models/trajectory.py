"""Reference trajectories of the actuated states (design §5).

The paper (Santhakumar & Asokan, §4 and Fig. 4, 6, 8) controls only the actuated
earth-frame states x, theta and psi. A trajectory here is therefore

* a forward-speed profile along earth x (:class:`SpeedProfile`): the vehicle's
  desired x_d(t), with raised-cosine acceleration and deceleration ramps;
* a 3-D path given as a graph over earth x: y_d(x) (lateral, east/starboard) and
  z_d(x) (vertical, NED so z is *down*), each a sum of :class:`Shape` elements
  ("bump": out and back, "step": a smooth change of level);
* the actuated references x_d(t), theta_d = atan(-dz_d/dx), psi_d = atan(dy_d/dx)
  (path tangent), with their first and second time derivatives obtained
  analytically by the chain rule from the x-derivatives of the path (up to the third)
  and xdot_d, xddot_d (:func:`reference`, :func:`reference_arrays`).

Everything is closed-form: no numerical integration, no finite differences. At the
ends of a bump or step the second x-derivative of the path jumps (so theta_ddot and
psi_ddot jump); that is the trajectory as specified, it is not smoothed.

Line-of-sight guidance on the cross-track errors is in :mod:`auv_cosim.models.guidance`.

The formulas and the parameter values of the shipped trajectories (``fig4``,
``complex``, ``depth``) are documented in ``docs/trajectories.md``.

Units: m, s, rad. NED frame: x north/forward, y east/starboard, z down; theta
positive nose-up, psi positive to starboard.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable, Mapping, Sequence

import numpy as np

from .errors import ParameterError

__all__ = [
    "SHAPE_KINDS",
    "SpeedProfile",
    "Shape",
    "Trajectory",
    "ActuatedReference",
    "path_axis",
    "path_axis_array",
    "reference",
    "reference_floats",
    "path_point_floats",
    "reference_arrays",
    "fig4_trajectory",
    "complex_trajectory",
    "depth_trajectory",
    "TRAJECTORIES",
    "get_trajectory",
]

#: Path-shape kinds accepted by :class:`Shape`.
SHAPE_KINDS = ("bump", "step")

_TWO_PI = 2.0 * math.pi


def _finite(owner: str, name: str, value: object) -> float:
    """Return ``value`` as a float, or raise ParameterError naming ``owner.name``."""
    if isinstance(value, bool):
        raise ParameterError(f"{owner}.{name} must be a real number, got {value!r}")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{owner}.{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{owner}.{name} must be finite, got {value!r}")
    return v


# --------------------------------------------------------------------------- speed


@dataclass(frozen=True)
class SpeedProfile:
    """Forward-speed profile along earth x (design §5; paper §4, Fig. 4(b)).

    U(t) = dx_d/dt, with h = U_max/2 and omega = pi/T_ramp:

    * 0 <= t <= T_ramp:                 U = h (1 - cos(omega t))
    * T_ramp < t < duration - T_ramp:   U = U_max
    * duration - T_ramp <= t <= duration, s = duration - t:   U = h (1 - cos(omega s))
    * t > duration: U = 0; t < 0 is treated as t = 0.

    x_d(t) is the closed-form integral (x_d(0) = 0), x_d(duration) = U_max (duration - T_ramp).
    """

    U_max: float = 1.5       #: cruise speed (m/s)
    T_ramp: float = 20.0     #: duration of each raised-cosine ramp (s)
    duration: float = 200.0  #: total duration; the speed is 0 at and after it (s)

    # Derived constants (not part of the identity of the profile).
    _half: float = field(init=False, repr=False, compare=False)
    _omega: float = field(init=False, repr=False, compare=False)
    _inv_omega: float = field(init=False, repr=False, compare=False)
    _t_decel: float = field(init=False, repr=False, compare=False)
    _x_cruise0: float = field(init=False, repr=False, compare=False)
    _x_total: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        owner = "SpeedProfile"
        U_max = _finite(owner, "U_max", self.U_max)
        T_ramp = _finite(owner, "T_ramp", self.T_ramp)
        duration = _finite(owner, "duration", self.duration)
        if U_max <= 0.0:
            raise ParameterError(f"{owner}.U_max must be > 0 m/s, got {self.U_max!r}")
        if T_ramp <= 0.0:
            raise ParameterError(f"{owner}.T_ramp must be > 0 s, got {self.T_ramp!r}")
        if duration < 2.0 * T_ramp:
            raise ParameterError(
                f"{owner}.duration must be >= 2*T_ramp = {2.0 * T_ramp!r} s, got {self.duration!r}")
        set_ = object.__setattr__
        set_(self, "U_max", U_max)
        set_(self, "T_ramp", T_ramp)
        set_(self, "duration", duration)
        set_(self, "_half", 0.5 * U_max)
        set_(self, "_omega", math.pi / T_ramp)
        set_(self, "_inv_omega", T_ramp / math.pi)
        set_(self, "_t_decel", duration - T_ramp)
        set_(self, "_x_cruise0", 0.5 * U_max * T_ramp)
        set_(self, "_x_total", U_max * (duration - T_ramp))

    @property
    def distance(self) -> float:
        """Total distance travelled, x_d(duration) = U_max (duration - T_ramp) (m)."""
        return self._x_total

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """(x_d, xdot_d, xddot_d) at time t (m, m/s, m/s^2), closed form (design §5)."""
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        h = self._half
        w = self._omega
        if t <= self.T_ramp:
            a = w * t
            return (h * (t - math.sin(a) * self._inv_omega),
                    h * (1.0 - math.cos(a)),
                    h * w * math.sin(a))
        if t < self._t_decel:
            return self._x_cruise0 + self.U_max * (t - self.T_ramp), self.U_max, 0.0
        if t <= self.duration:
            s = self.duration - t
            a = w * s
            return (self._x_total - h * (s - math.sin(a) * self._inv_omega),
                    h * (1.0 - math.cos(a)),
                    0.0 - h * w * math.sin(a))
        return self._x_total, 0.0, 0.0

    def evaluate_array(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`evaluate`: (x_d, xdot_d, xddot_d) arrays of the shape of ``t``."""
        t = np.asarray(t, dtype=float)
        h = self._half
        w = self._omega
        tc = t                   # ramp-up branch: same operations as the scalar version
        s = self.duration - t    # ramp-down branch: s = duration - t
        a_up = w * tc
        a_dn = w * s
        up = (t > 0.0) & (t <= self.T_ramp)
        cruise = (t > self.T_ramp) & (t < self._t_decel)
        down = (t >= self._t_decel) & (t <= self.duration) & ~up & ~cruise
        after = t > self.duration
        x = np.select(
            [up, cruise, down, after],
            [h * (tc - np.sin(a_up) * self._inv_omega),
             self._x_cruise0 + self.U_max * (t - self.T_ramp),
             self._x_total - h * (s - np.sin(a_dn) * self._inv_omega),
             self._x_total], 0.0)
        xd = np.select(
            [up, cruise, down],
            [h * (1.0 - np.cos(a_up)), self.U_max, h * (1.0 - np.cos(a_dn))], 0.0)
        xdd = np.select(
            [up, down], [h * w * np.sin(a_up), 0.0 - h * w * np.sin(a_dn)], 0.0)
        return x, xd, xdd

    def x_d(self, t: float) -> float:
        """Desired earth x at time t (m)."""
        return self.evaluate(t)[0]

    def xdot_d(self, t: float) -> float:
        """Desired forward speed dx_d/dt at time t (m/s)."""
        return self.evaluate(t)[1]

    def xddot_d(self, t: float) -> float:
        """Desired forward acceleration d2x_d/dt2 at time t (m/s^2)."""
        return self.evaluate(t)[2]


# --------------------------------------------------------------------------- shapes


@dataclass(frozen=True)
class Shape:
    """One element of a path axis, a function of earth x (design §5).

    With xi = (x - start)/width:

    * ``bump``: f = A/2 (1 - cos(2 pi xi)) for xi in [0, 1], 0 elsewhere (out and back);
    * ``step``: f = A/2 (1 - cos(pi xi)) for xi in [0, 1], A for xi > 1, 0 before.

    The first three x-derivatives are analytic (zero outside [0, 1]); at xi = 0 and
    xi = 1 the interval is closed, so the inside formulas apply there.
    """

    kind: str            #: "bump" or "step"
    amplitude: float     #: A, may be negative (m)
    start: float         #: x where the shape begins (m)
    width: float         #: length along x (m), > 0

    _k: float = field(init=False, repr=False, compare=False)      # rad/m
    _hk: float = field(init=False, repr=False, compare=False)
    _hk2: float = field(init=False, repr=False, compare=False)
    _hk3: float = field(init=False, repr=False, compare=False)
    _end: float = field(init=False, repr=False, compare=False)    # m

    def __post_init__(self) -> None:
        owner = "Shape"
        if self.kind not in SHAPE_KINDS:
            raise ParameterError(
                f"{owner}.kind must be one of {', '.join(SHAPE_KINDS)}, got {self.kind!r}")
        amplitude = _finite(owner, "amplitude", self.amplitude)
        start = _finite(owner, "start", self.start)
        width = _finite(owner, "width", self.width)
        if width <= 0.0:
            raise ParameterError(f"{owner}.width must be > 0 m, got {self.width!r}")
        k = (_TWO_PI if self.kind == "bump" else math.pi) / width
        h = 0.5 * amplitude
        set_ = object.__setattr__
        set_(self, "amplitude", amplitude)
        set_(self, "start", start)
        set_(self, "width", width)
        set_(self, "_k", k)
        set_(self, "_hk", h * k)
        set_(self, "_hk2", h * k * k)
        set_(self, "_hk3", h * k * k * k)
        set_(self, "_end", start + width)

    @property
    def end(self) -> float:
        """x where the shape ends, start + width (m)."""
        return self._end

    def evaluate(self, x: float) -> tuple[float, float, float, float]:
        """(f, df/dx, d2f/dx2, d3f/dx3) at x (m, -, 1/m, 1/m^2)."""
        d = x - self.start
        if d < 0.0:
            return 0.0, 0.0, 0.0, 0.0
        if x > self._end:
            if self.kind == "step":
                return self.amplitude, 0.0, 0.0, 0.0
            return 0.0, 0.0, 0.0, 0.0
        a = self._k * d
        s = math.sin(a)
        c = math.cos(a)
        return 0.5 * self.amplitude * (1.0 - c), self._hk * s, self._hk2 * c, 0.0 - self._hk3 * s

    def evaluate_array(self, x: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`evaluate`: array (4, N) of f and its first three x-derivatives."""
        x = np.asarray(x, dtype=float)
        d = x - self.start
        inside = (d >= 0.0) & (x <= self._end)
        a = self._k * np.where(inside, d, 0.0)
        s = np.sin(a)
        c = np.cos(a)
        out = np.zeros((4,) + x.shape)
        out[0] = np.where(inside, 0.5 * self.amplitude * (1.0 - c), 0.0)
        out[1] = np.where(inside, self._hk * s, 0.0)
        out[2] = np.where(inside, self._hk2 * c, 0.0)
        out[3] = np.where(inside, 0.0 - self._hk3 * s, 0.0)
        if self.kind == "step":
            out[0] = np.where(x > self._end, self.amplitude, out[0])
        return out


def path_axis(shapes: Sequence[Shape], x: float) -> tuple[float, float, float, float]:
    """Sum of the shapes of one path axis at x: (f, f', f'', f''') (design §5)."""
    f0 = f1 = f2 = f3 = 0.0
    for shape in shapes:
        g0, g1, g2, g3 = shape.evaluate(x)
        f0 += g0
        f1 += g1
        f2 += g2
        f3 += g3
    return f0, f1, f2, f3


def path_axis_array(shapes: Sequence[Shape], x: np.ndarray) -> np.ndarray:
    """Vectorised :func:`path_axis`: array (4, N) of the summed f, f', f'', f'''."""
    x = np.asarray(x, dtype=float)
    total = np.zeros((4,) + x.shape)
    for shape in shapes:
        total += shape.evaluate_array(x)
    return total


# --------------------------------------------------------------------------- trajectory


@dataclass(frozen=True)
class Trajectory:
    """A reference trajectory: speed profile along x and the path y_d(x), z_d(x) (design §5)."""

    speed: SpeedProfile
    lateral: tuple[Shape, ...]    #: shapes summed into y_d(x) (m, positive to starboard)
    vertical: tuple[Shape, ...]   #: shapes summed into z_d(x) (m, positive DOWN)
    name: str

    def __post_init__(self) -> None:
        owner = "Trajectory"
        if not isinstance(self.speed, SpeedProfile):
            raise ParameterError(f"{owner}.speed must be a SpeedProfile, got {self.speed!r}")
        for axis in ("lateral", "vertical"):
            value = getattr(self, axis)
            if isinstance(value, Shape):
                value = (value,)
            try:
                shapes = tuple(value)
            except TypeError:
                raise ParameterError(
                    f"{owner}.{axis} must be a tuple of Shape, got {value!r}") from None
            for shape in shapes:
                if not isinstance(shape, Shape):
                    raise ParameterError(
                        f"{owner}.{axis} must contain only Shape, got {shape!r}")
            object.__setattr__(self, axis, shapes)
        if not isinstance(self.name, str) or not self.name:
            raise ParameterError(f"{owner}.name must be a non-empty string, got {self.name!r}")

    def y_d(self, x: float) -> float:
        """Desired lateral position at earth x (m)."""
        return path_axis(self.lateral, x)[0]

    def z_d(self, x: float) -> float:
        """Desired vertical position (NED, down positive) at earth x (m)."""
        return path_axis(self.vertical, x)[0]

    @property
    def path_end(self) -> float:
        """Largest x at which a shape of the path still changes (m); 0 without shapes."""
        return max((s.end for s in self.lateral + self.vertical), default=0.0)


@dataclass(frozen=True, eq=False)
class ActuatedReference:
    """Reference of the actuated earth-frame states at one time (design §5, §6).

    All arrays are float, length 3 and read-only (copies of what was passed in).
    """

    eta_d: np.ndarray        #: [x_d, theta_d, psi_d] (m, rad, rad)
    eta_d_dot: np.ndarray    #: time derivative (m/s, rad/s, rad/s)
    eta_d_ddot: np.ndarray   #: second time derivative (m/s^2, rad/s^2, rad/s^2)
    path: np.ndarray         #: desired 3-D point [x_d, y_d, z_d] (m)

    def __post_init__(self) -> None:
        for name in ("eta_d", "eta_d_dot", "eta_d_ddot", "path"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != (3,):
                raise ParameterError(
                    f"ActuatedReference.{name} must have shape (3,), got shape {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


def _tangent_angle(g: float, g1: float, g2: float) -> tuple[float, float, float]:
    """angle = atan(g(x)) and its first two x-derivatives, from g, g', g'' (design §5).

    d(angle)/dx = g'/(1+g^2); d2(angle)/dx2 = g''/(1+g^2) - 2 g g'^2/(1+g^2)^2.
    """
    q = 1.0 + g * g
    d1 = g1 / q
    return math.atan(g), d1, g2 / q - 2.0 * g * g1 * g1 / (q * q)


def _tangent_angle_array(g: np.ndarray, g1: np.ndarray,
                         g2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised :func:`_tangent_angle` (same operations, same order)."""
    q = 1.0 + g * g
    d1 = g1 / q
    return np.arctan(g), d1, g2 / q - 2.0 * g * g1 * g1 / (q * q)


def reference(traj: Trajectory, t: float) -> ActuatedReference:
    """Actuated reference [x_d, theta_d, psi_d] and its time derivatives at time t (design §5).

    x_d(t) from the speed profile; y_d, z_d and their x-derivatives at x_d;
    theta_d = atan(g) with g = -dz_d/dx, psi_d = atan(g) with g = dy_d/dx;
    angle_dot = angle' xdot_d, angle_ddot = angle'' xdot_d^2 + angle' xddot_d.
    """
    r = reference_floats(traj, t)
    return ActuatedReference(eta_d=r[0:3], eta_d_dot=r[3:6], eta_d_ddot=r[6:9], path=r[9:12])


def reference_floats(traj: Trajectory, t: float) -> list[float]:
    """:func:`reference` as 12 floats: eta_d, eta_d_dot, eta_d_ddot, path (the FMU's outputs)."""
    t = float(t)
    if not math.isfinite(t):
        raise ParameterError(f"reference: time t must be finite, got {t!r}")
    return path_point_floats(traj, *traj.speed.evaluate(t))


def path_point_floats(traj: Trajectory, x: float, xd: float, xdd: float) -> list[float]:
    """The 12 floats of :func:`reference_floats` at the path point of earth x = ``x`` (m)
    passed with the speed ``xd`` = dx/dt (m/s) and the acceleration ``xdd`` (m/s^2) of its
    x coordinate: the path point, the tangent angles and their time derivatives by the
    chain rule (the reference of a path point that moves otherwise than by the speed
    profile, e.g. the projection of the vehicle in path following)."""
    y, y1, y2, y3 = path_axis(traj.lateral, x)
    z, z1, z2, z3 = path_axis(traj.vertical, x)
    th, th1, th2 = _tangent_angle(0.0 - z1, 0.0 - z2, 0.0 - z3)  # g = -z'
    ps, ps1, ps2 = _tangent_angle(y1, y2, y3)
    xd2 = xd * xd
    return [x, th, ps, xd, th1 * xd, ps1 * xd, xdd, th2 * xd2 + th1 * xdd, ps2 * xd2 + ps1 * xdd, x, y, z]


def reference_arrays(traj: Trajectory, t: np.ndarray) -> dict[str, np.ndarray]:
    """Vectorised :func:`reference` over a 1-D array of times (for plots and metrics).

    Returns a dict of arrays of length N = len(t):

    * ``"t"``; ``"x"``, ``"theta"``, ``"psi"`` (= eta_d); ``"x_dot"``, ``"theta_dot"``,
      ``"psi_dot"`` (= eta_d_dot); ``"x_ddot"``, ``"theta_ddot"``, ``"psi_ddot"``
      (= eta_d_ddot); ``"y"``, ``"z"`` (path; its x is ``"x"``);
    * stacked (N, 3) arrays ``"eta_d"``, ``"eta_d_dot"``, ``"eta_d_ddot"``, ``"path"``,
      row i equal to the arrays of ``reference(traj, t[i])``.

    The values equal the scalar version to rounding of the transcendental functions
    (numpy's sin/cos/arctan against the math module's; about 1 ulp).
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise ParameterError(f"reference_arrays: t must be 1-D, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ParameterError("reference_arrays: t must be finite, got non-finite values")
    x, xd, xdd = traj.speed.evaluate_array(t)
    y = path_axis_array(traj.lateral, x)
    z = path_axis_array(traj.vertical, x)
    th, th1, th2 = _tangent_angle_array(0.0 - z[1], 0.0 - z[2], 0.0 - z[3])  # g = -z'
    ps, ps1, ps2 = _tangent_angle_array(y[1], y[2], y[3])
    xd2 = xd * xd
    out = {
        "t": t, "x": x, "theta": th, "psi": ps,
        "x_dot": xd, "theta_dot": th1 * xd, "psi_dot": ps1 * xd,
        "x_ddot": xdd, "theta_ddot": th2 * xd2 + th1 * xdd, "psi_ddot": ps2 * xd2 + ps1 * xdd,
        "y": y[0], "z": z[0],
    }
    out["eta_d"] = np.column_stack((out["x"], out["theta"], out["psi"]))
    out["eta_d_dot"] = np.column_stack((out["x_dot"], out["theta_dot"], out["psi_dot"]))
    out["eta_d_ddot"] = np.column_stack((out["x_ddot"], out["theta_ddot"], out["psi_ddot"]))
    out["path"] = np.column_stack((out["x"], out["y"], out["z"]))
    return out


# --------------------------------------------------------------------------- the paper's paths

# Every value below is a keyword argument with its unit in a comment; the same
# values are tabulated in docs/trajectories.md.


def fig4_trajectory() -> Trajectory:
    """The paper's Fig. 4 trajectory exactly as design §5: sway out and in, heave up and down.

    Speed 1.5 m/s, 20 s ramps, 200 s (x_d(200) = 270 m); y_d: bump +5 m on [60, 140] m;
    z_d: bump -5 m (up) on [160, 260] m.
    """
    return Trajectory(
        speed=SpeedProfile(U_max=1.5, T_ramp=20.0, duration=200.0),  # m/s, s, s
        # sway out and in: A_y = 5 m, x_1 = 60 m, w_y = 80 m
        lateral=(Shape(kind="bump", amplitude=5.0, start=60.0, width=80.0),),
        # heave up and down: z_d = -A_z bump, A_z = 5 m (negative z is up), x_2 = 160 m, w_z = 100 m
        vertical=(Shape(kind="bump", amplitude=-5.0, start=160.0, width=100.0),),
        name="fig4")


def complex_trajectory() -> Trajectory:
    """The "complex 3-D trajectory" in the spirit of the paper's Fig. 6 (values: docs/trajectories.md).

    The paper gives this path only as a figure. It combines fig4's shapes at fig4's
    slopes and curvatures (sway bumps 80 m wide, heave bump 100 m wide), so that it is
    no harder to follow than Fig. 4 but moves in sway and heave at the same time and
    turns both ways. Same speed as Fig. 4 (1.5 m/s, 20 s ramps, 200 s, 270 m). Lateral:
    bump +5 m on [40, 120] m, then bump -5 m on [140, 220] m. Vertical: bump -5 m (up) on
    [60, 160] m, then a step +3 m (deeper) on [170, 250] m.
    """
    return Trajectory(
        speed=SpeedProfile(U_max=1.5, T_ramp=20.0, duration=200.0),  # m/s, s, s
        lateral=(Shape(kind="bump", amplitude=5.0, start=40.0, width=80.0),     # m: out to starboard
                 Shape(kind="bump", amplitude=-5.0, start=140.0, width=80.0)),  # m: out to port
        vertical=(Shape(kind="bump", amplitude=-5.0, start=60.0, width=100.0),  # m: up 5 m and back
                  Shape(kind="step", amplitude=3.0, start=170.0, width=80.0)),  # m: 3 m deeper
        name="complex")


def depth_trajectory() -> Trajectory:
    """Depth-only dive manoeuvre in the spirit of the paper's Fig. 8 (docs/trajectories.md).

    Speed 1.0 m/s, 10 s ramps, 120 s (110 m); z_d: step +2 m (2 m deeper) on [30, 90] m,
    reached at t = 95 s, before the final ramp (t >= 110 s, x >= 105 m); no lateral motion.
    """
    return Trajectory(
        speed=SpeedProfile(U_max=1.0, T_ramp=10.0, duration=120.0),  # m/s, s, s
        lateral=(),
        vertical=(Shape(kind="step", amplitude=2.0, start=30.0, width=60.0),),  # m: dive 2 m
        name="depth")


#: Registry of the shipped trajectories: name -> factory (read-only mapping).
TRAJECTORIES: Mapping[str, Callable[[], Trajectory]] = MappingProxyType({
    "fig4": fig4_trajectory,
    "complex": complex_trajectory,
    "depth": depth_trajectory,
})


def get_trajectory(name: str) -> Trajectory:
    """The shipped trajectory called ``name``; ParameterError listing the known names otherwise."""
    try:
        factory = TRAJECTORIES[name]
    except (KeyError, TypeError):
        raise ParameterError(
            f"unknown trajectory {name!r}; known trajectories: {', '.join(TRAJECTORIES)}") from None
    return factory()
