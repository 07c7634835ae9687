"""The control laws (eq. 13, 28, 29) and the shared force-to-command mapping."""
import math

import numpy as np
import pytest

from auv_cosim.models import plant
from auv_cosim.models.control import (MBC, PID, SMC, CommandMapping, MBCGains, PIDGains, SMCGains,
                                      controller_class, force_to_command)
from auv_cosim.models.dynamics import VehicleModel
from auv_cosim.models.errors import KinematicSingularityError, ParameterError
from auv_cosim.models.kinematics import J, J_dot, J_inv
from auv_cosim.models.parameters import ActuatorParameters

#: Actuators that are ideal (no lag) and never saturate, for the exactness tests.
IDEAL = ActuatorParameters(thrust_max=1e12, thrust_time_constant=0.0, surface_max=1e6,
                           surface_time_constant=0.0, surface_rate_max=1e12)


@pytest.fixture(scope="module")
def ideal_model(flatfish):
    return VehicleModel.from_parameters(flatfish.replace(actuators=IDEAL))


def _state(rng):
    eta = np.array([rng.uniform(-5, 5), rng.uniform(-2, 2), rng.uniform(-2, 2),
                    rng.uniform(-0.2, 0.2), rng.uniform(-0.3, 0.3), rng.uniform(-1, 1)])
    nu = np.array([rng.uniform(0.8, 1.8), *rng.normal(size=5) * [0.1, 0.1, 0.05, 0.05, 0.05]])
    return eta, nu


def _reference(rng):
    return rng.normal(size=3) * [1, 0.1, 0.3], rng.normal(size=3) * [0.2, 0.05, 0.05], rng.normal(size=3) * 0.02


def test_full_mbc_is_an_exact_inverse_of_the_model(ideal_model, rng):
    # the plant's actuated earth-frame acceleration equals eta_d_ddot + K_D e_dot + K_P e
    ctrl = MBC(model=ideal_model, form="full")
    K_P, K_D = np.array(ctrl.gains.K_P), np.array(ctrl.gains.K_D)
    for _ in range(20):
        eta, nu = _state(rng)
        eta_d, eta_d_dot, eta_d_ddot = _reference(rng)
        out = ctrl.command(eta, nu, eta_d, eta_d_dot, eta_d_ddot)
        assert not out.saturated.any()
        tau = ideal_model.control_force(nu[0], out.f)
        eta_ddot = J(eta) @ ideal_model.acceleration(eta, nu, tau) + J_dot(eta, nu) @ nu
        v = eta_d_ddot + K_D * out.e_dot + K_P * out.e
        np.testing.assert_allclose(eta_ddot[[0, 4, 5]], v, rtol=1e-9, atol=1e-9)


def test_paper_mbc_cancels_the_actuated_block_exactly(ideal_model, rng):
    # eq. 11/13: M^a eta_ddot^a + C^a eta_dot^a + D^a eta_dot^a + g^a = B^a f holds with f of eq. 13
    from auv_cosim.models.dynamics import earth_frame_terms
    ctrl = MBC(model=ideal_model)
    for _ in range(10):
        eta, nu = _state(rng)
        eta_d, eta_d_dot, eta_d_ddot = _reference(rng)
        out = ctrl.command(eta, nu, eta_d, eta_d_dot, eta_d_ddot)
        t = earth_frame_terms(ideal_model, eta, nu)
        a = [0, 4, 5]
        v = eta_d_ddot + np.array(ctrl.gains.K_D) * out.e_dot + np.array(ctrl.gains.K_P) * out.e
        expected = t.M_eta[np.ix_(a, a)] @ v + (t.C_eta + t.D_eta)[np.ix_(a, a)] @ t.eta_dot[a] + t.g_eta[a]
        B_eta_f = (J_inv(eta).T @ ideal_model.control_force(nu[0], out.f))[a]
        np.testing.assert_allclose(B_eta_f, expected, rtol=1e-9, atol=1e-6)


