"""Multi-process training with torch.distributed, launched by ``torchrun``.

``torchrun --standalone --nproc_per_node=N -m src.train ...`` starts N copies of the trainer. Each
builds its own envs (seed offset by its rank) on its own device and its own PPO learner per hand;
rsl-rl's PPO, given ``multi_gpu_cfg``, all-reduces the gradients (and the KL for the adaptive
learning rate, and the observation normaliser's statistics) so the copies stay identical, and
:meth:`MultiHandRunner.learn` broadcasts rank 0's parameters once at the start. Only rank 0 writes
checkpoints, logs and exports, and evaluates.

rsl-rl's own ``OnPolicyRunner._configure_multi_gpu`` reads the same torchrun variables but always
initialises NCCL and requires ``device == f"cuda:{LOCAL_RANK}"``; its PPO itself is device-agnostic
(collectives on ``self.device`` tensors), so the process group is set up here instead: NCCL when the
learners are on CUDA, gloo on the CPU (which is how the CPU tests run it).

Without torchrun (no ``WORLD_SIZE`` or ``WORLD_SIZE=1``) every function here is a no-op and the
trainer behaves exactly as a plain single process.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import torch
import torch.distributed as dist

T = TypeVar("T")

#: Rank r's envs and torch generator are seeded ``seed + r * RANK_SEED_STRIDE``: well above the
#: offsets the trainer adds within one process (1000 per env group, 1 per CPU worker), so no two
#: envs of a run share a seed. Rank 0 keeps ``seed``, i.e. matches a single-process run.
RANK_SEED_STRIDE = 1_000_000

#: Names ManiSkill accepts for its GPU PhysX backend; it also parses "<name>:<cuda index>".
GPU_SIM_BACKENDS = ("physx_cuda", "cuda", "gpu")


@dataclass(frozen=True)
class DistInfo:
    """This process's place in a torchrun job (rank 0 of 1 outside torchrun)."""

    rank: int = 0
    local_rank: int = 0
    world_size: int = 1

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def seed(self, seed: int) -> int:
        return int(seed) + RANK_SEED_STRIDE * self.rank

    def multi_gpu_cfg(self) -> dict | None:
        """The ``multi_gpu`` entry of rsl-rl's train cfg (``PPO(multi_gpu_cfg=...)``); None: one process."""
        if not self.enabled:
            return None
        return {"global_rank": self.rank, "local_rank": self.local_rank, "world_size": self.world_size}

    def device(self, device: str) -> str:
        """The learner device of this rank: ``cuda`` becomes ``cuda:LOCAL_RANK``; ``cpu`` stays."""
        if not self.enabled:
            return device
        d = torch.device(device)
        if d.type == "cpu":
            return "cpu"
        if d.type != "cuda":
            raise ValueError(f"sim.device={device!r}: multi-process training supports cpu and cuda devices")
        if d.index is not None and d.index != self.local_rank:
            raise ValueError(
                f"sim.device={device!r} on local rank {self.local_rank}: pass sim.device=cuda to give "
                "each process its own GPU (cuda:LOCAL_RANK); NCCL needs one GPU per process"
            )
        return f"cuda:{self.local_rank}"

    def sim_backend(self, backend: str) -> str:
        """The ManiSkill sim backend of this rank: GPU PhysX on ``cuda:LOCAL_RANK``; CPU PhysX unchanged."""
        if not self.enabled:
            return backend
        name, _, index = str(backend).partition(":")
        if name not in GPU_SIM_BACKENDS:
            return backend
        if index and int(index) != self.local_rank:
            raise ValueError(
                f"sim.backend={backend!r} on local rank {self.local_rank}: pass sim.backend={name} "
                "to simulate on each process's own GPU"
            )
        return f"{name}:{self.local_rank}"


SINGLE = DistInfo()


def _env_int(environ: Mapping[str, str], key: str, default: int | None = None) -> int:
    value = environ.get(key)
    if value is None or value == "":
        if default is None:
            raise ValueError(f"{key} is not set although WORLD_SIZE={environ.get('WORLD_SIZE')}: launch with torchrun")
        return default
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"{key}={value!r} is not an integer") from None


def info_from_env(environ: Mapping[str, str] | None = None) -> DistInfo:
    """Rank, local rank and world size from the variables torchrun sets (RANK, LOCAL_RANK, WORLD_SIZE)."""
    environ = os.environ if environ is None else environ
    world = _env_int(environ, "WORLD_SIZE", 1)
    if world < 1:
        raise ValueError(f"WORLD_SIZE={world} must be at least 1")
    if world == 1:
        return SINGLE
    rank, local_rank = _env_int(environ, "RANK"), _env_int(environ, "LOCAL_RANK")
    if not 0 <= rank < world:
        raise ValueError(f"RANK={rank} is outside [0, WORLD_SIZE={world})")
    if not 0 <= local_rank < world:
        raise ValueError(f"LOCAL_RANK={local_rank} is outside [0, WORLD_SIZE={world})")
    return DistInfo(rank=rank, local_rank=local_rank, world_size=world)


