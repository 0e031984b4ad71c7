"""Throughput benchmark: ``python -m src.bench [task=... sim=... bench.steps=...]``.

Measures, in one run on the same scene, control steps per second through our env (residual
actions → PD targets, contacts, features, reward terms) and raw SAPIEN/PhysX stepping of the same
trajectory (the wall time of the physics substeps inside those env steps). Prints JSON and
appends it to ``bench.csv`` in the run dir. ``overhead_ratio`` = raw / env (1.0 = our layers are free).

``bench.scaling=[1,2,4]`` repeats the measurement for each ``sim.num_envs`` and writes one row per
value. On the CPU backend K > 1 means K worker processes (``src.envs.parallel``):
``env_steps_per_s`` is then the steps of all workers together per wall second, and
``raw_steps_per_s`` is total steps / (sum of the workers' PhysX seconds / K), i.e. what K workers
would reach if each only ran PhysX, in parallel and with no waiting on each other or on the pipes;
so ``overhead_ratio`` also counts the process plumbing and cores shared by more than one worker.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import time
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from src.envs.factory import make_batched_env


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


def run_benchmark(cfg: DictConfig, num_envs: int | None = None) -> dict:
    """One row; ``num_envs`` overrides ``sim.num_envs`` (a ``bench.scaling`` entry)."""
    hands = list(cfg.bench.hands or cfg.task.hands)
    overrides = {"objects": (cfg.bench.object,)}
    if num_envs is not None:
        overrides["num_envs"] = int(num_envs)
    env = make_batched_env(cfg, hands, fix_base=bool(cfg.bench.fix_base), seed=int(cfg.seed), **overrides)
    try:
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
        # Worker processes each count their own PhysX time: the sum over K workers running side by
        # side is K times the wall time the physics alone would take.
        workers = int(getattr(env, "num_workers", 1))
        raw_time /= workers
        total = steps * int(cfg.bench.repeats) * env.num_envs
        result = {
            "task": str(cfg.task.name),
            "object": str(cfg.bench.object),
            "hands": hands,
            "fix_base": bool(cfg.bench.fix_base),
            "backend": str(cfg.sim.backend),
            "num_envs": env.num_envs,
            "workers": workers,
            "control_steps": total,
            "substeps_per_control_step": env._sim_steps_per_control,
            "env_steps_per_s": total / env_time,
            "raw_steps_per_s": total / raw_time,
            "overhead_ratio": (total / raw_time) / (total / env_time),
            "torch_threads": torch.get_num_threads(),
            "cpu_count": os.cpu_count(),
            "machine": platform.machine(),
            "processor": platform.processor() or platform.machine(),
        }
    finally:
        env.close()
    return result


def append_csv(path: Path, rows: list[dict]) -> None:
    """Append rows; an existing file with other columns is rewritten with the union of both."""
    rows = [{k: (json.dumps(v) if isinstance(v, list) else v) for k, v in r.items()} for r in rows]
    old_rows, fields = [], []
    if path.exists():
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            fields = list(reader.fieldnames or [])
            old_rows = list(reader)
    new_fields = fields + [k for r in rows for k in r if k not in fields]
    new_fields = list(dict.fromkeys(new_fields))
    if fields and new_fields == fields:
        with path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=fields).writerows(rows)
        return
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=new_fields)
        w.writeheader()
        w.writerows(old_rows + rows)


@hydra.main(config_path="../conf", config_name="bench", version_base="1.3")
def main(cfg: DictConfig) -> dict | list[dict]:
    out = Path(HydraConfig.get().runtime.output_dir)
    path = Path(str(cfg.bench.csv)) if cfg.bench.get("csv") else out / "bench.csv"
    scaling = cfg.bench.get("scaling")
    if not scaling:
        result = run_benchmark(cfg)
        print(json.dumps(result, indent=2))
        append_csv(path, [result])
        (out / "bench.json").write_text(json.dumps(result, indent=2))
        return result
    rows = []
    for k in scaling:
        row = run_benchmark(cfg, num_envs=int(k))
        print(json.dumps(row), flush=True)  # one JSON line per K
        append_csv(path, [row])
        rows.append(row)
    (out / "bench.json").write_text(json.dumps(rows, indent=2))
    return rows


if __name__ == "__main__":
    main()
