"""The composition Hydra does, for code that runs without it: one option file on its schema, a
run config saved by an earlier version, a section of a saved config on its schema.

No Hydra here (the env builds its config through this module in worker processes too).
"""

from __future__ import annotations

import functools
from pathlib import Path

from omegaconf import DictConfig, OmegaConf, open_dict

from src.config.schema import GROUPS, PAPER_REWARD_WEIGHTS, SECTIONS, TASKS, TaskConfig

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
#: a defaults-list entry naming a schema: ``/schema/<group>@_here_`` or ``/schema/task/<task>@_here_``
SCHEMA_PREFIX = "/schema/"


def schema_of(key: str, node=None) -> type | None:
    """The schema of a run config's top-level ``key`` (a task's by its ``name``), None if it has none."""
    if key == "task":
        name = (
            None if node is None else OmegaConf.select(node, "name") if OmegaConf.is_config(node) else node.get("name")
        )
        if name is None:
            return None
        try:
            return type(task_defaults(str(name)))
        except ValueError:  # a task this checkout has no config for
            return None
    return GROUPS.get(key) or SECTIONS.get(key)


def typed(key: str, node) -> DictConfig:
    """``node`` (a section of a run config, e.g. read back from a run's .hydra/config.yaml) merged
    onto its schema: keys it lacks take their defaults, and a value of the wrong type fails here."""
    schema = schema_of(key, node)
    if schema is None:
        return node
    return OmegaConf.merge(OmegaConf.structured(schema), node)


def _schema_named(entry: str) -> type | None:
    """The schema a defaults-list entry names (``/schema/task/grasp@_here_`` -> GraspTask), else None."""
    if not isinstance(entry, str) or not entry.startswith(SCHEMA_PREFIX):
        return None
    path = entry[len(SCHEMA_PREFIX) :].split("@")[0]
    if path.startswith("task/"):
        return TASKS.get(path[len("task/") :])
    return GROUPS.get(path) or SECTIONS.get(path)


def option_config(group: str, option: str) -> DictConfig:
    """``conf/<group>/<option>.yaml`` on the schema its defaults list names, as Hydra composes the
    option (e.g. the task config of another protocol than the one a run trained)."""
    path = CONF_DIR / group / f"{option}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
        raise ValueError(f"{group}={option} is unknown; choose one of {', '.join(known)}")
    text = OmegaConf.load(path)
    with open_dict(text):
        defaults = text.pop("defaults", None) or []
    schemas = [s for s in map(_schema_named, defaults) if s is not None]
    return OmegaConf.merge(OmegaConf.structured(schemas[0]), text) if schemas else text


@functools.lru_cache(maxsize=None)
def task_defaults(task: str) -> TaskConfig:
    """The defaults of task ``task``: its schema (``TASKS[task]``), or for a task defined by its
    config file on another task's schema (``conf/task/<task>.yaml``), that schema and the file."""
    if task in TASKS:
        return TASKS[task]()
    return OmegaConf.to_object(option_config("task", task))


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
            task.reward_weights = {
                **dict.fromkeys(PAPER_REWARD_WEIGHTS),
                **{str(t): weights.get(t) for t in task.reward_terms},
            }
            del task["reward_terms"]
    if reward is not None and "weights" in reward:
        with open_dict(cfg):
            del reward["weights"]
    return cfg
