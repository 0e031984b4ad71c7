"""Options that make target tracking learnable at CPU scale (experiment=learn_track): each does what
its config comment says, and the paper's settings stay the default."""

from __future__ import annotations

import gymnasium as gym
import pytest
import torch

import src.envs  # noqa: F401
from src.mdp.control import ACTION_GROUPS, cap_push
from src.rl.multi_agent import hold_undriven_actions, set_action_std
from tests.conftest import compose_cfg

SCALES = {"wrist_translation": 0.005, "wrist_rotation": 0.01, "fingers": 0.015}


def articulate(**kw):
    return gym.make(
        "ArtiGrasp-Articulate-v1",
        hands=("right",),
        objects=("box",),
        num_envs=1,
        sim_backend="physx_cpu",
        residual_base="reference",
        action_scales=SCALES,
        **kw,
    ).unwrapped


def final_angle(env, push: torch.Tensor, steps: int) -> float:
    env.reset(seed=0, options={"target_angle": 1.0, "noise": False})
    action = torch.zeros(1, 51)
    action[:, :3] = push
    for _ in range(steps):
        _, _, _, _, info = env.step({"right": action})
    return float(info["angle"][0])


def test_in_the_opening_frame_plus_x_opens_the_lid_and_minus_x_does_not():
    env = articulate(wrist_action_frame="opening")
    try:
        opened = final_angle(env, torch.tensor([2.0, 0.0, 0.0]), 150)
        closed = final_angle(env, torch.tensor([-2.0, 0.0, 0.0]), 150)
    finally:
        env.close()
    assert opened > 0.4 and abs(closed) < 0.02


def test_the_paper_default_reads_the_wrist_push_in_the_root_frame():
    assert compose_cfg([]).hand.wrist_action_frame == "root"
    env = articulate()  # the same push in the root frame is not the opening direction of this grasp
    try:
        assert env.cfg.hand.wrist_action_frame == "root"
        assert final_angle(env, torch.tensor([2.0, 0.0, 0.0]), 150) < 0.1
    finally:
        env.close()


def test_drawn_targets_are_drawn_again_every_retarget_steps_and_pinned_ones_stay():
    env = articulate(retarget_steps=4)
    try:
        env.reset(seed=0)
        targets = []
        for _ in range(9):
            _, _, _, _, info = env.step({"right": torch.zeros(1, 51)})
            targets.append(float(info["target_angle"][0]))
        lo, hi = env.cfg.task.target_angle_range
        assert len(set(targets[0:3])) == 1 and targets[3] != targets[2] and targets[7] != targets[6]
        assert all(lo <= t <= hi for t in targets)
        env.reset(seed=0, options={"target_angle": 0.9})  # evaluation pins its target
        for _ in range(9):
            _, _, _, _, info = env.step({"right": torch.zeros(1, 51)})
        assert float(info["target_angle"][0]) == pytest.approx(0.9)
    finally:
        env.close()


def test_a_bad_retarget_interval_names_the_key():
    with pytest.raises(ValueError, match="task.retarget_steps"):
        articulate(retarget_steps=0)


