"""K single-env CPU workers behind one batched env with the interface of a K-sub-scene GPU env.

PhysX on the CPU holds one sub-scene per ManiSkill env object, so CPU parallelism means processes:
:class:`ParallelHandObjectEnv` runs one ``HandObjectEnv(num_envs=1)`` per worker process and
batches their results along dim 0, so :class:`src.rl.vecenv.HandGroupEnv` steps it exactly as it
steps a GPU env with N = K sub-scenes (``obs["extra"][side]`` (K, D), ``info["hand_reward"][side]``
(K,), partial resets through ``options={"env_idx": ...}``).

Worker ``i`` is seeded with ``seed + i`` (its global torch/numpy RNG at start, and ``reset(seed=s)``
resets it with ``s + i``), so worker 0 reproduces a plain in-process env reset with the same seed.
Objects are dealt round-robin (:func:`assign_objects`); a worker with several objects cycles
through them by reconfiguring at every reset, as ``HandObjectEnv`` does on its own.

Only numpy arrays and plain Python values cross the pipes: torch tensors would be sent through
shared-memory file descriptors, which costs more than copying a few hundred floats.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import traceback
import weakref
from collections.abc import Sequence

import numpy as np
import torch

from src.config.schema import ObjectsConfig

#: How long close() waits for a worker to exit cleanly before terminating it (s).
CLOSE_TIMEOUT_S = 5.0
#: While waiting for a reply, how often to check that the worker is still alive (s).
POLL_S = 0.5


def assign_objects(objects: Sequence[str], num_workers: int) -> list[list[str]]:
    """Round-robin: worker i gets objects[i], objects[i + K], ...; with fewer objects than workers,
    objects[i % len(objects)], so every object is simulated and no worker idles."""
    objects = list(objects)
    if not objects:
        raise ValueError("at least one object is needed")
    n, k = len(objects), int(num_workers)
    return [[objects[j % n] for j in range(i, max(n, k), k)] for i in range(k)]


def _to_numpy(tree):
    if isinstance(tree, torch.Tensor):
        return tree.detach().cpu().numpy()
    if isinstance(tree, dict):
        return {k: _to_numpy(v) for k, v in tree.items()}
    if isinstance(tree, (list, tuple)):
        return type(tree)(_to_numpy(v) for v in tree)
    return tree


def _batch(trees: list):
    """Per-worker results (leading dim 1, as a num_envs=1 env returns them) -> one (K, ...) tree."""
    first = trees[0]
    if isinstance(first, dict):
        return {k: _batch([t[k] for t in trees]) for k in first}
    if isinstance(first, np.ndarray):
        if all(t.ndim >= 1 and t.shape[0] == 1 for t in trees):
            return torch.from_numpy(np.concatenate(trees, axis=0))
        return torch.from_numpy(np.stack(trees, axis=0))
    if isinstance(first, (bool, int, float, np.generic)):
        return torch.as_tensor(np.asarray(trees))
    return list(trees)


#: Reset options that may hold one row per env (see HandObjectEnv._initialize_episode).
PER_ENV_OPTIONS = (
    "reference_index",
    "articulation_reference_index",
    "target_angle",
    "target_base_offset",
    "target_base_pose",
)


def _worker_options(options: dict, i: int, num_workers: int) -> dict:
    """Worker i's reset options: row i of each per-env option given for all K envs, the rest as is."""
    out = dict(options)
    for key in PER_ENV_OPTIONS:
        value = out.get(key)
        per_env_ndim = 2 if key.startswith("target_base") else 1  # a (6,) offset is one offset for all envs
        if isinstance(value, np.ndarray) and value.ndim == per_env_ndim and value.shape[0] == num_workers:
            out[key] = value[i : i + 1]
    return out


def _worker(index: int, conn, env_id: str, kwargs: dict, seed: int) -> None:
    # Ctrl-C reaches the whole process group; the parent decides when workers stop (close()),
    # so a worker must not die halfway through a reply.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    env = None
    try:
        torch.set_num_threads(1)  # one core per worker: intra-op threads would only contend
        np.random.seed(seed)
        torch.manual_seed(seed)
        import gymnasium as gym

        import src.envs  # noqa: F401  (registers the env ids in this process)

        env = gym.make(env_id, **kwargs).unwrapped
        conn.send(
            (
                "ok",
                {
                    "sides": tuple(env.sides),
                    "sim_steps_per_control": int(env._sim_steps_per_control),
                    "object_names": list(env.object_names),
                    "episode_metrics": tuple(env.episode_metrics),
                },
            )
        )
    except Exception as exc:
        conn.send(("error", (f"{type(exc).__name__}: {exc}", traceback.format_exc())))
        conn.close()
        return
    while True:
        try:
            cmd, arg = conn.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            break  # the parent is gone
        try:
            if cmd == "step":
                out = env.step({s: torch.from_numpy(a) for s, a in arg.items()})
                conn.send(("ok", _to_numpy(out)))
            elif cmd == "reset":
                seed_i, options = arg
                conn.send(("ok", _to_numpy(env.reset(seed=seed_i, options=options))))
            elif cmd == "get_attr":
                conn.send(("ok", _to_numpy(getattr(env, arg))))
            elif cmd == "close":
                break
            else:
                raise ValueError(f"unknown command {cmd!r}")
        except Exception as exc:
            try:
                conn.send(("error", (f"{type(exc).__name__}: {exc}", traceback.format_exc())))
            except (BrokenPipeError, OSError):
                break
    try:
        env.close()
    finally:
        conn.close()


