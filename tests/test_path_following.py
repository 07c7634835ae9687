"""Path following (auv_cosim.models.kernels.path, the Guidance's ``path`` mode), in-process: the
projection onto the path, the path parameter that advances with it, the speed law, and the
Guidance's outputs at known geometries, each against an independent computation (a bounded
scalar minimisation of the distance, adaptive quadrature of the arc length and of the speed,
finite differences of the path's closed form)."""
import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq, minimize_scalar

from auv_cosim.models.errors import ParameterError
from auv_cosim.models.guidance import Guidance, PathFollowing, PlaneGuidance
from auv_cosim.models.kernels.guidance import GUIDANCE_STATE_SIZE, OUTPUTS, GuidanceKernel
from auv_cosim.models.kernels.path import PathFollowingKernel
from auv_cosim.models.trajectory import SpeedProfile, Trajectory, get_trajectory, path_axis

H = 0.01
FIG4 = get_trajectory("fig4")
STRAIGHT = Trajectory(speed=SpeedProfile(), lateral=(), vertical=(), name="straight")
SPEED, START, RAMP = 2.5, 0.6, 20.0  # m/s, m/s, s
_OUT = {name: k for k, name in enumerate(OUTPUTS)}


def _follower(traj=FIG4, speed=SPEED, start=START, ramp=RAMP):
    return PathFollowingKernel(PathFollowing(path=traj, speed=speed, speed_start=start, speed_ramp=ramp))


def _point(traj, w):
    return np.array([w, path_axis(traj.lateral, w)[0], path_axis(traj.vertical, w)[0]])


def _tangent_normals(traj, w):
    """The unit tangent, the horizontal normal (to starboard) and the vertical normal (down) at w."""
    y1, z1 = path_axis(traj.lateral, w)[1], path_axis(traj.vertical, w)[1]
    t = np.array([1.0, y1, z1]) / math.sqrt(1.0 + y1 * y1 + z1 * z1)
    horizontal = np.array([-t[1], t[0], 0.0]) / math.hypot(t[0], t[1])
    return t, horizontal, np.cross(t, horizontal)


def _nearest(traj, p, around):
    """Independent projection: the nearest path point by a bounded minimisation of the distance,
    then refined to the foot of the normal, where p(w) - p is orthogonal to the tangent (a
    central difference of the path's points), by Brent's root finder."""
    coarse = minimize_scalar(lambda w: float(np.sum((_point(traj, w) - p) ** 2)),
                             bounds=(around - 15.0, around + 15.0), method="bounded").x
    d = 1e-4  # m

    def normal_offset(w):
        return float(np.dot(_point(traj, w) - p, _point(traj, w + d) - _point(traj, w - d)))
    return brentq(normal_offset, coarse - 0.01, coarse + 0.01, xtol=1e-13)


@pytest.mark.parametrize("w0", [30.0, 80.0, 100.0, 120.0, 185.0, 235.0])
@pytest.mark.parametrize("offset", [(3.0, 0.0), (0.0, -2.5), (-1.5, 1.0)])
def test_a_point_off_the_path_along_its_normal_projects_onto_the_foot_of_that_normal(w0, offset):
    follower = _follower()
    _, horizontal, vertical = _tangent_normals(FIG4, w0)
    p = _point(FIG4, w0) + offset[0] * horizontal + offset[1] * vertical
    w = follower.project(*p, p[0])  # started from the vehicle's x, as at the start of a run
    assert w == pytest.approx(w0, abs=1e-9)
    assert w == pytest.approx(_nearest(FIG4, p, w0), abs=1e-8)


def test_the_projection_agrees_with_a_bounded_minimisation_at_random_points_near_the_path(rng):
    follower = _follower()
    for _ in range(40):
        w0 = rng.uniform(0.0, 270.0)
        p = _point(FIG4, w0) + rng.normal(scale=2.0, size=3)
        assert follower.project(*p, p[0]) == pytest.approx(_nearest(FIG4, p, w0), abs=1e-8)


