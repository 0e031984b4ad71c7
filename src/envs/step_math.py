"""Pure per-step passes: readout -> features, reward terms, metrics; residual actions -> PD targets.

ManiSkill asks a task for its info, observations and reward separately; all three come from the
same state, so the env runs :class:`StepMath` once per step (in ``evaluate()``) and serves the
rest from its outputs. Everything here is a function of batched tensors and of constants fixed at
construction, so the whole pass compiles into one kernel (``sim.compile``, ``src.envs.compiled``;
the env calls it through :class:`PackedStepMath`): on a CPU env the step math is a few hundred
tiny tensor ops whose per-op dispatch costs more than the arithmetic (see ``docs/results.md``,
"Where the time goes").

Episodes are data: ``episode`` (passed per call) holds the per-env tensors that resets and the
dynamic task's stage machine rewrite — per hand its goals (``goals[side]``: ``finger_q``,
``wrist_pos_p``, ``wrist_rot_p``, ``keypoints_p``, ``contacts``, ``active``, ``part``,
``contact_parts``), its root pose (``root_pos``, ``root_rot``), and per env ``target_angle``,
``init_angle``, ``base_pos_init``, ``base_rot_init``, ``base_pos_goal`` (where the base should be
now), ``target_base_pos``, ``target_base_rot``, ``stage``, ``stage_steps`` (steps spent in the
current stage), ``control`` (who drives the hands now), ``mass_top``, ``mass_bottom``, ``hold_q``,
``scripted_q``, ``reference_index``, and the episode's ``max_opening`` and ``max_lift`` so far.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch.utils import _pytree as pytree

from src.envs.episodes import EpisodeTensors
from src.envs.state import HINGE_AXIS_C, PART_TOP, EnvState, SimReadout, hand_goal, state_from_readout
from src.mdp import features as F
from src.mdp.control import (
    ActionScales,
    carried_wrist_pose,
    opening_frame_w,
    residual_targets,
    synthesis_profile_pose,
    synthesis_wrist_targets,
    wrist_pose_to_joints,
    wrist_target_root,
)
from src.mdp.kinematics import HandKinematics
from src.mdp.rotations import axis_rotation, mat_mul, mat_vec, matrix_to_euler_xyz, vec_mat
from src.mdp.terms import RewardTerms
from src.mdp.tracing import graph_mode

#: ``episode["control"]`` values: who drives an env's hands in its current stage.
CONTROL_POLICY, CONTROL_SYNTHESIS, CONTROL_SCRIPTED = 0, 1, 2
#: ``episode["stage"]`` of the grasp task: GRASP, then SYNTHESIS (the dynamic task has its own plan).
STAGE_GRASP, STAGE_SYNTHESIS = 0, 1


def episode_state(readout: SimReadout, kin: dict[str, HandKinematics], episode: dict) -> EnvState:
    """The hands and object of ``readout`` as the episode's goals see them (each hand in its part's frame)."""
    goals = episode["goals"]
    return state_from_readout(
        readout,
        kin,
        episode["root_pos"],
        episode["root_rot"],
        {s: g["part"] for s, g in goals.items()},
        {s: g["contact_parts"] for s, g in goals.items()},
        episode["mass_top"],
        episode["mass_bottom"],
    )


class StepMath:
    """Readout -> observations, per-hand rewards and their terms, and what success and the actions need."""

    def __init__(
        self,
        sides: Sequence[str],
        kin: dict[str, HandKinematics],
        reward_terms: RewardTerms,
        fix_base: bool,
        articulation_features: bool,
        impulse_cap_per_kg: float,
        keypoint_scale: torch.Tensor,
        joint_limit_margin: float = float("inf"),
        workspace_radius: float = float("inf"),
        progress_width: float = 0.1,
        action_math: ActionMath | None = None,
    ):
        self.sides = tuple(sides)
        # The action-independent part of the next step's PD targets (ActionMath.prepare) is
        # computed here, in the same pass: compiled, it costs next to nothing, while eager its ops
        # would each pay their dispatch again once the policy's actions arrive.
        self.action_math = action_math
        self.kin = kin
        self.reward_terms = reward_terms
        self.fix_base = fix_base
        self.articulation_features = articulation_features
        self.impulse_cap_per_kg = impulse_cap_per_kg
        self.keypoint_scale = keypoint_scale
        # An exploded simulation: joints past their limits by this much (PhysX keeps a sane solve
        # within them), or the object flung this far from its start (config ``faults``).
        self.joint_limit_margin = joint_limit_margin
        self.workspace_radius = workspace_radius
        self.progress_width = progress_width

    def __call__(self, readout: SimReadout, episode: dict) -> dict:
        state = episode_state(readout, self.kin, episode)
        obs, hand_reward, reward_terms = {}, {}, {}
        for side in self.sides:
            hand, obj, goals = state.hands[side], state.obj[side], episode["goals"][side]
            goal = hand_goal(goals, episode["target_angle"])
            rot_err, kp_err_p = F.wrist_rotation_error(hand, obj, goal), F.keypoint_error_p(hand, obj, goal)
            feats = F.hand_object_features(hand, obj, goal, self.articulation_features, rot_err, kp_err_p)
            obs[side] = torch.nan_to_num(feats, nan=0.0, posinf=0.0, neginf=0.0)
            inputs = self.term_inputs(state, side, goal, goals, episode, rot_err, kp_err_p)
            values = self.reward_terms.values(inputs, free_base=not self.fix_base)
            total, logs = (
                self.reward_terms(values, mask=goals["active"].float())
                if values
                else (torch.zeros_like(state.angle), {})
            )
            hand_reward[side] = torch.nan_to_num(total, nan=0.0)
            reward_terms[side] = logs
        base_displacement = (state.base_pos_w - episode["base_pos_init"]).norm(dim=-1)
        exploded = base_displacement > self.workspace_radius
        for side in self.sides:
            q, kin = state.hands[side].q, self.kin[side]
            beyond = (q < kin.lower - self.joint_limit_margin) | (q > kin.upper + self.joint_limit_margin)
            exploded = exploded | beyond.any(-1)
        # Geodesic angle to the target orientation from trace(R̄ᵀR) = Σ R̄ ⊙ R (no matmul, no log map).
        cos = (((episode["target_base_rot"] * state.base_rot_w).sum((-1, -2)) - 1) / 2).clamp(-1.0, 1.0)
        opening = state.angle - episode["init_angle"]
        lift_height = state.base_pos_w[:, 2] - episode["base_pos_init"][:, 2]
        out = dict(
            obs=obs,
            hand_reward=hand_reward,
            reward_terms=reward_terms,
            opening=opening,
            max_opening=torch.maximum(episode["max_opening"], opening),  # the env writes them back
            max_lift=torch.maximum(episode["max_lift"], lift_height),
            base_displacement=base_displacement,
            exploded=exploded,
            lift_height=lift_height,
            position_error=(episode["target_base_pos"] - state.base_pos_w).norm(dim=-1),
            orientation_error=torch.acos(cos),
            nan=~torch.isfinite(state.finite_check),
            angle=state.angle,
            base_pos_w=state.base_pos_w,
            base_rot_w=state.base_rot_w,
            base_quat_w=readout.base_quat_w,
            part_pos_w={s: state.obj[s].part_pos_w for s in self.sides},
            part_rot_w={s: state.obj[s].part_rot_w for s in self.sides},
            wrist_pos_w={s: state.hands[s].wrist_pos_w for s in self.sides},
            wrist_rot_w={s: state.hands[s].wrist_rot_w for s in self.sides},
        )
        # What the env's info, observation and reward read beyond the above: copies of the
        # episode's tensors (the env rewrites them in place later), so they cost no op of their own.
        out["info"] = dict(
            fail=out["nan"] | exploded,
            angle_error=(episode["target_angle"] - state.angle).abs(),
            target_angle=episode["target_angle"].clone(),
            base_pos_init=episode["base_pos_init"].clone(),
            base_quat_init=episode["base_quat_init"].clone(),
            target_base_pos=episode["target_base_pos"].clone(),
            target_base_quat=episode["target_base_quat"].clone(),
            stage=episode["stage"].clone(),
            both_hands=torch.stack([episode["goals"][s]["active"] for s in self.sides]).all(0)
            if len(self.sides) > 1
            else torch.zeros_like(episode["goals"][self.sides[0]]["active"]),
        )
        out["obs_targets"] = {
            "target_angle": episode["target_angle"][:, None].clone(),
            "target_base_pos": episode["target_base_pos"].clone(),
            "target_base_quat": episode["target_base_quat"].clone(),
            "stage": episode["stage"][:, None].float(),
        }
        out["reward"] = sum(hand_reward.values())
        if self.action_math is not None:
            out["action_prep"] = self.action_math.prepare(readout.q, out, episode)
        return out

    def term_inputs(
        self,
        state: EnvState,
        side: str,
        goal,
        goals: dict,
        episode: dict,
        rot_err: torch.Tensor,
        kp_err_p: torch.Tensor,
    ) -> dict[str, torch.Tensor]:
        """The named inputs the registered reward terms read (``src.mdp.registry``), for one hand."""
        hand = state.hands[side]
        # The impulse cap is λ·m_o of the mass the hand acts on: the parts whose contacts count
        # (the lid it opens, the base it holds, or the whole object it grasps).
        parts = goals["contact_parts"]
        acted_mass = parts[:, 0] * episode["mass_top"] + parts[:, 1] * episode["mass_bottom"]
        return dict(
            keypoint_error_p=kp_err_p,
            keypoint_scale=self.keypoint_scale,
            pose_error=torch.cat((rot_err, goal.finger_q - hand.q[:, 6:]), -1),
            target_contacts=goal.contacts,
            contact_impulse=hand.contact_impulse,
            impulse_cap=self.impulse_cap_per_kg * acted_mass,
            wrist_linvel_w=hand.wrist_linvel_w,
            wrist_angvel_w=hand.wrist_angvel_w,
            angle_vel=state.angle_vel,
            progress_width=self.progress_width,
            base_linvel_w=state.base_linvel_w,
            base_angvel_w=state.base_angvel_w,
            target_angle=goal.angle,
            angle=state.angle,
            base_pos_goal_w=episode["base_pos_goal"],
            base_pos_w=state.base_pos_w,
        )


class PackedStepMath:
    """:class:`StepMath` on packed inputs, as the env calls it: the readout's flat form (N, K)
    (:meth:`SimReadout.flatten`) and the episode's buffers (:class:`EpisodeTensors`,
    :mod:`src.envs.packing`). A compiled call costs about a microsecond per input tensor; unpacked
    inside the graph, the ~40 tensors of a step are views that cost nothing.

    ``episode`` gives the layout, which any episode of the same hands and env count shares.
    ``success(step, episode)`` is the task's success test (``HandObjectEnv._success``), computed
    in the same pass. The outputs add it (``success``) and the readout's joints (``q``, ``qd``).
    """

    def __init__(
        self,
        step_math: StepMath,
        episode: EpisodeTensors,
        success: Callable[[dict, dict], torch.Tensor] | None = None,
    ):
        self.step_math = step_math
        self.sides = step_math.sides
        self.layout = episode.layout
        self.success = success

    def __call__(self, readout: torch.Tensor, *episode_buffers: torch.Tensor) -> dict:
        r, episode = SimReadout.unflatten(readout, self.sides), self.layout.unpack(episode_buffers)
        out = self.step_math(r, episode)
        out["q"], out["qd"] = r.q, r.qd
        if self.success is not None:
            out["success"] = self.success(out, episode)
        if graph_mode():
            # Every output its own tensor: in a graph a copy costs nothing, while an output that is
            # a view of an input would be rebuilt outside the kernel on every call.
            out = pytree.tree_map(torch.clone, out)
        return out


class ActionMath:
    """Residual actions -> absolute PD targets per hand (SPEC §6), from the last step's outputs.

    Per env, ``episode["control"]`` says who drives: the policy's residuals (CONTROL_POLICY); the
    motion synthesis module for the wrist, the policy for the fingers (CONTROL_SYNTHESIS, wrist
    targets from :func:`synthesis_wrist_targets`); or a scripted motion (CONTROL_SCRIPTED: the
    targets ``scripted_q[side]`` a stage machine wrote). Hands a reference does not use
    (``goals[side]["active"]`` false) hold ``hold_q[side]`` unless scripted. ``synthesis_rates`` =
    (position, rotation) fraction per step, None for a task without that stage (its step then skips
    the synthesis math).

    The synthesis module has its own, stiffer wrist gains. They are applied through the same drives
    by scaling the wrist's target error by ``synthesis_gain_ratio`` (6,) = K_synthesis / K: a drive
    of stiffness K pulling toward q + r·(t − q) is a drive of stiffness r·K pulling toward t. So the
    switch is per env and at run time on both backends without touching PhysX drive properties;
    the damping stays the policy stage's.

    ``synthesis_duration_steps`` (task ``synthesis.schedule: profile``) moves the object along a
    minimum-jerk path from its pose at the stage's start to the target in that many steps
    (:func:`src.mdp.control.synthesis_profile_pose`), the wrists keeping their pose relative to
    that path (:func:`src.mdp.control.carried_wrist_pose`); None keeps the official ramp of
    ``synthesis_rates``, recomputed from the object's pose each step.

    ``wrist_action_frame="opening"`` reads a hand's wrist-translation residual in the opening frame
    of the part it acts on (:func:`src.mdp.control.opening_frame_w` at the reference wrist: +x opens,
    then radial, hinge axis) rather than in its root frame (the paper's); hands on the base keep
    the root frame.

    ``wrist_angle_lead`` > 0 (rad per step; method config) places the wrist on the articulated part
    turned that much further toward the target angle: the IK wrist of the baselines. 0 (ArtiGrasp)
    attaches it to the part as it is (SPEC §6).
    """

    def __init__(
        self,
        sides: Sequence[str],
        kin: dict[str, HandKinematics],
        scales: ActionScales,
        residual_base: str,
        synthesis_rates: tuple[float, float] | None = None,
        synthesis_gain_ratio: torch.Tensor | None = None,
        wrist_angle_lead: float = 0.0,
        synthesis_duration_steps: int | None = None,
        wrist_action_frame: str = "root",
    ):
        if wrist_action_frame not in ("root", "opening"):
            raise ValueError(
                f"wrist_action_frame={wrist_action_frame!r}: choose 'root' (paper: the hand's root "
                "frame) or 'opening' (along the part's opening direction, radial, hinge axis)"
            )
        self.wrist_action_frame = wrist_action_frame
        self.sides = tuple(sides)
        self.kin = kin
        self.scales = scales
        self.residual_base = residual_base
        self.synthesis_rates = synthesis_rates
        self.synthesis_gain_ratio = synthesis_gain_ratio
        self.wrist_angle_lead = float(wrist_angle_lead)
        self.synthesis_duration_steps = synthesis_duration_steps
        self.scale_row = scales.row(device=next(iter(kin.values())).lower.device)

    def __call__(
        self, actions: dict[str, torch.Tensor], q: dict[str, torch.Tensor], step: dict, episode: dict
    ) -> dict[str, torch.Tensor]:
        return self.apply(actions, self.prepare(q, step, episode))

    def prepare(self, q: dict[str, torch.Tensor], step: dict, episode: dict) -> dict[str, dict[str, torch.Tensor]]:
        """Everything of the targets that does not depend on the actions, per side (``StepMath``
        computes it with the rest of the step, compiled): ``offset`` (N, 51), what a zero residual
        aims at (the reference wrist on the part, then the residual base's joints); ``override``
        (N, 51) bool, where the targets are not the residuals' but ``override_q`` (N, 51)
        (synthesis wrists, scripted stages, held hands); with the opening action frame,
        ``push_frame_w`` (N, 3, 3), ``root_rot`` and ``on_top`` (N, 1)."""
        prepared = {}
        scripted = episode["control"] == CONTROL_SCRIPTED
        if self.synthesis_rates is not None:
            synthesis = episode["control"] == CONTROL_SYNTHESIS
            k = episode["stage_steps"].float()
            if self.synthesis_duration_steps is None:  # the official ramp: a growing share of the remaining error
                frac_pos = (self.synthesis_rates[0] * k).clamp(max=1.0)
                frac_rot = (self.synthesis_rates[1] * k).clamp(max=1.0)
            else:  # the profile schedule: where the minimum-jerk path of the base stands now
                path_pos, path_rot = synthesis_profile_pose(
                    episode["synthesis_start_pos"],
                    episode["synthesis_start_rot"],
                    episode["target_base_pos"],
                    episode["target_base_rot"],
                    k / self.synthesis_duration_steps,
                )
        for side in self.sides:
            goal, root_pos, root_rot = episode["goals"][side], episode["root_pos"][side], episode["root_rot"][side]
            part_pos_w, part_rot_w = step["part_pos_w"][side], step["part_rot_w"][side]
            if self.wrist_angle_lead > 0:
                # IK wrist (the PD+IK and D-Grasp baselines): the reference wrist on the part as it
                # would stand a little further toward the target angle, so following it opens the part.
                lead = (episode["target_angle"] - step["angle"]).clamp(-self.wrist_angle_lead, self.wrist_angle_lead)
                ahead = mat_mul(step["base_rot_w"], axis_rotation(2, -(step["angle"] + lead)))
                part_rot_w = torch.where((goal["part"] == PART_TOP)[:, None, None], ahead, part_rot_w)
            wrist_target = wrist_target_root(goal["wrist_pos_p"], part_pos_w, part_rot_w, root_pos, root_rot)
            if self.residual_base == "current":
                base = q[side][:, 3:]
            else:  # the reference pose as joints: its wrist rotation re-posed with the part, in the root frame
                rot_root = mat_mul(mat_mul(root_rot.transpose(-1, -2), part_rot_w), goal["wrist_rot_p"])
                base = torch.cat((matrix_to_euler_xyz(rot_root), goal["finger_q"]), -1)
            prep = dict(offset=torch.cat((wrist_target, base), -1))
            kin = self.kin[side]
            if self.wrist_action_frame == "opening":
                # Hands on the moving part push in its opening frame at the reference wrist; the others
                # (a grasp, a hand holding the base) keep the root frame.
                axis_w = step["base_rot_w"][:, :, 2] * HINGE_AXIS_C[2]
                prep["push_frame_w"] = opening_frame_w(
                    part_pos_w + mat_vec(part_rot_w, goal["wrist_pos_p"]), step["base_pos_w"], axis_w
                )
                prep["root_rot"] = root_rot
                prep["on_top"] = (goal["part"] == PART_TOP)[:, None]
            # Who else sets the targets, in rising precedence: synthesis (the wrist), a scripted
            # stage (all joints), the hold of a hand the reference does not use.
            override = torch.zeros_like(q[side], dtype=torch.bool)
            override_q = episode["hold_q"][side]
            if self.synthesis_rates is not None:
                if self.synthesis_duration_steps is None:
                    wrist = synthesis_wrist_targets(
                        step["wrist_pos_w"][side],
                        step["wrist_rot_w"][side],
                        step["base_pos_w"],
                        step["base_rot_w"],
                        episode["target_base_pos"],
                        episode["target_base_rot"],
                        root_pos,
                        root_rot,
                        q[side],
                        frac_pos,
                        frac_rot,
                    )
                else:
                    wrist_pos_w, wrist_rot_w = carried_wrist_pose(
                        path_pos,
                        path_rot,
                        episode["synthesis_start_pos"],
                        episode["synthesis_start_rot"],
                        episode["synthesis_wrist_pos"][side],
                        episode["synthesis_wrist_rot"][side],
                    )
                    wrist = wrist_pose_to_joints(wrist_pos_w, wrist_rot_w, root_pos, root_rot, q[side])
                if self.synthesis_gain_ratio is not None:
                    wrist = q[side][:, :6] + self.synthesis_gain_ratio * (wrist - q[side][:, :6])
                wrist = torch.maximum(torch.minimum(wrist, kin.upper[:6]), kin.lower[:6])
                override_q = torch.cat((wrist, override_q[:, 6:]), -1)
                override = torch.cat((synthesis[:, None].expand(-1, 6), override[:, 6:]), -1)
            override_q = torch.where(scripted[:, None], episode["scripted_q"][side], override_q)
            held = ~(goal["active"] | scripted)[:, None]
            prep["override_q"] = torch.where(held, episode["hold_q"][side], override_q)
            prep["override"] = override | scripted[:, None] | held
            prepared[side] = prep
        return prepared

    def apply(self, actions: dict[str, torch.Tensor], prepared: dict[str, dict[str, torch.Tensor]]) -> dict:
        """Residual actions {side: (N, 51)} -> PD targets {side: (N, 51)}, with :meth:`prepare`'s
        parts of this step: the few ops that wait for the policy."""
        targets = {}
        for side in self.sides:
            prep, action, kin = prepared[side], actions[side], self.kin[side]
            if self.wrist_action_frame == "opening":
                push_root = vec_mat(mat_vec(prep["push_frame_w"], action[:, :3]), prep["root_rot"])
                action = torch.cat((torch.where(prep["on_top"], push_root, action[:, :3]), action[:, 3:]), -1)
            t = residual_targets(prep["offset"], self.scale_row, action, kin.lower, kin.upper)
            targets[side] = torch.where(prep["override"], prep["override_q"], t)
        return targets
