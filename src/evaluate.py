"""Evaluate trained policies: ``python -m src.evaluate checkpoint=<run dir or checkpoint dir>``.

Runs the task's protocol (articulation: every reference × 5 target angles, SPEC §10) with the
policies' deterministic actions, and writes ``metrics.json`` (keys ``suc_g, pe, ae, suc_a, aae, sd,
suc_t`` plus ``n_trials, protocol, method, objects, seed``; unmeasured metrics are null) and
``trials.json`` (one row per trial).
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf, open_dict

from src.cli import hydra_app
from src.envs.factory import configure_torch, make_env
from src.eval.metrics import articulation_metrics, empty_metrics
from src.eval.protocols import articulation_trials, run_trials
from src.rl.checkpoints import atomic_write_text, load_hand_state, resolve_checkpoint
from src.rl.multi_agent import MultiHandRunner
from src.rl.vecenv import HandGroupEnv


def load_policies(cfg: DictConfig, checkpoint: Path, env) -> dict:
    """Per-hand deterministic policies (normaliser included) from a checkpoint dir."""
    from src.train import agent_train_cfg

    group = HandGroupEnv(env, max_episode_length=int(cfg.task.episode_length))
    runner = MultiHandRunner([group], agent_train_cfg(cfg), device=str(cfg.sim.device))
    runner.load_state_dicts({s: load_hand_state(checkpoint, s, map_location=str(cfg.sim.device)) for s in runner.sides},
                            load_cfg={"actor": True, "critic": False, "optimizer": False, "iteration": False})
    return runner.inference_policies()


def evaluate_checkpoint(cfg: DictConfig, checkpoint, out_path: Path, fix_base: bool = True) -> dict:
    checkpoint = resolve_checkpoint(checkpoint)
    if cfg.task.name != "articulate":
        raise NotImplementedError(f"task={cfg.task.name}: only the articulation protocol is implemented so far")
    all_results = []
    for name in cfg.objects.names:
        # Trials run one after another in one sub-scene (batched trials are future work).
        env = make_env(cfg, list(cfg.task.hands), fix_base, objects=(name,), num_envs=1)
        policies = load_policies(cfg, checkpoint, env)

        stochastic = bool(cfg.eval.get("stochastic", False))
        torch.manual_seed(int(cfg.seed))  # the policy samples with torch's global generator

        @torch.inference_mode()
        def policy(side, obs_td):
            # stochastic: sample from the policy's Gaussian; otherwise its mean (paper protocol)
            action = policies[side](obs_td.to(str(cfg.sim.device)), stochastic_output=stochastic)
            return action.to(env.device)

        trials = articulation_trials(env, list(cfg.eval.target_angles), cfg.eval.get("max_references"))
        all_results += run_trials(env, trials, policy, int(cfg.task.episode_length), seed=int(cfg.seed))
        env.close()
    metrics = {
        **empty_metrics(),
        **articulation_metrics(all_results),
        "n_trials": len(all_results),
        "protocol": "articulate" + ("_fixed_base" if fix_base else "_free_base"),
        "actions": "stochastic" if cfg.eval.get("stochastic", False) else "deterministic",
        "method": str(cfg.method.name),
        "ablation": str(cfg.get("ablation_name", "none")),
        "objects": list(cfg.objects.names),
        "hands": list(cfg.task.hands),
        "seed": int(cfg.seed),
        "checkpoint": str(checkpoint),
        "per_object": {
            name: articulation_metrics([r for r in all_results if r["object"] == name]) for name in cfg.objects.names
        },
    }
    out_path = Path(out_path)
    atomic_write_text(out_path, json.dumps(metrics, indent=2))
    atomic_write_text(out_path.with_name("trials.json"), json.dumps(all_results, indent=1))
    print(f"[eval] {metrics['protocol']} ({metrics['actions']} actions) on {metrics['objects']}: Suc.A {metrics['suc_a']:.2f}  AAE {metrics['aae']:.3f} rad  "
          f"SD {metrics['sd']:.4f} m  ({metrics['n_trials']} trials) -> {out_path}")
    return metrics


#: Config groups that define the env and the policies; evaluation takes them from the training run.
RUN_GROUPS = ("task", "hand", "objects", "method", "reward", "agent", "seed")


def training_config(checkpoint: Path) -> DictConfig | None:
    """The resolved config of the training run a checkpoint belongs to (its ``.hydra/config.yaml``)."""
    for d in (checkpoint, *checkpoint.parents):
        path = d / ".hydra" / "config.yaml"
        if path.is_file():
            return OmegaConf.load(path)
    return None


def with_run_config(cfg: DictConfig, checkpoint: Path) -> DictConfig:
    run_cfg = training_config(checkpoint)
    if run_cfg is None:
        print(f"[eval] no .hydra/config.yaml above {checkpoint}: using the command line's config as is")
        return cfg
    cfg = cfg.copy()
    with open_dict(cfg):
        for key in RUN_GROUPS:
            if key in run_cfg:
                cfg[key] = run_cfg[key]
    print("[eval] task, hand, objects, method, reward and agent settings come from the training run's config")
    return cfg


@hydra_app("evaluate", "evaluate")
def main(cfg: DictConfig) -> dict:
    if not cfg.get("checkpoint"):
        raise ValueError("pass checkpoint=<training run dir, phase dir or checkpoint dir>")
    checkpoint = Path(str(cfg.checkpoint)).resolve()
    if cfg.eval.get("use_run_config", True):
        cfg = with_run_config(cfg, checkpoint)
    configure_torch(cfg)
    out = Path(HydraConfig.get().runtime.output_dir) / "metrics.json"
    return evaluate_checkpoint(cfg, checkpoint, out, fix_base=bool(cfg.eval.fix_base))


if __name__ == "__main__":
    main()
