"""A run's saved config records the data paths it used, not the environment lookups that found them.

Hydra saves ``.hydra/config.yaml`` before the run starts and keeps interpolations as written, so
``${oc.env:ARTIGRASP_DATA,...}/arctic/references`` would be resolved again, in whatever
environment reads the file later (``evaluate`` on another machine, or after ``ARTIGRASP_DATA``
changed). :func:`freeze_environment_values` rewrites every value of the saved file that depends
on an environment variable with the value the run resolved; everything else stays as Hydra wrote it.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from src.fileio import atomic_write_text


def _freeze(node, cfg: DictConfig, path: list, frozen: list[str]):
    """``node`` (plain containers) with environment-dependent strings replaced by ``cfg``'s values."""
    if isinstance(node, dict):
        return {k: _freeze(v, cfg, [*path, k], frozen) for k, v in node.items()}
    if isinstance(node, list):
        return [_freeze(v, cfg, [*path, i], frozen) for i, v in enumerate(node)]
    if isinstance(node, str) and "${oc.env:" in node:
        value = cfg
        for k in path:
            value = value[k]
        frozen.append(".".join(map(str, path)))
        return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value
    return node


def freeze_environment_values(saved_config: Path, cfg: DictConfig) -> list[str]:
    """Rewrite ``saved_config`` with ``cfg``'s resolved value wherever it reads ``${oc.env:...}``.

    Returns the dotted keys rewritten (none: the file is left untouched).
    """
    saved_config = Path(saved_config)
    if not saved_config.is_file():
        return []
    frozen: list[str] = []
    plain = _freeze(OmegaConf.to_container(OmegaConf.load(saved_config), resolve=False), cfg, [], frozen)
    if frozen:
        atomic_write_text(saved_config, OmegaConf.to_yaml(OmegaConf.create(plain)))
    return frozen
