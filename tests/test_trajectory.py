"""Tests of auv_cosim.models.trajectory (design §5): speed profile, path shapes, references."""
from __future__ import annotations

import math

import numpy as np
import pytest

from auv_cosim.models.errors import ParameterError
from auv_cosim.models.trajectory import (
    TRAJECTORIES,
    ActuatedReference,
    Shape,
    SpeedProfile,
    Trajectory,
    get_trajectory,
    path_axis,
    reference,
    reference_arrays,
)

#: Time step of the central finite differences (s) and x step for the shapes (m).
FD_STEP = 1e-5
#: Finite-difference tolerance: |fd - analytic| <= FD_RTOL |analytic| + FD_ATOL.
FD_RTOL = 1e-6
FD_ATOL = 1e-8
#: Scalar vs vectorised reference: equal to 1e-15 (only numpy's vs libm's atan may differ, ~1 ulp).
ARRAY_TOL = 1e-15

NAMES = tuple(TRAJECTORIES)


def ramp_overlap_trajectory() -> Trajectory:
    """A test path whose shapes overlap both speed ramps, so the xddot terms are exercised."""
    return Trajectory(
        speed=SpeedProfile(U_max=2.0, T_ramp=15.0, duration=60.0),
        lateral=(Shape("bump", 3.0, 0.0, 30.0), Shape("step", -2.0, 70.0, 40.0)),
        vertical=(Shape("step", 4.0, 5.0, 40.0), Shape("bump", -3.0, 60.0, 35.0)),
        name="ramp_overlap")


def all_trajectories() -> list[Trajectory]:
    return [get_trajectory(n) for n in NAMES] + [ramp_overlap_trajectory()]


def _breakpoints(traj: Trajectory) -> np.ndarray:
    return np.array([v for s in traj.lateral + traj.vertical for v in (s.start, s.end)])


def _smooth_times(traj: Trajectory, n: int = 601) -> list[float]:
    """Times where the trajectory is smooth over [t - 2h, t + 2h] (no ramp or shape end inside)."""
    sp = traj.speed
    t_breaks = np.array([0.0, sp.T_ramp, sp.duration - sp.T_ramp, sp.duration])
    x_breaks = _breakpoints(traj)
    margin = 2.0 * FD_STEP
    out = []
    for t in np.linspace(0.0, sp.duration, n)[1:-1]:
        if np.any(np.abs(t_breaks - t) <= margin):
            continue
        lo, hi = sp.x_d(t - margin), sp.x_d(t + margin)
        if np.any((x_breaks >= lo) & (x_breaks <= hi)):
            continue
        out.append(float(t))
    return out


def _close(fd: float, an: float) -> bool:
    return abs(fd - an) <= FD_RTOL * abs(an) + FD_ATOL


# --------------------------------------------------------------------------- fig4


def test_fig4_speed_profile_and_distance():
    tr = get_trajectory("fig4")
    sp = tr.speed
    assert sp.x_d(0.0) == 0.0
    assert abs(sp.x_d(200.0) - 270.0) <= 1e-9
    assert abs(sp.distance - 270.0) <= 1e-9
    assert sp.xdot_d(0.0) == 0.0
    assert sp.xdot_d(200.0) == 0.0
    for t in np.linspace(20.0, 180.0, 161):
        assert sp.xdot_d(float(t)) == pytest.approx(1.5, abs=1e-12)
    # the ramps: raised cosine, half speed at half ramp, accelerating then decelerating
    assert sp.xdot_d(10.0) == pytest.approx(0.75, abs=1e-12)
    assert sp.xdot_d(190.0) == pytest.approx(0.75, abs=1e-12)
    assert sp.xddot_d(10.0) == pytest.approx(0.75 * math.pi / 20.0, rel=1e-12)
    assert sp.xddot_d(190.0) == pytest.approx(-0.75 * math.pi / 20.0, rel=1e-12)
    # end of the first ramp: x = U_max T_ramp / 2 = 15 m; continuity at the breakpoints
    assert sp.x_d(20.0) == pytest.approx(15.0, abs=1e-12)
    for tb in (20.0, 180.0, 200.0):
        for f in (sp.x_d, sp.xdot_d, sp.xddot_d):
            assert f(tb - 1e-9) == pytest.approx(f(tb + 1e-9), abs=1e-7)
    # outside [0, duration]
    assert sp.evaluate(-5.0) == (0.0, 0.0, 0.0)
    assert sp.evaluate(250.0) == (270.0, 0.0, 0.0)


