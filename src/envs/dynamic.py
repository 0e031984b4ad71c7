"""ArtiGrasp-Dynamic-v1: grasp -> relocate -> release -> move to the articulation pre-grasp -> articulate.

Training (``sequence.compose: false``) is the paper's unified policy per hand: each episode draws
one reference of either kind (grasp or articulation), so a batch mixes the two and every hand
keeps one policy for both. Evaluation and generation (``compose: true``) run the composed sequence
as a stage plan (``src.envs.stages``), each env on its own clock:

========== ========= ===================================================================
stage      driven by goals and targets on entry
========== ========= ===================================================================
grasp      policy    the grasp reference; target angle 0; base goal = its start
lift       synthesis base target = start raised by ``lift_height``
relocate   synthesis base target = the episode's target base pose (back on the table)
release    script    fingers open, wrist retreats along object centre -> wrist
transit    script    the articulation reference's goals; wrist arcs to its pre-grasp
articulate policy    target angle ω̄; base goal = where the base now is; opening counted from here
========== ========= ===================================================================

Success (Suc.T) at a step: PE < ``success.position_error``, AE < ``success.orientation_error`` and
AAE < ``success.angle_error``; the protocol reads it at the end of the sequence. Chaining several
objects is running this plan once per object (``python -m src.generate``), the hands carried over.
"""

from __future__ import annotations

import torch
from mani_skill.utils.registration import register_env

from src.config.schema import DynamicTask
from src.envs.articulation_targets import ObjectRangeTargets
from src.envs.episodes import approach_pose
from src.envs.hand_object import HandObjectEnv
from src.envs.stages import Stage, interpolate_pose
from src.envs.state import PART_TOP
from src.envs.step_math import CONTROL_POLICY, CONTROL_SCRIPTED, CONTROL_SYNTHESIS
from src.mdp.control import wrist_pose_to_joints
from src.mdp.rotations import axis_rotation, mat_mul, mat_vec

SEQUENCE = ("grasp", "lift", "relocate", "release", "transit", "articulate")
GRASP, LIFT, RELOCATE, RELEASE, TRANSIT, ARTICULATE = range(len(SEQUENCE))


