"""Hand–object features Φ(s, D) (src.mdp.features): layout, frames and hand-computed cases."""

from __future__ import annotations

import math

import pytest
import torch
from scipy.spatial.transform import Rotation

from src.mdp.features import (
    ARTICULATION_FEATURE_DIM,
    FEATURE_DIM,
    HandGoal,
    HandState,
    ObjectState,
    articulation_features,
    contact_flags,
    feature_dim,
    goal_features,
    hand_features,
    hand_object_features,
    keypoint_error_p,
    object_features,
    points_to_local,
    to_local,
    wrist_rotation_error,
)
from src.mdp.rotations import axis_rotation, euler_xyz_to_matrix, quat_to_matrix

N = 2

# Offsets into the full feature vector (articulation features on).
H_Q, H_QD, H_IMP, H_LIN, H_ANG = slice(0, 45), slice(45, 90), slice(90, 106), slice(106, 109), slice(109, 112)
O_POS, O_LIN, O_ANG = slice(112, 115), slice(115, 118), slice(118, 121)
A_DIR, A_VEC, A_DIST, A_MPART, A_MBASE = slice(121, 124), slice(124, 127), 127, 128, 129
ANGLE, ANGLE_VEL = 130, 131
G_ROT, G_FING, G_KP, G_C, G_DC, G_ANGLE = (
    slice(132, 135),
    slice(135, 180),
    slice(180, 243),
    slice(243, 259),
    slice(259, 275),
    275,
)


def rz(angle: float, n: int = N) -> torch.Tensor:
    return axis_rotation(2, torch.full((n,), angle))


def rx(angle: float, n: int = N) -> torch.Tensor:
    return axis_rotation(0, torch.full((n,), angle))


def vec(x, y, z, n: int = N) -> torch.Tensor:
    return torch.tensor([x, y, z], dtype=torch.float32).expand(n, 3).clone()


def make_hand(**kw) -> HandState:
    d = dict(
        q=torch.zeros(N, 51),
        qd=torch.zeros(N, 51),
        wrist_pos_w=torch.zeros(N, 3),
        wrist_rot_w=torch.eye(3).expand(N, 3, 3).clone(),
        wrist_linvel_w=torch.zeros(N, 3),
        wrist_angvel_w=torch.zeros(N, 3),
        keypoints_w=torch.zeros(N, 21, 3),
        contact_impulse=torch.zeros(N, 16),
    )
    d.update(kw)
    return HandState(**d)


def make_obj(**kw) -> ObjectState:
    d = dict(
        part_pos_w=torch.zeros(N, 3),
        part_rot_w=torch.eye(3).expand(N, 3, 3).clone(),
        part_linvel_w=torch.zeros(N, 3),
        part_angvel_w=torch.zeros(N, 3),
        base_pos_w=torch.zeros(N, 3),
        base_linvel_w=torch.zeros(N, 3),
        base_angvel_w=torch.zeros(N, 3),
        angle=torch.zeros(N),
        angle_vel=torch.zeros(N),
        axis_dir_w=vec(0.0, 0.0, 1.0),
        axis_point_w=torch.zeros(N, 3),
        mass_part=torch.full((N,), 0.5),
        mass_base=torch.full((N,), 2.0),
    )
    d.update(kw)
    return ObjectState(**d)


def make_goal(**kw) -> HandGoal:
    d = dict(
        finger_q=torch.zeros(N, 45),
        wrist_rot_p=torch.eye(3).expand(N, 3, 3).clone(),
        keypoints_p=torch.zeros(N, 21, 3),
        contacts=torch.zeros(N, 16),
        angle=torch.zeros(N),
    )
    d.update(kw)
    return HandGoal(**d)