def test_fig4_path_peaks():
    tr = get_trajectory("fig4")
    xs = np.linspace(0.0, 270.0, 27001)
    ys = np.array([tr.y_d(float(x)) for x in xs])
    zs = np.array([tr.z_d(float(x)) for x in xs])
    assert tr.y_d(100.0) == pytest.approx(5.0, abs=1e-12)
    assert xs[np.argmax(ys)] == pytest.approx(100.0, abs=0.01)
    assert ys.max() == pytest.approx(5.0, abs=1e-12)
    assert tr.z_d(210.0) == pytest.approx(-5.0, abs=1e-12)
    assert xs[np.argmin(zs)] == pytest.approx(210.0, abs=0.01)
    assert zs.min() == pytest.approx(-5.0, abs=1e-12)
    assert zs.max() == 0.0  # only up (negative z), never deeper
    # outside the shapes the path is flat at 0
    assert tr.y_d(59.0) == 0.0 and tr.y_d(141.0) == 0.0
    assert tr.z_d(159.0) == 0.0 and tr.z_d(261.0) == 0.0


def test_fig4_pitch_sign_climbing_and_descending():
    tr = get_trajectory("fig4")
    # x_d = 15 + 1.5 (t - 20) on the cruise: x = 160 m at t = 116.67 s, 210 m at t = 150 s
    climbing = np.linspace(117.0, 149.5, 50)
    for t in climbing:
        r = reference(tr, float(t))
        assert 160.0 < r.path[0] < 210.0
        assert r.eta_d[1] > 0.0, f"theta_d must be > 0 (nose up) while climbing, t={t}"
        later = reference(tr, float(t) + 0.1)
        assert later.path[2] < r.path[2]  # z decreasing: going up
    for t in np.linspace(151.0, 175.0, 30):
        assert reference(tr, float(t)).eta_d[1] < 0.0  # nose down going back down
    # sway out: psi_d > 0 (to starboard) on the rising half of the bump (60..100 m)
    assert reference(tr, 60.0).eta_d[2] > 0.0   # x = 75 m
    assert reference(tr, 85.0).eta_d[2] < 0.0   # x = 112.5 m: sway back in


def test_reference_arrays_are_read_only_and_consistent():
    r = reference(get_trajectory("fig4"), 75.0)
    assert isinstance(r, ActuatedReference)
    for a in (r.eta_d, r.eta_d_dot, r.eta_d_ddot, r.path):
        assert a.shape == (3,)
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a[0] = 1.0
    assert r.eta_d[0] == r.path[0]
    # a caller's array is copied, not frozen in place
    mine = np.zeros(3)
    ActuatedReference(mine, mine, mine, mine)
    assert mine.flags.writeable


def test_reference_outside_time_range():
    tr = get_trajectory("fig4")
    a, b = reference(tr, -3.0), reference(tr, 0.0)
    c, d = reference(tr, 300.0), reference(tr, 200.0)
    for u, v in ((a, b), (c, d)):
        np.testing.assert_array_equal(u.eta_d, v.eta_d)
        np.testing.assert_array_equal(u.eta_d_dot, v.eta_d_dot)
        np.testing.assert_array_equal(u.path, v.path)
    with pytest.raises(ParameterError, match="t"):
        reference(tr, float("nan"))


# --------------------------------------------------------------------------- shipped paths


def test_complex_and_depth_definitions():
    cx = get_trajectory("complex")
    assert cx.path_end <= cx.speed.distance  # the path stays within the travelled 270 m
    assert len(cx.lateral) == 2 and len(cx.vertical) == 2
    assert cx.y_d(80.0) == pytest.approx(5.0) and cx.y_d(180.0) == pytest.approx(-5.0)
    assert cx.y_d(130.0) == 0.0  # straight between the two turns
    assert cx.z_d(110.0) == pytest.approx(-5.0) and cx.z_d(260.0) == pytest.approx(3.0)
    dp = get_trajectory("depth")
    assert dp.lateral == ()
    sp = dp.speed
    assert (sp.U_max, sp.T_ramp, sp.duration) == (1.0, 10.0, 120.0)
    # the dive is complete before the final ramp begins
    assert dp.path_end < sp.x_d(sp.duration - sp.T_ramp)
    assert dp.z_d(0.0) == 0.0 and dp.z_d(100.0) == 2.0
    r = reference(dp, 60.0)  # x = 55 m: on the dive, nose down, no yaw
    assert r.eta_d[1] < 0.0 and r.eta_d[2] == 0.0
    # factories return fresh, equal trajectories
    assert get_trajectory("fig4") == get_trajectory("fig4")
    assert get_trajectory("fig4") != get_trajectory("complex")


