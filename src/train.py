"""Train ArtiGrasp policies: ``python -m src.train task=articulate curriculum=phase1``.

Builds the task envs for each curriculum phase, one rsl-rl PPO learner per hand, and runs the
phases in order. Everything goes to Hydra's run dir; running again with the same
``hydra.run.dir`` resumes from the last complete checkpoint.
"""

from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from src.envs.factory import make_batched_env
from src.rl.checkpoints import atomic_write_text, latest_checkpoint, list_checkpoints, load_hand_state, save_checkpoint
from src.rl.curriculum import HANDOFF_LOAD_CFG, Phase, init_source, phases_from_config
from src.rl.export import export_policies
from src.rl.logger import RunLogger
from src.rl.multi_agent import MultiHandRunner
from src.rl.vecenv import HandGroupEnv


def agent_train_cfg(cfg: DictConfig) -> dict:
    train_cfg = OmegaConf.to_container(cfg.agent, resolve=True)
    dist = train_cfg["actor"]["distribution_cfg"]
    dist["std_range"] = tuple(dist["std_range"])
    return train_cfg


def git_info() -> dict:
    def run(*args):
        try:
            return subprocess.run(["git", *args], capture_output=True, text=True, check=True, timeout=10).stdout.strip()
        except Exception:
            return None

    return {"sha": run("rev-parse", "HEAD"), "dirty": bool(run("status", "--porcelain"))}


def build_runner(cfg: DictConfig, phase: Phase) -> MultiHandRunner:
    groups = []
    for i, hands in enumerate(phase.env_hand_groups(list(cfg.task.hands))):
        # sim.num_envs > 1 on the CPU backend: worker processes seeded seed + 1000·i + worker.
        seed = int(cfg.seed) + 1000 * i
        try:
            env = make_batched_env(cfg, hands, phase.fix_base, seed=seed)
            env.reset(seed=seed)
            groups.append(HandGroupEnv(env, max_episode_length=int(cfg.task.episode_length)))
        except BaseException:
            for group in groups:  # worker processes of the groups built so far
                group.close()
            raise
    torch.manual_seed(int(cfg.seed))
    return MultiHandRunner(groups, agent_train_cfg(cfg), device=str(cfg.sim.device),
                           actor_output_gain=cfg.train.get("actor_output_gain"))


def run_phase(cfg: DictConfig, phases: list[Phase], index: int, run_dir: Path) -> Path:
    phase = phases[index]
    phase_dir = run_dir / phase.name
    target = int(cfg.train.iterations)
    done = list_checkpoints(phase_dir)
    if cfg.train.resume and done and done[-1][0] >= target:
        print(f"[train] {phase.name}: already complete ({done[-1][1]}), skipping")
        return done[-1][1]
    runner = build_runner(cfg, phase)
    last = latest_checkpoint(phase_dir) if cfg.train.resume else None
    if last is not None:
        runner.load_state_dicts({s: load_hand_state(last, s) for s in runner.sides})
        print(f"[train] {phase.name}: resuming from {last} (iteration {runner.iteration})")
    else:
        source = init_source(cfg, phases, index, run_dir)
        if source is not None:
            runner.load_state_dicts({s: load_hand_state(source, s) for s in runner.sides}, load_cfg=HANDOFF_LOAD_CFG)
            print(f"[train] {phase.name}: initialised from {source}")
    logger = RunLogger(run_dir, str(cfg.logger.name), prefix=phase.name, total=target,
                       log_interval=int(cfg.train.log_interval),
                       wandb_cfg=OmegaConf.to_container(cfg.logger) if cfg.logger.name == "wandb" else None)
    save_every = max(1, int(cfg.train.save_interval))
    meta = {"phase": phase.name, "task": str(cfg.task.name)}

    def on_iteration(it: int, stats: dict) -> None:
        logger.log(it, stats)
        if it % save_every == 0 or it == target:
            save_checkpoint(phase_dir, it, runner.state_dicts(meta), meta)

    remaining = target - runner.iteration
    print(f"[train] {phase.name}: {remaining} iterations x {runner.num_steps_per_env} steps, hands "
          f"{runner.sides}, base {'fixed' if phase.fix_base else 'free'}, "
          f"{sum(g.num_envs for g in runner.groups)} envs on {cfg.sim.backend}", flush=True)
    t0 = time.time()
    runner.learn(remaining, on_iteration)
    logger.close()
    final = latest_checkpoint(phase_dir)
    if cfg.train.export and final is not None:
        export_policies(runner.inference_policies(), final / "exported")
    for group in runner.groups:
        group.close()
    print(f"[train] {phase.name}: done in {time.time() - t0:.0f}s -> {final}")
    return final


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> dict | None:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    if cfg.train.get("torch_threads"):
        # Tiny MLPs and batched env math: extra intra-op threads only contend with the simulator.
        torch.set_num_threads(int(cfg.train.torch_threads))
    phases = phases_from_config(cfg)
    atomic_write_text(run_dir / "git.json", json.dumps(git_info()))
    final = None
    for i in range(len(phases)):
        final = run_phase(cfg, phases, i, run_dir)
    result = {"run_dir": str(run_dir), "checkpoint": str(final)}
    if cfg.eval.after_train:
        from src.evaluate import evaluate_checkpoint

        metrics = evaluate_checkpoint(cfg, final, run_dir / "metrics.json", fix_base=phases[-1].fix_base)
        result["metrics"] = metrics
    return result


if __name__ == "__main__":
    main()
