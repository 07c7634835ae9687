"""Steady trim as an authority bound (auv_cosim.models.trim) and its report over a run (auv_cosim.report.authority)."""
import math

import numpy as np
import pytest

from auv_cosim.models.current import current_velocity
from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.parameters import load_vehicle
from auv_cosim.models.trim import steady_forces, steady_trim

PATH_SPEED = np.array([1.5, 0.0, 0.0])  # m/s over ground along the path


@pytest.fixture(scope="module")
def flatfish_model():
    return VehicleModel.from_parameters(load_vehicle("flatfish"))


@pytest.fixture(scope="module")
def remus_model():
    return VehicleModel.from_parameters(load_vehicle("remus100"))


def test_still_water_trim_is_straight_and_level(flatfish_model):
    trim = steady_trim(flatfish_model, PATH_SPEED)
    assert trim.within_limits
    np.testing.assert_allclose(trim.attitude, 0.0, atol=1e-6)
    assert trim.command[0] > 0.0  # thrust balances the drag
    np.testing.assert_allclose(steady_forces(flatfish_model, trim.command, trim.attitude, PATH_SPEED), 0.0,
                               atol=1e-6)


def test_a_beam_current_needs_the_crab_angle(flatfish_model):
    v_c = current_velocity(0.5144, 0.0, math.radians(90.0))
    trim = steady_trim(flatfish_model, PATH_SPEED - v_c)
    assert trim.within_limits
    # the water flows past the vehicle at atan(0.514 / 1.5) = 18.9 deg off the path, and the
    # trimmed vehicle heads into that flow
    assert trim.attitude[2] == pytest.approx(-math.atan2(0.5144, 1.5), abs=math.radians(0.5))


def test_fig11_current_can_be_held_by_the_flat_fish(flatfish_model):
    v_c = current_velocity(1.0, math.radians(30.0), math.radians(30.0))
    trim = steady_trim(flatfish_model, PATH_SPEED - v_c)
    assert trim.within_limits and abs(trim.command[1]) < math.radians(12.0)


def test_fig13_current_cannot_be_held_by_remus_fins(remus_model):
    v_r = PATH_SPEED - current_velocity(0.8, math.radians(30.0), math.radians(30.0))
    within = steady_trim(remus_model, v_r)
    assert not within.within_limits
    needed = steady_trim(remus_model, v_r, surface_bound=math.radians(60.0))
    assert needed.solved and not needed.within_limits
    assert abs(needed.command[1]) > 1.5 * remus_model.params.actuators.surface_max
    neutral = VehicleModel.from_parameters(load_vehicle("remus100").with_buoyancy_excess(0.0))
    assert steady_trim(neutral, v_r).within_limits  # the positive buoyancy is what breaks it


def test_the_authority_report_samples_the_window(flatfish_model):
    from auv_cosim.engine.inprocess import SIGNALS
    from auv_cosim.engine.timeseries import TimeSeries
    from auv_cosim.report.authority import authority_bound
    n = 2001
    s = TimeSeries(SIGNALS, n)
    index = {sig.name: i for i, sig in enumerate(SIGNALS)}
    v_c = current_velocity(0.5144, 0.0, math.radians(90.0))
    for k in range(n):
        row = np.zeros(len(SIGNALS))
        row[index["time"]] = 0.01 * k
        row[index["ref_dot.x"]] = 1.5
        row[index["eta_dot.x"]] = 1.5
        row[[index["current.u"], index["current.v"], index["current.w"]]] = v_c
        s.append(row)
    report = authority_bound(s, flatfish_model, every_s=5.0)
    assert report["samples"] == 5 and report["beyond_limit_percent"] == 0.0
    assert abs(report["rudder_needed"][1]) < math.radians(1.0)


def test_the_trim_command_gives_the_verdict(capsys):
    from auv_cosim.cli import main
    assert main(["trim", "fig13"]) == 0
    text = capsys.readouterr().out
    assert "beyond the limits: no controller can hold this flight" in text
    assert "straight along x: 1.887 to 3.129 m/s" in text and "every tangent of the path" in text
    assert main(["trim", "fig11", "--json", "--no-speed-range"]) == 0
    import json
    report = json.loads(capsys.readouterr().out)
    assert report["within_limits"] is True and report["vehicle"] == "flatfish"
    assert report["attitude"][1] == pytest.approx(math.radians(26.1), abs=math.radians(0.5))


