"""Control quality of a recorded run over its evaluation window, judged as a control
engineer would: what the actuators did, whether the loop oscillates, and how the vehicle
flew against the path itself (design §7).

Actuators, per channel (thrust, stern, rudder), over the window:

- ``command_at_limit_percent``: share of the steps whose command is at its limit
  (``|cmd| >= (1 - 1e-6) limit``: the law asked for all the actuator has, or more);
- ``actual_at_limit_percent``: share of the steps whose actual state (after the lag and
  rate limit) is within 1 % of the limit;
- ``total_variation``: sum of |cmd[n+1] - cmd[n]| (N or rad): how far the command
  travelled; a limit cycle between the stops travels two full ranges per period;
- ``peak``, ``rms`` of the command (N or rad);
- ``water_speed_at_limit``: the median water-relative surge speed u_r over the steps at
  the limit (m/s; the fins' force grows with u_r |u_r|, so a fin at its limit at a low u_r
  lacks authority rather than gain margin); ``water_speed`` beside the actuators gives its
  median and minimum over the window.

Sustained oscillation (the limit-cycle detector), per command and per attitude error
(theta, psi against the guidance's command): the signal divided by its scale (the
actuator's limit; for an attitude error the Table 2 attitude limit of 5 deg) is cut into
swings between turning points, a turning point being confirmed once the signal has come
back from its extreme by :data:`SWING_HYSTERESIS` of the scale. A sustained oscillation
is a run of at least :data:`CYCLE_MIN_SWINGS` consecutive swings (three periods), each of
at least :data:`SWING_MIN` of the scale from peak to peak and each shorter than
:data:`SWING_MAX_S`. For a fin that is a swing of at least 12.5 deg (half its travel to
one side) back and forth three times; for thrust, 500 N; for pitch or heading, 2.5 deg.
Manoeuvres (a turn, one correction) are one or two swings; noise stays under the swing
size.

Against the path (the errors against the guidance's command only say that the
controller follows its own command): pitch and heading against the path tangent
(``path_ref.theta``, ``path_ref.psi``; in path following the tangent at the vehicle's
projection, ``point.theta``, ``point.psi``); the flight-path angle gamma = atan2(-z_dot,
|(x_dot, y_dot)|) and the ground course chi = atan2(y_dot, x_dot) against the same
tangent; and the crab angles theta - gamma and psi - chi, which a current (or the
angle of attack and side-slip in still water) needs. Roll, which is not actuated, is
judged against :data:`ROLL_LIMIT`, a limit of this project (the paper's Table 2 has
none for roll).

The verdict ``clean``: within Table 2 (the errors against the path and the guided
attitude command), the roll within its limit, no actuator command at its limit for more
than :data:`SATURATION_LIMIT_PERCENT` of the window, and no sustained oscillation.
"""
from __future__ import annotations

import math
import re
from typing import Mapping, Sequence

import numpy as np

from auv_cosim.models.kinematics import ssa

from ..engine.timeseries import TimeSeries

#: Roll limit of this project (rad): roll is not actuated, so the paper's Table 2 gives no
#: limit for it; twice Table 2's attitude limit, the largest roll at which the attitude of a
#: vehicle of this kind is commonly still taken as level enough for its survey sensors.
ROLL_LIMIT = math.radians(10.0)
#: Largest share of the window an actuator command may spend at its limit in a clean run (%).
SATURATION_LIMIT_PERCENT = 5.0
#: A command counts as at its limit from this fraction of the limit on (-).
COMMAND_AT_LIMIT = 1.0 - 1e-6
#: An actual actuator state counts as at its limit from this fraction of the limit on (-).
ACTUAL_AT_LIMIT = 0.99
#: Hysteresis that confirms a turning point, as a fraction of the signal's scale (-).
SWING_HYSTERESIS = 0.25
#: Smallest peak-to-peak swing of a sustained oscillation, as a fraction of the scale (-).
SWING_MIN = 0.5
#: Consecutive swings (two per period) that make an oscillation sustained (-).
CYCLE_MIN_SWINGS = 6
#: Longest swing of an oscillation (s): slower moves are manoeuvres.
SWING_MAX_S = 10.0
#: Scale of an attitude error for the detector: the Table 2 attitude limit (rad).
ATTITUDE_SCALE = math.radians(5.0)

CHANNELS = ("thrust", "stern", "rudder")


