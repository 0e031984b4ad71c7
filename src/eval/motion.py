"""Motion files: one simulated (or captured) trial as an ``.npz``, scored by :mod:`src.eval.metrics`.

Every array is per step (T rows, step 0 = the state at reset), world frame, m and rad::

    hand_qpos_right   (T, 51)  joint positions in canonical MANO order (src.assets.hand.joint_names);
    hand_qpos_left    (T, 51)    zeros for a hand the trial does not use
    active_right      ()       bool: whether the right hand takes part
    active_left       ()       bool
    object_base_pose  (T, 7)   x, y, z, qw, qx, qy, qz of the object's base
    object_angle      (T,)     articulation angle
    time              (T,)     s, increasing
    metadata          ()       JSON text: protocol, object, initial_base_pose (7), target_base_pose (7),
                               target_angle, and optionally reference, initial_angle, method

Motions from any source (another method, motion capture) in this format are scored exactly like
the evaluation's own trials: ``python -m src.evaluate score=<file or folder>``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from src.assets.mano_convention import NUM_DOF
from src.eval.protocols import PROTOCOLS
from src.fileio import atomic_write

FORMAT_VERSION = 1
SIDES = ("right", "left")
#: metadata entries every file has, and the length of the list-valued ones (None: scalar or text)
REQUIRED_METADATA = {
    "protocol": None,
    "object": None,
    "initial_base_pose": 7,
    "target_base_pose": 7,
    "target_angle": None,
}


class MotionFormatError(ValueError):
    """A motion file is malformed; the message names the file and the key."""


@dataclass
class Motion:
    """One trial. Shapes as in the module docstring; ``metadata`` as a dict."""

    hand_qpos: dict[str, np.ndarray]  # side -> (T, NUM_DOF = 51)
    active: dict[str, bool]  # side -> bool
    object_base_pose: np.ndarray  # (T, 7)
    object_angle: np.ndarray  # (T,)
    time: np.ndarray  # (T,)
    metadata: dict = field(default_factory=dict)

    @property
    def num_steps(self) -> int:
        return int(self.object_angle.shape[0])

    @property
    def initial_angle(self) -> float:
        """The angle the opening is measured from: ``metadata["initial_angle"]``, else step 0's."""
        return float(self.metadata.get("initial_angle", self.object_angle[0]))


def motion_arrays(motion: Motion) -> dict[str, np.ndarray]:
    """The npz entries of a motion (what :func:`save_motion` writes)."""
    arrays = {
        "object_base_pose": np.asarray(motion.object_base_pose, dtype=np.float64),
        "object_angle": np.asarray(motion.object_angle, dtype=np.float64),
        "time": np.asarray(motion.time, dtype=np.float64),
        "metadata": np.array(json.dumps({"format_version": FORMAT_VERSION, **motion.metadata})),
    }
    steps = arrays["object_angle"].shape[0]
    for side in SIDES:
        qpos = motion.hand_qpos.get(side)
        arrays[f"hand_qpos_{side}"] = np.zeros((steps, NUM_DOF)) if qpos is None else np.asarray(qpos, dtype=np.float64)
        arrays[f"active_{side}"] = np.array(bool(motion.active.get(side, False)))
    return arrays


def save_motion(path: str | os.PathLike, motion: Motion) -> Path:
    """Validate and write one motion file atomically (compressed npz)."""
    arrays: dict[str, Any] = motion_arrays(motion)  # Any: numpy's stubs type savez's **kwds as its own flags
    validate_arrays(arrays, str(path))

    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:  # a file object: np.savez would append .npz to the temp name
            np.savez_compressed(f, **arrays)

    return atomic_write(path, write)


