"""The ManiSkill/gymnasium contract of the task envs, and surviving physics faults (CPU backend)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import src.envs  # noqa: F401
from src.envs.state import SimReadout
from src.rl.vecenv import HandGroupEnv

ENV_IDS = ("ArtiGrasp-Articulate-v1", "ArtiGrasp-Grasp-v1", "ArtiGrasp-Dynamic-v1")


def make(env_id="ArtiGrasp-Articulate-v1", **kw):
    kw.setdefault("hands", ("right",))
    kw.setdefault("objects", ("box",))
    return gym.make(env_id, num_envs=1, sim_backend="physx_cpu", **kw)


@pytest.mark.parametrize("hands", [("right",), ("right", "left")])
def test_action_space_samples_step_through_gym_make(hands):
    env = make(hands=hands)  # the wrapped env, as a user gets it
    env.reset(seed=0)
    space = env.unwrapped.single_action_space
    assert isinstance(space, gym.spaces.Box) and space.shape == (51 * len(hands),)  # hands in env.sides order
    env.action_space.seed(0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert torch.isfinite(reward).all() and not bool(terminated.any())
    env.close()


def test_terminated_follows_the_config_not_the_first_success(monkeypatch):
    """ManiSkill's default ends an episode at its first success; ours only on failure, unless asked."""
    from src.envs.articulate import ArticulateEnv

    # A task that succeeds at once (the success test is part of the step math, built with the env).
    monkeypatch.setattr(ArticulateEnv, "_success", lambda self, step, episode: torch.ones(1, dtype=torch.bool))
    for terminate, expected in ((False, False), (True, True)):
        env = make(terminate_on_success=terminate).unwrapped
        env.reset(seed=0)
        _, _, terminated, _, info = env.step(torch.zeros(1, 51))
        assert bool(info["success"]) and bool(terminated) is expected
        env.close()


def test_state_obs_is_flat_and_state_dict_obs_has_named_parts():
    env = make(obs_mode="state").unwrapped
    flat, _ = env.reset(seed=0)
    assert isinstance(flat, torch.Tensor) and flat.ndim == 2
    env.close()
    env = make(obs_mode="state_dict").unwrapped
    obs, _ = env.reset(seed=0)
    assert set(obs["agent"]["right"]) == {"qpos", "qvel"} and obs["agent"]["right"]["qpos"].shape == (1, 51)
    assert obs["extra"]["right"].shape == (1, 276)
    assert set(obs["extra"]["targets"]) == {"target_angle", "target_base_pos", "target_base_quat", "stage"}
    parts = sum(
        v.shape[-1]
        for v in (
            obs["agent"]["right"]["qpos"],
            obs["agent"]["right"]["qvel"],
            obs["extra"]["right"],
            *obs["extra"]["targets"].values(),
        )
    )
    assert flat.shape[1] == parts
    env.close()


def test_sparse_reward_is_the_success():
    env = make(reward_mode="sparse").unwrapped
    env.reset(seed=0)
    _, reward, _, _, info = env.step(torch.zeros(1, 51))
    assert float(reward) == float(info["success"]) and float(info["hand_reward"]["right"]) == float(reward)
    env.close()


def test_the_state_dict_carries_the_episode_goals_so_a_state_replays():
    env = make().unwrapped
    env.reset(seed=0, options={"target_angle": 0.6})
    state = env.get_state_dict()
    obs_then = env._get_obs_extra({})["right"].clone()
    env.reset(seed=1, options={"target_angle": 1.4})
    env.set_state_dict(state)
    torch.testing.assert_close(env.episode.target_angle, torch.tensor([0.6]))
    torch.testing.assert_close(env._get_obs_extra({})["right"], obs_then)
    env.close()


# --- physics faults --------------------------------------------------------------------------
def test_an_object_flung_out_of_the_workspace_fails_and_only_that_episode_restarts():
    env = make(fix_base=False).unwrapped
    group = HandGroupEnv(env, max_episode_length=50)
    for _ in range(3):
        group.step({"right": torch.zeros(1, 51)})
    assert group.fault_resets == 0 and int(group.episode_length_buf[0]) == 3
    # Impulses: PhysX caps a body's speed, so kick the object again each step until it is out.
    for kicks in range(1, 60):  # noqa: B007  (read after the loop: how many kicks it took)
        env.obj.set_root_linear_velocity(torch.tensor([[0.0, 30.0, 30.0]]))
        _, rewards, dones, _ = group.step({"right": torch.zeros(1, 51)})
        if bool(dones[0]):
            break
    assert bool(dones[0]) and kicks > 1 and group.fault_resets == 1 and int(group.episode_length_buf[0]) == 0
    _, rewards, dones, _ = group.step({"right": torch.zeros(1, 51)})  # the new episode goes on
    assert not bool(dones[0]) and torch.isfinite(rewards["right"]).all()
    assert float(env.current_state.base_pos_w.norm()) < 1.0
    env.close()