def _closed_loop_error(model, h, t_end, e0):
    """Simulate the full-form MBC from an initial error; return times and x, theta, psi errors."""
    ctrl = MBC(model=model, form="full")
    eta0 = np.array([-e0[0], 0, 0, 0, -e0[1], -e0[2]])
    x = plant.initial_state(eta0, np.array([1.2, 0, 0, 0, 0, 0]))
    ts, es = [], []
    for n in range(round(t_end / h) + 1):
        t = n * h
        ref = (np.array([1.2 * t, 0, 0]), np.array([1.2, 0, 0]), np.zeros(3))
        out = ctrl.command(x[:6], x[6:12], *ref)
        ts.append(t)
        es.append(out.e)
        x = plant.step(model, x, out.f, h)
    return np.array(ts), np.array(es)


def _analytic_error(t, e0, kp, kd):
    """Solution of e_ddot + kd e_dot + kp e = 0 with e(0) = e0, e_dot(0) = 0 (eq. 15)."""
    disc = kd * kd - 4 * kp
    if disc < 0:
        a, w = -kd / 2, math.sqrt(-disc) / 2
        return e0 * np.exp(a * t) * (np.cos(w * t) - a / w * np.sin(w * t))
    if disc == 0:
        a = -kd / 2
        return e0 * np.exp(a * t) * (1 - a * t)
    r1, r2 = (-kd + math.sqrt(disc)) / 2, (-kd - math.sqrt(disc)) / 2
    return e0 * (r2 * np.exp(r1 * t) - r1 * np.exp(r2 * t)) / (r2 - r1)


def test_closed_loop_error_obeys_eq15(ideal_model):
    e0 = np.array([0.5, 0.05, 0.08])
    gains = MBCGains()
    errs = {}
    for h in (0.01, 0.001):
        t, e = _closed_loop_error(ideal_model, h, 6.0, e0)
        ref = np.column_stack([_analytic_error(t, e0[i], gains.K_P[i], gains.K_D[i]) for i in range(3)])
        errs[h] = np.max(np.abs(e - ref), axis=0) / e0
    # the command is held over each step (zero-order hold), so the match is first order in h
    assert np.all(errs[0.01] < 0.06)
    assert np.all(errs[0.001] < 0.006)
    assert np.all(errs[0.001] < errs[0.01] / 5)


def test_mapping_solves_the_nonlinear_surface_terms(model, rng):
    for _ in range(10):
        eta, nu = _state(rng)
        P = J_inv(eta).T[[0, 4, 5]]
        target = rng.normal(size=3) * [50, 20, 20]
        f, f_sat, sat = force_to_command(model, P, target, nu[0], CommandMapping())
        np.testing.assert_allclose(P @ model.control_force(nu[0], f), target, rtol=1e-9, atol=1e-9)


def test_speed_floor_keeps_the_inverse_finite_at_rest(model):
    out = MBC(model=model).command(np.zeros(6), np.zeros(6), np.array([0, 0.1, 0.1]),
                                   np.zeros(3), np.zeros(3))
    assert np.all(np.isfinite(out.f))
    assert out.saturated[1:].all()  # at rest the surfaces can do nothing: both saturate
    lim = model.params.actuators.surface_max
    assert np.all(np.abs(out.f[1:]) == pytest.approx(lim))


def test_thrust_is_recomputed_for_the_drag_of_saturated_surfaces(model):
    eta, nu = np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0])
    big_turn = (np.array([0.0, 0.0, 0.5]), np.array([1.5, 0.0, 0.0]), np.zeros(3))
    with_recompute = MBC(model=model).command(eta, nu, *big_turn)
    without = MBC(model=model, mapping=CommandMapping(recompute_thrust=False)).command(eta, nu, *big_turn)
    assert with_recompute.saturated[2] and not with_recompute.saturated[0]
    # the recomputed thrust balances the surge row with the rudder at its limit
    P = J_inv(eta).T[[0, 4, 5]]
    surge = P[0] @ model.control_force(1.5, with_recompute.f)
    assert surge == pytest.approx(with_recompute.target[0], rel=1e-9)
    assert without.f[0] > with_recompute.f[0]


def test_pid_integral_is_forward_euler_of_the_error(model):
    ctrl = PID(model=model)
    state = ctrl.initial_state()
    out = ctrl.command(np.zeros(6), np.array([1, 0, 0, 0, 0, 0.0]), np.array([1.0, 0.1, -0.2]),
                       np.array([1, 0, 0.0]), np.zeros(3), state)
    state = ctrl.advance(state, out, 0.01)
    np.testing.assert_allclose(state, 0.01 * np.array([1.0, 0.1, -0.2]))
    out2 = ctrl.command(np.zeros(6), np.array([1, 0, 0, 0, 0, 0.0]), np.array([1.0, 0.1, -0.2]),
                        np.array([1, 0, 0.0]), np.zeros(3), state)
    np.testing.assert_allclose(out2.target - out.target, np.array(PIDGains().K_I) * state)


