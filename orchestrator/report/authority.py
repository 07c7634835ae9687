"""Authority bound of a run: could any controller have held a steady flight at the relative
velocities that really occurred?

For every sampled instant of the evaluation window the vehicle's earth-frame velocity
relative to the water, v_r = (x_dot, y_dot, z_dot) - v_c, is taken from the record and
the steady trim at that relative velocity is solved (:func:`auv_cosim.models.trim.steady_trim`,
surfaces allowed to 60 deg so that the needed deflection is known even beyond the
limit). Where the needed stern or rudder angle exceeds the vehicle's limit, no
controller can hold that flight: the path's depth (stern) or heading (rudder) cannot
be kept there by any control law with these actuators.

Speed range of a scenario's path (:func:`scenario_speed_range`): the ground speeds along
the path at which the steady flight in the scenario's mean current is within the actuator
limits (:func:`auv_cosim.models.trim.speed_envelope`), along the straight line of earth x
and along the path's extreme tangents (:func:`path_tangents`), each held as a straight
flight (quasi-steady: the turn rates of the path's curvature are left out), and the speeds
that hold all of them.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.trajectory import Trajectory, path_axis_array
from auv_cosim.models.trim import (ENVELOPE_SURFACE_BOUND, ENVELOPE_TOLERANCE, SpeedBand, speed_envelope, steady_trim,
                                   steady_trims, warm_starts)

from ..engine.timeseries import TimeSeries
from .metrics import evaluation_window

#: Largest surface angle the trim search may use to find the needed deflection (rad).
SEARCH_BOUND = math.radians(60.0)
#: Smallest trim deflection that :func:`trim_matters` reports in still water (rad).
TRIM_NOTE_MIN_DEFLECTION = math.radians(0.05)
#: Time between the sampled instants of the window (s).
SAMPLE_EVERY_S = 2.0
#: Spacing of the path points whose tangents :func:`path_tangents` looks at (m).
TANGENT_SPACING = 0.5
#: Two tangents closer than this in pitch and yaw are one (rad).
TANGENT_SAME = 1e-6


def authority_bound(series: TimeSeries, model: VehicleModel, from_s: float | None = None,
                    every_s: float = SAMPLE_EVERY_S) -> dict[str, object] | None:
    """The steady trim at the relative velocities of the window (JSON-ready, SI units), or
    None when the window is empty. ``stern_needed`` and ``rudder_needed`` are the (min,
    max) of the needed angles (rad); ``beyond_limit_percent`` the share of the sampled
    instants whose trim needs a surface beyond the vehicle's limit or has no solution."""
    window = evaluation_window(series, from_s)
    rows = np.flatnonzero(window)
    if rows.size == 0:
        return None
    t = series["time"]
    step = max(1, int(round(every_s / max(float(t[1] - t[0]), 1e-12)))) if t.size > 1 else 1
    rows = rows[::step]
    limit = model.params.actuators.surface_max
    velocities = [np.array([series["eta_dot.x"][i] - series["current.u"][i],
                            series["eta_dot.y"][i] - series["current.v"][i],
                            series["eta_dot.z"][i] - series["current.w"][i]]) for i in rows]
    trims = steady_trims(model, velocities, surface_bound=SEARCH_BOUND)
    stern = [float(trim.command[1]) for trim in trims]
    rudder = [float(trim.command[2]) for trim in trims]
    beyond = sum(not trim.within_limits for trim in trims)
    return {"surface_limit": limit, "samples": int(rows.size),
            "stern_needed": [min(stern), max(stern)], "rudder_needed": [min(rudder), max(rudder)],
            "beyond_limit_percent": 100.0 * beyond / rows.size}


