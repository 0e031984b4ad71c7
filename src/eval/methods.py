"""Methods evaluated without a learned policy (``method=pd_ik``, ``method=scripted``), and their policies."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from src.eval.runner import PolicyFn, zero_policy
from src.eval.scripted import ScriptedGains, scripted_policy
from src.mdp.control import ActionScales

#: methods whose evaluation needs no checkpoint
POLICY_FREE_METHODS = ("pd_ik", "scripted")


def policy_free_policy(cfg: DictConfig, env) -> PolicyFn:
    """The policy function of a :data:`POLICY_FREE_METHODS` method: PD+IK's zero residuals, or the
    scripted controller with ``method.scripted`` gains and the env's ``hand.action_scales``."""
    method = str(cfg.method.name)
    if method == "scripted":
        gains = ScriptedGains(**OmegaConf.to_container(cfg.method.scripted))
        return scripted_policy(gains, ActionScales(**OmegaConf.to_container(cfg.hand.action_scales)))
    if method == "pd_ik":
        return zero_policy(env.num_envs, env.device)
    raise ValueError(f"method={method!r} has a learned policy: pass checkpoint=<run dir>")
