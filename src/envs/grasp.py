"""ArtiGrasp-Grasp-v1: grasp the object with one or two hands, then carry it to a target pose."""

from __future__ import annotations

import torch
from mani_skill.utils.registration import register_env

from src.config.schema import GraspTask
from src.envs.hand_object import HandObjectEnv
from src.envs.stages import Stage
from src.envs.step_math import CONTROL_POLICY, CONTROL_SYNTHESIS, STAGE_SYNTHESIS


@register_env("ArtiGrasp-Grasp-v1", max_episode_steps=GraspTask.episode_length)
class GraspEnv(HandObjectEnv):
    """Grasp references (task=grasp, src.config.schema.GraspTask): contacts with the whole object count, target angle 0.

    Stages: GRASP for ``grasp_steps`` control steps (the policy moves wrist and fingers), then, if
    the episode is longer, SYNTHESIS: the motion synthesis module drives the wrists toward the
    target base pose (reset option ``target_base_offset`` / ``target_base_pose``, else drawn from
    ``task.target_base``) while the policy keeps the fingers; the base goal of the reward hands
    over from the initial pose to the target. Success (Suc.G): the base is lifted more than
    ``success.lift_height`` above its start.
    """

    task_name = "grasp"
    episode_metrics = ("success", "max_lift", "lift_height", "position_error", "orientation_error", "base_displacement")

    def _stage_plan(self) -> tuple[Stage, ...]:
        task = self.cfg.task
        grasp_steps = task.grasp_steps or task.episode_length
        grasp = Stage("grasp", CONTROL_POLICY, grasp_steps)
        synthesis_steps = task.episode_length - grasp_steps
        return (grasp, Stage("synthesis", CONTROL_SYNTHESIS, synthesis_steps)) if synthesis_steps > 0 else (grasp,)

    def _on_enter_stage(self, env_idx: torch.Tensor, stage: int) -> None:
        if stage == STAGE_SYNTHESIS:
            self.episode.base_pos_goal[env_idx] = self.episode.target_base_pos[env_idx]

    def _success(self, step: dict, episode: dict) -> torch.Tensor:
        return step["lift_height"] > self.cfg.task.success.lift_height
