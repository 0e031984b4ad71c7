"""Multi-process training (torchrun): rank/device/seed rules, rsl-rl's PPO on gloo, and a 2-process run."""

from __future__ import annotations

import csv
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
import torch.distributed as dist
from tensordict import TensorDict

from src.rl import distributed
from src.rl.distributed import RANK_SEED_STRIDE, SINGLE, DistInfo, info_from_env, state_checksum
from tests.conftest import compose_cfg

REPO = Path(__file__).resolve().parents[1]
TORCHRUN = {"WORLD_SIZE": "2", "RANK": "1", "LOCAL_RANK": "1", "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": "29500"}


def test_no_torchrun_is_a_single_process():
    assert info_from_env({}) == SINGLE
    assert info_from_env({"WORLD_SIZE": "1", "RANK": "0"}) == SINGLE
    assert SINGLE.is_main and not SINGLE.enabled and SINGLE.multi_gpu_cfg() is None
    # Everything passes through unchanged: a plain run behaves as before.
    assert SINGLE.device("cuda") == "cuda" and SINGLE.device("cuda:3") == "cuda:3"
    assert SINGLE.sim_backend("physx_cuda") == "physx_cuda" and SINGLE.seed(7) == 7


def test_torchrun_variables_are_parsed_and_checked():
    info = info_from_env(TORCHRUN)
    assert info == DistInfo(rank=1, local_rank=1, world_size=2)
    assert info.enabled and not info.is_main
    assert info.multi_gpu_cfg() == {"global_rank": 1, "local_rank": 1, "world_size": 2}
    with pytest.raises(ValueError, match="RANK is not set"):
        info_from_env({"WORLD_SIZE": "2", "LOCAL_RANK": "0"})
    with pytest.raises(ValueError, match="outside"):
        info_from_env({**TORCHRUN, "RANK": "2"})
    with pytest.raises(ValueError, match="not an integer"):
        info_from_env({**TORCHRUN, "LOCAL_RANK": "one"})


def test_each_rank_gets_its_own_device_and_sim_gpu():
    info = DistInfo(rank=3, local_rank=1, world_size=4)
    assert info.device("cuda") == "cuda:1" and info.device("cuda:1") == "cuda:1"
    assert info.device("cpu") == "cpu"
    with pytest.raises(ValueError, match="sim.device=cuda"):
        info.device("cuda:0")  # two ranks on one GPU: NCCL refuses it
    assert info.sim_backend("physx_cuda") == "physx_cuda:1" and info.sim_backend("gpu") == "gpu:1"
    assert info.sim_backend("physx_cpu") == "physx_cpu"
    with pytest.raises(ValueError, match="sim.backend=physx_cuda"):
        info.sim_backend("physx_cuda:0")
    assert distributed.process_group_backend("cpu") == "gloo"
    assert distributed.process_group_backend("cuda:1") == "nccl"


def test_rank_seeds_do_not_collide_with_group_or_worker_offsets():
    seeds = {
        DistInfo(rank=r, local_rank=r, world_size=4).seed(5) + 1000 * group + worker
        for r in range(4)
        for group in range(2)
        for worker in range(64)
    }
    assert len(seeds) == 4 * 2 * 64
    assert DistInfo(rank=0, local_rank=0, world_size=4).seed(5) == 5  # rank 0 = the single-process run
    assert DistInfo(rank=2, local_rank=0, world_size=4).seed(5) == 5 + 2 * RANK_SEED_STRIDE


def test_single_process_helpers_are_plain_calls(tmp_path):
    calls = []
    assert distributed.on_main(SINGLE, lambda x: calls.append(x) or x * 2, 21) == 42 and calls == [21]
    assert distributed.broadcast_object({"a": 1}, SINGLE) == {"a": 1}
    assert distributed.agree_run_dir(tmp_path, SINGLE) == tmp_path
    assert distributed.is_main_process()


def test_only_a_hydra_startup_stub_is_removed(tmp_path):
    stub = tmp_path / "stub"
    (stub / ".hydra").mkdir(parents=True)
    (stub / ".hydra" / "config.yaml").write_text("a: 1\n")
    (stub / "train.log").write_text("")
    distributed._remove_hydra_stub(stub)
    assert not stub.exists()

    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    (run / "git.json").write_text("{}")
    distributed._remove_hydra_stub(run)
    assert (run / ".hydra").is_dir() and (run / "git.json").is_file()


def test_state_checksum_is_exact_and_order_independent():
    a = {"w": torch.tensor([1.0, 2.0]), "count": torch.tensor(3)}
    b = {"count": torch.tensor(3), "w": torch.tensor([1.0, 2.0])}
    assert state_checksum({"actor": a}) == state_checksum({"actor": b})
    c = {"w": torch.nextafter(torch.tensor([1.0, 2.0]), torch.tensor(3.0)), "count": torch.tensor(3)}
    assert state_checksum({"actor": a}) != state_checksum({"actor": c})
    assert state_checksum({"actor": a}) != state_checksum({"critic": a})


