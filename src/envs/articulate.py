"""ArtiGrasp-Articulate-v1: open the articulated part to a target angle without moving the base."""

from __future__ import annotations

import torch
from mani_skill.utils.registration import register_env

from src.envs.hand_object import HandObjectEnv

#: SPEC §10: opened by more than this (rad) at the end counts as success ...
OPEN_THRESHOLD = 0.3
#: ... unless the base slid or fell more than this (m): the official "no slip" exclusion.
SLIP_DISTANCE = 0.4


@register_env("ArtiGrasp-Articulate-v1", max_episode_steps=300)
class ArticulateEnv(HandObjectEnv):
    """Hands open the object's top part (``part_name="top"``) to ω̄ ~ U(0.5, 1.5) rad.

    Success (SPEC §10, Suc.A): the part is opened by more than 0.3 rad and the base has not
    slipped more than 0.4 m. Only contacts with the top part count in the contact reward.
    """

    task_kind = "articulate"
    part_name = "top"

    def _success(self, step: dict) -> torch.Tensor:
        return (step["opening"] > OPEN_THRESHOLD) & (step["base_displacement"] < SLIP_DISTANCE)
