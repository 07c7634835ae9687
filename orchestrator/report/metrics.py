"""Tracking errors and metrics of a recorded run (SPEC 7).

Errors per DOF at every communication point, SI units (m, rad):
``x, y, z``: path point minus position (the paper's surge, sway, heave errors);
``phi``: 0 minus roll (roll is not actuated; its reference is level);
``theta, psi``: reference minus attitude, wrapped to (-pi, pi].

Metrics per DOF: SAE (the paper's figure of merit: sum of |error| over all recorded
communication points t_0 ... t_N), RMS, max |error|, final error; the same over the
cruise part (reference speed at least 1 m/s); whether the errors stay within the
paper's Table 2 limits (+/-2 m, +/-5 deg) over the cruise part; percent of the steps
with a saturated command.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from models.kinematics import ssa

from ..engine.timeseries import TimeSeries

DOFS = ("x", "y", "z", "phi", "theta", "psi")
#: The paper's Table 2: allowable position tracking error (m).
POSITION_LIMIT = 2.0
#: The paper's Table 2: allowable attitude tracking error (rad).
ATTITUDE_LIMIT = math.radians(5.0)
#: Reference speed above which a point belongs to the cruise part (m/s).
CRUISE_SPEED = 1.0
#: Degrees of freedom of the paper's tuning response, SAE_x + SAE_theta + SAE_psi.
ACTUATED_DOFS = ("x", "theta", "psi")


def tracking_errors(series: TimeSeries) -> dict[str, np.ndarray]:
    """Error arrays per DOF (see module docstring)."""
    return {
        "x": series["path.x"] - series["eta.x"],
        "y": series["path.y"] - series["eta.y"],
        "z": series["path.z"] - series["eta.z"],
        "phi": ssa(-series["eta.phi"]),
        "theta": ssa(series["ref.theta"] - series["eta.theta"]),
        "psi": ssa(series["ref.psi"] - series["eta.psi"]),
    }


def limit_of(dof: str) -> float:
    """Table 2 limit of a DOF (m or rad)."""
    return POSITION_LIMIT if dof in ("x", "y", "z") else ATTITUDE_LIMIT


def dof_metrics(e: np.ndarray) -> dict[str, float]:
    """SAE, RMS, max |e| and final e of one error array."""
    if e.size == 0:
        return {"sae": 0.0, "rms": 0.0, "max_abs": 0.0, "final": 0.0}
    a = np.abs(e)
    return {"sae": float(a.sum()), "rms": float(math.sqrt(np.mean(e * e))),
            "max_abs": float(a.max()), "final": float(e[-1])}


def settling_time(t: np.ndarray, e: np.ndarray, limit: float) -> float | None:
    """Time after which |e| stays within ``limit`` to the end (None if it never does)."""
    outside = np.flatnonzero(np.abs(e) > limit)
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last + 1 >= t.size else float(t[last + 1])


def oscillation(t: np.ndarray, e: np.ndarray) -> dict[str, float | None]:
    """Residual oscillation of an error signal: half its peak-to-peak about the mean,
    and the period from the mean spacing of its mean crossings (None if under two cycles)."""
    if e.size < 3:
        return {"amplitude": 0.0, "period_s": None}
    d = e - e.mean()
    crossings = np.flatnonzero(np.signbit(d[1:]) != np.signbit(d[:-1]))
    period = float(2.0 * np.mean(np.diff(t[crossings]))) if crossings.size >= 4 else None
    return {"amplitude": float(0.5 * (d.max() - d.min())), "period_s": period}


def summarize(series: TimeSeries) -> dict[str, object]:
    """The metrics part of a run summary (JSON-ready, SI units)."""
    errors = tracking_errors(series)
    t = series["time"]
    cruise = series["ref_dot.x"] >= CRUISE_SPEED
    metrics = {d: dof_metrics(errors[d]) for d in DOFS}
    cruise_metrics = {d: dof_metrics(errors[d][cruise]) for d in DOFS}
    within = {d: bool(cruise.any() and cruise_metrics[d]["max_abs"] <= limit_of(d)) for d in DOFS}
    settling = {d: settling_time(t, errors[d], limit_of(d)) for d in DOFS}
    # residual oscillation over the cruise part after the error has settled within the limits
    residual = {}
    for d in DOFS:
        after = cruise & (t >= (settling[d] if settling[d] is not None else np.inf))
        residual[d] = oscillation(t[after], errors[d][after])
    applied = slice(0, max(series.rows - 1, 0))  # the last row's command is not applied
    saturation = {c: float(100.0 * np.mean(series[f"saturation.{c}"][applied])) if series.rows > 1 else 0.0
                  for c in ("thrust", "stern", "rudder")}
    return {
        "metrics": metrics,
        "cruise_metrics": cruise_metrics,
        "total_sae": float(sum(metrics[d]["sae"] for d in ACTUATED_DOFS)),
        "within_limits": all(within.values()),
        "within_limits_per_dof": within,
        "settling_time_s": settling,
        "cruise_oscillation": residual,
        "saturation_percent": saturation,
    }


def format_table(summaries: Mapping[str, Mapping[str, object]]) -> str:
    """A Markdown table of cruise max |error| and total SAE per run (deg for angles)."""
    head = ("| run | max abs x (m) | y (m) | z (m) | phi (deg) | theta (deg) | psi (deg) "
            "| total SAE | within Table 2 |")
    lines = [head, "|" + "---|" * 9]
    for name, s in summaries.items():
        cm = s["cruise_metrics"]
        cells = [f"{cm[d]['max_abs']:.3f}" for d in ("x", "y", "z")]
        cells += [f"{math.degrees(cm[d]['max_abs']):.2f}" for d in ("phi", "theta", "psi")]
        lines.append(f"| {name} | " + " | ".join(cells)
                     + f" | {s['total_sae']:.1f} | {'yes' if s['within_limits'] else 'no'} |")
    return "\n".join(lines)


#: An angle error beyond this means the run has diverged: the vehicle has turned away (rad).
DIVERGED_ANGLE = math.pi / 2
#: A position error beyond this means the run has diverged (m).
DIVERGED_POSITION = 50.0


def cruise_window(series: TimeSeries) -> tuple[float, float] | None:
    """The cruise part as a time interval (s): from the first to the last point whose
    reference speed is at least :data:`CRUISE_SPEED`; None if there is none."""
    t = series["time"]
    cruise = np.flatnonzero(series["ref_dot.x"] >= CRUISE_SPEED)
    if cruise.size == 0:
        return None
    return float(t[cruise[0]]), float(t[cruise[-1]])


def is_diverged(max_abs: Mapping[str, float]) -> bool:
    """Whether per-DOF maxima of |error| (m, rad) say the run diverged: an angle error
    beyond :data:`DIVERGED_ANGLE` or a position error beyond :data:`DIVERGED_POSITION`."""
    return any(value > (DIVERGED_POSITION if limit_of(dof) == POSITION_LIMIT else DIVERGED_ANGLE)
               for dof, value in max_abs.items())


def series_diverged(series: TimeSeries) -> bool:
    """:func:`is_diverged` over the whole recorded run."""
    errors = tracking_errors(series)
    return is_diverged({d: float(np.max(np.abs(e))) if e.size else 0.0 for d, e in errors.items()})


def diverged_of(summary: Mapping[str, object]) -> bool | None:
    """Whether a run summary says the run diverged: its ``diverged`` entry if it has one,
    else :func:`is_diverged` of its whole-run maxima; None without metrics."""
    if summary.get("diverged") is not None:
        return bool(summary["diverged"])
    metrics = summary.get("metrics")
    if not isinstance(metrics, Mapping):
        return None
    return is_diverged({d: float(m["max_abs"]) for d, m in metrics.items()})
