"""Properties of the 6-DOF model (eq. 1-2, 6-8, 32-33)."""
import math

import numpy as np
import pytest

from auv_cosim.models import plant
from auv_cosim.models.dynamics import VehicleModel, coriolis_force, earth_frame_terms, m2c
from auv_cosim.models.errors import NonFiniteError, ParameterError
from auv_cosim.models.kinematics import J, J_dot, J_inv


def test_mass_matrix_is_symmetric_positive_definite(model):
    for M in (model.M, model.M_RB, model.M_A):
        np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(model.M).min() > 0
    assert np.linalg.eigvalsh(model.M_RB).min() > 0


def test_added_mass_is_mirrored_from_the_given_coupling_terms(model, flatfish):
    assert model.M_A[5, 1] == pytest.approx(-flatfish.added_mass["Y_rdot"])
    assert model.M_A[4, 2] == pytest.approx(-flatfish.added_mass["Z_qdot"])


def test_asymmetric_added_mass_is_refused(flatfish):
    bad = dict(flatfish.added_mass, N_vdot=2 * flatfish.added_mass["Y_rdot"])
    with pytest.raises(ParameterError, match="symmetric"):
        VehicleModel.from_parameters(flatfish.replace(added_mass=bad))


def test_coriolis_is_skew_symmetric_and_does_no_work(model, rng):
    for _ in range(50):
        nu = rng.normal(size=6) * [2, 1, 1, 0.5, 0.5, 0.5]
        for M in (model.M_RB, model.M_A, model.M):
            C = m2c(M, nu)
            np.testing.assert_allclose(C, -C.T, atol=1e-12)
            assert nu @ C @ nu == pytest.approx(0.0, abs=1e-9 * (1 + abs(nu @ M @ nu)))
            np.testing.assert_allclose(coriolis_force(M, nu), C @ nu, rtol=1e-12, atol=1e-9)


def test_restoring_moments_vanish_at_trim(model, flatfish):
    g = model.restoring_force(np.zeros(6))
    np.testing.assert_allclose(g, 0.0, atol=1e-9)
    # with the paper's 5 kg positive buoyancy: pitch trim where the moments vanish
    p = flatfish.with_buoyancy_excess(5.0)
    m5 = VehicleModel.from_parameters(p)
    xg, _, zg = p.r_G
    xb, _, zb = p.r_B
    theta = math.atan2(-(xg * p.W - xb * p.B), zg * p.W - zb * p.B)
    g5 = m5.restoring_force(np.array([0, 0, 0, 0, theta, 0]))
    np.testing.assert_allclose(g5[3:], 0.0, atol=1e-9)
    assert g5[2] == pytest.approx(-(p.W - p.B) * math.cos(theta))  # net upward force remains


def test_restoring_force_is_the_gradient_of_the_potential(model, rng):
    for _ in range(10):
        eta = rng.uniform(-1, 1, 6)
        h = 1e-6
        grad = np.array([(model.potential_energy(eta + h * e) - model.potential_energy(eta - h * e)) / (2 * h)
                         for e in np.eye(6)])
        np.testing.assert_allclose(model.restoring_force(eta), J(eta).T @ grad, atol=1e-5)


def test_free_motion_without_damping_conserves_energy(flatfish, rng):
    undamped = VehicleModel.from_parameters(flatfish.replace(linear={}, quadratic={})
                                            .with_buoyancy_excess(3.0))
    x = plant.initial_state(np.array([0, 0, 0, 0.3, 0.2, 0.1]),
                            rng.normal(size=6) * [1, 0.5, 0.5, 0.3, 0.2, 0.2])
    E0 = plant.total_energy(undamped, x)
    energies = []
    for _ in range(2000):  # 20 s at 0.01 s
        x = plant.step(undamped, x, np.zeros(3), 0.01)
        energies.append(plant.total_energy(undamped, x))
    drift = np.max(np.abs(np.array(energies) - E0)) / abs(E0)
    assert drift < 1e-8
    # the test is sensitive: a coarse step breaks RK4 conservation visibly
    x = plant.initial_state(np.array([0, 0, 0, 0.3, 0.2, 0.1]), np.ones(6))
    E0 = plant.total_energy(undamped, x)
    for _ in range(40):
        x = plant.step(undamped, x, np.zeros(3), 0.25)
    assert abs(plant.total_energy(undamped, x) - E0) / abs(E0) > 1e-8


