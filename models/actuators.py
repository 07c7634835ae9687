"""Actuator dynamics (design §3): saturation, first-order lag and a rate limit on the surfaces.

The actuator state ``a = [T, delta_s, delta_r]`` (N, rad, rad) follows the command
``c`` through

    a_dot = clip((sat(c) - a) / T_c, -rate_max, rate_max)

with ``sat`` the saturation at the actuator limits, ``T_c`` the time constant (thrust
and surfaces have their own) and the rate limit on the surfaces only. Because the
command is saturated before the lag, a state that starts inside the limits stays
inside. A time constant of 0 s is an ideal actuator: ``a = sat(c)`` at once.
"""
from __future__ import annotations

import numpy as np

from .parameters import ActuatorParameters


def limits(p: ActuatorParameters) -> np.ndarray:
    """Saturation limits [T_max, delta_s_max, delta_r_max] (N, rad, rad)."""
    return np.array([p.thrust_max, p.surface_max, p.surface_max])


def saturate(c: np.ndarray, p: ActuatorParameters) -> np.ndarray:
    """Clip a command [T, delta_s, delta_r] to the actuator limits."""
    lim = limits(p)
    return np.minimum(np.maximum(c, -lim), lim)


def is_ideal(p: ActuatorParameters) -> np.ndarray:
    """Per channel: True where the time constant is 0 (the state is the saturated command)."""
    return np.array([p.thrust_time_constant == 0.0, p.surface_time_constant == 0.0,
                     p.surface_time_constant == 0.0])


def actuator_rate(a, c_sat, p: ActuatorParameters) -> list[float]:
    """a_dot for the state ``a`` and an already saturated command ``c_sat`` (sequences of 3).

    Ideal channels (time constant 0) have rate 0: their state is set, not integrated.
    """
    rate = [0.0, 0.0, 0.0]
    if p.thrust_time_constant > 0.0:
        rate[0] = (c_sat[0] - a[0]) / p.thrust_time_constant
    if p.surface_time_constant > 0.0:
        limit = p.surface_rate_max
        for i in (1, 2):
            rate[i] = min(max((c_sat[i] - a[i]) / p.surface_time_constant, -limit), limit)
    return rate