def path_trim(model: VehicleModel, path_velocity: np.ndarray, current: np.ndarray) -> dict[str, object]:
    """The steady flight that holds a straight path at ``path_velocity`` (earth frame, m/s)
    in a constant ``current`` (m/s): the relative velocity is their difference. JSON-ready:
    the commands and attitude needed (surfaces searched to 60 deg) and whether they are
    within the vehicle's limits (SI units: N, rad)."""
    v_r = np.asarray(path_velocity, dtype=float) - np.asarray(current, dtype=float)
    trim = steady_trim(model, v_r, surface_bound=SEARCH_BOUND, starts=warm_starts(v_r))
    return {"relative_velocity": v_r.tolist(), "thrust": float(trim.command[0]),
            "stern": float(trim.command[1]), "rudder": float(trim.command[2]),
            "attitude": trim.attitude.tolist(), "solved": trim.solved, "within_limits": trim.within_limits,
            "surface_limit": model.params.actuators.surface_max, "thrust_limit": model.params.actuators.thrust_max}


def scenario_trim(scenario) -> dict[str, object]:
    """:func:`path_trim` of a scenario: its vehicle holding a straight path at the
    trajectory's cruise speed (in path following: the speed law's; m/s) in the scenario's
    mean current, with the scenario's vehicle parameters. JSON-ready, with the scenario's
    name, vehicle and path speed."""
    from auv_cosim.models.current import CurrentParameters
    from ..engine.runner import inprocess_setup
    speed = scenario.path_speed()
    current = CurrentParameters(**{**scenario.current, "seed": scenario.seed}).mean_velocity
    return {"scenario": scenario.name, "vehicle": scenario.vehicle, "path_speed": speed,
            "current": [float(c) for c in current], **path_trim(inprocess_setup(scenario).plant, np.array([speed, 0.0, 0.0]), current)}


def path_tangents(traj: Trajectory) -> list[dict[str, float]]:
    """The tangents of the trajectory's path (over earth x from 0 to the trajectory's
    distance, sampled every :data:`TANGENT_SPACING`) at which its pitch angle theta_p, its
    yaw angle psi_p, their sum or their difference is largest or smallest, each once: the
    directions that bound those the path flies. Each is ``{"x", "theta", "psi"}`` (m, rad)."""
    x = np.arange(0.0, traj.speed.distance + TANGENT_SPACING, TANGENT_SPACING)
    theta = np.arctan(-path_axis_array(traj.vertical, x)[1])
    psi = np.arctan(path_axis_array(traj.lateral, x)[1])
    picked: list[dict[str, float]] = []
    for values in (theta, psi, theta + psi, theta - psi):
        for k in (int(np.argmax(values)), int(np.argmin(values))):
            if not any(abs(p["theta"] - theta[k]) <= TANGENT_SAME and abs(p["psi"] - psi[k]) <= TANGENT_SAME
                       for p in picked):
                picked.append({"x": float(x[k]), "theta": float(theta[k]), "psi": float(psi[k])})
    return picked


def tangent_direction(theta: float, psi: float) -> np.ndarray:
    """The unit tangent of a path at pitch theta and yaw psi (earth frame, z down)."""
    return np.array([math.cos(theta) * math.cos(psi), math.cos(theta) * math.sin(psi), -math.sin(theta)])


def _band(band: SpeedBand) -> dict[str, object]:
    """A speed band as JSON (m/s; the commands at its ends, N and rad)."""
    def ends(k: int) -> list[float]:
        return [float(band.low_trim.command[k]), float(band.high_trim.command[k])]
    return {"low": band.low, "high": band.high, "verdict": band.verdict, "thrust": ends(0), "stern": ends(1),
            "rudder": ends(2), "roll": [float(band.low_trim.attitude[0]), float(band.high_trim.attitude[0])]}


def _intersect(a: list[list[float]], b: list[list[float]]) -> list[list[float]]:
    """The intersection of two unions of closed intervals."""
    out = []
    for lo_a, hi_a in a:
        for lo_b, hi_b in b:
            lo, hi = max(lo_a, lo_b), min(hi_a, hi_b)
            if lo <= hi:
                out.append([lo, hi])
    return out


