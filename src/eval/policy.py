"""The actions an evaluation or a generated sequence takes: a checkpoint's policies, or none.

A checkpoint gives per-hand deterministic policies (rsl-rl's inference policy, normaliser
included) through the same :class:`~src.rl.multi_agent.MultiHandRunner` that trained them; without
one, the method's own actions (:mod:`src.eval.methods`: PD+IK's zero residuals, the scripted
controller).
"""

from __future__ import annotations

from pathlib import Path

import torch
from omegaconf import DictConfig

from src.eval.methods import policy_free_policy
from src.eval.runner import PolicyFn
from src.rl.checkpoints import load_hand_state
from src.rl.multi_agent import MultiHandRunner, agent_train_cfg
from src.rl.vecenv import HandGroupEnv


def load_policies(cfg: DictConfig, checkpoint: Path, env) -> dict:
    """Per-hand deterministic policies (normaliser included) from a checkpoint dir."""
    group = HandGroupEnv(env, max_episode_length=int(cfg.task.episode_length))
    runner = MultiHandRunner([group], agent_train_cfg(cfg), device=str(cfg.sim.device))
    runner.load_state_dicts(
        {s: load_hand_state(checkpoint, s, map_location=str(cfg.sim.device)) for s in runner.sides},
        load_cfg={"actor": True, "critic": False, "optimizer": False, "iteration": False},
    )
    return runner.inference_policies()


def make_policy(cfg: DictConfig, checkpoint: Path | None, env) -> PolicyFn:
    """``policy(side, obs) -> actions`` of the checkpoint's policies (None: the policy-free method's)."""
    if checkpoint is None:
        return policy_free_policy(cfg, env)
    policies = load_policies(cfg, checkpoint, env)
    stochastic = bool(cfg.eval.get("stochastic", False))
    torch.manual_seed(int(cfg.seed))  # the policy samples with torch's global generator

    @torch.inference_mode()
    def policy(side, obs_td):
        # stochastic: sample from the policy's Gaussian; otherwise its mean (paper protocol)
        return policies[side](obs_td.to(str(cfg.sim.device)), stochastic_output=stochastic).to(env.device)

    return policy
