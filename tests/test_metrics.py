"""Metrics of a run: evaluation window, Table 2 verdict, divergence, settling (auv_cosim.report.metrics)."""
import math

import numpy as np
import pytest

from auv_cosim.engine.inprocess import SIGNALS
from auv_cosim.engine.timeseries import TimeSeries
from auv_cosim.report.metrics import (DIVERGED_ANGLE, DIVERGED_POSITION, evaluation_window, summarize,
                                      window_bounds)

H = 0.01


def _series(n=20001, speed=None, **errors):
    """A record on the fig4 time grid whose tracking errors are the given arrays (m, rad)."""
    t = np.arange(n) * H
    s = TimeSeries(SIGNALS, n)
    index = {sig.name: i for i, sig in enumerate(SIGNALS)}
    rows = np.zeros((n, len(SIGNALS)))
    rows[:, index["time"]] = t
    rows[:, index["ref_dot.x"]] = np.where((t > 20.0) & (t < 180.0), 1.5, 0.5) if speed is None else speed
    for dof, column in (("x", "eta.x"), ("y", "eta.y"), ("z", "eta.z")):
        rows[:, index[column]] = -errors.get(dof, np.zeros(n))  # error = path - eta, path 0
    rows[:, index["eta.phi"]] = -errors.get("phi", np.zeros(n))
    rows[:, index["eta.theta"]] = -errors.get("theta", np.zeros(n))
    rows[:, index["eta.psi"]] = -errors.get("psi", np.zeros(n))
    for row in rows:
        s.append(row)
    return s, t


def test_the_window_is_the_cruise_part_or_starts_later():
    s, t = _series()
    assert window_bounds(s) == pytest.approx((20.01, 179.99))
    assert window_bounds(s, 60.0) == pytest.approx((60.0, 179.99))
    assert evaluation_window(s, 60.0).sum() == 12000
    assert window_bounds(s, 190.0) is None


def test_an_error_before_the_window_does_not_count_but_one_inside_does():
    n = 20001
    t = np.arange(n) * H
    y = np.where(t < 50.0, 3.0, 0.5)  # 3 m off until t = 50 s, then 0.5 m
    s, _ = _series(y=y)
    assert summarize(s)["within_limits"] is False            # the cruise part starts at 20 s
    judged = summarize(s, 60.0)
    assert judged["within_limits"] is True
    assert judged["window_metrics"]["y"]["max_abs"] == pytest.approx(0.5)
    assert judged["settling_time_s"]["y"] == pytest.approx(50.0)
    assert judged["window"]["from_s"] == pytest.approx(60.0)


def test_roll_is_reported_but_not_judged():
    s, _ = _series(phi=np.full(20001, math.radians(8.0)))
    summary = summarize(s)
    assert summary["within_limits"] is True
    assert summary["within_limits_per_dof"]["phi"] is False


def test_never_settled_is_null_and_divergence_is_flagged():
    n = 20001
    t = np.arange(n) * H
    psi = np.where(t > 100.0, DIVERGED_ANGLE + 0.1, 0.0)
    s, _ = _series(psi=psi)
    summary = summarize(s)
    assert summary["diverged"] is True
    assert summary["settling_time_s"]["psi"] is None
    assert summary["within_limits"] is False
    calm, _ = _series(x=np.full(n, DIVERGED_POSITION - 1.0))
    assert summarize(calm)["diverged"] is False
    wild, _ = _series(x=np.full(n, DIVERGED_POSITION + 1.0))
    assert summarize(wild)["diverged"] is True


def test_no_window_gives_nulls_not_zeros():
    s, _ = _series(speed=np.full(20001, 0.5))
    summary = summarize(s)
    assert summary["window"] is None
    assert all(v is None for v in summary["window_metrics"].values())
    assert summary["within_limits"] is False
    assert all(v is None for v in summary["settling_time_s"].values())
    assert summary["units"]["angle"] == "rad"


def test_the_table_reports_when_every_judged_error_has_settled():
    from auv_cosim.report.metrics import format_table, settled_by
    base = {"window_metrics": {d: {"max_abs": 0.1} for d in ("x", "y", "z", "phi", "theta", "psi")},
            "total_sae": 1.0, "within_limits": True, "diverged": False}
    settled = {**base, "settling_time_s": {"x": 0.0, "y": 18.7, "z": 3.0, "phi": None, "theta": 6.6, "psi": 15.0}}
    assert settled_by(settled) == 18.7  # roll is not judged: its None does not count
    never = {**base, "settling_time_s": {**settled["settling_time_s"], "psi": None}}
    assert settled_by(never) is None
    head, _, first, second = format_table({"A": settled, "B": never}).splitlines()
    assert "settled (s)" in head and "| 18.7 | yes |" in first and "| not settled | yes |" in second


