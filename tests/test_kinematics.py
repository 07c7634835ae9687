"""Kinematics J(eta), its inverse and derivative, and the pitch singularity (eq. 3-5)."""
import math

import numpy as np
import pytest

from auv_cosim.models.errors import KinematicSingularityError
from auv_cosim.models.kinematics import J, J_dot, J_inv, Rzyx, Smtrx, eta_dot, ssa


def _random_eta(rng):
    eta = rng.uniform(-10, 10, 6)
    eta[3:] = rng.uniform([-math.pi, -1.4, -math.pi], [math.pi, 1.4, math.pi])
    return eta


def test_J_inverse_matches_its_closed_form(rng):
    for _ in range(50):
        eta = _random_eta(rng)
        np.testing.assert_allclose(J_inv(eta) @ J(eta), np.eye(6), atol=1e-12)
        np.testing.assert_allclose(J_inv(eta), np.linalg.inv(J(eta)), rtol=1e-10, atol=1e-12)


def test_rotation_matrix_is_orthonormal_with_unit_determinant(rng):
    for _ in range(20):
        R = Rzyx(*rng.uniform(-3, 3, 3))
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0)


def test_rotation_is_zyx_yaw_then_pitch_then_roll():
    # a yaw of 90 deg turns body x into NED y (east)
    np.testing.assert_allclose(Rzyx(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    # a pitch of +90 deg (nose up) turns body x into NED -z (up)
    np.testing.assert_allclose(Rzyx(0, math.pi / 2, 0) @ [1, 0, 0], [0, 0, -1], atol=1e-15)


def test_J_dot_matches_finite_differences_along_the_motion(rng):
    for _ in range(20):
        eta = _random_eta(rng)
        nu = rng.normal(size=6)
        h = 1e-6
        ed = eta_dot(eta, nu)
        fd = (J(eta + h * ed) - J(eta - h * ed)) / (2 * h)
        np.testing.assert_allclose(J_dot(eta, nu), fd, atol=1e-6)


@pytest.mark.parametrize("theta", [math.pi / 2, -math.pi / 2, math.radians(89.5), math.pi / 2 + 1e-9, float("nan")])
def test_pitch_singularity_is_reported_not_nan(theta):
    eta = np.array([0, 0, 0, 0.1, theta, 0.2])
    for f in (J, J_inv, lambda e: J_dot(e, np.ones(6)), lambda e: eta_dot(e, np.ones(6))):
        with pytest.raises(KinematicSingularityError, match="pitch theta"):
            f(eta)


def test_skew_matrix_is_the_cross_product(rng):
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(Smtrx(a) @ b, np.cross(a, b))


def test_ssa_wraps_to_minus_pi_exclusive_pi_inclusive():
    assert ssa(math.pi) == pytest.approx(math.pi)
    assert ssa(-math.pi) == pytest.approx(math.pi)
    assert ssa(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert ssa(0.3 + 4 * math.pi) == pytest.approx(0.3)
    arr = ssa(np.linspace(-20, 20, 101))
    assert np.all(arr > -math.pi) and np.all(arr <= math.pi)
