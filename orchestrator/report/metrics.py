"""Tracking errors and metrics of a recorded run (design §7).

Errors per DOF at every communication point, SI units (m, rad):
``x, y, z``: path point minus position (the paper's surge, sway, heave errors); in path
following (the guidance's ``path`` mode, where the along-path speed is the speed law's and
not the trajectory's) ``x`` is the along-track lag (``track.lag``: how far the vehicle's
projection trails the speed law's point along the path; reported, never judged) and ``y``,
``z`` are the cross- and vertical-track distances from the path (minus ``track.cross`` and
``track.vertical``: desired minus actual, as the other errors);
``phi``: 0 minus roll (roll is not actuated; its reference is level);
``theta, psi``: reference minus attitude, wrapped to (-pi, pi] (the reference the
controller is given: the path's, or the guided one).

Metrics per DOF: SAE (the paper's figure of merit: sum of |error| over all recorded
communication points t_0 ... t_N), RMS, max |error|, final error; the same over the
evaluation window, by default the cruise part (reference speed at least 1 m/s), from
a later time where the scenario says so (runs that start with errors or in a current
are judged after their transient); whether the errors stay within the paper's Table 2
limits (+/-2 m, +/-5 deg) over the window, in x, y, z, theta and psi (in path following
y, z, theta and psi: :func:`judged_dofs`; roll is not actuated and is reported on its own); whether the run diverged (an angle error beyond
90 deg or a position error beyond 50 m at any time); the settling time per DOF (null
when the error never stays inside its band up to the end of the window); percent of
the steps with a saturated command (null for a controller without ``saturation.*``
outputs); in path following also the along-track lag and the vehicle's speed along the
path over the window (:func:`path_following_metrics`).
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from auv_cosim.models.kinematics import ssa

from ..engine.timeseries import TimeSeries
from .quality import clean_verdict, control_quality

DOFS = ("x", "y", "z", "phi", "theta", "psi")
#: The DOFs that ``within_limits`` judges: the controlled ones and the path's (not the roll).
JUDGED_DOFS = ("x", "y", "z", "theta", "psi")
#: The DOFs judged in path following: the cross- and vertical-track distances and the attitude
#: (the along-track lag is reported apart: the speed law, not a time law, sets the position along the path).
PATH_JUDGED_DOFS = ("y", "z", "theta", "psi")
#: The DOFs of the total SAE in path following (the paper's sum has x, theta, psi).
PATH_SAE_DOFS = ("y", "z", "theta", "psi")
#: The paper's Table 2: allowable position tracking error (m).
POSITION_LIMIT = 2.0
#: The paper's Table 2: allowable attitude tracking error (rad).
ATTITUDE_LIMIT = math.radians(5.0)
#: Reference speed above which a point belongs to the cruise part (m/s).
CRUISE_SPEED = 1.0
#: Degrees of freedom of the paper's tuning response, SAE_x + SAE_theta + SAE_psi.
ACTUATED_DOFS = ("x", "theta", "psi")
#: A run has diverged once an angle error exceeds this (rad) ...
DIVERGED_ANGLE = math.radians(90.0)
#: ... or a position error exceeds this (m).
DIVERGED_POSITION = 50.0
#: Units of the summary's values.
SUMMARY_UNITS = {"position": "m", "angle": "rad", "time": "s", "sae": "m or rad (sum over 0.01 s points)",
                 "saturation": "percent of steps"}


def judged_dofs(path_following: bool = False) -> tuple[str, ...]:
    """The DOFs that ``within_limits`` judges: :data:`PATH_JUDGED_DOFS` in path following,
    :data:`JUDGED_DOFS` otherwise."""
    return PATH_JUDGED_DOFS if path_following else JUDGED_DOFS


def tracking_errors(series: TimeSeries, path_following: bool = False) -> dict[str, np.ndarray]:
    """Error arrays per DOF (see module docstring)."""
    if path_following:
        position = {"x": series["track.lag"].copy(), "y": 0.0 - series["track.cross"],
                    "z": 0.0 - series["track.vertical"]}
    else:
        position = {d: series[f"path.{d}"] - series[f"eta.{d}"] for d in ("x", "y", "z")}
    return {
        **position,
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
    """Time after which |e| stays within ``limit`` to the end of the given samples (None
    if it is outside at the last sample, or there are none)."""
    if t.size == 0:
        return None
    outside = np.flatnonzero(np.abs(e) > limit)
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return None if last + 1 >= t.size else float(t[last + 1])


def oscillation(t: np.ndarray, e: np.ndarray) -> dict[str, float | None]:
    """Residual oscillation of an error signal: half its peak-to-peak about the mean,
    and the period from the mean spacing of its mean crossings (None if under two cycles)."""
    if e.size < 3:
        return {"amplitude": None if e.size == 0 else 0.0, "period_s": None}
    d = e - e.mean()
    crossings = np.flatnonzero(np.signbit(d[1:]) != np.signbit(d[:-1]))
    period = float(2.0 * np.mean(np.diff(t[crossings]))) if crossings.size >= 4 else None
    return {"amplitude": float(0.5 * (d.max() - d.min())), "period_s": period}


def evaluation_window(series: TimeSeries, from_s: float | None = None) -> np.ndarray:
    """The rows of the evaluation window: the cruise part (reference speed >= 1 m/s),
    from ``from_s`` on if given."""
    window = series["ref_dot.x"] >= CRUISE_SPEED
    if from_s is not None:
        window &= series["time"] >= from_s
    return window


def window_bounds(series: TimeSeries, from_s: float | None = None) -> tuple[float, float] | None:
    """(start, end) of the evaluation window in seconds, None when it is empty."""
    window = evaluation_window(series, from_s)
    if not window.any():
        return None
    t = series["time"][window]
    return float(t[0]), float(t[-1])


def diverged(errors: Mapping[str, np.ndarray]) -> bool:
    """True if an angle error ever exceeds 90 deg or a position error 50 m."""
    for d, e in errors.items():
        bound = DIVERGED_POSITION if d in ("x", "y", "z") else DIVERGED_ANGLE
        if e.size and float(np.max(np.abs(e))) > bound:
            return True
    return False


def path_following_metrics(series: TimeSeries, window: np.ndarray) -> dict[str, object]:
    """Over the window of a path-following run: the along-track lag (m; max |lag|, mean,
    final) and the vehicle's speed (m/s; mean, min, max): over the ground along the path
    tangent at its projection (``point.theta``, ``point.psi``), and through the water."""
    if not window.any():
        return {"along_track_lag": None, "ground_speed_along_path": None, "water_speed": None}
    lag = series["track.lag"][window]
    theta, psi = series["point.theta"][window], series["point.psi"][window]
    velocity = [series[f"eta_dot.{d}"][window] for d in ("x", "y", "z")]
    along = (velocity[0] * np.cos(theta) * np.cos(psi) + velocity[1] * np.cos(theta) * np.sin(psi)
             - velocity[2] * np.sin(theta))
    water = np.sqrt(sum((v - series[f"current.{c}"][window]) ** 2 for v, c in zip(velocity, "uvw")))

    def spread(v: np.ndarray) -> dict[str, float]:
        return {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max())}
    return {"along_track_lag": {"max_abs": float(np.max(np.abs(lag))), "mean": float(lag.mean()),
                                "final": float(lag[-1])},
            "ground_speed_along_path": spread(along), "water_speed": spread(water)}


def summarize(series: TimeSeries, from_s: float | None = None,
              limits: Mapping[str, float] | None = None, path_following: bool = False) -> dict[str, object]:
    """The metrics part of a run summary (JSON-ready, SI units; see the module docstring).
    With the actuator ``limits`` (N, rad per channel) also the control quality over the
    window and the verdict ``clean`` (:mod:`auv_cosim.report.quality`). ``path_following``:
    the run's guidance follows the path with a speed law (judged by :func:`judged_dofs`)."""
    errors = tracking_errors(series, path_following)
    judged = judged_dofs(path_following)
    sae_dofs = PATH_SAE_DOFS if path_following else ACTUATED_DOFS
    t = series["time"]
    window = evaluation_window(series, from_s)
    has_window = bool(window.any())
    metrics = {d: dof_metrics(errors[d]) for d in DOFS}
    window_metrics = {d: dof_metrics(errors[d][window]) if has_window else None for d in DOFS}
    within = {d: bool(has_window and window_metrics[d]["max_abs"] <= limit_of(d)) for d in DOFS}
    end = int(np.flatnonzero(window)[-1]) + 1 if has_window else 0
    settling = {d: settling_time(t[:end], errors[d][:end], limit_of(d)) for d in DOFS}
    # residual oscillation over the window after the error has settled within the limits
    residual = {}
    for d in DOFS:
        after = window & (t >= (settling[d] if settling[d] is not None else np.inf))
        residual[d] = oscillation(t[after], errors[d][after]) if after.any() else None
    applied = slice(0, max(series.rows - 1, 0))  # the last row's command is not applied
    saturation = {c: float(100.0 * np.mean(series[f"saturation.{c}"][applied]))
                  if series.rows > 1 and f"saturation.{c}" in series else None
                  for c in ("thrust", "stern", "rudder")}
    bounds = window_bounds(series, from_s)
    summary = {
        "units": SUMMARY_UNITS,
        "window": None if bounds is None else {"from_s": bounds[0], "to_s": bounds[1],
                                               "rule": "cruise part (reference speed >= 1 m/s)"
                                               + ("" if from_s is None else f", from t = {from_s:g} s")},
        "metrics": metrics,
        "window_metrics": window_metrics,
        "mode": "path" if path_following else "trajectory",
        "judged_dofs": list(judged),
        "total_sae": float(sum(metrics[d]["sae"] for d in sae_dofs)),
        "total_sae_dofs": list(sae_dofs),
        "within_limits": bool(has_window and all(within[d] for d in judged)),
        "within_limits_per_dof": within,
        "diverged": diverged(errors),
        "settling_time_s": settling,
        "window_oscillation": residual,
        "saturation_percent": saturation,
    }
    if path_following:
        summary["path_following"] = path_following_metrics(series, window)
    if limits is not None:
        summary["control_quality"] = control_quality(series, window, limits, errors, path_following)
        summary["clean"], summary["clean_reasons"] = clean_verdict(summary)
    return summary