def test_on_a_straight_path_the_errors_are_the_offsets_and_the_along_track_error_vanishes():
    kernel = GuidanceKernel(Guidance(path_following=PathFollowing(path=STRAIGHT, speed=SPEED)))
    eta = [12.0, 1.5, -0.75, 0.0, 0.0, 0.0]
    state, out = kernel.start(eta, None, [0.0, 0.0, 0.0], 0.0)
    assert len(state) == GUIDANCE_STATE_SIZE and len(out) == len(OUTPUTS)
    assert out[_OUT["track.along"]] == 0.0
    assert out[_OUT["track.cross"]] == 1.5 and out[_OUT["track.vertical"]] == -0.75
    assert [out[_OUT[f"point.{c}"]] for c in "xyz"] == [12.0, 0.0, 0.0]
    assert out[_OUT["ref.x"]] == 12.0 and out[_OUT["ref.theta"]] == 0.0 and out[_OUT["ref.psi"]] == 0.0
    assert out[_OUT["track.lag"]] == 0.0  # the speed law's point starts at the projection


def test_the_path_parameter_advances_with_the_projection_not_with_time():
    follower = _follower()
    eta = [95.0, 4.0, 1.0, 0.0, 0.0, 0.0]
    state = follower.initial_state(eta)
    for n in range(1, 1001):  # 10 s with the vehicle standing still
        state = follower.follow(state, eta)
        path, lag = follower.reference(state, n * H)
    assert state[0] == follower.initial_state(eta)[0] and state[1] == 0.0
    assert lag == pytest.approx(quad(lambda t: follower.speed_law(t)[0], 0.0, 10.0, epsabs=1e-12)[0], abs=1e-9)
    assert path[0] == state[0]


def test_the_arc_length_follows_the_projection_along_the_path():
    follower = _follower()
    w = np.linspace(55.0, 150.0, 9501)  # through the sway bump, 0.01 m per step
    _, horizontal, _ = _tangent_normals(FIG4, w[0])
    state = follower.initial_state(list(_point(FIG4, w[0]) + 0.8 * horizontal) + [0.0] * 3)
    for wk in w[1:]:
        _, horizontal, _ = _tangent_normals(FIG4, wk)
        state = follower.follow(state, list(_point(FIG4, wk) + 0.8 * horizontal) + [0.0] * 3)
    assert state[0] == pytest.approx(w[-1], abs=1e-9)

    def rate(x):
        y1, z1 = path_axis(FIG4.lateral, x)[1], path_axis(FIG4.vertical, x)[1]
        return math.sqrt(1.0 + y1 * y1 + z1 * z1)
    # Simpson's rule per step; its error is largest across the curvature jumps at the bump's ends
    assert state[1] == pytest.approx(quad(rate, w[0], w[-1], epsabs=1e-12, limit=200, points=[60.0, 140.0])[0],
                                     abs=1e-8)
    assert state[1] > w[-1] - w[0] + 0.5  # longer than its x span: the bump's arc


def test_the_speed_law_rises_along_its_ramp_and_its_point_integrates_it():
    follower = _follower()
    assert follower.speed_law(-1.0) == (START, 0.0, 0.0) and follower.speed_law(0.0) == (START, 0.0, 0.0)
    u, u_dot, _ = follower.speed_law(0.5 * RAMP)
    assert u == pytest.approx(0.5 * (START + SPEED), rel=1e-15)
    assert u_dot == pytest.approx(0.5 * math.pi / RAMP * (SPEED - START), rel=1e-14)  # the steepest point
    assert follower.speed_law(RAMP)[0:2] == (SPEED, 0.0) and follower.speed_law(3.0 * RAMP)[0:2] == (SPEED, 0.0)
    for t in (3.7, 12.0, 19.99, 20.0, 45.0, 120.0):
        s = quad(lambda tau: follower.speed_law(tau)[0], 0.0, t, epsabs=1e-12, points=[RAMP] if t > RAMP else None)
        assert follower.speed_law(t)[2] == pytest.approx(s[0], abs=1e-9)
        d = 1e-6
        rate = (follower.speed_law(t + d)[0] - follower.speed_law(t - d)[0]) / (2 * d)
        if abs(t - RAMP) > 1e-3:
            assert follower.speed_law(t)[1] == pytest.approx(rate, abs=1e-7)