def test_a_nan_from_the_simulator_fails_the_env_and_is_counted():
    env = make().unwrapped
    group = HandGroupEnv(env, max_episode_length=50)
    real_read = env._cpu_reader.read

    def nan_once(contacts=True):
        flat = real_read(contacts)
        SimReadout.unflatten(flat, env.sides).q["right"].fill_(float("nan"))  # views: writes the readout
        env._cpu_reader.read = real_read
        return flat

    env._cpu_reader.read = nan_once
    obs, rewards, dones, _ = group.step({"right": torch.zeros(1, 51)})
    assert bool(dones[0]) and group.fault_resets == 1
    assert torch.isfinite(obs["right"]["policy"]).all() and torch.isfinite(rewards["right"]).all()
    env.close()


class FakeBatchedEnv:
    """Three envs (by default the second fails at every step): which envs does the trainer reset, and when?"""

    sides = ("right",)
    num_envs = 3
    device = torch.device("cpu")
    episode_metrics = ("success",)

    def __init__(self, fail=(False, True, False)):
        self.resets = []
        self.fail = torch.tensor(fail)

    def _obs(self):
        return {"extra": {"right": torch.zeros(3, 4)}}

    def reset(self, seed=None, options=None):
        self.resets.append(None if not options else options.get("env_idx"))
        return self._obs(), {}

    def step(self, actions):
        info = {
            "hand_reward": {"right": torch.zeros(3)},
            "reward_terms": {"right": {}},
            "fail": self.fail,
            "success": torch.zeros(3, dtype=torch.bool),
        }
        return self._obs(), torch.zeros(3), torch.zeros(3, dtype=torch.bool), torch.zeros(3, dtype=torch.bool), info

    def close(self):
        pass


def test_only_the_failed_envs_of_a_batch_are_reset():
    env = FakeBatchedEnv()
    group = HandGroupEnv(env, max_episode_length=100)
    group.step({"right": torch.zeros(3, 51)})
    assert env.resets[-1].tolist() == [1] and group.fault_resets == 1
    assert group.episode_length_buf.tolist() == [1, 0, 1]


def test_staggered_episodes_time_out_evenly_spread_over_the_first_episode():
    env = FakeBatchedEnv(fail=(False, False, False))
    group = HandGroupEnv(env, max_episode_length=9)
    group.stagger_episodes()
    first_time_out = {}
    for t in range(1, 19):
        _, _, dones, extras = group.step({"right": torch.zeros(3, 51)})
        for k in torch.nonzero(dones).flatten().tolist():
            assert extras["right"]["time_outs"][k] == 1.0  # bootstrapped like any time-out
            first_time_out.setdefault(k, t)
    assert first_time_out == {0: 9, 1: 6, 2: 3}  # (N - k) / N of an episode, then full episodes
    assert group.episode_length_buf.tolist() == [0, 3, 6]


def test_training_goes_on_past_faults_and_logs_their_count(tmp_path):
    from src.rl.curriculum import phases_from_config
    from src.train import build_runner
    from tests.conftest import compose_cfg

    cfg = compose_cfg(
        [
            "experiment=smoke",
            "task.episode_length=10",
            "agent.num_steps_per_env=10",
            "curriculum=none",
            "faults.workspace_radius=0.0",
        ]
    )  # every step counts as exploded
    runner = build_runner(cfg, phases_from_config(cfg)[0])
    seen = []
    runner.learn(1, lambda it, stats: seen.append(stats))
    for g in runner.groups:
        g.close()
    assert seen and seen[0]["faults/resets"] >= 10 and np.isfinite(seen[0]["right/reward"])


def test_a_two_hand_recorded_trajectory_keeps_the_goals_for_replay(tmp_path):
    import h5py
    from mani_skill.utils.wrappers.record import RecordEpisode

    env = RecordEpisode(make(hands=("right", "left")), str(tmp_path), save_trajectory=True, save_video=False)
    env.reset(seed=0, options={"target_angle": 0.8})
    env.action_space.seed(0)
    for _ in range(4):
        env.step(env.action_space.sample())
    env.close()
    (h5,) = tmp_path.glob("*.h5")
    with h5py.File(h5) as f:
        traj = f["traj_0"]
        assert traj["actions"].shape == (4, 102)
        target = traj["env_states"]["task"]["target_angle"][()]
    assert target.shape[0] == 5 and abs(float(target[0].reshape(-1)[0]) - 0.8) < 1e-6