def test_angle_errors_are_wrapped(model):
    eta = np.array([0, 0, 0, 0, 0, math.radians(179)])
    out = PID(model=model).command(eta, np.array([1, 0, 0, 0, 0, 0.0]),
                                   np.array([0, 0, math.radians(-179)]), np.zeros(3), np.zeros(3))
    assert out.e[2] == pytest.approx(math.radians(2))


def test_smc_with_zero_error_gives_the_feedforward_only(model):
    eta, nu = np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0])
    out = SMC(model=model).command(eta, nu, np.zeros(3), np.array([1.5, 0, 0]), np.zeros(3))
    np.testing.assert_allclose(out.e, 0)
    # the surge feedforward is the damping at 1.5 m/s: D_eta[x, x] * 1.5
    assert out.target[0] == pytest.approx(-(model.D_L[0, 0] * 1.5 + model.D_Q[0, 0] * 1.5) * 1.5)


@pytest.mark.parametrize("make, match", [
    (lambda: MBCGains(K_D=(4.0, 0.05, 10.0)), r"lambda_min\(K_D\) = 0.05 must exceed epsilon"),
    (lambda: MBCGains(K_P=(16.0, -20.0, 20.0)), r"MBC K_P\[theta\] = -20:"),
    (lambda: MBCGains(K_P=(16.0, float("nan"), 20.0)), r"MBC K_P\[theta\] = nan"),
    (lambda: MBCGains(epsilon=0.0), "MBC epsilon = 0:"),
    (lambda: PIDGains(K_P=(0, 1, 1)), r"PID K_P\[x\] = 0:"),
    (lambda: PIDGains(K_I=(-1, 0, 0)), r"PID K_I\[x\] = -1:"),
    (lambda: SMCGains(phi=0.0), "SMC phi = 0:"),
    (lambda: SMCGains(lam=-0.3), "SMC lambda = -0.3"),
    (lambda: CommandMapping(speed_floor=0.0), "mapping.speed_floor = 0:"),
])
def test_bad_gains_are_refused_naming_the_value(make, match):
    with pytest.raises(ParameterError, match=match):
        make()


def test_unknown_controller_and_form_are_refused(model):
    with pytest.raises(ParameterError, match="unknown controller 'lqr'"):
        controller_class("lqr")
    with pytest.raises(ParameterError, match="MBC form = 'exact'"):
        MBC(model=model, form="exact")


def test_controller_refuses_the_pitch_singularity(model):
    with pytest.raises(KinematicSingularityError):
        MBC(model=model).command(np.array([0, 0, 0, 0, math.pi / 2, 0]), np.ones(6),
                                 np.zeros(3), np.zeros(3), np.zeros(3))


def test_rows_form_equals_paper_form_without_non_actuated_motion(model):
    # straight and level: y_dot = z_dot = phi_dot = 0, so the dropped columns contribute nothing
    eta, nu = np.zeros(6), np.array([1.5, 0, 0, 0, 0.01, 0.02])
    ref = (np.array([0.1, 0.02, 0.03]), np.array([1.5, 0, 0]), np.zeros(3))
    for cls in (MBC, SMC):
        a = cls(model=model, form="paper").command(eta, nu, *ref)
        b = cls(model=model, form="rows").command(eta, nu, *ref)
        np.testing.assert_allclose(a.target, b.target, rtol=1e-12)


def test_rows_form_keeps_the_coupling_with_the_measured_sway(model):
    # heading 11 deg: y_dot = u sin(psi); the yaw row's x_dot and y_dot couplings nearly cancel
    eta = np.array([0, 0, 0, 0, 0, math.radians(11)])
    nu = np.array([1.5, -0.03, 0, 0, 0, 0.07])
    ref = (np.array([0, 0, math.radians(9)]), np.array([1.5, 0, 0.02]), np.zeros(3))
    from auv_cosim.models.dynamics import earth_frame_terms
    t = earth_frame_terms(model, eta, nu)
    rows = SMC(model=model, form="rows").command(eta, nu, *ref)
    paper = SMC(model=model, form="paper").command(eta, nu, *ref)
    dropped = (t.C_eta + t.D_eta)[5, [1, 2, 3]] @ t.eta_dot[[1, 2, 3]]
    assert rows.target[2] - paper.target[2] == pytest.approx(dropped, rel=1e-9)
    assert abs(dropped) > 100  # N m: large against the SMC's yaw stiffness of ~570 N m/rad


