"""The flat-fish parameter set and its loader (design §3.1)."""
import dataclasses
import math
import tomllib

import pytest

from auv_cosim.models.errors import ParameterError
from auv_cosim.models.parameters import DATA_DIR, load_vehicle, prime_exponent, vehicle_names


def test_dimensional_roll_values_equal_the_paper(flatfish):
    # paper section 3.2: K_pdot = -645.85 kg m^2, K_p = -2050.3 |U| kg m^2/s
    assert flatfish.added_mass["K_pdot"] == pytest.approx(-645.85, abs=0.005)
    assert flatfish.linear["K_p"] == pytest.approx(-2050.3, abs=0.05)
    assert flatfish.I_g[0][0] == pytest.approx(458.48)


def test_prime_exponents_follow_spec():
    assert prime_exponent("added_mass", "X_udot") == 3
    assert prime_exponent("added_mass", "Y_rdot") == 4
    assert prime_exponent("added_mass", "M_wdot") == 4
    assert prime_exponent("added_mass", "N_rdot") == 5
    assert prime_exponent("linear", "Y_v") == 2
    assert prime_exponent("linear", "Z_q") == 3
    assert prime_exponent("linear", "M_w") == 3
    assert prime_exponent("linear", "K_p") == 4
    assert prime_exponent("quadratic", "Y_v|v|") == 2
    assert prime_exponent("quadratic", "N_v|v|") == 3
    assert prime_exponent("control", "Z_dsds") == 2
    assert prime_exponent("control", "M_ds") == 3


def test_heave_added_mass_is_dimensionalised_with_L_cubed(flatfish):
    assert flatfish.added_mass["Z_wdot"] == pytest.approx(-1.54e-1 * 0.5 * 1000 * 4.5 ** 3)


def test_neutral_buoyancy_by_default_and_paper_buoyancy_as_option(flatfish):
    assert flatfish.B == pytest.approx(flatfish.W)
    assert flatfish.W == pytest.approx(1462 * 9.81)
    assert flatfish.with_buoyancy_excess(5.0).B == pytest.approx(14391.27, abs=0.005)


def test_every_value_in_the_data_file_has_unit_and_source():
    for path in DATA_DIR.glob("*.toml"):
        doc = tomllib.loads(path.read_text())

        def walk(node, where):
            if isinstance(node, dict) and "value" in node:
                assert node.get("unit"), f"{path.name}: {where} has no unit"
                assert node.get("source"), f"{path.name}: {where} has no source"
                return 1
            if isinstance(node, dict):
                return sum(walk(v, f"{where}.{k}") for k, v in node.items())
            return 0

        assert walk(doc, "") > 40


def test_assumed_inertias_say_why(flatfish):
    for key in ("rigid_body.Iy", "rigid_body.Iz"):
        assert flatfish.sources[key].startswith("assumed")
        assert "box" in flatfish.sources[key] or "as Iy" in flatfish.sources[key]


def test_assumed_box_inertias_match_the_paper_Ix_scaling(flatfish):
    m, L, b, h = 1462.0, 4.5, 1.46, 0.73
    scale = 458.48 / (m * (b * b + h * h) / 12)
    assert flatfish.I_g[1][1] == pytest.approx(scale * m * (L * L + h * h) / 12, rel=1e-3)
    assert flatfish.I_g[2][2] == pytest.approx(scale * m * (L * L + b * b) / 12, rel=1e-3)


def test_units_are_converted_to_si(flatfish):
    assert flatfish.r_B == pytest.approx((-0.022, 0.0, -0.015))
    assert flatfish.actuators.surface_max == pytest.approx(math.radians(25))
    assert flatfish.actuators.surface_rate_max == pytest.approx(math.radians(100))


def test_vehicle_names_lists_the_shipped_sets():
    assert "flatfish" in vehicle_names()


def _write(tmp_path, text):
    path = tmp_path / "vehicle.toml"
    path.write_text(text)
    return path


def _flatfish_text():
    return (DATA_DIR / "flatfish.toml").read_text()


def test_unknown_vehicle_name_is_refused_with_its_name():
    with pytest.raises(ParameterError, match="unknown vehicle 'submarine'.*flatfish"):
        load_vehicle("submarine")


def test_missing_parameter_file_is_refused(tmp_path):
    with pytest.raises(ParameterError, match="not found"):
        load_vehicle(tmp_path / "nothing.toml")


def test_malformed_toml_is_refused_with_the_file_name(tmp_path):
    path = _write(tmp_path, "[rigid_body\nm = 3")
    with pytest.raises(ParameterError, match="vehicle.toml.*not valid TOML"):
        load_vehicle(path)


def test_negative_mass_is_refused_naming_the_item(tmp_path):
    path = _write(tmp_path, _flatfish_text().replace("value = 1462.0", "value = -1462.0"))
    with pytest.raises(ParameterError, match=r"m = -1462: must be positive"):
        load_vehicle(path)


def test_missing_entry_is_refused_naming_it(tmp_path):
    text = "\n".join(line for line in _flatfish_text().splitlines() if not line.startswith("Ix ="))
    with pytest.raises(ParameterError, match=r"rigid_body\.Ix: missing"):
        load_vehicle(_write(tmp_path, text))


def test_unknown_unit_is_refused(tmp_path):
    path = _write(tmp_path, _flatfish_text().replace('unit = "kg", source = "paper Table 1" }',
                                                     'unit = "lb", source = "paper Table 1" }', 1))
    with pytest.raises(ParameterError, match=r"rigid_body\.m: unit 'lb' not understood"):
        load_vehicle(path)


def test_wrong_unit_dimension_is_refused(tmp_path):
    path = _write(tmp_path, _flatfish_text().replace(
        'L = { value = 4.5, unit = "m"', 'L = { value = 4.5, unit = "s"'))
    with pytest.raises(ParameterError, match=r"rigid_body\.L: unit 's' is not a unit of m"):
        load_vehicle(path)


def test_unknown_coefficient_name_is_refused(tmp_path):
    path = _write(tmp_path, _flatfish_text().replace("X_u = {", "X_banana = {"))
    with pytest.raises(ParameterError, match="X_banana"):
        load_vehicle(path)


def test_non_numeric_value_is_refused(tmp_path):
    path = _write(tmp_path, _flatfish_text().replace("value = 4.5", 'value = "long"'))
    with pytest.raises(ParameterError, match=r"rigid_body\.L: value 'long' must be a number"):
        load_vehicle(path)


def test_scaled_copy_changes_only_the_named_groups(flatfish):
    s = flatfish.scaled(added_mass=1.2, damping=0.8)
    assert s.added_mass["Z_wdot"] == pytest.approx(1.2 * flatfish.added_mass["Z_wdot"])
    assert s.linear["M_q"] == pytest.approx(0.8 * flatfish.linear["M_q"])
    assert s.quadratic["Y_v|v|"] == pytest.approx(0.8 * flatfish.quadratic["Y_v|v|"])
    assert s.control == flatfish.control
    assert s.m == flatfish.m
    with pytest.raises(ParameterError, match="added_mass"):
        flatfish.scaled(added_mass=-1.0)


def test_parameters_are_immutable(flatfish):
    with pytest.raises(dataclasses.FrozenInstanceError):
        flatfish.m = 3.0
    with pytest.raises(TypeError):
        flatfish.linear["X_u"] = 0.0