def random_state(seed: int = 0):
    g = torch.Generator().manual_seed(seed)

    def r(*shape):
        return torch.randn(*shape, generator=g)

    def rot():
        return quat_to_matrix(r(N, 4))

    axis = r(N, 3)
    hand = make_hand(
        q=r(N, 51),
        qd=r(N, 51),
        wrist_pos_w=r(N, 3),
        wrist_rot_w=rot(),
        wrist_linvel_w=r(N, 3),
        wrist_angvel_w=r(N, 3),
        keypoints_w=r(N, 21, 3),
        contact_impulse=(r(N, 16) > 0).float() * r(N, 16).abs(),
    )
    obj = make_obj(
        part_pos_w=r(N, 3),
        part_rot_w=rot(),
        part_linvel_w=r(N, 3),
        part_angvel_w=r(N, 3),
        base_pos_w=r(N, 3),
        base_linvel_w=r(N, 3),
        base_angvel_w=r(N, 3),
        angle=r(N),
        angle_vel=r(N),
        axis_dir_w=axis / axis.norm(dim=-1, keepdim=True),
        axis_point_w=r(N, 3),
        mass_part=r(N).abs(),
        mass_base=r(N).abs(),
    )
    goal = make_goal(
        finger_q=r(N, 45), wrist_rot_p=rot(), keypoints_p=r(N, 21, 3), contacts=(r(N, 16) > 0).float(), angle=r(N)
    )
    return hand, obj, goal


# --- layout -------------------------------------------------------------------------
def test_feature_dims():
    assert FEATURE_DIM == 276 and ARTICULATION_FEATURE_DIM == 9
    assert feature_dim() == 276 and feature_dim(True) == 276 and feature_dim(articulation=False) == 267
    hand, obj, goal = random_state()
    assert hand_object_features(hand, obj, goal).shape == (N, 276)
    assert hand_object_features(hand, obj, goal, articulation=False).shape == (N, 267)
    assert hand_features(hand, obj.part_rot_w).shape == (N, 112)
    assert object_features(hand, obj).shape == (N, 9)
    assert articulation_features(hand, obj).shape == (N, ARTICULATION_FEATURE_DIM)
    assert goal_features(hand, obj, goal).shape == (N, 144)


def test_layout_is_h_o_art_angle_g():
    hand, obj, goal = random_state(1)
    full = hand_object_features(hand, obj, goal)
    torch.testing.assert_close(full[:, :112], hand_features(hand, obj.part_rot_w))
    torch.testing.assert_close(full[:, 112:121], object_features(hand, obj))
    torch.testing.assert_close(full[:, 121:130], articulation_features(hand, obj))
    torch.testing.assert_close(full[:, ANGLE], obj.angle)
    torch.testing.assert_close(full[:, ANGLE_VEL], obj.angle_vel)
    torch.testing.assert_close(full[:, 132:], goal_features(hand, obj, goal))


def test_ablation_drops_exactly_the_articulation_block():
    hand, obj, goal = random_state(2)
    full = hand_object_features(hand, obj, goal)
    ablated = hand_object_features(hand, obj, goal, articulation=False)
    torch.testing.assert_close(ablated, torch.cat((full[:, :121], full[:, 130:]), -1))


def test_layout_slices_carry_the_named_quantities():
    hand, obj, goal = random_state(3)
    full = hand_object_features(hand, obj, goal)
    torch.testing.assert_close(full[:, H_Q], hand.q[:, 6:])
    torch.testing.assert_close(full[:, H_QD], hand.qd[:, 6:])
    torch.testing.assert_close(full[:, H_IMP], hand.contact_impulse)
    torch.testing.assert_close(full[:, A_MPART], obj.mass_part)
    torch.testing.assert_close(full[:, A_MBASE], obj.mass_base)
    torch.testing.assert_close(full[:, G_FING], goal.finger_q - hand.q[:, 6:])
    torch.testing.assert_close(full[:, G_C], goal.contacts)
    torch.testing.assert_close(full[:, G_ANGLE], goal.angle - obj.angle)
    assert torch.isfinite(full).all()


