"""Evaluating a checkpoint (or no policy) under a protocol, and scoring saved motions.

What ``python -m src.evaluate`` and a training run's ``eval.after_train`` share: the protocol's
task config (:func:`protocol_config`), its episode (:func:`with_episode_length`), its trials on
every object of ``objects.names`` (:func:`evaluate`) and its base (:func:`default_fix_base`);
the protocol's parts come from its :mod:`src.eval.protocols` entry. Outputs are written by
:mod:`src.eval.report`: ``metrics.json``, ``trials.csv`` and, with ``eval.save_motions=true``,
``motions/``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from omegaconf import DictConfig, OmegaConf, open_dict

from src.assets.articulation_range import describe_clipping, object_ranges
from src.config.compose import option_config
from src.envs.factory import make_batched_env
from src.envs.references import reference_source
from src.eval.motion import load_motion, motion_files
from src.eval.policy import make_policy
from src.eval.protocols import get_protocol
from src.eval.report import save_trial_motion, score_motion, summary_line, write_results
from src.eval.runner import run_trials
from src.eval.sources import (
    CheckpointSource,
    curriculum_completed,
    explicit_keys,
    find_checkpoint,
    phase_fix_base,
    training_config,
)

#: what is done with an evaluation's saved motion files once it is scored: (config, paths) -> anything
MotionExport = Callable[[DictConfig, list[Path]], object]
#: stride between the seeds of consecutive objects' trials and episodes
OBJECT_SEED_STRIDE = 100_003


def articulation_targets(protocol: str, cfg: DictConfig, ranges: dict) -> str:
    """``task`` when every object was asked the protocol's own target angles, ``per-object`` when an
    object's articulation range moved one (only the protocols with articulation targets)."""
    if protocol not in ("articulate", "dynamic"):
        return "task"
    angles = list(cfg.eval.target_angles)
    return "per-object" if any(describe_clipping(name, angles, r) for name, r in ranges.items()) else "task"


def protocol_config(cfg: DictConfig, protocol: str, overrides=()) -> DictConfig:
    """``cfg`` with the task config of ``protocol`` (task=<protocol>: its schema and
    conf/task/<protocol>.yaml) when the run trained another task; the run's hands and the command
    line's ``task.*`` keys are kept."""
    get_protocol(protocol)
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
    """``cfg`` with the env's episode for a protocol's trials: the ``task.*`` keys its entry's
    ``episode`` sets (grasp: grasp stage + motion synthesis; dynamic: the composed sequence)."""
    settings = get_protocol(protocol).episode(cfg)
    cfg = cfg.copy()
    with open_dict(cfg):
        for key, value in settings.items():
            OmegaConf.update(cfg.task, key, value, force_add=True)
    return cfg


def ablation_composed(cfg: DictConfig) -> str | None:
    """The ablation config (conf/ablation/) the run composed, by the name it sets; None without one."""
    name = cfg.get("ablation_name")
    return None if name is None else str(name)


def env_attr(env, name: str):
    """An attribute of the env, or of its first worker's env (CPU worker processes)."""
    if hasattr(env, name):
        return getattr(env, name)
    return env.get_attr(name)[0]


def evaluate(
    cfg: DictConfig,
    source: CheckpointSource | None,
    out_dir: Path,
    protocol: str,
    fix_base: bool,
    export: MotionExport | None = None,
) -> dict:
    """Run ``protocol`` on every object of ``cfg.objects.names`` with the checkpoint's policies
    (``source`` None: the method's own, :mod:`src.eval.methods`) and write metrics.json, trials.csv
    and motions into ``out_dir``; ``export(cfg, motion files)`` then gets the saved motions (the
    entry points pass :func:`src.viz.export.export_trials`: a .glb beside each)."""
    out_dir = Path(out_dir)
    entry = get_protocol(protocol)
    hands = list(cfg.task.hands)
    method = str(cfg.method.name)
    cfg = with_episode_length(cfg, protocol)
    steps = int(cfg.task.episode_length)
    save_motions = cfg.eval.save_motions
    checkpoint = source.checkpoint if source is not None else None
    policy_from = (
        f"no checkpoint ({method}: no learned policy, residuals on the reference pose)"
        if source is None
        else f"checkpoint {source.checkpoint}" + (f" ({source.phase})" if source.phase else "")
    )
    print(
        f"[eval] protocol {protocol}, method {method}, base {'fixed' if fix_base else 'free'}, hands {hands}, "
        f"{steps} steps per trial, {policy_from}"
    )
    rows: list[dict] = []
    reference_dirs: list[str] = []
    reference_files: list[str] = []
    pose_sources: list[str] = []
    n_references = 0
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
            pose_sources += getattr(bank, "reference_source", "mocap").split("+")
            trials = entry.trials(cfg, references, seed)
            print(
                f"[eval] {name}: references {reference_dir} (split {cfg.objects.reference_split}), "
                f"{len(references)} references -> {len(trials)} trials on {env.num_envs} envs",
                flush=True,
            )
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
    ranges = object_ranges(cfg.objects.names, str(cfg.objects.source), bool(cfg.objects.get("per_object_range", True)))
    info = {
        # What ran, not a preset's name: the ablation config composed (None: none was) and the
        # curriculum phases that trained the policies to their end.
        "method": method,
        "ablation": ablation_composed(cfg),
        "curriculum_completed": curriculum_completed(source),
        "base": "fixed" if fix_base else "free",
        "actions": "none" if checkpoint is None else ("stochastic" if cfg.eval.stochastic else "deterministic"),
        "objects": list(cfg.objects.names),
        "hands": hands,
        "seed": int(cfg.seed),
        "checkpoint": str(checkpoint) if checkpoint else None,
        "phase": source.phase if source else None,
        "reference_dir": sorted(set(reference_dirs)),
        "reference_split": cfg.objects.reference_split,
        "reference_files": reference_files,
        "reference_source": reference_source(pose_sources),
        "n_references": n_references,
        "episode_steps": steps,
        # The ranges the articulation targets were kept in (null per object: the task's as they are),
        # and whether they moved any of the protocol's target angles (src.tables compares rows on it).
        "articulation_ranges": {name: None if r is None else list(r) for name, r in ranges.items()},
        "articulation_targets": articulation_targets(protocol, cfg, ranges),
    }
    doc = write_results(out_dir, rows, protocol, info)
    print(summary_line(doc) + f" -> {out_dir / 'metrics.json'}", flush=True)
    if save_motions and export is not None:
        export(cfg, [out_dir / row["motion_file"] for row in rows])
    return doc