# --------------------------------------------------------------------------- derivatives


@pytest.mark.parametrize("kind", ["bump", "step"])
def test_shape_derivatives_match_finite_differences(kind):
    sh = Shape(kind, -3.5, 12.0, 40.0)
    for x in np.linspace(12.5, 51.5, 79):
        x = float(x)
        f = sh.evaluate(x)
        lo, hi = sh.evaluate(x - FD_STEP), sh.evaluate(x + FD_STEP)
        for n in range(3):
            fd = (hi[n] - lo[n]) / (2.0 * FD_STEP)
            assert _close(fd, f[n + 1]), (kind, x, n, fd, f[n + 1])
    assert sh.evaluate(11.0) == (0.0, 0.0, 0.0, 0.0)
    assert sh.evaluate(53.0)[0] == (0.0 if kind == "bump" else -3.5)
    assert sh.evaluate(53.0)[1:] == (0.0, 0.0, 0.0)


def test_path_axis_sums_shapes():
    a, b = Shape("bump", 1.0, 0.0, 10.0), Shape("step", 2.0, 3.0, 5.0)
    for x in (1.0, 4.0, 9.0, 20.0):
        got = path_axis((a, b), x)
        want = [p + q for p, q in zip(a.evaluate(x), b.evaluate(x))]
        assert got == pytest.approx(want, abs=0.0)
    assert path_axis((), 5.0) == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("traj", all_trajectories(), ids=lambda tr: tr.name)
def test_time_derivatives_match_finite_differences(traj):
    times = _smooth_times(traj)
    assert len(times) > 400
    h = FD_STEP
    for t in times:
        r = reference(traj, t)
        lo, hi = reference(traj, t - h), reference(traj, t + h)
        for i, label in enumerate(("x", "theta", "psi")):
            fd1 = (hi.eta_d[i] - lo.eta_d[i]) / (2.0 * h)
            fd2 = (hi.eta_d_dot[i] - lo.eta_d_dot[i]) / (2.0 * h)
            assert _close(fd1, r.eta_d_dot[i]), (traj.name, t, label, "dot", fd1, r.eta_d_dot[i])
            assert _close(fd2, r.eta_d_ddot[i]), (traj.name, t, label, "ddot", fd2, r.eta_d_ddot[i])


@pytest.mark.parametrize("traj", all_trajectories(), ids=lambda tr: tr.name)
def test_angles_are_path_tangent(traj):
    """theta_d = atan(-dz_d/dx), psi_d = atan(dy_d/dx), checked against differences of the path."""
    h = FD_STEP
    for t in _smooth_times(traj, 201):
        r = reference(traj, t)
        x = r.path[0]
        dz = (traj.z_d(x + h) - traj.z_d(x - h)) / (2.0 * h)
        dy = (traj.y_d(x + h) - traj.y_d(x - h)) / (2.0 * h)
        assert r.eta_d[1] == pytest.approx(math.atan(-dz), abs=1e-8)
        assert r.eta_d[2] == pytest.approx(math.atan(dy), abs=1e-8)
        assert r.path[1] == traj.y_d(x) and r.path[2] == traj.z_d(x)


def test_second_derivative_jump_at_bump_end_is_kept():
    """At the start of the fig4 sway bump (x = 60 m) y_d'' jumps from 0 to (A/2) k^2.

    psi' = y''/(1 + y'^2), so psi_dot = psi' xdot jumps there (from 0 to (A/2) k^2 U):
    the trajectory as specified, not smoothed.
    """
    tr = get_trajectory("fig4")
    t60 = 20.0 + (60.0 - 15.0) / 1.5  # x_d = 60 m on the cruise
    before, after = reference(tr, t60 - 1e-6), reference(tr, t60 + 1e-6)
    assert before.eta_d_dot[2] == 0.0 and before.eta_d[2] == 0.0
    expected = 2.5 * (2.0 * math.pi / 80.0) ** 2 * 1.5  # (A/2) k^2 U
    assert after.eta_d_dot[2] == pytest.approx(expected, rel=1e-6)
    assert after.eta_d[2] == pytest.approx(0.0, abs=1e-7)  # the angle itself is continuous


