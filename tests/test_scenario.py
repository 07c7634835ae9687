"""Scenario files: the shipped cases and the refusal of bad ones (design §7)."""
import math

import pytest

from auv_cosim.inputs.scenario import ScenarioError, load_scenario, parse_scenario, scenario_names


def test_the_paper_cases_are_shipped():
    assert {"fig4", "fig6", "fig8", "fig10", "fig11", "fig13", "table2", "servo_rate"} <= set(scenario_names())


def test_fig10_starts_with_the_paper_initial_errors():
    s = load_scenario("fig10")
    pose = s.initial_pose()  # eta(0) = eta_d(0) - error: behind, to port, above the path
    assert pose[:3] == pytest.approx((-1.2, -1.0, -0.8))
    assert [math.degrees(a) for a in pose[3:]] == pytest.approx([-20.0, -12.0, -16.0])
    vehicle = s.system().component("vehicle").parameters
    assert vehicle["eta0.theta"] == pytest.approx(math.radians(-12.0))


def test_fig11_has_the_paper_current_and_disturbances():
    current = load_scenario("fig11").system().component("current").parameters
    assert current["V_c"] == 1.0
    assert current["alpha"] == pytest.approx(math.radians(30)) and current["beta"] == pytest.approx(math.radians(30))
    assert current["force_amplitude"] == 50.0 and current["moment_amplitude"] == 50.0


def test_table2_current_is_one_knot_horizontal():
    current = load_scenario("table2").current
    assert current["V_c"] == pytest.approx(0.5144) and current["alpha"] == 0.0


def test_fig13_runs_remus100_with_its_own_actuators_buoyancy_and_model():
    scenario = load_scenario("fig13")
    system = scenario.system()
    vehicle = system.component("vehicle").parameters
    controller = system.component("controller").parameters
    assert vehicle["vehicle"] == controller["model.vehicle"] == "remus100"
    assert vehicle["actuators.surface_max"] == pytest.approx(math.radians(13.6))
    assert controller["limits.surface_max"] == pytest.approx(math.radians(13.6))
    assert vehicle["actuators.thrust_max"] == controller["limits.thrust_max"] == 10.0
    assert vehicle["buoyancy_excess_mass"] == pytest.approx(306.0 / 9.81 - 30.51, abs=2e-3)
    assert vehicle["added_mass_coriolis"] is False and controller["model.added_mass_coriolis"] is False
    assert scenario.current["V_c"] == 0.8 and scenario.current["force_amplitude"] == 5.0


def test_the_default_vehicle_adds_no_parameter_set_values():
    vehicle = load_scenario("fig4").system().component("vehicle").parameters
    assert not any(k.startswith("actuators.") or k in ("buoyancy_excess_mass", "added_mass_coriolis")
                   for k in vehicle)


def test_scenario_overrides_win_over_the_parameter_set_values(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[scenario]\nname = "s"\nvehicle = "remus100"\n'
                    '[vehicle_parameters]\nbuoyancy_excess_mass = 0.0\n"actuators.surface_max" = 0.2\n')
    vehicle = load_scenario(path).system().component("vehicle").parameters
    assert vehicle["buoyancy_excess_mass"] == 0.0 and vehicle["actuators.surface_max"] == 0.2