def test_in_the_fig13_current_remus_can_only_fly_nose_down_and_sinking(remus_model):
    from auv_cosim.models.trim import steady_trim_at_pitch
    v_c = current_velocity(0.8, math.radians(30.0), math.radians(30.0))
    level, w_level = steady_trim_at_pitch(remus_model, PATH_SPEED, v_c, 0.0, surface_bound=math.radians(60.0))
    assert level.solved and not level.within_limits and w_level > 0.2  # level: the stern would need ~20 deg
    down, w_down = steady_trim_at_pitch(remus_model, PATH_SPEED, v_c, math.radians(-20.0))
    assert down.within_limits and w_down > 0.5  # nose down 20 deg it can fly, sinking 0.58 m/s
    np.testing.assert_allclose(steady_forces(remus_model, down.command, down.attitude,
                                             np.array([1.5, 0.0, w_down]) - v_c), 0.0, atol=1e-6)


def test_the_main_job_notes_a_trim_only_where_it_says_something():
    from auv_cosim.inputs.scenario import load_scenario
    from auv_cosim.report.authority import scenario_trim, trim_matters, trim_sentence
    still = scenario_trim(load_scenario("fig4"))
    assert not trim_matters(still)  # still water, neutral buoyancy: every trim is zero
    beam = scenario_trim(load_scenario("table2"))
    assert trim_matters(beam) and "within the limits" in trim_sentence(beam)
    yaw = float(trim_sentence(beam).split("yaw ")[1].split(" deg")[0])
    assert yaw == pytest.approx(math.degrees(beam["attitude"][2]), abs=0.05) and abs(yaw) > 10.0  # the crab angle
    remus = scenario_trim(load_scenario("fig13"))
    assert trim_matters(remus) and "beyond the limits" in trim_sentence(remus)
    assert "stern -25.2 deg" in trim_sentence(remus) and "-0.0" not in trim_sentence(still)


def _inprocess_result(name: str, duration: float):
    import dataclasses
    from auv_cosim.engine.inprocess import run
    from auv_cosim.engine.master import MasterResult
    from auv_cosim.engine.runner import inprocess_setup
    from auv_cosim.inputs.scenario import load_scenario
    scenario = dataclasses.replace(load_scenario(name), duration=duration)
    loop = run(inprocess_setup(scenario))
    return scenario, MasterResult(loop.series, loop.steps, loop.steps_done, loop.wall_s, "gauss-seidel", loop.failure)


def test_the_main_job_bounds_the_authority_of_runs_that_leave_the_limits_in_a_current():
    from auv_cosim.report.authority import authority_sentence, run_authority
    scenario, result = _inprocess_result("fig13_guided", 70.0)  # window 60-70 s: the fins cannot hold it
    bound = run_authority(scenario, result)
    assert bound is not None and bound["samples"] == 6 and bound["beyond_limit_percent"] > 0.0
    assert bound["stern_needed"][0] < -bound["surface_limit"]
    assert "beyond the limit at" in authority_sentence(bound) and "of 6 instants" in authority_sentence(bound)
    scenario, result = _inprocess_result("fig4_guided", 70.0)
    assert run_authority(scenario, result) is None  # within the limits: nothing to bound


def test_a_run_that_leaves_the_limits_carries_its_trim_and_the_main_job_reuses_it(tmp_path, monkeypatch):
    from auv_cosim.inputs.scenario import load_scenario
    from auv_cosim.report.authority import run_trim, scenario_trim
    from auv_cosim.report.results import summary_of
    from auv_cosim.studies import reproduce
    scenario, result = _inprocess_result("fig13_guided", 70.0)
    summary = summary_of(scenario, result)
    trim = run_trim(scenario, result, summary)
    assert trim == scenario_trim(scenario) and trim["within_limits"] is False
    assert run_trim(*_inprocess_result("fig4_guided", 70.0)) is None  # within the limits: no trim solved
    # the README's note comes from the run's trim: the client solves nothing again
    monkeypatch.setattr(reproduce, "scenario_trim", lambda s: pytest.fail("the trim was solved again"))
    table = reproduce.Table("t", ("fig13_guided",))
    jobs, bases = reproduce.plan(["fig13_guided"], tmp_path, tmp_path, decimate=10, fmt="png",
                                 load=lambda name: load_scenario(name))
    summaries = {(j.scenario, j.controller): {**summary, "trim": trim} for j in jobs}
    text = reproduce.write_readme(tmp_path, [table], bases, jobs, summaries, "png", [], "").read_text()
    assert "stern -25.2 deg" in text and "no controller can hold this flight" in text


# --------------------------------------------------------------------------- the speed range of a path

FIG13_CURRENT = (0.8, math.radians(30.0), math.radians(30.0))  # V_c (m/s), alpha, beta (rad)


def _direction(theta, psi):
    return np.array([math.cos(theta) * math.cos(psi), math.cos(theta) * math.sin(psi), -math.sin(theta)])


