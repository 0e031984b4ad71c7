"""The schemas in Hydra's ConfigStore, and the same composition for code that runs without Hydra.

Importing this module registers every schema of ``src.config.schema`` (the entry points, the
tests and the sweeps compose after it): ``schema/<group>`` for a group (``conf/hand/open.yaml``
starts with ``- /schema/hand@_here_``), ``schema/task/<task>`` per task, ``schema/<section>`` for
a section of an entry point's own file (``conf/config.yaml``: ``- /schema/train@train``).
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf, open_dict

from src.config.schema import GROUPS, PAPER_REWARD_WEIGHTS, SECTIONS, TASKS

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


def register() -> None:
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    for name, schema in {**GROUPS, **SECTIONS}.items():
        store.store(group="schema", name=name, node=schema)
    for name, schema in TASKS.items():
        store.store(group="schema/task", name=name, node=schema)


register()


def schema_of(key: str, node=None) -> type | None:
    """The schema of a run config's top-level ``key`` (a task's by its ``name``), None if it has none."""
    if key == "task":
        name = None if node is None else OmegaConf.select(node, "name") if OmegaConf.is_config(node) else node.get("name")
        return TASKS.get(str(name)) if name is not None else None
    return GROUPS.get(key) or SECTIONS.get(key)


def typed(key: str, node) -> DictConfig:
    """``node`` (a section of a run config, e.g. read back from a run's .hydra/config.yaml) merged
    onto its schema: keys it lacks take their defaults, and a value of the wrong type fails here."""
    schema = schema_of(key, node)
    if schema is None:
        return node
    return OmegaConf.merge(OmegaConf.structured(schema), node)


def option_config(group: str, option: str) -> DictConfig:
    """``conf/<group>/<option>.yaml`` on its schema, as Hydra composes the option (e.g. the task
    config of another protocol than the one a run trained)."""
    path = CONF_DIR / group / f"{option}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
        raise ValueError(f"{group}={option} is unknown; choose one of {', '.join(known)}")
    text = OmegaConf.load(path)
    with open_dict(text):
        text.pop("defaults", None)
    schema = TASKS.get(option) if group == "task" else GROUPS.get(group)
    return OmegaConf.merge(OmegaConf.structured(schema), text) if schema is not None else text


def upgrade_saved(cfg: DictConfig) -> DictConfig:
    """A run config saved before a key moved, in today's keys (the runs it came from stay usable).

    ``task.reward_terms`` + ``reward.weights`` (before the per-task weights map) become
    ``task.reward_weights``: the terms the task named, with their weights, every other term off
    (null, so the schema's map does not add it back).
    """
    task, reward = cfg.get("task"), cfg.get("reward")
    if task is not None and "reward_terms" in task:
        weights = reward.get("weights") or {} if reward is not None else {}
        with open_dict(cfg):
            task.reward_weights = {**dict.fromkeys(PAPER_REWARD_WEIGHTS),
                                   **{str(t): weights.get(t) for t in task.reward_terms}}
            del task["reward_terms"]
    if reward is not None and "weights" in reward:
        with open_dict(cfg):
            del reward["weights"]
    return cfg
