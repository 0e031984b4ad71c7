"""The GPU backend's step and reset shortcuts (src.envs.gpu), checked on the CPU with stand-in scenes."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import torch

import src.envs  # noqa: F401
from src.envs.gpu import apply_drive_targets, batched_articulations
from src.envs.hand_object import HandObjectEnv


class FakeArticulation:
    """Counts ManiSkill's masked setters (on the GPU each is a boolean-mask gather and a host sync)."""

    def __init__(self, objs, calls):
        self._objs, self.calls, self.max_dof = list(objs), calls, 1

    def set_qvel(self, value):
        self.calls.append("qvel")

    def set_root_linear_velocity(self, value):
        self.calls.append("linvel")

    def set_root_angular_velocity(self, value):
        self.calls.append("angvel")


def fake_env(num_envs: int):
    """Two hand robots over all sub-scenes, one object per sub-scene, and their merged view."""
    calls = []
    per_env = [FakeArticulation([object()], calls) for _ in range(num_envs)]
    merged = FakeArticulation([o for a in per_env for o in a._objs], calls)
    hands = [FakeArticulation([object() for _ in range(num_envs)], calls) for _ in range(2)]
    articulations = {f"object-{i}": a for i, a in enumerate(per_env)} | {"right": hands[0], "left": hands[1]}
    scene = SimpleNamespace(actors={}, articulations=articulations, device=torch.device("cpu"), gpu_sim_enabled=False)
    env = SimpleNamespace(scene=scene, obj=merged, device=scene.device, gpu_sim_enabled=False)
    return env, calls, hands, merged


def test_reset_clears_the_merged_object_view_not_each_sub_scene():
    env, calls, _, _ = fake_env(4096)
    HandObjectEnv._clear_sim_state(env)
    # Three setters for each of the two hands and the one merged view, not 3 x 4098.
    assert len(calls) == 9


def test_batched_articulations_keeps_uncovered_ones_and_each_view_once():
    env, _, hands, merged = fake_env(8)
    got = batched_articulations(list(env.scene.articulations.values()), [merged])
    assert got == hands + [merged]
    single = env.scene.articulations["object-0"]  # one sub-scene: the view is the articulation itself
    assert batched_articulations([single, hands[0]], [single]) == [hands[0], single]


def test_gpu_step_uploads_only_the_drive_targets():
    uploads = []
    px = SimpleNamespace(
        **{
            name: (lambda n=name: uploads.append(n))
            for name in (
                "gpu_apply_articulation_target_position",
                "gpu_apply_articulation_qpos",
                "gpu_apply_articulation_qvel",
                "gpu_apply_rigid_dynamic_data",
                "gpu_apply_articulation_root_pose",
            )
        }
    )
    apply_drive_targets(SimpleNamespace(gpu_sim_enabled=True, px=px))
    assert uploads == ["gpu_apply_articulation_target_position"]
    apply_drive_targets(SimpleNamespace(gpu_sim_enabled=False, px=px))
    assert uploads == ["gpu_apply_articulation_target_position"]  # CPU drives are set joint by joint


def test_cpu_reset_still_zeroes_the_hand_and_object_velocities():
    env = gym.make("ArtiGrasp-Articulate-v1", num_envs=1, sim_backend="physx_cpu", objects=("box",)).unwrapped
    env.reset(seed=0)
    gen = torch.Generator().manual_seed(0)
    for _ in range(5):
        env.step({"right": 3 * torch.randn(1, 51, generator=gen)})
    robot = env.hand_agents["right"].robot
    assert robot.get_qvel().abs().max() > 0
    env._clear_sim_state()
    assert robot.get_qvel().abs().max() == 0 and env.obj.get_qvel().abs().max() == 0
    env.close()
