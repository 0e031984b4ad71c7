"""Forward-kinematics geometry of a hand (:class:`HandGeometry`) and its JSON file.

The open hand computes its geometry from ``hand_length`` (``src.assets.hand``); hands not
generated there (the MANO hand of ``src.assets.mano_hand``) ship it as JSON next to their URDF.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from src.assets.mano_convention import NUM_DOF, SIDES
from src.fileio import atomic_write_text, read_json


@dataclass(frozen=True, eq=False)  # eq=False: ndarray fields make == and hash meaningless
class HandGeometry:
    """Everything torch forward kinematics needs; joint order = joint_names(side).

    Wrist: translate (tx, ty, tz) then rotate Rx Ry Rz, landing in the palm frame.
    Finger joint j (index1..thumb3): translate finger_joint_offsets[j] in the
    parent frame, then Rx Ry Rz by its three angles. Tips are fixed offsets.
    """

    side: str
    hand_length: float
    joint_lower: np.ndarray  # (51,)
    joint_upper: np.ndarray  # (51,)
    finger_joint_offsets: np.ndarray  # (15, 3)
    tip_offsets: np.ndarray  # (5, 3)
    link_masses: dict[str, float]


GEOMETRY_SCHEMA, GEOMETRY_VERSION = "artigrasp.hand_geometry", 1
_GEOMETRY_ARRAYS = {"joint_lower": (NUM_DOF,), "joint_upper": (NUM_DOF,), "finger_joint_offsets": (15, 3),
                    "tip_offsets": (5, 3)}


def save_hand_geometry(geometry: HandGeometry, path) -> Path:
    """Write ``geometry`` as JSON (temp file + rename, so readers never see half a file)."""
    path = Path(path).expanduser()
    data = {"schema": GEOMETRY_SCHEMA, "version": GEOMETRY_VERSION, "side": geometry.side,
            "hand_length": float(geometry.hand_length),
            **{k: np.asarray(getattr(geometry, k), dtype=np.float64).tolist() for k in _GEOMETRY_ARRAYS},
            "link_masses": {k: float(v) for k, v in geometry.link_masses.items()}}
    return atomic_write_text(path, json.dumps(data, indent=1) + "\n")


def load_hand_geometry(path) -> HandGeometry:
    """Read a file written by :func:`save_hand_geometry`; errors name the file and the key."""
    path = Path(path).expanduser()
    hint = "rebuild it with `python -m src.prepare mano.root=<dir with MANO_*.pkl>`"
    if not path.is_file():
        raise FileNotFoundError(f"hand geometry file {path} does not exist; {hint}")
    data = read_json(path, ValueError, hint)
    if not isinstance(data, dict) or data.get("schema") != GEOMETRY_SCHEMA or data.get("version") != GEOMETRY_VERSION:
        raise ValueError(f"{path}: expected a JSON object with schema {GEOMETRY_SCHEMA!r}, version {GEOMETRY_VERSION}")
    for key in ("side", "hand_length", *_GEOMETRY_ARRAYS, "link_masses"):
        if key not in data:
            raise ValueError(f"{path}: missing key {key!r}; {hint}")
    if data["side"] not in SIDES or not isinstance(data["link_masses"], dict):
        raise ValueError(f"{path}: key 'side' must be one of {SIDES} and 'link_masses' an object of link -> kg")
    arrays = {}
    for key, shape in _GEOMETRY_ARRAYS.items():
        try:
            a = np.asarray(data[key], dtype=np.float64)
        except (TypeError, ValueError):
            a = np.zeros(0)
        if a.shape != shape or not np.all(np.isfinite(a)):
            raise ValueError(f"{path}: key {key!r} must be finite numbers of shape {shape}, got {a.shape}")
        a.setflags(write=False)
        arrays[key] = a
    if np.any(arrays["joint_lower"] > arrays["joint_upper"]):
        raise ValueError(f"{path}: joint_lower exceeds joint_upper")
    masses = {str(k): float(v) for k, v in data["link_masses"].items()}
    return HandGeometry(data["side"], float(data["hand_length"]), arrays["joint_lower"], arrays["joint_upper"],
                        arrays["finger_joint_offsets"], arrays["tip_offsets"], masses)
