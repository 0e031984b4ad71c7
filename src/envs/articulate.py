"""ArtiGrasp-Articulate-v1: open the articulated part to a target angle without moving the base."""

from __future__ import annotations

import torch
from mani_skill.utils.registration import register_env

from src.config.schema import ArticulateTask
from src.envs.articulation_targets import ObjectRangeTargets
from src.envs.hand_object import HandObjectEnv


@register_env("ArtiGrasp-Articulate-v1", max_episode_steps=ArticulateTask.episode_length)
class ArticulateEnv(ObjectRangeTargets, HandObjectEnv):
    """Hands open the object's top part to ω̄ ~ U(task.target_angle_range) (task=articulate, src.config.schema.ArticulateTask),
    the range clipped into the object's articulation range (src.envs.articulation_targets).

    Success (SPEC §10, Suc.A): the part is opened by more than ``success.open_threshold`` and the
    base has not slipped more than ``success.slip_distance``. Only contacts with the part a hand
    acts on count in its contact reward.
    """

    task_name = "articulate"
    episode_metrics = ("success", "angle_error", "max_opening", "base_displacement")

    def _success(self, step: dict, episode: dict) -> torch.Tensor:
        success = self.cfg.task.success
        return (step["opening"] > success.open_threshold) & (step["base_displacement"] < success.slip_distance)
