"""Building the task envs from a Hydra config (the one place that maps config keys to env kwargs)."""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
from omegaconf import DictConfig, OmegaConf

import src.envs  # noqa: F401  (registers the ArtiGrasp-* env ids)
from src.assets.registry import SOURCES


def env_kwargs(cfg: DictConfig, hands: Sequence[str], fix_base: bool) -> dict:
    """Keyword arguments of ``gym.make(cfg.task.env_id, **kwargs)`` for one env."""
    names = list(cfg.objects.names)
    known = SOURCES.get(cfg.objects.source)
    if known is None:
        raise ValueError(f"objects.source={cfg.objects.source!r} is unknown; choose one of {sorted(SOURCES)}")
    bad = [n for n in names if n not in known]
    if bad:
        raise ValueError(f"objects.names has unknown objects {bad}; known {cfg.objects.source} objects: {list(known)}")
    hand = cfg.hand
    urdfs = geometry = None
    if hand.get("urdf"):
        urdfs = {side: str(hand.urdf).format(side=side) for side in hands}
    if hand.get("geometry"):
        geometry = {side: str(hand.geometry).format(side=side) for side in hands}
    return dict(
        num_envs=int(cfg.sim.num_envs),
        sim_backend=str(cfg.sim.backend),
        hands=tuple(hands),
        objects=tuple(names),
        object_source=str(cfg.objects.source),
        fix_base=bool(fix_base),
        reference_dir=cfg.objects.get("reference_dir"),
        hand_urdfs=urdfs,
        hand_geometry_files=geometry,
        hand_length=float(hand.hand_length),
        gains=OmegaConf.to_container(hand.gains),
        action_scales=OmegaConf.to_container(hand.action_scales),
        residual_base=str(hand.get("residual_base", "current")),
        reward_weights=OmegaConf.to_container(cfg.reward.weights),
        reward_clip=cfg.reward.clip,
        impulse_cap_per_kg=float(cfg.reward.impulse_cap_per_kg),
        keypoint_tip_ratio=float(cfg.reward.tip_ratio),
        articulation_features=bool(cfg.method.features.articulation),
        init=OmegaConf.to_container(cfg.task.init),
        target_angle_range=tuple(cfg.task.target_angle_range),
        friction=float(cfg.objects.friction),
        solver_position_iterations=int(cfg.sim.solver_position_iterations),
        compile_step_math=bool(cfg.sim.get("compile", False)),
        max_episode_steps=int(cfg.task.episode_length),
    )


def make_env(cfg: DictConfig, hands: Sequence[str], fix_base: bool, **overrides):
    kwargs = {**env_kwargs(cfg, hands, fix_base), **overrides}
    return gym.make(cfg.task.env_id, **kwargs).unwrapped


#: ManiSkill's names for the CPU PhysX backend, which holds one sub-scene per env object.
CPU_BACKENDS = ("physx_cpu", "cpu")


def make_batched_env(cfg: DictConfig, hands: Sequence[str], fix_base: bool, seed: int | None = None, **overrides):
    """The env one HandGroupEnv steps: ``sim.num_envs`` sub-scenes on any backend.

    On the CPU backend with ``sim.num_envs = K > 1`` these are K worker processes, one single-env
    HandObjectEnv each, worker i seeded with ``seed + i`` (``seed`` defaults to ``cfg.seed``) and
    given its share of ``objects.names`` (see ``src.envs.parallel``). Otherwise (GPU, or K = 1) it
    is the plain in-process env of :func:`make_env`.
    """
    kwargs = {**env_kwargs(cfg, hands, fix_base), **overrides}
    num_envs = int(kwargs["num_envs"])
    if str(kwargs["sim_backend"]) not in CPU_BACKENDS or num_envs == 1:
        return gym.make(cfg.task.env_id, **kwargs).unwrapped
    from src.envs.parallel import ParallelHandObjectEnv

    return ParallelHandObjectEnv(cfg.task.env_id, kwargs, num_workers=num_envs,
                                 seed=int(cfg.seed if seed is None else seed),
                                 start_method=cfg.sim.get("start_method"))


def configure_torch(cfg: DictConfig) -> None:
    """Process-wide torch settings every entry point applies (``train.torch_threads``)."""
    if cfg.train.get("torch_threads"):
        # Tiny MLPs and batched env math: extra intra-op threads only contend with the simulator
        # (a 276x128 linear layer took 130 us on 2 threads vs 21 us on 1 here).
        import torch

        torch.set_num_threads(int(cfg.train.torch_threads))