def evaluate_checkpoint(
    cfg: DictConfig,
    checkpoint,
    out_path: Path,
    fix_base: bool = True,
    protocol: str | None = None,
    export: MotionExport | None = None,
) -> dict:
    """Evaluate a checkpoint with its run's config ``cfg``; writes metrics.json at ``out_path``
    (and trials.csv beside it)."""
    source = find_checkpoint(checkpoint)
    protocol = protocol or str(cfg.task.name)
    return evaluate(protocol_config(cfg, protocol), source, Path(out_path).parent, protocol, bool(fix_base), export)


def evaluate_after_training(
    cfg: DictConfig, run_dir: Path, checkpoint, trained_fix_base: bool, export: MotionExport | None = None
) -> dict:
    """A training run's own evaluation (``eval.after_train``) of its final ``checkpoint``: each of
    ``eval.protocols`` (the protocols a table needs, e.g. Table I's grasp and articulate; null: the
    task's own). The task's own writes run_dir/metrics.json, any other run_dir/eval_<protocol>/metrics.json;
    the base is each protocol's rule, ``trained_fix_base`` being the last phase's setting.

    Returns protocol -> metrics, or the one protocol's metrics when there is one."""
    results = {}
    for protocol in [str(p) for p in (cfg.eval.protocols or [cfg.task.name])]:
        own = protocol == str(cfg.task.name)
        out = Path(run_dir) / ("metrics.json" if own else f"eval_{protocol}/metrics.json")
        fix_base = get_protocol(protocol, "eval.protocols").fix_base(trained_fix_base)
        results[protocol] = evaluate_checkpoint(
            cfg, checkpoint, out, fix_base=fix_base, protocol=protocol, export=export
        )
    return next(iter(results.values())) if len(results) == 1 else results


def default_fix_base(cfg: DictConfig, source: CheckpointSource | None, protocol: str) -> bool:
    """``eval.fix_base`` if given; else the protocol's base rule (grasp and dynamic: free, the object
    is lifted; articulate: the setting of the checkpoint's phase, phase 1 fixed and phase 2 free,
    without a checkpoint the last phase of ``curriculum``)."""
    if cfg.eval.fix_base is not None:
        return bool(cfg.eval.fix_base)
    entry = get_protocol(protocol)
    if entry.base != "trained":
        return entry.fix_base()
    run_cfg = training_config(source.checkpoint) if source else None
    return entry.fix_base(phase_fix_base(run_cfg if run_cfg is not None else cfg, source.phase if source else None))


def score(path: str, out_dir: Path) -> dict:
    """metrics.json and trials.csv from motion files alone (one protocol per call)."""
    files = motion_files(path)
    motions = [load_motion(f) for f in files]
    protocols = sorted({m.metadata["protocol"] for m in motions})
    if len(protocols) > 1:
        raise ValueError(
            f"score={path}: the motion files mix protocols {protocols}; score one protocol's files at a time"
        )
    rows = [score_motion(i, m, motion_file=str(f)) for i, (m, f) in enumerate(zip(motions, files))]
    methods = sorted({str(m.metadata.get("method", "motion files")) for m in motions})
    seeds = {m.metadata.get("seed") for m in motions}
    # Motion files do not say how their policies were trained: ablation and curriculum unknown.
    info = {
        "method": methods[0] if len(methods) == 1 else "mixed",
        "ablation": None,
        "curriculum_completed": None,
        "source": str(path),
        "objects": sorted({m.metadata["object"] for m in motions}),
        "seed": seeds.pop() if len(seeds) == 1 else None,
    }
    doc = write_results(out_dir, rows, protocols[0], info)
    print(f"[eval] scored {len(files)} motion files from {path}")
    print(summary_line(doc) + f" -> {Path(out_dir) / 'metrics.json'}", flush=True)
    return doc
