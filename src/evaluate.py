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

import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf, open_dict

from src.cli import hydra_app
from src.config.store import option_config
from src.envs.factory import configure_torch, make_batched_env
from src.eval.motion import load_motion, motion_files
from src.eval.report import save_trial_motion, score_motion, summary_line, write_results
from src.eval.methods import POLICY_FREE_METHODS, policy_free_policy
from src.eval.runner import run_trials
from src.eval.sources import (CheckpointSource, curriculum_completed, explicit_keys, find_checkpoint, phase_fix_base,
                              training_config, with_run_config)
from src.eval.trials import articulation_trials, dynamic_trials, grasp_trials
from src.rl.checkpoints import load_hand_state
from src.viz.export import export_trials

PROTOCOLS = ("grasp", "articulate", "dynamic")
#: stride between the seeds of consecutive objects' trials and episodes
OBJECT_SEED_STRIDE = 100_003


def load_policies(cfg: DictConfig, checkpoint: Path, env) -> dict:
    """Per-hand deterministic policies (normaliser included) from a checkpoint dir."""
    from src.rl.multi_agent import MultiHandRunner
    from src.rl.vecenv import HandGroupEnv
    from src.train import agent_train_cfg

    group = HandGroupEnv(env, max_episode_length=int(cfg.task.episode_length))
    runner = MultiHandRunner([group], agent_train_cfg(cfg), device=str(cfg.sim.device))
    runner.load_state_dicts({s: load_hand_state(checkpoint, s, map_location=str(cfg.sim.device)) for s in runner.sides},
                            load_cfg={"actor": True, "critic": False, "optimizer": False, "iteration": False})
    return runner.inference_policies()


def make_policy(cfg: DictConfig, checkpoint: Path | None, env):
    if checkpoint is None:
        return policy_free_policy(cfg, env)
    policies = load_policies(cfg, checkpoint, env)
    stochastic = cfg.eval.stochastic
    torch.manual_seed(int(cfg.seed))  # the policy samples with torch's global generator

    @torch.inference_mode()
    def policy(side, obs_td):
        # stochastic: sample from the policy's Gaussian; otherwise its mean (paper protocol)
        return policies[side](obs_td.to(str(cfg.sim.device)), stochastic_output=stochastic).to(env.device)

    return policy


def protocol_config(cfg: DictConfig, protocol: str, overrides=()) -> DictConfig:
    """``cfg`` with the task config of ``protocol`` (conf/task/<protocol>.yaml) when the run trained
    another task; the run's hands and the command line's ``task.*`` keys are kept."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol={protocol!r}: choose one of {list(PROTOCOLS)}")
    if str(cfg.task.name) == protocol:
        return cfg
    given, cfg = cfg, cfg.copy()
    with open_dict(cfg):
        cfg.task = option_config("task", protocol)
        cfg.task.hands = list(given.task.hands)
        for key in explicit_keys(overrides):
            if key.startswith("task."):
                OmegaConf.update(cfg, key, OmegaConf.select(given, key), force_add=True)
    return cfg


def with_episode_length(cfg: DictConfig, protocol: str) -> DictConfig:
    """The env's episode for a protocol's trials.

    grasp: ``task.grasp_steps`` of grasping then ``eval.synthesis_steps`` of motion synthesis
    (SPEC §10: 300 + 300; training runs the grasp stage only). dynamic: the composed sequence
    (``task.sequence.compose=true``), as long as the sum of its stages. articulate: the task's.
    """
    cfg = cfg.copy()
    with open_dict(cfg):
        if protocol == "grasp":
            synthesis = cfg.eval.synthesis_steps
            if synthesis is not None:
                cfg.task.episode_length = int(cfg.task.grasp_steps or cfg.task.episode_length) + int(synthesis)
        elif protocol == "dynamic":
            from src.envs.dynamic import SEQUENCE

            sequence = cfg.task.sequence
            if sequence is None:
                raise ValueError("protocol=dynamic needs task.sequence (the dynamic task's: the stages of the composed sequence)")
            sequence.compose = True
            cfg.task.episode_length = sum(int(sequence[f"{stage}_steps"]) for stage in SEQUENCE)
    return cfg


def make_trials(cfg: DictConfig, protocol: str, references, seed: int) -> list[dict]:
    """The protocol's trials; what they draw from is ``cfg.eval`` and the protocol's task config."""
    max_refs = cfg.eval.max_references
    if protocol == "articulate":
        return articulation_trials(references, list(cfg.eval.target_angles), max_refs)
    if protocol == "grasp":
        return grasp_trials(references, cfg.eval.grasp_poses, cfg.task.target_base, seed, max_refs)
    return dynamic_trials(references, cfg.task.sequence, seed, max_refs)


def ablation_composed(cfg: DictConfig) -> str | None:
    """The ablation config (conf/ablation/) the run composed, by the name it sets; None without one."""
    name = cfg.get("ablation_name")
    return None if name is None else str(name)


def env_attr(env, name: str):
    """An attribute of the env, or of its first worker's env (CPU worker processes)."""
    if hasattr(env, name):
        return getattr(env, name)
    return env.get_attr(name)[0]


