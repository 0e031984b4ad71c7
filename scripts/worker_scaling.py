"""Where the time of one batched step through CPU worker processes goes:
``python scripts/worker_scaling.py [--workers 1 2] [--transport pipe shared] [--steps 300] [overrides]``.

The overrides are the benchmark's (``python -m src.bench``'s config: ``task=``, ``sim.compile=``,
``bench.hands=[right,left]``, ``bench.object=``, ...). Prints JSON lines, flushed as each finishes:

- ``{"measure": "in_process", ...}``: one plain in-process env (``num_envs=1``), the reference:
  its steps/s and the µs of one env step.
- ``{"measure": "workers", "workers": K, "transport": "pipe" | "shared", ...}``: K worker processes
  (:class:`src.envs.parallel.ParallelHandObjectEnv`), the pickled-pipe or the shared-memory path.
  ``steps_per_s`` counts the steps of all workers per wall second; ``us_*`` are per batched step:
  the parent's ``send`` (actions out), ``wait`` (until every worker has answered), ``decode``
  (unpickling or the one copy out of shared memory), ``batch`` (into (K, ...) tensors); each
  worker's mean ``worker_decode`` (reading its actions), ``worker_env_step`` (its
  HandObjectEnv.step), ``worker_encode`` (pickling its result, or writing its slots),
  ``worker_send`` (the reply's send call: a worker that shares a core with the parent it wakes
  may lose the core there); ``slowest_busy``: the busiest worker's decode + step + encode + send;
  ``wait_excess`` = wait - slowest_busy: signalling latency, wake-ups and the steps where another
  worker was the slow one.
- ``{"measure": "predict", "workers": N, ...}``: what those costs predict for N workers with a core
  each plus one for the parent, stepped in lockstep: a step takes the in-process env step + the
  worker's own decode/encode/send and the wait_excess (the signals' round trip) of the run with the
  fewest workers + the parent's send/decode/batch/other, extrapolated linearly in K from the
  fewest and the most workers measured (K=1 and K=2 by default). It leaves out that the slowest
  of N jittery workers gets slower as N grows.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

TRANSPORTS = ("pipe", "shared")
PREDICT_WORKERS = (1, 2, 4, 8, 16)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts K to measure")
    parser.add_argument("--transport", nargs="+", default=list(TRANSPORTS), choices=TRANSPORTS)
    parser.add_argument("--steps", type=int, default=300, help="timed batched steps per run")
    parser.add_argument("overrides", nargs="*", help="overrides of the bench config (python -m src.bench's)")
    args = parser.parse_args(argv)
    if any(k < 1 for k in args.workers):
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    return args


def emit(line: dict) -> None:
    print(json.dumps({k: round(v, 1) if isinstance(v, float) else v for k, v in line.items()}), flush=True)


def random_actions(sides, k: int, steps: int, seed: int) -> list[dict]:
    import torch

    gen = torch.Generator().manual_seed(seed)
    return [{s: torch.randn(k, 51, generator=gen) for s in sides} for _ in range(steps)]


def time_in_process(cfg, kwargs: dict, steps: int, seed: int) -> dict:
    import gymnasium as gym

    env = gym.make(str(cfg.task.env_id), **{**kwargs, "num_envs": 1}).unwrapped
    try:
        env.reset(seed=seed)
        actions = random_actions(env.sides, 1, steps + 1, seed)
        env.step(actions[0])  # warm-up
        t0 = time.perf_counter()
        for a in actions[1:]:
            env.step(a)
        wall = time.perf_counter() - t0
    finally:
        env.close()
    return {"measure": "in_process", "workers": 0, "steps_per_s": steps / wall, "us_env_step": wall / steps * 1e6}


def time_workers(cfg, kwargs: dict, k: int, transport: str, steps: int, seed: int) -> dict:
    from src.envs.parallel import ParallelHandObjectEnv

    env = ParallelHandObjectEnv(
        str(cfg.task.env_id),
        kwargs,
        k,
        seed=seed,
        start_method=cfg.sim.start_method,
        shared_memory=transport == "shared",
    )
    try:
        env.reset(seed=seed)
        actions = random_actions(env.sides, k, steps + 1, seed)
        env.step(actions[0])  # warm-up; the shared path lays out its segment here
        parent0, workers0 = dict(env.pipe_seconds), env.worker_seconds
        shared0 = env.shared_steps
        t0 = time.perf_counter()
        for a in actions[1:]:
            env.step(a)
        wall = time.perf_counter() - t0
        parent = {p: (env.pipe_seconds[p] - parent0[p]) / steps * 1e6 for p in parent0}
        workers = [{p: (w[p] - w0[p]) / steps * 1e6 for p in w} for w, w0 in zip(env.worker_seconds, workers0)]
        through_shared = env.shared_steps - shared0
    finally:
        env.close()
    if transport == "shared" and through_shared != steps:
        raise RuntimeError(f"only {through_shared} of {steps} steps went through shared memory")
    busy = [w["decode"] + w["env_step"] + w["encode"] + w["send"] for w in workers]
    row = {"measure": "workers", "workers": k, "transport": transport, "steps_per_s": k * steps / wall}
    row["us_step"] = wall / steps * 1e6
    row.update({f"us_{p}": v for p, v in parent.items()})
    row["us_parent_other"] = row["us_step"] - sum(parent.values())
    for p in ("decode", "env_step", "encode", "send"):
        row[f"us_worker_{p}"] = sum(w[p] for w in workers) / k
    row["us_slowest_busy"] = max(busy)
    row["us_wait_excess"] = parent["wait"] - max(busy)
    return row


def predictions(in_process: dict, rows: list[dict]) -> list[dict]:
    """N workers on N + 1 cores, per transport: N / (in-process env step + worker I/O + signal
    round trip + parent(N)) steps per second."""
    out = []
    for transport in sorted({r["transport"] for r in rows}):
        runs = sorted((r for r in rows if r["transport"] == transport), key=lambda r: r["workers"])
        parent = [(r["workers"], r["us_send"] + r["us_decode"] + r["us_batch"] + r["us_parent_other"]) for r in runs]
        (k0, p0), (k1, p1) = parent[0], parent[-1]
        slope = (p1 - p0) / (k1 - k0) if k1 != k0 else 0.0
        # The fewest workers share the fewest cores: their worker-side costs are the least inflated.
        fewest = runs[0]
        worker_io = fewest["us_worker_decode"] + fewest["us_worker_encode"] + fewest["us_worker_send"]
        latency = max(fewest["us_wait_excess"], 0.0)
        for n in PREDICT_WORKERS:
            parent_us = max(p0 + slope * (n - k0), 0.0)
            step_us = in_process["us_env_step"] + worker_io + latency + parent_us
            out.append(
                {
                    "measure": "predict",
                    "workers": n,
                    "transport": transport,
                    "steps_per_s": n / step_us * 1e6,
                    "speedup_vs_in_process": n / step_us * 1e6 / in_process["steps_per_s"],
                    "us_step": step_us,
                    "us_env_step": in_process["us_env_step"],
                    "us_worker_io": worker_io,
                    "us_latency": latency,
                    "us_parent": parent_us,
                }
            )
    return out


def main(argv: list[str] | None = None) -> list[dict]:
    args = parse_args(argv)
    from src.cli import compose
    from src.envs.factory import configure_torch, gym_kwargs

    cfg = compose("bench", list(args.overrides))
    configure_torch(cfg)
    hands = list(cfg.bench.hands or cfg.task.hands)
    objects = tuple(cfg.objects.names) if cfg.bench.object is None else (str(cfg.bench.object),)
    kwargs = {**gym_kwargs(cfg, hands, fix_base=bool(cfg.bench.fix_base)), "objects": objects}
    seed = int(cfg.seed)
    context = {"task": str(cfg.task.name), "hands": hands, "object": "+".join(objects), "steps": args.steps}
    lines = [time_in_process(cfg, kwargs, args.steps, seed)]
    emit({**lines[0], **context})
    rows = []
    for k in args.workers:
        for transport in args.transport:
            rows.append(time_workers(cfg, kwargs, k, transport, args.steps, seed))
            emit({**rows[-1], **context})
    for line in predictions(lines[0], rows):
        emit({**line, **context})
    return lines + rows


if __name__ == "__main__":
    main()