def load_motion(path: str | os.PathLike) -> Motion:
    """Read and validate one motion file; errors name the file and the key."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as e:
        raise MotionFormatError(f"{path}: not a readable .npz motion file ({e})") from None
    metadata = validate_arrays(arrays, str(path))
    return Motion(
        hand_qpos={s: arrays[f"hand_qpos_{s}"] for s in SIDES},
        active={s: bool(arrays[f"active_{s}"]) for s in SIDES},
        object_base_pose=arrays["object_base_pose"],
        object_angle=arrays["object_angle"],
        time=arrays["time"],
        metadata=metadata,
    )


def _require(arrays: dict, key: str, where: str) -> np.ndarray:
    if key not in arrays:
        raise MotionFormatError(
            f"{where}: missing key {key!r} (a motion file has {sorted(_EXPECTED_KEYS)}; see src/eval/motion.py)"
        )
    return np.asarray(arrays[key])


def _check_numeric(value: np.ndarray, key: str, shape: tuple, where: str) -> None:
    if value.shape != shape:
        want = "(" + ", ".join("T" if d == -1 else str(d) for d in shape) + ")"
        raise MotionFormatError(f"{where}: key {key!r} has shape {value.shape}; expected {want} = {shape}")
    if not np.issubdtype(value.dtype, np.number):
        raise MotionFormatError(f"{where}: key {key!r} has dtype {value.dtype}; expected numbers")
    if not np.all(np.isfinite(value)):
        raise MotionFormatError(
            f"{where}: key {key!r} contains NaN or inf (first at flat index "
            f"{int(np.flatnonzero(~np.isfinite(value))[0])})"
        )


_EXPECTED_KEYS = (
    "object_base_pose",
    "object_angle",
    "time",
    "metadata",
    *(f"hand_qpos_{s}" for s in SIDES),
    *(f"active_{s}" for s in SIDES),
)


def validate_arrays(arrays: dict, where: str) -> dict:
    """Check the entries of one motion file; returns its metadata dict. ``where`` names it in errors."""
    angle = _require(arrays, "object_angle", where)
    if angle.ndim != 1 or angle.shape[0] < 1:
        raise MotionFormatError(f"{where}: key 'object_angle' has shape {angle.shape}; expected (T,) with T >= 1")
    steps = angle.shape[0]
    _check_numeric(angle, "object_angle", (steps,), where)
    _check_numeric(_require(arrays, "time", where), "time", (steps,), where)
    if steps > 1 and not np.all(np.diff(np.asarray(arrays["time"])) > 0):
        raise MotionFormatError(f"{where}: key 'time' must increase strictly from step to step")
    pose = _require(arrays, "object_base_pose", where)
    _check_numeric(pose, "object_base_pose", (steps, 7), where)
    if np.any(np.linalg.norm(pose[:, 3:], axis=-1) < 1e-6):
        raise MotionFormatError(
            f"{where}: key 'object_base_pose' has a zero quaternion (columns 3:7 are qw, qx, qy, qz)"
        )
    for side in SIDES:
        _check_numeric(_require(arrays, f"hand_qpos_{side}", where), f"hand_qpos_{side}", (steps, NUM_DOF), where)
        active = _require(arrays, f"active_{side}", where)
        if active.shape != () or active.dtype != np.bool_:
            raise MotionFormatError(
                f"{where}: key 'active_{side}' must be a scalar bool, got {active.dtype} {active.shape}"
            )
    return parse_metadata(_require(arrays, "metadata", where), where)


def parse_metadata(raw: np.ndarray, where: str) -> dict:
    try:
        metadata = json.loads(str(raw[()]))
    except (json.JSONDecodeError, TypeError) as e:
        raise MotionFormatError(f"{where}: key 'metadata' is not JSON text ({e})") from None
    if not isinstance(metadata, dict):
        raise MotionFormatError(f"{where}: key 'metadata' must be a JSON object")
    for key, length in REQUIRED_METADATA.items():
        if key not in metadata:
            raise MotionFormatError(f"{where}: key 'metadata' lacks {key!r} (needs {sorted(REQUIRED_METADATA)})")
        value = metadata[key]
        if length is not None:
            arr = np.asarray(value, dtype=float) if isinstance(value, list) else np.zeros(0)
            if arr.shape != (length,) or not np.all(np.isfinite(arr)):
                raise MotionFormatError(
                    f"{where}: metadata {key!r} must be a list of {length} finite numbers, got {value!r}"
                )
    if metadata["protocol"] not in PROTOCOLS:
        raise MotionFormatError(
            f"{where}: metadata 'protocol' is {metadata['protocol']!r}; expected one of "
            f"{list(PROTOCOLS)} (src/eval/protocols.py)"
        )
    if not isinstance(metadata["target_angle"], (int, float)) or not np.isfinite(metadata["target_angle"]):
        raise MotionFormatError(
            f"{where}: metadata 'target_angle' must be a finite number (rad), got {metadata['target_angle']!r}"
        )
    return metadata


def motion_files(path: str | os.PathLike) -> list[Path]:
    """A motion file, or every ``*.npz`` under a folder (sorted); errors say what was looked for."""
    path = Path(path)
    if path.is_file():
        return [path]
    if path.is_dir():
        files = sorted(path.rglob("*.npz"))
        if files:
            return files
        raise FileNotFoundError(f"score={path}: no .npz motion files in this folder")
    raise FileNotFoundError(f"score={path}: no such file or folder")
