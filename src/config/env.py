"""The config a task env is built from: :class:`~src.config.schema.EnvConfig`, from a run config,
a partial one, or ``gym.make``'s keywords, on the task's own defaults.

``gym.make("ArtiGrasp-Grasp-v1")`` is the grasp task's schema as it stands. ``cfg=`` gives a run
config (Hydra's, or an :class:`EnvConfig`; the env reads its sections ``task``, ``hand``,
``objects``, ``method``, ``reward``, ``sim`` and ``faults``) or a partial one as a nested mapping.
Any option of a section is also a keyword under its own name where no other section has that name
(``residual_base="reference"``, ``init={"pregrasp_offset": 0.5}``, ``grasp_steps=5``); a mapping
merges into what is there, anything else replaces it. :data:`ALIASES` keeps a few older names.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from src.config.checks import ConfigError, schema_error, validate
from src.config.compose import task_defaults
from src.config.schema import EnvConfig

#: the run-config sections an env reads
SECTIONS = tuple(f.name for f in dataclasses.fields(EnvConfig))
#: keywords that name one config key under another name, or one of two keys of that name
ALIASES = {
    "objects": "objects.names",
    "object_source": "objects.source",
    "residual_base": "hand.residual_base",
    "articulation_features": "method.features.articulation",
    "compile_step_math": "sim.compile",
}
#: names that are the env's or ManiSkill's own arguments, never a config keyword
RESERVED = ("hands", "num_envs", "cfg")


def keyword_keys(task: str) -> dict[str, str]:
    """keyword -> dotted config key: every field of a section whose name is unique across sections."""
    owners: dict[str, list[str]] = {}
    for section in dataclasses.fields(EnvConfig):
        schema = type(task_defaults(task)) if section.name == "task" else section.default_factory
        for f in dataclasses.fields(schema):
            owners.setdefault(f.name, []).append(f"{section.name}.{f.name}")
    keys = {name: paths[0] for name, paths in owners.items() if len(paths) == 1 and name not in RESERVED}
    return {**keys, **ALIASES}


def _plain(value):
    """A keyword's value as config data (dataclasses and tuples too)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _sections(cfg) -> dict:
    """The env's sections of ``cfg`` (a run config, an EnvConfig or a nested mapping)."""
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        cfg = OmegaConf.structured(cfg)
    if not isinstance(cfg, (Mapping, DictConfig)):
        raise TypeError(f"cfg must be a run config (DictConfig), an EnvConfig or a mapping, got {type(cfg).__name__}")
    unknown = [k for k in cfg if k not in SECTIONS] if not isinstance(cfg, DictConfig) else []
    if unknown:
        raise ConfigError(
            f"cfg has keys {unknown} that are no section of the env's config; its sections: {list(SECTIONS)}"
        )
    return {k: cfg[k] for k in SECTIONS if k in cfg and cfg[k] is not None}


def env_config(task: str, cfg=None, keywords: dict | None = None) -> EnvConfig:
    """The :class:`EnvConfig` of the ``task`` env: its defaults, then ``cfg``, then the config
    keywords among ``keywords`` (removed from it; the rest are ManiSkill's). Bad values raise
    :class:`ConfigError` naming the key."""
    keywords = {} if keywords is None else keywords
    known = keyword_keys(task)
    overrides: dict = {}
    for name in [k for k in keywords if k in known]:
        section, _, rest = known[name].partition(".")
        node = overrides.setdefault(section, {})
        *parents, leaf = rest.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = _plain(keywords.pop(name))
    defaults = task_defaults(task)
    if isinstance(cfg, EnvConfig) and type(cfg.task) is type(defaults) and cfg.task.name == defaults.name:
        # Already an env's config, checked when it was made (the factory's, a worker's): only the
        # keywords are new. Building a structured config costs tens of ms; a copy costs nothing.
        if not overrides:
            return copy.deepcopy(cfg)
        merged, cfg = OmegaConf.structured(cfg), None
    else:
        merged = OmegaConf.structured(EnvConfig(task=copy.deepcopy(defaults)))
    try:
        if cfg is not None:
            parts = _sections(cfg)
            given = parts.get("task")
            if given is not None and OmegaConf.is_config(given):
                given_type = OmegaConf.get_type(given)
                if isinstance(given_type, type) and given_type not in (dict, type(defaults)):
                    raise ConfigError(
                        f"task: cfg holds the {OmegaConf.select(given, 'name')} task's config, "
                        f"not the {task} task's; build {defaults.env_id} with task={task}"
                    )
            merged = OmegaConf.merge(merged, parts)
        merged = OmegaConf.merge(merged, overrides)
        validate(merged)
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as e:
        raise (schema_error(e) or ConfigError(" ".join(str(e).split()))) from None