def turning_points(x: np.ndarray, hysteresis: float) -> np.ndarray:
    """Indices of the turning points of ``x``: the extremes from which the signal came
    back by at least ``hysteresis``, alternately maxima and minima (the peak detection of
    Billauer's ``peakdet``); the first sample is never one."""
    points: list[int] = []
    hi_i = lo_i = 0
    hi = lo = float(x[0]) if x.size else 0.0
    look_for_max = True
    for i in range(1, x.size):
        v = float(x[i])
        if v > hi:
            hi_i, hi = i, v
        if v < lo:
            lo_i, lo = i, v
        if look_for_max and v <= hi - hysteresis:
            points.append(hi_i)
            lo_i, lo, look_for_max = i, v, False
        elif not look_for_max and v >= lo + hysteresis:
            points.append(lo_i)
            hi_i, hi, look_for_max = i, v, True
    return np.asarray([i for i in points if i > 0], dtype=int)


def sustained_oscillation(t: np.ndarray, x: np.ndarray, scale: float) -> dict[str, object]:
    """The limit-cycle detector (see the module docstring) on ``x`` with its ``scale``.

    Returns the longest run of qualifying swings: ``sustained`` (at least
    :data:`CYCLE_MIN_SWINGS`), ``swings`` (its length), ``amplitude`` (half the median
    peak-to-peak, in the signal's unit), ``period_s`` (twice the median swing time),
    ``from_s`` and ``to_s``; amplitude and period are None without a qualifying swing."""
    none = {"sustained": False, "swings": 0, "amplitude": None, "period_s": None, "from_s": None, "to_s": None}
    if x.size < 3 or not scale > 0:
        return none
    tp = turning_points(x / scale, SWING_HYSTERESIS)
    if tp.size < 2:
        return none
    pp = np.abs(np.diff(x[tp]))
    dt = np.diff(t[tp])
    ok = (pp >= SWING_MIN * scale) & (dt <= SWING_MAX_S)
    best, best_end, run = 0, -1, 0
    for k, good in enumerate(ok):
        run = run + 1 if good else 0
        if run > best:
            best, best_end = run, k
    if best == 0:
        return none
    first = best_end - best + 1
    swings = slice(first, best_end + 1)
    return {"sustained": best >= CYCLE_MIN_SWINGS, "swings": int(best),
            "amplitude": float(0.5 * np.median(pp[swings])), "period_s": float(2.0 * np.median(dt[swings])),
            "from_s": float(t[tp[first]]), "to_s": float(t[tp[best_end + 1]])}


def water_speed(series: TimeSeries) -> np.ndarray:
    """The water-relative surge speed u_r = u - u_c (m/s, eq. 32) at every recorded point,
    u_c the body-x component of the earth-frame current: cos(theta) cos(psi) V_x +
    cos(theta) sin(psi) V_y - sin(theta) V_z (the first row of R(Theta)^T, eq. 4; roll does
    not enter it). The fins' force grows with u_r |u_r|: where u_r is small they have
    little authority. Without current signals, u."""
    u = series["nu.u"]
    if "current.u" not in series:
        return u
    theta, psi = series["eta.theta"], series["eta.psi"]
    u_c = (np.cos(theta) * np.cos(psi) * series["current.u"] + np.cos(theta) * np.sin(psi) * series["current.v"]
           - np.sin(theta) * series["current.w"])
    return u - u_c


def _median_or_none(values: np.ndarray) -> float | None:
    return float(np.median(values)) if values.size else None


def actuator_quality(series: TimeSeries, window: np.ndarray, limits: Mapping[str, float]
                     ) -> dict[str, dict[str, float | None]]:
    """Per channel: shares at the limit (command and actual), total variation, peak and
    RMS of the command over the window, and the median water-relative surge speed
    (:func:`water_speed`) over the steps at the limit (None: never at the limit); see the
    module docstring."""
    out = {}
    u_r = water_speed(series)[window]
    for c in CHANNELS:
        cmd = series[f"cmd.{c}"][window]
        act = series[f"act.{c}"][window]
        limit = float(limits[c])
        if cmd.size == 0:
            out[c] = {"limit": limit, "command_at_limit_percent": 0.0, "actual_at_limit_percent": 0.0,
                      "total_variation": 0.0, "peak": 0.0, "rms": 0.0, "water_speed_at_limit": None}
            continue
        at_limit = np.abs(cmd) >= COMMAND_AT_LIMIT * limit
        out[c] = {"limit": limit,
                  "command_at_limit_percent": float(100.0 * np.mean(at_limit)),
                  "actual_at_limit_percent": float(100.0 * np.mean(np.abs(act) >= ACTUAL_AT_LIMIT * limit)),
                  "total_variation": float(np.sum(np.abs(np.diff(cmd)))),
                  "peak": float(np.max(np.abs(cmd))), "rms": float(math.sqrt(np.mean(cmd * cmd))),
                  "water_speed_at_limit": _median_or_none(u_r[at_limit])}
    return out