def test_an_unknown_vehicle_is_refused_naming_the_known_ones(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[scenario]\nname = "s"\nvehicle = "jubilee"\n')
    with pytest.raises(ScenarioError, match="'jubilee'.*known: flatfish, remus100"):
        load_scenario(path)


def test_servo_rate_override_is_converted_from_degrees():
    params = load_scenario("servo_rate").system().component("vehicle").parameters
    assert params["actuators.surface_rate_max"] == pytest.approx(math.radians(25))


def test_swapping_the_controller_changes_only_the_controller_component():
    a = load_scenario("fig11").system()
    b = load_scenario("fig11").with_controller("pid").system()
    changed = [x.name for x, y in zip(a.components, b.components) if x != y]
    assert changed == ["controller"]


@pytest.mark.parametrize("doc, message", [
    ({"scenario": {"duration": -5.0}}, r"scenario.duration = -5: must be positive"),
    ({"scenario": {"duration": "long"}}, r"scenario.duration = 'long': must be a number"),
    ({"scenario": {"duration": 1.005}}, r"whole number of 0.01 s steps"),
    ({"scenario": {"controller": "lqr"}}, r"scenario.controller = 'lqr': unknown controller"),
    ({"scenario": {"trajectory": "circle"}}, r"scenario.trajectory = 'circle': unknown"),
    ({"scenario": {"vehicle": "submarine"}}, r"scenario.vehicle = 'submarine'"),
    ({"scenario": {"seed": -1}}, r"scenario.seed = -1"),
    ({"scenario": {"speed": 3}}, r"scenario.speed: unknown key"),
    ({"currents": {}}, r"\[currents\]: unknown section"),
    ({"current": {"V_c": -1.0}}, r"current.V_c = -1: must be at least 0"),
    ({"current": {"alpha": 30}}, r"current.alpha: unknown key .*alpha_deg"),
    ({"current": {"V_c": float("nan")}}, r"current.V_c = nan: must be finite"),
    ({"initial": {"theta_deg": 95.0}}, r"initial.theta_deg = 95: must stay below 89 deg"),
    ({"guidance": {"enabled": True}}, r"guidance.enabled: unknown key"),
    ({"guidance": {"law": "pure"}}, r"guidance.law = 'pure': unknown \(known: none, los, ilos, alos\)"),
    ({"guidance": {"lookahead": 0}}, r"guidance.lookahead = 0: must be positive"),
    ({"guidance": {"lateral": {"sigma": -1}}}, r"guidance.lateral.sigma = -1: must be at least 0"),
    ({"guidance": {"vertical": {"speed": 1}}}, r"guidance.vertical.speed: unknown key"),
    ({"guidance": {"rate_max_deg": 0}}, r"guidance.rate_max_deg = 0: must be positive"),
    ({"guidance": {"mode": "carrot"}}, r"guidance.mode = 'carrot': unknown \(known: trajectory, path\)"),
    ({"guidance": {"speed": 2.0}}, r"guidance.speed: only path following has a speed law of its own"),
    ({"guidance": {"mode": "path", "speed": 0}}, r"guidance.speed = 0: must be positive"),
    ({"guidance": {"mode": "path", "speed": 30}}, r"guidance.speed = 30: must be at most 20"),
    ({"guidance": {"mode": "path", "speed_start": -0.5}}, r"guidance.speed_start = -0.5: must be at least 0"),
    ({"guidance": {"mode": "path", "speed_ramp": "long"}}, r"guidance.speed_ramp = 'long': must be a number"),
    ({"initial": {"drift": 1}}, r"initial.drift = 1: must be true or false"),
    ({"scenario": {"current_aware": "yes"}}, r"scenario.current_aware = 'yes': must be true or false"),
    ({"evaluation": {"from_s": -3}}, r"evaluation.from_s = -3: must be at least 0"),
    ({"current": {"ramp_time": -1}}, r"current.ramp_time = -1: must be at least 0"),
    ({"vehicle_parameters": {"actuators.surface_max": {"value": 25, "unit": "grad"}}}, r"unit 'grad' not understood"),
    ({"controller_parameters": {"lqr": {}}}, r"controller_parameters.lqr: unknown key"),
])
def test_bad_scenarios_are_refused_naming_the_key(doc, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(doc, origin="bad.toml")


def test_missing_and_malformed_files_are_refused(tmp_path):
    with pytest.raises(ScenarioError, match="unknown scenario 'fig99'"):
        load_scenario("fig99")
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nothing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario\nname = 1")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)


def test_path_following_follows_the_scenario_s_own_path_at_the_speed_law_s_speed():
    doc = {"scenario": {"name": "p", "trajectory": "complex"},
           "guidance": {"mode": "path", "speed": 1.8, "speed_start": 0.3, "law": "los"}}
    scenario = parse_scenario(doc, origin="p.toml")
    assert scenario.path_following and scenario.path_speed() == 1.8
    params = scenario.system().component("guidance").parameters
    assert params["mode"] == "path" and params["trajectory"] == "complex"
    assert (params["speed"], params["speed_start"]) == (1.8, 0.3) and "speed_ramp" not in params
    tracking = parse_scenario({"scenario": {"name": "t", "trajectory": "depth"}}, origin="t.toml")
    assert not tracking.path_following and tracking.path_speed() == 1.0  # the depth trajectory's cruise speed
    assert dict(tracking.system().component("guidance").parameters) == {"trajectory": "depth"}
