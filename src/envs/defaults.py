"""Config -> env keyword arguments, and the envs' defaults read from ``conf/`` (their one home).

:func:`env_kwargs` is the one place that maps config keys to ``HandObjectEnv`` arguments; Hydra
entry points call it with the composed config (``src.envs.factory``). An env made with
``gym.make`` and no arguments gets the same values: :func:`task_defaults` loads the shipped
defaults (``conf/task/<task>.yaml``, ``hand/open.yaml``, ``reward/paper.yaml``, ``sim/cpu.yaml``,
``objects/procedural.yaml``, ``method/artigrasp.yaml``) and maps them with :func:`env_kwargs`, so
no default is written twice.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


def reward_weights(cfg: DictConfig) -> dict[str, float]:
    """term -> weight for the terms the task names (``task.reward_terms``), weights from ``reward.weights``."""
    names = list(cfg.task.reward_terms)
    missing = [n for n in names if n not in cfg.reward.weights]
    if missing:
        raise ValueError(f"task.reward_terms names {missing}, which reward.weights does not weight; "
                         f"weighted terms: {list(cfg.reward.weights)}")
    return {n: float(cfg.reward.weights[n]) for n in names}


def env_kwargs(cfg: DictConfig, hands: Sequence[str], fix_base: bool) -> dict:
    """Keyword arguments of ``gym.make(cfg.task.env_id, **kwargs)`` for one env (``max_episode_steps``
    is gym's, not the env's)."""
    from src.assets.registry import SOURCES

    names = list(cfg.objects.names)
    known = SOURCES.get(cfg.objects.source)
    if known is None:
        raise ValueError(f"objects.source={cfg.objects.source!r} is unknown; choose one of {sorted(SOURCES)}")
    bad = [n for n in names if n not in known]
    if bad:
        raise ValueError(f"objects.names has unknown objects {bad}; known {cfg.objects.source} objects: {list(known)}")
    hand, task = cfg.hand, cfg.task
    urdfs = geometry = None
    if hand.get("urdf"):
        urdfs = {side: str(hand.urdf).format(side=side) for side in hands}
    if hand.get("geometry"):
        geometry = {side: str(hand.geometry).format(side=side) for side in hands}
    episode_length = int(task.episode_length)
    grasp_steps = int(task.get("grasp_steps") or episode_length)
    return dict(
        num_envs=int(cfg.sim.num_envs),
        sim_backend=str(cfg.sim.backend),
        hands=tuple(hands),
        objects=tuple(names),
        object_source=str(cfg.objects.source),
        fix_base=bool(fix_base),
        reference_dir=cfg.objects.get("reference_dir"),
        reference_split=str(cfg.objects.get("reference_split", "train")),
        reference_kinds=tuple(task.reference_kinds),
        hand_urdfs=urdfs,
        hand_geometry_files=geometry,
        hand_length=float(hand.hand_length),
        gains=OmegaConf.to_container(hand.gains),
        synthesis_gains=OmegaConf.to_container(hand.synthesis_gains),
        action_scales=OmegaConf.to_container(hand.action_scales),
        residual_base=str(hand.residual_base),
        reward_weights=reward_weights(cfg),
        reward_clip=cfg.reward.clip,
        impulse_cap_per_kg=float(cfg.reward.impulse_cap_per_kg),
        keypoint_tip_ratio=float(cfg.reward.tip_ratio),
        articulation_features=bool(cfg.method.features.articulation),
        wrist_angle_lead=float(cfg.method.get("wrist_angle_lead", 0.0)),
        init=OmegaConf.to_container(task.init),
        target_angle_range=tuple(task.target_angle_range),
        target_base=OmegaConf.to_container(task.target_base),
        success=OmegaConf.to_container(task.success),
        grasp_steps=grasp_steps,
        synthesis_steps=episode_length - grasp_steps,
        synthesis_rates=(float(task.synthesis.position_rate), float(task.synthesis.rotation_rate)),
        sequence=OmegaConf.to_container(task.sequence) if task.get("sequence") is not None else None,
        terminate_on_success=bool(task.get("terminate_on_success", False)),
        fault_checks=dict(joint_limit_margin=float(cfg.faults.joint_limit_margin),
                          workspace_radius=float(cfg.faults.workspace_radius)),
        friction=float(cfg.objects.friction),
        solver_position_iterations=int(cfg.sim.solver_position_iterations),
        compile_step_math=bool(cfg.sim.get("compile", False)),
    )


@lru_cache(maxsize=None)
def _shipped_config(task: str) -> DictConfig:
    path = CONF_DIR / "task" / f"{task}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (CONF_DIR / "task").glob("*.yaml"))
        raise ValueError(f"task {task!r} has no config {path}; known tasks: {known}")
    parts = {"task": path, "hand": CONF_DIR / "hand" / "open.yaml", "reward": CONF_DIR / "reward" / "paper.yaml",
             "sim": CONF_DIR / "sim" / "cpu.yaml", "objects": CONF_DIR / "objects" / "procedural.yaml",
             "method": CONF_DIR / "method" / "artigrasp.yaml"}
    cfg = OmegaConf.create({key: OmegaConf.load(p) for key, p in parts.items()})
    cfg.faults = OmegaConf.load(CONF_DIR / "config.yaml").faults
    return cfg


def task_defaults(task: str, hands: Sequence[str] = ("right",)) -> dict:
    """The env kwargs of the shipped config of ``task`` (base fixed, as in phase 1); callers override."""
    cfg = _shipped_config(task)
    kwargs = env_kwargs(cfg, hands, fix_base=True)
    kwargs["objects"] = ("box",)  # one object: gym.make's env without arguments is the smallest one
    for key in ("num_envs", "sim_backend", "hands"):
        kwargs.pop(key)  # ManiSkill's and the caller's
    return kwargs


def episode_length(task: str) -> int:
    """Control steps per episode of the shipped ``task`` config (the gym registration's time limit)."""
    return int(_shipped_config(task).task.episode_length)