@pytest.mark.parametrize("w0, t", [(80.0, 30.0), (120.0, 10.0), (185.0, 50.0), (235.0, 19.0)])
def test_the_reference_moves_along_the_path_at_the_speed_law_s_ground_speed(w0, t):
    """The reference's derivatives against finite differences of its own closed form along the
    motion it describes, w moving with w_dot = U_d t_x."""
    follower = _follower()
    path, _ = follower.reference([w0, 0.0], t)
    u = follower.speed_law(t)[0]
    tangent, _, _ = _tangent_normals(FIG4, w0)
    assert path[3] == pytest.approx(u * tangent[0], rel=1e-14)  # x_d_dot: the x component of U_d along the tangent
    assert path[3] * math.sqrt(1.0 + math.tan(path[1]) ** 2 + math.tan(path[2]) ** 2) == pytest.approx(u, rel=1e-12)
    assert path[9:12] == list(_point(FIG4, w0)) and path[0] == w0
    d = 1e-5  # s: along the reference's own motion

    def at(dt):
        return follower.reference([w0 + path[3] * dt + 0.5 * path[6] * dt * dt, 0.0], t + dt)[0]
    ahead, behind = at(d), at(-d)
    for k in (1, 2):  # theta_p, psi_p: their rates
        assert path[3 + k] == pytest.approx((ahead[k] - behind[k]) / (2 * d), abs=1e-8)
    for k in (0, 1, 2):  # the rates of x_d_dot, theta_dot, psi_dot
        assert path[6 + k] == pytest.approx((ahead[3 + k] - behind[3 + k]) / (2 * d), abs=1e-7)


def test_trajectory_tracking_reports_the_trajectory_s_point_and_the_lag_behind_it():
    from auv_cosim.models.trajectory import reference_floats
    kernel = GuidanceKernel(Guidance(lateral=PlaneGuidance(law="los"), vertical=PlaneGuidance(law="los", plane="vertical")))
    path = reference_floats(FIG4, 60.0)
    eta = [path[9] - 1.2, path[10] + 0.5, path[11] - 0.3, 0.0, 0.0, 0.0]
    state, out = kernel.start(eta, path, [0.0, 0.0, 0.0], 60.0)
    assert len(state) == GUIDANCE_STATE_SIZE and state[8:] == [0.0, 0.0]
    assert out[_OUT["track.lag"]] == -out[_OUT["track.along"]] and out[_OUT["track.lag"]] > 1.0
    assert out[_OUT["point.x"]:_OUT["point.z"] + 1] == path[9:12]
    assert [out[_OUT["point.theta"]], out[_OUT["point.psi"]]] == path[1:3]
    assert out[:14] == kernel.evaluate(kernel.initial_state(eta, path, [0.0] * 3), eta, path, [0.0] * 3)
    state2, out2 = kernel.step(state, out, H, eta, path, [0.0] * 3, 60.01)
    assert state2[:8] == kernel.advance(state[:8], out, H) and state2[8:] == [0.0, 0.0]


def test_path_following_ignores_the_reference_s_point_and_los_acts_at_the_projection():
    law = Guidance(lateral=PlaneGuidance(law="los", lookahead=10.0),
                   vertical=PlaneGuidance(law="los", lookahead=10.0, plane="vertical"),
                   path_following=PathFollowing(path=FIG4, speed=SPEED))
    kernel = GuidanceKernel(law)
    _, horizontal, _ = _tangent_normals(FIG4, 80.0)
    eta = list(_point(FIG4, 80.0) + 2.0 * horizontal) + [0.0, 0.0, 0.0]
    far_away = [0.0] * 12  # the Reference's point of another time: not used
    state, out = kernel.start(eta, far_away, None, 0.0)
    assert out == kernel.start(eta, None, None, 0.0)[1]
    assert state[8] == pytest.approx(80.0, abs=1e-9)
    assert out[_OUT["track.along"]] == pytest.approx(0.0, abs=1e-9)
    assert out[_OUT["track.cross"]] == pytest.approx(2.0, abs=1e-9)
    psi_p = math.atan(path_axis(FIG4.lateral, 80.0)[1])
    assert out[_OUT["point.psi"]] == pytest.approx(psi_p, abs=1e-12)
    # to starboard of the path: LOS turns to port by atan(y_e / Delta) from the tangent
    assert out[_OUT["los.psi"]] == pytest.approx(-math.atan(0.2), abs=1e-9)


