"""The documentation's figures, made from the code they show: ``python -m src.viz.figures``.

Writes small PNGs into ``docs/img/`` (``--out``): the hand, the objects, references reached by
the PD+IK baseline, one hand's feature vector over an episode, the reward terms of that episode,
training curves of a short phase-1 -> phase-2 run, and the dynamic task's composed sequence. Every
figure comes from a simulation run here (CPU, no Vulkan): about two minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from mani_skill.utils.structs.pose import Pose
from PIL import Image

from src.cli import compose
from src.envs.factory import make_env
from src.eval.motion import load_motion
from src.viz.commands import box_sequence, pd_ik_motion, run_command
from src.viz.curves import plot_curves
from src.viz.geometry import scene_meshes
from src.viz.keyframes import draw_meshes, keyframe_figure
from src.viz.motion_figures import motion_keyframes

REPO = Path(__file__).resolve().parents[2]
FIGURES = ("home", "hand", "objects", "references", "features", "rewards", "curriculum", "tasks")
#: (start, size, label) of the feature blocks, src/mdp/features.py's layout (articulation features on)
FEATURE_BLOCKS = (
    (0, 45, "q"),
    (45, 45, "q̇"),
    (90, 16, "contacts"),
    (106, 6, "wrist vel."),
    (112, 9, "part"),
    (121, 9, "I_art"),
    (130, 2, "ω, ω̇"),
    (132, 48, "pose error"),
    (180, 63, "keypoint error"),
    (243, 32, "target contacts"),
    (275, 1, "ω̄−ω"),
)


def small_png(path: Path, colours: int = 96) -> Path:
    """Re-save a PNG with an adaptive palette: a fraction of the size, fine for flat-shaded plots."""
    image = Image.open(path).convert("RGB").quantize(colours, method=Image.Quantize.MEDIANCUT)
    tmp = path.with_name(path.name + ".tmp.png")
    image.save(tmp, optimize=True)
    tmp.replace(path)
    return path


def save(fig, path: Path, dpi: int = 80) -> Path:
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    tmp.replace(path)
    return small_png(path)


def hand_figure(out: Path) -> Path:
    """Both open hands, flat and with the fingers of a grasp reference, side by side."""
    cfg = compose("config", ["task=grasp", "task.hands=[right,left]", "objects.names=[box]"])
    env = make_env(cfg, ["right", "left"], fix_base=True, num_envs=1)  # the grasp references: the most flexed
    env.reset(seed=0)
    # each hand's fingers as in the most flexed reference that uses it
    fingers = {
        side: max(
            (r.hands[side].finger_q for r in env.bank.references if side in r.active_sides),
            key=lambda q: float(np.abs(q).sum()),
        )
        for side in ("right", "left")
    }
    panels = []
    for curl in (0.0, 1.0):
        for side, z in (("right", 0.31), ("left", 0.19)):  # one above the other, palms facing the viewer
            robot = env.hand_agents[side].robot
            robot.set_root_pose(Pose.create_from_pq(torch.tensor([[0.05, 0.0, z]]), torch.tensor([[1.0, 0, 0, 0]])))
            q = torch.zeros(1, 51)
            q[:, 6:] = curl * torch.tensor(fingers[side], dtype=torch.float32)[None]
            robot.set_qpos(q[:, env.to_sapien[side]])
        env.obj.set_root_pose(Pose.create_from_pq(torch.tensor([[0.0, 0.0, -2.0]]), torch.tensor([[1.0, 0, 0, 0]])))
        panels.append([m for m in scene_meshes(env, table=False) if m.kind == "hand"])
    env.close()
    fig = plt.figure(figsize=(6.4, 3.0), dpi=80)
    for i, (meshes, label) in enumerate(zip(panels, ("q = 0 (flat)", "fingers of a grasp reference"))):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        draw_meshes(ax, meshes, centre=(0.05, 0.0, 0.25), half=0.12)
        ax.view_init(elev=8, azim=-90)
        ax.set_title(label, fontsize=9)
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.92, wspace=0)
    return save(fig, out / "hand.png")


def objects_figure(out: Path) -> Path:
    """The eight procedural objects, each with its part opened 0.8 rad (collision hulls)."""
    cfg = compose("config", ["task.hands=[right]"])
    names = list(cfg.objects.names)
    env = make_env(cfg, ["right"], fix_base=True, objects=tuple(names), num_envs=1)
    fig = plt.figure(figsize=(8.0, 4.4), dpi=80)
    for i, name in enumerate(names):
        env.reset(seed=0, options={"object": name, "reconfigure": True, "noise": False})
        low, high = env.assets[name].limits
        env.obj.set_qpos(torch.tensor([[float(np.clip(0.8, low, high))]]))
        robot = env.hand_agents["right"].robot
        robot.set_root_pose(Pose.create_from_pq(torch.tensor([[0.0, -3.0, 0.0]]), torch.tensor([[1.0, 0, 0, 0]])))
        ax = fig.add_subplot(2, (len(names) + 1) // 2, i + 1, projection="3d")
        draw_meshes(ax, [m for m in scene_meshes(env) if m.kind != "hand"], half=0.22)
        ax.set_title(name, fontsize=9, pad=0)
    env.close()
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.95, wspace=0, hspace=0.05)
    return save(fig, out / "objects.png")


def episode_trace(steps: int = 150):
    """One PD+IK articulation episode on the box (right hand): per step the hand's feature
    vector (T, 276) and its reward terms {term: (T,)}."""
    cfg = compose("config", ["task.hands=[right]", "objects.names=[box]", "method=pd_ik"])
    env = make_env(cfg, ["right"], fix_base=True, num_envs=1, residual_base="reference")
    obs, _ = env.reset(seed=0, options={"noise": False, "target_angle": torch.tensor([1.0])})
    features, terms = [], {}
    for _ in range(steps):
        obs, _, _, _, info = env.step({"right": torch.zeros(1, 51)})
        features.append(obs["extra"]["right"][0].cpu().numpy())
        for k, v in info["reward_terms"]["right"].items():
            terms.setdefault(k, []).append(float(torch.as_tensor(v).reshape(-1)[0]))
    env.close()
    return np.array(features), {k: np.array(v) for k, v in terms.items()}, float(env.control_timestep)


def features_figure(features: np.ndarray, dt: float, out: Path) -> Path:
    """The 276 features over an episode, each row scaled to its own range, blocks labelled."""
    span = features.max(0) - features.min(0)
    scaled = (features - features.min(0)) / np.where(span > 1e-9, span, 1.0)
    fig, ax = plt.subplots(figsize=(8.0, 3.2), dpi=80)
    ax.imshow(
        scaled.T,
        aspect="auto",
        cmap="viridis",
        extent=(0, len(features) * dt, features.shape[1], 0),
        interpolation="nearest",
    )
    for start, size, label in FEATURE_BLOCKS:
        ax.axhline(start, color="w", lw=0.6)
        ax.text(len(features) * dt * 1.01, start + size / 2, label, fontsize=7, va="center")
    ax.set_xlabel("time in the episode (s)", fontsize=9)
    ax.set_ylabel("feature index", fontsize=9)
    ax.set_title("one hand's features (PD+IK opening the box lid; each row scaled to its range)", fontsize=9)
    fig.subplots_adjust(left=0.08, right=0.84, bottom=0.15, top=0.9)
    return save(fig, out / "features.png")


def rewards_figure(terms: dict, dt: float, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7.0, 3.0), dpi=80)
    t = np.arange(len(next(iter(terms.values())))) * dt
    for k, v in terms.items():
        ax.plot(t, v, lw=1.2, label=k)
    ax.set_xlabel("time in the episode (s)", fontsize=9)
    ax.set_ylabel("weighted reward term", fontsize=9)
    ax.set_title("reward terms per step (PD+IK opening the box lid)", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save(fig, out / "rewards.png")


def curriculum_figure(work: Path, out: Path, iterations: int = 30) -> Path:
    """Training curves of a short phase 1 -> phase 2 run (the CPU-scale preset)."""
    run = work / "curriculum_run"
    run_command(
        "src.train",
        "experiment=quickstart",
        "curriculum=full",
        f"train.iterations={iterations}",
        "train.save_interval=1000",
        "eval.after_train=false",
        "train.export=false",
        "logger=none",
        f"hydra.run.dir={run}",
    )
    path = plot_curves(run, out / "curriculum.png")
    return small_png(path)


def tasks_figure(work: Path, out: Path) -> Path:
    """The dynamic task's composed sequence on the box (PD+IK), one frame per stage."""
    motion = load_motion(box_sequence(work) / "chain.npz")
    cfg = compose("generate", ["task.hands=[right]"])
    return small_png(motion_keyframes(cfg, motion, out / "tasks.png", count=6))


