"""Throughput benchmark: ``python -m src.bench [task=... sim=... bench.steps=...]``.

Measures, in one run on the same scene, control steps per second through our env (residual
actions → PD targets, contacts, features, reward terms) and raw SAPIEN/PhysX stepping of the same
trajectory (the wall time of the physics substeps inside those env steps). Prints JSON and
appends it to ``bench.csv`` in the run dir. ``overhead_ratio`` = raw / env (1.0 = our layers are free).
"""

from __future__ import annotations

import csv
import json
import platform
import time
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from src.envs.factory import make_env


def time_env_steps(env, steps: int, seed: int) -> tuple[float, float]:
    """(wall time of ``steps`` env steps, of which time inside PhysX's substeps) with random residuals."""
    gen = torch.Generator().manual_seed(seed)
    actions = [{s: torch.randn(env.num_envs, 51, generator=gen).to(env.device) for s in env.sides} for _ in range(steps)]
    env.step(actions[0])  # warm-up: first step builds caches
    sim_before = env.sim_seconds
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    if env.gpu_sim_enabled:
        torch.cuda.synchronize()
    return time.perf_counter() - t0, env.sim_seconds - sim_before


def run_benchmark(cfg: DictConfig) -> dict:
    hands = list(cfg.bench.hands or cfg.task.hands)
    env = make_env(cfg, hands, fix_base=bool(cfg.bench.fix_base), objects=(cfg.bench.object,))
    env.reset(seed=int(cfg.seed))
    steps = int(cfg.bench.steps)
    # "Raw" = the PhysX substeps of the very same trajectory (same scene, same contacts), timed
    # inside the env; everything else in an env step is our layers plus ManiSkill's bookkeeping.
    env_time = raw_time = 0.0
    for _ in range(int(cfg.bench.repeats)):
        env.reset(seed=int(cfg.seed))
        wall, sim = time_env_steps(env, steps, int(cfg.seed))
        env_time += wall
        raw_time += sim
    total = steps * int(cfg.bench.repeats) * env.num_envs
    result = {
        "task": str(cfg.task.name),
        "object": str(cfg.bench.object),
        "hands": hands,
        "fix_base": bool(cfg.bench.fix_base),
        "backend": str(cfg.sim.backend),
        "num_envs": env.num_envs,
        "control_steps": total,
        "substeps_per_control_step": env._sim_steps_per_control,
        "env_steps_per_s": total / env_time,
        "raw_steps_per_s": total / raw_time,
        "overhead_ratio": (total / raw_time) / (total / env_time),
        "torch_threads": torch.get_num_threads(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
    }
    env.close()
    return result


@hydra.main(config_path="../conf", config_name="bench", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    result = run_benchmark(cfg)
    print(json.dumps(result, indent=2))
    out = Path(HydraConfig.get().runtime.output_dir)
    path = Path(str(cfg.bench.csv)) if cfg.bench.get("csv") else out / "bench.csv"
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(result))
        if new:
            w.writeheader()
        w.writerow({k: (json.dumps(v) if isinstance(v, list) else v) for k, v in result.items()})
    (out / "bench.json").write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
