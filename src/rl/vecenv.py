"""ManiSkill HandObjectEnv → per-hand rsl-rl views.

One :class:`HandGroupEnv` steps one ManiSkill env (N sub-scenes) that holds one or two hands; the
multi-hand runner gives each hand's PPO learner that hand's observations (a TensorDict with a
"policy" group), reward and the shared dones. :class:`HandView` is the small ``rsl_rl.env.VecEnv``
each learner is constructed against. Episodes end by time-out (bootstrapped) or when the simulator
produced NaN (the env is reset and the event counted); success never ends an episode in training,
as in the official code.
"""

from __future__ import annotations

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict


class HandGroupEnv:
    """Auto-resetting wrapper around one HandObjectEnv (its ``unwrapped`` env)."""

    def __init__(self, env, max_episode_length: int = 300):
        self.env = env.unwrapped if hasattr(env, "unwrapped") else env
        self.sides = self.env.sides
        self.num_envs = self.env.num_envs
        self.device = self.env.device
        self.max_episode_length = int(max_episode_length)
        self.episode_metrics = tuple(getattr(self.env, "episode_metrics", ("success",)))
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self._returns = {s: torch.zeros(self.num_envs, device=self.device) for s in self.sides}
        self.fault_resets = 0  # envs reset because their simulation failed (NaN or exploded)
        obs, _ = self.env.reset(seed=getattr(self.env, "_seed", None))
        self._obs = self._to_td(obs)

    def _to_td(self, obs) -> dict[str, TensorDict]:
        return {
            s: TensorDict({"policy": obs["extra"][s].float()}, batch_size=[self.num_envs], device=self.device)
            for s in self.sides
        }

    def get_observations(self) -> dict[str, TensorDict]:
        return self._obs

    def stagger_episodes(self) -> None:
        """Env k's current episode ends after (N − k)/N of ``max_episode_length`` steps (evenly spaced
        time-outs, bootstrapped as usual), so every later rollout holds every phase of the episode in
        equal measure instead of all envs at the same step. Call before the first step."""
        k = torch.arange(self.num_envs, device=self.device)
        self.episode_length_buf[:] = (k * self.max_episode_length) // self.num_envs

    def step(self, actions: dict[str, torch.Tensor]):
        """actions {side: (N, 51)} -> obs {side: TensorDict}, rewards {side: (N,)}, dones (N,), extras {side: dict}.

        ``extras[side]["log"]``: each reward term per env (N,), and at episode ends ``episode/<key>``
        averaged over the envs that ended."""
        obs, _, _, _, info = self.env.step(actions)
        self.episode_length_buf += 1
        rewards = {s: info["hand_reward"][s].float() for s in self.sides}
        for s in self.sides:
            self._returns[s] += rewards[s]
        time_out = self.episode_length_buf >= self.max_episode_length
        failed = info["fail"].to(self.device)
        dones = time_out | failed
        extras = {s: {"time_outs": (time_out & ~failed).float()} for s in self.sides}
        # Per-env values, averaged by whoever reads them (the runner, once per iteration): a mean
        # per term per step costs more than the rest of this wrapper's step.
        log = {s: dict(info["reward_terms"][s]) for s in self.sides}
        if dones.any():
            done_idx = torch.nonzero(dones).flatten()
            for s in self.sides:
                log[s]["episode/return"] = self._returns[s][done_idx].mean()
                # The task says which of its info keys describe an episode (its success, angle or lift ...).
                for key in self.episode_metrics:
                    log[s][f"episode/{key}"] = info[key][done_idx].float().mean()
                self._returns[s][done_idx] = 0.0
            if failed.any():
                self.fault_resets += int(failed.sum())
            obs = self._reset(done_idx, obs)
        for s in self.sides:
            extras[s]["log"] = log[s]
        self._obs = self._to_td(obs)
        return self._obs, rewards, dones, extras

    def _reset(self, done_idx: torch.Tensor, obs):
        self.episode_length_buf[done_idx] = 0
        if self.num_envs == 1:
            new_obs, _ = self.env.reset()
            return new_obs
        new_obs, _ = self.env.reset(options={"env_idx": done_idx})
        return new_obs

    def close(self) -> None:
        self.env.close()


class HandView(VecEnv):
    """What one hand's PPO learner sees of a HandGroupEnv (used to construct models and storage)."""

    def __init__(self, group: HandGroupEnv, side: str, cfg: dict | None = None):
        self.group, self.side = group, side
        self.num_envs = group.num_envs
        self.num_actions = 51
        self.max_episode_length = group.max_episode_length
        self.device = group.device
        self.cfg = cfg or {}

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self.group.episode_length_buf

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        self.group.episode_length_buf[:] = value

    def get_observations(self) -> TensorDict:
        return self.group.get_observations()[self.side]

    def step(self, actions: torch.Tensor):
        raise RuntimeError("a HandView is stepped through its HandGroupEnv by the multi-hand runner")
