"""Reward terms (paper eq. 2–8, SPEC §7), each a pure function of batched tensors returning (N,).

Every term returns its *signed* value (penalties are ≤ 0); weights are positive and live in the
task's weights map (``task.reward_weights``). Each function is registered under its name (``src.mdp.registry``); its
argument names are the step-math inputs it reads (``src.envs.step_math.StepMath.term_inputs``).
:class:`src.mdp.terms.RewardTerms` evaluates the terms a task weights, weights, clips and logs them.
"""

from __future__ import annotations

import torch

from src.mdp.registry import reward_term


@reward_term
def keypoint_position(keypoint_error_p: torch.Tensor, keypoint_scale: torch.Tensor) -> torch.Tensor:
    """−Σᵢ sᵢ ‖x̄ⁱ − xⁱ‖²: keypoint_error_p (N, 21, 3), keypoint_scale (21,) (1 for joints, 4 for tips)."""
    return -(keypoint_error_p.square().sum(-1) * keypoint_scale).sum(-1)


@reward_term
def pose_error(pose_error: torch.Tensor) -> torch.Tensor:
    """−‖q̄ − q‖ (not squared) over wrist rotation + fingers: pose_error (N, 48)."""
    return -pose_error.norm(dim=-1)


@reward_term
def contact_fraction(target_contacts: torch.Tensor, contact_impulse: torch.Tensor) -> torch.Tensor:
    """c̄ᵀ1[f>0] / c̄ᵀc̄: fraction of target links in contact; 0 for a hand with no targets. (N, 16) -> (N,)."""
    n_targets = target_contacts.sum(-1)
    hits = (target_contacts * (contact_impulse > 0).to(target_contacts.dtype)).sum(-1)
    return torch.where(n_targets > 0, hits / n_targets.clamp_min(1.0), torch.zeros_like(hits))


@reward_term
def contact_impulse(
    target_contacts: torch.Tensor, contact_impulse: torch.Tensor, impulse_cap: torch.Tensor
) -> torch.Tensor:
    """min(c̄ᵀ f, cap): impulse (N·s per substep) on target links, capped at λ·m_o. impulse_cap (N,) or scalar."""
    return torch.minimum(
        (target_contacts * contact_impulse).sum(-1), torch.as_tensor(impulse_cap, dtype=contact_impulse.dtype)
    )


@reward_term
def wrist_velocity(wrist_linvel_w: torch.Tensor, wrist_angvel_w: torch.Tensor) -> torch.Tensor:
    """−‖Ṫ‖²: squared wrist twist, (N, 3) + (N, 3) -> (N,)."""
    return -(wrist_linvel_w.square().sum(-1) + wrist_angvel_w.square().sum(-1))


@reward_term
def object_velocity(angle_vel: torch.Tensor, base_linvel_w: torch.Tensor, base_angvel_w: torch.Tensor) -> torch.Tensor:
    """−‖Ω̇‖²: articulation rate plus base twist, (N,), (N, 3), (N, 3) -> (N,)."""
    return -(angle_vel.square() + base_linvel_w.square().sum(-1) + base_angvel_w.square().sum(-1))


@reward_term
def angle_error(target_angle: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """−|ω̄ − ω| (N,)."""
    return -(target_angle - angle).abs()


#: rad: the width of the precision bonus (exp(−(ω̄ − ω)² / w²))
ANGLE_PRECISION_WIDTH = 0.1


@reward_term
def angle_precision(target_angle: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """exp(−(ω̄ − ω)² / w²) (N,), w = 0.1 rad: a bonus that only pays within a few tenths of a radian of
    the target, where −|ω̄ − ω| has the same slope as far away (not in the paper; weight 0 there)."""
    return torch.exp(-((target_angle - angle) / ANGLE_PRECISION_WIDTH).square())


@reward_term
def angle_progress(
    target_angle: torch.Tensor, angle: torch.Tensor, angle_vel: torch.Tensor, progress_width: float = 0.1
) -> torch.Tensor:
    """tanh((ω̄ − ω) / w) · ω̇ (N,), rad/s, w = ``reward.progress_width`` (0.1 rad): the speed at which
    the angle closes on its target. −|ω̄ − ω| pays for where the part is; this pays at once for
    moving it the right way, the credit that a lid integrating the push otherwise gives many steps
    later (not in the paper). A narrow w pays full speed up to the target (a bang-bang incentive
    that throws a light lid past it); a wide one pays in proportion to the error, so the pay for
    speed fades on the approach."""
    return torch.tanh((target_angle - angle) / progress_width) * angle_vel


@reward_term(needs_free_base=True)
def base_displacement(base_pos_goal_w: torch.Tensor, base_pos_w: torch.Tensor) -> torch.Tensor:
    """−‖p̄ − p‖² of the object base, (N, 3) -> (N,).

    p̄ is the base's goal position: its initial position p⁰ while grasping or articulating (paper
    eq. 8), the relocation target while the motion synthesis module carries the object.
    """
    return -(base_pos_goal_w - base_pos_w).square().sum(-1)
