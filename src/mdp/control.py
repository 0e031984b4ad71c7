"""Residual actions → absolute PD joint targets (SPEC §6), as pure functions of batched tensors."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from src.mdp.rotations import mat_vec, vec_mat


@dataclass(frozen=True)
class ActionScales:
    wrist_translation: float = 0.001  # m per unit action, around the reference wrist position
    wrist_rotation: float = 0.01  # rad per unit action, around the current wrist angles
    fingers: float = 0.015  # rad per unit action, around the current finger angles


def wrist_target_root(wrist_pos_p: torch.Tensor, part_pos_w: torch.Tensor, part_rot_w: torch.Tensor,
                      root_pos_w: torch.Tensor, root_rot_w: torch.Tensor) -> torch.Tensor:
    """Reference wrist position attached to the part's current pose, in the hand's root frame.

    wrist_pos_p (N, 3) in the part frame; part/root poses (N, 3) + (N, 3, 3) -> (N, 3).
    """
    wrist_w = part_pos_w + mat_vec(part_rot_w, wrist_pos_p)
    return vec_mat(wrist_w - root_pos_w, root_rot_w)


def residual_to_targets(action: torch.Tensor, q: torch.Tensor, wrist_target: torch.Tensor,
                        lower: torch.Tensor, upper: torch.Tensor, scales: ActionScales) -> torch.Tensor:
    """action (N, 51) unclipped, q (N, 51), wrist_target (N, 3) -> PD targets (N, 51) clipped to limits.

    Fingers and wrist rotation are residuals on ``q[:, 3:]``: the *current* joints in the paper
    (SPEC §6), or the reference pose when the env is built with ``residual_base="reference"``.
    Wrist translation is a residual on the reference wrist attached to the moving part (wrist
    guidance).
    """
    target = torch.cat(
        (
            wrist_target + scales.wrist_translation * action[:, 0:3],
            q[:, 3:6] + scales.wrist_rotation * action[:, 3:6],
            q[:, 6:] + scales.fingers * action[:, 6:],
        ),
        dim=-1,
    )
    return torch.maximum(torch.minimum(target, upper), lower)
