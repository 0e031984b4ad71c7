"""Which trials each protocol runs (SPEC §10), as pure functions of the references and a seed.

A trial is a plain dict: what the env's ``reset(options=...)`` needs (``reference_index``,
``target_angle``, ``target_base_offset``) plus names for the per-trial CSV. ``target_base_offset``
is the env contract's 6-vector: position offset (m, world) and rotation vector (rad, world frame,
applied to the initial orientation) of the target base pose relative to the object's initial pose.

References are anything with ``.kind`` ("grasp" | "articulate"), ``.object`` and ``.name``; a
trial's ``reference_index`` is the reference's position in the list it was drawn from (the env's
``bank.references``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

#: SPEC §10: target angles of the articulation protocol (rad).
ARTICULATION_TARGET_ANGLES = (0.5, 0.75, 1.0, 1.25, 1.5)
#: SPEC §10 grasp: target poses per reference and their ranges (m, rad).
GRASP_POSES_PER_REFERENCE = 30
GRASP_XY_RANGE = (-0.15, 0.15)
GRASP_Z_RANGE = (0.15, 0.45)
GRASP_ROTATION_NOISE = 0.3
#: motion-synthesis steps after the grasp steps (official evaluation: 300 + 300)
GRASP_SYNTHESIS_STEPS = 300
#: SPEC §10 dynamic: relocation target (x, y, yaw about the world z axis, z back on the table) and ω̄.
DYNAMIC_XY_RANGE = (-0.1, -0.05)
DYNAMIC_YAW_RANGE = (-0.4, 0.4)
DYNAMIC_ANGLE_RANGE = (0.5, 0.6)


class Reference(Protocol):
    """What a trial list reads of a reference (``src.references.schema.Reference`` has it)."""

    kind: str
    object: str
    name: str


def reference_label(ref: Reference, index: int) -> str:
    return ref.name or f"{ref.object}[{index}]"


def reference_hands(*refs) -> list[str]:
    """The hands the references use (``active_sides``), right first."""
    used = {s for r in refs for s in getattr(r, "active_sides", ())}
    return [s for s in ("right", "left") if s in used]


def _capped(references: Sequence[Reference], kind: str, max_per_object: int | None) -> list[tuple[int, Reference]]:
    """(index, reference) of ``kind``, at most ``max_per_object`` per object (None: all), in list order."""
    seen: dict[str, int] = {}
    out: list[tuple[int, Reference]] = []
    for index, ref in enumerate(references):
        if ref.kind != kind:
            continue
        seen[ref.object] = seen.get(ref.object, 0) + 1
        if max_per_object is None or seen[ref.object] <= max_per_object:
            out.append((index, ref))
    return out


def articulation_trials(references: Sequence, target_angles: Sequence[float] = ARTICULATION_TARGET_ANGLES,
                        max_per_object: int | None = None) -> list[dict]:
    """Every articulation reference × every target angle; the base target is its initial pose."""
    return [{"reference_index": index, "reference": reference_label(ref, index), "object": ref.object,
             "hands": reference_hands(ref), "target_angle": float(angle), "target_base_offset": [0.0] * 6}
            for index, ref in _capped(references, "articulate", max_per_object) for angle in target_angles]


def grasp_offsets(count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 6) target base offsets: x, y ~ U(−0.15, 0.15) m, z ~ U(0.15, 0.45) m, rotation vector
    components ~ U(−0.3, 0.3) rad each."""
    pos = np.column_stack((rng.uniform(*GRASP_XY_RANGE, size=(count, 2)), rng.uniform(*GRASP_Z_RANGE, size=count)))
    rot = rng.uniform(-GRASP_ROTATION_NOISE, GRASP_ROTATION_NOISE, size=(count, 3))
    return np.concatenate((pos, rot), axis=1)


def grasp_trials(references: Sequence, poses_per_reference: int = GRASP_POSES_PER_REFERENCE, seed: int = 0,
                 max_per_object: int | None = None) -> list[dict]:
    """Every grasp reference × ``poses_per_reference`` target poses drawn with ``seed``; target angle 0."""
    rng = np.random.default_rng(seed)
    trials = []
    for index, ref in _capped(references, "grasp", max_per_object):
        for offset in grasp_offsets(poses_per_reference, rng):
            trials.append({"reference_index": index, "reference": reference_label(ref, index), "object": ref.object,
                           "hands": reference_hands(ref), "target_angle": 0.0, "target_base_offset": [float(v) for v in offset]})
    return trials


def dynamic_trials(references: Sequence, seed: int = 0, max_per_object: int | None = None) -> list[dict]:
    """Every grasp reference × every articulation reference of the same object.

    Each pair gets a relocation target x, y ~ U(−0.1, −0.05) m, z 0 (back on the table), yaw
    ~ U(−0.4, 0.4) rad about the world z axis (rotation vector (0, 0, yaw)), and ω̄ ~ U(0.5, 0.6) rad.
    ``reference_index`` (the grasp) and ``articulation_reference_index`` index ``references``: the
    dynamic env's reset options.
    """
    rng = np.random.default_rng(seed)
    grasps = _capped(references, "grasp", max_per_object)
    articulations = _capped(references, "articulate", max_per_object)
    trials = []
    for gi, g in grasps:
        for ai, a in articulations:
            if a.object != g.object:
                continue
            x, y = rng.uniform(*DYNAMIC_XY_RANGE, size=2)
            yaw = rng.uniform(*DYNAMIC_YAW_RANGE)
            trials.append({"reference_index": gi, "articulation_reference_index": ai, "object": g.object,
                           "reference": f"{reference_label(g, gi)}+{reference_label(a, ai)}",
                           "hands": reference_hands(g, a),
                           "target_angle": float(rng.uniform(*DYNAMIC_ANGLE_RANGE)),
                           "target_base_offset": [float(x), float(y), 0.0, 0.0, 0.0, float(yaw)]})
    return trials
