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

from src.fileio import atomic_write, atomic_write_text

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


class CheckpointError(FileNotFoundError):
    """A missing, incomplete or unreadable checkpoint; the message names the file and the fix."""


def resolve_checkpoint(path: str | os.PathLike) -> Path:
    """A checkpoint dir, a phase dir (its latest checkpoint) or a training run dir (its last phase's
    latest). Errors name what was looked for."""
    path = Path(path)
    if (path / "DONE").is_file():
        return path
    latest = latest_checkpoint(path)
    if latest is None and path.is_dir():
        # A training run dir holds one folder per curriculum phase (phase1/, phase2/): the last one.
        phases = sorted(d for d in path.iterdir() if (d / CHECKPOINT_DIR).is_dir() and latest_checkpoint(d))
        latest = latest_checkpoint(phases[-1]) if phases else None
    if latest is None:
        what = "does not exist" if not path.exists() else "holds no complete checkpoint"
        raise CheckpointError(
            f"{path} {what}: expected a training run dir (phase1/, phase2/), a phase dir with "
            f"{CHECKPOINT_DIR}/model_<iteration>/DONE, or a checkpoint dir holding <hand>.pt and DONE"
        )
    return latest


#: Keys every per-hand file has (rsl-rl's PPO.save() plus ours).
REQUIRED_KEYS = ("actor_state_dict", "critic_state_dict", "optimizer_state_dict", "iter")


def load_hand_state(checkpoint_dir: Path, side: str, map_location: str | torch.device = "cpu") -> dict:
    path = Path(checkpoint_dir) / f"{side}.pt"
    if not path.is_file():
        available = sorted(p.stem for p in Path(checkpoint_dir).glob("*.pt"))
        raise CheckpointError(
            f"checkpoint {checkpoint_dir} has no policy for the {side} hand (has: {available}); "
            "evaluate or resume with the hands it was trained with (task.hands)"
        )
    try:
        state = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as e:  # a truncated or foreign file raises one of many types
        raise CheckpointError(
            f"{path}: cannot be read as a checkpoint ({type(e).__name__}: {e}); "
            "delete its model_<iteration> folder to fall back to the one before"
        ) from None
    missing = [k for k in REQUIRED_KEYS if not isinstance(state, dict) or k not in state]
    if missing:
        raise CheckpointError(
            f"{path}: not an rsl-rl policy checkpoint (missing {missing}); "
            "pass a checkpoint written by python -m src.train"
        )
    return state


def checkpoint_hands(checkpoint_dir: Path) -> list[str]:
    """The hands a complete checkpoint holds (its DONE record; the .pt files where that has none)."""
    from src.fileio import read_json

    done = read_json(
        Path(checkpoint_dir) / "DONE",
        CheckpointError,
        "delete that folder (an interrupted save) or pass another checkpoint",
    )
    hands = done.get("hands") if isinstance(done, dict) else None
    return list(hands) if hands else sorted(p.stem for p in Path(checkpoint_dir).glob("*.pt"))


def check_checkpoint(path: str | os.PathLike) -> Path:
    """Resolve ``path`` and read every hand's file once, so a bad checkpoint fails before any env
    is built; returns the checkpoint dir."""
    ckpt = resolve_checkpoint(path)
    for side in checkpoint_hands(ckpt):
        load_hand_state(ckpt, side)
    return ckpt