@register_env("ArtiGrasp-Dynamic-v1", max_episode_steps=DynamicTask.episode_length)
class DynamicEnv(ObjectRangeTargets, HandObjectEnv):
    task_name = "dynamic"
    episode_metrics = (
        "success",
        "angle_error",
        "max_opening",
        "max_lift",
        "position_error",
        "orientation_error",
        "base_displacement",
    )

    @property
    def compose(self) -> bool:
        return self.cfg.task.sequence.compose

    @property
    def sequence_length(self) -> int:
        """Control steps of the composed sequence (sum of its stages)."""
        return sum(st.steps for st in self.stages) if self.compose else 0

    def _stage_plan(self) -> tuple[Stage, ...]:
        if not self.cfg.task.sequence.compose:
            return (Stage("unified", CONTROL_POLICY, 0),)
        c = self.cfg.task.sequence
        control = (
            CONTROL_POLICY,
            CONTROL_SYNTHESIS,
            CONTROL_SYNTHESIS,
            CONTROL_SCRIPTED,
            CONTROL_SCRIPTED,
            CONTROL_POLICY,
        )
        return tuple(Stage(name, ctl, getattr(c, f"{name}_steps")) for name, ctl in zip(SEQUENCE, control))

    # ------------------------------------------------------------------ episodes
    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        if not self.compose:
            return super()._initialize_episode(env_idx, options)
        b = len(env_idx)
        # The sequence starts on a grasp reference; its articulation reference and targets wait.
        grasp = self._option(options, "reference_index", b)
        if grasp is None:
            grasp = self.bank.sample(self.env_object_index[env_idx], self.episode_generator, kind="grasp")
        art = self._option(options, "articulation_reference_index", b)
        if art is None:
            art = self.bank.sample(self.env_object_index[env_idx], self.episode_generator, kind="articulate")
        angle = self._option(options, "target_angle", b)
        if angle is None:
            lo, hi = self.cfg.task.sequence.target_angle_range
            drawn = lo + (hi - lo) * self._uniform(b)
            angle = self._in_object_range(drawn, (lo, hi), self.env_object_index[env_idx])
        offset = self._option(options, "target_base_offset", b, 6)
        if offset is None and self._option(options, "target_base_pose", b, 7) is None:
            offset = self._sequence_offset(b)
        grasp_options = {**options, "reference_index": grasp, "target_angle": 0.0, "target_base_offset": offset}
        super()._initialize_episode(env_idx, grasp_options)
        with torch.device(self.device):
            self.articulation_reference[env_idx] = art.long().to(self.device)
            self.final_target_angle[env_idx] = angle
            self.final_target_pos[env_idx] = self.episode.target_base_pos[env_idx]
            self.final_target_rot[env_idx] = self.episode.target_base_rot[env_idx]

    def _sequence_offset(self, b: int) -> torch.Tensor:
        """Target base offsets of the dynamic protocol: x, y, z ranges and a yaw about world z."""
        t = self.cfg.task.sequence.target_base
        lo = torch.tensor([r[0] for r in t.position_range], device=self.device)
        hi = torch.tensor([r[1] for r in t.position_range], device=self.device)
        yaw = t.yaw_range * (2 * self._uniform(b) - 1)
        return torch.cat(
            (lo + (hi - lo) * self._uniform(b, 3), torch.zeros(b, 2, device=self.device), yaw[:, None]), -1
        )

    def _after_reconfigure(self, options: dict):
        super()._after_reconfigure(options)
        with torch.device(self.device):
            self._allocate_sequence_tensors()

    def _allocate_sequence_tensors(self) -> None:
        n = self.num_envs
        self.stage_lengths = torch.tensor([st.steps for st in self.stages]).clamp_min(1)  # per stage index
        self.articulation_reference = torch.zeros(n, dtype=torch.long)
        self.final_target_angle = torch.zeros(n)
        self.final_target_pos = torch.zeros(n, 3)
        self.final_target_rot = torch.eye(3).repeat(n, 1, 1)
        self.script_start = {
            s: (torch.zeros(n, 3), torch.eye(3).repeat(n, 1, 1), torch.zeros(n, 45)) for s in self.sides
        }
        self.script_goal = {
            s: (torch.zeros(n, 3), torch.eye(3).repeat(n, 1, 1), torch.zeros(n, 45)) for s in self.sides
        }

    # ------------------------------------------------------------------ stages
    def _on_enter_stage(self, env_idx: torch.Tensor, stage: int) -> None:
        ep, out = self.episode, self._step_outputs()
        if stage == LIFT:
            raised = ep.base_pos_init[env_idx].clone()
            raised[:, 2] += self.cfg.task.sequence.lift_height
            ep.set_targets(env_idx, target_base_pos=raised, target_base_rot=ep.base_rot_init[env_idx])
            ep.base_pos_goal[env_idx] = raised
        elif stage == RELOCATE:
            ep.set_targets(
                env_idx, target_base_pos=self.final_target_pos[env_idx], target_base_rot=self.final_target_rot[env_idx]
            )
            ep.base_pos_goal[env_idx] = self.final_target_pos[env_idx]
        elif stage == RELEASE:
            centre_w = out["base_pos_w"][env_idx] + mat_vec(out["base_rot_w"][env_idx], self.object_centre_c[env_idx])
            for side in self.sides:
                pos, rot, fingers = self._hand_now(side, env_idx)
                active = ep.goals[side]["active"][env_idx]  # a hand the grasp did not use stays put
                away = approach_pose(pos, centre_w, self.cfg.task.sequence.release_distance)
                self._script(
                    side,
                    env_idx,
                    (pos, rot, fingers),
                    (torch.where(active[:, None], away, pos), rot, torch.where(active[:, None], 0.0, fingers)),
                )
        elif stage == TRANSIT:
            art = self.articulation_reference[env_idx]
            ep.assign_reference(env_idx, self.bank, art, self.kin)
            ep.set_targets(env_idx, target_angle=self.final_target_angle[env_idx])
            base_pos, base_rot, angle = out["base_pos_w"][env_idx], out["base_rot_w"][env_idx], out["angle"][env_idx]
            ep.init_angle[env_idx] = angle
            ep.max_opening[env_idx] = 0.0
            ep.base_pos_init[env_idx] = base_pos  # the articulation is judged from where the base now stands
            ep.base_pos_goal[env_idx] = base_pos
            top_rot = mat_mul(base_rot, axis_rotation(2, -angle))
            centre_w = base_pos + mat_vec(base_rot, self.object_centre_c[env_idx])
            for side in self.sides:
                goal = ep.goals[side]
                part_rot = torch.where((goal["part"][env_idx] == PART_TOP)[:, None, None], top_rot, base_rot)
                wrist_w = base_pos + mat_vec(part_rot, goal["wrist_pos_p"][env_idx])
                pregrasp = approach_pose(wrist_w, centre_w, self.cfg.task.init.pregrasp_offset)
                start = self._hand_now(side, env_idx)
                active = goal["active"][env_idx]
                fingers = self.cfg.task.init.finger_scale * goal["finger_q"][env_idx]
                target = (
                    torch.where(active[:, None], pregrasp, start[0]),
                    torch.where(active[:, None, None], mat_mul(part_rot, goal["wrist_rot_p"][env_idx]), start[1]),
                    torch.where(active[:, None], fingers, start[2]),
                )
                self._script(side, env_idx, start, target)
        elif stage == ARTICULATE:
            for side in self.sides:  # a hand the articulation does not use stays where the script left it
                self.episode.hold_q[side][env_idx] = self.episode.scripted_q[side][env_idx]

    def _hand_now(self, side: str, env_idx: torch.Tensor):
        out = self._step_outputs()
        return (
            out["wrist_pos_w"][side][env_idx].clone(),
            out["wrist_rot_w"][side][env_idx].clone(),
            self._readout.q[side][env_idx, 6:].clone(),
        )

    def _script(self, side: str, env_idx: torch.Tensor, start: tuple, goal: tuple) -> None:
        for table, values in ((self.script_start[side], start), (self.script_goal[side], goal)):
            for tensor, value in zip(table, values):
                tensor[env_idx] = value

    def _update_scripted_targets(self) -> None:
        if not self.compose:
            return
        ep = self.episode
        scripted = torch.nonzero(ep.control == CONTROL_SCRIPTED).flatten()
        if not len(scripted):
            return
        self._step_outputs()  # the joints now: the wrist angles are unwrapped to their branch
        stage = ep.stage[scripted]
        fraction = (ep.stage_steps[scripted] + 1).float() / self.stage_lengths[stage]
        lift = torch.where(stage == TRANSIT, self.cfg.task.sequence.transit_lift, 0.0)
        for side in self.sides:
            (p0, r0, f0), (p1, r1, f1) = (
                [t[scripted] for t in self.script_start[side]],
                [t[scripted] for t in self.script_goal[side]],
            )
            pos, rot = interpolate_pose(p0, r0, p1, r1, fraction, lift)
            q = self._readout.q[side][scripted]
            wrist = wrist_pose_to_joints(pos, rot, ep.root_pos[side][scripted], ep.root_rot[side][scripted], q)
            fingers = f0 + fraction.clamp(0, 1)[:, None] * (f1 - f0)
            ep.scripted_q[side][scripted] = self.kin[side].clip(torch.cat((wrist, fingers), -1))

    # ------------------------------------------------------------------ success
    def _success(self, step: dict, episode: dict) -> torch.Tensor:
        c = self.cfg.task.success
        if self.compose:
            return (
                (step["position_error"] < c.position_error)
                & (step["orientation_error"] < c.orientation_error)
                & ((episode["target_angle"] - step["angle"]).abs() < c.angle_error)
                & (episode["stage"] == ARTICULATE)
            )
        grasp = self.bank.is_grasp[episode["reference_index"]]
        opened = (step["opening"] > c.open_threshold) & (step["base_displacement"] < c.slip_distance)
        return torch.where(grasp, step["lift_height"] > c.lift_height, opened)
