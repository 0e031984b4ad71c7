"""Evaluation protocols: which trials to run, and running them with deterministic policies."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDict

from src.progress import Progress

PolicyFn = Callable[[str, TensorDict], torch.Tensor]


def articulation_trials(env, target_angles: Sequence[float], max_references: int | None = None) -> list[dict]:
    """SPEC §10 articulation: every reference of the env's object × each target angle (paper: 5)."""
    trials = []
    refs = env.bank.references
    per_object: dict[str, int] = {}
    for index, ref in enumerate(refs):
        per_object[ref.object] = per_object.get(ref.object, 0) + 1
        if max_references is not None and per_object[ref.object] > max_references:
            continue
        for angle in target_angles:
            trials.append({"reference_index": index, "reference": ref.name or f"{ref.object}[{index}]",
                           "object": ref.object, "target_angle": float(angle)})
    return trials


def run_articulation_trial(env, trial: dict, policy: PolicyFn, episode_length: int, seed: int = 0) -> dict:
    """One episode from the pinned reference and target angle, without initial noise."""
    obs, _ = env.reset(seed=seed, options={"reference_index": trial["reference_index"],
                                           "target_angle": trial["target_angle"], "noise": False})
    displacement_sum = 0.0
    info = {}
    for _ in range(episode_length):
        actions = {side: policy(side, TensorDict({"policy": obs["extra"][side].float()}, batch_size=[env.num_envs]))
                   for side in env.sides}
        obs, _, _, _, info = env.step(actions)
        displacement_sum += float(info["base_displacement"][0])
    return {
        **trial,
        "success": bool(info["success"][0]),
        "final_angle": float(info["angle"][0]),
        "final_angle_error": float(info["angle_error"][0]),
        "max_opening": float(info["max_opening"][0]),
        "mean_base_displacement": displacement_sum / episode_length,
        "nan": bool(info["fail"][0]),
    }


def run_trials(env, trials: list[dict], policy: PolicyFn, episode_length: int, seed: int = 0,
               progress: bool = True) -> list[dict]:
    results = []
    bar = Progress(len(trials), label="[eval]", bar=None if progress else False)
    for i, trial in enumerate(trials):
        results.append(run_articulation_trial(env, trial, policy, episode_length, seed + i))
        if progress:
            r = results[-1]
            bar.update(i + 1)
            bar.write(f"[eval] {i + 1}/{len(trials)} {r['reference']} target {r['target_angle']:.2f} -> angle "
                      f"{r['final_angle']:.2f} {'success' if r['success'] else 'fail'} | {bar.summary()}")
    bar.close()
    return results
