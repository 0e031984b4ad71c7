"""A scripted controller on the policy's own observation and action: is a reference solvable?

``method=scripted`` runs it in every protocol in place of a learned policy. It reads only the
feature vector Φ a policy sees (``src.mdp.features``, articulation features on) and writes the
same residual action, on the reference pose (``residual_base=reference``: a zero action holds the
reference grasp, re-posed with the part). Its score is what a policy can reach in this action
space without learning anything: the upper bound the learned rows are read against.

Per hand and env, from Φ alone:

- **articulation** (the hand acts on the moving part and ω̄ > 0): the wrist is pushed along the
  direction its grasp point moves when the part opens, ``clip(ff + k (ω̄ − ω) − k_v ω̇, ±max)`` m.
  The feed-forward ``ff`` holds a lid against gravity, the proportional term tracks the target.
  The direction is the hinge axis u (I_art) crossed with the axis-to-wrist vector, expressed in
  the hand's root frame, in which the wrist-translation residual acts (see :func:`root_from_wrist`);
- **grasp and hold** (ω̄ = 0, or a hand holding the base): the reference pose, fingers flexed a
  further ``squeeze`` fraction of their reference angles; motion synthesis carries the object.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from src.mdp.control import ActionScales
from src.mdp.features import FEATURE_SLICES as F
from src.mdp.rotations import mat_mul, mat_vec, rotvec_to_matrix

#: target angles at or below this (rad) are "keep the part closed": no push
CLOSED_TARGET = 1e-3


@dataclass(frozen=True)
class ScriptedGains:
    """The controller's law (``method.scripted`` in conf/method/scripted.yaml)."""

    feed_forward: float  # m of wrist push along the opening direction, always on while opening
    angle_gain: float  # m per rad of ω̄ − ω
    velocity_gain: float  # m per rad/s of ω̇ (damping)
    max_push: float  # m, |push| cap
    squeeze: float  # grasps: extra finger flexion, a fraction of the reference angles


def root_from_wrist(axis_dir_h: torch.Tensor, angle: torch.Tensor, rotation_error_h: torch.Tensor) -> torch.Tensor:
    """R_wᵀ R_root (N, 3, 3): the hand's root frame seen from the wrist frame, from Φ alone.

    The root frame is the reference wrist orientation on the closed object (set at reset). The
    wrist-rotation error r (wrist frame) gives the reference orientation on the part as it is now,
    exp(r) = R_wᵀ R_part R_ref; the part stands turned by ω about the hinge axis u from the closed
    pose, so R_wᵀ R_root = Rot(u_h, −ω) exp(r).
    """
    return mat_mul(rotvec_to_matrix(-angle[:, None] * axis_dir_h), rotvec_to_matrix(rotation_error_h))


def opening_direction_root(features: torch.Tensor) -> torch.Tensor:
    """(N, 3) unit vector, root frame: where the wrist moves when the part opens (u × (wrist − axis))."""
    u_h = features[:, F["axis_dir_h"]]
    tangent_h = torch.linalg.cross(u_h, -features[:, F["wrist_to_axis_h"]])
    tangent_h = tangent_h / tangent_h.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    m = root_from_wrist(u_h, features[:, F["angle"]][:, 0], features[:, F["wrist_rotation_error_h"]])
    return mat_vec(m.transpose(-1, -2), tangent_h)


def scripted_action(features: torch.Tensor, gains: ScriptedGains, scales: ActionScales) -> torch.Tensor:
    """Φ (N, 276) -> residual action (N, 51) of one hand (see the module docstring)."""
    n = features.shape[0]
    angle, angle_vel = features[:, F["angle"]][:, 0], features[:, F["angle_vel"]][:, 0]
    error = features[:, F["angle_error"]][:, 0]
    target = error + angle
    # A hand holding the base acts on a part whose mass is the base's (I_art's m_art = m_base).
    on_moving_part = (features[:, F["mass_part"]] != features[:, F["mass_base"]])[:, 0]
    opening = on_moving_part & (target > CLOSED_TARGET)
    push = (gains.feed_forward + gains.angle_gain * error - gains.velocity_gain * angle_vel).clamp(
        -gains.max_push, gains.max_push
    )
    action = torch.zeros(n, 51, dtype=features.dtype, device=features.device)
    action[:, :3] = (
        torch.where(opening[:, None], push[:, None] * opening_direction_root(features), 0.0) / scales.wrist_translation
    )
    reference_fingers = features[:, F["finger_q"]] + features[:, F["finger_q_error"]]
    action[:, 6:] = torch.where(opening[:, None], 0.0, gains.squeeze * reference_fingers / scales.fingers)
    return action


def scripted_policy(gains: ScriptedGains, scales: ActionScales):
    """A policy function for :func:`src.eval.runner.run_trials`: (side, obs TensorDict) -> (N, 51)."""

    def policy(side, obs_td):
        features = obs_td["policy"]
        if features.shape[-1] != F["angle_error"].stop:
            raise ValueError(
                f"method=scripted reads the articulation features (I_art): the observation has "
                f"{features.shape[-1]} features, expected {F['angle_error'].stop}; "
                "set method.features.articulation=true"
            )
        return scripted_action(features, gains, scales)

    return policy
