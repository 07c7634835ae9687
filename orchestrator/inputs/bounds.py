"""The ranges of what a scenario may ask for, and how values are shown in messages.

Every number a scenario file gives has a physical range (the scenario's own units:
metres, seconds, degrees for ``_deg`` keys); a value outside it is refused naming the
key, the value and the limit, before anything runs. The ranges are wide (a vehicle
of this kind moves at about 1.5 m/s, the strongest ocean currents reach about 2.5 m/s)
and exist so that a typing error (``1e308``) is refused instead of running into
overflows or a preallocation of terabytes.

Names that become file names (the scenario's ``name`` chooses the results folder) are
restricted to letters, digits, ``.``, ``_`` and ``-``, starting with a letter or a digit,
so that a name can never point outside the results folder.
"""
from __future__ import annotations

import re
import reprlib
from typing import Any

#: The communication step of a scenario (s).
STEP_S = 0.01
#: Longest simulated time of one run (s): one day, 8.64 million steps of 0.01 s.
MAX_DURATION_S = 86_400.0
#: Largest seed (-): the FMUs take the seed as an FMI Integer, a 32-bit signed integer.
MAX_SEED = 2**31 - 1
#: Longest free text (description, source, notes) (characters).
MAX_TEXT_CHARS = 1000
#: Longest String parameter of an FMU (characters), e.g. the path of a parameter file.
MAX_STRING_PARAMETER_CHARS = 4096
#: Largest magnitude of a numeric FMU parameter override (SI units). The FMUs check each
#: value's own range when they are configured (:mod:`auv_cosim.engine.preflight`).
MAX_PARAMETER_MAGNITUDE = 1e9

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
NAME_RULE = "1 to 64 letters, digits, '.', '_' or '-', starting with a letter or a digit"


def _range(limit: float) -> dict[str, float]:
    return {"minimum": -limit, "maximum": limit}


#: [initial]: offsets (m, deg) and speeds (m/s). theta_deg has its own rule (below 89 deg).
INITIAL = {"x": _range(1000.0), "y": _range(1000.0), "z": _range(1000.0), "phi_deg": _range(180.0),
           "theta_deg": {}, "psi_deg": _range(180.0), "u": _range(10.0), "v": _range(10.0), "w": _range(10.0)}
#: [current]: speed and its variation (m/s), directions (deg), time constant (s), white
#: disturbance amplitudes (N, N m).
CURRENT = {"V_c": {"minimum": 0.0, "maximum": 10.0}, "alpha_deg": _range(360.0), "beta_deg": _range(360.0),
           "sigma_V": {"minimum": 0.0, "maximum": 10.0}, "sigma_alpha_deg": {"minimum": 0.0, "maximum": 180.0},
           "sigma_beta_deg": {"minimum": 0.0, "maximum": 180.0},
           "time_constant": {"positive": True, "maximum": 1e6},
           "force_amplitude": {"minimum": 0.0, "maximum": 1e5}, "moment_amplitude": {"minimum": 0.0, "maximum": 1e5},
           "ramp_time": {"minimum": 0.0, "maximum": MAX_DURATION_S}}
#: [guidance] upper limits: look-ahead (m), ILOS gain (m/s), ALOS gain (rad/(m s)), bounds of
#: the estimate and the correction (deg), the filter's frequency (rad/s), damping (-), rate
#: (deg/s) and acceleration (deg/s2) limits, the current feedforward's lowest speed (m/s).
GUIDANCE_MAX = {"lookahead": 1e4, "sigma": 1e3, "gamma": 1e3, "max_estimate_deg": 180.0,
                "max_correction_deg": 89.0, "filter_omega": 1e3, "filter_zeta": 1e2, "rate_max_deg": 1e5,
                "accel_max_deg": 1e6, "feedforward_min_speed": 10.0}
#: A numeric FMU parameter override.
PARAMETER = _range(MAX_PARAMETER_MAGNITUDE)
#: scenario.duration (s).
DURATION = {"positive": True, "maximum": MAX_DURATION_S}

_SHOW = reprlib.Repr()
_SHOW.maxstring, _SHOW.maxother, _SHOW.maxlevel, _SHOW.maxlist, _SHOW.maxdict = 60, 60, 3, 6, 6


def show(value: Any) -> str:
    """A short repr of a user's value for a one-line message (long strings and deep or long
    containers are cut with '...')."""
    return _SHOW.repr(value)


def is_safe_name(name: str) -> bool:
    """Whether ``name`` may name a file or folder (see the module docstring)."""
    return _NAME.fullmatch(name) is not None


def safe_name(text: str) -> str:
    """``text`` made a safe name: other characters become '_', cut to 64 characters."""
    name = re.sub(r"[^A-Za-z0-9._-]", "_", text).lstrip("._-")[:64]
    return name or "scenario"


def text_problem(text: str) -> str | None:
    """Why a free text is refused (too long, a NUL or another control character), or None."""
    if len(text) > MAX_TEXT_CHARS:
        return f"must be at most {MAX_TEXT_CHARS} characters (has {len(text)})"
    if any(ord(c) < 32 and c not in "\t\n" for c in text):
        return "must not contain control characters"
    return None


def seed_problem(seed: Any) -> str | None:
    """Why a seed is refused, or None."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        return "must be a non-negative integer"
    if seed > MAX_SEED:
        return f"must be at most {MAX_SEED} (the FMUs take it as a 32-bit FMI Integer)"
    return None


def duration_problem(duration: float) -> str | None:
    """Why a duration (already a positive finite number of at most MAX_DURATION_S) is refused."""
    steps = round(duration / STEP_S)
    if steps < 1:
        return f"must be at least one step of {STEP_S:g} s"
    if abs(steps * STEP_S - duration) > 1e-9:
        return f"must be a whole number of {STEP_S:g} s steps"
    return None


__all__ = ["STEP_S", "MAX_DURATION_S", "MAX_SEED", "MAX_TEXT_CHARS", "MAX_STRING_PARAMETER_CHARS",
           "MAX_PARAMETER_MAGNITUDE", "NAME_RULE", "INITIAL", "CURRENT", "GUIDANCE_MAX", "PARAMETER", "DURATION",
           "show", "is_safe_name", "safe_name", "text_problem", "seed_problem", "duration_problem"]
