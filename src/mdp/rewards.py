"""Reward terms (paper eq. 2–8, SPEC §7), each a pure function of batched tensors returning (N,).

Every term returns its *signed* value (penalties are ≤ 0); weights are positive and live in
``conf/reward/*.yaml``. :class:`src.mdp.terms.RewardTerms` multiplies and sums them and logs each.
"""

from __future__ import annotations

import torch


def keypoint_position(kp_error: torch.Tensor, keypoint_scale: torch.Tensor) -> torch.Tensor:
    """−Σᵢ sᵢ ‖x̄ⁱ − xⁱ‖²: kp_error (N, 21, 3), keypoint_scale (21,) (1 for joints, 4 for tips)."""
    return -(kp_error.square().sum(-1) * keypoint_scale).sum(-1)


def pose_error(pose_error: torch.Tensor) -> torch.Tensor:
    """−‖q̄ − q‖ (not squared) over wrist rotation + fingers: pose_error (N, 48)."""
    return -pose_error.norm(dim=-1)


def contact_fraction(target_contacts: torch.Tensor, contact_impulse: torch.Tensor) -> torch.Tensor:
    """c̄ᵀ1[f>0] / c̄ᵀc̄: fraction of target links in contact; 0 for a hand with no targets. (N, 16) -> (N,)."""
    n_targets = target_contacts.sum(-1)
    hits = (target_contacts * (contact_impulse > 0).to(target_contacts.dtype)).sum(-1)
    return torch.where(n_targets > 0, hits / n_targets.clamp_min(1.0), torch.zeros_like(hits))


def contact_impulse(target_contacts: torch.Tensor, contact_impulse: torch.Tensor, cap: torch.Tensor) -> torch.Tensor:
    """min(c̄ᵀ f, cap): impulse (N·s per substep) on target links, capped at λ·m_o. cap (N,) or scalar."""
    return torch.minimum((target_contacts * contact_impulse).sum(-1), torch.as_tensor(cap, dtype=contact_impulse.dtype))


def wrist_velocity(wrist_linvel: torch.Tensor, wrist_angvel: torch.Tensor) -> torch.Tensor:
    """−‖Ṫ‖²: squared wrist twist, (N, 3) + (N, 3) -> (N,)."""
    return -(wrist_linvel.square().sum(-1) + wrist_angvel.square().sum(-1))


def object_velocity(angle_vel: torch.Tensor, base_linvel: torch.Tensor, base_angvel: torch.Tensor) -> torch.Tensor:
    """−‖Ω̇‖²: articulation rate plus base twist, (N,), (N, 3), (N, 3) -> (N,)."""
    return -(angle_vel.square() + base_linvel.square().sum(-1) + base_angvel.square().sum(-1))


def angle_error(target_angle: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """−|ω̄ − ω| (N,)."""
    return -(target_angle - angle).abs()


def base_displacement(base_pos_init: torch.Tensor, base_pos: torch.Tensor) -> torch.Tensor:
    """−‖p⁰ − p‖² of the object base, (N, 3) -> (N,)."""
    return -(base_pos_init - base_pos).square().sum(-1)