def test_rsl_rl_ppo_with_multi_gpu_cfg_runs_on_gloo(tmp_path):
    """rsl-rl's distributed code paths (KL all-reduce, LR broadcast, gradient buckets, normaliser
    statistics, parameter broadcast) on CPU tensors, in a one-process gloo group."""
    from rsl_rl.algorithms import PPO

    from src.rl.multi_agent import agent_train_cfg

    assert not dist.is_initialized()
    dist.init_process_group("gloo", init_method=f"file://{tmp_path / 'store'}", rank=0, world_size=1)
    try:
        cfg = agent_train_cfg(compose_cfg(["experiment=smoke", "task.episode_length=8"]))
        cfg["multi_gpu"] = {"global_rank": 0, "local_rank": 0, "world_size": 1}
        num_envs = 16
        obs = TensorDict({"policy": torch.randn(num_envs, 5)}, batch_size=[num_envs])
        env = SimpleNamespace(num_envs=num_envs, num_actions=3)
        alg = PPO.construct_algorithm(obs, env, cfg, "cpu")
        assert alg.is_multi_gpu
        before = state_checksum({"actor": alg.actor.state_dict()})
        alg.broadcast_parameters()
        alg.train_mode()
        with torch.inference_mode():
            for _ in range(cfg["num_steps_per_env"]):
                alg.act(obs)
                obs = TensorDict({"policy": torch.randn(num_envs, 5)}, batch_size=[num_envs])
                alg.process_env_step(obs, torch.randn(num_envs), torch.zeros(num_envs, dtype=torch.bool), {})
            alg.compute_returns(obs)
        losses = alg.update()
        assert all(torch.isfinite(torch.tensor(v)) for v in losses.values())
        assert state_checksum({"actor": alg.actor.state_dict()}) != before
        assert int(alg.actor.obs_normalizer.count) == num_envs * cfg["num_steps_per_env"]
    finally:
        dist.destroy_process_group()


# ---------------------------------------------------------------------------------------- torchrun

# Not anchored at the line start: a rank writes its line in one write, but the other rank's
# print() may have written a line's text and not yet its newline (``... ETA 0:00[dist] rank 1/2 ...``).
_DIST_LINE = re.compile(r"\[dist\] rank (\d+)/(\d+) (\w+) seed (\d+) (\w+) params ([0-9a-f]+)$", re.MULTILINE)


def _torchrun(*overrides: str) -> str:
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node=2",
        "-m",
        "src.train",
        "experiment=smoke",
        "logger=none",
        "task.episode_length=10",
        *overrides,
    ]
    proc = subprocess.run(cmd, check=False, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


def _rank_checksums(out: str) -> dict[int, tuple[int, str]]:
    rows = _DIST_LINE.findall(out)
    assert len(rows) == 2, out[-3000:]
    return {int(rank): (int(seed), digest) for rank, world, _phase, seed, _side, digest in rows if world == "2"}


def test_each_ranks_line_is_read_whatever_precedes_it():
    out = (
        "[phase1] it 2/2 | 0:03 elapsed, ETA 0:00[dist] rank 1/2 phase1 seed 1000001 right params 0abc\n\n"
        "[dist] rank 0/2 phase1 seed 0 right params 0abc\n[train] phase1: done in 3s -> run/phase1\n"
    )
    assert _rank_checksums(out) == {0: (0, "0abc"), 1: (1000001, "0abc")}


def _checkpoint_checksum(ckpt: Path) -> tuple[str, dict]:
    state = torch.load(ckpt / "right.pt", map_location="cpu", weights_only=False)
    return state_checksum({k: state[k] for k in ("actor_state_dict", "critic_state_dict")}), state


@pytest.mark.slow
def test_torchrun_two_processes_train_one_policy_and_resume(tmp_path):
    # ${now:%f} (microseconds) differs between the two processes: they must still agree on one run dir.
    out = _torchrun(f"hydra.run.dir={tmp_path}/run-${{now:%H%M%S%f}}")
    runs = sorted(tmp_path.glob("run-*"))
    assert len(runs) == 1, runs  # rank 1's own Hydra dir was removed
    run = runs[0]
    assert (run / ".hydra" / "config.yaml").is_file() and (run / "git.json").is_file()
    ckpts = run / "phase1" / "checkpoints"
    assert sorted(p.name for p in ckpts.iterdir()) == ["model_000001", "model_000002"]
    # One writer: one CSV row and one console line per iteration (rank 0 logs and saves).
    assert len(list(csv.DictReader((run / "progress_phase1.csv").open()))) == 2
    assert out.count("[phase1] it 1/2") == 1

    ranks = _rank_checksums(out)
    assert set(ranks) == {0, 1} and ranks[0][0] != ranks[1][0]  # different env seeds...
    assert ranks[0][1] == ranks[1][1]  # ...yet bit-identical policies: the gradients were averaged
    final, state = _checkpoint_checksum(ckpts / "model_000002")
    assert final == ranks[0][1]
    assert _checkpoint_checksum(ckpts / "model_000001")[0] != final  # the second update changed them
    assert state["infos"]["total_steps"] == 2 * 10 * 2  # iterations x steps x processes

    # Resume: both ranks load rank 0's latest checkpoint and go on together.
    out = _torchrun("train.iterations=3", f"hydra.run.dir={run}")
    assert f"resuming from {ckpts / 'model_000002'} (iteration 2)" in out
    ranks = _rank_checksums(out)
    resumed, state = _checkpoint_checksum(ckpts / "model_000003")
    assert ranks[0][1] == ranks[1][1] == resumed
    assert state["iter"] == 3 and state["infos"]["total_steps"] == 3 * 10 * 2
