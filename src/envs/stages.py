"""Stage plans: a task's episode as a sequence of stages, each driven by the policy, the motion
synthesis module or a script (``src.envs.step_math.CONTROL_*``).

The env advances every env on its own clock (``episode.stage_steps``) and calls the task's
``_on_enter_stage`` hook with the envs entering a stage, which rewrites their goal tensors (the
reward's base goal, the reference, the targets): a stage machine is data plus small hooks.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from src.mdp.rotations import mat_mul, matrix_to_rotvec, rotvec_to_matrix


@dataclass(frozen=True)
class Stage:
    name: str
    control: int  # CONTROL_POLICY | CONTROL_SYNTHESIS | CONTROL_SCRIPTED
    steps: int  # control steps before the next stage begins; the last stage lasts to the episode's end


def interpolate_pose(
    start_pos_w: torch.Tensor,
    start_rot_w: torch.Tensor,
    goal_pos_w: torch.Tensor,
    goal_rot_w: torch.Tensor,
    fraction: torch.Tensor,
    lift: torch.Tensor | float = 0.0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """A pose ``fraction`` (b,) of the way from start to goal ((b, 3), (b, 3, 3) each): straight in
    position plus ``lift`` (scalar or (b,)) · sin(π·fraction) in z, to pass over the object;
    geodesic in rotation."""
    f = fraction.clamp(0.0, 1.0)
    pos = start_pos_w + f[:, None] * (goal_pos_w - start_pos_w)
    bump = torch.as_tensor(lift, dtype=pos.dtype, device=pos.device) * torch.sin(torch.pi * f)
    pos = pos + torch.stack((torch.zeros_like(f), torch.zeros_like(f), bump), -1)
    step = rotvec_to_matrix(f[:, None] * matrix_to_rotvec(mat_mul(goal_rot_w, start_rot_w.transpose(-1, -2))))
    return pos, mat_mul(step, start_rot_w)
