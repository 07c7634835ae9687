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
    assert "beyond the limits: no controller can hold this flight" in capsys.readouterr().out
    assert main(["trim", "fig11", "--json"]) == 0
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
