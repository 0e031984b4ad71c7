"""Curriculum phases from config, and the checkpoint hand-off between them (SPEC §8)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from src.rl.checkpoints import resolve_checkpoint

#: rsl-rl load_cfg for a phase hand-off: weights, std (part of the actor) and optimiser state, but
#: the new phase counts its own iterations.
HANDOFF_LOAD_CFG = {"actor": True, "critic": True, "optimizer": True, "iteration": False}


@dataclass(frozen=True)
class Phase:
    name: str
    fix_base: bool
    shared_env: bool  # both hands in one env (phase 2) or one env per hand (phase 1)
    init_from_previous: bool
    overrides: dict = field(default_factory=dict)  # config values for this phase only, nested like the config

    def config(self, cfg: DictConfig) -> DictConfig:
        """The run's config with this phase's overrides merged over it (the run's own when it has none)."""
        return with_phase_overrides(cfg, self.name, self.overrides)

    @property
    def overrides_learning_rate(self) -> bool:
        return "learning_rate" in ((self.overrides.get("agent") or {}).get("algorithm") or {})

    def env_hand_groups(self, hands: list[str]) -> list[tuple[str, ...]]:
        return [tuple(hands)] if self.shared_env else [(h,) for h in hands]


def with_phase_overrides(cfg: DictConfig, name: str, overrides) -> DictConfig:
    """``cfg`` with a phase's ``overrides`` (nested like the config) merged over it; ``cfg`` itself without any."""
    if not overrides:
        return cfg
    try:
        merged = OmegaConf.merge(cfg, overrides)
    except OmegaConfBaseException as e:  # an unknown key or a value of the wrong type
        raise ValueError(f"curriculum phase {name}: overrides {overrides}: {e}") from None
    assert isinstance(merged, DictConfig)
    return merged


def phases_from_config(cfg: DictConfig) -> list[Phase]:
    phases = [
        Phase(
            str(p.name),
            bool(p.fix_base),
            bool(p.shared_env),
            bool(p.init_from_previous),
            OmegaConf.to_container(p.overrides) if p.get("overrides") else {},
        )
        for p in cfg.curriculum.phases
    ]
    if not phases:
        raise ValueError(f"curriculum={cfg.curriculum.name} has no phases")
    for phase in phases:
        phase.config(cfg)  # a bad override fails here, before any phase trains
    first = phases[0]
    if first.init_from_previous and not cfg.train.init_from:
        raise ValueError(
            f"curriculum={cfg.curriculum.name} starts from phase-1 policies: pass train.init_from=<phase-1 run dir> "
            "(or use curriculum=full to run both phases, or curriculum=none to train phase 2 from scratch)"
        )
    if first.shared_env and len(cfg.task.hands) < 2 and cfg.curriculum.name != "phase1":
        # A shared env with one hand is legal (it is phase 1 with a free base); say so in the log.
        print(f"[curriculum] {cfg.curriculum.name}: only one hand ({list(cfg.task.hands)}) in the shared env")
    return phases


def init_source(cfg: DictConfig, phases: list[Phase], index: int, run_dir: Path) -> Path | None:
    """Checkpoint dir a phase starts from (None: from scratch)."""
    phase = phases[index]
    if not phase.init_from_previous:
        return None
    if index > 0:
        return resolve_checkpoint(run_dir / phases[index - 1].name)
    src = Path(str(cfg.train.init_from))
    # Accept the run dir of a phase-1 run as well as its phase folder or a checkpoint dir.
    for candidate in (src / "phase1", src):
        try:
            return resolve_checkpoint(candidate)
        except FileNotFoundError:
            continue
    raise FileNotFoundError(
        f"train.init_from={src}: no complete phase-1 checkpoint found there (looked in {src}/phase1 and {src})"
    )
