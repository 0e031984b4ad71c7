"""A few PPO iterations of the smoke experiment: checkpoints that load, resume and hand off."""

from __future__ import annotations

import torch
from omegaconf import open_dict

from src.rl.checkpoints import checkpoint_path, latest_checkpoint, list_checkpoints, load_hand_state
from src.rl.curriculum import phases_from_config
from src.train import run_phase
from tests.conftest import compose_cfg


def smoke(overrides=()):
    cfg = compose_cfg(["experiment=smoke", "task.episode_length=10", *overrides])
    return cfg, phases_from_config(cfg)


def test_smoke_training_writes_loadable_checkpoints_and_resumes(tmp_path):
    cfg, phases = smoke(["train.iterations=2"])
    final = run_phase(cfg, phases, 0, tmp_path)
    assert [it for it, _ in list_checkpoints(tmp_path / "phase1")] == [1, 2]
    state = load_hand_state(final, "right")
    assert set(state) >= {"actor_state_dict", "critic_state_dict", "optimizer_state_dict", "iter"}
    assert state["iter"] == 2

    # A kill during a save leaves a directory without DONE: resume must ignore it.
    broken = checkpoint_path(tmp_path / "phase1", 3)
    broken.mkdir(parents=True)
    (broken / "right.pt").write_bytes(b"partial")
    assert latest_checkpoint(tmp_path / "phase1") == final

    with open_dict(cfg):
        cfg.train.iterations = 3
    resumed = run_phase(cfg, phases, 0, tmp_path)
    after = load_hand_state(resumed, "right")
    assert after["iter"] == 3
    # Resuming continued from iteration 2's weights rather than starting over.
    assert after["infos"]["total_steps"] == 3 * 10


def test_phase2_starts_from_phase1_weights_and_optimizer(tmp_path):
    cfg, phases = smoke(["curriculum=full", "train.iterations=1"])
    p1 = run_phase(cfg, phases, 0, tmp_path)
    before = load_hand_state(p1, "right")
    with open_dict(cfg):
        cfg.train.iterations = 0  # hand-off only: phase 2 built, loaded and saved without updates
    from src.rl.curriculum import HANDOFF_LOAD_CFG, init_source
    from src.train import build_runner

    runner = build_runner(cfg, phases[1])
    source = init_source(cfg, phases, 1, tmp_path)
    assert source == p1
    runner.load_state_dicts({"right": load_hand_state(source, "right")}, load_cfg=HANDOFF_LOAD_CFG)
    loaded = runner.learners["right"].get_policy().state_dict()
    for k, v in before["actor_state_dict"].items():
        torch.testing.assert_close(loaded[k], v)
    assert runner.iteration == 0  # the new phase counts its own iterations
    assert runner.learners["right"].optimizer.state_dict()["state"]  # Adam moments came along
    for g in runner.groups:
        g.close()


def test_progress_csv_keeps_columns_that_appear_later(tmp_path):
    """Episode statistics only exist once an episode has ended; the CSV must not drop them."""
    import csv

    from src.rl.logger import RunLogger

    log = RunLogger(tmp_path, "none", prefix="p")
    log.log(1, {"right/reward": 1.0})
    log.log(2, {"right/reward": 2.0, "right/episode/success": 1.0})
    rows = list(csv.DictReader((tmp_path / "progress_p.csv").open()))
    assert [r["right/episode/success"] for r in rows] == ["", "1.0"]


def test_actor_starts_with_near_zero_mean_action(tmp_path):
    """Residuals integrate over the episode, so the untrained policy must not push the hand anywhere."""
    from src.train import build_runner

    cfg, phases = smoke()
    runner = build_runner(cfg, phases[0])
    obs = runner.groups[0].get_observations()["right"]
    policy = runner.inference_policies()["right"]
    with torch.inference_mode():
        mean_action = policy(obs)
    for g in runner.groups:
        g.close()
    assert mean_action.shape == (1, 51)
    assert float(mean_action.abs().max()) < 0.05


def test_same_seed_same_training(tmp_path):
    """Seeded runs are reproducible: the env draws its episodes from its own seeded generator, so
    building envs before the trainer seeds torch changes nothing."""
    cfg, phases = smoke(["train.iterations=2"])
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = load_hand_state(run_phase(cfg, phases, 0, tmp_path / "a"), "right")
    torch.rand(7)  # whatever else consumed the global generator in between
    b = load_hand_state(run_phase(cfg, phases, 0, tmp_path / "b"), "right")
    for key, value in a["actor_state_dict"].items():
        assert torch.equal(value, b["actor_state_dict"][key]), key


def test_env_episode_draws_follow_the_reset_seed():
    """Unseeded resets (the auto-resets in training) continue the env's own stream from its last
    seed; the global torch generator, which the policy samples from, does not enter."""
    import gymnasium as gym

    import src.envs  # noqa: F401

    env = gym.make(
        "ArtiGrasp-Articulate-v1", num_envs=1, sim_backend="physx_cpu", hands=("right",), objects=("box",)
    ).unwrapped
    draws = []
    for global_seed in (1, 2):
        env.reset(seed=3)
        torch.manual_seed(global_seed)
        obs, _ = env.reset()
        draws.append(obs["extra"]["right"])
    other, _ = env.reset(seed=4)
    env.close()
    assert torch.equal(draws[0], draws[1])
    assert not torch.equal(draws[0], other["extra"]["right"])


def test_a_phase_trains_with_its_own_overrides(tmp_path):
    finish = (
        "{name:finish,init_from_previous:true,overrides:{train:{iterations:1},objects:{hinge_stop:null},"
        "agent:{algorithm:{learning_rate:1.0e-5,schedule:fixed}}}}"
    )
    cfg, phases = smoke(
        ["train.iterations=2", "objects.hinge_stop=1.6", f"curriculum.phases=[{{name:phase1}},{finish}]"]
    )
    assert phases[0].config(cfg).objects.hinge_stop == 1.6
    assert phases[1].config(cfg).objects.hinge_stop is None and phases[1].config(cfg).train.iterations == 1
    assert cfg.train.iterations == 2  # the run's own config is left as it was
    run_phase(cfg, phases, 0, tmp_path)
    final = run_phase(cfg, phases, 1, tmp_path)
    assert [it for it, _ in list_checkpoints(tmp_path / "finish")] == [1]  # its own iteration count
    state = load_hand_state(final, "right")
    assert state["infos"]["total_steps"] == 10
    # The hand-off restores phase 1's optimiser, learning rate included; the phase's own rate wins.
    assert state["optimizer_state_dict"]["param_groups"][0]["lr"] == 1.0e-5


def test_a_phase_override_of_an_unknown_key_names_the_phase():
    import pytest

    with pytest.raises(ValueError, match=r"curriculum phase finish: overrides .*hinge_stopp"):
        smoke(["curriculum.phases=[{name:phase1},{name:finish,overrides:{objects:{hinge_stopp:null}}}]"])
