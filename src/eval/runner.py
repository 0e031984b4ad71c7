"""Running trials batched over an env's K sub-scenes and recording each as a :class:`Motion`.

Works against the task-env contract (docs/evaluation.md): ``reset(options=...)`` takes
``reference_index`` (and ``articulation_reference_index`` for dynamic trials), ``target_angle``,
``target_base_offset`` and ``noise=False`` as (K, ...) tensors, and every info holds ``base_pos``,
``base_quat``, ``angle``, ``hand_qpos``, ``success`` and ``fail`` with K rows; the initial pose is
read at reset (``base_pos_init``, ``base_quat_init``), the targets at the last step
(``target_base_pos``, ``target_base_quat``, ``target_angle``). K trials run at once (one per
sub-scene; on the CPU backend, one per worker process of
:class:`src.envs.parallel.ParallelHandObjectEnv`, which deals each option's rows out to its
workers); a last, partial batch is padded with copies of its last trial, whose results are dropped.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch
from tensordict import TensorDict

from src.assets.mano_convention import NUM_DOF
from src.eval.motion import SIDES, Motion
from src.progress import Progress

PolicyFn = Callable[[str, TensorDict], torch.Tensor]
#: s per control step when the env does not say (SPEC §2: 100 Hz policy)
CONTROL_DT = 0.01
#: trial entries passed to ``env.reset(options=...)`` when a trial has them
RESET_OPTIONS = ("reference_index", "articulation_reference_index", "target_angle", "target_base_offset")
#: info keys of the trial's targets, read at its last step (the dynamic sequence sets them stage by stage)
TARGET_KEYS = ("target_base_pos", "target_base_quat", "target_angle")


def zero_policy(num_envs: int, device="cpu") -> PolicyFn:
    """No learned policy: zero residuals (PD+IK with ``residual_base=reference``)."""
    return lambda side, obs: torch.zeros(num_envs, NUM_DOF, device=device)


def batch_options(trials: Sequence[dict]) -> dict[str, torch.Tensor]:
    """Reset options of K trials as (K, ...) tensors, plus ``noise=False`` (no initial-pose noise)."""
    options: dict = {"noise": False}
    for key in RESET_OPTIONS:
        if key in trials[0]:
            values = [t[key] for t in trials]
            dtype = torch.long if key.endswith("index") else torch.float32
            options[key] = torch.as_tensor(np.asarray(values), dtype=dtype)
    return options


def reset_batch(env, trials: Sequence[dict], seed: int):
    """Reset every sub-scene to its trial -> (obs, info with K rows). Worker processes take their
    row of each option (``src.envs.parallel``), worker i seeded ``seed + i``."""
    return env.reset(seed=seed, options=batch_options(trials))


class Recorder:
    """Per-step arrays of K sub-scenes, from infos; ``motions()`` splits them into one Motion per trial."""

    def __init__(self, sides: Sequence[str]):
        self.sides = tuple(sides)
        self.steps: list[dict] = []
        self.first: dict | None = None
        self.last: dict = {}

    def add(self, info: dict) -> None:
        info = contract_info(info)
        row = {
            "base_pos": info["base_pos"],
            "base_quat": info["base_quat"],
            "angle": info["angle"],
            "fail": info["fail"],
            "success": info["success"],
            **{f"hand_qpos_{s}": info["hand_qpos"][s] for s in self.sides},
        }
        row = {k: torch.as_tensor(v).detach().cpu().double() for k, v in row.items()}
        if self.first is None:  # the initial pose, at reset
            self.first = {
                k: torch.as_tensor(info[k]).detach().cpu().double()
                for k in ("base_pos_init", "base_quat_init")
                if k in info
            }
            self.first.setdefault("base_pos_init", row["base_pos"])
            self.first.setdefault("base_quat_init", row["base_quat"])
        self.last = {k: torch.as_tensor(info[k]).detach().cpu().double() for k in TARGET_KEYS if k in info}
        self.steps.append(row)

    def motions(
        self, trials: Sequence[dict], protocol: str, dt: float, extra_metadata: dict
    ) -> list[tuple[Motion, dict]]:
        """(motion, flags) per trial: flags ``env_success`` (the env's success at the last step), ``nan``."""
        if self.first is None:
            raise ValueError("Recorder.motions() before any add(): record the reset's info first")
        stacked = {k: torch.stack([s[k] for s in self.steps], 1).numpy() for k in self.steps[0]}  # (K, T, ...)
        first = {k: v.numpy() for k, v in self.first.items()}
        last = {k: v.numpy() for k, v in self.last.items()}
        last.setdefault("target_base_pos", first["base_pos_init"])
        last.setdefault("target_base_quat", first["base_quat_init"])
        out = []
        for i, trial in enumerate(trials):
            broke = np.flatnonzero(stacked["fail"][i] > 0)
            # A simulation that produced NaN is cut at its last finite step; the trial counts as failed.
            end = int(broke[0]) if broke.size else stacked["angle"].shape[1]
            end = max(end, 1)
            pose = np.concatenate((stacked["base_pos"][i, :end], stacked["base_quat"][i, :end]), -1)
            metadata = {
                "protocol": protocol,
                "object": trial["object"],
                "reference": trial.get("reference"),
                "initial_base_pose": [*first["base_pos_init"][i].tolist(), *first["base_quat_init"][i].tolist()],
                "target_base_pose": [*last["target_base_pos"][i].tolist(), *last["target_base_quat"][i].tolist()],
                "target_angle": float(last["target_angle"][i])
                if "target_angle" in last
                else float(trial["target_angle"]),
                "initial_angle": float(stacked["angle"][i, 0]),
                "target_base_offset": list(trial.get("target_base_offset", [0.0] * 6)),
                **extra_metadata,
            }
            motion = Motion(
                hand_qpos={
                    s: stacked[f"hand_qpos_{s}"][i, :end] if s in self.sides else np.zeros((end, NUM_DOF))
                    for s in SIDES
                },
                # A hand takes part if the env has it and the trial's references use it.
                active={s: s in self.sides and s in (trial.get("hands") or self.sides) for s in SIDES},
                object_base_pose=pose,
                object_angle=stacked["angle"][i, :end],
                time=np.arange(end) * dt,
                metadata=metadata,
            )
            out.append((motion, {"env_success": bool(stacked["success"][i, -1]), "nan": bool(broke.size)}))
        return out


def contract_info(info: dict) -> dict:
    """The info, checked for the contract's keys this recorder reads."""
    missing = [k for k in ("base_pos", "base_quat", "angle", "hand_qpos", "success", "fail") if k not in info]
    if missing:
        raise KeyError(f"the env's info lacks {missing}, which evaluation records (docs/evaluation.md, env contract)")
    return info


def run_batch(
    env,
    trials: Sequence[dict],
    policy: PolicyFn,
    steps: int,
    protocol: str,
    seed: int,
    extra_metadata: dict | None = None,
) -> list[tuple[Motion, dict]]:
    """K trials (padded to K) for ``steps`` control steps -> (motion, flags) of the real trials."""
    k = int(env.num_envs)
    padded = list(trials) + [trials[-1]] * (k - len(trials))
    obs, info = reset_batch(env, padded, seed)
    recorder = Recorder(env.sides)
    recorder.add(info)
    for _ in range(steps):
        actions = {
            side: policy(side, TensorDict({"policy": obs["extra"][side].float()}, batch_size=[k])) for side in env.sides
        }
        obs, _, _, _, info = env.step(actions)
        recorder.add(info)
    dt = float(getattr(env, "control_timestep", CONTROL_DT))
    return recorder.motions(padded, protocol, dt, extra_metadata or {})[: len(trials)]


def run_trials(
    env,
    trials: Sequence[dict],
    policy: PolicyFn,
    steps: int,
    protocol: str,
    seed: int = 0,
    extra_metadata: dict | None = None,
    on_batch: Callable[[list], None] | None = None,
    progress: bool = True,
) -> list[tuple[Motion, dict]]:
    """All trials in batches of ``env.num_envs``; batch b resets with seed ``seed + b·K``.

    ``on_batch(results)`` sees each batch's (motion, flags) as it finishes (the caller scores and
    saves them). Prints one progress line per batch with the elapsed time and an ETA (and a bar
    on a terminal, src.progress).
    """
    k = int(env.num_envs)
    results = []
    bar = Progress(len(trials), label="[eval]", bar=None if progress else False)
    for b, start in enumerate(range(0, len(trials), k)):
        batch = run_batch(env, trials[start : start + k], policy, steps, protocol, seed + b * k, extra_metadata)
        results += batch
        if on_batch is not None:
            on_batch(batch)
        if progress:
            bar.update(len(results))
            bar.write(f"[eval] {len(results)}/{len(trials)} trials ({trials[start]['object']}) | {bar.summary()}")
    bar.close()
    return results
