"""Batched torch rotation helpers (src.mdp.rotations) against matrices, hand-computed cases and scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from src.mdp.rotations import (
    axis_rotation,
    euler_xyz_to_matrix,
    geodesic_angle,
    mat_mul,
    mat_vec,
    matrix_to_euler_xyz,
    matrix_to_quat,
    matrix_to_rotvec,
    quat_apply,
    quat_conj,
    quat_mul,
    quat_to_matrix,
    vec_mat,
)

DT = torch.float64


def _random_quats(n: int, seed: int = 0) -> torch.Tensor:
    """Unit quaternions (w, x, y, z), canonical w >= 0."""
    g = torch.Generator().manual_seed(seed)
    q = torch.randn(n, 4, generator=g, dtype=DT)
    q = q / q.norm(dim=-1, keepdim=True)
    return torch.where(q[:, :1] < 0, -q, q)


def _scipy_matrix(q: torch.Tensor) -> np.ndarray:
    """scipy wants (x, y, z, w)."""
    return Rotation.from_quat(q[:, [1, 2, 3, 0]].numpy()).as_matrix()


def _rot_z(angle: float) -> torch.Tensor:
    return axis_rotation(2, torch.tensor(angle, dtype=DT))


# --- quaternions ----------------------------------------------------------------
def test_quat_to_matrix_matches_scipy_and_is_orthonormal():
    q = _random_quats(256)
    m = quat_to_matrix(q)
    assert m.shape == (256, 3, 3)
    np.testing.assert_allclose(m.numpy(), _scipy_matrix(q), atol=1e-12)
    eye = torch.eye(3, dtype=DT).expand(256, 3, 3)
    torch.testing.assert_close(m @ m.transpose(-1, -2), eye, atol=1e-12, rtol=0)
    torch.testing.assert_close(torch.linalg.det(m), torch.ones(256, dtype=DT), atol=1e-12, rtol=0)


def test_quat_to_matrix_normalises_its_input():
    q = _random_quats(16, seed=1)
    torch.testing.assert_close(quat_to_matrix(3.7 * q), quat_to_matrix(q), atol=1e-12, rtol=0)


def test_quat_matrix_round_trip():
    q = _random_quats(512, seed=2)
    back = matrix_to_quat(quat_to_matrix(q))
    assert (back[:, 0] >= 0).all()
    torch.testing.assert_close(back, q, atol=1e-10, rtol=0)
    torch.testing.assert_close(back.norm(dim=-1), torch.ones(512, dtype=DT), atol=1e-12, rtol=0)


def test_matrix_to_quat_picks_w_nonnegative_for_the_negated_quaternion():
    q = _random_quats(64, seed=3)
    torch.testing.assert_close(matrix_to_quat(quat_to_matrix(-q)), q, atol=1e-10, rtol=0)


@pytest.mark.parametrize(
    "axis, angle",
    [(0, math.pi), (1, math.pi), (2, math.pi), (0, 0.0), (2, math.pi / 2), (1, -2.5), (0, 3.1)],
)
def test_matrix_to_quat_every_shepperd_branch(axis, angle):
    """Rotations of ~180° pick the x/y/z branches; small ones the trace branch."""
    m = axis_rotation(axis, torch.tensor([angle], dtype=DT))
    q = matrix_to_quat(m)
    expected = torch.zeros(1, 4, dtype=DT)
    expected[0, 0] = math.cos(angle / 2)
    expected[0, 1 + axis] = math.sin(angle / 2)
    if expected[0, 0] < 0:
        expected = -expected
    torch.testing.assert_close(q, expected, atol=1e-12, rtol=0)
    torch.testing.assert_close(quat_to_matrix(q), m, atol=1e-12, rtol=0)


def test_matrix_to_quat_batched_shape():
    q = _random_quats(24, seed=4).reshape(2, 3, 4, 4)
    m = quat_to_matrix(q)
    assert m.shape == (2, 3, 4, 3, 3)
    torch.testing.assert_close(matrix_to_quat(m), q, atol=1e-10, rtol=0)


def test_quat_mul_matches_matrix_product():
    a, b = _random_quats(128, seed=5), _random_quats(128, seed=6)
    ab = quat_mul(a, b)
    torch.testing.assert_close(quat_to_matrix(ab), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-12, rtol=0)
    torch.testing.assert_close(ab.norm(dim=-1), torch.ones(128, dtype=DT), atol=1e-12, rtol=0)


def test_quat_mul_hand_computed():
    i = torch.tensor([0.0, 1.0, 0.0, 0.0], dtype=DT)
    j = torch.tensor([0.0, 0.0, 1.0, 0.0], dtype=DT)
    k = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=DT)
    torch.testing.assert_close(quat_mul(i, j), k)  # ij = k
    torch.testing.assert_close(quat_mul(j, i), -k)  # ji = -k
    torch.testing.assert_close(quat_mul(i, i), torch.tensor([-1.0, 0, 0, 0], dtype=DT))


def test_quat_conj_is_the_inverse():
    q = _random_quats(32, seed=7)
    identity = torch.tensor([1.0, 0, 0, 0], dtype=DT).expand(32, 4)
    torch.testing.assert_close(quat_mul(q, quat_conj(q)), identity, atol=1e-12, rtol=0)
    torch.testing.assert_close(quat_to_matrix(quat_conj(q)), quat_to_matrix(q).transpose(-1, -2), atol=1e-12, rtol=0)


def test_quat_apply_matches_matrix_and_scipy():
    q = _random_quats(64, seed=8)
    v = torch.randn(64, 3, generator=torch.Generator().manual_seed(9), dtype=DT)
    out = quat_apply(q, v)
    torch.testing.assert_close(out, (quat_to_matrix(q) @ v[..., None])[..., 0], atol=1e-12, rtol=0)
    expected = Rotation.from_quat(q[:, [1, 2, 3, 0]].numpy()).apply(v.numpy())
    np.testing.assert_allclose(out.numpy(), expected, atol=1e-12)
    torch.testing.assert_close(out.norm(dim=-1), v.norm(dim=-1), atol=1e-12, rtol=0)


def test_quat_apply_hand_computed():
    half = math.sqrt(0.5)
    q = torch.tensor([[half, 0.0, 0.0, half]], dtype=DT)  # 90° about z
    torch.testing.assert_close(
        quat_apply(q, torch.tensor([[1.0, 0.0, 0.0]], dtype=DT)),
        torch.tensor([[0.0, 1.0, 0.0]], dtype=DT),
        atol=1e-12,
        rtol=0,
    )


def test_quat_apply_broadcasts_one_quaternion_over_points():
    q = _random_quats(5, seed=10)
    v = torch.randn(5, 7, 3, generator=torch.Generator().manual_seed(11), dtype=DT)
    out = quat_apply(q[:, None, :], v)
    assert out.shape == (5, 7, 3)
    torch.testing.assert_close(out[:, 3], quat_apply(q, v[:, 3]), atol=1e-12, rtol=0)


# --- axis rotations and Euler angles ---------------------------------------------
def test_axis_rotation_hand_computed():
    t = torch.tensor(0.3, dtype=DT)
    c, s = math.cos(0.3), math.sin(0.3)
    torch.testing.assert_close(axis_rotation(0, t), torch.tensor([[1, 0, 0], [0, c, -s], [0, s, c]], dtype=DT))
    torch.testing.assert_close(axis_rotation(1, t), torch.tensor([[c, 0, s], [0, 1, 0], [-s, 0, c]], dtype=DT))
    torch.testing.assert_close(axis_rotation(2, t), torch.tensor([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=DT))
    for axis in range(3):
        expected = Rotation.from_rotvec(0.3 * np.eye(3)[axis]).as_matrix()
        np.testing.assert_allclose(axis_rotation(axis, t).numpy(), expected, atol=1e-12)


def test_euler_xyz_to_matrix_is_rx_ry_rz():
    e = torch.empty(200, 3, dtype=DT).uniform_(-math.pi, math.pi, generator=torch.Generator().manual_seed(12))
    m = euler_xyz_to_matrix(e)
    expected = axis_rotation(0, e[:, 0]) @ axis_rotation(1, e[:, 1]) @ axis_rotation(2, e[:, 2])
    torch.testing.assert_close(m, expected, atol=1e-12, rtol=0)
    # scipy's uppercase "XYZ" is intrinsic x-y-z, i.e. the same product.
    np.testing.assert_allclose(m.numpy(), Rotation.from_euler("XYZ", e.numpy()).as_matrix(), atol=1e-12)


def test_euler_xyz_to_matrix_order_matters():
    """Rx(90°)·Rz(90°) maps x to z (not the extrinsic order, which maps x to y)."""
    e = torch.tensor([[math.pi / 2, 0.0, math.pi / 2]], dtype=DT)
    x = torch.tensor([1.0, 0.0, 0.0], dtype=DT)
    torch.testing.assert_close(
        euler_xyz_to_matrix(e)[0] @ x, torch.tensor([0.0, 0.0, 1.0], dtype=DT), atol=1e-12, rtol=0
    )


def test_matrix_to_euler_inverts_away_from_gimbal_lock():
    g = torch.Generator().manual_seed(13)
    n = 500
    e = torch.stack(
        (
            torch.empty(n, dtype=DT).uniform_(-3.1, 3.1, generator=g),
            torch.empty(n, dtype=DT).uniform_(-1.5, 1.5, generator=g),  # |b| < pi/2
            torch.empty(n, dtype=DT).uniform_(-3.1, 3.1, generator=g),
        ),
        -1,
    )
    torch.testing.assert_close(matrix_to_euler_xyz(euler_xyz_to_matrix(e)), e, atol=1e-9, rtol=0)


def test_matrix_to_euler_reproduces_any_rotation():
    """Every rotation, wherever its angles land, maps back to an equal matrix with b in [-pi/2, pi/2]."""
    m = quat_to_matrix(_random_quats(300, seed=14))
    e = matrix_to_euler_xyz(m)
    assert (e[:, 1].abs() <= math.pi / 2 + 1e-12).all()
    torch.testing.assert_close(euler_xyz_to_matrix(e), m, atol=1e-9, rtol=0)
    np.testing.assert_allclose(e.numpy(), Rotation.from_matrix(m.numpy()).as_euler("XYZ"), atol=1e-8)


def test_euler_float32_batched_shape():
    e = torch.rand(4, 5, 3) - 0.5
    m = euler_xyz_to_matrix(e)
    assert m.shape == (4, 5, 3, 3) and m.dtype == torch.float32
    torch.testing.assert_close(matrix_to_euler_xyz(m), e, atol=1e-5, rtol=0)


# --- rotation vectors -------------------------------------------------------------
def test_matrix_to_rotvec_matches_scipy():
    m = quat_to_matrix(_random_quats(400, seed=15))
    np.testing.assert_allclose(matrix_to_rotvec(m).numpy(), Rotation.from_matrix(m.numpy()).as_rotvec(), atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-6, 1e-4, 1e-2])
def test_matrix_to_rotvec_near_zero(angle):
    axis = np.array([0.3, -0.5, 0.8])
    axis /= np.linalg.norm(axis)
    rv = angle * axis
    m = torch.as_tensor(Rotation.from_rotvec(rv).as_matrix()[None], dtype=DT)
    out = matrix_to_rotvec(m)
    assert torch.isfinite(out).all()
    np.testing.assert_allclose(out[0].numpy(), rv, atol=1e-12)
    np.testing.assert_allclose(out[0].numpy(), Rotation.from_matrix(m.numpy()).as_rotvec()[0], atol=1e-12)


def test_matrix_to_rotvec_identity_is_zero():
    out = matrix_to_rotvec(torch.eye(3).expand(3, 3, 3))
    assert out.shape == (3, 3)
    torch.testing.assert_close(out, torch.zeros(3, 3), atol=0, rtol=0)


@pytest.mark.parametrize("delta", [0.0, 1e-8, 1e-5, 1e-3])
def test_matrix_to_rotvec_near_pi(delta):
    axis = np.array([0.6, 0.0, -0.8])
    angle = math.pi - delta
    m = torch.as_tensor(Rotation.from_rotvec(angle * axis).as_matrix()[None], dtype=DT)
    out = matrix_to_rotvec(m)[0].numpy()
    assert np.linalg.norm(out) == pytest.approx(angle, abs=1e-7)
    # At (nearly) pi the axis sign is ambiguous: v and -v are the same rotation.
    sign = 1.0 if out @ axis >= 0 else -1.0
    np.testing.assert_allclose(sign * out, angle * axis, atol=1e-6)
    np.testing.assert_allclose(Rotation.from_rotvec(out).as_matrix(), m[0].numpy(), atol=1e-9)
    ref = Rotation.from_matrix(m.numpy()).as_rotvec()[0]
    if delta > 0:
        np.testing.assert_allclose(out, ref, atol=1e-6)
    else:
        assert min(np.abs(out - ref).max(), np.abs(out + ref).max()) < 1e-6


def test_matrix_to_rotvec_angle_range_and_round_trip():
    m = quat_to_matrix(_random_quats(300, seed=16))
    rv = matrix_to_rotvec(m)
    angle = rv.norm(dim=-1)
    assert (angle >= 0).all() and (angle <= math.pi + 1e-12).all()
    np.testing.assert_allclose(Rotation.from_rotvec(rv.numpy()).as_matrix(), m.numpy(), atol=1e-10)


# --- geodesic angle -----------------------------------------------------------------
def test_geodesic_angle_hand_computed():
    eye = torch.eye(3, dtype=DT)
    assert geodesic_angle(eye, _rot_z(math.pi / 2)).item() == pytest.approx(math.pi / 2, abs=1e-12)
    assert geodesic_angle(_rot_z(math.pi / 2), eye).item() == pytest.approx(math.pi / 2, abs=1e-12)
    assert geodesic_angle(eye, eye).item() == pytest.approx(0.0, abs=1e-7)
    assert geodesic_angle(eye, _rot_z(math.pi)).item() == pytest.approx(math.pi, abs=1e-7)
    assert geodesic_angle(_rot_z(0.3), _rot_z(1.0)).item() == pytest.approx(0.7, abs=1e-12)
    # Crossing -pi/pi: 170° and -170° about z are 20° apart.
    assert geodesic_angle(_rot_z(math.radians(170)), _rot_z(math.radians(-170))).item() == pytest.approx(
        math.radians(20), abs=1e-12
    )
    rx = axis_rotation(0, torch.tensor(math.pi / 2, dtype=DT))
    assert geodesic_angle(rx, _rot_z(math.pi / 2)).item() == pytest.approx(2 * math.pi / 3, abs=1e-12)


def test_geodesic_angle_matches_scipy_batched():
    a = quat_to_matrix(_random_quats(100, seed=17))
    b = quat_to_matrix(_random_quats(100, seed=18))
    out = geodesic_angle(a, b)
    assert out.shape == (100,)
    ra, rb = Rotation.from_matrix(a.numpy()), Rotation.from_matrix(b.numpy())
    np.testing.assert_allclose(out.numpy(), (ra.inv() * rb).magnitude(), atol=1e-7)
    torch.testing.assert_close(out, geodesic_angle(b, a), atol=1e-12, rtol=0)  # symmetric


def test_geodesic_angle_stays_finite_for_slightly_non_orthonormal_input():
    """float32 products can push the trace a hair past 3; the clamp keeps acos finite."""
    m = (quat_to_matrix(_random_quats(50, seed=19)) * (1 + 1e-6)).float()
    out = geodesic_angle(m, m)
    assert torch.isfinite(out).all()
    assert out.max().item() < 1e-2


def test_broadcast_products_equal_matmul():
    gen = torch.Generator().manual_seed(0)
    a, b = torch.randn(4, 5, 3, 3, generator=gen), torch.randn(4, 1, 3, 3, generator=gen)
    v = torch.randn(4, 5, 3, generator=gen)
    torch.testing.assert_close(mat_mul(a, b), a @ b)
    torch.testing.assert_close(mat_vec(a, v), (a @ v.unsqueeze(-1)).squeeze(-1))
    torch.testing.assert_close(vec_mat(v, b), (v.unsqueeze(-2) @ b).squeeze(-2))
