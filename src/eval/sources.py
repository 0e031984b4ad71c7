"""What an evaluation scores: the checkpoint a path names, and the config to build its env with.

A path may be a training run dir (``<run>/<phase>/checkpoints/model_<it>/``; its last complete
phase), a phase dir (its last complete checkpoint) or a checkpoint dir (``<hand>.pt`` + ``DONE``).
The env and policy settings come from the run's ``.hydra/config.yaml``, except where the command
line names a key: an explicit override always wins.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from omegaconf import DictConfig, OmegaConf, open_dict

from src.config.compose import typed, upgrade_saved
from src.rl.checkpoints import CHECKPOINT_DIR, list_checkpoints
from src.rl.curriculum import with_phase_overrides

#: Config entries that define the env and the policies; evaluation takes them from the training run.
RUN_GROUPS = ("task", "hand", "objects", "method", "reward", "agent", "seed", "ablation_name")


@dataclass(frozen=True)
class CheckpointSource:
    checkpoint: Path  # the checkpoint dir (holds <hand>.pt and DONE)
    run_dir: Path | None  # the training run (holds .hydra/config.yaml), if found
    phase: str | None  # the curriculum phase the checkpoint belongs to, if known


def training_config(path: Path) -> DictConfig | None:
    """The resolved config of the training run a path belongs to (``.hydra/config.yaml`` at or above it),
    in today's keys (:func:`src.config.store.upgrade_saved`)."""
    for d in (path, *path.parents):
        cfg_path = d / ".hydra" / "config.yaml"
        if cfg_path.is_file():
            cfg = OmegaConf.load(cfg_path)
            if not isinstance(cfg, DictConfig):
                raise ValueError(f"{cfg_path}: a run config is a mapping of config keys, not a list")
            return upgrade_saved(cfg)
    return None


def phase_config(run_cfg: DictConfig, phase: str | None) -> DictConfig:
    """The run config as the phase trained with it: its ``curriculum.phases[i].overrides`` merged over it."""
    if phase is None or "curriculum" not in run_cfg:
        return run_cfg
    for p in run_cfg.curriculum.phases:
        if str(p.name) == phase:
            return with_phase_overrides(run_cfg, phase, p.get("overrides"))
    return run_cfg


def phase_of(checkpoint: Path) -> str | None:
    """The phase a checkpoint dir belongs to (``<phase>/checkpoints/model_<it>``), if it has that shape."""
    checkpoint = Path(checkpoint)
    return checkpoint.parent.parent.name if checkpoint.parent.name == CHECKPOINT_DIR else None


def _phase_iterations(run_cfg: DictConfig | None, phase: str | None) -> int | None:
    if run_cfg is None:
        return None
    cfg = phase_config(run_cfg, phase)
    return int(cfg.train.iterations) if "train" in cfg else None


def _reached(checkpoints: list, target: int | None) -> bool:
    return target is None or checkpoints[-1][0] >= target


def _run_dir_of(path: Path) -> Path | None:
    for d in (path, *path.parents):
        if (d / ".hydra" / "config.yaml").is_file():
            return d
    return None


def phase_order(run_dir: Path, run_cfg: DictConfig | None) -> list[str]:
    """Phase dirs of a run in curriculum order (the run config's), else alphabetical."""
    present = sorted(d.name for d in run_dir.iterdir() if (d / CHECKPOINT_DIR).is_dir())
    if run_cfg is not None and "curriculum" in run_cfg:
        ordered = [str(p.name) for p in run_cfg.curriculum.phases]
        return [p for p in ordered if p in present] + [p for p in present if p not in ordered]
    return present


def find_checkpoint(path: str | Path) -> CheckpointSource:
    """Resolve ``checkpoint=``. A run dir picks its last phase whose checkpoints reached
    ``train.iterations`` (else the last phase with any complete checkpoint); a phase dir its last
    complete checkpoint. Errors list what was looked for."""
    path = Path(path).expanduser().resolve()
    if not path.exists():
        raise FileNotFoundError(f"checkpoint={path}: no such directory")
    run_dir = _run_dir_of(path)
    if (path / "DONE").is_file():
        phase = path.parent.parent.name if path.parent.name == CHECKPOINT_DIR else None
        return CheckpointSource(path, run_dir, phase)
    found = list_checkpoints(path)
    if found:
        return CheckpointSource(found[-1][1], run_dir, path.name)
    run_cfg = training_config(path)
    phases = phase_order(path, run_cfg)
    complete = [(p, list_checkpoints(path / p)) for p in phases]
    complete = [(p, c) for p, c in complete if c]
    if not complete:
        raise FileNotFoundError(
            f"checkpoint={path}: no complete checkpoint found; expected a run dir with "
            f"<phase>/{CHECKPOINT_DIR}/model_<iteration>/DONE, a phase dir with {CHECKPOINT_DIR}/model_<iteration>/DONE, "
            "or a checkpoint dir holding <hand>.pt and DONE"
        )
    targets = {p: _phase_iterations(run_cfg, p) for p, _ in complete}
    finished = [(p, c) for p, c in complete if _reached(c, targets[p])]
    phase, checkpoints = (finished or complete)[-1]
    if not finished:
        print(
            f"[eval] no phase of {path} reached train.iterations={targets[phase]}: using {phase} "
            f"(iteration {checkpoints[-1][0]})"
        )
    return CheckpointSource(checkpoints[-1][1], path, phase)


