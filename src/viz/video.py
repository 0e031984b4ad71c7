"""Videos of a motion through SAPIEN's renderer (needs a Vulkan device; CPU lavapipe works).

Each frame replays the motion's state into a ``render_mode="rgb_array"`` env (``src.viz.replay``)
and renders the env's human-render camera (``src.envs.cameras``). Where SAPIEN finds no Vulkan
device, building the env raises :class:`src.envs.cameras.RenderUnavailableError`, whose message says
what to install; :func:`render_available` asks once without raising.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from src.eval.motion import Motion
from src.viz.motion_figures import replay_env
from src.viz.replay import apply_frame, motion_segments, prepare_segment, segment_of


def frame_steps(motion: Motion, fps: float) -> list[int]:
    """Motion steps shown at ``fps`` frames per second of motion time (the last step included)."""
    t = np.asarray(motion.time) - motion.time[0]
    wanted = np.arange(0.0, float(t[-1]) + 1e-9, 1.0 / fps)
    steps = np.searchsorted(t, wanted, side="left").clip(0, motion.num_steps - 1)
    return sorted(set(steps.tolist()) | {motion.num_steps - 1})


def to_uint8(image) -> np.ndarray:
    """(H, W, 3) uint8 of a rendered image (a (1, H, W, C) tensor or array)."""
    array = image.cpu().numpy() if hasattr(image, "cpu") else np.asarray(image)
    array = array[0] if array.ndim == 4 else array
    if array.dtype != np.uint8:
        array = (np.clip(array, 0, 1) * 255).astype(np.uint8)
    return array[..., :3]


def render_motion(cfg: DictConfig, motion: Motion, path: str | Path, fps: float = 25.0) -> dict:
    """Write an MP4 of the motion at ``fps`` (motion time): returns frames, size and seconds."""
    import imageio.v2 as imageio

    segments = motion_segments(motion)
    steps = frame_steps(motion, fps)
    env = replay_env(cfg, motion, render_mode="rgb_array")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.mp4")
    shape = None
    try:
        with imageio.get_writer(tmp, fps=fps, codec="libx264", quality=6, macro_block_size=8) as writer:
            current, roots = None, None
            for step in steps:
                index = segment_of(segments, step)
                if index != current:
                    roots, current = prepare_segment(env, segments[index]), index
                apply_frame(env, motion, step, roots)
                frame = to_uint8(env.render())
                shape = frame.shape
                writer.append_data(frame)
    finally:
        env.close()
    tmp.replace(path)
    return {
        "path": str(path),
        "frames": len(steps),
        "size": list(shape[:2]) if shape else None,
        "seconds": len(steps) / fps,
    }


def render_available() -> tuple[bool, str]:
    """Whether SAPIEN can render here, and why not: builds a small render env once."""
    import gymnasium as gym

    import src.envs  # noqa: F401  (registers the tasks)
    from src.envs.cameras import RenderUnavailableError

    try:
        env = gym.make(
            "ArtiGrasp-Articulate-v1",
            hands=("right",),
            objects=("box",),
            num_envs=1,
            sim_backend="physx_cpu",
            render_mode="rgb_array",
        ).unwrapped
    except RenderUnavailableError as e:
        return False, str(e)
    env.close()
    return True, ""
