"""Authority bound of a run: could any controller have held a steady flight at the relative
velocities that really occurred?

For every sampled instant of the evaluation window the vehicle's earth-frame velocity
relative to the water, v_r = (x_dot, y_dot, z_dot) - v_c, is taken from the record and
the steady trim at that relative velocity is solved (:func:`models.trim.steady_trim`,
surfaces allowed to 60 deg so that the needed deflection is known even beyond the
limit). Where the needed stern or rudder angle exceeds the vehicle's limit, no
controller can hold that flight: the path's depth (stern) or heading (rudder) cannot
be kept there by any control law with these actuators.
"""
from __future__ import annotations

import math

import numpy as np

from models.dynamics import VehicleModel
from models.trim import steady_trim

from ..engine.timeseries import TimeSeries
from .metrics import evaluation_window

#: Largest surface angle the trim search may use to find the needed deflection (rad).
SEARCH_BOUND = math.radians(60.0)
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
