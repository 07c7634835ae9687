"""Scenario files: the shipped cases and the refusal of bad ones (SPEC 7)."""
import math

import pytest

from orchestrator.scenario import ScenarioError, load_scenario, parse_scenario, scenario_names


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


def test_fig13_says_clearly_that_its_vehicle_is_missing():
    with pytest.raises(ScenarioError, match="remus100.*not shipped yet"):
        load_scenario("fig13")


def test_servo_rate_override_is_converted_from_degrees():
    params = load_scenario("servo_rate").system().component("vehicle").parameters
    assert params["actuators.surface_rate_max"] == pytest.approx(math.radians(25))


def test_swapping_the_controller_changes_only_the_controller_component():
    a = load_scenario("fig11").system()
    b = load_scenario("fig11").with_controller("pid").system()
    changed = [x.name for x, y in zip(a.components, b.components) if x != y]
    assert changed == ["controller"]


@pytest.mark.parametrize("doc, message", [
    ({"scenario": {"duration": -5.0}}, r"scenario.duration = -5.0: must be positive"),
    ({"scenario": {"duration": "long"}}, r"scenario.duration = 'long': must be a number"),
    ({"scenario": {"duration": 1.005}}, r"whole number of 0.01 s steps"),
    ({"scenario": {"controller": "lqr"}}, r"scenario.controller = 'lqr': unknown controller"),
    ({"scenario": {"trajectory": "circle"}}, r"scenario.trajectory = 'circle': unknown"),
    ({"scenario": {"vehicle": "submarine"}}, r"scenario.vehicle = 'submarine'"),
    ({"scenario": {"seed": -1}}, r"scenario.seed = -1"),
    ({"scenario": {"speed": 3}}, r"scenario.speed: unknown key"),
    ({"currents": {}}, r"\[currents\]: unknown section"),
    ({"current": {"V_c": -1.0}}, r"current.V_c = -1.0: must be at least 0"),
    ({"current": {"alpha": 30}}, r"current.alpha: unknown key .*alpha_deg"),
    ({"current": {"V_c": float("nan")}}, r"current.V_c = nan: must be finite"),
    ({"initial": {"theta_deg": 95.0}}, r"initial.theta_deg = 95.0: must stay below 89 deg"),
    ({"guidance": {"enabled": "yes"}}, r"guidance.enabled = 'yes': must be true or false"),
    ({"guidance": {"lookahead": 0}}, r"guidance.lookahead = 0.0: must be positive"),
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
