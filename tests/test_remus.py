"""REMUS 100 (Prestero 2001): the parameter set, the general model's product terms and
propeller torque, and open-loop checks against Prestero's published figures.

Figures from the thesis (T. Prestero, "Verification of a six-degree of freedom simulation
model for the REMUS autonomous underwater vehicle", MIT/WHOI MSc thesis, 2001):
- propeller thrust X_prop = 3.86 N and torque K_prop = -0.543 N m at 1500 rpm, the
  vehicle's nominal 1.5 m/s, with axial drag X_uu = -1.62 kg/m;
- his linearised steering model (sway and yaw about a straight run at speed U):
  [[m - Y_vdot, -Y_rdot], [-N_vdot, I_zz - N_rdot]] [v_dot, r_dot] =
  [[Y_uv U, (Y_ur - m) U], [N_uv U, N_ur U]] [v, r] + [Y_uudr, N_uudr] U^2 delta_r.
"""
import json
import math

import numpy as np
import pytest
from scipy.optimize import fsolve

from auv_cosim.models import plant
from auv_cosim.models.control import CommandMapping, force_to_command
from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.errors import ParameterError
from auv_cosim.models.kinematics import J_inv
from auv_cosim.models.parameters import load_vehicle, parse_vehicle
from auv_cosim.models.roll import eigenvalue_locus
from auv_cosim.cli import main

#: Prestero 2001: thrust at 1500 rpm (N), the propeller torque there (N m), axial drag (kg/m).
X_PROP, K_PROP, X_UU = 3.86, -0.543, -1.62
#: Prestero 2001: nominal speed of the vehicle at 1500 rpm (m/s).
U_NOMINAL = 1.5


@pytest.fixture(scope="module")
def remus():
    return load_vehicle("remus100")


@pytest.fixture(scope="module")
def trimmed(remus):
    """Neutrally buoyant and without propeller torque: a straight level run is an equilibrium."""
    return VehicleModel.from_parameters(remus.with_buoyancy_excess(0.0).replace(thrust_roll_arm=0.0))


def _simulate(model, cmd, t_end, nu0=(U_NOMINAL, 0, 0, 0, 0, 0), h=0.01):
    x = plant.initial_state(np.zeros(6), np.array(nu0, float), np.array(cmd, float))
    for _ in range(int(round(t_end / h))):
        x = plant.step(model, x, np.array(cmd, float), h)
    return x


def test_the_set_loads_with_prestero_values(remus):
    assert remus.m == 30.51 and remus.W == pytest.approx(299.3, abs=0.1)
    assert remus.B == pytest.approx(306.0, abs=0.01)
    assert remus.quadratic["X_u|u|"] == X_UU
    assert remus.products["M_uw"] == 24.0 and remus.products["N_uv"] == -24.0
    assert remus.thrust_roll_arm * X_PROP == pytest.approx(K_PROP, abs=1e-3)
    assert remus.actuators.surface_max == pytest.approx(math.radians(13.6))
    assert remus.added_mass_coriolis is False
    assert all(remus.sources[k] for k in remus.sources)


def test_a_dimensional_coefficient_in_the_wrong_unit_is_refused():
    doc = {"vehicle": {"name": "x"},
           "environment": {"rho": {"value": 1000.0, "unit": "kg/m3"}, "g": {"value": 9.81, "unit": "m/s2"}},
           "rigid_body": {k: {"value": v, "unit": u} for k, v, u in (
               ("m", 30.0, "kg"), ("L", 1.3, "m"), ("r_G", [0, 0, 0], "m"), ("r_B", [0, 0, 0], "m"),
               ("Ix", 0.2, "kg.m2"), ("Iy", 3.0, "kg.m2"), ("Iz", 3.0, "kg.m2"),
               ("buoyancy_excess_mass", 0.0, "kg"))},
           "hydrodynamics": {"system": "dimensional", "products": {"Y_uv": {"value": -28.6, "unit": "kg"}}}}
    with pytest.raises(ParameterError, match=r"products\.Y_uv: unit 'kg' is not a unit of kg/m"):
        parse_vehicle(doc, origin="x.toml")
    doc["hydrodynamics"]["products"]["Y_uv"]["unit"] = "kg/m"
    assert parse_vehicle(doc, origin="x.toml").products["Y_uv"] == -28.6


