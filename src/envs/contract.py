"""What ManiSkill and gymnasium users see of a task env: spaces, termination, sparse reward, state.

A mixin of :class:`src.envs.hand_object.HandObjectEnv`, kept apart so the task logic reads on its
own. The contract:

- ``action_space`` is what ``step`` takes: normalised residuals, a ``Box(-1, 1, (51·H,))`` for H
  hands, the hands in ``env.sides`` order (batched over envs when ``num_envs > 1``, as ManiSkill
  does). One flat Box rather than a Dict keyed by side, because ManiSkill's ``RecordEpisode``
  stores actions as arrays. Residuals beyond ±1 are accepted and not clipped (SPEC §6); ±1 is the
  range ``sample()`` draws from. ``step`` also takes a dict ``{side: (N, 51)}``.
- ``terminated`` is ``fail`` (NaN or an exploded simulation), plus ``success`` only when built with
  ``terminate_on_success=True``: by default an episode runs its full length, as in training.
- ``reward_mode="sparse"``: each hand's reward is the task's success (1) or failure (−1), 0 else.
- ``get_state_dict()`` includes the episode's goal tensors under ``"task"``, so a recorded
  trajectory replays with its goals (``set_state_dict`` restores them).
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from src.assets.hand import NUM_DOF


class GymContract:
    terminate_on_success: bool = False

    def _configure_action_space(self) -> None:
        single = spaces.Box(-1.0, 1.0, (NUM_DOF * len(self.sides),), np.float32)
        self.single_action_space = single
        self._orig_single_action_space = copy.deepcopy(single)
        self.action_space = batch_space(single, n=self.num_envs) if self.num_envs > 1 else single

    def step(self, action):
        # ManiSkill's BaseEnv.step in its order (action, elapsed steps, info, observation, reward),
        # without its termination flags, which this contract replaces: on a one-env CPU step
        # every tensor op not done is a few microseconds saved.
        action = self._step_action(action)
        self._elapsed_steps += 1
        info = self.get_info()
        obs = self.get_obs(info, unflattened=True)
        reward = self.get_reward(obs=obs, action=action, info=info)
        obs = self._flatten_raw_obs(obs)
        self._last_obs = obs
        terminated = info["fail"] | info["success"] if self.cfg.task.terminate_on_success else info["fail"].clone()
        return obs, reward, terminated, torch.zeros_like(terminated), info

    def compute_sparse_reward(self, obs, action, info: dict):
        value = info["success"].float() - info["fail"].float()
        info["hand_reward"] = {s: value.clone() for s in self.sides}
        info["reward_terms"] = {s: {} for s in self.sides}
        return value * len(self.sides)

    # ------------------------------------------------------------------ state
    def _task_state(self) -> dict[str, torch.Tensor]:
        ep = self.episode
        state = {name: getattr(ep, name).clone() for name in TASK_STATE_FIELDS}
        for side in self.sides:
            for key, value in ep.goals[side].items():
                state[f"goal_{side}_{key}"] = value.clone()
            for name in ("root_pos", "root_rot", "hold_q", "scripted_q"):
                state[f"{name}_{side}"] = getattr(ep, name)[side].clone()
        return state

    def get_state_dict(self):
        state = super().get_state_dict()
        if getattr(self, "episode", None) is not None:
            state["task"] = self._task_state()
        return state

    def set_state_dict(self, state: dict, env_idx: torch.Tensor | None = None):
        task = state.get("task")
        super().set_state_dict({k: v for k, v in state.items() if k != "task"}, env_idx)
        if task is None:
            return
        rows = slice(None) if env_idx is None else torch.as_tensor(env_idx, device=self.device)
        ep = self.episode

        def load(target: torch.Tensor, key: str) -> None:
            value = torch.as_tensor(task[key], device=self.device, dtype=target.dtype)
            target[rows] = value if env_idx is None else value[rows]

        for name in TASK_STATE_FIELDS:
            load(getattr(ep, name), name)
        for side in self.sides:
            for key, value in ep.goals[side].items():
                load(value, f"goal_{side}_{key}")
            for name in ("root_pos", "root_rot", "hold_q", "scripted_q"):
                load(getattr(ep, name)[side], f"{name}_{side}")
        self._step_out = None


#: Per-env episode tensors (``src.envs.episodes.EpisodeTensors``) saved in the state.
TASK_STATE_FIELDS = (
    "reference_index",
    "target_angle",
    "init_angle",
    "base_pos_init",
    "base_rot_init",
    "base_quat_init",
    "base_pos_goal",
    "target_base_pos",
    "target_base_rot",
    "target_base_quat",
    "stage",
    "stage_steps",
    "control",
)