# --- frames ----------------------------------------------------------------------------
def test_to_local_with_a_90_degree_rotation():
    rot = rz(math.pi / 2)  # frame x axis = world y
    out = to_local(vec(1.0, 0.0, 0.0), rot)
    torch.testing.assert_close(out, vec(0.0, -1.0, 0.0), atol=1e-6, rtol=0)
    torch.testing.assert_close(to_local(vec(0.0, 1.0, 0.0), rot), vec(1.0, 0.0, 0.0), atol=1e-6, rtol=0)
    torch.testing.assert_close(to_local(vec(0.0, 0.0, 2.0), rot), vec(0.0, 0.0, 2.0), atol=1e-6, rtol=0)
    # Different rotations per env are not mixed up.
    rots = torch.stack((rz(math.pi / 2, 1)[0], rx(math.pi / 2, 1)[0]))
    torch.testing.assert_close(
        to_local(vec(0.0, 1.0, 0.0), rots), torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]), atol=1e-6, rtol=0
    )


def test_to_local_keeps_extra_dims_and_is_rt_v():
    g = torch.Generator().manual_seed(4)
    rot = quat_to_matrix(torch.randn(N, 4, generator=g))
    v = torch.randn(N, 5, 3, generator=g)
    out = to_local(v, rot)
    assert out.shape == (N, 5, 3)
    expected = torch.einsum("nji,nkj->nki", rot, v)  # R^T v
    torch.testing.assert_close(out, expected, atol=1e-6, rtol=0)


def test_points_to_local_with_a_90_degree_rotation():
    frame_pos = vec(1.0, 0.0, 0.0)
    frame_rot = rz(math.pi / 2)
    points = torch.tensor([[1.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 3.0]]).expand(N, 3, 3)
    out = points_to_local(points, frame_pos, frame_rot)
    expected = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.0, 3.0]]).expand(N, 3, 3)
    torch.testing.assert_close(out, expected, atol=1e-6, rtol=0)


def test_contact_flags():
    imp = torch.tensor([[0.0, 1e-6, 0.5, -0.1]])
    torch.testing.assert_close(contact_flags(imp), torch.tensor([[0.0, 1.0, 1.0, 0.0]]))
    torch.testing.assert_close(contact_flags(imp, threshold=0.1), torch.tensor([[0.0, 0.0, 1.0, 0.0]]))
    assert contact_flags(imp).dtype == imp.dtype


# --- hand-computed cases -------------------------------------------------------------------
def test_wrist_to_axis_vector_and_distance_hand_computed():
    hand = make_hand(wrist_pos_w=vec(0.1, 0.0, 0.0))
    obj = make_obj(axis_dir_w=vec(0.0, 0.0, 1.0), axis_point_w=torch.zeros(N, 3))
    art = articulation_features(hand, obj)
    torch.testing.assert_close(art[:, 0:3], vec(0.0, 0.0, 1.0))
    torch.testing.assert_close(art[:, 3:6], vec(-0.1, 0.0, 0.0), atol=1e-7, rtol=0)
    torch.testing.assert_close(art[:, 6], torch.full((N,), 0.1), atol=1e-7, rtol=0)
    torch.testing.assert_close(art[:, 7], torch.full((N,), 0.5))
    torch.testing.assert_close(art[:, 8], torch.full((N,), 2.0))


def test_wrist_to_axis_uses_the_closest_point_not_the_axis_point():
    """The stored point on the hinge can be anywhere along it; the foot of the perpendicular is used."""
    hand = make_hand(wrist_pos_w=vec(0.1, 0.0, 0.3))
    obj = make_obj(axis_dir_w=vec(0.0, 0.0, -1.0), axis_point_w=vec(0.0, 0.0, 5.0))
    art = articulation_features(hand, obj)
    torch.testing.assert_close(art[:, 3:6], vec(-0.1, 0.0, 0.0), atol=1e-6, rtol=0)
    torch.testing.assert_close(art[:, 6], torch.full((N,), 0.1), atol=1e-6, rtol=0)
    # A hinge along x through (0, 1, 0): foot (0.3, 1, 0) from the wrist (0.3, 0, 0.2).
    hand = make_hand(wrist_pos_w=vec(0.3, 0.0, 0.2))
    obj = make_obj(axis_dir_w=vec(1.0, 0.0, 0.0), axis_point_w=vec(0.0, 1.0, 0.0))
    art = articulation_features(hand, obj)
    torch.testing.assert_close(art[:, 3:6], vec(0.0, 1.0, -0.2), atol=1e-6, rtol=0)
    torch.testing.assert_close(art[:, 6], torch.full((N,), math.sqrt(1.04)), atol=1e-6, rtol=0)


