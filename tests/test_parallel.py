"""CPU parallelism: K single-env worker processes behind one batched env (src.envs.parallel)."""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import signal

import gymnasium as gym
import numpy as np
import pytest
import torch

import src.envs  # noqa: F401
from src.envs.factory import make_batched_env
from src.envs.parallel import ParallelHandObjectEnv, assign_objects
from src.rl.checkpoints import list_checkpoints, load_hand_state
from src.rl.curriculum import phases_from_config
from src.rl.vecenv import HandGroupEnv
from src.train import run_phase
from tests.conftest import compose_cfg

ENV_ID = "ArtiGrasp-Articulate-v1"
OVERRIDES = ["experiment=smoke", "sim.num_envs=2", "task.episode_length=10"]


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.fixture(scope="module")
def penv():
    env = make_batched_env(compose_cfg(OVERRIDES), ["right"], fix_base=True, seed=0)
    yield env
    env.close()


def actions(steps: int, k: int, seed: int = 0) -> list[torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    return [torch.randn(k, 51, generator=gen) for _ in range(steps)]


def test_object_assignment_round_robin():
    assert assign_objects(["a", "b", "c"], 2) == [["a", "c"], ["b"]]
    assert assign_objects(["a"], 3) == [["a"], ["a"], ["a"]]
    assert assign_objects(["a", "b"], 3) == [["a"], ["b"], ["a"]]


def test_factory_keeps_one_env_in_process():
    env = make_batched_env(compose_cfg(["experiment=smoke"]), ["right"], fix_base=True)
    assert not isinstance(env, ParallelHandObjectEnv) and env.num_envs == 1
    env.close()


def test_batched_shapes_and_hand_group_env(penv):
    assert isinstance(penv, ParallelHandObjectEnv) and penv.num_envs == 2 and penv.unwrapped is penv
    obs, _ = penv.reset(seed=0)
    assert obs["extra"]["right"].shape == (2, 276)
    obs, reward, terminated, truncated, info = penv.step({"right": torch.zeros(2, 51)})
    assert obs["extra"]["right"].shape == (2, 276) and reward.shape == terminated.shape == truncated.shape == (2,)
    assert info["hand_reward"]["right"].shape == (2,)
    for key in ("fail", "success", "angle_error", "max_opening", "base_displacement"):
        assert info[key].shape == (2,), key
    assert all(v.shape == (2,) for v in info["reward_terms"]["right"].values())

    group = HandGroupEnv(penv, max_episode_length=3)
    for _ in range(4):  # crosses a time-out: HandGroupEnv resets both workers through env_idx
        td, rewards, dones, extras = group.step({"right": torch.zeros(2, 51)})
    assert td["right"]["policy"].shape == (2, 276) and rewards["right"].shape == (2,)
    assert group.episode_length_buf.tolist() == [1, 1]


def test_worker_trajectories_match_plain_envs_with_offset_seeds(penv):
    """Worker i reset with seed s equals an in-process env reset with seed s + i, step by step."""
    acts = actions(12, 2)
    obs, _ = penv.reset(seed=5)
    batched = [obs["extra"]["right"].clone()]
    for a in acts:
        obs, reward, *_ = penv.step({"right": a})
        batched.append(torch.cat((obs["extra"]["right"], reward[:, None]), -1))
    plain = gym.make(ENV_ID, num_envs=1, sim_backend="physx_cpu", hands=("right",), objects=("box",)).unwrapped
    try:
        for i in range(2):
            obs, _ = plain.reset(seed=5 + i)
            torch.testing.assert_close(obs["extra"]["right"][0], batched[0][i])
            for t, a in enumerate(acts):
                obs, reward, *_ = plain.step({"right": a[i : i + 1]})
                torch.testing.assert_close(torch.cat((obs["extra"]["right"][0], reward)), batched[t + 1][i])
    finally:
        plain.close()
    assert not torch.allclose(batched[0][0], batched[0][1])


def test_partial_reset_restarts_only_the_listed_worker(penv):
    first, _ = penv.reset(seed=7)
    for a in actions(5, 2):
        last, *_ = penv.step({"right": a})
    obs, info = penv.reset(seed=7, options={"env_idx": torch.tensor([1])})
    assert info["env_idx"].tolist() == [1]
    # Worker 1 is back at its seeded start (seed 7 + 1); worker 0 still shows where it was.
    torch.testing.assert_close(obs["extra"]["right"][1], first["extra"]["right"][1])
    torch.testing.assert_close(obs["extra"]["right"][0], last["extra"]["right"][0])
    assert [int(e[0]) for e in penv.get_attr("elapsed_steps")] == [5, 0]
    _, _, _, _, info = penv.step({"right": torch.zeros(2, 51)})
    assert info["elapsed_steps"].tolist() == [6, 1]


def test_worker_error_names_the_worker_and_close_leaves_no_children(penv):
    pids = penv.pids
    assert all(alive(p) for p in pids)
    with pytest.raises(
        RuntimeError,
        match=r"worker 0 \(objects \['box'\]\) failed during 'step': RuntimeError: shape '\[1, 51\]' is invalid",
    ):
        penv.step({"right": torch.zeros(2, 50)})  # passes the batch check, fails inside the workers
    # A failed batch is closed: the other workers' replies are still in their pipes.
    assert not any(alive(p) for p in pids) and not mp.active_children()
    with pytest.raises(RuntimeError, match="closed"):
        penv.step({"right": torch.zeros(2, 51)})


def test_worker_failing_at_start_is_reported():
    kwargs = dict(sim_backend="physx_cpu", hands=("right",), objects=("box",))
    with pytest.raises(
        RuntimeError,
        match=r"worker 1 \(objects \['teapot'\]\) failed during 'start': UnknownObjectError: .*'teapot'; known: box",
    ):
        ParallelHandObjectEnv(ENV_ID, kwargs, 2, worker_objects=[["box"], ["teapot"]])


def test_the_env_in_the_parent_steps_and_fails_as_a_worker_would():
    """``in_parent``: env K-1 runs in this process behind the workers' messages; its errors name it
    as worker K-1, and closing the batch closes it with the workers."""
    kwargs = dict(sim_backend="physx_cpu", hands=("right",), objects=("box",))
    with pytest.raises(
        RuntimeError,
        match=r"worker 1 \(objects \['teapot'\]\) failed during 'start': UnknownObjectError: .*'teapot'",
    ):
        ParallelHandObjectEnv(ENV_ID, kwargs, 2, worker_objects=[["box"], ["teapot"]], in_parent=True)
    assert not mp.active_children()

    env = ParallelHandObjectEnv(ENV_ID, kwargs, 3, in_parent=True)
    pids = env.pids
    assert len(pids) == 2 and os.getpid() not in pids and all(alive(p) for p in pids)
    env.reset(seed=0)
    _, reward, *_ = env.step({"right": torch.zeros(3, 51)})
    _, reward, *_ = env.step({"right": torch.zeros(3, 51)})  # through shared memory
    assert reward.shape == (3,) and env.shared_steps == 1
    in_parent = env._conns[2]
    assert int(in_parent.server.env.elapsed_steps[0]) == 2
    with pytest.raises(RuntimeError, match=r"worker 2 \(objects \['box'\]\) failed during 'reset': IndexError"):
        env.reset(seed=0, options={"reference_index": np.array([0, 0, 99])})
    assert env._closed and in_parent.server is None  # its env closed with the batch
    assert not any(alive(p) for p in pids) and not mp.active_children()


def test_the_factory_puts_one_env_in_the_parent_unless_told_not_to():
    for in_parent, processes in ((True, 1), (False, 2)):
        env = make_batched_env(
            compose_cfg([*OVERRIDES, f"sim.env_in_parent={str(in_parent).lower()}"]), ["right"], fix_base=True
        )
        try:
            assert env.num_envs == 2 and env.in_parent is in_parent and len(env.pids) == processes
        finally:
            env.close()


def test_dead_worker_is_reported_and_the_others_stopped():
    env = ParallelHandObjectEnv(ENV_ID, dict(sim_backend="physx_cpu", hands=("right",), objects=("box",)), 2)
    env.reset(seed=0)
    pids = env.pids
    os.kill(pids[1], signal.SIGKILL)
    with pytest.raises(
        RuntimeError, match=r"worker 1 \(objects \['box'\]\) failed during 'step': died \(exit code -9\)"
    ):
        env.step({"right": torch.zeros(2, 51)})
    env.close()
    assert not any(alive(p) for p in pids) and not mp.active_children()


def test_interrupt_and_garbage_collection_stop_the_workers():
    kwargs = dict(sim_backend="physx_cpu", hands=("right",), objects=("box",))
    env = ParallelHandObjectEnv(ENV_ID, kwargs, 1)
    env.reset(seed=0)
    pids = env.pids

    def interrupted(timeout=None):
        raise KeyboardInterrupt

    env._conns[0].poll = interrupted  # Ctrl-C while waiting for a worker's reply
    with pytest.raises(KeyboardInterrupt):
        env.step({"right": torch.zeros(1, 51)})
    assert not any(alive(p) for p in pids)

    env = ParallelHandObjectEnv(ENV_ID, kwargs, 1)
    pids = env.pids
    del env  # never closed: the finalizer stops the worker
    gc.collect()
    assert not any(alive(p) for p in pids) and not mp.active_children()


def test_smoke_training_with_two_workers_writes_a_checkpoint(tmp_path):
    cfg = compose_cfg([*OVERRIDES, "train.iterations=2"])
    final = run_phase(cfg, phases_from_config(cfg), 0, tmp_path)
    assert [it for it, _ in list_checkpoints(tmp_path / "phase1")] == [1, 2]
    state = load_hand_state(final, "right")
    # Two iterations of num_steps_per_env steps on each of the two workers.
    assert state["infos"]["total_steps"] == 2 * 2 * int(cfg.agent.num_steps_per_env)
    assert not mp.active_children()  # run_phase closed the worker processes
