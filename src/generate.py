"""Generate composed sequences and their pictures: ``python -m src.generate [checkpoint=<run>] generate.objects=[box,laptop]``.

Runs the dynamic task's composed sequence (grasp -> lift -> relocate -> release -> transit ->
articulate, ``src.envs.dynamic``) once per object in ``generate.objects``, one after another
(the paper's Fig. 8 chains objects this way), with the policies of a training run or, without a
checkpoint, zero residuals on the references (PD+IK). Writes into the Hydra run dir one motion
file per object (``<i>_<object>.npz``, the evaluation's format: ``python -m src.evaluate
score=<dir>`` scores them), the whole chain as one (``chain.npz``, with its segments in the
metadata), and ``sequence.json``: per object the steps spent in each stage and the final PE, AE, AAE;
then the chain's pictures: ``chain_keyframes.png`` (matplotlib, no Vulkan needed) and, where a
Vulkan device exists, ``chain.mp4`` (SAPIEN's renderer). ``motion=<file>`` draws the pictures of a
saved motion file instead (``src.viz``), replaying its states: nothing is simulated.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict
from tensordict import TensorDict

from src.cli import hydra_app
from src.envs.factory import configure_torch, make_env
from src.eval.evaluation import protocol_config
from src.eval.motion import SIDES, Motion, load_motion, save_motion
from src.eval.policy import make_policy
from src.eval.sources import with_run_config
from src.fileio import atomic_write_text
from src.viz.export import export_motion


def sequence_options(env, name: str, cfg: DictConfig) -> dict:
    """Reset options of one object's sequence: the object the scene is rebuilt with and its
    references. The target base pose and angle are the dynamic task's own draw (``task.sequence``),
    seeded by the reset."""
    g = cfg.generate
    grasps, arts = env.bank.indices("grasp", name), env.bank.indices("articulate", name)
    if not grasps or not arts:
        raise ValueError(
            f"generate.objects: {name!r} needs grasp and articulation references; "
            f"found {len(grasps)} grasp and {len(arts)} articulation in {env.bank.files}"
        )
    return {
        "object": name,
        "reconfigure": True,
        "noise": False,
        "reference_index": grasps[int(g.grasp_reference) % len(grasps)],
        "articulation_reference_index": arts[int(g.articulation_reference) % len(arts)],
    }


def run_sequence(env, policy, options: dict, seed: int) -> dict:
    """One composed sequence in sub-scene 0 -> per-step arrays, stage times and final errors."""
    obs, info = env.reset(seed=seed, options=options)
    target_angle = float(env.final_target_angle[0])  # the articulation's; info's is the grasp stage's (0)
    steps = {"base": [], "angle": [], "stage": [], **{f"q_{s}": [] for s in env.sides}}

    def record(info):
        steps["base"].append(torch.cat((info["base_pos"][0], info["base_quat"][0])).cpu().numpy())
        steps["angle"].append(float(info["angle"][0]))
        steps["stage"].append(int(info["stage"][0]))
        for s in env.sides:
            steps[f"q_{s}"].append(info["hand_qpos"][s][0].cpu().numpy())

    record(info)
    first = {k: info[k][0].cpu().tolist() for k in ("base_pos", "base_quat", "target_base_pos", "target_base_quat")}
    # The hands' root poses hold for the whole sequence (set at reset); a replay needs them (src.viz.replay).
    first["hand_root_pose"] = {
        s: torch.cat((p.p[0], p.q[0])).cpu().tolist()
        for s in env.sides
        for p in [env.hand_agents[s].robot.get_root_pose()]
    }
    for _ in range(env.sequence_length):
        actions = {
            s: policy(s, TensorDict({"policy": obs["extra"][s].float()}, batch_size=[env.num_envs])) for s in env.sides
        }
        obs, _, _, _, info = env.step(actions)
        record(info)
    # An info reports the stage of the *next* action (stages advance after a step), so the stage
    # each action ran in is the one recorded before it.
    stages = np.asarray(steps["stage"][:-1])
    return dict(
        steps=steps,
        first=first,
        stage_steps={st.name: int((stages == i).sum()) for i, st in enumerate(env.stages)},
        position_error=float(info["position_error"][0]),
        orientation_error=float(info["orientation_error"][0]),
        angle_error=float(info["angle_error"][0]),
        success=bool(info["success"][0]),
        target_angle=target_angle,
    )


def to_motion(result: dict, sides, dt: float, metadata: dict, t0: float = 0.0) -> Motion:
    s = result["steps"]
    n = len(s["angle"])
    return Motion(
        hand_qpos={side: np.stack(s[f"q_{side}"]) if side in sides else np.zeros((n, 51)) for side in SIDES},
        active={side: side in sides for side in SIDES},
        object_base_pose=np.stack(s["base"]),
        object_angle=np.asarray(s["angle"]),
        time=t0 + dt * np.arange(n),
        metadata=metadata,
    )


def generate(cfg: DictConfig, out_dir: Path) -> dict:
    names = [str(n) for n in cfg.generate.objects]
    hands = list(cfg.task.hands)
    env = make_env(cfg, hands, fix_base=False, objects=tuple(dict.fromkeys(names)), num_envs=1)
    checkpoint = Path(str(cfg.checkpoint)) if cfg.get("checkpoint") else None
    if checkpoint is not None:
        from src.rl.checkpoints import resolve_checkpoint

        checkpoint = resolve_checkpoint(checkpoint)
    policy = make_policy(cfg, checkpoint, env)
    dt = float(env.control_timestep)
    segments, motions, t_start = [], [], 0.0
    print(
        f"[generate] {len(names)} object(s) {names}, hands {hands}, "
        f"{'policies from ' + str(checkpoint) if checkpoint else 'zero residuals (PD+IK)'}: "
        f"{env.sequence_length} steps each",
        flush=True,
    )
    for i, name in enumerate(names):
        t0 = time.time()
        options = sequence_options(env, name, cfg)
        result = run_sequence(env, policy, options, seed=int(cfg.generate.seed) + i)
        ref = env.bank.references
        meta = {
            "protocol": "dynamic",
            "object": name,
            "method": str(cfg.method.name),
            "reference": ref[options["reference_index"]].name,
            "articulation_reference": ref[options["articulation_reference_index"]].name,
            "initial_base_pose": result["first"]["base_pos"] + result["first"]["base_quat"],
            "target_base_pose": result["first"]["target_base_pos"] + result["first"]["target_base_quat"],
            "target_angle": result["target_angle"],
            "hand_root_pose": result["first"]["hand_root_pose"],
        }
        motion = to_motion(result, env.sides, dt, meta, t_start)
        save_motion(out_dir / f"{i}_{name}.npz", motion)
        motions.append(motion)
        segment = {
            "object": name,
            "start_step": sum(m.num_steps for m in motions[:-1]),
            "steps": motion.num_steps,
            "stage_steps": result["stage_steps"],
            "pe": result["position_error"],
            "ae": result["orientation_error"],
            "aae": result["angle_error"],
            "suc_t": result["success"],
            "reference": meta["reference"],
            "articulation_reference": meta["articulation_reference"],
            "hand_root_pose": meta["hand_root_pose"],
            "target_base_pose": meta["target_base_pose"],
            "target_angle": meta["target_angle"],
        }
        segments.append(segment)
        t_start = float(motion.time[-1]) + dt
        print(
            f"[generate] ({i + 1}/{len(names)}) {name}: PE {segment['pe']:.3f} m  AE {segment['ae']:.3f} rad  "
            f"AAE {segment['aae']:.3f} rad  Suc.T {int(segment['suc_t'])}  stages {segment['stage_steps']}  "
            f"({time.time() - t0:.0f} s)",
            flush=True,
        )
    env.close()
    chain = Motion(
        hand_qpos={s: np.concatenate([m.hand_qpos[s] for m in motions]) for s in SIDES},
        active={s: s in hands for s in SIDES},
        object_base_pose=np.concatenate([m.object_base_pose for m in motions]),
        object_angle=np.concatenate([m.object_angle for m in motions]),
        time=np.concatenate([m.time for m in motions]),
        metadata={
            **motions[-1].metadata,
            "segments": segments,
            # the base pose and angle rows are those of each segment's own object
            "chain": names,
        },
    )
    save_motion(out_dir / "chain.npz", chain)
    summary = {
        "objects": names,
        "hands": hands,
        "checkpoint": str(checkpoint) if checkpoint else None,
        "method": str(cfg.method.name),
        "segments": segments,
        "pictures": pictures(cfg, chain, out_dir, "chain", title=" -> ".join(names)),
        "viewer": str(export_motion(cfg, chain, out_dir / "chain.glb", "chain.npz")),
    }  # python -m src.viz.serve
    atomic_write_text(out_dir / "sequence.json", json.dumps(summary, indent=2))
    print(f"[generate] wrote {len(names)} motion files, chain.npz, chain.glb and sequence.json -> {out_dir}")
    return summary


def video_mode(value) -> str:
    """``generate.video``: "auto" (where a Vulkan device exists), "true" (required) or "false"."""
    mode = str(value).lower()
    if mode not in ("auto", "true", "false"):
        raise ValueError(f"generate.video={value}: choose auto (a video where Vulkan exists), true or false")
    return mode


def pictures(cfg: DictConfig, motion: Motion, out_dir: Path, stem: str, title: str = "") -> dict:
    """``<stem>_keyframes.png`` (matplotlib, always; ``generate.keyframes`` frames) and ``<stem>.mp4``
    (SAPIEN's renderer, per ``generate.video``) of a motion, in ``out_dir``."""
    from src.viz.motion_figures import motion_keyframes
    from src.viz.video import render_available, render_motion

    g, out = cfg.generate, {}
    if int(g.keyframes) > 0:
        out["keyframes"] = str(
            motion_keyframes(cfg, motion, out_dir / f"{stem}_keyframes.png", int(g.keyframes), title)
        )
        print(f"[generate] keyframes -> {out['keyframes']}", flush=True)
    mode = video_mode(g.video)
    if mode == "false":
        return out
    available, why = render_available() if mode == "auto" else (True, "")
    if not available:
        print(f"[generate] no video (generate.video=auto): {why}", flush=True)
        return out
    t0 = time.time()
    video = render_motion(cfg, motion, out_dir / f"{stem}.mp4", fps=float(g.fps))
    out["video"] = video["path"]
    print(
        f"[generate] video {video['frames']} frames {video['size']} -> {video['path']} ({time.time() - t0:.0f} s)",
        flush=True,
    )
    return out


def pictures_of_file(cfg: DictConfig, out_dir: Path) -> dict:
    """``motion=<file>``: the pictures of a saved motion, nothing simulated."""
    path = Path(str(cfg.motion)).expanduser()
    if not path.is_file():
        raise FileNotFoundError(
            f"motion={cfg.motion}: no such file; pass a motion file (.npz) written by "
            "src.generate or by src.evaluate eval.save_motions=true"
        )
    motion = load_motion(path)
    return {
        "motion": str(path),
        "pictures": pictures(cfg, motion, out_dir, path.stem, title=path.stem),
        "viewer": str(export_motion(cfg, motion, out_dir / f"{path.stem}.glb", path.name)),
    }


def generation_config(cfg: DictConfig) -> DictConfig:
    """The run's config for hands, method and agent when a checkpoint is given; the dynamic task's
    composed sequence in every case (the command line's ``task.*`` keys kept)."""
    overrides = list(HydraConfig.get().overrides.task) if HydraConfig.initialized() else []
    if cfg.get("checkpoint"):
        cfg = with_run_config(cfg, Path(str(cfg.checkpoint)), overrides)
    cfg = protocol_config(cfg, "dynamic", overrides)
    with open_dict(cfg):
        cfg.task.sequence.compose = True
    return cfg


@hydra_app("generate", "generate")
def main(cfg: DictConfig) -> dict:
    video_mode(cfg.generate.video)  # a bad value fails before anything runs
    cfg = generation_config(cfg)
    configure_torch(cfg)
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    if cfg.get("motion"):
        return pictures_of_file(cfg, out_dir)
    return generate(cfg, out_dir)


if __name__ == "__main__":
    main()
