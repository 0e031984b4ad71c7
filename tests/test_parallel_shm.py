"""Worker steps through shared memory (src.envs.parallel): the same results as in-process envs,
results that survive the next step, and no segment left behind, whether closed or crashed."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import src.envs  # noqa: F401
from src.envs.parallel import SHM_PREFIX, ParallelHandObjectEnv, StepLayout, _batch

ENV_ID = "ArtiGrasp-Articulate-v1"
SHM = Path("/dev/shm")


def leaves(tree, path=()):
    """(path, tensor) of every leaf, in order."""
    if isinstance(tree, dict):
        return [leaf for k, v in tree.items() for leaf in leaves(v, (*path, k))]
    if isinstance(tree, tuple):
        return [leaf for i, v in enumerate(tree) for leaf in leaves(v, (*path, i))]
    return [(path, tree)]


def our_segments() -> list[str]:
    return sorted(p.name for p in SHM.glob(f"{SHM_PREFIX}{os.getpid()}_*"))


@pytest.mark.parametrize(
    "hands, in_parent",
    [(("right",), False), (("right", "left"), False), (("right",), True), (("right", "left"), True)],
    ids=["one_hand", "two_hands", "one_hand_env_in_parent", "two_hands_env_in_parent"],
)
def test_shared_memory_steps_equal_in_process_envs_seeded_as_workers(hands, in_parent):
    """Every obs/reward/terminated/truncated/info leaf of worker i equals an in-process env reset
    with seed + i, bit for bit, also where env 1 runs in the parent (``in_parent``); results kept
    from earlier steps are not overwritten by later ones."""
    kwargs = dict(sim_backend="physx_cpu", hands=hands, objects=("box",))
    gen = torch.Generator().manual_seed(1)
    acts = [{s: 0.5 * torch.randn(2, 51, generator=gen) for s in hands} for _ in range(4)]
    env = ParallelHandObjectEnv(ENV_ID, kwargs, 2, seed=0, in_parent=in_parent)
    try:
        first_obs, _ = env.reset(seed=3)
        steps = [env.step(a) for a in acts]  # kept as returned: no clone
        name = env.shared_memory_name
        assert env.shared_steps == len(acts) - 1  # the first step lays the segment out through the pipes
        assert name is not None and our_segments() == [name]
    finally:
        env.close()
    assert our_segments() == [] and not mp.active_children()

    plain = gym.make(ENV_ID, num_envs=1, **kwargs).unwrapped
    try:
        for i in range(2):
            obs, _ = plain.reset(seed=3 + i)
            for (path, got), (_, want) in zip(leaves(first_obs), leaves(obs), strict=True):
                assert torch.equal(got[i : i + 1], want), ("reset", i, path)
            for t, a in enumerate(acts):
                want_tree = plain.step({s: a[s][i : i + 1] for s in hands})
                got_leaves, want_leaves = leaves(steps[t]), leaves(want_tree)
                assert [p for p, _ in got_leaves] == [p for p, _ in want_leaves]
                for (path, got), (_, want) in zip(got_leaves, want_leaves):
                    assert got.dtype == want.dtype and torch.equal(got[i : i + 1], want), ("step", t, i, path)
    finally:
        plain.close()
    # The two workers really ran different episodes (their seeds differ).
    assert not torch.equal(steps[-1][0]["extra"][hands[0]][0], steps[-1][0]["extra"][hands[0]][1])


def test_a_worker_crashing_mid_step_is_reported_and_the_segment_unlinked():
    env = ParallelHandObjectEnv(ENV_ID, dict(sim_backend="physx_cpu", hands=("right",), objects=("box",)), 2)
    env.reset(seed=0)
    for _ in range(2):
        env.step({"right": torch.zeros(2, 51)})
    name, pids = env.shared_memory_name, env.pids
    assert env.shared_steps == 1 and (SHM / name).exists()
    # Worker 1 is stopped before it reads the step signal and killed while the parent waits for it.
    os.kill(pids[1], signal.SIGSTOP)
    killer = threading.Timer(1.0, os.kill, (pids[1], signal.SIGKILL))
    killer.start()
    try:
        with pytest.raises(
            RuntimeError, match=r"worker 1 \(objects \['box'\]\) failed during 'step': died \(exit code -9\)"
        ):
            env.step({"right": torch.zeros(2, 51)})
    finally:
        killer.join()
    assert not (SHM / name).exists() and our_segments() == []
    assert not mp.active_children()
    with pytest.raises(RuntimeError, match="closed"):
        env.step({"right": torch.zeros(2, 51)})


def test_pipe_transport_keeps_every_step_off_shared_memory():
    env = ParallelHandObjectEnv(
        ENV_ID, dict(sim_backend="physx_cpu", hands=("right",), objects=("box",)), 1, shared_memory=False
    )
    with env:
        env.reset(seed=0)
        for _ in range(3):
            _, reward, *_ = env.step({"right": torch.zeros(1, 51)})
        assert env.shared_steps == 0 and env.shared_memory_name is None and our_segments() == []
        assert reward.shape == (1,)
        parts = {"decode", "env_step", "encode", "send", "idle"}
        assert set(env.worker_seconds[0]) == parts | {f"cpu_{p}" for p in parts}
        assert env.worker_seconds[0]["cpu_env_step"] > 0 and env.pipe_seconds["wait"] > 0


def worker_result(i: int, extra_dim: int = 4) -> tuple:
    obs = {"extra": {"right": np.full((1, extra_dim), i, np.float32)}, "pose": np.full((3,), i, np.float64)}
    info = {"elapsed_steps": np.array([i], np.int32), "done": bool(i), "score": float(i), "count": i}
    return obs, np.array([0.5 * i], np.float32), np.array([False]), np.array([True]), info


def test_layout_reads_back_what_batching_the_pickled_trees_gives():
    """(1, ...) arrays are concatenated, other shapes and scalars stacked, dtypes kept."""
    results = [worker_result(i) for i in range(3)]
    layout = StepLayout.of(results, ("right",))
    buf = np.zeros(layout.nbytes, np.uint8)
    for i, r in enumerate(results):
        assert layout.write(layout.worker_slots(buf, i), r)
    got = layout.read(layout.results_view(buf).copy())
    want = tuple(_batch([r[p] for r in results]) for p in range(5))
    got_leaves, want_leaves = leaves(got), leaves(want)
    assert [p for p, _ in got_leaves] == [p for p, _ in want_leaves]
    for (path, g), (_, w) in zip(got_leaves, want_leaves):
        assert g.dtype == w.dtype and g.shape == w.shape and torch.equal(g, w), path
    assert got[0]["pose"].shape == (3, 3) and got[4]["done"].tolist() == [False, True, True]
    # A worker's own tree, as a partial reset needs it: its shapes, its values.
    mine = layout.read_worker(layout.results_view(buf).copy(), 2)
    assert mine[0]["extra"]["right"].shape == (1, 4) and mine[4]["count"] == 2


def test_a_result_that_does_not_fit_the_layout_is_refused():
    layout = StepLayout.of([worker_result(0), worker_result(1)], ("right",))
    slots = layout.worker_slots(np.zeros(layout.nbytes, np.uint8), 0)
    assert layout.write(slots, worker_result(1))
    assert not layout.write(slots, worker_result(1, extra_dim=5))  # another shape
    other = worker_result(1)
    other[4]["new_key"] = np.zeros(1)
    assert not layout.write(slots, other)  # another key
    other = worker_result(1)
    other[4]["elapsed_steps"] = torch.tensor([1], dtype=torch.int64)
    assert not layout.write(slots, other)  # another dtype
    # Workers whose trees differ, or a leaf that is not a numeric array, get no layout (pipes only).
    assert StepLayout.of([worker_result(0), worker_result(1, extra_dim=5)], ("right",)) is None
    odd = worker_result(0)
    odd[4]["name"] = "box"
    assert StepLayout.of([odd], ("right",)) is None
