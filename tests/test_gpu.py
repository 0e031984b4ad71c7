"""The GPU backend (physx_cuda): batched sub-scenes, different objects, partial resets, CPU parity.

Skipped where torch sees no CUDA device (CI, the developers' machines). Run on a GPU machine with
``python -m pytest -m gpu tests/test_gpu.py`` or ``bash scripts/gpu_check.sh`` (docs/gpu.md).
"""

from __future__ import annotations

import gymnasium as gym
import pytest
import torch

import src.envs  # noqa: F401
from src.assets.registry import PROCEDURAL_OBJECTS, object_asset
from src.mdp.features import feature_dim

pytestmark = [
    pytest.mark.gpu,
    pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device (physx_cuda)"),
]

#: Same seeded episode on both backends. Right after the reset both read the same initial state, so
#: the features agree to float32 round-off; after that the two PhysX solvers (CPU TGS vs GPU TGS,
#: different contact generation order) drift apart, so the rollout is compared loosely.
RESET_FEATURE_ATOL = 1e-4
ROLLOUT_STEPS = 60
ROLLOUT_JOINT_ATOL = 0.05  # rad, finger joints after ROLLOUT_STEPS steps holding the reference
ROLLOUT_ANGLE_ATOL = 0.05  # rad, lid angle
ROLLOUT_REWARD_RTOL, ROLLOUT_REWARD_ATOL = 0.15, 0.2  # the reward is a signed sum and can be near 0


def make(backend: str, num_envs: int, **kw):
    kw.setdefault("hands", ("right",))
    kw.setdefault("objects", ("box",))
    return gym.make("ArtiGrasp-Articulate-v1", num_envs=num_envs, sim_backend=backend, **kw).unwrapped


def test_batched_envs_with_different_objects_step_and_stay_finite():
    names = list(PROCEDURAL_OBJECTS)
    env = make("physx_cuda", 2 * len(names), hands=("right", "left"), objects=names, fix_base=False)
    obs, _ = env.reset(seed=0)
    assert env.env_object_names == names + names  # sub-scene i holds objects[i % len(objects)]
    expected_top = torch.tensor([object_asset(n, "procedural").mass_top for n in env.env_object_names])
    torch.testing.assert_close(env.mass_top.cpu(), expected_top)
    gen = torch.Generator().manual_seed(0)
    for _ in range(30):
        action = {s: torch.randn(env.num_envs, 51, generator=gen).to(env.device) for s in env.sides}
        obs, reward, _, _, info = env.step(action)
    for side in env.sides:
        assert obs["extra"][side].shape == (env.num_envs, feature_dim(True))
        assert obs["extra"][side].device.type == "cuda"
        assert torch.isfinite(obs["extra"][side]).all()
    assert torch.isfinite(reward).all() and not info["fail"].any()
    env.close()


def test_partial_reset_touches_only_the_chosen_envs():
    env = make("physx_cuda", 8)
    env.reset(seed=0)
    gen = torch.Generator().manual_seed(1)
    for _ in range(20):
        env.step({"right": torch.randn(8, 51, generator=gen).to(env.device)})
    before = env.current_state.hands["right"].q.clone()
    chosen = torch.tensor([1, 5], device=env.device)
    env.reset(options={"env_idx": chosen})
    after = env.current_state.hands["right"].q
    kept = torch.tensor([0, 2, 3, 4, 6, 7], device=env.device)
    torch.testing.assert_close(after[kept], before[kept])
    torch.testing.assert_close(after[chosen], env.hold_q["right"][chosen], atol=1e-4, rtol=0)
    assert not torch.allclose(after[chosen], before[chosen])
    env.close()


def _pinned_episode(backend: str, num_envs: int):
    env = make(backend, num_envs, residual_base="reference")
    obs, _ = env.reset(seed=0, options={"reference_index": 0, "target_angle": 1.0, "noise": False})
    first = obs["extra"]["right"][0].cpu()
    zeros = torch.zeros(num_envs, 51, device=env.device)
    for _ in range(ROLLOUT_STEPS):
        _, reward, _, _, info = env.step({"right": zeros})
    out = dict(first=first, q=env.current_state.hands["right"].q[0].cpu(), angle=float(info["angle"][0]),
               reward=float(reward[0]), contact=float(info["reward_terms"]["right"]["reward/contact_fraction"][0]))
    env.close()
    return out


def test_cpu_and_gpu_run_the_same_seeded_episode():
    """Same reference, target and zero residuals on both backends (tolerances above)."""
    cpu = _pinned_episode("physx_cpu", 1)
    gpu = _pinned_episode("physx_cuda", 4)
    torch.testing.assert_close(gpu["first"], cpu["first"], atol=RESET_FEATURE_ATOL, rtol=0)
    torch.testing.assert_close(gpu["q"][6:], cpu["q"][6:], atol=ROLLOUT_JOINT_ATOL, rtol=0)
    assert abs(gpu["angle"] - cpu["angle"]) < ROLLOUT_ANGLE_ATOL
    assert gpu["reward"] == pytest.approx(cpu["reward"], rel=ROLLOUT_REWARD_RTOL, abs=ROLLOUT_REWARD_ATOL)
    # Both backends' contact readers see the fingertips on the lid (the batched GPU query included).
    assert cpu["contact"] > 0 and gpu["contact"] > 0
