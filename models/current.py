"""Ocean current and external disturbances (paper section 5.1, eq. 30-31; design §4).

Current: speed ``V_c``, angle of attack ``alpha`` and side-slip angle ``beta`` give the
earth-frame current velocity (eq. 31)

    u_c = V_c cos(alpha) cos(beta),  v_c = V_c sin(beta),  w_c = V_c sin(alpha) cos(beta).

Optional slow variation: each of V_c, alpha, beta gets a deviation that is a first-order
Gauss-Markov process (Fossen 2011, eq. 8.?), ``x_dot = -x / T + w``, sampled exactly at the
communication step h:

    x[n+1] = phi x[n] + sigma sqrt(1 - phi^2) xi[n],  phi = exp(-h / T),  xi ~ N(0, 1),

so that ``sigma`` is the stationary standard deviation. The speed V_c + dV is clipped
at 0. Optionally the speed ramps in from 0 over ``ramp_time`` (raised cosine). The
time derivative of the current in the earth frame is neglected in the plant (the paper
does the same, eq. 33); keep the ramp slow (tens of seconds) so that the neglected
force M_A dv_c/dt stays small.

Disturbances: white forces and moments in the body frame, drawn once per communication
step, each component independently uniform on [-A_F, A_F] (forces, N) or [-A_M, A_M]
(moments, N m). "Magnitude" in the paper (50 N / 50 N m) is read as this bound A.

Random numbers come from one ``numpy.random.Generator`` (PCG64) seeded by ``seed``,
drawn in a fixed order every step (6 uniforms for the disturbance, then 3 normals for
the Gauss-Markov processes, also when they are switched off), so a seed gives the same
sequence whatever is enabled.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, number_text

#: Uniform random numbers drawn per step (disturbance forces and moments).
N_DISTURBANCE = 6
#: Normal random numbers drawn per step (Gauss-Markov deviations of V_c, alpha, beta).
N_GAUSS_MARKOV = 3


def current_velocity(V_c: float, alpha: float, beta: float) -> np.ndarray:
    """Earth-frame current velocity [u_c, v_c, w_c] (m/s) from eq. 30-31."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    return np.array([V_c * ca * cb, V_c * sb, V_c * sa * cb])


@dataclass(frozen=True)
class CurrentParameters:
    """Ocean current, its slow variation and the white disturbances."""

    V_c: float = 0.0             #: mean current speed (m/s)
    alpha: float = 0.0           #: angle of attack of the current (rad)
    beta: float = 0.0            #: side-slip angle of the current (rad)
    sigma_V: float = 0.0         #: stationary std of the speed deviation (m/s)
    sigma_alpha: float = 0.0     #: stationary std of the alpha deviation (rad)
    sigma_beta: float = 0.0      #: stationary std of the beta deviation (rad)
    time_constant: float = 300.0  #: Gauss-Markov time constant (s)
    force_amplitude: float = 0.0   #: bound of each white disturbance force (N)
    moment_amplitude: float = 0.0  #: bound of each white disturbance moment (N m)
    seed: int = 0                #: seed of the random generator (-)
    ramp_time: float = 0.0       #: the current speed ramps in over this time, raised cosine (s); 0: at once

    def __post_init__(self) -> None:
        for name in ("V_c", "alpha", "beta", "sigma_V", "sigma_alpha", "sigma_beta",
                     "time_constant", "force_amplitude", "moment_amplitude", "ramp_time"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ParameterError(f"current.{name} = {number_text(value)}: must be a finite number")
        for name in ("V_c", "sigma_V", "sigma_alpha", "sigma_beta", "force_amplitude",
                     "moment_amplitude", "ramp_time"):
            if getattr(self, name) < 0:
                raise ParameterError(f"current.{name} = {number_text(getattr(self, name))}: must not be negative")
        if not self.time_constant > 0:
            raise ParameterError(f"current.time_constant = {number_text(self.time_constant)}: must be positive")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError(f"current.seed = {self.seed!r}: must be a non-negative integer")

    @property
    def mean_velocity(self) -> np.ndarray:
        """Earth-frame current velocity without variation (m/s)."""
        return current_velocity(self.V_c, self.alpha, self.beta)


@dataclass(frozen=True)
class EnvironmentSample:
    """What the environment applies over one communication step."""

    v_c_e: np.ndarray   #: earth-frame current velocity (m/s)
    tau_d: np.ndarray   #: body-frame disturbance [X, Y, Z, K, M, N] (N, N m)


def make_generator(p: CurrentParameters) -> np.random.Generator:
    """The seeded generator that :func:`sample` draws from."""
    return np.random.Generator(np.random.PCG64(p.seed))


def initial_deviation() -> np.ndarray:
    """Gauss-Markov deviations [dV, d_alpha, d_beta] at t = 0 (zero)."""
    return np.zeros(N_GAUSS_MARKOV)


def draw(rng: np.random.Generator) -> np.ndarray:
    """The random numbers of one step: 6 uniforms on [-1, 1), then 3 standard normals."""
    return np.concatenate((rng.uniform(-1.0, 1.0, N_DISTURBANCE),
                           rng.standard_normal(N_GAUSS_MARKOV)))


def ramp_factor(t: float, ramp_time: float) -> float:
    """The share of the current speed present at time t: 0.5 (1 - cos(pi t / T)) during
    the ramp-in time T, 1 after it (and always 1 when T = 0) (-)."""
    if t >= ramp_time:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * max(t, 0.0) / ramp_time))


def environment(p: CurrentParameters, deviation: np.ndarray, draws: np.ndarray,
                t: float | None = None) -> EnvironmentSample:
    """Current (with its Gauss-Markov deviations) and disturbance of one step starting at
    time t (the ramp-in of the speed applies when t is given)."""
    V = max(p.V_c + deviation[0], 0.0)
    if t is not None and t < p.ramp_time:
        V *= ramp_factor(t, p.ramp_time)
    v_c_e = current_velocity(V, p.alpha + deviation[1], p.beta + deviation[2])
    tau_d = np.concatenate((p.force_amplitude * draws[:3], p.moment_amplitude * draws[3:6]))
    return EnvironmentSample(v_c_e=v_c_e, tau_d=tau_d)


def advance(p: CurrentParameters, deviation: np.ndarray, draws: np.ndarray, h: float) -> np.ndarray:
    """Gauss-Markov deviations one step of length h later (exact discretisation)."""
    phi = math.exp(-h / p.time_constant)
    sigma = np.array([p.sigma_V, p.sigma_alpha, p.sigma_beta])
    return phi * deviation + sigma * math.sqrt(1.0 - phi * phi) * draws[N_DISTURBANCE:]


def sample(p: CurrentParameters, deviation: np.ndarray, rng: np.random.Generator,
           h: float) -> tuple[EnvironmentSample, np.ndarray]:
    """The environment over [t_n, t_n + h] and the deviations at t_n + h.

    ``deviation`` is not modified; ``rng`` advances by one :func:`draw` (it is the
    caller's stream of random numbers, passed explicitly).
    """
    draws = draw(rng)
    return environment(p, deviation, draws), advance(p, deviation, draws, h)