def phase_fix_base(run_cfg: DictConfig | None, phase: str | None) -> bool | None:
    """Whether the phase trained with a fixed base (None: unknown)."""
    if run_cfg is None or "curriculum" not in run_cfg:
        return None
    phases = list(run_cfg.curriculum.phases)
    for p in phases:
        if str(p.name) == phase:
            return bool(p.fix_base)
    return bool(phases[-1].fix_base) if phases else None


def checkpoint_record(checkpoint: Path) -> dict:
    """The checkpoint's ``DONE`` record (iteration, hands, phase, ...); {} where it holds none."""
    try:
        record = json.loads((Path(checkpoint) / "DONE").read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return record if isinstance(record, dict) else {}


def curriculum_completed(source: CheckpointSource | None) -> list[str] | None:
    """The curriculum phases that trained to their end into the checkpoint's policies, in order.

    [] without a checkpoint (nothing was trained). The trainer records the list in every
    checkpoint's ``DONE`` (src.train); a checkpoint written before it did gets the list from its
    run's config: the phases of its curriculum up to its own, its own only where the checkpoint
    reached ``train.iterations``. None where neither says (a run that started from another run's
    policies, ``train.init_from``, without the record).
    """
    if source is None:
        return []
    record = checkpoint_record(source.checkpoint)
    if isinstance(record.get("curriculum_completed"), list):
        return [str(p) for p in record["curriculum_completed"]]
    run_cfg = training_config(source.checkpoint)
    if run_cfg is None or "curriculum" not in run_cfg or source.phase is None:
        return None
    phases = list(run_cfg.curriculum.phases)
    names = [str(p.name) for p in phases]
    if source.phase not in names:
        return None
    index = first = names.index(source.phase)
    while first > 0 and bool(phases[first].init_from_previous):
        first -= 1
    if bool(phases[first].init_from_previous):  # from another run's policies: not recorded here
        return None
    iteration = record.get("iteration")
    if iteration is None and source.checkpoint.name.startswith("model_"):
        iteration = int(source.checkpoint.name.split("_")[-1])
    target = _phase_iterations(run_cfg, source.phase)
    finished = iteration is not None and target is not None and int(iteration) >= int(target)
    # A later phase starts only after the earlier ones reached their end.
    return names[first:index] + ([source.phase] if finished else [])


def explicit_keys(overrides) -> list[str]:
    """Config keys (or groups) the command line set: Hydra's recorded task overrides."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(list(overrides))
    return [o.key_or_group for o in parsed if not o.is_delete()]


def with_run_config(cfg: DictConfig, checkpoint: Path, overrides=()) -> DictConfig:
    """``cfg`` with :data:`RUN_GROUPS` from the training run's config, then every key the command
    line set (``overrides``, e.g. ``objects.reference_dir=...`` or ``task.hands=[right]``) put back."""
    run_cfg = training_config(Path(checkpoint))
    if run_cfg is None:
        print(f"[eval] no .hydra/config.yaml at or above {checkpoint}: using the command line's config as is")
        return cfg
    run_cfg = phase_config(run_cfg, phase_of(Path(checkpoint)))  # e.g. a phase trained without the hinge stop
    merged = cfg.copy()
    with open_dict(merged):
        for key in RUN_GROUPS:
            if key in run_cfg:  # on its schema: keys added since the run take their defaults
                merged[key] = typed(key, run_cfg[key])
        kept = []
        for key in explicit_keys(overrides):
            if key.split(".")[0] not in RUN_GROUPS:
                continue
            value = OmegaConf.select(cfg, key, throw_on_missing=False)
            OmegaConf.update(merged, key, value, merge=False, force_add=True)
            kept.append(key)
    print(
        "[eval] task, hand, objects, method, reward and agent settings come from the training run's config"
        + (f", except {kept} (command line)" if kept else "")
    )
    return merged
