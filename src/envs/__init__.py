"""ManiSkill tasks; importing this package registers their env ids with gymnasium."""

from src.envs import articulate, dynamic, grasp  # noqa: F401
