"""Throughput benchmark: ``python -m src.bench [task=... sim=... sim.num_envs=... bench.measure=[...]]``.

Measures, in one run on the same scene (``bench.measure`` picks which), after timing the scene
build itself (``build_s``: ``gym.make`` with every sub-scene, ``first_reset_s``: the first reset):

- ``env``: control steps per second through our env (residual actions → PD targets, contacts,
  features, reward terms) and raw SAPIEN/PhysX stepping of the same trajectory (the wall time of
  the physics substeps inside those env steps). ``overhead_ratio`` = raw / env (1.0 = our layers
  are free).
- ``physx``: raw PhysX alone, in-process envs only: the substeps of ``bench.steps`` control steps
  (and, on GPU, ManiSkill's fetch of the results) with the hands holding their reset targets, no
  env layers at all, synchronised at the end (``physx_steps_per_s``).
- ``inference``: env steps per second with actions from the configured actor (normaliser and MLP
  per hand, rsl-rl's inference policy) through the auto-resetting training wrapper.
- ``train``: env steps per second of whole PPO iterations (rollout with sampling, returns,
  ``agent.algorithm`` epochs of updates), ``bench.train_iterations`` of ``bench.rollout_steps``;
  also the share of time in the update.

On a GPU backend each row also has the device memory in use (``gpu_mem_used_mib``: all of the
device's, PhysX's buffers included) and torch's peak (``gpu_mem_torch_peak_mib``).

Prints JSON and appends it to ``bench.csv`` in the run dir (or ``bench.csv=<path>``), one row per
run, so runs can be compared. As each measure finishes it also prints one JSON line (``{"measure":
"build" | "first_reset" | "env" | ..., <the run's identity>, <its figures>}``, flushed; appended to
``bench.jsonl=<path>`` too), so a run killed by a timeout keeps the figures it had.
``bench.object=null`` benchmarks every object of ``objects.names`` (sub-scene i holds object i mod
their count). ``bench.scaling=[1,2,4]`` repeats everything for each ``sim.num_envs`` and writes one
row per value. On the CPU backend K > 1 means K worker processes
(``src.envs.parallel``): steps/s are then the steps of all workers together per wall second, and
``raw_steps_per_s`` is total steps / (sum of the workers' PhysX seconds / K), i.e. what K workers
would reach if each only ran PhysX, in parallel and with no waiting on each other or on the pipes;
so ``overhead_ratio`` also counts the process plumbing and cores shared by more than one worker;
``us_parent_send`` / ``_wait`` / ``_decode`` / ``_batch`` then say where the parent's time of a
batched step goes (``src.envs.parallel``).
"""

from __future__ import annotations

import csv
import json
import os
import platform
import time
from pathlib import Path

import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from src.cli import hydra_app
from src.config.schema import BENCH_IDENTITY as IDENTITY
from src.config.schema import BENCH_MEASURES as MEASURES
from src.envs.factory import configure_torch, make_batched_env
from src.rl.multi_agent import MultiHandRunner, agent_train_cfg
from src.rl.vecenv import HandGroupEnv


def time_env_steps(env, steps: int, seed: int) -> tuple[float, dict[str, float]]:
    """(wall time of ``steps`` env steps with random residuals, seconds per stage of those steps)."""
    gen = torch.Generator().manual_seed(seed)
    actions = [
        {s: torch.randn(env.num_envs, 51, generator=gen).to(env.device) for s in env.sides} for _ in range(steps)
    ]
    env.step(actions[0])  # warm-up: first step builds caches
    before = dict(env.stage_seconds)
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    sync(env)
    wall = time.perf_counter() - t0
    return wall, {k: v - before[k] for k, v in env.stage_seconds.items()}


def sync(env) -> None:
    if env.gpu_sim_enabled:
        torch.cuda.synchronize()


