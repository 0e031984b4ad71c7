"""Pure per-step passes: readout -> features, reward terms, metrics; residual actions -> PD targets.

ManiSkill asks a task for its info, observations and reward separately; all three come from the
same state, so the env runs :class:`StepMath` once per step (in ``evaluate()``) and serves the
rest from its outputs. Everything here is a function of batched tensors and of constants fixed at
construction, so the whole pass can go through ``torch.compile`` (``compile=True``): on a CPU env
the step math is a few hundred tiny tensor ops whose per-op dispatch costs more than the arithmetic
(see ``docs/results.md``, "Where the time goes").
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from src.envs.state import EnvState, SimReadout, hand_goal, state_from_readout
from src.mdp import features as F
from src.mdp import rewards as R
from src.mdp.control import ActionScales, residual_to_targets, wrist_target_root
from src.mdp.kinematics import HandKinematics
from src.mdp.rotations import mat_mul, matrix_to_euler_xyz
from src.mdp.terms import RewardTerms


class StepMath:
    """Readout -> observations, per-hand rewards and their terms, and what success and the actions need.

    ``episode`` (passed per call) holds the per-env tensors that change at resets: ``goals[side]``
    (``finger_q``, ``wrist_rot_p``, ``keypoints_p``, ``contacts``, ``active``), ``root_pos[side]``,
    ``root_rot[side]``, ``target_angle``, ``init_angle``, ``base_pos_init``, ``mass_top``,
    ``mass_bottom``.
    """

    def __init__(self, sides: Sequence[str], kin: dict[str, HandKinematics], reward_terms: RewardTerms,
                 part_name: str, fix_base: bool, articulation_features: bool, impulse_cap_per_kg: float,
                 keypoint_scale: torch.Tensor):
        self.sides = tuple(sides)
        self.kin = kin
        self.reward_terms = reward_terms
        self.part_name = part_name
        self.fix_base = fix_base
        self.articulation_features = articulation_features
        self.impulse_cap_per_kg = impulse_cap_per_kg
        self.keypoint_scale = keypoint_scale

    def __call__(self, readout: SimReadout, episode: dict) -> dict:
        state = state_from_readout(readout, self.kin, episode["root_pos"], episode["root_rot"], self.part_name,
                                   episode["mass_top"], episode["mass_bottom"])
        obs, hand_reward, reward_terms = {}, {}, {}
        for side in self.sides:
            hand, obj = state.hands[side], state.obj[side]
            goal = hand_goal(episode["goals"][side], episode["target_angle"])
            rot_err, kp_err_p = F.wrist_rotation_error(hand, obj, goal), F.keypoint_error_p(hand, obj, goal)
            state.goal_errors[side] = (rot_err, kp_err_p)
            feats = F.hand_object_features(hand, obj, goal, self.articulation_features, rot_err, kp_err_p)
            obs[side] = torch.nan_to_num(feats, nan=0.0, posinf=0.0, neginf=0.0)
            terms = self.hand_reward_terms(state, side, goal, episode["base_pos_init"])
            total, logs = self.reward_terms(terms, mask=episode["goals"][side]["active"].float())
            hand_reward[side] = torch.nan_to_num(total, nan=0.0)
            reward_terms[side] = logs
        part_side = self.sides[0]  # every hand sees the same part
        return dict(
            obs=obs,
            hand_reward=hand_reward,
            reward_terms=reward_terms,
            opening=state.angle - episode["init_angle"],
            base_displacement=(state.base_pos_w - episode["base_pos_init"]).norm(dim=-1),
            nan=~torch.isfinite(state.finite_check),
            angle=state.angle,
            part_pos_w=state.obj[part_side].part_pos_w,
            part_rot_w=state.obj[part_side].part_rot_w,
        )

    def hand_reward_terms(self, state: EnvState, side: str, goal, base_pos_init: torch.Tensor) -> dict[str, torch.Tensor]:
        """The unweighted reward terms of one hand (paper eq. 2–8), each (N,)."""
        hand, obj = state.hands[side], state.obj[side]
        rot_err, kp_err_p = state.goal_errors[side]
        pose_err = torch.cat((rot_err, goal.finger_q - hand.q[:, 6:]), -1)
        mass = obj.mass_part if self.part_name == "top" else obj.mass_part + obj.mass_base
        impulse_cap = self.impulse_cap_per_kg * mass
        terms = dict(
            keypoint_position=R.keypoint_position(kp_err_p, self.keypoint_scale),
            pose_error=R.pose_error(pose_err),
            contact_fraction=R.contact_fraction(goal.contacts, hand.contact_impulse),
            contact_impulse=R.contact_impulse(goal.contacts, hand.contact_impulse, impulse_cap),
            wrist_velocity=R.wrist_velocity(hand.wrist_linvel_w, hand.wrist_angvel_w),
            object_velocity=R.object_velocity(state.angle_vel, state.base_linvel_w, state.base_angvel_w),
            angle_error=R.angle_error(goal.angle, state.angle),
        )
        if not self.fix_base:
            terms["base_displacement"] = R.base_displacement(base_pos_init, state.base_pos_w)
        return terms


class ActionMath:
    """Residual actions -> absolute PD targets per hand (SPEC §6), from the last step's readout.

    Hands a reference does not use (``goals[side]["active"]`` false) hold ``hold_q[side]``.
    """

    def __init__(self, sides: Sequence[str], kin: dict[str, HandKinematics], scales: ActionScales, residual_base: str):
        self.sides = tuple(sides)
        self.kin = kin
        self.scales = scales
        self.residual_base = residual_base

    def __call__(self, actions: dict[str, torch.Tensor], q: dict[str, torch.Tensor], part_pos_w: torch.Tensor,
                 part_rot_w: torch.Tensor, episode: dict) -> dict[str, torch.Tensor]:
        targets = {}
        for side in self.sides:
            goal, root_pos, root_rot = episode["goals"][side], episode["root_pos"][side], episode["root_rot"][side]
            wrist_target = wrist_target_root(goal["wrist_pos_p"], part_pos_w, part_rot_w, root_pos, root_rot)
            if self.residual_base == "current":
                base = q[side]
            else:  # the reference pose as joints: its wrist rotation re-posed with the part, in the root frame
                rot_root = mat_mul(mat_mul(root_rot.transpose(-1, -2), part_rot_w), goal["wrist_rot_p"])
                base = torch.cat((q[side][:, :3], matrix_to_euler_xyz(rot_root), goal["finger_q"]), -1)
            kin = self.kin[side]
            t = residual_to_targets(actions[side], base, wrist_target, kin.lower, kin.upper, self.scales)
            targets[side] = torch.where(goal["active"][:, None], t, episode["hold_q"][side])
        return targets