def evaluate(cfg: DictConfig, source: CheckpointSource | None, out_dir: Path, protocol: str, fix_base: bool) -> dict:
    """Run ``protocol`` on every object of ``cfg.objects.names`` with the checkpoint's policies
    (``source`` None: zero residuals) and write metrics.json, trials.csv and motions into ``out_dir``."""
    out_dir = Path(out_dir)
    hands = list(cfg.task.hands)
    method = str(cfg.method.name)
    cfg = with_episode_length(cfg, protocol)
    steps = int(cfg.task.episode_length)
    save_motions = cfg.eval.save_motions
    checkpoint = source.checkpoint if source is not None else None
    print(f"[eval] protocol {protocol}, method {method}, base {'fixed' if fix_base else 'free'}, hands {hands}, "
          f"{steps} steps per trial, " + (f"checkpoint {checkpoint}" + (f" ({source.phase})" if source.phase else "")
                                           if checkpoint else f"no checkpoint ({method}: no learned policy, residuals on the reference pose)"))
    rows, reference_dirs, reference_files, n_references = [], [], [], 0
    for oi, name in enumerate(cfg.objects.names):
        seed = int(cfg.seed) + OBJECT_SEED_STRIDE * oi
        env = make_batched_env(cfg, hands, fix_base, seed=seed, objects=(name,))  # method.residual_base: the env's
        try:
            bank = env_attr(env, "bank")
            references = bank.references
            # The files the bank read (a split folder, or a flat file serving every split).
            files = [str(f) for f in getattr(bank, "files", [])]
            reference_files += files
            reference_dir = str(Path(files[0]).parent) if files else str(env_attr(env, "reference_dir"))
            reference_dirs.append(reference_dir)
            n_references += len(references)
            trials = make_trials(cfg, protocol, references, seed)
            print(f"[eval] {name}: references {reference_dir} (split {cfg.objects.reference_split}), "
                  f"{len(references)} references -> {len(trials)} trials on {env.num_envs} envs", flush=True)
            policy = make_policy(cfg, checkpoint, env)

            def on_batch(batch):
                for motion, flags in batch:
                    index = len(rows)
                    motion.metadata.update(method=method, seed=int(cfg.seed))
                    path = save_trial_motion(out_dir, index, motion) if save_motions else ""
                    rows.append(score_motion(index, motion, flags, path))

            run_trials(env, trials, policy, steps, protocol, seed=seed, on_batch=on_batch)
        finally:
            env.close()
    info = {
        # What ran, not a preset's name: the ablation config composed (None: none was) and the
        # curriculum phases that trained the policies to their end.
        "method": method, "ablation": ablation_composed(cfg), "curriculum_completed": curriculum_completed(source),
        "base": "fixed" if fix_base else "free",
        "actions": "none" if checkpoint is None else ("stochastic" if cfg.eval.stochastic else "deterministic"),
        "objects": list(cfg.objects.names), "hands": hands, "seed": int(cfg.seed),
        "checkpoint": str(checkpoint) if checkpoint else None, "phase": source.phase if source else None,
        "reference_dir": sorted(set(reference_dirs)), "reference_split": cfg.objects.reference_split,
        "reference_files": reference_files,
        "n_references": n_references, "episode_steps": steps,
    }
    doc = write_results(out_dir, rows, protocol, info)
    print(summary_line(doc) + f" -> {out_dir / 'metrics.json'}", flush=True)
    if save_motions:  # the trials as glTF files too, for the browser viewer (python -m src.viz.serve <run dir>)
        export_trials(cfg, [out_dir / row["motion_file"] for row in rows])
    return doc