def make_all(out: Path, which: Sequence[str] | None = None) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    made = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        want = set(which if which is not None else FIGURES)
        cfg = compose("generate", ["task.hands=[right]"])
        if "home" in want or "references" in want:
            art = load_motion(pd_ik_motion("articulate", work))
            if "home" in want:
                made.append(small_png(motion_keyframes(cfg, art, out / "home.png", count=4)))
            if "references" in want:
                grasp = load_motion(pd_ik_motion("grasp", work, ["eval.synthesis_steps=100"]))
                frames = []
                for motion, step in ((art, art.num_steps // 3), (grasp, 299)):
                    from src.viz.motion_figures import replay_env
                    from src.viz.replay import apply_frame, motion_segments, prepare_segment

                    env = replay_env(cfg, motion)
                    roots = prepare_segment(env, motion_segments(motion)[0])
                    apply_frame(env, motion, min(step, motion.num_steps - 1), roots)
                    frames.append(scene_meshes(env))
                    env.close()
                made.append(
                    small_png(
                        keyframe_figure(
                            frames, ["articulation reference (lid)", "grasp reference (base)"], out / "references.png"
                        )
                    )
                )
        if "hand" in want:
            made.append(hand_figure(out))
        if "objects" in want:
            made.append(objects_figure(out))
        if "features" in want or "rewards" in want:
            features, terms, dt = episode_trace()
            if "features" in want:
                made.append(features_figure(features, dt, out))
            if "rewards" in want:
                made.append(rewards_figure(terms, dt, out))
        if "curriculum" in want:
            made.append(curriculum_figure(work, out))
        if "tasks" in want:
            made.append(tasks_figure(work, out))
    return made


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m src.viz.figures", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(REPO / "docs" / "img"), help="folder for the PNGs (default docs/img)")
    parser.add_argument(
        "--only",
        nargs="*",
        default=None,
        help="some of: home hand objects references features rewards curriculum tasks",
    )
    args = parser.parse_args(argv)
    for path in make_all(Path(args.out), args.only):
        print(f"[figures] {path} ({path.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
