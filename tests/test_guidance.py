"""Line-of-sight guidance and its reference filter (auv_cosim.models.guidance), in-process.

A kinematic vehicle whose heading follows the guided yaw reference at once, at 1.5 m/s
through the water, in a constant current: the laws' steady states are known in closed
form (proportional LOS leaves Delta tan(crab); ILOS and ALOS remove it on a straight
line; on a circle they leave a lag proportional to the crab angle's rate).
"""
import math

import numpy as np
import pytest

from auv_cosim.models.errors import ParameterError
from auv_cosim.models.guidance import (Guidance, GuidanceOutput, PathReference, PlaneGuidance, ReferenceFilter,
                                       track_errors)

H = 0.01
U = 1.5          # m/s, speed through the water
V_CROSS = 0.5    # m/s, current across a straight path
CRAB = math.asin(V_CROSS / U)


def _lateral(law, **kw):
    return Guidance(lateral=PlaneGuidance(law=law, **kw), vertical=PlaneGuidance(plane="vertical"))


def _straight(g, y0=10.0, T=500.0):
    """Cross-track error over time along the x axis with a beam current; heading = reference."""
    x, y = 0.0, y0
    v_c = np.array([0.0, V_CROSS, 0.0])

    def path(x):
        return PathReference(point=np.array([x, 0.0, 0.0]), eta_d=np.array([x, 0.0, 0.0]),
                             eta_d_dot=np.array([math.sqrt(U * U - V_CROSS * V_CROSS), 0.0, 0.0]),
                             eta_d_ddot=np.zeros(3))
    eta = np.array([x, y, 0.0, 0.0, 0.0, 0.0])
    state = g.initial_state(path(x), eta, v_c)
    out = g.evaluate(state, path(x), eta, v_c)
    ys = np.empty(round(T / H))
    for n in range(ys.size):
        psi = out.eta_d[2]
        x, y = x + H * U * math.cos(psi), y + H * (U * math.sin(psi) + V_CROSS)
        state = g.advance(state, out, H)
        eta = np.array([x, y, 0.0, 0.0, 0.0, 0.0])
        out = g.evaluate(state, path(x), eta, v_c)
        ys[n] = out.errors[1]
    return ys, state


def _circle(g, R=150.0, v_c=(0.0, 0.3), T=1400.0):
    """Cross-track error on a circle of radius R (turning to starboard) in a constant current."""
    x, y = R + 5.0, 0.0

    def path(x, y):
        a = math.atan2(y, x)
        return PathReference(point=np.array([R * math.cos(a), R * math.sin(a), 0.0]),
                             eta_d=np.array([0.0, 0.0, a + 0.5 * math.pi]),
                             eta_d_dot=np.array([0.0, 0.0, U / R]), eta_d_ddot=np.zeros(3))
    eta = np.array([x, y, 0.0, 0.0, 0.0, 0.0])
    state = g.initial_state(path(x, y), eta)
    out = g.evaluate(state, path(x, y), eta)
    errors = np.empty(round(T / H))
    for n in range(errors.size):
        psi = out.eta_d[2]
        x, y = x + H * (U * math.cos(psi) + v_c[0]), y + H * (U * math.sin(psi) + v_c[1])
        state = g.advance(state, out, H)
        eta = np.array([x, y, 0.0, 0.0, 0.0, 0.0])
        out = g.evaluate(state, path(x, y), eta)
        errors[n] = out.errors[1]
    return errors


def test_track_errors_in_the_path_frame():
    # starboard of a path heading east (psi_p = 90 deg) is south: -x
    assert track_errors(np.array([-2.0, 0.0, 0.0]), np.zeros(3), 0.0, 0.5 * math.pi)[1] == pytest.approx(2.0)
    # below a climbing path (theta_p > 0) is positive vertical-track error
    along, cross, vertical = track_errors(np.array([0.0, 0.0, 1.0]), np.zeros(3), 0.2, 0.0)
    assert vertical == pytest.approx(math.cos(0.2)) and along == pytest.approx(-math.sin(0.2)) and cross == 0.0


def test_proportional_los_leaves_the_predicted_offset_in_a_current():
    ys, _ = _straight(_lateral("los"))
    assert ys[-1] == pytest.approx(PlaneGuidance().lookahead * math.tan(CRAB), rel=1e-6)


@pytest.mark.parametrize("law", ["ilos", "alos"])
def test_integral_and_adaptive_los_converge_to_the_path_in_a_current(law):
    ys, state = _straight(_lateral(law))
    t = np.arange(ys.size) * H
    assert np.max(np.abs(ys[t > 300.0])) < 1e-3
    if law == "alos":
        assert state[0] == pytest.approx(CRAB, rel=1e-3)  # the estimate is the crab angle


