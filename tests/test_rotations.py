"""Laws of the rotation maths (thesis 7.1.2, appendix C): round trips, the singularity, hemispheres."""

from __future__ import annotations

import numpy as np
import pytest

from placectl.dmp.rotations import (
    matrix_to_rpy,
    quat_angle,
    quat_hemisphere_continuous,
    quat_multiply,
    quat_to_matrix,
    quat_to_rotvec,
    quat_to_rpy,
    rotvec_equivalent,
    rotvec_to_matrix,
    rotvec_to_quat,
    rotvec_to_rpy,
    rpy_to_matrix,
    rpy_to_quat,
)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


def random_rotvecs(rng: np.random.Generator, n: int, max_angle: float = np.pi) -> np.ndarray:
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return axis * rng.uniform(0.0, max_angle, (n, 1))


def wrap(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * np.asarray(a)))


def test_rpy_matrix_rpy_round_trip_away_from_singularity(rng):
    rpy = np.stack(
        [
            rng.uniform(-np.pi, np.pi, 500),
            rng.uniform(-np.pi / 2 + 1e-3, np.pi / 2 - 1e-3, 500),
            rng.uniform(-np.pi, np.pi, 500),
        ],
        axis=1,
    )
    back = matrix_to_rpy(rpy_to_matrix(rpy))
    np.testing.assert_allclose(wrap(back - rpy), 0.0, atol=1e-9)


def test_rpy_matrix_is_rz_ry_rx(rng):
    roll, pitch, yaw = 0.3, -0.4, 1.1
    rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
    ry = np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    np.testing.assert_allclose(rpy_to_matrix(np.array([roll, pitch, yaw])), rz @ ry @ rx, atol=1e-15)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_singularity_yaw_zero_and_same_rotation(sign, rng):
    """At pitch = +-pi/2 yaw is chosen 0 and the roll found must give back the same matrix (both signs)."""
    for roll, yaw in rng.uniform(-np.pi, np.pi, (50, 2)):
        m = rpy_to_matrix(np.array([roll, sign * np.pi / 2, yaw]))
        r, p, y = matrix_to_rpy(m)
        assert y == 0.0
        assert p == pytest.approx(sign * np.pi / 2, abs=1e-7)
        np.testing.assert_allclose(rpy_to_matrix(np.array([r, p, y])), m, atol=1e-7)
        # only roll - yaw (pitch = +pi/2) or roll + yaw (pitch = -pi/2) is defined
        assert wrap(r - (roll - sign * yaw)) == pytest.approx(0.0, abs=1e-7)


def test_thesis_c12_formula_is_wrong_for_minus_half_pi():
    """The thesis prints roll = atan2(R12, R13) for pitch = -pi/2 too; that is off by pi."""
    m = rpy_to_matrix(np.array([0.4, -np.pi / 2, 0.0]))
    thesis_roll = np.arctan2(m[0, 1], m[0, 2])
    assert abs(wrap(thesis_roll - 0.4)) == pytest.approx(np.pi, abs=1e-9)
    assert matrix_to_rpy(m)[0] == pytest.approx(0.4, abs=1e-9)


def test_near_singularity_reproduces_matrix(rng):
    for eps in (1e-5, 1e-8, 1e-10, 0.0):
        for sign in (1.0, -1.0):
            rpy = np.array([0.7, sign * (np.pi / 2 - eps), -0.3])
            m = rpy_to_matrix(rpy)
            np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(m)), m, atol=1e-7)


def test_rotvec_quat_round_trip(rng):
    r = random_rotvecs(rng, 1000, max_angle=np.pi - 1e-6)
    q = rotvec_to_quat(r)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(quat_to_rotvec(q), r, atol=1e-12)
    np.testing.assert_allclose(quat_to_rotvec(-q), r, atol=1e-12)  # q and -q: same rotation


def test_small_and_zero_rotvecs():
    r = np.array([[0.0, 0.0, 0.0], [1e-9, -2e-9, 3e-10], [1e-5, 0.0, 0.0]])
    q = rotvec_to_quat(r)
    np.testing.assert_allclose(q[0], [1, 0, 0, 0])
    np.testing.assert_allclose(quat_to_rotvec(q), r, rtol=1e-9, atol=1e-20)


