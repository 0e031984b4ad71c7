"""Put a motion's states back into an env, frame by frame: joints and object poses, no physics.

A motion file (``src.eval.motion``) holds per step the hands' 51 joint positions (canonical MANO
order, in each hand's root frame), the object's base pose and its angle. The hands' root poses
are fixed for an episode and set at its reset: generated sequences store them in their metadata
(``hand_root_pose``); for other motion files they are recovered by resetting the env, without
noise, with the motion's reference, as the trial that made it did.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from mani_skill.utils.structs.pose import Pose

from src.eval.motion import Motion


def motion_segments(motion: Motion) -> list[dict]:
    """The (object, first step, steps, metadata) pieces of a motion: one for a single trial, one
    per object for a chained sequence (``metadata["segments"]`` of ``src.generate``)."""
    meta = motion.metadata
    if meta.get("segments"):
        return [{**seg, "meta": {**meta, **seg}} for seg in meta["segments"]]
    return [{"object": meta["object"], "start_step": 0, "steps": motion.num_steps, "meta": meta}]


def motion_sides(motion: Motion) -> list[str]:
    sides = [s for s in ("right", "left") if motion.active.get(s)]
    if not sides:
        raise ValueError("the motion has no active hand (active_right and active_left are both false)")
    return sides


def hand_root_poses(env, meta: dict) -> dict[str, np.ndarray]:
    """Each hand's root pose (7: x, y, z, qw, qx, qy, qz) for one segment of a motion."""
    stored = meta.get("hand_root_pose")
    if stored:
        return {s: np.asarray(stored[s], dtype=np.float64) for s in env.sides}
    names = [r.name for r in env.bank.references]
    options = {"object": meta["object"], "reconfigure": True, "noise": False}
    for key, field in (("reference_index", "reference"), ("articulation_reference_index", "articulation_reference")):
        if meta.get(field) is not None:
            if meta[field] not in names:
                raise ValueError(
                    f"motion metadata {field}={meta[field]!r} is not among the env's references "
                    f"({env.bank.files}); pass the reference dir the motion was made with "
                    "(objects.reference_dir=...)"
                )
            options[key] = torch.tensor([names.index(meta[field])])
    env.reset(seed=0, options=options)
    return {
        s: torch.cat((p.p[0], p.q[0])).cpu().numpy()
        for s in env.sides
        for p in [env.hand_agents[s].robot.get_root_pose()]
    }


def prepare_segment(env, segment: dict) -> dict[str, np.ndarray]:
    """Rebuild the scene with the segment's object (reset without noise) -> the hands' root poses."""
    roots = hand_root_poses(env, segment["meta"])
    if segment["meta"].get("hand_root_pose"):
        env.reset(seed=0, options={"object": segment["object"], "reconfigure": True, "noise": False})
    return roots


def _pose(row: np.ndarray) -> Pose:
    row = torch.as_tensor(np.asarray(row, dtype=np.float32))[None]
    return Pose.create_from_pq(row[:, :3], row[:, 3:7])


def apply_frame(env, motion: Motion, step: int, roots: dict[str, np.ndarray]) -> None:
    """Set sub-scene 0 to the motion's state at ``step``: hand roots and joints, object pose and angle."""
    for side in env.sides:
        robot = env.hand_agents[side].robot
        robot.set_root_pose(_pose(roots[side]))
        q = torch.as_tensor(np.asarray(motion.hand_qpos[side][step], dtype=np.float32))[None]
        robot.set_qpos(q[:, env.to_sapien[side]])
    env.obj.set_root_pose(_pose(motion.object_base_pose[step]))
    env.obj.set_qpos(torch.tensor([[float(motion.object_angle[step])]]))


def keyframe_steps(num_steps: int, count: int) -> list[int]:
    """``count`` steps spread evenly from the first to the last (fewer if the motion is shorter)."""
    return sorted(set(np.linspace(0, num_steps - 1, max(1, count)).round().astype(int).tolist()))


def segment_of(segments: Sequence[dict], step: int) -> int:
    """Index of the segment holding ``step``."""
    for i, seg in enumerate(segments):
        if seg["start_step"] <= step < seg["start_step"] + seg["steps"]:
            return i
    raise IndexError(f"step {step} is past the motion's {segments[-1]['start_step'] + segments[-1]['steps']} steps")