def test_articulation_vectors_are_in_the_wrist_frame():
    hand = make_hand(wrist_pos_w=vec(0.1, 0.0, 0.0), wrist_rot_w=rz(math.pi / 2))
    obj = make_obj(axis_dir_w=vec(1.0, 0.0, 0.0), axis_point_w=vec(0.0, 0.2, 0.0))
    art = articulation_features(hand, obj)
    # axis +x (world) = -y (wrist); wrist→axis (0, 0.2, 0) world = (0.2, 0, 0) wrist.
    torch.testing.assert_close(art[:, 0:3], vec(0.0, -1.0, 0.0), atol=1e-6, rtol=0)
    torch.testing.assert_close(art[:, 3:6], vec(0.2, 0.0, 0.0), atol=1e-6, rtol=0)
    torch.testing.assert_close(art[:, 6], torch.full((N,), 0.2), atol=1e-6, rtol=0)


def test_hand_features_wrist_twist_in_the_part_frame():
    hand = make_hand(wrist_linvel_w=vec(1.0, 0.0, 0.0), wrist_angvel_w=vec(0.0, 2.0, 0.0))
    h = hand_features(hand, rz(math.pi / 2))
    torch.testing.assert_close(h[:, 106:109], vec(0.0, -1.0, 0.0), atol=1e-6, rtol=0)
    torch.testing.assert_close(h[:, 109:112], vec(2.0, 0.0, 0.0), atol=1e-6, rtol=0)


def test_object_features_hand_computed():
    hand = make_hand(
        wrist_pos_w=vec(1.0, 0.0, 0.0),
        wrist_rot_w=rz(math.pi / 2),
        wrist_linvel_w=vec(0.1, 0.0, 0.0),
        wrist_angvel_w=vec(0.0, 0.0, 1.0),
    )
    obj = make_obj(part_pos_w=vec(1.0, 2.0, 0.0), part_linvel_w=vec(0.1, 0.3, 0.0), part_angvel_w=vec(0.0, 0.0, 1.5))
    o = object_features(hand, obj)
    torch.testing.assert_close(o[:, 0:3], vec(2.0, 0.0, 0.0), atol=1e-6, rtol=0)  # (0, 2, 0) world -> wrist x
    torch.testing.assert_close(o[:, 3:6], vec(0.3, 0.0, 0.0), atol=1e-6, rtol=0)
    torch.testing.assert_close(o[:, 6:9], vec(0.0, 0.0, 0.5), atol=1e-6, rtol=0)


def _hand_at_goal(seed: int = 5):
    """A hand whose wrist, fingers and keypoints sit exactly on the goal, with a moved, rotated part."""
    g = torch.Generator().manual_seed(seed)
    part_pos = torch.randn(N, 3, generator=g)
    part_rot = quat_to_matrix(torch.randn(N, 4, generator=g))
    wrist_rot_p = quat_to_matrix(torch.randn(N, 4, generator=g))
    kp_p = torch.randn(N, 21, 3, generator=g) * 0.1
    q = torch.randn(N, 51, generator=g)
    hand = make_hand(
        q=q,
        wrist_rot_w=part_rot @ wrist_rot_p,
        wrist_pos_w=part_pos + kp_p[:, 0] @ part_rot.transpose(-1, -2),
        keypoints_w=part_pos[:, None] + kp_p @ part_rot.transpose(-1, -2),
        contact_impulse=torch.tensor([1.0, 0.0] * 8).expand(N, 16).clone(),
    )
    obj = make_obj(part_pos_w=part_pos, part_rot_w=part_rot, angle=torch.full((N,), 0.4))
    goal = make_goal(
        finger_q=q[:, 6:].clone(),
        wrist_rot_p=wrist_rot_p,
        keypoints_p=kp_p,
        contacts=torch.tensor([1.0, 0.0] * 8).expand(N, 16).clone(),
        angle=torch.full((N,), 0.4),
    )
    return hand, obj, goal


