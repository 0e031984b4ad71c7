"""The articulate task on the CPU backend: shapes, determinism, guidance, bad input."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest
import torch

import src.envs  # noqa: F401
from src.mdp.features import feature_dim
from src.references.schema import ReferenceFormatError


def make(**kw):
    kw.setdefault("hands", ("right",))
    kw.setdefault("objects", ("box",))
    return gym.make("ArtiGrasp-Articulate-v1", num_envs=1, sim_backend="physx_cpu", **kw).unwrapped


def rollout(env, steps, seed, action_seed=0):
    obs, _ = env.reset(seed=seed)
    gen = torch.Generator().manual_seed(action_seed)
    trace = [obs["extra"]["right"].clone()]
    for _ in range(steps):
        a = torch.randn(1, 51, generator=gen)
        obs, r, *_ = env.step({"right": a})
        trace.append(torch.cat((obs["extra"]["right"].flatten(), r.flatten())))
    return trace


def test_shapes_and_registered_id():
    env = make()
    obs, info = env.reset(seed=0)
    assert obs["extra"]["right"].shape == (1, feature_dim(True)) == (1, 276)
    obs, reward, terminated, truncated, info = env.step({"right": torch.zeros(1, 51)})
    assert reward.shape == (1,) and info["hand_reward"]["right"].shape == (1,)
    assert set(info["reward_terms"]["right"]) >= {
        "reward/keypoint_position",
        "reward/angle_error",
        "reward/contact_fraction",
    }
    env.close()
    env = make(articulation_features=False)
    assert env.reset(seed=0)[0]["extra"]["right"].shape == (1, 267)
    env.close()


def test_reset_and_step_are_deterministic_with_a_seed():
    env = make()
    a = rollout(env, 15, seed=3)
    b = rollout(env, 15, seed=3)
    c = rollout(env, 15, seed=4)
    env.close()
    for x, y in zip(a, b):
        torch.testing.assert_close(x, y)
    assert not torch.allclose(a[0], c[0])


def test_two_hands_flat_action_and_both_observed():
    env = make(hands=("right", "left"))
    obs, _ = env.reset(seed=0)
    assert set(obs["extra"]) == {"right", "left", "targets"}
    obs, r, *_, info = env.step(torch.zeros(1, 102))
    assert set(info["hand_reward"]) == {"right", "left"}
    env.close()


def test_wrist_guidance_brings_the_hand_to_the_reference():
    """With zero residuals the wrist PD target is the reference wrist: the keypoint error shrinks."""
    env = make()
    env.reset(seed=0, options={"noise": False})
    first = None
    for _ in range(60):
        _, _, _, _, info = env.step({"right": torch.zeros(1, 51)})
        term = float(info["reward_terms"]["right"]["reward/keypoint_position"])
        first = term if first is None else first
    env.close()
    assert term > first + 0.05  # less negative: closer to the goal keypoints


def test_fixed_base_does_not_move():
    env = make()
    env.reset(seed=0)
    for _ in range(30):
        _, _, _, _, info = env.step({"right": 3 * torch.randn(1, 51)})
    env.close()
    assert float(info["base_displacement"][0]) < 1e-4


def test_unknown_object_error_lists_known_names():
    with pytest.raises(KeyError, match="known: box"):
        make(objects=("teapot",))


def test_missing_reference_file_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="box.json"):
        make(reference_dir=str(tmp_path))


def test_malformed_reference_file_error(tmp_path):
    (tmp_path / "box.json").write_text(
        json.dumps({"schema": "artigrasp.references", "version": 1, "references": [{"object": "box"}]})
    )
    with pytest.raises(ReferenceFormatError, match=r"box.json.*references\[0\].*missing the field"):
        make(reference_dir=str(tmp_path))


def test_bad_hand_side_error():
    with pytest.raises(ValueError, match="thumb"):
        make(hands=("thumb",))


def test_reference_residual_base_holds_the_reference_with_zero_actions():
    """residual_base="reference": zero residuals drive fingers and wrist to the reference pose,
    whose fingertip pads touch the lid's lip (the reference's target contacts)."""
    env = make(residual_base="reference")
    env.reset(seed=0, options={"noise": False})
    for _ in range(120):
        _, _, _, _, info = env.step({"right": torch.zeros(1, 51)})
    hand = env.current_state.hands["right"]
    goal = env.episode.goals["right"]
    env.close()
    torch.testing.assert_close(hand.q[:, 6:], goal["finger_q"], atol=0.02, rtol=0)
    assert float(info["reward_terms"]["right"]["reward/contact_fraction"]) > 0.0


def test_unknown_residual_base_names_the_options():
    with pytest.raises(ValueError, match="residual_base"):
        make(residual_base="target")


def test_the_baselines_ik_wrist_opens_the_lid_where_the_attached_wrist_does_not():
    """wrist_angle_lead (method=pd_ik, dgrasp): the reference wrist on the lid turned toward the
    target opens it with zero residuals; attached to the lid as it is (ArtiGrasp's guidance), the
    reference pose alone does not."""
    angles = {}
    for lead in (0.0, 0.1):
        env = make(residual_base="reference", wrist_angle_lead=lead)
        env.reset(seed=0, options={"target_angle": 1.0, "noise": False})
        for _ in range(200):
            _, _, _, _, info = env.step({"right": torch.zeros(1, 51)})
        angles[lead] = float(info["angle"])
        env.close()
    assert angles[0.0] < 0.1 and angles[0.1] > 0.3


def test_a_new_reward_term_is_its_function_and_one_weight():
    """Adding a term is two edits: its function, registered with @reward_term (its argument names
    are step inputs the env already provides), and one line of a weights map (here the task's, as a
    config override); a null weight turns a term off. No test lists the terms."""
    from src.mdp.registry import REWARD_TERMS, reward_term
    from tests.conftest import compose_cfg

    @reward_term
    def steady_bonus(angle: torch.Tensor) -> torch.Tensor:  # 1 per step, whatever the angle
        return torch.ones_like(angle)

    steps = {}
    try:
        for name, overrides in {
            "added": ["+task.reward_weights.steady_bonus=2.0"],
            "angle off": ["task.reward_weights.angle_error=null"],
        }.items():
            env = make(cfg=compose_cfg(overrides))  # the env reads the run config as it is
            env.reset(seed=0, options={"noise": False, "target_angle": 1.0})
            _, reward, _, _, info = env.step({"right": torch.zeros(1, 51)})
            env.close()
            steps[name] = (float(reward), {k: float(v) for k, v in info["reward_terms"]["right"].items()})
    finally:
        del REWARD_TERMS["steady_bonus"]
    (r_added, added), (r_off, off) = steps["added"], steps["angle off"]
    assert added["reward/steady_bonus"] == 2.0 and r_added == pytest.approx(sum(added.values()), abs=1e-5)
    assert "reward/steady_bonus" not in off  # registered, but no weight: not computed
    assert added["reward/angle_error"] < 0 and "reward/angle_error" not in off  # null: off
    # The same state and action: the rewards differ by exactly the two terms that differ.
    assert r_added - 2.0 - added["reward/angle_error"] == pytest.approx(r_off, abs=1e-4)
