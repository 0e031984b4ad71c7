"""ArtiGrasp-Grasp-v1: grasp the object with one or two hands, then carry it to a target pose."""

from __future__ import annotations

import torch
from mani_skill.utils.registration import register_env

from src.envs.defaults import episode_length
from src.envs.hand_object import HandObjectEnv
from src.envs.step_math import STAGE_GRASP, STAGE_SYNTHESIS


@register_env("ArtiGrasp-Grasp-v1", max_episode_steps=episode_length("grasp"))
class GraspEnv(HandObjectEnv):
    """Grasp references (conf/task/grasp.yaml): contacts with the whole object count, target angle 0.

    Stages: GRASP for ``grasp_steps`` control steps (the policy moves wrist and fingers), then, if
    the episode is longer, SYNTHESIS: the motion synthesis module drives the wrists toward the
    target base pose (reset option ``target_base_offset`` / ``target_base_pose``, else drawn from
    ``task.target_base``) while the policy keeps the fingers; the base goal of the reward hands
    over from the initial pose to the target. Success (Suc.G): the base is lifted more than
    ``success.lift_height`` above its start.
    """

    task_name = "grasp"
    episode_metrics = ("success", "max_lift", "lift_height", "position_error", "orientation_error", "base_displacement")

    def _advance_stages(self) -> None:
        if self.synthesis_steps <= 0:
            return
        ep = self.episode
        start = (ep.stage == STAGE_GRASP) & (ep.stage_steps >= self.grasp_steps)
        ep.set_stage(start, STAGE_SYNTHESIS, base_goal="target")

    def _success(self, step: dict) -> torch.Tensor:
        return step["lift_height"] > self.success_cfg["lift_height"]
