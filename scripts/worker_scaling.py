"""Where the time of one batched step through CPU worker processes goes:
``python scripts/worker_scaling.py [--workers 1 2] [--transport pipe shared in_parent] [--steps 200] [--repeats 3] [overrides]``.

The overrides are the benchmark's (``python -m src.bench``'s config: ``task=``, ``sim.compile=``,
``bench.hands=[right,left]``, ``bench.object=``, ...). Every env is built first (all of them see
the same seed and actions, so the same trajectories), then ``--repeats`` chunks of ``--steps``
steps are timed, interleaved across the envs so each sees the same shared, noisy machine. One JSON
line per env gives its fastest chunk (the least disturbed; ``median_steps_per_s`` too), then the
predictions:

- ``{"measure": "in_process", ...}``: one plain in-process env (``num_envs=1``), the reference:
  its steps/s and the µs of one env step.
- ``{"measure": "workers", "workers": K, "transport": "pipe" | "shared" | "in_parent", ...}``: K
  envs (:class:`src.envs.parallel.ParallelHandObjectEnv`) in K worker processes on the
  pickled-pipe or the shared-memory path, or (``in_parent``, what ``sim.env_in_parent`` does; K >= 2)
  K - 1 workers on shared memory and the last env stepped by the parent itself, inside its ``send``.
  ``steps_per_s`` counts the steps of all workers per wall second; ``us_*`` are per batched step:
  the parent's ``send`` (actions out), ``wait`` (until every worker has answered), ``decode``
  (unpickling or the one copy out of shared memory), ``batch`` (into (K, ...) tensors); each
  worker's mean ``worker_decode`` (reading its actions), ``worker_env_step`` (its
  HandObjectEnv.step), ``worker_encode`` (pickling its result, or writing its slots),
  ``worker_send`` (the reply's send call: a worker that shares a core with the parent it wakes
  may lose the core there); ``slowest_busy``: the busiest worker's decode + step + encode + send;
  ``wait_excess`` = wait - slowest_busy: signalling latency, wake-ups and the steps where another
  worker was the slow one. ``in_parent`` rows average over the worker processes and give the
  parent's own env step (and the copy of its result into the segment) as ``us_parent_env_step``.
  ``cpu_us_*`` are the same parts' CPU time (the thread's own), what each part costs on a core
  of its own; the wall times also hold the waits for a core shared with the other processes.
- ``{"measure": "round_trip", ...}``: one byte to an idle process and back through a pipe (what a
  step signal and its answer cost beyond the work, with cores to spare).
- ``{"measure": "predict", "workers": N, ...}`` (pipe and shared): what those costs predict for N workers with a core
  each plus one for the parent, stepped in lockstep: a step takes the CPU time of the worker's env
  step and of its decode/encode/send (the run with the fewest workers) + the round trip + the CPU
  time of the parent's send/decode/batch, extrapolated linearly in K from the fewest and the most
  workers measured (K=1 and K=2 by default); ``speedup_vs_one_env`` = N × env step / that. It
  leaves out that the slowest of N jittery workers gets slower as N grows, and the policy's own
  time per step in training.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

TRANSPORTS = ("pipe", "shared", "in_parent")
PARENT_PARTS = ("send", "wait", "decode", "batch")  # src.envs.parallel.PARENT_PARTS
WORKER_BUSY = ("decode", "env_step", "encode", "send")  # src.envs.parallel.WORKER_PARTS less idle
PREDICT_WORKERS = (1, 2, 4, 8, 16)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts K to measure")
    parser.add_argument("--transport", nargs="+", default=list(TRANSPORTS), choices=TRANSPORTS)
    parser.add_argument("--steps", type=int, default=200, help="batched steps per timed chunk")
    parser.add_argument("--repeats", type=int, default=3, help="timed chunks per env, interleaved across envs")
    parser.add_argument("overrides", nargs="*", help="overrides of the bench config (python -m src.bench's)")
    args = parser.parse_args(argv)
    if any(k < 1 for k in args.workers):
        parser.error(f"--workers must be >= 1, got {args.workers}")
    if "in_parent" in args.transport and not any(k >= 2 for k in args.workers):
        parser.error("--transport in_parent needs a worker count >= 2 (one env in the parent, the rest in workers)")
    if args.steps < 1 or args.repeats < 1:
        parser.error(f"--steps and --repeats must be >= 1, got {args.steps} and {args.repeats}")
    return args


def emit(line: dict) -> None:
    print(json.dumps({k: round(v, 1) if isinstance(v, float) else v for k, v in line.items()}), flush=True)


def random_actions(sides, k: int, steps: int, seed: int) -> list[dict]:
    import torch

    gen = torch.Generator().manual_seed(seed)
    return [{s: torch.randn(k, 51, generator=gen) for s in sides} for _ in range(steps)]


def _echo(conn) -> None:
    while True:
        try:
            conn.send_bytes(conn.recv_bytes())
        except EOFError:
            return


def signal_round_trip_us(start_method: str | None, trips: int = 2000) -> float:
    """One byte to an idle process and back, as a step signal and its answer travel (median µs of
    chunks of 100): the latency a lockstep step pays on top of the work, with cores to spare."""
    import multiprocessing as mp

    ctx = mp.get_context(start_method or ("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"))
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_echo, args=(child,), daemon=True)
    proc.start()
    child.close()
    try:
        chunks = []
        for _ in range(trips // 100):
            t0 = time.perf_counter()
            for _ in range(100):
                parent.send_bytes(b"s")
                parent.recv_bytes()
            chunks.append((time.perf_counter() - t0) / 100 * 1e6)
    finally:
        parent.close()
        proc.join(5.0)
    return sorted(chunks)[len(chunks) // 2]


class InProcess:
    """One plain env; ``chunk()`` times ``steps`` steps of it."""

    def __init__(self, cfg, kwargs: dict, steps: int, seed: int):
        import gymnasium as gym

        self.env = gym.make(str(cfg.task.env_id), **{**kwargs, "num_envs": 1}).unwrapped
        self.env.reset(seed=seed)
        self.actions = random_actions(self.env.sides, 1, steps, seed)
        self.env.step(self.actions[0])  # warm-up

    def chunk(self) -> dict:
        t0 = time.perf_counter()
        for a in self.actions:
            self.env.step(a)
        wall = time.perf_counter() - t0
        steps = len(self.actions)
        return {"measure": "in_process", "workers": 0, "steps_per_s": steps / wall, "us_env_step": wall / steps * 1e6}

    def close(self) -> None:
        self.env.close()


class Workers:
    """K worker processes on one transport; ``chunk()`` times ``steps`` batched steps and splits
    them into the parent's and the workers' parts."""

    def __init__(self, cfg, kwargs: dict, k: int, transport: str, steps: int, seed: int):
        from src.envs.parallel import ParallelHandObjectEnv

        self.k, self.transport = k, transport
        self.env = ParallelHandObjectEnv(
            str(cfg.task.env_id),
            kwargs,
            k,
            seed=seed,
            start_method=cfg.sim.start_method,
            shared_memory=transport != "pipe",
            in_parent=transport == "in_parent",
        )
        self.env.reset(seed=seed)
        self.actions = random_actions(self.env.sides, k, steps, seed)
        self.env.step(self.actions[0])  # warm-up; the shared path lays out its segment here

    def chunk(self) -> dict:
        env, k, steps = self.env, self.k, len(self.actions)
        parent0, workers0, shared0 = env.pipe_seconds, env.worker_seconds, env.shared_steps
        t0 = time.perf_counter()
        for a in self.actions:
            env.step(a)
        wall = time.perf_counter() - t0
        parent = {p: (v - parent0[p]) / steps * 1e6 for p, v in env.pipe_seconds.items()}
        workers = [{p: (v - w0[p]) / steps * 1e6 for p, v in w.items()} for w, w0 in zip(env.worker_seconds, workers0)]
        through_shared = env.shared_steps - shared0
        if self.transport != "pipe" and through_shared != steps:
            raise RuntimeError(f"only {through_shared} of {steps} steps went through shared memory")
        if self.transport == "in_parent":  # the last "worker" is the parent's env: its step is in us_send
            parent_env, workers = workers[-1], workers[:-1]
        busy = [sum(w[p] for p in WORKER_BUSY) for w in workers]
        row = {"measure": "workers", "workers": k, "transport": self.transport, "steps_per_s": k * steps / wall}
        row["us_step"] = wall / steps * 1e6
        for p in PARENT_PARTS:
            row[f"us_{p}"], row[f"cpu_us_{p}"] = parent[p], parent[f"cpu_{p}"]
        row["us_parent_other"] = row["us_step"] - sum(parent[p] for p in PARENT_PARTS)
        for p in WORKER_BUSY:  # the mean over worker processes
            row[f"us_worker_{p}"] = sum(w[p] for w in workers) / len(workers)
            row[f"cpu_us_worker_{p}"] = sum(w[f"cpu_{p}"] for w in workers) / len(workers)
        if self.transport == "in_parent":
            row["us_parent_env_step"] = parent_env["env_step"] + parent_env["encode"]
        row["us_slowest_busy"] = max(busy)
        row["us_wait_excess"] = parent["wait"] - max(busy)
        return row

    def close(self) -> None:
        self.env.close()


def predictions(rows: list[dict], round_trip_us: float) -> list[dict]:
    """N workers on N + 1 cores, per transport, from the CPU time of each part (what it costs on a
    core of its own): a lockstep step takes the worker's env step + its decode/encode/send (the run
    with the fewest workers: the least core sharing) + one signal round trip + the parent's
    send/decode/batch at N (linear in K through the fewest and the most workers measured)."""
    out = []
    for transport in sorted({r["transport"] for r in rows} - {"in_parent"}):  # a lockstep of workers only
        runs = sorted((r for r in rows if r["transport"] == transport), key=lambda r: r["workers"])
        parent = [(r["workers"], sum(r[f"cpu_us_{p}"] for p in ("send", "decode", "batch"))) for r in runs]
        (k0, p0), (k1, p1) = parent[0], parent[-1]
        slope = max((p1 - p0) / (k1 - k0), 0.0) if k1 != k0 else 0.0  # noise can make it negative
        fewest = runs[0]
        env_step = fewest["cpu_us_worker_env_step"]
        worker_io = sum(fewest[f"cpu_us_worker_{p}"] for p in ("decode", "encode", "send"))
        for n in PREDICT_WORKERS:
            parent_us = p0 + slope * (n - k0)
            step_us = env_step + worker_io + round_trip_us + parent_us
            out.append(
                {
                    "measure": "predict",
                    "workers": n,
                    "transport": transport,
                    "steps_per_s": n / step_us * 1e6,
                    "speedup_vs_one_env": n * env_step / step_us,  # one env alone: env_step per step
                    "us_step": step_us,
                    "us_env_step": env_step,
                    "us_worker_io": worker_io,
                    "us_round_trip": round_trip_us,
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
    # Every env is built first and their chunks interleave, so each sees the same (shared, noisy)
    # machine; the fastest of each env's chunks is the one reported (the least disturbed).
    runs = []
    try:
        runs.append(InProcess(cfg, kwargs, args.steps, seed))
        for k in args.workers:
            for transport in args.transport:
                if transport == "in_parent" and k < 2:
                    continue  # one env in the parent and none in workers: the in-process env
                runs.append(Workers(cfg, kwargs, k, transport, args.steps, seed))
        chunks: list[list[dict]] = [[] for _ in runs]
        for _ in range(args.repeats):
            for run, done in zip(runs, chunks):
                done.append(run.chunk())
    finally:
        for run in runs:
            run.close()
    best = []
    for done in chunks:
        fastest = max(done, key=lambda c: c["steps_per_s"])
        rates = sorted(c["steps_per_s"] for c in done)
        best.append({**fastest, "median_steps_per_s": rates[len(rates) // 2], "chunks": len(done)})
        emit({**best[-1], **context})
    round_trip = signal_round_trip_us(cfg.sim.start_method)
    emit({"measure": "round_trip", "us_round_trip": round_trip})
    for line in predictions(best[1:], round_trip):
        emit({**line, **context})
    return best


if __name__ == "__main__":
    main()