def settled_by(summary: Mapping[str, object]) -> float | None:
    """The time (s) from which every judged error (x, y, z, theta, psi; in path following
    y, z, theta, psi) stays within its Table 2 limit to the end of the window: the largest of
    their settling times; None if one of them never settles."""
    settling = summary.get("settling_time_s") or {}
    times = [settling.get(d) for d in summary.get("judged_dofs", JUDGED_DOFS)]
    return None if any(s is None for s in times) else float(max(times))


def _verdict(s: Mapping[str, object]) -> str:
    return "yes" if s["within_limits"] else ("no (diverged)" if s.get("diverged") else "no")


def _clean_cell(s: Mapping[str, object]) -> str:
    return "-" if "clean" not in s else ("yes" if s["clean"] else "no")


def _error_cells(max_abs: Mapping[str, float | None] | None, path_following: bool = False) -> list[str]:
    """The table's cells of the errors; in path following the x cell is the along-track lag,
    marked ``lag`` (reported, not judged)."""
    if max_abs is None:
        return ["-"] * 6
    cells = [("-" if max_abs[d] is None else f"{max_abs[d]:.3f}") for d in ("x", "y", "z")]
    if path_following and max_abs["x"] is not None:
        cells[0] = f"lag {cells[0]}"
    cells += [("-" if max_abs[d] is None else f"{math.degrees(max_abs[d]):.2f}") for d in ("phi", "theta", "psi")]
    return cells