def evaluate_checkpoint(cfg: DictConfig, checkpoint, out_path: Path, fix_base: bool = True,
                        protocol: str | None = None) -> dict:
    """The training run's own evaluation (``eval.after_train``): ``cfg`` is the run's config;
    writes metrics.json at ``out_path`` (and trials.csv beside it)."""
    source = find_checkpoint(checkpoint)
    protocol = protocol or str(cfg.task.name)
    return evaluate(protocol_config(cfg, protocol), source, Path(out_path).parent, protocol, bool(fix_base))


def score(path: str, out_dir: Path) -> dict:
    """metrics.json and trials.csv from motion files alone (one protocol per call)."""
    files = motion_files(path)
    motions = [load_motion(f) for f in files]
    protocols = sorted({m.metadata["protocol"] for m in motions})
    if len(protocols) > 1:
        raise ValueError(f"score={path}: the motion files mix protocols {protocols}; score one protocol's files at a time")
    rows = [score_motion(i, m, motion_file=str(f)) for i, (m, f) in enumerate(zip(motions, files))]
    methods = sorted({str(m.metadata.get("method", "motion files")) for m in motions})
    seeds = {m.metadata.get("seed") for m in motions}
    # Motion files do not say how their policies were trained: ablation and curriculum unknown.
    info = {"method": methods[0] if len(methods) == 1 else "mixed", "ablation": None, "curriculum_completed": None,
            "source": str(path),
            "objects": sorted({m.metadata["object"] for m in motions}), "seed": seeds.pop() if len(seeds) == 1 else None}
    doc = write_results(out_dir, rows, protocols[0], info)
    print(f"[eval] scored {len(files)} motion files from {path}")
    print(summary_line(doc) + f" -> {Path(out_dir) / 'metrics.json'}", flush=True)
    return doc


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
        raise ValueError("pass checkpoint=<training run dir, phase dir or checkpoint dir>, "
                         f"or method=pd_ik / method=scripted to evaluate a method without a policy (method is {method})")
    protocol = str(cfg.get("protocol") or cfg.task.name)
    cfg = protocol_config(cfg, protocol, overrides)
    configure_torch(cfg)
    return evaluate(cfg, source, out_dir, protocol, default_fix_base(cfg, source, protocol))


def default_fix_base(cfg: DictConfig, source: CheckpointSource | None, protocol: str) -> bool:
    """``eval.fix_base`` if given; else a free base for grasp and dynamic trials (the object is
    lifted) and, for articulation, the setting of the checkpoint's phase (phase 1 fixed, phase 2
    free; without a checkpoint, the last phase of ``curriculum``)."""
    if cfg.eval.fix_base is not None:
        return bool(cfg.eval.fix_base)
    if protocol != "articulate":
        return False
    run_cfg = training_config(source.checkpoint) if source else None
    fixed = phase_fix_base(run_cfg if run_cfg is not None else cfg, source.phase if source else None)
    return True if fixed is None else fixed


if __name__ == "__main__":
    main()