def measure_env(env, steps: int, repeats: int, seed: int) -> dict:
    """Env steps/s, raw PhysX steps/s of the same trajectory, and the time per stage of a step."""
    # "Raw" = the PhysX substeps of the very same trajectory (same scene, same contacts), timed
    # inside the env; everything else in an env step is our layers plus ManiSkill's bookkeeping.
    env_time, stages, pipe = 0.0, {}, {}
    for _ in range(repeats):
        env.reset(seed=seed)
        before = dict(getattr(env, "pipe_seconds", {}))
        wall, spent = time_env_steps(env, steps, seed)
        env_time += wall
        stages = {k: stages.get(k, 0.0) + v for k, v in spent.items()}
        after = getattr(env, "pipe_seconds", {})  # worker processes: the parent's parts of each step
        pipe = {k: pipe.get(k, 0.0) + after[k] - before.get(k, 0.0) for k in after if not k.startswith("cpu_")}
    # Worker processes each count their own stage times: the sum over K workers running side by
    # side is K times the wall time each stage alone would take.
    workers = int(getattr(env, "num_workers", 1))
    raw_time = stages["physics"] / workers
    total = steps * repeats * env.num_envs
    row = {
        "control_steps": total,
        "env_steps_per_s": total / env_time,
        "raw_steps_per_s": total / raw_time,
        "overhead_ratio": env_time / raw_time,
    }
    # Microseconds per control step of one env (one worker); "other" is ManiSkill's step and
    # whatever of ours is not a timed stage (with K workers: also the pipes and waiting; the
    # us_parent_* columns time the parent's side of them).
    per_step = {k: v / (steps * repeats) * 1e6 / workers for k, v in stages.items()}
    per_step["other"] = env_time / (steps * repeats) * 1e6 - sum(per_step.values())
    row.update({f"us_{k}": round(v, 1) for k, v in per_step.items()})
    # With K workers, where the time of a batched step goes in the parent (wall µs per batched step,
    # not per env as above): sending the actions, waiting for the slowest worker, decoding, batching.
    row.update({f"us_parent_{k}": round(v / (steps * repeats) * 1e6, 1) for k, v in pipe.items()})
    return row


def measure_physx(env, steps: int, seed: int) -> dict:
    """PhysX substeps (+ the GPU fetch ManiSkill does after them) per second, without our layers."""
    scene = getattr(env, "scene", None)
    if scene is None:  # CPU worker processes: measure_env's raw_steps_per_s is their raw figure
        return {}
    env.reset(seed=seed)
    substeps, gpu = int(env._sim_steps_per_control), bool(env.gpu_sim_enabled)

    def control_step():
        for _ in range(substeps):
            scene.step()
        if gpu:
            scene._gpu_fetch_all()

    control_step()  # warm-up
    sync(env)
    t0 = time.perf_counter()
    for _ in range(steps):
        control_step()
    sync(env)
    return {"physx_steps_per_s": steps * env.num_envs / (time.perf_counter() - t0)}


def gpu_memory() -> dict:
    """Device memory now (all of it in use, PhysX's buffers included) and torch's peak, in MiB."""
    free, total = torch.cuda.mem_get_info()
    return {
        "gpu_mem_used_mib": round((total - free) / 2**20),
        "gpu_mem_total_mib": round(total / 2**20),
        "gpu_mem_torch_peak_mib": round(torch.cuda.max_memory_allocated() / 2**20),
    }


def measure_inference(runner: MultiHandRunner, steps: int) -> dict:
    group = runner.groups[0]
    policies = runner.inference_policies()
    obs = group.get_observations()
    with torch.inference_mode():
        obs, *_ = group.step({s: policies[s](obs[s]) for s in group.sides})  # warm-up
        sync(group.env)
        t0 = time.perf_counter()
        for _ in range(steps):
            obs, *_ = group.step({s: policies[s](obs[s]) for s in group.sides})
        sync(group.env)
    wall = time.perf_counter() - t0
    return {"inference_steps_per_s": steps * group.num_envs / wall}


def measure_train(runner: MultiHandRunner, iterations: int) -> dict:
    stats = []
    runner.learn(1)  # warm-up: first rollout and update allocate storage and optimiser state
    t0 = time.perf_counter()
    runner.learn(iterations, lambda it, s: stats.append(s))
    wall = time.perf_counter() - t0
    steps = iterations * runner.num_steps_per_env * sum(g.num_envs for g in runner.groups)
    learn = sum(s["time/learn_s"] for s in stats)
    return {
        "train_steps_per_s": steps / wall,
        "train_update_share": learn / wall,
        "train_iterations": iterations,
        "rollout_steps": runner.num_steps_per_env,
    }