def _shutdown(procs: list, conns: list) -> None:
    """Stop every worker: ask, then terminate, then kill. Also run by the GC finalizer and at exit."""
    for conn, proc in zip(conns, procs):
        if proc.is_alive():
            try:
                conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
    for proc in procs:
        proc.join(CLOSE_TIMEOUT_S)
        if proc.is_alive():
            proc.terminate()
            proc.join(1.0)
        if proc.is_alive():
            proc.kill()
            proc.join()
    for conn in conns:
        conn.close()
    procs.clear()
    conns.clear()


class ParallelHandObjectEnv:
    """``num_workers`` HandObjectEnv processes stepped in lockstep as one batched env.

    ``env_kwargs`` are the keyword arguments of ``gym.make(env_id, ...)`` for one env; every worker
    gets them with ``num_envs=1`` and its own objects (``worker_objects``, by default
    :func:`assign_objects`). Errors in a worker, or a worker that died, raise ``RuntimeError``
    naming the worker; the env is closed then, since the other workers are mid-command.
    """

    def __init__(
        self,
        env_id: str,
        env_kwargs: dict,
        num_workers: int,
        seed: int = 0,
        worker_objects: Sequence[Sequence[str]] | None = None,
        start_method: str | None = None,
    ):
        if num_workers < 1:
            raise ValueError(f"num_workers must be >= 1, got {num_workers}")
        self.num_envs = self.num_workers = int(num_workers)
        self.device = torch.device("cpu")
        self.gpu_sim_enabled = False
        self.seed = int(seed)
        cfg = env_kwargs.get("cfg")
        objects = env_kwargs.get("objects") or (cfg.objects.names if cfg is not None else ObjectsConfig().names)
        objects = [objects] if isinstance(objects, str) else list(objects)
        self.worker_objects = [list(o) for o in (worker_objects or assign_objects(objects, self.num_workers))]
        if len(self.worker_objects) != self.num_workers:
            raise ValueError(f"worker_objects has {len(self.worker_objects)} entries for {self.num_workers} workers")
        # SAPIEN/PhysX state must not be inherited through fork(): workers start from a fresh
        # interpreter (spawn) or from the clean forkserver process.
        method = start_method or ("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")
        ctx = mp.get_context(method)
        if method == "forkserver":
            # Importing torch costs ~2 s per worker; the forkserver imports it once and each worker
            # forks from there. Forking after a bare torch import is what DataLoader workers do all
            # the time; SAPIEN and ManiSkill are still imported only inside the workers. Takes
            # effect when this process first starts its forkserver.
            ctx.set_forkserver_preload(["torch"])
        self._procs: list = []
        self._conns: list = []
        self._closed = False
        # Holds the lists, not self, so a forgotten env is still shut down when collected.
        self._finalizer = weakref.finalize(self, _shutdown, self._procs, self._conns)
        try:
            for i in range(self.num_workers):
                parent, child = ctx.Pipe()
                kwargs = {**env_kwargs, "num_envs": 1, "objects": tuple(self.worker_objects[i])}
                proc = ctx.Process(
                    target=_worker,
                    args=(i, child, env_id, kwargs, self.seed + i),
                    name=f"hand-env-worker-{i}",
                    daemon=True,
                )
                proc.start()
                child.close()  # so the parent sees EOF when the worker exits
                self._procs.append(proc)
                self._conns.append(parent)
            meta = [self._recv(i, "start") for i in range(self.num_workers)]
        except BaseException:
            self.close()
            raise
        self.sides = meta[0]["sides"]
        self._sim_steps_per_control = meta[0]["sim_steps_per_control"]
        self.object_names = list(dict.fromkeys(n for m in meta for n in m["object_names"]))
        self.episode_metrics = meta[0]["episode_metrics"]
        self._last_obs: list = [None] * self.num_workers

    # ------------------------------------------------------------------ plumbing
    @property
    def unwrapped(self) -> ParallelHandObjectEnv:
        return self

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self._procs]

    def _fail(self, i: int, cmd: str, what: str, detail: str = "") -> RuntimeError:
        objects = self.worker_objects[i] if i < len(self.worker_objects) else "?"
        self.close()
        msg = f"parallel env worker {i} (objects {objects}) failed during '{cmd}': {what}"
        return RuntimeError(msg + (f"\n--- worker {i} traceback ---\n{detail}" if detail else ""))

    def _send(self, i: int, cmd: str, arg=None) -> None:
        if self._closed:
            raise RuntimeError("the parallel env is closed")
        try:
            self._conns[i].send((cmd, arg))
        except (BrokenPipeError, OSError):
            self._procs[i].join(1.0)
            raise self._fail(i, cmd, f"died (exit code {self._procs[i].exitcode})") from None

    def _recv(self, i: int, cmd: str):
        conn, proc = self._conns[i], self._procs[i]
        try:
            while not conn.poll(POLL_S):
                if not proc.is_alive():
                    raise self._fail(i, cmd, f"died (exit code {proc.exitcode})")
            status, payload = conn.recv()
        except (EOFError, ConnectionResetError):
            proc.join(1.0)
            raise self._fail(i, cmd, f"died (exit code {proc.exitcode})") from None
        except KeyboardInterrupt:
            self.close()  # the other replies are still in flight: the pipes are out of step now
            raise
        if status == "error":
            message, tb = payload
            raise self._fail(i, cmd, message, tb)
        return payload

    def _broadcast(self, cmd: str, args: list, idx: Sequence[int]) -> list:
        for i, a in zip(idx, args):
            self._send(i, cmd, a)
        return [self._recv(i, cmd) for i in idx]

    def get_attr(self, name: str) -> list:
        """``getattr(env, name)`` of every worker's env (as numpy/plain values)."""
        idx = range(self.num_workers)
        return self._broadcast("get_attr", [name] * self.num_workers, idx)

    @property
    def stage_seconds(self) -> dict[str, float]:
        """Each worker's ``HandObjectEnv.stage_seconds``, summed over workers."""
        per_worker = self.get_attr("stage_seconds")
        return {k: float(sum(d[k] for d in per_worker)) for k in per_worker[0]}

    @property
    def sim_seconds(self) -> float:
        """Wall time inside PhysX substeps, summed over workers (each HandObjectEnv counts its own)."""
        return self.stage_seconds["physics"]

    # ------------------------------------------------------------------ gym API
    def reset(self, seed: int | Sequence[int] | None = None, options: dict | None = None):
        """Reset all workers, or only those in ``options["env_idx"]``; worker i gets ``seed + i``.

        Returns the (K, ...) observations of all workers (the others' latest ones) and the info of
        the reset workers, batched in ``info["env_idx"]`` order.
        """
        options = dict(options or {})
        env_idx = options.pop("env_idx", None)
        if env_idx is None:
            idx = list(range(self.num_workers))
        else:
            idx = sorted({int(i) for i in np.asarray(_to_numpy(env_idx)).reshape(-1)})
            bad = [i for i in idx if not 0 <= i < self.num_workers]
            if bad:
                raise IndexError(f"env_idx {bad} out of range for {self.num_workers} workers")
        if seed is None:
            seeds = [None] * len(idx)
        elif np.iterable(seed):
            seed = list(seed)
            if len(seed) != self.num_workers:
                raise ValueError(f"got {len(seed)} seeds for {self.num_workers} workers")
            seeds = [int(seed[i]) for i in idx]
        else:
            seeds = [int(seed) + i for i in idx]
        options = _to_numpy(options)
        replies = self._broadcast(
            "reset", [(s, _worker_options(options, i, self.num_workers)) for s, i in zip(seeds, idx)], idx
        )
        for i, (obs, _) in zip(idx, replies):
            self._last_obs[i] = obs
        if any(o is None for o in self._last_obs):
            raise RuntimeError("the first reset of a parallel env must reset all workers")
        info = _batch([info for _, info in replies])
        info["env_idx"] = torch.as_tensor(idx)
        return _batch(self._last_obs), info

    def step(self, actions):
        """actions: {side: (K, 51)} (or one (K, 51·H) tensor in ``sides`` order) -> batched
        (obs, reward, terminated, truncated, info)."""
        if not isinstance(actions, dict):
            flat = np.asarray(_to_numpy(actions), dtype=np.float32).reshape(self.num_workers, -1)
            actions = {s: flat[:, 51 * j : 51 * (j + 1)] for j, s in enumerate(self.sides)}
        arrays = {s: np.asarray(_to_numpy(actions[s]), dtype=np.float32) for s in self.sides}
        for s, a in arrays.items():
            if a.ndim < 1 or a.shape[0] != self.num_workers:
                raise ValueError(f"actions[{s!r}] has shape {a.shape}; expected ({self.num_workers}, 51)")
        per_worker = [{s: a[i : i + 1] for s, a in arrays.items()} for i in range(self.num_workers)]
        replies = self._broadcast("step", per_worker, range(self.num_workers))
        for i, reply in enumerate(replies):
            self._last_obs[i] = reply[0]
        obs, reward, terminated, truncated, info = (_batch([r[k] for r in replies]) for k in range(5))
        return obs, reward, terminated, truncated, info

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"ParallelHandObjectEnv(workers={self.num_workers}, sides={getattr(self, 'sides', None)}, objects={self.worker_objects})"
