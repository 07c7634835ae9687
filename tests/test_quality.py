"""Control quality and the verdict clean: the limit-cycle detector on signals of known shape,
the actuator metrics, the errors against the path and the crab angles, and real runs of the
closed loop in which the verdicts differ (the paper's MBC gains in a limit cycle, PID clean)."""
import math

import numpy as np
import pytest

from auv_cosim.engine.timeseries import Signal, TimeSeries
from auv_cosim.report import quality
from auv_cosim.report.metrics import summarize
from auv_cosim.report.quality import (clean_verdict, format_quality_table, path_errors, sustained_oscillation,
                                         turning_points)

H = 0.01
LIMITS = {"thrust": 1000.0, "stern": math.radians(25.0), "rudder": math.radians(25.0)}


def _t(seconds):
    return np.arange(0.0, seconds + H / 2, H)


def test_turning_points_alternate_and_ignore_moves_under_the_hysteresis():
    t = _t(20.0)
    x = np.sin(2 * np.pi * t / 4.0) + 0.1 * np.sin(2 * np.pi * t / 0.3)  # period 4 s, ripple under 0.25
    tp = turning_points(x, 0.25)
    assert len(tp) == 10                                      # 5 maxima, 5 minima
    assert np.all(np.diff(np.sign(np.diff(x[tp]))) != 0)      # alternately up and down
    assert np.allclose(np.sort(np.abs(x[tp])), 1.0, atol=0.11)
    assert turning_points(0.12 * np.sin(t), 0.25).size == 0                  # 0.24 from peak to peak


def test_a_bang_bang_fin_is_a_sustained_oscillation():
    t = _t(60.0)
    stern = LIMITS["stern"] * np.sign(np.sin(2 * np.pi * t / 6.0))
    osc = sustained_oscillation(t, stern, LIMITS["stern"])
    assert osc["sustained"] and osc["swings"] >= 18
    assert osc["amplitude"] == pytest.approx(LIMITS["stern"]) and osc["period_s"] == pytest.approx(6.0, abs=0.02)


@pytest.mark.parametrize("what, signal", [
    ("noise of +/-5 deg", lambda t: math.radians(5.0) * np.random.default_rng(1).uniform(-1, 1, t.size)),
    ("one manoeuvre", lambda t: math.radians(25.0) * np.exp(-((t - 30.0) / 3.0) ** 2)),
    ("two swings", lambda t: math.radians(20.0) * np.sin(2 * np.pi * t / 8.0) * (t < 8.0)),
    ("a slow sway (swings of 15 s)", lambda t: math.radians(20.0) * np.sin(2 * np.pi * t / 30.0)),
    ("a small fast oscillation (+/-5 deg)", lambda t: math.radians(5.0) * np.sin(2 * np.pi * t / 2.0)),
])
def test_what_is_not_a_limit_cycle(what, signal):
    t = _t(60.0)
    assert not sustained_oscillation(t, signal(t), LIMITS["stern"])["sustained"], what


def test_three_periods_of_half_the_limit_are_the_threshold():
    t = _t(60.0)
    # three periods of a sine from zero have six turning points, five swings; four have seven swings
    for amplitude, periods, sustained in ((0.26, 4.0, True), (0.24, 10.0, False), (0.3, 3.0, False)):
        x = amplitude * np.sin(2 * np.pi * t / 5.0) * (t < periods * 5.0)
        assert sustained_oscillation(t, x, 1.0)["sustained"] is sustained, (amplitude, periods)


def _series(n, **columns):
    names = ["time", "eta.x", "eta.y", "eta.z", "eta.phi", "eta.theta", "eta.psi", "eta_dot.x", "eta_dot.y",
             "eta_dot.z", "path_ref.theta", "path_ref.psi", "cmd.thrust", "cmd.stern", "cmd.rudder", "act.thrust",
             "act.stern", "act.rudder", "nu.u", "current.u", "current.v", "current.w"]
    s = TimeSeries([Signal(name, "") for name in names], n)
    data = np.zeros((n, len(names)))
    data[:, 0] = np.arange(n) * H
    for name, value in columns.items():
        data[:, names.index(name.replace("__", "."))] = value
    for row in data:
        s.append(row)
    return s


