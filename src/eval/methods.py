"""Methods evaluated without a learned policy (``method=pd_ik``, ``method=scripted``), and their policies."""

from __future__ import annotations

from typing import cast

from omegaconf import DictConfig, OmegaConf

from src.eval.runner import PolicyFn, zero_policy
from src.eval.scripted import ScriptedGains, scripted_policy
from src.mdp.control import ActionScales

#: methods whose evaluation needs no checkpoint
POLICY_FREE_METHODS = ("pd_ik", "scripted")


def policy_free_policy(cfg: DictConfig, env) -> PolicyFn:
    """What drives the hands when there is no checkpoint: the scripted controller for
    ``method=scripted`` (``method.scripted`` gains, the env's ``hand.action_scales``), else zero
    residuals (PD+IK; also a learned method's untrained motion, e.g. ``src.generate`` without a
    checkpoint)."""
    if str(cfg.method.name) == "scripted":
        # to_container's type covers lists and scalars too; these two nodes are mappings (the schema's)
        gains = ScriptedGains(**cast(dict, OmegaConf.to_container(cfg.method.scripted)))
        return scripted_policy(gains, ActionScales(**cast(dict, OmegaConf.to_container(cfg.hand.action_scales))))
    return zero_policy(env.num_envs, env.device)