def format_table(summaries: Mapping[str, Mapping[str, object]],
                 statistics: Mapping[str, Mapping[str, object]] | None = None) -> str:
    """A Markdown table of the window's max |error|, total SAE, the time by which every
    judged error has settled within its limit, the verdicts within Table 2 and clean per
    run (deg for angles). A run with seed ``statistics`` (:func:`auv_cosim.studies.seeds.
    seed_statistics`) is named by its seed and followed by the median and the worst over its
    seeds, the median row with the counts of seeds within and clean. In a path-following run
    the x column holds the along-track lag, marked ``lag`` (not judged)."""
    head = ("| run | max abs x (m) | y (m) | z (m) | phi (deg) | theta (deg) | psi (deg) "
            "| total SAE | settled (s) | within Table 2 | clean |")
    lines = [head, "|" + "---|" * 11]
    statistics = statistics or {}
    for name, s in summaries.items():
        wm = s["window_metrics"]
        follows = s.get("mode") == "path"
        cells = _error_cells(None if wm["x"] is None else {d: wm[d]["max_abs"] for d in DOFS}, follows)
        settled = settled_by(s)
        stats = statistics.get(name)
        label = name if stats is None else f"{name}, seed {stats['seeds'][0]}"
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {s['total_sae']:.1f} | "
                     + ("not settled" if settled is None else f"{settled:.1f}") + f" | {_verdict(s)} | "
                     + f"{_clean_cell(s)} |")
        if stats is None:
            continue
        n = stats["runs"]
        for how in ("median", "worst"):
            row = stats[how]
            counts = (f"{stats['within_limits']} of {n}", f"{stats['clean']} of {n}") if how == "median" else ("-", "-")
            sae = "-" if row["total_sae"] is None else f"{row['total_sae']:.1f}"
            lines.append(f"| {name}, {n} seeds: {how} | " + " | ".join(_error_cells(row["window_max_abs"], follows))
                         + f" | {sae} | " + ("not settled" if row["settled_s"] is None else f"{row['settled_s']:.1f}")
                         + f" | {counts[0]} | {counts[1]} |")
    return "\n".join(lines)
