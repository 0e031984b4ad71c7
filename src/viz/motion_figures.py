"""Pictures of a motion file: keyframes (matplotlib, always) and a video (SAPIEN, with Vulkan).

    from src.viz.motion_figures import motion_keyframes
    motion_keyframes(cfg, motion, "keyframes.png", count=4)

Both replay the motion's joint and object states into a hand-object env (``src.viz.replay``),
built for the motion's active hands and objects; nothing is simulated.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from src.envs.cameras import TARGET_W
from src.envs.factory import make_env
from src.eval.motion import Motion
from src.viz.geometry import scene_meshes
from src.viz.keyframes import keyframe_figure
from src.viz.replay import apply_frame, keyframe_steps, motion_segments, motion_sides, prepare_segment, segment_of


def replay_env(cfg: DictConfig, motion: Motion, render_mode: str | None = None):
    """A one-sub-scene env with the motion's hands and every object it shows (free base)."""
    names = tuple(dict.fromkeys(seg["object"] for seg in motion_segments(motion)))
    return make_env(cfg, motion_sides(motion), fix_base=False, objects=names, num_envs=1, render_mode=render_mode)


def stage_label(motion: Motion, step: int, segment: dict) -> str:
    """ "t = 1.20 s", with the composed sequence's stage where the segment lists them."""
    label = f"t = {float(motion.time[step] - motion.time[0]):.2f} s"
    offset = step - int(segment["start_step"]) - 1  # step 0 is the state at reset
    for stage, count in (segment.get("stage_steps") or {}).items():
        if offset < count:
            return f"{stage}, {label}"
        offset -= count
    return label


def motion_keyframes(cfg: DictConfig, motion: Motion, path: str | Path, count: int = 4, title: str = "") -> Path:
    """``count`` frames spread over the motion, side by side, as one PNG."""
    segments = motion_segments(motion)
    env = replay_env(cfg, motion)
    try:
        frames, titles, centres, current, roots = [], [], [], None, None
        for step in keyframe_steps(motion.num_steps, count):
            index = segment_of(segments, step)
            if index != current:
                roots, current = prepare_segment(env, segments[index]), index
            apply_frame(env, motion, step, roots)
            frames.append(scene_meshes(env))
            titles.append(f"{segments[index]['object']}, {stage_label(motion, step, segments[index])}")
            centres.append(view_centre(motion, step, segments[index]["start_step"]))
    finally:
        env.close()
    return keyframe_figure(frames, titles, path, title=title, centres=centres)


def view_centre(motion: Motion, step: int, first: int) -> tuple[float, float, float]:
    """Where a panel looks: the table's middle moved with the object (relocated, lifted)."""
    base = motion.object_base_pose[step, :3] - motion.object_base_pose[first, :3]
    return tuple(float(c + d) for c, d in zip(TARGET_W, base))