def path_errors(series: TimeSeries, path_following: bool = False) -> dict[str, np.ndarray]:
    """The attitude and flight-direction errors against the path tangent (in path following
    the tangent at the projection), and the crab angles, at every recorded point (rad; see
    the module docstring)."""
    xd, yd, zd = series["eta_dot.x"], series["eta_dot.y"], series["eta_dot.z"]
    chi = np.arctan2(yd, xd)                       # ground course
    gamma = np.arctan2(-zd, np.hypot(xd, yd))      # flight-path angle, nose-up positive (z down)
    where = "point" if path_following else "path_ref"
    theta_p, psi_p = series[f"{where}.theta"], series[f"{where}.psi"]
    theta, psi = series["eta.theta"], series["eta.psi"]
    return {"theta_path": ssa(theta_p - theta), "psi_path": ssa(psi_p - psi),
            "flight_path": ssa(theta_p - gamma), "course": ssa(psi_p - chi),
            "crab_pitch": ssa(theta - gamma), "crab_heading": ssa(psi - chi)}


def _extremes(e: np.ndarray) -> dict[str, float]:
    if e.size == 0:
        return {"max_abs": 0.0, "min": 0.0, "max": 0.0, "mean": 0.0}
    return {"max_abs": float(np.max(np.abs(e))), "min": float(e.min()), "max": float(e.max()),
            "mean": float(e.mean())}


def control_quality(series: TimeSeries, window: np.ndarray, limits: Mapping[str, float],
                    attitude_errors: Mapping[str, np.ndarray], path_following: bool = False) -> dict[str, object]:
    """The control-quality part of a run summary (JSON-ready, SI units): actuators,
    oscillations, errors against the path and crab angles, roll, over the window.
    ``attitude_errors``: theta and psi against the guidance's command (rad);
    ``path_following``: the path tangent is the one at the vehicle's projection."""
    t = series["time"][window]
    oscillations = {f"cmd.{c}": sustained_oscillation(t, series[f"cmd.{c}"][window], float(limits[c]))
                    for c in CHANNELS}
    for d in ("theta", "psi"):
        oscillations[d] = sustained_oscillation(t, attitude_errors[d][window], ATTITUDE_SCALE)
    tangent = "point.theta" if path_following else "path_ref.theta"
    against_path = {name: _extremes(e[window]) for name, e in path_errors(series, path_following).items()} \
        if tangent in series else None
    roll = float(np.max(np.abs(series["eta.phi"][window]))) if window.any() else 0.0
    u_r = water_speed(series)[window]
    return {"actuators": actuator_quality(series, window, limits), "oscillation": oscillations,
            "against_path": against_path,
            "water_speed": {"median": _median_or_none(u_r), "min": float(u_r.min()) if u_r.size else None},
            "roll": {"max_abs": roll, "limit": ROLL_LIMIT, "within": bool(roll <= ROLL_LIMIT)}}


def clean_verdict(summary: Mapping[str, object]) -> tuple[bool, list[str]]:
    """Whether a run summary is clean, and the reasons where it is not (one short phrase
    each, degrees for angles)."""
    reasons: list[str] = []
    if summary.get("failure"):
        reasons.append("the run failed")
    if summary.get("diverged"):
        reasons.append("diverged")
    if not summary.get("within_limits"):
        per = summary.get("within_limits_per_dof") or {}
        out = [d for d in summary.get("judged_dofs", ("x", "y", "z", "theta", "psi")) if per.get(d) is False]
        reasons.append("beyond Table 2" + (f" ({', '.join(out)})" if out else ""))
    quality = summary.get("control_quality")
    if not isinstance(quality, Mapping):
        return False, reasons or ["no control-quality metrics"]
    roll = quality["roll"]
    if not roll["within"]:
        reasons.append(f"roll {math.degrees(roll['max_abs']):.1f} deg beyond {math.degrees(roll['limit']):.0f} deg")
    speed = (quality.get("water_speed") or {}).get("median")
    for c, a in quality["actuators"].items():
        if a["command_at_limit_percent"] > SATURATION_LIMIT_PERCENT:
            there = a.get("water_speed_at_limit")
            where = "" if there is None or speed is None else (
                f" (through the water at {there:.2f} m/s there, {speed:.2f} m/s over the window)")
            reasons.append(f"{c} at its limit {a['command_at_limit_percent']:.1f} % of the window{where}")
    for name, osc in quality["oscillation"].items():
        if osc["sustained"]:
            unit, scale = ("N", 1.0) if name == "cmd.thrust" else ("deg", 180.0 / math.pi)
            what = name[4:] if name.startswith("cmd.") else f"{name} error"
            reasons.append(f"{what} oscillates (+/-{osc['amplitude'] * scale:.3g} {unit}, period "
                           f"{osc['period_s']:.1f} s, {osc['from_s']:.0f}-{osc['to_s']:.0f} s)")
    return not reasons, reasons


