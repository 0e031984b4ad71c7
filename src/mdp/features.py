"""Features Φ(s, D) = (H, O, G) per hand (SPEC §5), as pure functions of batched tensors.

The env gathers a :class:`HandState`, an :class:`ObjectState` and a :class:`HandGoal` per hand and
calls :func:`hand_object_features`. Frames: ``_w`` world, ``_p`` the manipulated part, ``_h`` the
wrist (palm) frame. Layout (276 with articulation features, 267 without):

====  ==========================================================  =====
rows  content                                                     dims
====  ==========================================================  =====
H     finger angles q, finger velocities q̇                        45+45
H     contact impulse per link (N·s, one substep)                 16
H     wrist linear / angular velocity in the part frame           3+3
O     part origin relative to the wrist (wrist frame)             3
O     part linear / angular velocity minus the wrist's (wrist fr.) 3+3
O     I_art: axis direction, wrist→axis vector, distance,         3+3+1
      m_art, m_base (omitted when ``articulation=False``)         +1+1
O     articulation angle ω and its velocity                       1+1
G     wrist rotation error (rotation vector, wrist frame),        3+45
      finger angle error q̄ − q
G     keypoint error x̄ − x for 21 keypoints (wrist frame)         63
G     target contacts c̄ and c̄ − c                                 16+16
G     articulation angle error ω̄ − ω                               1
====  ==========================================================  =====
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from src.mdp.rotations import mat_mul, mat_vec, matrix_to_rotvec, vec_mat

FEATURE_DIM = 276
ARTICULATION_FEATURE_DIM = 9


def _layout(articulation: bool) -> dict[str, slice]:
    sizes = [
        ("finger_q", 45),
        ("finger_qd", 45),
        ("contact_impulse", 16),
        ("wrist_linvel_p", 3),
        ("wrist_angvel_p", 3),
        ("part_pos_h", 3),
        ("part_linvel_h", 3),
        ("part_angvel_h", 3),
    ]
    if articulation:
        sizes += [("axis_dir_h", 3), ("wrist_to_axis_h", 3), ("axis_distance", 1), ("mass_part", 1), ("mass_base", 1)]
    sizes += [
        ("angle", 1),
        ("angle_vel", 1),
        ("wrist_rotation_error_h", 3),
        ("finger_q_error", 45),
        ("keypoint_error_h", 63),
        ("target_contacts", 16),
        ("contact_error", 16),
        ("angle_error", 1),
    ]
    out, start = {}, 0
    for name, size in sizes:
        out[name] = slice(start, start + size)
        start += size
    return out


#: Where each named block of Φ sits in the feature vector (the table above), with and without I_art:
#: ``obs[:, FEATURE_SLICES["angle_error"]]`` is ω̄ − ω. Controllers that read the observation
#: (``src.eval.scripted``) and tests use these instead of literal indices.
FEATURE_SLICES = _layout(True)
FEATURE_SLICES_NO_ART = _layout(False)


@dataclass
class HandState:
    """Simulated state of one hand, batched over N envs."""

    q: torch.Tensor  # (N, 51) joint angles
    qd: torch.Tensor  # (N, 51) joint velocities
    wrist_pos_w: torch.Tensor  # (N, 3)
    wrist_rot_w: torch.Tensor  # (N, 3, 3)
    wrist_linvel_w: torch.Tensor  # (N, 3)
    wrist_angvel_w: torch.Tensor  # (N, 3)
    keypoints_w: torch.Tensor  # (N, 21, 3)
    contact_impulse: torch.Tensor  # (N, 16) impulse magnitude per link with the manipulated object


@dataclass
class ObjectState:
    """Simulated state of the articulated object; ``part`` is the part the hand acts on."""

    part_pos_w: torch.Tensor  # (N, 3)
    part_rot_w: torch.Tensor  # (N, 3, 3)
    part_linvel_w: torch.Tensor  # (N, 3)
    part_angvel_w: torch.Tensor  # (N, 3)
    base_pos_w: torch.Tensor  # (N, 3)
    base_linvel_w: torch.Tensor  # (N, 3)
    base_angvel_w: torch.Tensor  # (N, 3)
    angle: torch.Tensor  # (N,)
    angle_vel: torch.Tensor  # (N,)
    axis_dir_w: torch.Tensor  # (N, 3) unit hinge direction
    axis_point_w: torch.Tensor  # (N, 3) a point on the hinge
    mass_part: torch.Tensor  # (N,)
    mass_base: torch.Tensor  # (N,)


@dataclass
class HandGoal:
    """A reference made concrete for one hand: goals in the part frame."""

    finger_q: torch.Tensor  # (N, 45)
    wrist_rot_p: torch.Tensor  # (N, 3, 3)
    keypoints_p: torch.Tensor  # (N, 21, 3)
    contacts: torch.Tensor  # (N, 16) 0/1
    angle: torch.Tensor  # (N,)


def to_local(vec_w: torch.Tensor, rot_w: torch.Tensor) -> torch.Tensor:
    """Express world vectors (N, ..., 3) in the frame with rotation rot_w (N, 3, 3)."""
    shape = vec_w.shape
    flat = vec_w.reshape(shape[0], -1, 3)
    return vec_mat(flat, rot_w.unsqueeze(1)).reshape(shape)


def points_to_local(points_w: torch.Tensor, frame_pos_w: torch.Tensor, frame_rot_w: torch.Tensor) -> torch.Tensor:
    """Points (N, K, 3) in world -> frame (pos (N, 3), rot (N, 3, 3))."""
    return to_local(points_w - frame_pos_w[:, None, :], frame_rot_w)


def contact_flags(contact_impulse: torch.Tensor, threshold: float = 0.0) -> torch.Tensor:
    """(N, 16) impulses -> (N, 16) float 0/1 flags (1 where the link touches)."""
    return (contact_impulse > threshold).to(contact_impulse.dtype)


def hand_features(hand: HandState, part_rot_w: torch.Tensor) -> torch.Tensor:
    """H: (N, 112) = q (45), q̇ (45), impulses (16), wrist twist in the part frame (6)."""
    return torch.cat(
        (
            hand.q[:, 6:],
            hand.qd[:, 6:],
            hand.contact_impulse,
            to_local(hand.wrist_linvel_w, part_rot_w),
            to_local(hand.wrist_angvel_w, part_rot_w),
        ),
        dim=-1,
    )


def object_features(hand: HandState, obj: ObjectState) -> torch.Tensor:
    """O without I_art: (N, 9) part position and relative twist in the wrist frame."""
    rot = hand.wrist_rot_w
    return torch.cat(
        (
            to_local(obj.part_pos_w - hand.wrist_pos_w, rot),
            to_local(obj.part_linvel_w - hand.wrist_linvel_w, rot),
            to_local(obj.part_angvel_w - hand.wrist_angvel_w, rot),
        ),
        dim=-1,
    )


def articulation_features(hand: HandState, obj: ObjectState) -> torch.Tensor:
    """I_art: (N, 9) = axis direction, wrist→axis vector (to its closest point), distance, m_art, m_base.

    All vectors are in the wrist frame; the axis comes from the simulator (not hard-coded), so objects
    whose hinge is not the base's z axis are handled too.
    """
    u = obj.axis_dir_w
    rel = hand.wrist_pos_w - obj.axis_point_w
    foot = obj.axis_point_w + (rel * u).sum(-1, keepdim=True) * u
    wrist_to_axis_w = foot - hand.wrist_pos_w
    return torch.cat(
        (
            to_local(u, hand.wrist_rot_w),
            to_local(wrist_to_axis_w, hand.wrist_rot_w),
            wrist_to_axis_w.norm(dim=-1, keepdim=True),
            obj.mass_part[:, None],
            obj.mass_base[:, None],
        ),
        dim=-1,
    )


def wrist_rotation_error(hand: HandState, obj: ObjectState, goal: HandGoal) -> torch.Tensor:
    """(N, 3) rotation vector from the current to the goal wrist orientation, in the wrist frame."""
    wrist_rot_p = mat_mul(obj.part_rot_w.transpose(-1, -2), hand.wrist_rot_w)
    return matrix_to_rotvec(mat_mul(wrist_rot_p.transpose(-1, -2), goal.wrist_rot_p))


def keypoint_error_p(hand: HandState, obj: ObjectState, goal: HandGoal) -> torch.Tensor:
    """(N, 21, 3) goal minus current keypoints, both in the part frame."""
    return goal.keypoints_p - points_to_local(hand.keypoints_w, obj.part_pos_w, obj.part_rot_w)


def goal_features(
    hand: HandState,
    obj: ObjectState,
    goal: HandGoal,
    rot_err: torch.Tensor | None = None,
    kp_err_p: torch.Tensor | None = None,
) -> torch.Tensor:
    """G: (N, 144) = wrist rotation + finger errors (48), keypoint errors (63), c̄ and c̄ − c (32), ω̄ − ω (1).

    ``rot_err`` (N, 3) and ``kp_err_p`` (N, 21, 3) may be passed when already computed (the reward
    uses them too).
    """
    n = hand.q.shape[0]
    if rot_err is None:
        rot_err = wrist_rotation_error(hand, obj, goal)
    if kp_err_p is None:
        kp_err_p = keypoint_error_p(hand, obj, goal)
    kp_err_w = mat_vec(obj.part_rot_w.unsqueeze(1), kp_err_p)
    kp_err_h = to_local(kp_err_w, hand.wrist_rot_w).reshape(n, -1)
    return torch.cat(
        (
            rot_err,
            goal.finger_q - hand.q[:, 6:],
            kp_err_h,
            goal.contacts,
            goal.contacts - contact_flags(hand.contact_impulse),
            (goal.angle - obj.angle)[:, None],
        ),
        dim=-1,
    )


def hand_object_features(
    hand: HandState,
    obj: ObjectState,
    goal: HandGoal,
    articulation: bool = True,
    rot_err: torch.Tensor | None = None,
    kp_err_p: torch.Tensor | None = None,
) -> torch.Tensor:
    """Φ for one hand: (N, 276), or (N, 267) with ``articulation=False`` (ablation "w/o art. features")."""
    parts = [hand_features(hand, obj.part_rot_w), object_features(hand, obj)]
    if articulation:
        parts.append(articulation_features(hand, obj))
    parts += [torch.stack((obj.angle, obj.angle_vel), -1), goal_features(hand, obj, goal, rot_err, kp_err_p)]
    return torch.cat(parts, dim=-1)


def feature_dim(articulation: bool = True) -> int:
    return FEATURE_DIM if articulation else FEATURE_DIM - ARTICULATION_FEATURE_DIM
