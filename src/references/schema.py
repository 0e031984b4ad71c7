"""Hand pose references: the dataclasses and their versioned JSON file format (SPEC §4).

A reference file holds every reference of one object::

    {"schema": "artigrasp.references", "version": 1, "object": "box",
     "references": [Reference, ...]}

Frames: a hand's wrist pose is stored in the frame of the part the reference acts on
(``part``: "top" for articulation, "bottom" for grasps), so it can be re-posed onto the part
wherever the object is. Quaternions are (w, x, y, z). Object pose and angle are the ones the
reference was recorded at.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from src.fileio import atomic_write_text, read_json

SCHEMA_NAME = "artigrasp.references"
SCHEMA_VERSION = 1
KINDS = ("articulate", "grasp")
PARTS = ("top", "bottom")
HAND_SIDES = ("right", "left")
NUM_FINGER_DOF = 45
NUM_CONTACT_LINKS = 16


class ReferenceFormatError(ValueError):
    """A reference file is malformed; the message names the file, the field and the expected layout."""


@dataclass
class HandReference:
    """One hand's part of a reference.

    finger_q: (45,) finger joint angles in MANO order (index, middle, pinky, ring, thumb) × (x, y, z).
    wrist_pos_p: (3,) wrist position in the part frame (m).
    wrist_quat_p: (4,) wrist orientation in the part frame (w, x, y, z).
    contacts: (16,) target contact flags, links palm, index1-3, middle1-3, pinky1-3, ring1-3, thumb1-3.
    part: the part this hand acts on, when it differs from the reference's (a cooperative
        articulation: one hand opens the top while the other holds the base, ``part="bottom"``).
        None: the reference's ``part``. The wrist pose and contacts are in that part's frame.
    """

    active: bool
    finger_q: list[float]
    wrist_pos_p: list[float]
    wrist_quat_p: list[float]
    contacts: list[float]
    part: str | None = None

    def validate(self, where: str) -> None:
        if self.part is not None and self.part not in PARTS:
            raise ReferenceFormatError(f"{where}.part is {self.part!r}; expected one of {PARTS} or null")
        _expect_len(self.finger_q, NUM_FINGER_DOF, f"{where}.finger_q")
        _expect_len(self.wrist_pos_p, 3, f"{where}.wrist_pos_p")
        _expect_len(self.wrist_quat_p, 4, f"{where}.wrist_quat_p")
        _expect_len(self.contacts, NUM_CONTACT_LINKS, f"{where}.contacts")
        if abs(float(np.linalg.norm(self.wrist_quat_p)) - 1.0) > 1e-3:
            raise ReferenceFormatError(f"{where}.wrist_quat_p must be a unit quaternion (w, x, y, z)")


@dataclass
class Reference:
    object: str
    kind: str  # "articulate" | "grasp"
    part: str  # "top" | "bottom": the part the hands act on
    object_pos: list[float]  # (3,) base position (world) at the reference frame
    object_quat: list[float]  # (4,) base orientation (w, x, y, z)
    object_angle: float  # articulation angle at the reference frame (rad)
    hands: dict[str, HandReference]
    name: str = ""
    provenance: dict[str, Any] = field(default_factory=dict)

    def hand_part(self, side: str) -> str:
        """The part ``side`` acts on: its own ``part`` if set, else the reference's."""
        hand = self.hands.get(side)
        return hand.part if hand is not None and hand.part is not None else self.part

    @property
    def active_sides(self) -> tuple[str, ...]:
        return tuple(s for s in HAND_SIDES if s in self.hands and self.hands[s].active)

    def validate(self, where: str) -> None:
        if self.kind not in KINDS:
            raise ReferenceFormatError(f"{where}.kind is {self.kind!r}; expected one of {KINDS}")
        if self.part not in PARTS:
            raise ReferenceFormatError(f"{where}.part is {self.part!r}; expected one of {PARTS}")
        _expect_len(self.object_pos, 3, f"{where}.object_pos")
        _expect_len(self.object_quat, 4, f"{where}.object_quat")
        if abs(float(np.linalg.norm(self.object_quat)) - 1.0) > 1e-3:
            raise ReferenceFormatError(f"{where}.object_quat must be a unit quaternion (w, x, y, z)")
        if not math.isfinite(self.object_angle):
            raise ReferenceFormatError(f"{where}.object_angle must be a finite number")
        unknown = set(self.hands) - set(HAND_SIDES)
        if unknown:
            raise ReferenceFormatError(f"{where}.hands has unknown sides {sorted(unknown)}; expected {HAND_SIDES}")
        for side, hand in self.hands.items():
            hand.validate(f"{where}.hands.{side}")
        if not self.active_sides:
            raise ReferenceFormatError(f"{where} has no active hand")