def verdict_notes(label: str, summary: Mapping[str, object],
                  statistics: Mapping[str, object] | None = None) -> list[str]:
    """The lines under a table that say why a run is not clean, and for its seed statistics
    the seeds that are not (at most five named)."""
    notes = []
    if summary.get("clean") is False:
        notes.append(f"- {label}: not clean: {'; '.join(summary.get('clean_reasons') or [])}")
    if statistics is not None:
        bad = [p for p in statistics["per_seed"] if not p["clean"]]
        if bad:
            seeds = ", ".join(str(p["seed"]) for p in bad[:SEEDS_NAMED]) + (
                f" and {len(bad) - SEEDS_NAMED} more" if len(bad) > SEEDS_NAMED else "")
            notes.append(f"- {label}, {statistics['runs']} seeds: {len(bad)} not clean (seed {seeds}): "
                         + "; ".join(_reason_counts(p["clean_reasons"] for p in bad)))
    return notes


#: Seeds named in a note on the seed statistics, at most.
SEEDS_NAMED = 5
_NUMBER = re.compile(r"(?<!Table )(\d+(?:\.\d+)?)(?: (%|deg|N)(?!\w))?")


def _reason_counts(reasons_per_seed) -> list[str]:
    """The reasons of several seeds grouped by kind (the phrase before its first number),
    each with the number of seeds and the range of its first number ("stern at its limit
    (20 seeds, 6.7-7.9)")."""
    kinds: dict[str, list[float | None]] = {}
    units: dict[str, str] = {}
    for reasons in reasons_per_seed:
        for reason in reasons:
            match = _NUMBER.search(reason)
            kind = (reason[:match.start()] if match else reason).rstrip(" (+/-")
            kinds.setdefault(kind, []).append(float(match.group(1)) if match else None)
            if match and match.group(2):
                units[kind] = " " + match.group(2)
    out = []
    for kind, values in kinds.items():
        known = [v for v in values if v is not None]
        unit = units.get(kind, "")
        span = "" if not known else (f", {min(known):g}{unit}" if min(known) == max(known)
                                     else f", {min(known):g} to {max(known):g}{unit}")
        out.append(f"{kind} ({len(values)} seed{'s' if len(values) > 1 else ''}{span})")
    return out


def format_quality_table(summaries: Mapping[str, Mapping[str, object]]) -> str:
    """A Markdown table of the control quality over each run's window: the share of the
    window each command is at its limit, the total variation of each command, the
    sustained oscillations, the largest pitch and heading errors against the path tangent,
    flight-path and course errors, the mean crab angles, and the largest roll (deg for
    angles); runs without control-quality metrics are left out."""
    head = ("| run | at limit: thrust / stern / rudder (%) | travel: thrust (kN) / stern / rudder (rad) "
            "| oscillation | pitch / heading vs path (deg) | flight path / course (deg) "
            "| crab: pitch / heading (deg, mean) | roll (deg) |")
    lines = [head, "|" + "---|" * 8]
    deg = 180.0 / math.pi
    for name, s in summaries.items():
        q = s.get("control_quality")
        if not isinstance(q, Mapping):
            continue
        a = q["actuators"]
        at_limit = " / ".join(f"{a[c]['command_at_limit_percent']:.1f}" for c in CHANNELS)
        travel = (f"{a['thrust']['total_variation'] / 1000.0:.1f} / {a['stern']['total_variation']:.1f} / "
                  f"{a['rudder']['total_variation']:.1f}")
        osc = [k[4:] if k.startswith("cmd.") else k for k, o in q["oscillation"].items() if o["sustained"]]
        p = q["against_path"]
        if p is None:
            path = flight = crab = "-"
        else:
            path = f"{p['theta_path']['max_abs'] * deg:.1f} / {p['psi_path']['max_abs'] * deg:.1f}"
            flight = f"{p['flight_path']['max_abs'] * deg:.1f} / {p['course']['max_abs'] * deg:.1f}"
            crab = f"{p['crab_pitch']['mean'] * deg:.1f} / {p['crab_heading']['mean'] * deg:.1f}"
        roll = q["roll"]
        lines.append(f"| {name} | {at_limit} | {travel} | {', '.join(osc) or 'none'} | {path} | {flight} | {crab} | "
                     f"{roll['max_abs'] * deg:.1f}{'' if roll['within'] else ' (beyond)'} |")
    return "\n".join(lines)


__all__ = ["format_quality_table", "verdict_notes", "ROLL_LIMIT", "SATURATION_LIMIT_PERCENT", "control_quality", "clean_verdict", "sustained_oscillation",
           "turning_points", "actuator_quality", "path_errors", "water_speed", "CHANNELS"]
