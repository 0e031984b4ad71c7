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

Steps go through shared memory: after the first step (sent through the pipes, as pickled numpy
trees) the parent lays the step result out once (:class:`StepLayout`: every array of the result
tree gets a fixed slot per worker) in one shared-memory segment that also holds the actions. From
then on the parent writes the actions there and sends each worker one byte; the worker steps,
writes its result into its slots and answers one byte. The parent copies the segment once and
returns views of that copy, so a step's results never change when the next step runs. Resets,
attribute reads and anything that does not fit the layout (actions of another shape, a result with
another key) keep the pickled path. Per one-hand step this cuts the plumbing's CPU time from
~1.4 ms to ~0.55 ms (docs/results.md, "Worker processes"). close() and a failed or dead worker
unlink the segment; if the parent itself is killed, multiprocessing's resource tracker does.

With ``in_parent`` (``sim.env_in_parent``, the default from the run config) the last env is not
a process: the parent runs it behind the same messages (:class:`_EnvServer`, the body of a
worker's loop) and steps it after signalling the workers, while they step theirs.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import secrets
import signal
import time
import traceback
import warnings
import weakref
from collections.abc import Sequence
from multiprocessing import shared_memory
from multiprocessing.reduction import ForkingPickler

import numpy as np
import torch

from src import worker_server
from src.config.schema import ObjectsConfig

#: How long close() waits for a worker to exit cleanly before terminating it (s).
CLOSE_TIMEOUT_S = 5.0
#: While waiting for a reply, how often to check that the worker is still alive (s).
POLL_S = 0.5
#: The signals of a shared-memory step (parent -> worker, worker -> parent). A pickle never
#: equals them (pickles start with the protocol byte 0x80), so both share the pipe with commands.
STEP, DONE = b"s", b"d"
#: Byte alignment of every slot region in the shared segment (one cache line).
ALIGN = 64
#: Prefix of this module's shared-memory segments (their /dev/shm names): <prefix><pid>_<random>.
SHM_PREFIX = "hand_env_"
#: Parts of one batched step the parent times (seconds, summed over steps): preparing and sending
#: the actions, waiting until every worker has answered, decoding the answers (unpickling, or
#: copying the shared segment), and batching them into (K, ...) tensors.
PARENT_PARTS = ("send", "wait", "decode", "batch")
#: Parts each worker times: reading the actions, its env's step, encoding the result (pickling,
#: or writing its slots), sending the reply, and idling between its reply and the next command.
WORKER_PARTS = ("decode", "env_step", "encode", "send", "idle")


class PartTimer:
    """Wall and CPU (this thread's) seconds per part of a repeated sequence, summed: ``start()``,
    then ``mark(part)`` at the end of each part. CPU time is what a part costs on a core of its
    own; wall time also holds the waits for a core shared with other processes."""

    def __init__(self, parts: Sequence[str]):
        self.wall = dict.fromkeys(parts, 0.0)
        self.cpu = dict.fromkeys(parts, 0.0)
        self._wall = self._cpu = 0.0

    def start(self) -> None:
        self._wall, self._cpu = time.perf_counter(), time.thread_time()

    def mark(self, part: str) -> None:
        wall, cpu = time.perf_counter(), time.thread_time()
        self.wall[part] += wall - self._wall
        self.cpu[part] += cpu - self._cpu
        self._wall, self._cpu = wall, cpu

    def totals(self) -> dict[str, float]:
        """{part: wall seconds, "cpu_<part>": CPU seconds}."""
        return {**self.wall, **{f"cpu_{k}": v for k, v in self.cpu.items()}}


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


class _Slot:
    """Stands for leaf ``j`` of a :class:`StepLayout`'s skeleton."""

    __slots__ = ("j",)

    def __init__(self, j: int):
        self.j = j

    def __reduce__(self):
        return (_Slot, (self.j,))


class _NotShareable(Exception):
    """A result tree holds something other than dicts of numeric arrays and scalars."""


def _flatten(tree, path: tuple, leaves: list, spec: list):
    """The tree with each array or scalar replaced by a _Slot; appends the leaves and their
    (path, shape, dtype) in the tree's own order (that order is part of the layout)."""
    if isinstance(tree, dict):
        return {k: _flatten(v, (*path, k), leaves, spec) for k, v in tree.items()}
    if isinstance(tree, np.ndarray):
        leaf = tree
    elif isinstance(tree, (bool, int, float, np.generic)):
        leaf = np.asarray(tree)  # as _batch stacks scalars: np.asarray of the K values
    else:
        raise _NotShareable(f"{'/'.join(map(str, path))} is a {type(tree).__name__}")
    if leaf.dtype.kind not in "biuf":
        raise _NotShareable(f"{'/'.join(map(str, path))} has dtype {leaf.dtype}")
    spec.append((path, leaf.shape, leaf.dtype.str))
    leaves.append(leaf)
    return _Slot(len(leaves) - 1)


def _fill(skeleton, arrays: list):
    if isinstance(skeleton, _Slot):
        return arrays[skeleton.j]
    if isinstance(skeleton, dict):
        return {k: _fill(v, arrays) for k, v in skeleton.items()}
    return tuple(_fill(v, arrays) for v in skeleton)


class StepLayout:
    """Where each array of a step result (obs, reward, terminated, truncated, info) lives in one
    shared buffer of all K workers, and how the parent reads it back as batched tensors.

    Leaf-major: worker i's copy of leaf j is at ``offsets[j] + i * nbytes[j]``, so the K copies of a
    leaf are one contiguous (K, ...) array, exactly what :func:`_batch` makes of them: a worker's
    (1, ...) arrays concatenated, anything else (scalars, other shapes) stacked. The actions come
    first: one (K, 51) float32 block per side.
    """

    def __init__(self, result: tuple, sides: Sequence[str], num_workers: int, action_dim: int = 51):
        leaves: list = []
        spec: list = []
        self.skeleton = tuple(_flatten(part, (p,), leaves, spec) for p, part in enumerate(result))
        self.spec = tuple(spec)
        self.num_workers = k = int(num_workers)
        self.sides = tuple(sides)
        self.action_shape = (k, int(action_dim))
        offset = 0
        self.action_offsets = {}
        for s in self.sides:
            self.action_offsets[s] = offset
            offset = _aligned(offset + k * action_dim * 4)
        self.results_offset = offset
        self.shapes = [leaf.shape for leaf in leaves]
        self.dtypes = [leaf.dtype for leaf in leaves]
        self._torch_dtypes = [torch.from_numpy(np.empty(0, d)).dtype for d in self.dtypes]
        self.leaf_nbytes = [leaf.nbytes for leaf in leaves]
        self.batched_shapes = [(k, *s[1:]) if len(s) >= 1 and s[0] == 1 else (k, *s) for s in self.shapes]
        self.offsets = []
        for n in self.leaf_nbytes:
            self.offsets.append(offset)
            offset = _aligned(offset + k * n)
        self.nbytes = max(offset, 1)
        # np.ndarray(shape, dtype, buffer, offset) of each batched leaf, within the result bytes
        self._batched_views = [
            (shape, dtype, o - self.results_offset)
            for shape, dtype, o in zip(self.batched_shapes, self.dtypes, self.offsets)
        ]

    @classmethod
    def of(cls, results: list, sides: Sequence[str]) -> StepLayout | None:
        """The layout of K workers' step results (numpy trees), or None where they cannot share one
        (a leaf that is not a numeric array, or workers whose trees differ)."""
        try:
            layout = cls(results[0], sides, len(results))
            for r in results[1:]:
                leaves: list = []
                spec: list = []
                for p, part in enumerate(r):
                    _flatten(part, (p,), leaves, spec)
                if tuple(spec) != layout.spec:
                    return None
        except _NotShareable:
            return None
        return layout

    # --------------------------------------------------------------- views of the segment
    def action_views(self, buf) -> dict[str, np.ndarray]:
        return {
            s: np.ndarray(self.action_shape, np.float32, buffer=buf, offset=o) for s, o in self.action_offsets.items()
        }

    def results_view(self, buf) -> np.ndarray:
        return np.ndarray((self.nbytes - self.results_offset,), np.uint8, buffer=buf, offset=self.results_offset)

    def worker_slots(self, buf, i: int) -> list[torch.Tensor]:
        """Worker i's slot of every leaf, in its own (worker) shape."""
        return [
            torch.from_numpy(np.ndarray(shape, dtype, buffer=buf, offset=o + i * n))
            for shape, dtype, o, n in zip(self.shapes, self.dtypes, self.offsets, self.leaf_nbytes)
        ]

    # --------------------------------------------------------------- worker side
    def write(self, slots: list[torch.Tensor], result: tuple) -> bool:
        """Copy a worker's result (its env's own tensors, arrays or scalars) into its slots; False
        (nothing written) if it does not fit the layout: another key, shape or dtype."""
        if not isinstance(result, tuple) or len(result) != len(self.skeleton):
            return False
        tensors: tuple[list, list] = ([], [])
        arrays: list = []
        for skeleton, part in zip(self.skeleton, result):
            if not self._collect(skeleton, part, slots, tensors, arrays):
                return False
        if tensors[0]:
            torch._foreach_copy_(*tensors)  # one dispatch for all tensor leaves (~45 per hand)
        for slot, value in arrays:
            slot.numpy()[...] = value
        return True

    def _collect(self, skeleton, tree, slots, tensors, arrays) -> bool:
        """Pair each leaf of ``tree`` with its slot (tensors apart from arrays); False if the tree
        does not fit the skeleton. Runs every step (~1 µs per leaf): loops, no generators."""
        if isinstance(skeleton, dict):
            if not isinstance(tree, dict) or tree.keys() != skeleton.keys():
                return False
            for key, sub in skeleton.items():
                if not self._collect(sub, tree[key], slots, tensors, arrays):
                    return False
            return True
        j = skeleton.j
        if isinstance(tree, torch.Tensor):
            if tree.dtype != self._torch_dtypes[j] or tree.shape != self.shapes[j]:
                return False
            tensors[0].append(slots[j])
            tensors[1].append(tree)
            return True
        if isinstance(tree, (np.ndarray, bool, int, float, np.generic)):
            value = np.asarray(tree)
            if value.dtype != self.dtypes[j] or value.shape != self.shapes[j]:
                return False
            arrays.append((slots[j], value))
            return True
        return False

    # --------------------------------------------------------------- parent side
    def read(self, results: np.ndarray) -> tuple:
        """The batched (obs, reward, terminated, truncated, info) as tensors over ``results``, a
        private copy of the segment's result bytes (so nothing aliases the shared segment)."""
        from_numpy, ndarray = torch.from_numpy, np.ndarray
        arrays = [from_numpy(ndarray(shape, dtype, results, o)) for shape, dtype, o in self._batched_views]
        return _fill(self.skeleton, arrays)

    def read_worker(self, results: np.ndarray, i: int) -> tuple:
        """Worker i's own result tree (numpy, its shapes) over a copy of the result bytes."""
        base = self.results_offset
        arrays = [
            results[o - base + i * n : o - base + (i + 1) * n].view(dtype).reshape(shape)
            for o, n, dtype, shape in zip(self.offsets, self.leaf_nbytes, self.dtypes, self.shapes)
        ]
        return _fill(self.skeleton, arrays)


def _aligned(n: int) -> int:
    return -(-n // ALIGN) * ALIGN


class _Segment:
    """The parent's shared segment and its views; release() unmaps and unlinks it (idempotent)."""

    def __init__(self, layout: StepLayout):
        name = f"{SHM_PREFIX}{os.getpid()}_{secrets.token_hex(4)}"
        self.shm = shared_memory.SharedMemory(name=name, create=True, size=layout.nbytes)
        self.name = self.shm.name
        self.layout = layout
        self.actions = layout.action_views(self.shm.buf)
        self.results = layout.results_view(self.shm.buf)

    def release(self) -> None:
        if self.shm is None:
            return
        shm, self.shm = self.shm, None
        self.actions, self.results = {}, None  # drop the views, or close() finds exported buffers
        try:
            shm.unlink()
        except FileNotFoundError:
            pass
        try:
            shm.close()
        except BufferError:  # a view still held somewhere (a traceback's frame): the mapping goes with the process
            pass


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


class _WorkerSegment:
    """A worker's mapping of the parent's segment: the action blocks and its own result slots."""

    def __init__(self, name: str, layout: StepLayout, index: int):
        # The workers share the parent's resource tracker (spawn and forkserver children do), so
        # attaching registers the name it already tracks; only the parent unlinks it.
        self.shm = shared_memory.SharedMemory(name=name)
        self.layout, self.index = layout, index
        self.actions = layout.action_views(self.shm.buf)
        self.slots = layout.worker_slots(self.shm.buf, index)

    def read_actions(self) -> dict[str, torch.Tensor]:
        # A copy: the env may keep its action (a last-action term) while the parent writes the next.
        i = self.index
        return {s: torch.from_numpy(a[i : i + 1].copy()) for s, a in self.actions.items()}

    def close(self) -> None:
        self.actions, self.slots = {}, []
        try:
            self.shm.close()
        except BufferError:
            pass


def _make_env(env_id: str, kwargs: dict):
    import gymnasium as gym

    import src.envs  # noqa: F401  (registers the env ids in this process)

    return gym.make(env_id, **kwargs).unwrapped


def _env_meta(env) -> dict:
    """What the parent learns of a worker's env once, at its start."""
    return {
        "sides": tuple(env.sides),
        "sim_steps_per_control": int(env._sim_steps_per_control),
        "object_names": list(env.object_names),
        "episode_metrics": tuple(env.episode_metrics),
    }


def _error_reply(exc: BaseException) -> bytes:
    return ForkingPickler.dumps(("error", (f"{type(exc).__name__}: {exc}", traceback.format_exc())))


class _EnvServer:
    """One env answering the parent's messages (a pickled ``(cmd, arg)`` or the shared-memory STEP
    byte) with reply bytes: the body of a worker process's loop, and the whole of the parent's own
    env (:class:`_ParentEnvConnection`). A command that raises answers with the error."""

    def __init__(self, index: int, env):
        self.index, self.env = index, env
        self.segment: _WorkerSegment | None = None
        self.timer = PartTimer(WORKER_PARTS)
        self.last_cmd: str | None = None

    def handle(self, message: bytes) -> bytes | None:
        """The reply to ``message``; None for "close" (stop serving)."""
        timer = self.timer
        self.last_cmd = None
        try:
            if message == STEP:
                cmd, actions = "step", self.segment.read_actions()
            else:
                cmd, arg = pickle.loads(message)
                if cmd == "step":
                    actions = {s: torch.from_numpy(a) for s, a in arg.items()}
            self.last_cmd = cmd
            if cmd == "step":
                timer.mark("decode")
                out = self.env.step(actions)
                timer.mark("env_step")
                if message == STEP and self.segment.layout.write(self.segment.slots, out):
                    reply = DONE
                else:  # the piped step, or a result that does not fit the layout
                    reply = ForkingPickler.dumps(("ok", _to_numpy(out)))
                timer.mark("encode")
                return reply
            if cmd == "reset":
                seed_i, options = arg
                payload = _to_numpy(self.env.reset(seed=seed_i, options=options))
            elif cmd == "attach":
                if self.segment is not None:
                    self.segment.close()
                self.segment = None if arg is None else _WorkerSegment(*arg, self.index)
                payload = None
            elif cmd == "get_attr":
                payload = _to_numpy(getattr(self.env, arg))
            elif cmd == "seconds":
                payload = timer.totals()
            elif cmd == "close":
                return None
            else:
                raise ValueError(f"unknown command {cmd!r}")
            return ForkingPickler.dumps(("ok", payload))
        except Exception as exc:
            return _error_reply(exc)

    def close(self) -> None:
        try:
            if self.segment is not None:
                self.segment.close()
                self.segment = None
        finally:
            self.env.close()


def _worker(index: int, conn, env_id: str, kwargs: dict, seed: int) -> None:
    # Ctrl-C reaches the whole process group; the parent decides when workers stop (close()),
    # so a worker must not die halfway through a reply.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        torch.set_num_threads(1)  # one core per worker: intra-op threads would only contend
        np.random.seed(seed)
        torch.manual_seed(seed)
        server = _EnvServer(index, _make_env(env_id, kwargs))
        conn.send(("ok", _env_meta(server.env)))
    except Exception as exc:
        conn.send_bytes(_error_reply(exc))
        conn.close()
        return
    timer = server.timer
    try:
        while True:
            timer.start()
            try:
                message = conn.recv_bytes()
            except (EOFError, OSError, KeyboardInterrupt):
                break  # the parent is gone
            timer.mark("idle")
            reply = server.handle(message)
            if reply is None:
                break
            try:
                conn.send_bytes(reply)
            except (BrokenPipeError, OSError):
                break
            if server.last_cmd == "step":
                timer.mark("send")
        server.close()
    finally:
        conn.close()


class _ParentEnvConnection:
    """The parent's own env (``in_parent``) behind the interface of a worker's pipe: sending a
    message runs it at once (:class:`_EnvServer`) and keeps the reply for ``recv_bytes``. So the
    parent's loops over its workers step this env as one of them; being the last, it steps while
    the worker processes step theirs. Unlike a worker, it leaves this process's global RNGs and
    thread count as they are: the envs draw from their own generators."""

    def __init__(self, index: int, env_id: str, kwargs: dict):
        self.server: _EnvServer | None = None
        try:
            self.server = _EnvServer(index, _make_env(env_id, kwargs))
            self._reply: bytes | None = ForkingPickler.dumps(("ok", _env_meta(self.server.env)))
        except Exception as exc:
            self._reply = _error_reply(exc)

    def send(self, obj) -> None:
        self.send_bytes(ForkingPickler.dumps(obj))

    def send_bytes(self, message) -> None:
        if self.server is None:
            raise BrokenPipeError("the parent's env is closed")
        self.server.timer.start()
        reply = self.server.handle(bytes(message))
        if reply is None:
            self.close()
        else:
            self._reply = reply

    def poll(self, timeout: float | None = None) -> bool:
        return True  # a reply is there or never will be: recv_bytes says which

    def recv_bytes(self) -> bytes:
        if self._reply is None:
            raise EOFError("the parent's env has no reply")
        reply, self._reply = self._reply, None
        return reply

    def close(self) -> None:
        server, self.server = self.server, None
        if server is None:
            return
        try:
            server.close()
        except Exception as exc:  # shutting down: the workers must still be stopped after this
            warnings.warn(f"parallel env: closing the parent's env failed ({type(exc).__name__}: {exc})", stacklevel=2)


class _ParentEnvProcess:
    """What the parent's env answers where a worker's ``Process`` would be asked."""

    exitcode = None

    def __init__(self, conn: _ParentEnvConnection):
        self.conn = conn

    def is_alive(self) -> bool:
        return self.conn.server is not None

    def join(self, timeout: float | None = None) -> None:
        pass

    def terminate(self) -> None:
        self.conn.close()

    kill = terminate


def _shutdown(procs: list, conns: list, segments: list) -> None:
    """Stop every worker: ask, then terminate, then kill; then unlink the shared segment. Also run
    by the GC finalizer and at exit."""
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
    for segment in segments:
        segment.release()
    procs.clear()
    conns.clear()
    segments.clear()


class ParallelHandObjectEnv:
    """``num_workers`` HandObjectEnv processes stepped in lockstep as one batched env.

    ``env_kwargs`` are the keyword arguments of ``gym.make(env_id, ...)`` for one env; every worker
    gets them with ``num_envs=1`` and its own objects (``worker_objects``, by default
    :func:`assign_objects`). Errors in a worker, or a worker that died, raise ``RuntimeError``
    naming the worker; the env is closed then, since the other workers are mid-command.
    ``shared_memory=False`` keeps every step on the pickled pipe path (for comparison, or where
    /dev/shm is unusable; a segment that cannot be created falls back to it with a warning).

    ``in_parent=True`` (``sim.env_in_parent``) runs the last of the ``num_workers`` envs in this
    process, behind the same messages (:class:`_ParentEnvConnection`), and the others in
    ``num_workers - 1`` processes: it steps while they do, so one process fewer shares the cores
    and that env's step needs no pipe or copy out. Its results are the same as a worker's
    (``tests/test_parallel_shm.py``). With it, two envs on 2 cores stepped 1.2-1.3x as fast, 1.15x
    with PPO (docs/results.md, "One env in the learner's process").

    Results are fresh tensors each step (copied out of the shared segment), so callers may keep
    them across steps. :attr:`pipe_seconds` (parent) and :attr:`worker_seconds` time the parts of a
    step (:data:`PARENT_PARTS`, :data:`WORKER_PARTS`); ``shared_steps`` counts the steps whose
    results came through shared memory.
    """

    def __init__(
        self,
        env_id: str,
        env_kwargs: dict,
        num_workers: int,
        seed: int = 0,
        worker_objects: Sequence[Sequence[str]] | None = None,
        start_method: str | None = None,
        shared_memory: bool = True,
        in_parent: bool = False,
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
        method = start_method or ("forkserver" if worker_server.available() else "spawn")
        ctx = mp.get_context(method)
        if method == "forkserver":
            # One server imports what every worker needs; each worker forks from it (a no-op when
            # the entry point already started it).
            worker_server.start(compile=cfg is None or bool(cfg.sim.compile))
        self._procs: list = []
        self._conns: list = []
        self._segments: list[_Segment] = []  # the shared segment, once the first step has laid it out
        self._closed = False
        self._use_shared_memory = bool(shared_memory)
        self._timer = PartTimer(PARENT_PARTS)
        self.shared_steps = 0
        # Holds the lists, not self, so a forgotten env is still shut down when collected.
        self._finalizer = weakref.finalize(self, _shutdown, self._procs, self._conns, self._segments)
        self.in_parent = bool(in_parent)
        try:
            for i in range(self.num_workers):
                kwargs = {**env_kwargs, "num_envs": 1, "objects": tuple(self.worker_objects[i])}
                if self.in_parent and i == self.num_workers - 1:
                    # Built after the workers started, so they build theirs meanwhile.
                    parent = _ParentEnvConnection(i, env_id, kwargs)
                    self._procs.append(_ParentEnvProcess(parent))
                    self._conns.append(parent)
                    continue
                parent, child = ctx.Pipe()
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
        # Each worker's latest observation tree (numpy, its own shapes), for partial resets; after
        # a shared-memory step: None, and the step's result bytes in self._last_results.
        self._last_obs: list | None = [None] * self.num_workers
        self._last_results: np.ndarray | None = None

    # ------------------------------------------------------------------ plumbing
    @property
    def unwrapped(self) -> ParallelHandObjectEnv:
        return self

    @property
    def pids(self) -> list[int]:
        """The worker processes' ids (not the parent's, where it steps an env itself)."""
        return [p.pid for p in self._procs if not isinstance(p, _ParentEnvProcess)]

    @property
    def shared_memory_name(self) -> str | None:
        """The /dev/shm name of the step segment (None before the first step or on the pipe path)."""
        return self._segments[0].name if self._segments else None

    def _fail(self, i: int, cmd: str, what: str, detail: str = "") -> RuntimeError:
        objects = self.worker_objects[i] if i < len(self.worker_objects) else "?"
        self.close()
        msg = f"parallel env worker {i} (objects {objects}) failed during '{cmd}': {what}"
        return RuntimeError(msg + (f"\n--- worker {i} traceback ---\n{detail}" if detail else ""))

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the parallel env is closed")

    def _send(self, i: int, cmd: str, arg=None) -> None:
        self._check_open()
        try:
            self._conns[i].send((cmd, arg))  # the parent's env: runs the command here
        except (BrokenPipeError, OSError):
            self._procs[i].join(1.0)
            raise self._fail(i, cmd, f"died (exit code {self._procs[i].exitcode})") from None
        except KeyboardInterrupt:
            self.close()  # as in _recv_bytes: the other workers' replies are in flight
            raise

    def _signal(self, i: int) -> None:
        try:
            self._conns[i].send_bytes(STEP)
        except (BrokenPipeError, OSError):
            self._procs[i].join(1.0)
            raise self._fail(i, "step", f"died (exit code {self._procs[i].exitcode})") from None
        except KeyboardInterrupt:
            self.close()
            raise

    def _recv_bytes(self, i: int, cmd: str) -> bytes:
        """Worker i's next message, as bytes: DONE or a pickled (status, payload)."""
        conn, proc = self._conns[i], self._procs[i]
        try:
            while not conn.poll(POLL_S):
                if not proc.is_alive():
                    raise self._fail(i, cmd, f"died (exit code {proc.exitcode})")
            return conn.recv_bytes()
        except (EOFError, ConnectionResetError):
            proc.join(1.0)
            raise self._fail(i, cmd, f"died (exit code {proc.exitcode})") from None
        except KeyboardInterrupt:
            self.close()  # the other replies are still in flight: the pipes are out of step now
            raise

    def _decode(self, i: int, cmd: str, message: bytes):
        status, payload = pickle.loads(message)
        if status == "error":
            error, tb = payload
            raise self._fail(i, cmd, error, tb)
        return payload

    def _recv(self, i: int, cmd: str):
        return self._decode(i, cmd, self._recv_bytes(i, cmd))

    def _broadcast(self, cmd: str, args: list, idx: Sequence[int]) -> list:
        for i, a in zip(idx, args):
            self._send(i, cmd, a)
        return [self._recv(i, cmd) for i in idx]

    def get_attr(self, name: str) -> list:
        """``getattr(env, name)`` of every worker's env (as numpy/plain values)."""
        idx = range(self.num_workers)
        return self._broadcast("get_attr", [name] * self.num_workers, idx)

    @property
    def pipe_seconds(self) -> dict[str, float]:
        """The parent's wall and CPU seconds in the parts of its steps (:data:`PARENT_PARTS`;
        ``cpu_<part>`` for CPU), summed over steps."""
        return self._timer.totals()

    @property
    def worker_seconds(self) -> list[dict[str, float]]:
        """Each worker's wall and CPU seconds in the parts of its steps (:data:`WORKER_PARTS`;
        ``cpu_<part>`` for CPU), summed over steps."""
        idx = range(self.num_workers)
        return self._broadcast("seconds", [None] * self.num_workers, idx)

    @property
    def stage_seconds(self) -> dict[str, float]:
        """Each worker's ``HandObjectEnv.stage_seconds``, summed over workers."""
        per_worker = self.get_attr("stage_seconds")
        return {k: float(sum(d[k] for d in per_worker)) for k in per_worker[0]}

    @property
    def sim_seconds(self) -> float:
        """Wall time inside PhysX substeps, summed over workers (each HandObjectEnv counts its own)."""
        return self.stage_seconds["physics"]

    def _lay_out(self, replies: list) -> None:
        """After the first piped step: one segment for actions and results, mapped by every worker."""
        layout = StepLayout.of(replies, self.sides)
        if layout is None:
            self._use_shared_memory = False  # results with non-array leaves: the pipes carry them
            return
        try:
            segment = _Segment(layout)
        except OSError as exc:
            warnings.warn(f"parallel env: no shared memory ({exc}); steps go through the pipes", stacklevel=3)
            self._use_shared_memory = False
            return
        self._segments.append(segment)
        self._broadcast("attach", [(segment.name, layout)] * self.num_workers, range(self.num_workers))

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
        last_obs = self._worker_obs()
        for i, (obs, _) in zip(idx, replies):
            last_obs[i] = obs
        if any(o is None for o in last_obs):
            raise RuntimeError("the first reset of a parallel env must reset all workers")
        info = _batch([info for _, info in replies])
        info["env_idx"] = torch.as_tensor(idx)
        return _batch(last_obs), info

    def _worker_obs(self) -> list:
        if self._last_obs is None:  # the last step came through shared memory
            layout = self._segments[0].layout
            self._last_obs = [layout.read_worker(self._last_results, i)[0] for i in range(self.num_workers)]
            self._last_results = None
        return self._last_obs

    def step(self, actions):
        """actions: {side: (K, 51)} (or one (K, 51·H) tensor in ``sides`` order) -> batched
        (obs, reward, terminated, truncated, info)."""
        timer = self._timer
        timer.start()
        if not isinstance(actions, dict):
            flat = np.asarray(_to_numpy(actions), dtype=np.float32).reshape(self.num_workers, -1)
            actions = {s: flat[:, 51 * j : 51 * (j + 1)] for j, s in enumerate(self.sides)}
        arrays = {s: np.asarray(_to_numpy(actions[s]), dtype=np.float32) for s in self.sides}
        for s, a in arrays.items():
            if a.ndim < 1 or a.shape[0] != self.num_workers:
                raise ValueError(f"actions[{s!r}] has shape {a.shape}; expected ({self.num_workers}, 51)")
        self._check_open()
        k = self.num_workers
        segment = self._segments[0] if self._segments else None
        if segment is not None and all(a.shape == segment.layout.action_shape for a in arrays.values()):
            for s, a in arrays.items():
                segment.actions[s][...] = a
            for i in range(k):
                self._signal(i)
        else:  # the first step, the pipe path, or actions the workers must reject themselves
            for i in range(k):
                self._send(i, "step", {s: a[i : i + 1] for s, a in arrays.items()})
        timer.mark("send")
        messages = [self._recv_bytes(i, "step") for i in range(k)]
        timer.mark("wait")
        if all(m == DONE for m in messages):
            results = segment.results.copy()  # one copy: the tensors returned view it, not the segment
            timer.mark("decode")
            out = segment.layout.read(results)
            self._last_obs, self._last_results = None, results
            self.shared_steps += 1
        else:
            results = segment.results.copy() if segment is not None else None
            replies = [
                segment.layout.read_worker(results, i) if m == DONE else self._decode(i, "step", m)
                for i, m in enumerate(messages)
            ]
            timer.mark("decode")
            self._last_obs = [r[0] for r in replies]
            out = tuple(_batch([r[p] for r in replies]) for p in range(5))
        timer.mark("batch")
        if segment is None and self._use_shared_memory:
            self._lay_out(replies)
        return out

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