def speed_range(model: VehicleModel, traj: Trajectory, current: np.ndarray) -> dict[str, object]:
    """The ground speeds along the path of ``traj`` at which ``model`` holds a steady flight
    within its actuator limits in the constant ``current`` (JSON-ready, SI units): per
    direction (the straight line of earth x, and each of :func:`path_tangents`) the speed
    bands with their verdicts, and ``holdable``, the speeds within the limits along the
    straight line and along every tangent ([low, high] pairs, m/s; within the boundaries'
    tolerance)."""
    straight = {"x": None, "theta": 0.0, "psi": 0.0}
    tangents = path_tangents(traj)
    results = []
    solved: dict[tuple[float, float], list[SpeedBand]] = {}
    for tangent in [straight] + tangents:
        key = (tangent["theta"], tangent["psi"])
        if key not in solved:
            solved[key] = speed_envelope(model, tangent_direction(*key), current)
        bands = solved[key]
        results.append({**tangent, "bands": [_band(b) for b in bands],
                        "holdable": [[b.low, b.high] for b in bands if b.holdable]})
    holdable = results[0]["holdable"]
    for tangent in results[1:]:
        holdable = _intersect(holdable, tangent["holdable"])
    act = model.params.actuators
    return {"straight": results[0], "tangents": results[1:], "holdable": holdable,
            "limits": {"thrust": act.thrust_max, "surface": act.surface_max},
            "scanned": [results[0]["bands"][0]["low"], results[0]["bands"][-1]["high"]],
            "tolerance": ENVELOPE_TOLERANCE, "surface_search_bound": ENVELOPE_SURFACE_BOUND}


def scenario_speed_range(scenario) -> dict[str, object]:
    """:func:`speed_range` of a scenario's path in its mean current, with its vehicle
    parameters (JSON-ready, with the scenario's name, vehicle, current and path speed)."""
    from auv_cosim.models.current import CurrentParameters
    from auv_cosim.models.trajectory import get_trajectory
    from ..engine.runner import inprocess_setup
    current = CurrentParameters(**{**scenario.current, "seed": scenario.seed}).mean_velocity
    return {"scenario": scenario.name, "vehicle": scenario.vehicle, "path_speed": scenario.path_speed(),
            "current": [float(c) for c in current],
            **speed_range(inprocess_setup(scenario).plant, get_trajectory(scenario.trajectory), current)}


def _speeds_text(intervals: list[list[float]]) -> str:
    """Speed intervals in words (m/s, to the millimetre per second)."""
    return " and ".join(f"{lo:.3f} to {hi:.3f} m/s" for lo, hi in intervals) if intervals else "none"


def speed_range_lines(report: Mapping[str, object]) -> list[str]:
    """The lines of the trim command on :func:`scenario_speed_range` (degrees at this edge)."""
    deg = _degrees_text
    limits = report["limits"]
    lines = [f"ground speeds along the path at which a steady flight is within the limits (thrust "
             f"{limits['thrust']:g} N, fins {deg(limits['surface'])} deg; scanned {report['scanned'][0]:g} to "
             f"{report['scanned'][1]:g} m/s, boundaries to {report['tolerance'] * 1000:g} mm/s):"]
    straight = report["straight"]
    lines.append(f"  straight along x: {_speeds_text(straight['holdable'])}")
    for band in straight["bands"]:
        if band["verdict"] != "within the limits":
            needs = ""
            if band["verdict"].startswith(("stern", "rudder")):
                k = "rudder" if band["verdict"].startswith("rudder") else "stern"
                needs = f" (needs {deg(band[k][0])} to {deg(band[k][1])} deg)"
            lines.append(f"    {band['low']:.3f} to {band['high']:.3f} m/s: {band['verdict']}{needs}")
    for tangent in report["tangents"]:
        lines.append(f"  tangent at x = {tangent['x']:g} m (pitch {deg(tangent['theta'])} deg, yaw "
                     f"{deg(tangent['psi'])} deg): {_speeds_text(tangent['holdable'])}")
    lines.append(f"  every tangent of the path (quasi-steady): {_speeds_text(report['holdable'])}")
    return lines