def _boundary_speed(model, direction, v_c, fixed, value, guess):
    """Independent steady-state solve (scipy's fsolve, MINPACK's hybrid method, on steady_forces):
    the ground speed U along ``direction`` at which the steady flight has the command ``fixed``
    (0 thrust, 1 stern) exactly at ``value``; unknowns the other two commands, the attitude and U."""
    from scipy.optimize import fsolve
    free = [k for k in range(3) if k != fixed]

    def equations(z):
        command = np.empty(3)
        command[fixed], command[free] = value, z[0:2]
        return steady_forces(model, command, z[2:5], z[5] * direction - v_c)
    z, info, ok, message = fsolve(equations, guess, full_output=True, xtol=1e-13)
    assert ok == 1, message
    assert np.linalg.norm(equations(z)) < 1e-8
    return z[5]


def test_the_speed_envelope_of_fig13_matches_an_independent_solve_at_its_boundaries(remus_model):
    from auv_cosim.models.trim import ENVELOPE_TOLERANCE, VERDICTS, speed_envelope
    v_c = current_velocity(*FIG13_CURRENT)
    limit = remus_model.params.actuators.surface_max
    thrust = remus_model.params.actuators.thrust_max
    straight = _direction(0.0, 0.0)
    bands = speed_envelope(remus_model, straight, v_c)
    holdable = [b for b in bands if b.holdable]
    assert len(holdable) == 1
    low, high = holdable[0].low, holdable[0].high
    # guesses: the level, heading-into-the-current flight of the paper's speeds
    stern_at_limit = _boundary_speed(remus_model, straight, v_c, 1, -limit, [1.7, 0.0, 0.0, 0.2, -0.3, 1.9])
    thrust_at_limit = _boundary_speed(remus_model, straight, v_c, 0, thrust, [-0.06, 0.0, -0.2, 0.1, -0.2, 3.1])
    assert low == pytest.approx(stern_at_limit, abs=ENVELOPE_TOLERANCE)
    assert high == pytest.approx(thrust_at_limit, abs=ENVELOPE_TOLERANCE)
    assert 1.8 < low < 2.0 and 3.0 < high < 3.2  # 1.39 m/s through the water at the low end
    below = [b for b in bands if b.high < low]
    assert [b.verdict for b in below][-1] == VERDICTS[1] and below[0].verdict == VERDICTS[5]
    assert bands[-1].verdict == VERDICTS[4]
    # the paper's 1.5 m/s: the stern would need -25.2 deg
    needed = next(b for b in bands if b.low <= 1.5 <= b.high)
    assert needed.verdict == VERDICTS[1]
    trim = steady_trim(remus_model, 1.5 * straight - v_c, surface_bound=math.radians(60.0))
    assert math.degrees(trim.command[1]) == pytest.approx(-25.16, abs=0.01)


def test_the_trim_command_reports_the_path_s_holdable_speeds_and_fig13_path_flies_inside_them(capsys):
    import json
    from auv_cosim.cli import main
    from auv_cosim.engine.runner import inprocess_setup
    from auv_cosim.inputs.scenario import load_scenario
    from auv_cosim.report.authority import speed_range_lines
    scenario = load_scenario("fig13_path")
    model = inprocess_setup(scenario).plant
    v_c = current_velocity(*FIG13_CURRENT)
    assert main(["trim", "fig13_path", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["path_speed"] == 2.5 and report["within_limits"] is True  # the flight at the speed law's speed
    speeds = report["speed_range"]
    tangents = {(round(math.degrees(t["theta"]), 1), round(math.degrees(t["psi"]), 1)): t for t in speeds["tangents"]}
    assert set(tangents) == {(8.9, 0.0), (-8.9, 0.0), (0.0, 11.1), (0.0, -11.1)}  # the Fig. 4 path's extremes
    limit = model.params.actuators.surface_max
    # the turn to starboard sets the lowest speed, the turn to port the highest: solved independently
    starboard = tangents[(0.0, 11.1)]
    port = tangents[(0.0, -11.1)]
    low = _boundary_speed(model, _direction(starboard["theta"], starboard["psi"]), v_c, 1, -limit,
                          [1.7, 0.0, 0.0, 0.2, -0.1, 2.0])
    high = _boundary_speed(model, _direction(port["theta"], port["psi"]), v_c, 0, model.params.actuators.thrust_max,
                           [-0.06, 0.0, -0.2, 0.1, -0.4, 3.0])
    [[every_low, every_high]] = speeds["holdable"]
    assert every_low == pytest.approx(low, abs=speeds["tolerance"])
    assert every_high == pytest.approx(high, abs=speeds["tolerance"])
    assert every_low < scenario.path_speed() < every_high
    text = "\n".join(speed_range_lines(speeds))  # what the command prints (test_the_trim_command_gives_the_verdict)
    assert f"every tangent of the path (quasi-steady): {every_low:.3f} to {every_high:.3f} m/s" in text
    assert "stern beyond its limit (needs -60.0 to -13.6 deg)" in text and "thrust beyond its limit" in text