def process_group_backend(device: str) -> str:
    """NCCL for learners on CUDA, gloo on the CPU (the collectives run on the learners' tensors)."""
    return "nccl" if torch.device(device).type == "cuda" else "gloo"


def setup(device: str, info: DistInfo | None = None) -> DistInfo:
    """Join the torchrun job's process group (once per process); returns this process's :class:`DistInfo`.

    ``device`` is the learners' device as configured (``sim.device``); the group's backend follows it.
    The rendezvous address is torchrun's (``MASTER_ADDR``/``MASTER_PORT``, the ``env://`` method).
    """
    info = info_from_env() if info is None else info
    if not info.enabled:
        return info
    local = info.device(device)
    if torch.device(local).type == "cuda":
        if info.local_rank >= torch.cuda.device_count():
            raise ValueError(
                f"local rank {info.local_rank} has no GPU: {torch.cuda.device_count()} visible; "
                "use --nproc_per_node <= the number of GPUs"
            )
        torch.cuda.set_device(local)  # before the first NCCL call: it binds the communicator's GPU
    if not dist.is_initialized():
        dist.init_process_group(backend=process_group_backend(local), rank=info.rank, world_size=info.world_size)
    return info


def teardown() -> None:
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()


def is_main_process() -> bool:
    """Rank 0 of the job (or a plain process): the one that writes files."""
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank() == 0
    return info_from_env().is_main


def broadcast_object(obj: T, info: DistInfo) -> T:
    """Rank 0's ``obj`` on every rank (pickled; for small things: paths, decisions)."""
    if not info.enabled:
        return obj
    box = [obj if info.is_main else None]
    dist.broadcast_object_list(box, src=0)  # NCCL: through the current CUDA device (set in setup)
    return box[0]


def on_main(info: DistInfo, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``fn(*args, **kwargs)`` evaluated on rank 0 and its result handed to every rank.

    Also a synchronisation point: no rank goes on before rank 0 has got there (e.g. written a checkpoint).
    """
    return broadcast_object(fn(*args, **kwargs) if info.is_main else None, info)


def agree_run_dir(own: Path, info: DistInfo) -> Path:
    """The run dir every rank uses: rank 0's Hydra run dir.

    Each process composes its own Hydra config, and the default ``hydra.run.dir`` contains
    ``${now:...}``: processes started a second apart resolve different dirs. Torchrun's own ids do
    not help (TORCHELASTIC_RUN_ID is ``none`` unless ``--standalone`` or ``--rdzv-id`` is given), so
    rank 0 decides and the others receive its choice by broadcast, which works for any launcher and
    any ``hydra.run.dir`` pattern. A rank whose own dir differs removes what Hydra created there
    (``.hydra/`` and the job log, nothing else); its Python log file handlers under its own dir
    are closed in any case, so only rank 0 writes logs. When the names coincide, every rank's Hydra
    wrote the same ``.hydra/`` files into the one dir, which is harmless.
    """
    own = Path(own)
    agreed = Path(broadcast_object(str(own), info))
    if info.is_main:
        return agreed
    root = logging.getLogger()
    for handler in list(root.handlers):
        if isinstance(handler, logging.FileHandler) and Path(handler.baseFilename).parent == own:
            root.removeHandler(handler)
            handler.close()
    if own.resolve() != agreed.resolve():
        _remove_hydra_stub(own)
    return agreed


def _remove_hydra_stub(run_dir: Path) -> None:
    """Delete a run dir that holds only what Hydra writes at start-up (``.hydra/``, ``*.log``)."""
    if not run_dir.is_dir():
        return
    entries = list(run_dir.iterdir())
    if any(not (e.name == ".hydra" and e.is_dir()) and not (e.suffix == ".log" and e.is_file()) for e in entries):
        return  # something else is there: not (only) this process's start-up files
    for e in entries:
        shutil.rmtree(e) if e.is_dir() else e.unlink()
    run_dir.rmdir()


def state_checksum(state_dicts: Mapping[str, Mapping[str, torch.Tensor]]) -> str:
    """A short hash of the exact bytes of named state dicts (e.g. {"actor": ..., "critic": ...}).

    Equal on two ranks iff their parameters and normaliser buffers are bit-identical.
    """
    h = hashlib.sha256()
    for name in sorted(state_dicts):
        for key in sorted(state_dicts[name]):
            t = state_dicts[name][key].detach().to("cpu").reshape(-1).contiguous()
            h.update(f"{name}.{key}:{t.dtype}:{t.numel()};".encode())
            h.update(t.view(torch.uint8).numpy().tobytes())
    return h.hexdigest()[:16]
