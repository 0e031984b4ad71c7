"""Cameras and rendering of the hand-object envs.

The scene is a table whose top is z = 0 with the object at the origin (its base at rest) and the
hands around it within about 0.35 m. :class:`CameraMixin` gives an env ManiSkill's default
cameras for it: a 512 x 512 human-render camera (``render_mode="rgb_array"``, ``RecordEpisode``
videos, and the SAPIEN viewer's start pose with ``render_mode="human"``) and a small sensor camera
(``render_mode="sensors"``). Users override either through ManiSkill's
``human_render_camera_configs`` / ``sensor_configs`` env kwargs, by uid.

Rendering needs a Vulkan device, training does not: :func:`render_backend_for` keeps the render
backend at "none" unless a render mode is asked for, and the mixin turns SAPIEN's low-level
failures (no Vulkan driver, no display for the viewer) into one :class:`RenderUnavailableError`
that says what to install.
"""

from __future__ import annotations

import numpy as np
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils

#: What the cameras look at: just above the middle of the table, where the objects stand.
TARGET_W = (0.05, 0.0, 0.05)
RENDER_EYE_W = (0.8, -0.3, 0.6)  # in front (+x), toward the right hand (-y), above: both hands in view
SENSOR_EYE_W = (0.45, 0.0, 0.55)  # over the table's front edge, looking down at the object
RENDER_SIZE = 512
SENSOR_SIZE = 128

#: One place for the install hint (docs and messages agree).
VULKAN_HINT = (
    "install a Vulkan driver; with no GPU, Mesa >= 24.3's CPU driver (lavapipe) works: on Debian 12 add "
    "`deb http://deb.debian.org/debian bookworm-backports main` to apt's sources, then "
    "`apt-get install -t bookworm-backports mesa-vulkan-drivers libvulkan1`"
)


class RenderUnavailableError(RuntimeError):
    """A render mode was asked for, and this machine cannot render it; the message says what to install."""


def render_camera_config(width: int = RENDER_SIZE, height: int = RENDER_SIZE) -> CameraConfig:
    """The human-render camera ("render_camera"): table, object and both hands in view."""
    pose = sapien_utils.look_at(eye=list(RENDER_EYE_W), target=list(TARGET_W))
    return CameraConfig("render_camera", pose=pose, width=width, height=height, fov=0.9, near=0.01, far=10.0)


def sensor_camera_configs(size: int = SENSOR_SIZE) -> list[CameraConfig]:
    """The sensor camera ("base_camera"): a small, wide view of the object from above the table edge."""
    pose = sapien_utils.look_at(eye=list(SENSOR_EYE_W), target=list(TARGET_W))
    return [CameraConfig("base_camera", pose=pose, width=size, height=size, fov=np.pi / 2, near=0.01, far=10.0)]


def render_backend_for(render_mode: str | None, sim_backend: str | None = None) -> str:
    """ManiSkill ``render_backend`` for a render mode: "none" without one, else the GPU where CUDA exists, else the CPU."""
    if render_mode is None:
        return "none"
    import torch

    if str(sim_backend) in ("gpu", "physx_cuda", "cuda") or torch.cuda.is_available():
        return "gpu"
    return "cpu"


def _is_render_failure(exc: BaseException) -> bool:
    text = str(exc).lower()
    return any(k in text for k in ("vk::", "vulkan", "rendering device", "create window", "display", "render"))


def render_failure_message(exc: BaseException, render_mode: str | None) -> str:
    """One line naming what failed and the fix."""
    text = " ".join(str(exc).split())
    if "window" in text.lower() or "display" in text.lower():
        return (
            f"render_mode={render_mode!r} opens the SAPIEN viewer, which needs a display ({text}); run it on a "
            "desktop or under `xvfb-run -a`, or record videos headless with render_mode='rgb_array' and "
            "ManiSkill's RecordEpisode"
        )
    return (
        f"render_mode={render_mode!r} needs a Vulkan rendering device, and SAPIEN found none ({text}); "
        f"{VULKAN_HINT}; or leave render_mode unset (training and evaluation need no rendering)"
    )


class CameraMixin:
    """ManiSkill ``BaseEnv`` mixin: default cameras for the table scene and clear render errors.

    Put it before ``BaseEnv`` in the bases (``class Env(CameraMixin, BaseEnv)``).
    """

    @property
    def _default_sensor_configs(self):
        return sensor_camera_configs()

    @property
    def _default_human_render_camera_configs(self):
        return render_camera_config()

    @property
    def _default_viewer_camera_configs(self):
        # ManiSkill starts the viewer at the "render_camera" pose; this sets its window and lens.
        pose = sapien_utils.look_at(eye=list(RENDER_EYE_W), target=list(TARGET_W))
        return CameraConfig("viewer", pose=pose, width=1280, height=960, fov=0.9, near=0.01, far=100.0)

    def _reconfigure(self, options=None):
        # SAPIEN creates the render system, lights, cameras and the viewer here; without Vulkan or a
        # display it fails deep inside with a C++ message that names neither cause nor fix.
        try:
            return super()._reconfigure({} if options is None else options)
        except RuntimeError as e:
            if getattr(self, "_render_device", None) is None or not _is_render_failure(e):
                raise
            raise RenderUnavailableError(render_failure_message(e, getattr(self, "render_mode", None))) from None