def test_a_kinematic_vehicle_on_the_guided_heading_converges_onto_the_path_at_the_commanded_speed():
    """A point vehicle that flies the guided heading and pitch at once, at U_d over ground, in
    still water: the cross- and vertical-track errors vanish and the lag stays bounded."""
    law = Guidance(lateral=PlaneGuidance(law="los", lookahead=20.0),
                   vertical=PlaneGuidance(law="los", lookahead=20.0, plane="vertical"),
                   path_following=PathFollowing(path=FIG4, speed=2.0, speed_start=2.0))
    kernel = GuidanceKernel(law)
    p = np.array([0.0, 4.0, -3.0])
    eta = [*p, 0.0, 0.0, 0.0]
    state, out = kernel.start(eta, None, None, 0.0)
    worst_late = 0.0
    for n in range(1, 13000):
        theta, psi = out[_OUT["ref.theta"]], out[_OUT["ref.psi"]]
        p = p + H * 2.0 * np.array([math.cos(theta) * math.cos(psi), math.cos(theta) * math.sin(psi), -math.sin(theta)])
        eta = [*p, 0.0, theta, psi]
        state, out = kernel.step(state, out, H, eta, None, None, n * H)
        if n * H > 60.0:
            worst_late = max(worst_late, abs(out[_OUT["track.cross"]]), abs(out[_OUT["track.vertical"]]))
    assert worst_late < 0.05  # m: on the bumps, the LOS lag of a curved path only
    assert 0.0 < out[_OUT["track.lag"]] < 1.0  # the detour at the start, then the same speed


def test_path_following_refuses_bad_speeds():
    with pytest.raises(ParameterError, match="guidance.speed = 0"):
        PathFollowing(path=FIG4, speed=0.0)
    with pytest.raises(ParameterError, match="guidance.speed_start = -1"):
        PathFollowing(path=FIG4, speed_start=-1.0)
    with pytest.raises(ParameterError, match="guidance.speed_ramp"):
        PathFollowing(path=FIG4, speed_ramp=float("nan"))
    with pytest.raises(ParameterError, match="guidance.trajectory"):
        PathFollowing(path="fig4")
    with pytest.raises(ParameterError, match="guidance.speed = 25: must be at most 20"):
        PathFollowing(path=FIG4, speed=25.0)


def test_fig13_path_through_the_fmus_holds_the_path_and_reports_the_lag_apart(fmu_dir):
    """The paper's Fig. 13 case in path following (MBC, the whole run): within 2 m of the path
    across and vertically and within 5 deg of the attitude command over the window, the fins
    never at their limit for long; the lag (beyond 2 m) reported but not judged; and the
    co-simulation is the in-process loop."""
    from auv_cosim.engine.inprocess import run
    from auv_cosim.engine.runner import inprocess_setup, run_scenario
    from auv_cosim.inputs.scenario import load_scenario
    from auv_cosim.report.quality import SATURATION_LIMIT_PERCENT
    from auv_cosim.report.results import summary_of
    scenario = load_scenario("fig13_path")
    assert scenario.path_following and scenario.controller == "mbc"
    result = run_scenario(scenario, fmu_dir=fmu_dir)
    assert result.failure is None and result.steps_done == 12000
    summary = summary_of(scenario, result)
    assert summary["mode"] == "path" and summary["judged_dofs"] == ["y", "z", "theta", "psi"]
    wm = summary["window_metrics"]
    assert summary["window"]["from_s"] == 30.0
    assert wm["y"]["max_abs"] < 2.0 and wm["z"]["max_abs"] < 2.0
    assert wm["theta"]["max_abs"] < math.radians(5.0) and wm["psi"]["max_abs"] < math.radians(5.0)
    assert summary["within_limits"] and not summary["diverged"]
    lag = summary["path_following"]["along_track_lag"]
    assert lag["max_abs"] == wm["x"]["max_abs"] > 2.0  # behind the speed law's point, not judged
    speed = summary["path_following"]["ground_speed_along_path"]
    assert 2.3 < speed["mean"] < 2.5  # the speed law asks 2.5 m/s; the lag grows by the difference
    actuators = summary["control_quality"]["actuators"]
    for fin in ("stern", "rudder"):
        assert actuators[fin]["command_at_limit_percent"] <= SATURATION_LIMIT_PERCENT
    loop = run(inprocess_setup(scenario))
    for name in ("track.cross", "track.vertical", "track.lag", "point.x", "eta.z", "cmd.stern"):
        np.testing.assert_allclose(result.series[name], loop.series[name], rtol=0, atol=1e-9, err_msg=name)
