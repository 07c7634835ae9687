"""Authority bound of a run: could any controller have held a steady flight at the relative
velocities that really occurred?

For every sampled instant of the evaluation window the vehicle's earth-frame velocity
relative to the water, v_r = (x_dot, y_dot, z_dot) - v_c, is taken from the record and
the steady trim at that relative velocity is solved (:func:`auv_cosim.models.trim.steady_trim`,
surfaces allowed to 60 deg so that the needed deflection is known even beyond the
limit). Where the needed stern or rudder angle exceeds the vehicle's limit, no
controller can hold that flight: the path's depth (stern) or heading (rudder) cannot
be kept there by any control law with these actuators.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.trim import steady_trim

from ..engine.timeseries import TimeSeries
from .metrics import evaluation_window

#: Largest surface angle the trim search may use to find the needed deflection (rad).
SEARCH_BOUND = math.radians(60.0)
#: Smallest trim deflection that :func:`trim_matters` reports in still water (rad).
TRIM_NOTE_MIN_DEFLECTION = math.radians(0.05)
#: Time between the sampled instants of the window (s).
SAMPLE_EVERY_S = 2.0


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
    stern, rudder, beyond = [], [], 0
    for i in rows:
        v_r = np.array([series["eta_dot.x"][i] - series["current.u"][i],
                        series["eta_dot.y"][i] - series["current.v"][i],
                        series["eta_dot.z"][i] - series["current.w"][i]])
        trim = steady_trim(model, v_r, surface_bound=SEARCH_BOUND)
        stern.append(float(trim.command[1]))
        rudder.append(float(trim.command[2]))
        beyond += not trim.within_limits
    return {"surface_limit": limit, "samples": int(rows.size),
            "stern_needed": [min(stern), max(stern)], "rudder_needed": [min(rudder), max(rudder)],
            "beyond_limit_percent": 100.0 * beyond / rows.size}


def path_trim(model: VehicleModel, path_velocity: np.ndarray, current: np.ndarray) -> dict[str, object]:
    """The steady flight that holds a straight path at ``path_velocity`` (earth frame, m/s)
    in a constant ``current`` (m/s): the relative velocity is their difference. JSON-ready:
    the commands and attitude needed (surfaces searched to 60 deg) and whether they are
    within the vehicle's limits (SI units: N, rad)."""
    v_r = np.asarray(path_velocity, dtype=float) - np.asarray(current, dtype=float)
    trim = steady_trim(model, v_r, surface_bound=SEARCH_BOUND)
    return {"relative_velocity": v_r.tolist(), "thrust": float(trim.command[0]),
            "stern": float(trim.command[1]), "rudder": float(trim.command[2]),
            "attitude": trim.attitude.tolist(), "solved": trim.solved, "within_limits": trim.within_limits,
            "surface_limit": model.params.actuators.surface_max, "thrust_limit": model.params.actuators.thrust_max}


def scenario_trim(scenario) -> dict[str, object]:
    """:func:`path_trim` of a scenario: its vehicle holding a straight path at the
    trajectory's cruise speed (m/s) in the scenario's mean current, with the scenario's
    vehicle parameters. JSON-ready, with the scenario's name, vehicle and path speed."""
    from auv_cosim.models.current import CurrentParameters
    from auv_cosim.models.trajectory import get_trajectory
    from ..engine.runner import inprocess_setup
    speed = get_trajectory(scenario.trajectory).speed.U_max
    current = CurrentParameters(**{**scenario.current, "seed": scenario.seed}).mean_velocity
    return {"scenario": scenario.name, "vehicle": scenario.vehicle, "path_speed": speed,
            "current": [float(c) for c in current], **path_trim(inprocess_setup(scenario).plant, np.array([speed, 0.0, 0.0]), current)}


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