def test_action_std_sets_each_group_and_rejects_unknown_groups():
    class Distribution(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.std_param = torch.nn.Parameter(torch.ones(51))

    actor = torch.nn.Module()
    actor.distribution = Distribution()
    set_action_std(actor, {"wrist_translation": 0.5, "fingers": 0.05})
    std = actor.distribution.std_param.detach()
    assert torch.all(std[ACTION_GROUPS["wrist_translation"]] == 0.5)
    assert torch.all(std[ACTION_GROUPS["wrist_rotation"]] == 1.0)  # not named: unchanged
    assert torch.allclose(std[ACTION_GROUPS["fingers"]], torch.tensor(0.05))
    with pytest.raises(ValueError, match="unknown groups \\['thumb'\\]"):
        set_action_std(actor, {"thumb": 0.1})


@pytest.mark.parametrize("experiment", ["learn_track", "learn_lift"])
def test_the_cpu_learning_presets_compose(experiment):
    cfg = compose_cfg([f"experiment={experiment}"])
    assert cfg.hand.residual_base == "reference" and cfg.train.action_std.wrist_translation is not None
    assert cfg.task.name == ("articulate" if experiment == "learn_track" else "grasp")


def test_learn_track_ends_on_the_papers_box_without_the_training_stop():
    from src.rl.curriculum import phases_from_config

    cfg = compose_cfg(["experiment=learn_track"])
    phases = phases_from_config(cfg)
    assert [p.name for p in phases] == ["phase1", "phase1_no_stop"] and phases[1].init_from_previous
    assert phases[0].config(cfg).objects.hinge_stop == 1.6
    assert phases[1].config(cfg).objects.hinge_stop is None and phases[1].config(cfg).train.iterations == 250


def test_an_integrated_push_sums_rate_times_the_actions_up_to_its_limit_and_resets_with_the_episode():
    env = articulate(wrist_action_frame="opening", wrist_action_mode={"mode": "integrated", "rate": 0.1, "limit": 0.7})
    try:
        env.reset(seed=0, options={"target_angle": 1.0, "noise": False})
        action = torch.zeros(1, 51)
        action[:, 0], action[:, 1] = 1.0, -2.0
        for k in range(1, 4):
            env.step({"right": action})
            torch.testing.assert_close(env.episode.wrist_push["right"][0, :2], torch.tensor([0.1 * k, -0.2 * k]))
        for _ in range(5):
            env.step({"right": action})
        torch.testing.assert_close(env.episode.wrist_push["right"][0, :2], torch.tensor([0.7, -0.7]))  # clipped
        env.reset(seed=0, options={"target_angle": 1.0, "noise": False})
        assert float(env.episode.wrist_push["right"].abs().max()) == 0.0
    finally:
        env.close()
    with pytest.raises(ValueError, match="wrist_action_mode.mode=velocity is unknown"):
        articulate(wrist_action_mode={"mode": "velocity", "rate": 0.1, "limit": 1.0})


def test_held_action_groups_move_nothing_and_the_driven_group_still_acts():
    env = articulate(wrist_action_frame="opening", action_groups=["wrist_translation"])
    noisy = torch.zeros(1, 51)
    noisy[:, 0] = 2.0
    noisy[:, 3:] = torch.linspace(-3.0, 3.0, 48)  # wrist rotation and fingers: held, so ignored
    clean = torch.zeros(1, 51)
    clean[:, 0] = 2.0
    try:
        q = []
        for action in (noisy, clean):
            env.reset(seed=0, options={"target_angle": 1.0, "noise": False})
            for _ in range(20):
                _, _, _, _, info = env.step({"right": action})
            q.append(env.current_state.hands["right"].q.clone())
        assert float(info["angle"][0]) > 0.01  # the driven wrist push still opens the lid
    finally:
        env.close()
    torch.testing.assert_close(q[0], q[1])
    assert compose_cfg([]).hand.action_groups is None  # the paper: the policy drives every group


def test_the_schema_names_every_action_group():
    from src.config.schema import ACTION_GROUP_NAMES

    assert ACTION_GROUP_NAMES == tuple(ACTION_GROUPS)


def test_a_hinge_stop_keeps_a_pushed_lid_from_flipping_open_and_the_paper_has_none():
    push = torch.tensor([3.0, 0.0, 0.0])  # 400 steps of this push the box lid past vertical
    free = articulate(wrist_action_frame="opening")
    stopped = articulate(wrist_action_frame="opening", hinge_stop=1.6)
    try:
        flipped, held = final_angle(free, push, 400), final_angle(stopped, push, 400)
    finally:
        free.close()
        stopped.close()
    assert flipped > 2.5 and 1.5 < held <= 1.61
    assert compose_cfg([]).objects.hinge_stop is None


def test_a_push_limit_caps_the_absolute_push_and_the_paper_has_none():
    capped = articulate(wrist_action_frame="opening", wrist_action_mode={"mode": "absolute", "limit": 2.0})
    try:
        over = final_angle(capped, torch.tensor([9.0, 0.0, 0.0]), 60)
        at = final_angle(capped, torch.tensor([2.0, 0.0, 0.0]), 60)
    finally:
        capped.close()
    assert over == pytest.approx(at, abs=1e-6) and at > 0.1
    assert compose_cfg([]).hand.wrist_action_mode.limit is None


def test_a_tanh_cap_squashes_the_push_smoothly_and_clip_stays_the_default():
    push = torch.tensor([[0.1, -3.0, 9.0]])
    assert torch.allclose(cap_push(push, 2.0, "tanh"), 2.0 * torch.tanh(push / 2.0))
    assert torch.allclose(cap_push(push, 2.0, "clip"), torch.tensor([[0.1, -2.0, 2.0]]))
    assert cap_push(push, None, "tanh") is push
    # beyond the cap a larger action still pushes harder: PPO's samples there differ in outcome
    assert cap_push(torch.tensor([[3.0]]), 2.0, "tanh") < cap_push(torch.tensor([[4.0]]), 2.0, "tanh") < 2.0
    squashed = articulate(wrist_action_frame="opening", wrist_action_mode={"limit": 2.0, "cap": "tanh"})
    plain = articulate(wrist_action_frame="opening")
    try:
        over = final_angle(squashed, torch.tensor([9.0, 0.0, 0.0]), 60)
        same = final_angle(plain, torch.tensor([2.0 * torch.tanh(torch.tensor(4.5)).item(), 0.0, 0.0]), 60)
    finally:
        squashed.close()
        plain.close()
    assert over == pytest.approx(same, abs=1e-6) and over > 0.1
    assert compose_cfg([]).hand.wrist_action_mode.cap == "clip"


def test_the_actor_keeps_held_groups_at_a_zero_mean_and_fixed_std_through_ppo_updates():
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    actor = MLPModel(
        TensorDict({"policy": torch.zeros(4, 7)}, batch_size=[4]),
        {"actor": ["policy"]},
        "actor",
        51,
        hidden_dims=[16],
        distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0},
    )
    hold_undriven_actions(actor, ["wrist_translation_x"])
    std_before = actor.distribution.std_param.detach().clone()
    optimizer = torch.optim.Adam(actor.parameters(), lr=0.1)
    for _ in range(5):
        obs = TensorDict({"policy": torch.randn(32, 7)}, batch_size=[32])
        actor(obs, stochastic_output=True)
        # a surrogate with random advantages: every dim gets a gradient before the hooks
        loss = -(torch.randn(32) * actor.get_output_log_prob(torch.randn(32, 51)).sum(-1)).mean()
        optimizer.zero_grad()
        (loss - actor.output_entropy.sum(-1).mean()).backward()
        optimizer.step()
    mean = actor(TensorDict({"policy": torch.randn(8, 7)}, batch_size=[8]))
    std = actor.distribution.std_param.detach()
    assert torch.all(mean[:, 1:] == 0) and mean[:, 0].abs().sum() > 0
    assert torch.equal(std[1:], std_before[1:]) and std[0] != std_before[0]
