"""Checkpoints: one rsl-rl-format file per hand per iteration, written atomically.

Layout in the run dir::

    checkpoints/model_000050/right.pt   # rsl-rl keys: actor_state_dict, critic_state_dict,
    checkpoints/model_000050/left.pt    #   optimizer_state_dict, iter, infos
    checkpoints/model_000050/DONE       # written last: a directory without it is incomplete

A kill while saving leaves an incomplete directory that :func:`latest_checkpoint` skips, so a resumed
run starts from the last complete one.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import torch

from src.fileio import atomic_write, atomic_write_text  # noqa: F401  (atomic_write_text re-exported)

CHECKPOINT_DIR = "checkpoints"
_PATTERN = re.compile(r"^model_(\d+)$")


def atomic_torch_save(obj, path: Path) -> None:
    atomic_write(path, lambda tmp: torch.save(obj, tmp))


def checkpoint_path(run_dir: Path, iteration: int) -> Path:
    return Path(run_dir) / CHECKPOINT_DIR / f"model_{iteration:06d}"


def save_checkpoint(run_dir: Path, iteration: int, per_hand: dict[str, dict], meta: dict | None = None) -> Path:
    """per_hand: side -> rsl-rl saved dict (``PPO.save()`` plus ``iter``/``infos``)."""
    out = checkpoint_path(run_dir, iteration)
    for side, state in per_hand.items():
        atomic_torch_save(state, out / f"{side}.pt")
    atomic_write_text(out / "DONE", json.dumps({"iteration": iteration, "hands": sorted(per_hand), **(meta or {})}))
    return out


def list_checkpoints(run_dir: Path) -> list[tuple[int, Path]]:
    root = Path(run_dir) / CHECKPOINT_DIR
    if not root.is_dir():
        return []
    found = []
    for d in root.iterdir():
        m = _PATTERN.match(d.name)
        if m and (d / "DONE").is_file():
            found.append((int(m.group(1)), d))
    return sorted(found)


def latest_checkpoint(run_dir: Path) -> Path | None:
    found = list_checkpoints(run_dir)
    return found[-1][1] if found else None


def resolve_checkpoint(path: str | os.PathLike) -> Path:
    """A checkpoint dir, or a run dir (its latest checkpoint). Errors name what was looked for."""
    path = Path(path)
    if (path / "DONE").is_file():
        return path
    latest = latest_checkpoint(path)
    if latest is None:
        raise FileNotFoundError(
            f"no complete checkpoint at {path}: expected a run dir with {CHECKPOINT_DIR}/model_<iteration>/DONE "
            "or a checkpoint dir holding <hand>.pt and DONE"
        )
    return latest


def load_hand_state(checkpoint_dir: Path, side: str, map_location: str | torch.device = "cpu") -> dict:
    path = Path(checkpoint_dir) / f"{side}.pt"
    if not path.is_file():
        available = sorted(p.stem for p in Path(checkpoint_dir).glob("*.pt"))
        raise FileNotFoundError(f"checkpoint {checkpoint_dir} has no policy for the {side} hand (has: {available})")
    return torch.load(path, map_location=map_location, weights_only=False)