def test_keypoint_error_zero_at_the_goal():
    hand, obj, goal = _hand_at_goal()
    torch.testing.assert_close(keypoint_error_p(hand, obj, goal), torch.zeros(N, 21, 3), atol=1e-5, rtol=0)


def test_goal_features_all_zero_at_the_goal():
    hand, obj, goal = _hand_at_goal(6)
    g = goal_features(hand, obj, goal)
    torch.testing.assert_close(g[:, 0:3], torch.zeros(N, 3), atol=1e-3, rtol=0)  # rotvec: float32 near identity
    torch.testing.assert_close(g[:, 3:48], torch.zeros(N, 45))
    torch.testing.assert_close(g[:, 48:111], torch.zeros(N, 63), atol=1e-5, rtol=0)
    torch.testing.assert_close(g[:, 127:143], torch.zeros(N, 16))  # c̄ − c
    torch.testing.assert_close(g[:, 143], torch.zeros(N))


def test_keypoint_error_hand_computed_in_part_and_wrist_frames():
    """Part rotated 90° about z, wrist rotated 90° about x; the hand sits 1 cm short along world x."""
    part_rot = rz(math.pi / 2)
    wrist_rot = rx(math.pi / 2)
    kp_w = torch.zeros(N, 21, 3)
    kp_w[:, :, 0] = -0.01
    hand = make_hand(keypoints_w=kp_w, wrist_rot_w=wrist_rot)
    obj = make_obj(part_rot_w=part_rot)
    goal = make_goal(wrist_rot_p=part_rot.transpose(-1, -2) @ wrist_rot)  # no rotation error
    err_p = keypoint_error_p(hand, obj, goal)
    # goal − current = +0.01 world x = −0.01 part y.
    torch.testing.assert_close(err_p, torch.tensor([0.0, -0.01, 0.0]).expand(N, 21, 3), atol=1e-7, rtol=0)
    g = goal_features(hand, obj, goal)
    # +0.01 world x is +0.01 wrist x (Rx leaves x alone).
    torch.testing.assert_close(
        g[:, 48:111].reshape(N, 21, 3), torch.tensor([0.01, 0.0, 0.0]).expand(N, 21, 3), atol=1e-7, rtol=0
    )
    torch.testing.assert_close(g[:, 0:3], torch.zeros(N, 3), atol=1e-3, rtol=0)


def test_wrist_rotation_error_in_the_wrist_frame():
    part_rot = rz(0.8)
    wrist_rot_w = part_rot @ rx(math.pi / 2)
    hand = make_hand(wrist_rot_w=wrist_rot_w)
    obj = make_obj(part_rot_w=part_rot)
    goal = make_goal(wrist_rot_p=rx(math.pi / 2) @ rz(0.3))  # 0.3 rad more about the wrist's own z
    torch.testing.assert_close(wrist_rotation_error(hand, obj, goal), vec(0.0, 0.0, 0.3), atol=1e-5, rtol=0)
    # Applying the error (in the wrist frame) reaches the goal orientation in the world.
    e = torch.tensor([[0.2, -0.4, 0.6]]).expand(N, 3)
    goal = make_goal(wrist_rot_p=rx(math.pi / 2) @ euler_xyz_to_matrix(e))
    rv = wrist_rotation_error(hand, obj, goal)
    delta = torch.as_tensor(Rotation.from_rotvec(rv.numpy()).as_matrix(), dtype=torch.float32)
    torch.testing.assert_close(wrist_rot_w @ delta, part_rot @ goal.wrist_rot_p, atol=1e-5, rtol=0)


