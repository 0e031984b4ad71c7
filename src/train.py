"""Train ArtiGrasp policies: ``python -m src.train task=articulate curriculum=phase1``.

Builds the task envs for each curriculum phase, one rsl-rl PPO learner per hand, and runs the
phases in order. Everything goes to Hydra's run dir; running again with the same
``hydra.run.dir`` resumes from the last complete checkpoint.

``torchrun --standalone --nproc_per_node=N -m src.train ...`` trains with N processes whose
learners average their gradients (src.rl.distributed, docs/multi_gpu.md); rank 0 writes the files.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from src.cli import hydra_app
from src.fileio import atomic_write_text
from src.progress import cpu_scale_hint
from src.run_config import freeze_environment_values

# torch, ManiSkill and rsl-rl (about 8 s of imports) are imported inside the functions that use
# them: `python -m src.train` then starts the env workers' server (src.worker_server) before it
# pays for them, so the two import side by side; and each worker, which runs this module again as
# multiprocessing's __mp_main__, imports none of them.
if TYPE_CHECKING:
    from src.rl.curriculum import Phase
    from src.rl.distributed import DistInfo
    from src.rl.multi_agent import MultiHandRunner


def git_info() -> dict:
    def run(*args):
        try:
            return subprocess.run(["git", *args], capture_output=True, text=True, check=True, timeout=10).stdout.strip()
        except Exception:
            return None

    return {"sha": run("rev-parse", "HEAD"), "dirty": bool(run("status", "--porcelain"))}


def build_runner(cfg: DictConfig, phase: Phase, dist: DistInfo | None = None) -> MultiHandRunner:
    import torch

    from src.envs.factory import make_batched_env
    from src.rl.distributed import SINGLE
    from src.rl.multi_agent import MultiHandRunner, agent_train_cfg
    from src.rl.vecenv import HandGroupEnv

    dist = dist or SINGLE
    groups = []
    for i, hands in enumerate(phase.env_hand_groups(list(cfg.task.hands))):
        # sim.num_envs > 1 on the CPU backend: worker processes seeded seed + 1000·i + worker;
        # under torchrun, seed is offset by the rank (distributed.RANK_SEED_STRIDE).
        seed = dist.seed(cfg.seed) + 1000 * i
        try:
            env = make_batched_env(cfg, hands, phase.fix_base, seed=seed)
            env.reset(seed=seed)
            groups.append(HandGroupEnv(env, max_episode_length=int(cfg.task.episode_length)))
        except BaseException:
            for group in groups:  # worker processes of the groups built so far
                group.close()
            raise
    torch.manual_seed(dist.seed(cfg.seed))  # action noise differs per rank; the weights are rank 0's (learn)
    return MultiHandRunner(
        groups,
        agent_train_cfg(cfg),
        device=str(cfg.sim.device),
        actor_output_gain=cfg.train.actor_output_gain,
        multi_gpu_cfg=dist.multi_gpu_cfg(),
        action_std={g: v for g, v in OmegaConf.to_container(cfg.train.action_std).items() if v is not None} or None,
        driven_actions=None if cfg.hand.action_groups is None else list(cfg.hand.action_groups),
        stagger_episodes=bool(cfg.train.stagger_episodes),
    )


def phase_start(cfg: DictConfig, phases: list[Phase], index: int, run_dir: Path) -> dict[str, Path | None]:
    """Where a phase starts: ``{"complete": ckpt}`` (nothing left to do), ``{"resume": ckpt}``, or
    ``{"init": ckpt}`` (the hand-off source; None: from scratch)."""
    from src.rl.checkpoints import list_checkpoints
    from src.rl.curriculum import init_source

    done = list_checkpoints(run_dir / phases[index].name) if cfg.train.resume else []
    if done and done[-1][0] >= int(cfg.train.iterations):
        return {"complete": done[-1][1]}
    if done:
        return {"resume": done[-1][1]}
    return {"init": init_source(cfg, phases, index, run_dir)}


def phases_before(cfg: DictConfig, phases: list[Phase], index: int, run_dir: Path, start: dict) -> list[str] | None:
    """The phases that trained to their end into the policies this phase starts from: those its
    hand-off source records (or a resumed checkpoint; None: not recorded there)."""
    from src.eval.sources import CheckpointSource, curriculum_completed
    from src.rl.curriculum import init_source

    name = phases[index].name
    source = start.get("init")
    if start.get("resume") is not None:
        resumed = curriculum_completed(CheckpointSource(start["resume"], run_dir, name))
        if resumed is not None:
            return [p for p in resumed if p != name]
        source = init_source(cfg, phases, index, run_dir)
    if source is None:
        return []
    return curriculum_completed(CheckpointSource(source, None, source.parent.parent.name))


def run_phase(cfg: DictConfig, phases: list[Phase], index: int, run_dir: Path, dist: DistInfo | None = None) -> Path:
    from src.rl import distributed
    from src.rl.checkpoints import latest_checkpoint, load_hand_state, save_checkpoint
    from src.rl.curriculum import HANDOFF_LOAD_CFG
    from src.rl.export import export_policies
    from src.rl.logger import RunLogger

    dist = dist or distributed.SINGLE
    phase = phases[index]
    cfg = phase.config(cfg)  # this phase's overrides (curriculum.phases[i].overrides)
    phase_dir = run_dir / phase.name
    target = int(cfg.train.iterations)
    say = print if dist.is_main else (lambda *args, **kwargs: None)
    # Rank 0 reads the run dir and every rank follows its reading: all ranks skip, resume from or
    # initialise from the same checkpoint, and none reads one that rank 0 is still writing.
    start = distributed.on_main(dist, phase_start, cfg, phases, index, run_dir)
    if "complete" in start:
        say(f"[train] {phase.name}: already complete ({start['complete']}), skipping")
        return start["complete"]
    runner = build_runner(cfg, phase, dist)
    if start.get("resume") is not None:
        last = start["resume"]
        runner.load_state_dicts({s: load_hand_state(last, s) for s in runner.sides})
        say(f"[train] {phase.name}: resuming from {last} (iteration {runner.iteration})")
    elif start.get("init") is not None:
        source = start["init"]
        runner.load_state_dicts({s: load_hand_state(source, s) for s in runner.sides}, load_cfg=HANDOFF_LOAD_CFG)
        say(f"[train] {phase.name}: initialised from {source}")
        if phase.overrides_learning_rate:
            # The hand-off carries the previous phase's (adapted) rate with the optimiser; a phase that
            # names its own starts from that one.
            runner.set_learning_rate(float(cfg.agent.algorithm.learning_rate))
            say(f"[train] {phase.name}: learning rate {cfg.agent.algorithm.learning_rate} (its overrides)")
    logger = None
    if dist.is_main:  # logs, checkpoints and exports: rank 0 only
        logger = RunLogger(
            run_dir,
            str(cfg.logger.name),
            prefix=phase.name,
            total=target,
            log_interval=int(cfg.train.log_interval),
            start_iteration=runner.iteration,
            hint=cpu_scale_hint(cfg),  # CSV trimmed to the resume point
            wandb_cfg=OmegaConf.to_container(cfg.logger) if cfg.logger.name == "wandb" else None,
        )
    save_every = max(1, int(cfg.train.save_interval))
    meta = {"phase": phase.name, "task": str(cfg.task.name)}
    # Each checkpoint records the phases that trained to their end into it (metrics.json's
    # curriculum_completed): this one's only from its last iteration on.
    before = phases_before(cfg, phases, index, run_dir, start) if dist.is_main else None

    def on_iteration(it: int, stats: dict) -> None:
        if logger is None:
            return
        logger.log(it, stats)
        if it % save_every == 0 or it == target:
            record = dict(meta)
            if before is not None:
                record["curriculum_completed"] = before + ([phase.name] if it >= target else [])
            save_checkpoint(phase_dir, it, runner.state_dicts(record), record)

    remaining = target - runner.iteration
    say(
        f"[train] {phase.name}: {remaining} iterations x {runner.num_steps_per_env} steps, hands "
        f"{runner.sides}, base {'fixed' if phase.fix_base else 'free'}, "
        f"{sum(g.num_envs for g in runner.groups)} envs on {cfg.sim.backend}"
        + (f" in each of {dist.world_size} processes" if dist.enabled else ""),
        flush=True,
    )
    t0 = time.time()
    runner.learn(remaining, on_iteration)
    if logger is not None:
        logger.close()
    if dist.enabled:
        # One line per rank: equal checksums show the ranks' policies stayed identical.
        for side, alg in runner.learners.items():
            saved = alg.save()  # what a checkpoint holds
            checksum = distributed.state_checksum({k: saved[k] for k in ("actor_state_dict", "critic_state_dict")})
            # One write per line: print() writes the text and its newline apart, and the ranks share stdout.
            sys.stdout.write(
                f"[dist] rank {dist.rank}/{dist.world_size} {phase.name} seed {dist.seed(cfg.seed)} "
                f"{side} params {checksum}\n"
            )
            sys.stdout.flush()
    final = distributed.on_main(dist, latest_checkpoint, phase_dir)  # after rank 0 wrote the last one
    if cfg.train.export and final is not None and dist.is_main:
        export_policies(runner.inference_policies(), final / "exported")
    for group in runner.groups:
        group.close()
    say(f"[train] {phase.name}: done in {time.time() - t0:.0f}s -> {final}")
    return final


@hydra_app("config", "train")
def main(cfg: DictConfig) -> dict | None:
    from src.rl import distributed

    dist = distributed.info_from_env()
    if dist.enabled and HydraConfig.get().mode == RunMode.MULTIRUN:
        raise ValueError("-m sweeps under torchrun are not supported: launch torchrun once per configuration")
    if dist.enabled:
        # This process's GPU for the learners and the GPU sim (cuda -> cuda:LOCAL_RANK), in memory
        # only: .hydra/config.yaml keeps the values as given.
        cfg.sim.device = dist.device(str(cfg.sim.device))
        cfg.sim.backend = dist.sim_backend(str(cfg.sim.backend))
    distributed.setup(str(cfg.sim.device), dist)
    try:
        return train(cfg, dist)
    finally:
        distributed.teardown()


def train(cfg: DictConfig, dist: DistInfo | None = None) -> dict:
    from src.envs.factory import configure_torch
    from src.eval.evaluation import evaluate_after_training
    from src.rl import distributed
    from src.rl.curriculum import phases_from_config
    from src.viz.export import export_trials

    dist = dist or distributed.SINGLE
    run_dir = distributed.agree_run_dir(Path(HydraConfig.get().runtime.output_dir), dist)
    configure_torch(cfg)
    phases = phases_from_config(cfg)
    if dist.is_main:
        atomic_write_text(run_dir / "git.json", json.dumps(git_info()))
        # The saved config keeps the data paths this run used, not ${oc.env:...} lookups.
        freeze_environment_values(run_dir / ".hydra" / "config.yaml", cfg)
    final = None
    for i in range(len(phases)):
        final = run_phase(cfg, phases, i, run_dir, dist)
    result = {"run_dir": str(run_dir), "checkpoint": str(final)}
    if cfg.eval.after_train and dist.is_main:
        result["metrics"] = evaluate_after_training(
            phases[-1].config(cfg), run_dir, final, trained_fix_base=phases[-1].fix_base, export=export_trials
        )
    return result


if __name__ == "__main__":
    main()
