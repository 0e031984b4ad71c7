"""Euler/axis-angle conversions, MANO pose conversion and left/right mirroring."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from src.assets.mano_convention import (
    NUM_FINGER_DOF,
    axis_angle_to_euler_xyz,
    euler_xyz_to_axis_angle,
    euler_xyz_to_matrix,
    mano_pose_to_joint_angles,
    matrix_to_euler_xyz,
    mirror_joint_angles_to_left,
    mirror_joint_angles_to_right,
)


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _random_euler(rng, shape):
    # Stay away from the gimbal lock at |b| = pi/2, where the angles are not unique.
    e = rng.uniform(-np.pi, np.pi, shape + (3,))
    e[..., 1] = rng.uniform(-1.4, 1.4, shape)
    return e


def test_euler_matrix_is_intrinsic_xyz():
    a, b, c = 0.3, -0.7, 1.1
    np.testing.assert_allclose(euler_xyz_to_matrix(np.array([a, b, c])), _rx(a) @ _ry(b) @ _rz(c), atol=1e-12)


def test_round_trips_batched():
    rng = np.random.default_rng(1)
    euler = _random_euler(rng, (4, 5))
    np.testing.assert_allclose(matrix_to_euler_xyz(euler_xyz_to_matrix(euler)), euler, atol=1e-9)
    np.testing.assert_allclose(axis_angle_to_euler_xyz(euler_xyz_to_axis_angle(euler)), euler, atol=1e-9)
    aa = Rotation.random(20, random_state=2).as_rotvec().reshape(4, 5, 3)
    back = euler_xyz_to_axis_angle(axis_angle_to_euler_xyz(aa))
    np.testing.assert_allclose(back, aa, atol=1e-9)
    assert axis_angle_to_euler_xyz(np.zeros((0, 3))).shape == (0, 3)


def test_rejects_wrong_shapes():
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        axis_angle_to_euler_xyz(np.zeros(4))
    with pytest.raises(ValueError, match="45"):
        mano_pose_to_joint_angles(np.zeros(48))


def _synthetic_mano():
    """A MANO-format dict built here: a mean pose and a pose of 15 axis-angles."""
    rng = np.random.default_rng(3)
    return {
        "hands_mean": rng.normal(scale=0.1, size=NUM_FINGER_DOF),
        "pose": np.zeros((15, 3)),
    }


def test_pure_flexion_of_index1():
    mano = _synthetic_mano()
    mano["pose"][0] = (0.0, 0.0, 0.5)  # index1 about +z: flexion
    q = mano_pose_to_joint_angles(mano["pose"].reshape(-1))
    expected = np.zeros(NUM_FINGER_DOF)
    expected[2] = 0.5
    np.testing.assert_allclose(q, expected, atol=1e-12)


def test_mean_is_added_before_converting():
    mano = _synthetic_mano()
    mean = mano["hands_mean"]
    pose = -mean.copy()
    pose[0:3] += (0.0, 0.0, 0.5)  # pose + mean leaves only index1's flexion
    q = mano_pose_to_joint_angles(pose, mean)
    expected = np.zeros(NUM_FINGER_DOF)
    expected[2] = 0.5
    np.testing.assert_allclose(q, expected, atol=1e-12)
    # With no explicit pose the joints take the mean itself.
    q_mean = mano_pose_to_joint_angles(np.zeros(NUM_FINGER_DOF), mean)
    np.testing.assert_allclose(q_mean, mano_pose_to_joint_angles(mean), atol=1e-12)


def test_combined_rotation_matches_matrix_product():
    mano = _synthetic_mano()
    a, b, c = 0.2, -0.4, 0.9
    target = _rx(a) @ _ry(b) @ _rz(c)
    mano["pose"][7] = Rotation.from_matrix(target).as_rotvec()  # middle2
    mano["pose"][13] = (0.1, 0.6, -0.3)  # thumb2, generic axis-angle
    q = mano_pose_to_joint_angles(mano["pose"].reshape(1, -1))
    assert q.shape == (1, NUM_FINGER_DOF)
    np.testing.assert_allclose(q[0, 21:24], (a, b, c), atol=1e-12)
    qa, qb, qc = q[0, 39:42]
    thumb = Rotation.from_rotvec([0.1, 0.6, -0.3]).as_matrix()
    np.testing.assert_allclose(_rx(qa) @ _ry(qb) @ _rz(qc), thumb, atol=1e-12)
    untouched = np.delete(q[0], np.r_[21:24, 39:42])
    np.testing.assert_allclose(untouched, 0.0, atol=1e-12)


def test_mirroring():
    rng = np.random.default_rng(4)
    q = rng.normal(size=(3, NUM_FINGER_DOF))
    left = mirror_joint_angles_to_left(q)
    np.testing.assert_allclose(left[:, 0::3], q[:, 0::3])
    np.testing.assert_allclose(left[:, 1::3], -q[:, 1::3])
    np.testing.assert_allclose(left[:, 2::3], -q[:, 2::3])
    np.testing.assert_allclose(mirror_joint_angles_to_right(left), q)
    np.testing.assert_allclose(mirror_joint_angles_to_left(mirror_joint_angles_to_left(q)), q)


def test_mirroring_matches_reflected_rotation():
    # Reflecting the hand across x conjugates each joint rotation by M = diag(-1, 1, 1).
    rng = np.random.default_rng(5)
    euler = _random_euler(rng, (15,))
    mirrored = mirror_joint_angles_to_left(euler.reshape(-1)).reshape(15, 3)
    m = np.diag([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(euler_xyz_to_matrix(mirrored), m @ euler_xyz_to_matrix(euler) @ m, atol=1e-12)
    # The same sign flip mirrors MANO axis-angles, so mirroring commutes with conversion.
    aa = Rotation.random(15, random_state=6).as_rotvec() * 0.8
    direct = mano_pose_to_joint_angles(mirror_joint_angles_to_left(aa.reshape(-1)))
    np.testing.assert_allclose(
        direct, mirror_joint_angles_to_left(mano_pose_to_joint_angles(aa.reshape(-1))), atol=1e-9
    )