def test_unknown_smc_form_is_refused(model):
    with pytest.raises(ParameterError, match="SMC form = 'full'"):
        SMC(model=model, form="full")


def test_bandwidth_scaling_leaves_small_errors_alone(model):
    eta, nu = np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0])
    ref = (np.array([0.001, 0.0001, 0.0001]), np.array([1.5, 0, 0]), np.zeros(3))
    plain = MBC(model=model).command(eta, nu, *ref)
    scaled = MBC(model=model, bandwidth_scaling=True).command(eta, nu, *ref)
    assert not plain.saturated.any()
    np.testing.assert_array_equal(plain.f, scaled.f)


def test_bandwidth_scaling_keeps_a_large_error_within_the_actuator(model):
    eta, nu = np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0])
    ref = (np.array([0.0, math.radians(10), math.radians(-15)]), np.array([1.5, 0, 0]), np.zeros(3))
    plain = MBC(model=model).command(eta, nu, *ref)
    scaled = MBC(model=model, bandwidth_scaling=True).command(eta, nu, *ref)
    assert plain.saturated[1:].all()          # the paper's gains ask far beyond the surfaces
    assert not scaled.saturated[1:].any()     # the scaled demand fits them
    lim = model.params.actuators.surface_max
    np.testing.assert_allclose(np.abs(scaled.f[1:]), lim, rtol=1e-6)  # ... at the edge
    assert np.sign(scaled.f[1:]).tolist() == np.sign(plain.f[1:]).tolist()


def test_bandwidth_scaling_keeps_the_damping_ratio(model):
    from auv_cosim.models.control import _bandwidth_scale
    from auv_cosim.models.dynamics import earth_frame_terms
    eta, nu = np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0])
    t = earth_frame_terms(model, eta, nu)
    P, G = t.J_inv.T[[0, 4, 5]], t.M_eta[np.ix_([0, 4, 5], [0, 4, 5])]
    d, p = np.array([0.0, 0.02, 0.1]), np.array([0.0, 2.0, 3.0])
    alpha = _bandwidth_scale(model, P, G, G @ (d + p), d, p, 1.5, CommandMapping())
    assert alpha[0] == 1.0 and 0 < alpha[1] < 1 and 0 < alpha[2] < 1
    # with K_P -> alpha^2 K_P and K_D -> alpha K_D, K_D / (2 sqrt(K_P)) is unchanged
    for i in (1, 2):
        assert (alpha[i] * d[i]) / (2 * math.sqrt(alpha[i] ** 2 * p[i])) == pytest.approx(d[i] / (2 * math.sqrt(p[i])))


# --------------------------------------------------------------------------- with a current measurement

def _current(rng):
    return rng.normal(size=3) * [0.5, 0.4, 0.2]


def test_full_mbc_with_the_current_is_an_exact_inverse_of_the_plant_in_that_current(ideal_model, rng):
    from auv_cosim.models.kinematics import Rzyx
    ctrl = MBC(model=ideal_model, form="full")
    K_P, K_D = np.array(ctrl.gains.K_P), np.array(ctrl.gains.K_D)
    checked = 0
    while checked < 20:
        eta, nu = _state(rng)
        v_c = _current(rng)
        u_r = nu[0] - (Rzyx(*eta[3:]).T @ v_c)[0]
        if u_r < 2.0 * ctrl.mapping.speed_floor:
            continue  # below the mapping's speed floor the inverse is not exact (by design)
        checked += 1
        eta_d, eta_d_dot, eta_d_ddot = _reference(rng)
        out = ctrl.command(eta, nu, eta_d, eta_d_dot, eta_d_ddot, v_c=v_c)
        tau = ideal_model.control_force(u_r, out.f)
        eta_ddot = J(eta) @ ideal_model.acceleration(eta, nu, tau, v_c) + J_dot(eta, nu) @ nu
        np.testing.assert_allclose(eta_ddot[[0, 4, 5]], eta_d_ddot + K_D * out.e_dot + K_P * out.e,
                                   rtol=1e-9, atol=1e-9)
        # without the measurement the same law does not invert the plant in a current
        blind = ctrl.command(eta, nu, eta_d, eta_d_dot, eta_d_ddot)
        assert not np.allclose(blind.f, out.f, rtol=1e-6)


