"""Seeing the envs: rgb_array frames, RecordEpisode videos, the viewer, and the message without a device.

Tests marked ``render`` need a Vulkan device (a GPU, or Mesa >= 24.3's CPU lavapipe, which
``.ci/vulkan.sh`` installs) and skip with the reason where there is none.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import src.envs  # noqa: F401  (registers the env ids)
from src.envs.cameras import RENDER_SIZE, SENSOR_SIZE, RenderUnavailableError, render_backend_for

REPO = Path(__file__).resolve().parents[1]
ENV_ID = "ArtiGrasp-Articulate-v1"


def _make(**kw):
    try:
        return gym.make(ENV_ID, objects=("box",), **kw)
    except RenderUnavailableError as e:
        pytest.skip(f"no Vulkan rendering device: {e}")


def _run(code: str, env: dict | None = None, prefix: tuple = ()) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*prefix, sys.executable, "-c", textwrap.dedent(code)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, **(env or {})},
    )


def test_render_backend_follows_the_render_mode():
    assert render_backend_for(None, "physx_cpu") == "none"  # training: no Vulkan needed
    assert render_backend_for("rgb_array", "gpu") == "gpu"
    want = "gpu" if torch.cuda.is_available() else "cpu"
    assert render_backend_for("rgb_array", "physx_cpu") == want


def test_without_a_device_the_error_says_what_to_install():
    # An ICD list naming no driver hides every Vulkan device from this process, as on a bare machine.
    hidden = {"VK_ICD_FILENAMES": "/nonexistent/icd.json", "VK_DRIVER_FILES": "/nonexistent/icd.json"}
    out = _run(
        """
        import gymnasium as gym, src.envs
        from src.envs.cameras import RenderUnavailableError
        gym.make("ArtiGrasp-Articulate-v1").close()  # no render mode: no device needed
        try:
            gym.make("ArtiGrasp-Articulate-v1", render_mode="rgb_array")
        except RenderUnavailableError as e:
            print("ERROR:", e)
        """,
        hidden,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("ERROR:"))
    assert "render_mode='rgb_array' needs a Vulkan rendering device" in line
    assert "apt-get install -t bookworm-backports mesa-vulkan-drivers libvulkan1" in line


@pytest.fixture(scope="module")
def rgb_env():
    env = _make(render_mode="rgb_array")
    env.reset(seed=0)
    yield env
    env.close()


@pytest.mark.render
def test_rgb_array_frame_shows_the_scene(rgb_env):
    frame = rgb_env.render()
    assert tuple(frame.shape) == (1, RENDER_SIZE, RENDER_SIZE, 3) and frame.dtype == torch.uint8
    img = frame[0].cpu().numpy().astype(np.int32)
    assert img.std() > 10, "a uniform frame: nothing in view"
    # The hand is skin-coloured (red > green > blue), the lid blue-grey (blue > red): both in view.
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    assert ((r > g + 15) & (g > b) & (r > 120)).sum() > 200, "no skin-coloured hand pixels"
    assert ((b > r + 15) & (b > 90)).sum() > 2000, "no lid pixels"
    # The frame follows the simulation: the wrist moved about 2 cm changes the picture.
    before = img
    action = torch.zeros(1, 51)
    action[0, 1] = 1.0  # +y wrist residual: 1 mm per step at the default action scale
    for _ in range(20):
        rgb_env.step(action)
    after = rgb_env.render()[0].cpu().numpy().astype(np.int32)
    assert np.abs(after - before).sum(-1).astype(bool).sum() > 100


@pytest.mark.render
def test_sensor_camera(rgb_env):
    images = rgb_env.unwrapped.get_sensor_images()
    rgb = images["base_camera"]["rgb"]
    assert tuple(rgb.shape) == (1, SENSOR_SIZE, SENSOR_SIZE, 3) and rgb.float().std() > 5


@pytest.mark.render
def test_record_episode_writes_a_video(tmp_path):
    import imageio.v3 as iio
    from mani_skill.utils.wrappers.record import RecordEpisode

    env = RecordEpisode(
        _make(render_mode="rgb_array", hands=("right", "left")),
        str(tmp_path),
        save_trajectory=False,
        save_video=True,
        video_fps=10,
    )
    env.reset(seed=0)
    for _ in range(4):
        env.step(env.action_space.sample())
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1
    frames = iio.imread(videos[0], plugin="pyav") if _has_pyav() else _ffmpeg_frames(videos[0])
    assert len(frames) == 5 and frames[0].shape == (RENDER_SIZE, RENDER_SIZE, 3)  # reset + 4 steps


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def _ffmpeg_frames(path: Path) -> list:
    import imageio.v2 as imageio

    with imageio.get_reader(path, "ffmpeg") as reader:
        return [f for f in reader]


@pytest.mark.render
def test_viewer_opens_where_a_display_exists():
    if shutil.which("xvfb-run") is None:
        pytest.skip("no display to test the viewer on: xvfb-run is not installed (apt-get install xvfb)")
    code = """
        import gymnasium as gym, torch, src.envs
        from src.envs.cameras import RenderUnavailableError
        try:
            env = gym.make("ArtiGrasp-Articulate-v1", render_mode="human", objects=("box",))
        except RenderUnavailableError as e:
            print("SKIP:", e); raise SystemExit
        env.reset(seed=0)
        env.step(torch.zeros(1, 51))
        viewer = env.render()
        print("VIEWER", type(viewer).__name__, viewer.window.get_picture("Color").shape)
        env.close()
        """
    out = _run(code, prefix=("xvfb-run", "-a", "-s", "-screen 0 1280x1024x24"))
    if "SKIP:" in out.stdout:
        pytest.skip(out.stdout.split("SKIP:", 1)[1].strip())
    assert "VIEWER Viewer (960, 1280, 4)" in out.stdout, out.stderr[-2000:]
    # And without a display, one line says why and what to do instead.
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            textwrap.dedent("""
        import gymnasium as gym, src.envs
        from src.envs.cameras import RenderUnavailableError
        try:
            gym.make("ArtiGrasp-Articulate-v1", render_mode="human")
        except RenderUnavailableError as e:
            print("ERROR:", e)
        """),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert "ERROR: render_mode='human' opens the SAPIEN viewer, which needs a display" in out.stdout, out.stderr[-2000:]