def test_matrix_form_equals_the_plant_kernel_with_products(remus, rng):
    model = VehicleModel.from_parameters(remus)
    for _ in range(20):
        eta = np.concatenate((rng.normal(size=3), rng.uniform(-0.6, 0.6, size=3)))
        nu = rng.normal(size=6) * [1.5, 0.3, 0.3, 0.5, 0.3, 0.3]
        tau = rng.normal(size=6) * [5, 5, 5, 1, 2, 2]
        lhs = model.M @ model.acceleration(eta, nu, tau)
        rhs = tau - model.coriolis_matrix(nu) @ nu - model.damping_matrix(nu) @ nu - model.restoring_force(eta)
        np.testing.assert_allclose(lhs, rhs, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(model.damping_matrix(nu) @ nu, model.damping_force(nu), rtol=1e-12, atol=1e-12)


def test_product_term_enters_the_force_as_coefficient_times_both_velocities(remus):
    model = VehicleModel.from_parameters(remus.replace(quadratic={}, products={"N_uv": -24.0}))
    nu = np.array([1.5, 0.2, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(-model.damping_force(nu), [0, 0, 0, 0, 0, -24.0 * 1.5 * 0.2], atol=1e-14)


def test_thrust_acts_along_the_thrust_axis_and_the_mapping_uses_it(remus, rng):
    model = VehicleModel.from_parameters(remus)
    tau = model.control_force(1.5, np.array([X_PROP, 0.0, 0.0]))
    np.testing.assert_allclose(tau, [X_PROP, 0, 0, K_PROP, 0, 0], atol=1e-3)
    assert model.control_force_floats(1.5, X_PROP, 0.0, 0.0) == pytest.approx(tau.tolist(), abs=1e-15)
    assert model.control_jacobian(1.5, np.zeros(3))[3, 0] == remus.thrust_roll_arm
    for _ in range(5):
        eta = np.concatenate((rng.normal(size=3), rng.uniform(-0.5, 0.5, size=3)))
        P = J_inv(eta).T[[0, 3, 5]]  # the roll row sees the propeller torque
        target = rng.normal(size=3) * [3, 0.3, 1]
        f, _, _ = force_to_command(model, P, target, 1.5, CommandMapping())
        np.testing.assert_allclose(P @ model.control_force(1.5, f), target, rtol=1e-9, atol=1e-9)


def test_steady_speed_at_1500_rpm_thrust_is_prestero_s_nominal_speed(remus):
    # CG on the CB for this check: with z_G the surge acceleration (m z_G in M) excites the
    # pitch plane, which Prestero's coefficients make oscillatory-unstable at this speed
    surge_only = VehicleModel.from_parameters(
        remus.with_buoyancy_excess(0.0).replace(thrust_roll_arm=0.0, r_G=(0.0, 0.0, 0.0)))
    x = _simulate(surge_only, [X_PROP, 0.0, 0.0], 80.0, nu0=(0, 0, 0, 0, 0, 0))
    u = x[6]
    assert u == pytest.approx(math.sqrt(X_PROP / -X_UU), rel=1e-4)  # 1.544 m/s
    assert u == pytest.approx(U_NOMINAL, rel=0.05)
    assert np.all(np.abs(x[7:12]) < 1e-9)


def test_propeller_torque_heels_the_vehicle_against_its_metacentric_moment(remus):
    x = _simulate(VehicleModel.from_parameters(remus.with_buoyancy_excess(0.0)), [X_PROP, 0.0, 0.0], 20.0)
    # K_prop = z_G W sin(phi): -0.543 N m against 5.87 N m/rad, about -5.3 deg (before yaw diverges)
    assert math.degrees(x[3]) == pytest.approx(math.degrees(math.asin(K_PROP / (remus.r_G[2] * remus.W))), abs=1.0)


def test_linearised_steering_equals_prestero_s_and_is_open_loop_unstable(remus, trimmed):
    U = math.sqrt(X_PROP / -X_UU)
    nu0 = np.array([U, 0, 0, 0, 0, 0.0])
    tau0 = np.array([X_PROP, 0, 0, 0, 0, 0])
    A = np.zeros((6, 6))
    for j in range(6):
        d = np.zeros(6)
        d[j] = 1e-6
        A[:, j] = (trimmed.acceleration(np.zeros(6), nu0 + d, tau0)
                   - trimmed.acceleration(np.zeros(6), nu0 - d, tau0)) / 2e-6
    block = np.ix_([1, 5], [1, 5])
    forces = trimmed.M @ A  # the linearised forces: sway and yaw rows, v and r columns
    p, a = remus, remus.added_mass
    M = np.array([[p.m - a["Y_vdot"], -a["Y_rdot"]], [-a["Y_rdot"], p.I_g[2][2] - a["N_rdot"]]])
    D = U * np.array([[p.products["Y_uv"], p.products["Y_ur"] - p.m], [p.products["N_uv"], p.products["N_ur"]]])
    np.testing.assert_allclose(trimmed.M[block], M, rtol=1e-12)
    np.testing.assert_allclose(forces[block], D, rtol=1e-4)
    ours = np.sort(np.linalg.eigvals(np.linalg.solve(trimmed.M[block], forces[block])).real)
    prestero = np.sort(np.linalg.eigvals(np.linalg.solve(M, D)).real)
    np.testing.assert_allclose(ours, prestero, rtol=1e-4)  # central differences of v|v| are off by ~131 h
    # the Munk moment outweighs the fins: one real eigenvalue near +1.0 1/s at 1.54 m/s
    assert prestero[0] < 0 < prestero[1]
    assert prestero[1] == pytest.approx(1.0, abs=0.05)


def _planar_turn(p, delta_r, guess):
    """Steady turn (u, v, r) of Prestero's horizontal-plane equations at thrust X_PROP."""
    q, c = p.quadratic, p.products
    dr = p.control["Y_dr"], p.control["N_dr"]

    def residual(s):
        u, v, r = s
        X = X_UU * u * abs(u) + c["X_vr"] * v * r + c["X_rr"] * r * r + X_PROP + p.m * v * r
        Y = (q["Y_v|v|"] * v * abs(v) + q["Y_r|r|"] * r * abs(r) + c["Y_uv"] * u * v + c["Y_ur"] * u * r
             + dr[0] * u * abs(u) * delta_r - p.m * u * r)
        N = (q["N_v|v|"] * v * abs(v) + q["N_r|r|"] * r * abs(r) + c["N_uv"] * u * v + c["N_ur"] * u * r
             + dr[1] * u * abs(u) * delta_r)
        return [X, Y, N]
    return fsolve(residual, guess, full_output=False, xtol=1e-12)


@pytest.mark.parametrize("rudder_deg", [5.0, 13.6])
def test_rudder_step_settles_into_the_steady_turn_of_prestero_s_equations(remus, trimmed, rudder_deg):
    delta = math.radians(rudder_deg)
    x = _simulate(trimmed, [X_PROP, 0.0, delta], 90.0)
    u, v, r = x[6], x[7], x[11]
    expected = _planar_turn(remus, delta, [u, v, r])
    # the 6-DOF run heels in the turn (CG below CB); the planar balance ignores that
    np.testing.assert_allclose([u, r], [expected[0], expected[2]], rtol=0.05)
    assert r < 0  # positive rudder: N_uudr < 0 turns the nose to port
    diameter = 2.0 * math.hypot(u, v) / abs(r)
    assert 5.0 < diameter < 15.0  # m: 4-11 body lengths


def test_roll_zero_dynamics_of_remus_are_marginally_stable(remus):
    locus = eigenvalue_locus(remus, np.array([0.0, 1.5]))
    omega = math.sqrt(remus.r_G[2] * remus.W / (remus.I_g[0][0] + remus.m * remus.r_G[2] ** 2
                                                 - remus.added_mass["K_pdot"]))
    for item in locus:
        assert item.verdict == "marginally stable"
        assert sorted(v.imag for v in item.values) == pytest.approx([-omega, omega], rel=1e-9)


def test_roll_cli_for_remus(capsys):
    assert main(["roll", "--vehicle", "remus100", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["vehicle"] == "remus100" and report["stable"] is True
    assert {item["verdict"] for item in report["eigenvalues"]} == {"marginally stable"}
