"""Residual actions → absolute PD joint targets (SPEC §6), as pure functions of batched tensors."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from src.mdp.rotations import mat_mul, mat_vec, matrix_to_euler_xyz, matrix_to_rotvec, rotvec_to_matrix, vec_mat

#: The hand's action, per group: where each group's residual sits in the 51 action dims. Names of
#: ``hand.action_groups`` (which groups the policy drives) and ``train.action_std`` (their noise).
#: ``wrist_translation_x`` is its first dim alone: the opening push under hand.wrist_action_frame=opening.
ACTION_GROUPS = {
    "wrist_translation": slice(0, 3),
    "wrist_rotation": slice(3, 6),
    "fingers": slice(6, 51),
    "wrist_translation_x": slice(0, 1),
}


def driven_action_mask(driven: Sequence[str], device=None) -> torch.Tensor:
    """(51,) True on the dims of the ``driven`` action groups: ``torch.where(mask, action, 0)`` gives
    every other group a zero residual. A held group keeps its residual base (the reference pose, or the
    current joints): the policy's outputs there move nothing, so its exploration there only adds
    noise to the returns."""
    mask = torch.zeros(51, dtype=torch.bool, device=device)
    for name in driven:
        mask[ACTION_GROUPS[name]] = True
    return mask


def cap_push(push: torch.Tensor, limit: float | None, cap: str = "clip") -> torch.Tensor:
    """The wrist push (N, 3), action units, bounded by ``limit`` (``hand.wrist_action_mode``): clipped
    to ±limit, or squashed to limit·tanh(push / limit), which is the push itself near 0 and keeps a
    slope everywhere; None: unbounded."""
    if limit is None:
        return push
    if cap == "tanh":
        return limit * torch.tanh(push / limit)
    return push.clamp(-limit, limit)


@dataclass(frozen=True)
class ActionScales:
    """Residual scales per unit action (the config's ``hand.action_scales``)."""

    wrist_translation: float  # m, around the reference wrist position
    wrist_rotation: float  # rad, around the current wrist angles
    fingers: float  # rad, around the current finger angles

    def row(self, dtype: torch.dtype = torch.float32, device=None) -> torch.Tensor:
        """(51,) each action dim's scale: wrist translation ×3, wrist rotation ×3, fingers ×45."""
        values = [self.wrist_translation] * 3 + [self.wrist_rotation] * 3 + [self.fingers] * 45
        return torch.tensor(values, dtype=dtype, device=device)


def wrist_target_root(
    wrist_pos_p: torch.Tensor,
    part_pos_w: torch.Tensor,
    part_rot_w: torch.Tensor,
    root_pos_w: torch.Tensor,
    root_rot_w: torch.Tensor,
) -> torch.Tensor:
    """Reference wrist position attached to the part's current pose, in the hand's root frame.

    wrist_pos_p (N, 3) in the part frame; part/root poses (N, 3) + (N, 3, 3) -> (N, 3).
    """
    wrist_w = part_pos_w + mat_vec(part_rot_w, wrist_pos_p)
    return vec_mat(wrist_w - root_pos_w, root_rot_w)


def opening_frame_w(point_w: torch.Tensor, axis_point_w: torch.Tensor, axis_dir_w: torch.Tensor) -> torch.Tensor:
    """(N, 3, 3) world frame at ``point_w`` (N, 3) whose columns are the direction the point moves when
    the part turns positively about the hinge (``axis_dir_w`` (N, 3) through ``axis_point_w``), the
    radial direction out of the hinge, and the hinge axis.

    The articulation-frame wrist action (``hand.wrist_action_frame: opening``) acts in it: +x opens
    the part, whatever the object, the reference or how far the part is open.
    """
    rel = point_w - axis_point_w
    radial = rel - (rel * axis_dir_w).sum(-1, keepdim=True) * axis_dir_w
    radial = radial / radial.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    tangent = torch.linalg.cross(axis_dir_w, radial)
    return torch.stack((tangent, radial, axis_dir_w), -1)


def residual_to_targets(
    action: torch.Tensor,
    q: torch.Tensor,
    wrist_target: torch.Tensor,
    lower: torch.Tensor,
    upper: torch.Tensor,
    scales: ActionScales,
) -> torch.Tensor:
    """action (N, 51) unclipped, q (N, 51), wrist_target (N, 3) -> PD targets (N, 51) clipped to limits.

    Fingers and wrist rotation are residuals on ``q[:, 3:]``: the *current* joints in the paper
    (SPEC §6), or the reference pose when the env is built with ``residual_base="reference"``.
    Wrist translation is a residual on the reference wrist attached to the moving part (wrist
    guidance).
    """
    offset = torch.cat((wrist_target, q[:, 3:]), -1)
    return residual_targets(offset, scales.row(action.dtype, action.device), action, lower, upper)


def residual_targets(
    offset: torch.Tensor, scale_row: torch.Tensor, action: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor
) -> torch.Tensor:
    """:func:`residual_to_targets` with its parts joined: ``offset`` (N, 51), what a zero residual
    aims at (the reference wrist, then the residual base's joints), plus ``scale_row`` (51,)
    (:meth:`ActionScales.row`) times ``action`` (N, 51), clipped to [``lower``, ``upper``] (51,)."""
    return torch.clamp(offset + scale_row * action, lower, upper)


def synthesis_wrist_targets(
    wrist_pos_w: torch.Tensor,
    wrist_rot_w: torch.Tensor,
    base_pos_w: torch.Tensor,
    base_rot_w: torch.Tensor,
    target_base_pos_w: torch.Tensor,
    target_base_rot_w: torch.Tensor,
    root_pos_w: torch.Tensor,
    root_rot_w: torch.Tensor,
    wrist_q: torch.Tensor,
    fraction_pos: torch.Tensor,
    fraction_rot: torch.Tensor,
) -> torch.Tensor:
    """Motion synthesis (SPEC §10): wrist PD targets (N, 6) that carry a held object toward its target pose.

    The hand is moved as if rigidly attached to the object: the transform that takes the base from
    its current pose (``base_*``, (N, 3) / (N, 3, 3)) to ``fraction`` of the way to its target is
    applied to the wrist pose (``wrist_*``, world). ``fraction_pos`` / ``fraction_rot`` (N,) ramp up
    over the synthesis stage (D-Grasp: min(1, 0.001·k) and min(1, 0.0005·k) after k steps), so each
    step asks for a share of the *remaining* error. Returns prismatic targets (root frame) and
    intrinsic x-y-z angles, unwrapped to the branch nearest ``wrist_q`` (N, 6), the current joints.
    """
    err_rot = mat_mul(target_base_rot_w, base_rot_w.transpose(-1, -2))
    step_rot = rotvec_to_matrix(fraction_rot[:, None] * matrix_to_rotvec(err_rot))
    wrist_pos_new = (
        base_pos_w
        + fraction_pos[:, None] * (target_base_pos_w - base_pos_w)
        + mat_vec(step_rot, wrist_pos_w - base_pos_w)
    )
    wrist_rot_new = mat_mul(step_rot, wrist_rot_w)
    return wrist_pose_to_joints(wrist_pos_new, wrist_rot_new, root_pos_w, root_rot_w, wrist_q)


def minimum_jerk(t: torch.Tensor) -> torch.Tensor:
    """The minimum-jerk time scaling s(t) = 10t³ − 15t⁴ + 6t⁵ of t (N,), clamped to [0, 1]: starts and
    ends at rest with zero acceleration."""
    t = t.clamp(0.0, 1.0)
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


def synthesis_profile_pose(
    start_pos_w: torch.Tensor,
    start_rot_w: torch.Tensor,
    target_pos_w: torch.Tensor,
    target_rot_w: torch.Tensor,
    progress: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Where motion synthesis wants the base now (``profile`` schedule): the pose ``minimum_jerk(progress)``
    (progress (N,) = stage time / duration) of the way from its pose at the stage's start (N, 3) /
    (N, 3, 3) to the target, along the straight line and the geodesic -> (N, 3), (N, 3, 3).

    With :func:`carried_wrist_pose` the carried object accelerates, cruises and brakes along a
    fixed path (peak acceleration 5.77 d / T² over a distance d in T), where the official ramp asks
    for a share of the remaining error that grows to all of it: a jump at the end that tosses a
    held object out of the hand.
    """
    s = minimum_jerk(progress)
    err_rot = mat_mul(target_rot_w, start_rot_w.transpose(-1, -2))
    rot = mat_mul(rotvec_to_matrix(s[:, None] * matrix_to_rotvec(err_rot)), start_rot_w)
    return start_pos_w + s[:, None] * (target_pos_w - start_pos_w), rot


def carried_wrist_pose(
    base_pos_w: torch.Tensor,
    base_rot_w: torch.Tensor,
    start_base_pos_w: torch.Tensor,
    start_base_rot_w: torch.Tensor,
    start_wrist_pos_w: torch.Tensor,
    start_wrist_rot_w: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The wrist pose (N, 3) / (N, 3, 3) that keeps the wrist where it stood relative to the base at the
    stage's start (``start_*``) when the base is at ``base_*`` (e.g. a :func:`synthesis_profile_pose`).

    Open loop in the object's actual pose: a held object that tilts or slips in the hand does not
    swing the wrist around it (a 1° tilt of the box under a 0.25 m lever would be a 4 mm lurch).
    """
    moved = mat_mul(base_rot_w, start_base_rot_w.transpose(-1, -2))
    return base_pos_w + mat_vec(moved, start_wrist_pos_w - start_base_pos_w), mat_mul(moved, start_wrist_rot_w)


def wrist_pose_to_joints(
    wrist_pos_w: torch.Tensor,
    wrist_rot_w: torch.Tensor,
    root_pos_w: torch.Tensor,
    root_rot_w: torch.Tensor,
    wrist_q: torch.Tensor,
) -> torch.Tensor:
    """A world wrist pose (N, 3) / (N, 3, 3) as the 6 wrist joints of a hand rooted at ``root_*``:
    prismatic x, y, z in the root frame, then intrinsic x-y-z angles unwrapped to the branch
    nearest the current joints ``wrist_q`` (N, ≥6) -> (N, 6)."""
    pos_root = vec_mat(wrist_pos_w - root_pos_w, root_rot_w)
    euler = matrix_to_euler_xyz(mat_mul(root_rot_w.transpose(-1, -2), wrist_rot_w))
    two_pi = 2 * torch.pi
    euler = euler + two_pi * torch.round((wrist_q[:, 3:6] - euler) / two_pi)
    return torch.cat((pos_root, euler), -1)