@pytest.mark.parametrize("law", [MBC, SMC, PID])
def test_a_zero_current_measurement_changes_nothing_but_rounding(model, rng, law):
    ctrl = law(model=model)
    for _ in range(10):
        eta, nu = _state(rng)
        ref = _reference(rng)
        a = ctrl.command(eta, nu, *ref)
        b = ctrl.command(eta, nu, *ref, v_c=np.zeros(3))
        np.testing.assert_allclose(b.f_raw, a.f_raw, rtol=1e-9, atol=1e-9)


def test_fins_reverse_when_the_water_comes_from_behind(model):
    # the same demand from a vehicle slower than a following current (u_r < 0): with the
    # current measured, the surfaces are commanded the other way; without it they never are
    ctrl = PID(model=model)
    eta, nu = np.zeros(6), np.array([0.4, 0, 0, 0, 0, 0])
    ref = (np.zeros(3), np.zeros(3), np.zeros(3))
    eta_d = np.array([0.0, math.radians(2.0), math.radians(-3.0)])
    ahead = ctrl.command(eta, nu, eta_d, *ref[1:], v_c=np.zeros(3))
    behind = ctrl.command(eta, nu, eta_d, *ref[1:], v_c=np.array([1.2, 0.0, 0.0]))  # u_r = -0.8 m/s
    blind = ctrl.command(eta, nu, eta_d, *ref[1:])
    assert np.all(np.sign(behind.f_raw[1:]) == -np.sign(ahead.f_raw[1:]))
    assert np.all(np.sign(blind.f_raw[1:]) == np.sign(ahead.f_raw[1:]))
    # and the ground speed's sign never reverses them without the measurement
    backwards = ctrl.command(eta, -nu, eta_d, *ref[1:])
    assert np.all(np.sign(backwards.f_raw[1:]) == np.sign(ahead.f_raw[1:]))


def test_bandwidth_scaling_follows_the_servo_rate_for_large_errors_only(flatfish):
    import dataclasses
    from auv_cosim.models.control import surface_frequency_limit
    slow = VehicleModel.from_parameters(flatfish.replace(actuators=dataclasses.replace(
        flatfish.actuators, surface_rate_max=math.radians(25.0))))
    fast = VehicleModel.from_parameters(flatfish)
    assert surface_frequency_limit(fast) == pytest.approx(4.0)  # 100 deg/s over 25 deg
    assert surface_frequency_limit(slow) == pytest.approx(1.0)
    eta, nu = np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0])
    small = (np.array([0.0, 1e-4, 1e-4]), np.array([1.5, 0, 0]), np.zeros(3))
    middle = (np.array([0.0, math.radians(0.5), math.radians(-0.5)]), np.array([1.5, 0, 0]), np.zeros(3))
    large = (np.array([0.0, math.radians(3.0), math.radians(-4.0)]), np.array([1.5, 0, 0]), np.zeros(3))
    # small errors: the paper's gains, on either servo
    for model in (fast, slow):
        np.testing.assert_array_equal(MBC(model=model).command(eta, nu, *small).f,
                                      MBC(model=model, bandwidth_scaling=True).command(eta, nu, *small).f)
    # a half-degree error: the angle limit alone leaves a bandwidth near the paper's, which
    # the slow servo cannot follow at full swing, so its law asks less deflection
    on_fast = MBC(model=fast, bandwidth_scaling=True).command(eta, nu, *middle)
    on_slow = MBC(model=slow, bandwidth_scaling=True).command(eta, nu, *middle)
    assert np.all(np.abs(on_slow.f[1:]) < 0.8 * np.abs(on_fast.f[1:]))
    assert np.all(np.sign(on_slow.f[1:]) == np.sign(on_fast.f[1:]))
    # large errors: the angle limit already lowers the bandwidth below what the servo follows
    np.testing.assert_array_equal(MBC(model=fast, bandwidth_scaling=True).command(eta, nu, *large).f,
                                  MBC(model=slow, bandwidth_scaling=True).command(eta, nu, *large).f)