def test_actuator_metrics_count_the_limit_the_travel_and_the_peak():
    n = 1001
    stern = np.where(np.arange(n) < 100, LIMITS["stern"], 0.0)           # 100 of 1001 steps at the limit
    rudder = np.radians(10.0) * np.sin(np.arange(n) * H * 2 * np.pi)       # 10 periods of +/-10 deg
    s = _series(n, cmd__stern=stern, act__stern=0.995 * stern, cmd__rudder=rudder, act__rudder=rudder)
    a = quality.actuator_quality(s, np.ones(n, dtype=bool), LIMITS)
    assert a["stern"]["command_at_limit_percent"] == pytest.approx(100 * 100 / n)
    assert a["stern"]["actual_at_limit_percent"] == pytest.approx(100 * 100 / n)
    assert a["stern"]["total_variation"] == pytest.approx(LIMITS["stern"])
    assert a["rudder"]["total_variation"] == pytest.approx(40 * math.radians(10.0), rel=1e-3)
    assert a["rudder"]["peak"] == pytest.approx(math.radians(10.0), rel=1e-4) and a["rudder"]["command_at_limit_percent"] == 0
    assert a["thrust"] == {"limit": 1000.0, "command_at_limit_percent": 0.0, "actual_at_limit_percent": 0.0,
                           "total_variation": 0.0, "peak": 0.0, "rms": 0.0, "water_speed_at_limit": None}


def test_errors_against_the_path_and_the_crab_angles():
    # heading 20 deg into a beam current, ground course along the path (x), climbing at 5 deg
    n = 11
    speed, climb = 1.5, math.radians(5.0)
    s = _series(n, eta__psi=math.radians(-20.0), eta__theta=math.radians(7.0), path_ref__theta=climb,
                eta_dot__x=speed * math.cos(climb), eta_dot__z=-speed * math.sin(climb))
    e = path_errors(s)
    assert np.allclose(np.degrees(e["psi_path"]), 20.0) and np.allclose(e["course"], 0.0, atol=1e-12)
    assert np.allclose(np.degrees(e["crab_heading"]), -20.0) and np.allclose(np.degrees(e["crab_pitch"]), 2.0)
    assert np.allclose(e["flight_path"], 0.0, atol=1e-12) and np.allclose(np.degrees(e["theta_path"]), -2.0)


def test_the_water_relative_speed_and_where_a_fin_sits_at_its_limit():
    # a 1 m/s current along +x (earth); the vehicle heads along x at 1.5 m/s over ground, then turns
    # to fly with its nose down 30 deg into a 0.5 m/s downward current
    n = 200
    u = np.full(n, 1.5)
    theta = np.where(np.arange(n) < 100, 0.0, math.radians(-30.0))
    current_w = np.where(np.arange(n) < 100, 0.0, 0.5)
    stern = np.where(np.arange(n) < 100, 0.0, LIMITS["stern"])  # at its limit in the second half only
    s = _series(n, nu__u=u, eta__theta=theta, current__u=1.0, current__w=current_w, cmd__stern=stern,
                act__stern=stern)
    u_r = quality.water_speed(s)
    expected_late = 1.5 - (math.cos(math.radians(-30.0)) * 1.0 - math.sin(math.radians(-30.0)) * 0.5)
    assert u_r[:100] == pytest.approx(0.5) and u_r[100:] == pytest.approx(expected_late)
    a = quality.actuator_quality(s, np.ones(n, dtype=bool), LIMITS)
    assert a["stern"]["water_speed_at_limit"] == pytest.approx(expected_late)
    assert a["rudder"]["water_speed_at_limit"] is None