def test_goal_contact_features_are_target_and_target_minus_current():
    target = torch.zeros(N, 16)
    target[:, [0, 2, 5]] = 1.0
    imp = torch.zeros(N, 16)
    imp[:, 0], imp[:, 1] = 0.5, 0.2  # touching: palm (a target) and index1 (not a target)
    hand = make_hand(contact_impulse=imp)
    g = goal_features(hand, make_obj(), make_goal(contacts=target))
    torch.testing.assert_close(g[:, 111:127], target)
    expected = torch.zeros(N, 16)
    expected[:, 1] = -1.0  # touching, not wanted
    expected[:, [2, 5]] = 1.0  # wanted, not touching
    torch.testing.assert_close(g[:, 127:143], expected)
    full = hand_object_features(hand, make_obj(), make_goal(contacts=target))
    torch.testing.assert_close(full[:, G_C], target)
    torch.testing.assert_close(full[:, G_DC], expected)


def test_angle_features():
    obj = make_obj(angle=torch.tensor([0.2, -0.1]), angle_vel=torch.tensor([1.0, 2.0]))
    full = hand_object_features(make_hand(), obj, make_goal(angle=torch.tensor([1.0, 0.5])))
    torch.testing.assert_close(full[:, ANGLE], torch.tensor([0.2, -0.1]))
    torch.testing.assert_close(full[:, ANGLE_VEL], torch.tensor([1.0, 2.0]))
    torch.testing.assert_close(full[:, G_ANGLE], torch.tensor([0.8, 0.6]))


@pytest.mark.parametrize("articulation", [True, False])
def test_features_invariant_to_a_global_rigid_motion(articulation):
    """Moving and turning the whole scene (hand, object, hinge) changes no feature."""
    hand, obj, goal = random_state(7)
    g = torch.Generator().manual_seed(8)
    rot = quat_to_matrix(torch.randn(4, generator=g)).expand(N, 3, 3)
    shift = torch.randn(3, generator=g).expand(N, 3)

    def move_p(p):
        if p.dim() == 3:
            return p @ rot.transpose(-1, -2) + shift[:, None, :]
        return (rot @ p[..., None])[..., 0] + shift

    def turn(v):
        return (rot @ v[..., None])[..., 0]

    hand2 = make_hand(
        q=hand.q,
        qd=hand.qd,
        wrist_pos_w=move_p(hand.wrist_pos_w),
        wrist_rot_w=rot @ hand.wrist_rot_w,
        wrist_linvel_w=turn(hand.wrist_linvel_w),
        wrist_angvel_w=turn(hand.wrist_angvel_w),
        keypoints_w=move_p(hand.keypoints_w),
        contact_impulse=hand.contact_impulse,
    )
    obj2 = make_obj(
        part_pos_w=move_p(obj.part_pos_w),
        part_rot_w=rot @ obj.part_rot_w,
        part_linvel_w=turn(obj.part_linvel_w),
        part_angvel_w=turn(obj.part_angvel_w),
        base_pos_w=move_p(obj.base_pos_w),
        base_linvel_w=turn(obj.base_linvel_w),
        base_angvel_w=turn(obj.base_angvel_w),
        angle=obj.angle,
        angle_vel=obj.angle_vel,
        axis_dir_w=turn(obj.axis_dir_w),
        axis_point_w=move_p(obj.axis_point_w),
        mass_part=obj.mass_part,
        mass_base=obj.mass_base,
    )
    a = hand_object_features(hand, obj, goal, articulation)
    b = hand_object_features(hand2, obj2, goal, articulation)
    torch.testing.assert_close(b, a, atol=1e-4, rtol=1e-4)