def test_damping_dissipates_energy_at_cruise(model):
    x = plant.initial_state(np.zeros(6), np.array([1.5, 0.1, 0.05, 0.05, 0.02, 0.02]))
    E0 = plant.kinetic_energy(model, x)
    for _ in range(500):
        x = plant.step(model, x, np.zeros(3), 0.01)
    assert plant.kinetic_energy(model, x) < 0.9 * E0


def test_vehicle_drifting_with_the_current_feels_no_hydrodynamic_force(model):
    v_c = np.array([0.6, -0.3, 0.1])
    eta0 = np.array([0, 0, 0, 0, 0, 0.7])  # level: no restoring moment
    from auv_cosim.models.kinematics import Rzyx
    nu0 = np.concatenate((Rzyx(*eta0[3:]).T @ v_c, np.zeros(3)))
    x = plant.initial_state(eta0, nu0)
    for _ in range(300):
        x = plant.step(model, x, np.zeros(3), 0.01, v_c_e=v_c)
    np.testing.assert_allclose(plant.outputs_eta_dot(x)[:3], v_c, atol=1e-6)
    np.testing.assert_allclose(x[:3], 3.0 * v_c, atol=1e-6)


def test_current_changes_the_motion_through_the_relative_velocity(model):
    x0 = plant.initial_state(np.zeros(6), np.array([1.0, 0, 0, 0, 0, 0]))
    still = plant.step(model, x0, np.zeros(3), 0.01)
    with_current = plant.step(model, x0, np.zeros(3), 0.01, v_c_e=np.array([1.0, 0, 0]))
    # moving with the water: no drag, so less deceleration
    assert with_current[6] > still[6]


def test_control_jacobian_matches_finite_differences(model, rng):
    for _ in range(10):
        u = rng.uniform(0.2, 2.0)
        f = rng.uniform([-500, -0.4, -0.4], [500, 0.4, 0.4])
        h = 1e-7
        fd = np.column_stack([(model.control_force(u, f + h * e) - model.control_force(u, f - h * e)) / (2 * h)
                              for e in np.eye(3)])
        np.testing.assert_allclose(model.control_jacobian(u, f), fd, rtol=1e-6, atol=1e-6)


def test_surfaces_do_nothing_at_zero_speed_and_drag_is_even(model):
    assert np.all(model.control_force(0.0, np.array([0, 0.3, -0.3])) == 0)
    up = model.control_force(1.5, np.array([0, 0.3, 0]))
    down = model.control_force(1.5, np.array([0, -0.3, 0]))
    assert up[0] < 0 and down[0] < 0   # surge drag from either deflection
    assert up[4] == pytest.approx(-down[4])  # pitch moment odd in the deflection


def test_earth_frame_model_is_equivalent_to_the_body_frame_model(model, rng):
    # eq. 6-7: M_eta eta_ddot + (C_eta + D_eta) eta_dot + g_eta = J^-T tau
    for _ in range(10):
        eta = rng.uniform(-0.5, 0.5, 6)
        nu = rng.normal(size=6) * [1.5, 0.2, 0.2, 0.1, 0.1, 0.1]
        tau = rng.normal(size=6) * 100
        nu_dot = model.acceleration(eta, nu, tau)
        eta_ddot = J(eta) @ nu_dot + J_dot(eta, nu) @ nu
        t = earth_frame_terms(model, eta, nu)
        lhs = t.M_eta @ eta_ddot + (t.C_eta + t.D_eta) @ t.eta_dot + t.g_eta
        np.testing.assert_allclose(lhs, J_inv(eta).T @ tau, rtol=1e-9, atol=1e-8)
        np.testing.assert_allclose(t.M_eta, t.M_eta.T, atol=1e-8)
        assert np.linalg.eigvalsh(t.M_eta).min() > 0


def test_non_finite_command_is_refused(model):
    x = plant.initial_state(np.zeros(6), np.zeros(6))
    with pytest.raises(NonFiniteError, match=r"command\[1\] = nan"):
        plant.step(model, x, np.array([0.0, float("nan"), 0.0]), 0.01)
    with pytest.raises(NonFiniteError, match="current velocity"):
        plant.step(model, x, np.zeros(3), 0.01, v_c_e=np.array([np.inf, 0, 0]))