def test_clean_needs_every_criterion_and_says_which_failed():
    good = {"failure": None, "diverged": False, "within_limits": True, "within_limits_per_dof": {},
            "control_quality": {"roll": {"max_abs": math.radians(3.0), "limit": quality.ROLL_LIMIT, "within": True},
                                "actuators": {c: {"command_at_limit_percent": 1.0} for c in LIMITS},
                                "oscillation": {"cmd.stern": {"sustained": False}}}}
    assert clean_verdict(good) == (True, [])
    bad = {**good, "within_limits": False, "within_limits_per_dof": {"y": False, "z": True},
           "control_quality": {**good["control_quality"],
                               "roll": {"max_abs": math.radians(12.0), "limit": quality.ROLL_LIMIT, "within": False},
                               "actuators": {**good["control_quality"]["actuators"],
                                             "stern": {"command_at_limit_percent": 40.8,
                                                       "water_speed_at_limit": 0.42}},
                               "water_speed": {"median": 1.31, "min": 0.2},
                               "oscillation": {"cmd.stern": {"sustained": True, "amplitude": math.radians(25.0),
                                                             "period_s": 6.3, "from_s": 117.0, "to_s": 181.0}}}}
    clean, reasons = clean_verdict(bad)
    assert not clean and reasons == ["beyond Table 2 (y)", "roll 12.0 deg beyond 10 deg",
                                     "stern at its limit 40.8 % of the window (through the water at 0.42 m/s "
                                     "there, 1.31 m/s over the window)",
                                     "stern oscillates (+/-25 deg, period 6.3 s, 117-181 s)"]
    assert clean_verdict({**good, "control_quality": None}) == (False, ["no control-quality metrics"])


def _loop(name, controller, **gains):
    from auv_cosim.engine import inprocess
    from auv_cosim.engine.runner import inprocess_setup
    from auv_cosim.inputs.scenario import load_scenario
    from auv_cosim.report.results import actuator_limits
    scenario = load_scenario(name).with_controller(controller).with_parameters(gains)
    series = inprocess.run(inprocess_setup(scenario)).series
    return summarize(series, scenario.evaluate_from, actuator_limits(scenario.system()))


def test_the_papers_mbc_gains_limit_cycle_where_pid_is_clean():
    """table2_guided with the MBC's paper gains (K_P 20, K_D 2 in pitch: unstable with the 0.2 s
    fin lag, held only by saturation) is within Table 2 but not clean; PID is clean."""
    paper = {"K_P.x": 16.0, "K_P.theta": 20.0, "K_P.psi": 20.0, "K_D.x": 4.0, "K_D.theta": 2.0, "K_D.psi": 10.0}
    mbc = _loop("table2_guided", "mbc", **paper)
    assert mbc["within_limits"] and not mbc["clean"]
    osc = mbc["control_quality"]["oscillation"]["cmd.stern"]
    assert osc["sustained"] and osc["amplitude"] > math.radians(20.0) and 4.0 < osc["period_s"] < 10.0
    assert mbc["control_quality"]["actuators"]["stern"]["command_at_limit_percent"] > 20.0
    pid = _loop("table2_guided", "pid")
    assert pid["within_limits"] and pid["clean"], pid["clean_reasons"]
    assert pid["control_quality"]["actuators"]["stern"]["total_variation"] < \
        0.3 * mbc["control_quality"]["actuators"]["stern"]["total_variation"]
    crab = pid["control_quality"]["against_path"]["crab_heading"]["mean"]
    assert math.degrees(crab) == pytest.approx(-19.0, abs=1.0)   # asin(0.5144 / 1.5): into the beam current
    rows = {line.split(" | ")[0]: line.split(" | ") for line in format_quality_table({"MBC": mbc, "PID": pid}).splitlines()}
    assert "stern" in rows["| MBC"][3].split(", ") and "theta" in rows["| MBC"][3] and rows["| PID"][3] == "none"


def test_the_notes_name_why_a_run_is_not_clean_and_group_the_seeds_reasons():
    from auv_cosim.report.quality import verdict_notes
    summary = {"clean": False, "clean_reasons": ["stern at its limit 7.3 % of the window"]}
    per_seed = [{"seed": k, "clean": k > 3,
                 "clean_reasons": [] if k > 3 else [f"stern at its limit {6 + k / 10:.1f} % of the window (at 0.9 m/s)",
                                                    "thrust oscillates (+/-4.5 N, period 1.0 s, 80-99 s)"]
                 + (["beyond Table 2 (y)"] if k == 2 else [])} for k in range(1, 11)]
    notes = verdict_notes("fig11_guided MBC", summary, {"runs": 10, "per_seed": per_seed})
    assert notes == ["- fig11_guided MBC: not clean: stern at its limit 7.3 % of the window",
                     "- fig11_guided MBC, 10 seeds: 3 not clean (seed 1, 2, 3): stern at its limit (3 seeds, 6.1 to "
                     "6.3 %); thrust oscillates (3 seeds, 4.5 N); beyond Table 2 (y) (1 seed)"]
    assert verdict_notes("x", {"clean": True}, {"runs": 2, "per_seed": per_seed[5:7]}) == []