def test_the_crab_feedforward_from_a_measured_current_removes_the_los_offset():
    g = Guidance(lateral=PlaneGuidance(law="los"), vertical=PlaneGuidance(plane="vertical"), current_feedforward=True)
    ys, _ = _straight(g)
    t = np.arange(ys.size) * H
    assert np.max(np.abs(ys[t > 200.0])) < 1e-6  # the feedforward is the exact crab angle
    path = PathReference(point=np.zeros(3), eta_d=np.zeros(3), eta_d_dot=np.array([1.5, 0.0, 0.0]),
                         eta_d_ddot=np.zeros(3))
    # a current from below (negative w) needs the nose down, one from port a turn to port
    theta_ff, psi_ff = g.crab_feedforward(path, np.array([0.0, 0.3, -0.2]))
    assert theta_ff == pytest.approx(math.atan2(-0.2, math.hypot(1.5, 0.3))) and psi_ff == pytest.approx(
        math.atan2(-0.3, 1.5))
    assert Guidance().crab_feedforward(path, np.array([0.0, 0.3, -0.2])) == (0.0, 0.0)  # off by default


def test_on_a_circle_in_a_current_the_integral_laws_leave_a_lag_that_shrinks_with_the_gain():
    t = np.arange(round(1400.0 / H)) * H
    later = t > 700.0
    los = np.max(np.abs(_circle(_lateral("los"))[later]))
    alos = np.max(np.abs(_circle(_lateral("alos", gamma=0.002))[later]))
    faster = np.max(np.abs(_circle(_lateral("alos", gamma=0.004))[later]))
    ilos = np.max(np.abs(_circle(_lateral("ilos"))[later]))
    assert los == pytest.approx(20.0 * math.tan(math.asin(0.3 / U)), rel=0.02)  # Delta tan(max crab)
    assert ilos < 0.4 * los and alos < 0.3 * los
    assert faster * 0.004 == pytest.approx(alos * 0.002, rel=0.1)  # the lag goes as (crab rate) / gamma
    still = np.max(np.abs(_circle(_lateral("alos"), v_c=(0.0, 0.0))[later]))
    assert still < 1e-3


def test_the_filter_respects_its_limits_and_its_states_are_derivatives():
    f = ReferenceFilter(omega=0.5, rate_max=math.radians(3.0), accel_max=math.radians(1.0))
    x = v = a = 0.0
    xs, vs, as_ = [x], [v], [a]
    r = math.radians(20.0)
    for _ in range(6000):
        x_next, v_next, a_next = f.step(x, v, a, r, H)
        assert x_next == x + H * v
        assert abs(v_next) <= f.rate_max and abs(a_next) <= f.accel_max
        if abs(v_next) < f.rate_max:
            assert v_next == pytest.approx(v + H * a, abs=1e-15)
        x, v, a = x_next, v_next, a_next
        xs.append(x)
    assert x == pytest.approx(r, abs=1e-4)
    assert max(xs) <= r * 1.02  # critically damped: no overshoot beyond 2 %


def test_law_none_passes_the_path_reference_through_unchanged():
    g = Guidance()
    assert not g.active
    path = PathReference(point=np.array([3.0, 1.0, -2.0]), eta_d=np.array([3.0, 0.1, -0.2]),
                         eta_d_dot=np.array([1.5, 0.01, 0.02]), eta_d_ddot=np.array([0.1, 0.001, 0.0]))
    eta = np.array([2.0, 4.0, 1.0, 0.1, 0.2, 0.3])
    state = g.initial_state(path, eta)
    out = g.evaluate(state, path, eta)
    assert out.eta_d is path.eta_d and out.eta_d_dot is path.eta_d_dot and out.eta_d_ddot is path.eta_d_ddot
    assert np.array_equal(g.advance(state, out, H), state)


def test_vertical_plane_noses_up_below_the_path():
    g = Guidance(vertical=PlaneGuidance(law="los", plane="vertical"))
    path = PathReference(point=np.zeros(3), eta_d=np.zeros(3), eta_d_dot=np.zeros(3), eta_d_ddot=np.zeros(3))
    below = np.array([0.0, 0.0, 2.0, 0.0, 0.0, 0.0])
    out = g.evaluate(g.initial_state(path, below), path, below)
    assert out.eta_d[1] == pytest.approx(math.atan(2.0 / 20.0)) and out.eta_d[2] == 0.0
    assert isinstance(out, GuidanceOutput)


@pytest.mark.parametrize("make, message", [
    (lambda: PlaneGuidance(law="pure"), "guidance.lateral.law = 'pure'"),
    (lambda: PlaneGuidance(lookahead=0.0), "guidance.lateral.lookahead = 0: must be positive"),
    (lambda: PlaneGuidance(sigma=-1.0, plane="vertical"), "guidance.vertical.sigma = -1:"),
    (lambda: PlaneGuidance(max_correction=2.0), "must be below"),
    (lambda: ReferenceFilter(rate_max=float("nan")), "guidance.filter.rate_max = nan: must be finite"),
])
def test_bad_guidance_parameters_are_refused_naming_them(make, message):
    with pytest.raises(ParameterError, match=message.replace("(", r"\(")):
        make()
