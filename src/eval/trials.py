"""Which trials each protocol runs (SPEC §10), as pure functions of the references and a seed.

A trial is a plain dict: what the env's ``reset(options=...)`` needs (``reference_index``,
``target_angle``, ``target_base_offset``) plus names for the per-trial CSV. ``target_base_offset``
is the env contract's 6-vector: position offset (m, world) and rotation vector (rad, world frame,
applied to the initial orientation) of the target base pose relative to the object's initial pose.

References are anything with ``.kind`` ("grasp" | "articulate"), ``.object`` and ``.name``; a
trial's ``reference_index`` is the reference's position in the list it was drawn from (the env's
``bank.references``). The numbers a protocol draws from are the config's (SPEC §10 by default):
``eval.target_angles``, ``eval.grasp_poses`` and ``task.target_base`` of the grasp task,
``task.sequence.target_base`` and ``task.sequence.target_angle_range`` of the dynamic task.
``object_ranges`` (object -> its articulation range, or None) keeps each object's target angles
inside what its mechanism reaches (:mod:`src.assets.articulation_range`); without it, or for an
object it maps to None, the config's angles are used as they are.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np

from src.assets.articulation_range import Range, clip_angle, clip_range, map_draw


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


def articulation_trials(
    references: Sequence,
    target_angles: Sequence[float],
    max_per_object: int | None = None,
    object_ranges: Mapping[str, Range] | None = None,
) -> list[dict]:
    """Every articulation reference × every target angle; the base target is its initial pose.

    An angle outside the reference's object range is replaced by the nearest angle inside it: the
    trial count stays, so every object weighs the same in the protocol's means."""
    ranges = object_ranges or {}
    return [
        {
            "reference_index": index,
            "reference": reference_label(ref, index),
            "object": ref.object,
            "hands": reference_hands(ref),
            "target_angle": clip_angle(float(angle), ranges.get(ref.object)),
            "target_base_offset": [0.0] * 6,
        }
        for index, ref in _capped(references, "articulate", max_per_object)
        for angle in target_angles
    ]


def grasp_offsets(count: int, rng: np.random.Generator, target_base) -> np.ndarray:
    """(count, 6) target base offsets: x, y, z ~ U(``target_base.position_range``) m, rotation vector
    components ~ U(−r, r) rad each, r = ``target_base.rotation_noise``."""
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = target_base.position_range
    xy = rng.uniform([xlo, ylo], [xhi, yhi], size=(count, 2))
    pos = np.column_stack((xy, rng.uniform(zlo, zhi, size=count)))
    noise = target_base.rotation_noise
    rot = rng.uniform(-noise, noise, size=(count, 3))
    return np.concatenate((pos, rot), axis=1)


def grasp_trials(
    references: Sequence, poses_per_reference: int, target_base, seed: int = 0, max_per_object: int | None = None
) -> list[dict]:
    """Every grasp reference × ``poses_per_reference`` target poses (``target_base``: the grasp
    task's ranges) drawn with ``seed``; target angle 0."""
    rng = np.random.default_rng(seed)
    trials = []
    for index, ref in _capped(references, "grasp", max_per_object):
        for offset in grasp_offsets(poses_per_reference, rng, target_base):
            trials.append(
                {
                    "reference_index": index,
                    "reference": reference_label(ref, index),
                    "object": ref.object,
                    "hands": reference_hands(ref),
                    "target_angle": 0.0,
                    "target_base_offset": [float(v) for v in offset],
                }
            )
    return trials


def dynamic_trials(
    references: Sequence,
    sequence,
    seed: int = 0,
    max_per_object: int | None = None,
    object_ranges: Mapping[str, Range] | None = None,
) -> list[dict]:
    """Every grasp reference × every articulation reference of the same object.

    Each pair gets a relocation target x, y (and z) ~ U(``sequence.target_base.position_range``) m,
    yaw ~ U(−r, r) rad about the world z axis (rotation vector (0, 0, yaw)), r =
    ``sequence.target_base.yaw_range``, and ω̄ ~ U(``sequence.target_angle_range`` clipped into the
    object's range): the dynamic task's composed sequence (by default SPEC §10's: back on the
    table, yaw only).
    ``reference_index`` (the grasp) and ``articulation_reference_index`` index ``references``: the
    dynamic env's reset options.
    """
    rng = np.random.default_rng(seed)
    ranges = object_ranges or {}
    target = sequence.target_base
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = target.position_range
    grasps = _capped(references, "grasp", max_per_object)
    articulations = _capped(references, "articulate", max_per_object)
    trials = []
    for gi, g in grasps:
        for ai, a in articulations:
            if a.object != g.object:
                continue
            x, y = rng.uniform([xlo, ylo], [xhi, yhi], size=2)
            # z is drawn only when its range is open: the protocol's (back on the table, z 0) draws
            # x, y, yaw, angle per pair, and its seeded trials stay those of earlier versions.
            z = rng.uniform(zlo, zhi) if zhi > zlo else zlo
            yaw = rng.uniform(-target.yaw_range, target.yaw_range)
            # The same draw as without ranges, moved into the object's: the other targets keep their seed.
            low, high = (float(v) for v in sequence.target_angle_range)
            angle_range = (low, high)
            angle = float(rng.uniform(low, high))
            clipped = clip_range(angle_range, ranges.get(g.object))
            if clipped != angle_range:
                angle = map_draw(angle, angle_range, *clipped)
            trials.append(
                {
                    "reference_index": gi,
                    "articulation_reference_index": ai,
                    "object": g.object,
                    "reference": f"{reference_label(g, gi)}+{reference_label(a, ai)}",
                    "hands": reference_hands(g, a),
                    "target_angle": float(angle),
                    "target_base_offset": [float(x), float(y), float(z), 0.0, 0.0, float(yaw)],
                }
            )
    return trials
