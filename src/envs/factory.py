"""Building the task envs from a run config: the env reads its sections of it as they are (src.config.env)."""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
from omegaconf import DictConfig, OmegaConf

import src.envs  # noqa: F401  (registers the ArtiGrasp-* env ids)
from src.config.env import env_config
from src.envs.references import configured_reference_dir
from src.worker_server import CPU_BACKENDS


def gym_kwargs(cfg: DictConfig, hands: Sequence[str], fix_base: bool) -> dict:
    """Keyword arguments of ``gym.make(cfg.task.env_id, **kwargs)`` for one env of the run config
    ``cfg``: the env's config (its sections of ``cfg``, checked), the hands it simulates, whether
    the object base is fixed, and gym's time limit."""
    kwargs = dict(
        cfg=env_config(str(cfg.task.name), cfg),
        hands=tuple(hands),
        fix_base=bool(fix_base),
        max_episode_steps=int(cfg.task.episode_length),
    )
    if OmegaConf.select(cfg, "references.noise") is not None:  # a perturbed copy of the references, made once here
        kwargs["reference_dir"] = configured_reference_dir(cfg)
    return kwargs


def make_env(cfg: DictConfig, hands: Sequence[str], fix_base: bool, **overrides):
    """The in-process env; ``overrides`` are gym.make keywords (``objects=("box",)``, ``num_envs=1``, ...)."""
    return gym.make(cfg.task.env_id, **{**gym_kwargs(cfg, hands, fix_base), **overrides}).unwrapped


def make_batched_env(cfg: DictConfig, hands: Sequence[str], fix_base: bool, seed: int | None = None, **overrides):
    """The env one HandGroupEnv steps: ``sim.num_envs`` sub-scenes on any backend.

    On the CPU backend with ``sim.num_envs = K > 1`` these are K worker processes, one single-env
    HandObjectEnv each, worker i seeded with ``seed + i`` (``seed`` defaults to ``cfg.seed``) and
    given its share of ``objects.names`` (see ``src.envs.parallel``); with ``sim.env_in_parent``
    the last of them runs in this process instead. Otherwise (GPU, or K = 1) it
    is the plain in-process env of :func:`make_env`.
    """
    kwargs = {**gym_kwargs(cfg, hands, fix_base), **overrides}
    num_envs = int(kwargs.get("num_envs", cfg.sim.num_envs))
    if str(kwargs.get("sim_backend", cfg.sim.backend)) not in CPU_BACKENDS or num_envs == 1:
        return gym.make(cfg.task.env_id, **kwargs).unwrapped
    from src.envs.parallel import ParallelHandObjectEnv

    return ParallelHandObjectEnv(
        cfg.task.env_id,
        kwargs,
        num_workers=num_envs,
        seed=int(cfg.seed if seed is None else seed),
        start_method=cfg.sim.start_method,
        in_parent=bool(cfg.sim.env_in_parent),
    )


def configure_torch(cfg: DictConfig) -> None:
    """Process-wide torch settings every entry point applies (``train.torch_threads``)."""
    if cfg.train.torch_threads:
        # Tiny MLPs and batched env math: extra intra-op threads only contend with the simulator
        # (a 276x128 linear layer took 130 us on 2 threads vs 21 us on 1 here).
        import torch

        torch.set_num_threads(int(cfg.train.torch_threads))
