"""Pictures: geometry of the collision shapes, replaying a motion into an env, keyframes, curves, video."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image

from src.cli import compose
from src.envs.factory import make_env
from src.eval.motion import Motion
from src.viz.curves import plot_curves
from src.viz.geometry import box_triangles, capsule_triangles, scene_meshes
from src.viz.keyframes import view_angles
from src.viz.motion_figures import motion_keyframes, replay_env
from src.viz.replay import apply_frame, keyframe_steps, motion_segments, prepare_segment


def test_capsule_and_box_triangles_bound_their_shapes():
    capsule = capsule_triangles(radius=0.01, half_length=0.02).reshape(-1, 3)
    assert np.isclose(capsule[:, 0].max(), 0.03) and np.isclose(capsule[:, 0].min(), -0.03)  # along x, as PhysX
    assert np.hypot(capsule[:, 1], capsule[:, 2]).max() <= 0.01 + 1e-9
    box = box_triangles(np.array([0.1, 0.2, 0.3]))
    assert box.shape == (12, 3, 3) and np.allclose(np.abs(box).max(axis=(0, 1)), [0.1, 0.2, 0.3])


def test_the_keyframe_view_is_the_render_cameras():
    elev, azim = view_angles(eye=(1.0, 0.0, 1.0), target=(0.0, 0.0, 0.0))
    assert np.isclose(elev, 45.0) and np.isclose(azim, 0.0)


def simulate(steps: int = 12):
    """A short PD+IK articulation episode on the box: its motion and the hand's link positions per step."""
    cfg = compose("config", ["task.hands=[right]", "objects.names=[box]", "method=pd_ik"])
    env = make_env(cfg, ["right"], fix_base=False, num_envs=1, residual_base="reference")
    _, info = env.reset(seed=0, options={"noise": False, "reference_index": torch.tensor([0])})
    reference = env.bank.references[0]
    rows = {"q": [], "base": [], "angle": [], "links": []}

    def record(info):
        rows["q"].append(info["hand_qpos"]["right"][0].numpy())
        rows["base"].append(torch.cat((info["base_pos"][0], info["base_quat"][0])).numpy())
        rows["angle"].append(float(info["angle"][0]))
        rows["links"].append(np.concatenate([m.triangles.reshape(-1, 3) for m in scene_meshes(env, table=False)]))

    record(info)
    for _ in range(steps):
        _, _, _, _, info = env.step({"right": torch.zeros(1, 51)})
        record(info)
    env.close()
    n = len(rows["angle"])
    motion = Motion(
        hand_qpos={"right": np.stack(rows["q"]), "left": np.zeros((n, 51))},
        active={"right": True, "left": False},
        object_base_pose=np.stack(rows["base"]),
        object_angle=np.array(rows["angle"]),
        time=0.01 * np.arange(n),
        metadata={
            "protocol": "articulate",
            "object": "box",
            "reference": reference.name,
            "initial_base_pose": rows["base"][0].tolist(),
            "target_base_pose": rows["base"][0].tolist(),
            "target_angle": 1.0,
        },
    )
    return cfg, motion, rows["links"]


def test_replaying_a_motion_puts_every_link_where_the_simulation_had_it():
    cfg, motion, simulated = simulate()
    env = replay_env(cfg, motion)  # no stored root poses: recovered by a noise-free reset with the reference
    roots = prepare_segment(env, motion_segments(motion)[0])
    for step in (0, motion.num_steps // 2, motion.num_steps - 1):
        apply_frame(env, motion, step, roots)
        replayed = np.concatenate([m.triangles.reshape(-1, 3) for m in scene_meshes(env, table=False)])
        assert replayed.shape == simulated[step].shape
        assert np.abs(replayed - simulated[step]).max() < 2e-3, f"step {step}"
    env.close()


def test_keyframes_draw_the_motion_side_by_side(tmp_path):
    cfg, motion, _ = simulate(steps=6)
    path = motion_keyframes(cfg, motion, tmp_path / "kf.png", count=3, title="box")
    image = np.asarray(Image.open(path).convert("RGB")).astype(float)
    assert image.shape[1] > 2.5 * image.shape[0]  # three panels in a row
    assert image.std() > 5  # not blank
    assert keyframe_steps(7, 3) == [0, 3, 6] and keyframe_steps(2, 5) == [0, 1]


def test_curves_come_from_the_progress_csvs_with_gaps(tmp_path):
    header = "iteration,right/reward,right/reward/pose_error,right/episode/success,right/episode/max_opening,right/episode/angle_error"
    (tmp_path / "progress_phase1.csv").write_text(
        header + "\n1,-1.0,-0.5,,,\n2,-0.8,-0.4,0.0,0.1,0.9\n3,-0.6,-0.3,,,\n"
    )
    (tmp_path / "progress_phase2.csv").write_text(header + "\n1,-0.5,-0.2,1.0,0.6,0.4\n")
    out = plot_curves(tmp_path, tmp_path / "curves.png")
    assert np.asarray(Image.open(out).convert("L")).std() > 5
    with pytest.raises(FileNotFoundError, match="progress_<phase>.csv"):
        plot_curves(tmp_path / "nothing", tmp_path / "x.png")


@pytest.mark.render
def test_a_video_replays_the_motion_through_sapien(tmp_path):
    from src.viz.video import frame_steps, render_available, render_motion

    available, why = render_available()
    if not available:
        pytest.skip(f"no Vulkan rendering device: {why}")
    cfg, motion, _ = simulate(steps=8)
    video = render_motion(cfg, motion, tmp_path / "trial.mp4", fps=50)
    assert video["frames"] == len(frame_steps(motion, 50)) == 5 and video["size"] == [512, 512]
    import imageio.v2 as imageio

    frames = [frame for frame in imageio.get_reader(tmp_path / "trial.mp4")]  # list() asks for an infinite length
    assert len(frames) == 5 and frames[0].std() > 5