def test_rows_reserved_and_committed_in_place_equal_appended_rows_across_growth():
    capacity = (1 << 14) + 37  # more than the first allocation: reserve must grow the table
    appended, written = TimeSeries(SIGNALS, capacity), TimeSeries(SIGNALS, capacity)
    rows = np.arange(capacity * len(SIGNALS), dtype=float).reshape(capacity, len(SIGNALS))
    for row in rows:
        appended.append(row)
    done = 0
    for n in (1, 999, 1 << 14, 100):
        block = written.reserve(n)
        block[:] = rows[done:done + len(block)]
        written.commit(len(block))
        done += len(block)
    assert done == capacity and written.rows == capacity  # the last reserve was cut at the capacity
    assert np.array_equal(written.data, appended.data)
    assert len(written.reserve(5)) == 0
    with pytest.raises(IndexError, match="1 rows cannot be committed"):
        written.commit(1)


def _path_following_series(n=12001, lag=None, cross=None, vertical=None, speed=2.0):
    """A path-following record: the vehicle on a straight path along x at ``speed`` over ground
    in still water, with the given along-track lag and cross- and vertical-track errors (m)."""
    s = TimeSeries(SIGNALS, n)
    index = {sig.name: i for i, sig in enumerate(SIGNALS)}
    t = np.arange(n) * H
    rows = np.zeros((n, len(SIGNALS)))
    rows[:, index["time"]] = t
    rows[:, index["ref_dot.x"]] = speed
    rows[:, index["eta_dot.x"]] = speed
    rows[:, index["path.x"]] = 1.5 * t  # the Reference's time-parametrised point: not the path point here
    rows[:, index["track.lag"]] = 0.0 if lag is None else lag
    rows[:, index["track.cross"]] = 0.0 if cross is None else cross
    rows[:, index["track.vertical"]] = 0.0 if vertical is None else vertical
    rows[:, index["eta.x"]] = speed * t
    for row in rows:
        s.append(row)
    return s


def test_path_following_is_judged_by_the_cross_and_vertical_track_distances_and_the_lag_is_reported_apart():
    from auv_cosim.report.metrics import format_table, settled_by
    n = 12001
    t = np.arange(n) * H
    lag = 0.1 * t                      # 12 m behind the speed law's point at the end
    cross = np.where(t < 30.0, 4.0, -1.5)
    s = _path_following_series(n, lag=lag, cross=cross, vertical=np.full(n, 0.8))
    judged = summarize(s, 40.0, path_following=True)
    assert judged["mode"] == "path" and judged["judged_dofs"] == ["y", "z", "theta", "psi"]
    assert judged["within_limits"] is True and judged["within_limits_per_dof"]["x"] is False
    wm = judged["window_metrics"]
    assert wm["x"]["max_abs"] == pytest.approx(12.0) and wm["y"]["max_abs"] == pytest.approx(1.5)
    assert wm["y"]["final"] == pytest.approx(1.5) and wm["z"]["final"] == pytest.approx(-0.8)  # desired - actual
    assert settled_by(judged) == pytest.approx(30.0)  # the lag never settles and does not count
    pf = judged["path_following"]
    assert pf["along_track_lag"]["max_abs"] == pytest.approx(12.0)
    assert pf["ground_speed_along_path"]["mean"] == pytest.approx(2.0) and pf["water_speed"]["min"] == pytest.approx(2.0)
    assert judged["total_sae"] == pytest.approx(sum(judged["metrics"][d]["sae"] for d in ("y", "z", "theta", "psi")))
    assert "| lag 12.000 | 1.500 | 0.800 |" in format_table({"MBC": judged})
    # the same record judged as trajectory tracking: x against the Reference's point, out by far
    tracked = summarize(s, 40.0)
    assert tracked["mode"] == "trajectory" and tracked["within_limits"] is False and "path_following" not in tracked
    assert summarize(_path_following_series(n, cross=np.full(n, 2.5)), 40.0, path_following=True)["within_limits"] \
        is False
