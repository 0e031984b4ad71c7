"""Evaluate policies or motion files under the paper's protocols (SPEC §10, docs/evaluation.md).

    python -m src.evaluate checkpoint=<run dir | phase dir | checkpoint dir> [protocol=grasp|articulate|dynamic]
    python -m src.evaluate method=pd_ik [protocol=...]          # the PD+IK baseline: no checkpoint
    python -m src.evaluate score=<motion file or folder>        # metrics of saved motions alone

Writes into Hydra's run dir ``metrics.json`` (the protocol's metrics, m and rad; keys of other
protocols absent), ``trials.csv`` (one row per trial) and, with ``eval.save_motions=true``, one
motion file per trial under ``motions/`` (format: src/eval/motion.py).
"""

from __future__ import annotations

from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from src.cli import hydra_app
from src.envs.factory import configure_torch
from src.eval.evaluation import default_fix_base, evaluate, protocol_config, score
from src.eval.methods import POLICY_FREE_METHODS
from src.eval.sources import explicit_keys, find_checkpoint, with_run_config
from src.viz.export import export_trials


@hydra_app("evaluate", "evaluate")
def main(cfg: DictConfig) -> dict:
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    overrides = list(HydraConfig.get().overrides.task)
    if cfg.get("score"):
        return score(str(cfg.score), out_dir)
    method = str(cfg.method.name)
    source = None
    if cfg.get("checkpoint"):
        if method in POLICY_FREE_METHODS and "method" in explicit_keys(overrides):
            raise ValueError(f"method={method} has no learned policy: drop checkpoint=")
        source = find_checkpoint(str(cfg.checkpoint))
        if cfg.eval.use_run_config:
            cfg = with_run_config(cfg, source.checkpoint, overrides)
    elif method not in POLICY_FREE_METHODS:
        raise ValueError(
            "pass checkpoint=<training run dir, phase dir or checkpoint dir>, "
            f"or method=pd_ik / method=scripted to evaluate a method without a policy (method is {method})"
        )
    protocol = str(cfg.get("protocol") or cfg.task.name)
    cfg = protocol_config(cfg, protocol, overrides)
    configure_torch(cfg)
    return evaluate(cfg, source, out_dir, protocol, default_fix_base(cfg, source, protocol), export=export_trials)


if __name__ == "__main__":
    main()