# --------------------------------------------------------------------------- vectorised


@pytest.mark.parametrize("traj", all_trajectories(), ids=lambda tr: tr.name)
def test_reference_arrays_equal_scalar(traj):
    d = traj.speed.duration
    t = np.concatenate((np.linspace(-1.0, d + 1.0, 1501),
                        [0.0, traj.speed.T_ramp, d - traj.speed.T_ramp, d]))
    arr = reference_arrays(traj, t)
    assert arr["eta_d"].shape == (t.size, 3) and arr["path"].shape == (t.size, 3)
    np.testing.assert_array_equal(arr["t"], t)
    for i, ti in enumerate(t):
        r = reference(traj, float(ti))
        for key, val in (("eta_d", r.eta_d), ("eta_d_dot", r.eta_d_dot),
                         ("eta_d_ddot", r.eta_d_ddot), ("path", r.path)):
            np.testing.assert_allclose(arr[key][i], val, rtol=ARRAY_TOL, atol=ARRAY_TOL,
                                       err_msg=f"{traj.name} {key} t={ti}")
        assert arr["theta_ddot"][i] == arr["eta_d_ddot"][i, 1]
        assert arr["y"][i] == arr["path"][i, 1] and arr["z"][i] == arr["path"][i, 2]
        assert arr["psi"][i] == arr["eta_d"][i, 2] and arr["x_dot"][i] == arr["eta_d_dot"][i, 0]


def test_reference_arrays_rejects_bad_time():
    tr = get_trajectory("fig4")
    with pytest.raises(ParameterError, match="t"):
        reference_arrays(tr, np.array([0.0, np.nan]))
    with pytest.raises(ParameterError, match="1-D"):
        reference_arrays(tr, np.zeros((2, 2)))


# --------------------------------------------------------------------------- bad parameters


@pytest.mark.parametrize("make, name", [
    (lambda: Shape("bump", 1.0, 0.0, -10.0), "width"),
    (lambda: Shape("bump", 1.0, 0.0, 0.0), "width"),
    (lambda: Shape("step", float("nan"), 0.0, 10.0), "amplitude"),
    (lambda: Shape("bump", 1.0, float("inf"), 10.0), "start"),
    (lambda: Shape("ramp", 1.0, 0.0, 10.0), "kind"),
    (lambda: SpeedProfile(U_max=1.0, T_ramp=20.0, duration=30.0), "duration"),
    (lambda: SpeedProfile(U_max=0.0), "U_max"),
    (lambda: SpeedProfile(U_max=float("nan")), "U_max"),
    (lambda: SpeedProfile(T_ramp=-1.0), "T_ramp"),
    (lambda: SpeedProfile(duration=float("inf")), "duration"),
    (lambda: Trajectory(SpeedProfile(), ("bump",), (), "x"), "lateral"),
    (lambda: Trajectory(SpeedProfile(), (), (), ""), "name"),
])
def test_bad_parameters_raise(make, name):
    with pytest.raises(ParameterError, match=name):
        make()


def test_bad_parameter_message_names_value():
    with pytest.raises(ParameterError, match=r"width.*-10\.0"):
        Shape("bump", 1.0, 0.0, -10.0)
    with pytest.raises(ParameterError, match="'ramp'"):
        Shape("ramp", 1.0, 0.0, 10.0)
    with pytest.raises(ParameterError, match=r"duration.*30\.0"):
        SpeedProfile(U_max=1.0, T_ramp=20.0, duration=30.0)
    assert issubclass(ParameterError, ValueError)


def test_unknown_trajectory_name():
    with pytest.raises(ParameterError) as info:
        get_trajectory("fig5")
    msg = str(info.value)
    assert "fig5" in msg
    for known in ("fig4", "complex", "depth"):
        assert known in msg
    assert set(TRAJECTORIES) == {"fig4", "complex", "depth"}