def test_rotvec_matrix_c2_equals_quaternion_matrix(rng):
    r = random_rotvecs(rng, 300, max_angle=2 * np.pi)
    np.testing.assert_allclose(rotvec_to_matrix(r), quat_to_matrix(rotvec_to_quat(r)), atol=1e-12)


def test_thesis_equations_7_3_to_7_5(rng):
    """Eq. 7-3 to 7-5 written out with f, g, h the normalised rx, ry, rz and theta the norm."""
    r = random_rotvecs(rng, 300, max_angle=np.pi)
    theta = np.linalg.norm(r, axis=1)
    f, g, h = (r / theta[:, None]).T
    c, s = np.cos(theta), np.sin(theta)
    roll = np.arctan2((1 - c) * g * h + f * s, (1 - c) * h**2 + c)
    pitch = np.arcsin(-(1 - c) * f * h + g * s)
    yaw = np.arctan2((1 - c) * f * g + h * s, (1 - c) * f**2 + c)
    np.testing.assert_allclose(rotvec_to_rpy(r), np.stack([roll, pitch, yaw], axis=1), atol=1e-9)


def test_flipped_rotvec_is_same_rotation_and_negated_quaternion(rng):
    r = random_rotvecs(rng, 300, max_angle=np.pi)
    r_long = rotvec_equivalent(r)
    np.testing.assert_allclose(np.linalg.norm(r_long, axis=1), 2 * np.pi - np.linalg.norm(r, axis=1), atol=1e-12)
    np.testing.assert_allclose(rotvec_to_matrix(r_long), rotvec_to_matrix(r), atol=1e-12)
    np.testing.assert_allclose(rotvec_to_quat(r_long), -rotvec_to_quat(r), atol=1e-12)
    np.testing.assert_allclose(rotvec_equivalent(r_long), r, atol=1e-12)


def test_rpy_to_quat_matches_matrix(rng):
    rpy = rng.uniform(-np.pi, np.pi, (300, 3))
    np.testing.assert_allclose(quat_to_matrix(rpy_to_quat(rpy)), rpy_to_matrix(rpy), atol=1e-12)
    np.testing.assert_allclose(quat_angle(rpy_to_quat(quat_to_rpy(rpy_to_quat(rpy))), rpy_to_quat(rpy)), 0, atol=1e-7)


def test_quat_multiply_composes_like_matrices(rng):
    a = rotvec_to_quat(random_rotvecs(rng, 100))
    b = rotvec_to_quat(random_rotvecs(rng, 100))
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(a, b)), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-12)


def test_vectorised_over_leading_axes(rng):
    rpy = rng.uniform(-1, 1, (4, 5, 3))
    assert rpy_to_matrix(rpy).shape == (4, 5, 3, 3)
    assert matrix_to_rpy(rpy_to_matrix(rpy)).shape == (4, 5, 3)
    assert rotvec_to_quat(rpy).shape == (4, 5, 4)
    np.testing.assert_allclose(matrix_to_rpy(rpy_to_matrix(rpy)), rpy, atol=1e-12)


def test_hemisphere_continuity(rng):
    # a slow rotation about x through pi: rotvecs in short form flip sign at pi, as UR's do
    angles = np.linspace(2.8, 3.5, 200)
    q_short = rotvec_to_quat(quat_to_rotvec(rotvec_to_quat(angles[:, None] * [1.0, 0.0, 0.0])))
    signs = np.where(rng.random(200) < 0.2, -1.0, 1.0)
    q_noisy = q_short * signs[:, None]
    q, flips = quat_hemisphere_continuous(q_noisy)
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) >= 0)
    np.testing.assert_allclose(np.abs(q), np.abs(q_noisy))
    assert flips == int(np.sum(np.einsum("ij,ij->i", q_noisy[1:], q_noisy[:-1]) < 0))
    assert flips >= 1
    np.testing.assert_array_equal(q[0], q_noisy[0])
    again, flips_again = quat_hemisphere_continuous(q)
    np.testing.assert_array_equal(again, q)
    assert flips_again == 0


def test_hemisphere_continuity_short_inputs():
    q, flips = quat_hemisphere_continuous(np.array([[0.0, 1.0, 0.0, 0.0]]))
    assert flips == 0 and q.shape == (1, 4)