def _expect_len(values: Any, n: int, where: str) -> None:
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ReferenceFormatError(f"{where} must be a list of {n} numbers ({e})") from None
    if arr.shape != (n,):
        raise ReferenceFormatError(f"{where} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ReferenceFormatError(f"{where} contains NaN or inf")


def _as_bool(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ReferenceFormatError(f"{where} must be true or false, got {value!r}")
    return value


def _hand_from_dict(d: dict, where: str) -> HandReference:
    try:
        return HandReference(
            active=_as_bool(d["active"], f"{where}.active"),
            finger_q=list(d["finger_q"]),
            wrist_pos_p=list(d["wrist_pos_p"]),
            wrist_quat_p=list(d["wrist_quat_p"]),
            contacts=list(d["contacts"]),
            part=None if d.get("part") is None else str(d["part"]),
        )
    except KeyError as e:
        raise ReferenceFormatError(f"{where} is missing the field {e.args[0]!r}") from None
    except TypeError:
        raise ReferenceFormatError(
            f"{where} must be an object with active, finger_q, wrist_pos_p, wrist_quat_p, contacts"
        ) from None


def reference_from_dict(d: dict, where: str = "reference") -> Reference:
    if not isinstance(d, dict):
        raise ReferenceFormatError(f"{where} must be a JSON object")
    try:
        hands = {side: _hand_from_dict(h, f"{where}.hands.{side}") for side, h in d["hands"].items()}
        ref = Reference(
            object=str(d["object"]),
            kind=str(d["kind"]),
            part=str(d["part"]),
            object_pos=list(d["object_pos"]),
            object_quat=list(d["object_quat"]),
            object_angle=float(d["object_angle"]),
            hands=hands,
            name=str(d.get("name", "")),
            provenance=dict(d.get("provenance", {})),
        )
    except KeyError as e:
        raise ReferenceFormatError(f"{where} is missing the field {e.args[0]!r}") from None
    except (TypeError, AttributeError, ValueError) as e:
        raise ReferenceFormatError(f"{where} has a field of the wrong type ({e})") from None
    ref.validate(where)
    return ref


def load_references(path: str | os.PathLike) -> list[Reference]:
    """Read and validate a reference file; errors name the file and the bad field."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"reference file {path} does not exist; regenerate the default ones with `python -m src.prepare`"
        )
    data = read_json(path, ReferenceFormatError)
    if not isinstance(data, dict) or data.get("schema") != SCHEMA_NAME:
        raise ReferenceFormatError(f'{path}: expected a JSON object with "schema": "{SCHEMA_NAME}"')
    version = data.get("version")
    if type(version) is not int or version != SCHEMA_VERSION:
        raise ReferenceFormatError(f"{path}: schema version {version!r} is not supported (expected {SCHEMA_VERSION})")
    refs = data.get("references")
    if not isinstance(refs, list) or not refs:
        raise ReferenceFormatError(f'{path}: "references" must be a non-empty list')
    return [reference_from_dict(r, f"{path.name}: references[{i}]") for i, r in enumerate(refs)]


def save_references(path: str | os.PathLike, refs: list[Reference]) -> Path:
    """Write atomically (temp file + rename) so an interrupted write never leaves half a file."""
    path = Path(path)
    if not refs:
        raise ValueError("save_references needs at least one reference")
    objects = {r.object for r in refs}
    for i, r in enumerate(refs):
        r.validate(f"references[{i}]")
    data = {
        "schema": SCHEMA_NAME,
        "version": SCHEMA_VERSION,
        "object": objects.pop() if len(objects) == 1 else "mixed",
        "references": [_rounded(_without_default_parts(asdict(r))) for r in refs],
    }
    return atomic_write_text(path, json.dumps(data, indent=1) + "\n")


def _without_default_parts(d: dict) -> dict:
    # A hand without its own part is written without the key, so files without cooperative
    # references stay as they were.
    for hand in d["hands"].values():
        if hand.get("part") is None:
            hand.pop("part", None)
    return d


def _rounded(x: Any) -> Any:
    # Fixed precision keeps committed files diff-able and byte-stable across platforms.
    if isinstance(x, float):
        return round(x, 6)
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_rounded(v) for v in x]
    return x