def pitch_trims(scenario, pitches: Sequence[float], trim: Mapping[str, object] | None = None
                ) -> list[dict[str, object]]:
    """The steady flights at the pitch angles ``pitches`` (theta, rad) that keep the horizontal
    velocity of :func:`scenario_trim` (``trim``, computed if not given) but let the depth go:
    per angle the commands (N, rad), the vertical speed (m/s, down positive) and whether they
    are within the vehicle's limits (surfaces searched to 60 deg)."""
    from auv_cosim.models.trim import steady_trim_at_pitch
    from ..engine.runner import inprocess_setup
    trim = scenario_trim(scenario) if trim is None else trim
    model = inprocess_setup(scenario).plant
    rows = []
    for theta in pitches:
        flight, w = steady_trim_at_pitch(model, np.array([trim["path_speed"], 0.0, 0.0]), np.array(trim["current"]),
                                         theta, surface_bound=SEARCH_BOUND)
        rows.append({"pitch": float(theta), "thrust": float(flight.command[0]), "stern": float(flight.command[1]),
                     "rudder": float(flight.command[2]), "vertical_speed": float(w),
                     "within_limits": bool(flight.within_limits)})
    return rows


def _degrees_text(angle: object) -> str:
    """An angle (rad) in degrees to 0.1, without a negative zero."""
    return f"{math.degrees(float(angle)):.1f}".replace("-0.0", "0.0")


def trim_verdict(trim: Mapping[str, object]) -> str:
    """Whether the trim of :func:`path_trim` is within the limits, in words."""
    return ("within the limits" if trim["within_limits"] else
            "beyond the limits: no controller can hold this flight" if trim["solved"] else "no steady flight found")


def trim_sentence(trim: Mapping[str, object]) -> str:
    """One line of what :func:`scenario_trim` found (degrees at this edge)."""
    deg = _degrees_text
    return (f"holding a straight path at {trim['path_speed']:g} m/s in the mean current needs stern "
            f"{deg(trim['stern'])} deg and rudder {deg(trim['rudder'])} deg (limit {deg(trim['surface_limit'])} deg), "
            f"pitch {deg(trim['attitude'][1])} deg and yaw {deg(trim['attitude'][2])} deg: {trim_verdict(trim)}")


def trim_matters(trim: Mapping[str, object]) -> bool:
    """Whether the trim says anything about a run: a current to hold against, or a surface
    deflection needed (in still water at neutral buoyancy every controller's trim is zero)."""
    return (any(abs(float(c)) > 0.0 for c in trim["current"]) or not trim["within_limits"]
            or max(abs(float(trim["stern"])), abs(float(trim["rudder"]))) >= TRIM_NOTE_MIN_DEFLECTION)


def run_trim(scenario, result, summary: Mapping[str, object] | None = None) -> dict[str, object] | None:
    """:func:`scenario_trim` of a run that left the Table 2 limits (``summary``: its summary,
    computed if not given); None for a run within the limits."""
    from .results import summary_of
    if result.series.rows < 2:
        return None
    if (summary if summary is not None else summary_of(scenario, result)).get("within_limits") is not False:
        return None
    return scenario_trim(scenario)


def run_authority(scenario, result, summary: Mapping[str, object] | None = None,
                  trim: Mapping[str, object] | None = None) -> dict[str, object] | None:
    """:func:`authority_bound` over a run that left the Table 2 limits where a current or a
    trim deflection is involved (:func:`trim_matters`); None for any other run. ``summary``
    and ``trim`` (:func:`run_trim`) are computed where not given."""
    from ..engine.runner import inprocess_setup
    trim = run_trim(scenario, result, summary) if trim is None else trim
    if trim is None or not trim_matters(trim):
        return None
    return authority_bound(result.series, inprocess_setup(scenario).plant, scenario.evaluate_from)


def authority_sentence(bound: Mapping[str, object]) -> str:
    """One line of what :func:`authority_bound` found (degrees at this edge)."""
    def deg(pair: object) -> str:
        low, high = pair
        return f"{_degrees_text(low)} to {_degrees_text(high)}"
    return (f"a steady flight at the relative velocities of the run needs the stern at {deg(bound['stern_needed'])} "
            f"deg and the rudder at {deg(bound['rudder_needed'])} deg (limit "
            f"{math.degrees(float(bound['surface_limit'])):.1f} deg): beyond the limit at "
            f"{float(bound['beyond_limit_percent']):.0f} % of {bound['samples']} instants of the window")

