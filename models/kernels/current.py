"""The ocean current and the white disturbances (:mod:`auv_cosim.models.current`) in plain floats:
the same operations in the same order (bit-identical, tested), the same random numbers
from the same generator."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..current import N_DISTURBANCE, N_GAUSS_MARKOV, CurrentParameters, ramp_factor

#: The interval of the uniform draws, [-1, 1) (-): its low end and its width.
_LOW, _RANGE = -1.0, 2.0


class CurrentKernel:
    """One :class:`~auv_cosim.models.current.CurrentParameters` in floats: deviations, draws and the
    environment as lists."""

    __slots__ = ("params", "_phi_cache", "_sigma")

    def __init__(self, params: CurrentParameters) -> None:
        self.params = params
        self._phi_cache: tuple[float, float, float] | None = None  # (h, phi, sqrt(1 - phi^2))
        self._sigma = (params.sigma_V, params.sigma_alpha, params.sigma_beta)

    @staticmethod
    def draw(rng: np.random.Generator) -> list[float]:
        """:func:`auv_cosim.models.current.draw`: 6 uniforms on [-1, 1), then 3 standard normals. The
        uniforms are numpy's ``uniform(low, high)``, ``low + (high - low) * random()``, formed
        here from ``random()`` (the same doubles of the same generator; cheaper to call)."""
        return ([_LOW + _RANGE * d for d in rng.random(N_DISTURBANCE).tolist()]
                + rng.standard_normal(N_GAUSS_MARKOV).tolist())

    def advance(self, deviation: Sequence[float], draws: Sequence[float], h: float) -> list[float]:
        """:func:`auv_cosim.models.current.advance`: the deviations one step of length h later."""
        cache = self._phi_cache
        if cache is None or cache[0] != h:
            phi = math.exp(-h / self.params.time_constant)
            cache = self._phi_cache = (h, phi, math.sqrt(1.0 - phi * phi))
        _, phi, root = cache
        s = self._sigma
        return [phi * deviation[i] + s[i] * root * draws[N_DISTURBANCE + i] for i in range(N_GAUSS_MARKOV)]

    def environment(self, deviation: Sequence[float], draws: Sequence[float], t: float | None = None) -> list[float]:
        """:func:`auv_cosim.models.current.environment` as one list: [v_c_e (3), tau_d (6)]."""
        p = self.params
        V = max(p.V_c + deviation[0], 0.0)
        if t is not None and t < p.ramp_time:
            V *= ramp_factor(t, p.ramp_time)
        alpha, beta = p.alpha + deviation[1], p.beta + deviation[2]
        ca, sa = math.cos(alpha), math.sin(alpha)
        cb, sb = math.cos(beta), math.sin(beta)
        f, m = p.force_amplitude, p.moment_amplitude
        return [V * ca * cb, V * sb, V * sa * cb,
                f * draws[0], f * draws[1], f * draws[2], m * draws[3], m * draws[4], m * draws[5]]


__all__ = ["CurrentKernel"]