def run_benchmark(cfg: DictConfig, num_envs: int | None = None, emit=None) -> dict:
    """One row; ``num_envs`` overrides ``sim.num_envs`` (a ``bench.scaling`` entry). ``emit(line)`` gets
    each measure's figures as it finishes, with the run's identity (and, on GPU, the memory in use)."""
    measures = list(cfg.bench.measure)
    unknown = sorted(set(measures) - set(MEASURES))
    if unknown:
        raise ValueError(f"bench.measure has unknown entries {unknown}; choose from {list(MEASURES)}")
    hands = list(cfg.bench.hands or cfg.task.hands)
    objects = tuple(cfg.objects.names) if cfg.bench.object is None else (str(cfg.bench.object),)
    overrides = {"objects": objects}
    if num_envs is not None:
        overrides["num_envs"] = int(num_envs)
    seed, steps = int(cfg.seed), int(cfg.bench.steps)
    if torch.cuda.is_available():
        torch.cuda.reset_peak_memory_stats()
    # The steady state of a long run: the step math compiled from the first step (sim.compile), so
    # the first reset includes the compile (seconds; more on a cold cache).
    cfg = OmegaConf.merge(cfg, {"sim": {"compile_after_steps": 0}})
    t0 = time.perf_counter()
    env = make_batched_env(cfg, hands, fix_base=bool(cfg.bench.fix_base), seed=seed, **overrides)
    build_s = time.perf_counter() - t0
    # Everything the row needs from the env is read while it is open: ManiSkill's close() drops
    # the scene, after which even env.gpu_sim_enabled raises.
    gpu_sim = bool(env.gpu_sim_enabled)
    result = {
        "task": str(cfg.task.name),
        "object": "+".join(objects),
        "hands": hands,
        "fix_base": bool(cfg.bench.fix_base),
        "backend": str(cfg.sim.backend),
        "compile": cfg.sim.compile,
        "num_envs": env.num_envs,
        "workers": int(getattr(env, "num_workers", 1)),
        "substeps_per_control_step": env._sim_steps_per_control,
        "build_s": round(build_s, 3),
        "device": torch.cuda.get_device_name() if gpu_sim else "cpu",
        "learner_device": str(cfg.sim.device),
    }
    run = {k: result[k] for k in IDENTITY}

    def done(measure: str, figures: dict) -> None:
        result.update(figures)
        if emit is not None:
            emit({"measure": measure, **run, **figures, **(gpu_memory() if gpu_sim else {})})

    done("build", {"build_s": result["build_s"]})
    try:
        t0 = time.perf_counter()
        env.reset(seed=seed)
        done("first_reset", {"first_reset_s": round(time.perf_counter() - t0, 3)})
        step_fn = getattr(env, "_step_fn", None)  # in-process envs: did the step math compile?
        if getattr(step_fn, "fallback_reason", None):
            result["compile_fallback"] = step_fn.fallback_reason
        if "env" in measures:
            done("env", measure_env(env, steps, int(cfg.bench.repeats), seed))
        if "physx" in measures:
            done("physx", measure_physx(env, steps, seed))
        if "inference" in measures or "train" in measures:
            train_cfg = agent_train_cfg(cfg)  # a fresh container
            train_cfg["num_steps_per_env"] = int(cfg.bench.rollout_steps)
            group = HandGroupEnv(env, max_episode_length=int(cfg.task.episode_length))
            torch.manual_seed(seed)
            runner = MultiHandRunner([group], train_cfg, device=str(cfg.sim.device))
            if "inference" in measures:
                done("inference", measure_inference(runner, steps))
            if "train" in measures:
                done("train", measure_train(runner, int(cfg.bench.train_iterations)))
        if gpu_sim:
            result.update(gpu_memory())
    finally:
        env.close()
    result.update(
        {
            "torch_threads": torch.get_num_threads(),
            "cpu_count": os.cpu_count(),
            "machine": platform.machine(),
            "processor": platform.processor() or platform.machine(),
        }
    )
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


def measure_printer(jsonl: str | None):
    """``emit`` for :func:`run_benchmark`: one JSON line per measure on stdout and in ``jsonl``, flushed."""

    def emit(line: dict) -> None:
        text = json.dumps(line)
        print(text, flush=True)
        if jsonl:
            with open(jsonl, "a") as f:
                f.write(text + "\n")

    return emit


@hydra_app("bench", "bench")
def main(cfg: DictConfig) -> dict | list[dict]:
    out = Path(HydraConfig.get().runtime.output_dir)
    configure_torch(cfg)
    path = Path(str(cfg.bench.csv)) if cfg.bench.csv else out / "bench.csv"
    emit = measure_printer(cfg.bench.jsonl)
    scaling = cfg.bench.scaling
    if not scaling:
        result = run_benchmark(cfg, emit=emit)
        print(json.dumps(result, indent=2))
        append_csv(path, [result])
        (out / "bench.json").write_text(json.dumps(result, indent=2))
        return result
    rows = []
    for k in scaling:
        row = run_benchmark(cfg, num_envs=int(k), emit=emit)
        print(json.dumps(row), flush=True)  # one JSON line per K
        append_csv(path, [row])
        rows.append(row)
    (out / "bench.json").write_text(json.dumps(rows, indent=2))
    return rows


if __name__ == "__main__":
    main()
