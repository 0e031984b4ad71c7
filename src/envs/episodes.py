"""Episodes as data: the per-env, per-hand tensors that resets and stage machines write.

Everything the step math reads about *what an env is doing* lives here as batched tensors, so one
batch mixes grasp and articulation references, and a goal can change mid-episode by writing rows
(:meth:`EpisodeTensors.assign_reference`, :meth:`EpisodeTensors.set_targets`). Per hand:
the reference's goals in the frame of the part the hand acts on (``part``: PART_TOP | PART_BASE)
and whose contacts count (``contact_parts`` over (top, bottom)); per env: the target angle, the
target 6-DoF base pose, the base's initial pose, the stage and the steps spent in it.

Every tensor the step math reads (:meth:`EpisodeTensors.as_dict`) is a view of one of a few
buffers (:mod:`src.envs.packing`), which is what the compiled step math takes: write them in
place (``episode.target_angle[idx] = v``, ``episode.goals[side]["part"][:] = p``). Assigning a
new tensor to an attribute raises; replacing one inside a dict is caught by
:meth:`EpisodeTensors.check_packed` at the next reset.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from src.envs.packing import PackLayout, pack_in_place
from src.envs.references import ReferenceBank
from src.mdp.kinematics import HandKinematics
from src.mdp.rotations import mat_mul, mat_vec, matrix_to_quat, quat_to_matrix, rotvec_to_matrix

#: Keys of a hand's goal row (``goals[side][key]``) and their trailing shapes.
GOAL_SHAPES = {
    "finger_q": (45,),
    "wrist_pos_p": (3,),
    "wrist_rot_p": (3, 3),
    "keypoints_p": (21, 3),
    "contacts": (16,),
    "contact_parts": (2,),
}


class EpisodeTensors:
    """The episode state of N envs (all tensors on ``device``, written in place by row).

    ``mass_top`` and ``mass_bottom`` (N,) are each env's object part masses (kg)."""

    layout: PackLayout | None = None  # where each tensor lives in ``buffers`` (src.envs.packing)

    def __init__(self, sides: Sequence[str], num_envs: int, device, mass_top=None, mass_bottom=None):
        n, self.sides, self.device = num_envs, tuple(sides), device
        with torch.device(device):
            self.goals = {s: {k: torch.zeros((n,) + shape) for k, shape in GOAL_SHAPES.items()} for s in sides}
            for s in sides:
                self.goals[s]["active"] = torch.zeros(n, dtype=torch.bool)
                self.goals[s]["part"] = torch.zeros(n, dtype=torch.long)
            self.reference_index = torch.zeros(n, dtype=torch.long)
            self.root_pos = {s: torch.zeros(n, 3) for s in sides}
            self.root_rot = {s: torch.eye(3).repeat(n, 1, 1) for s in sides}
            self.hold_q = {s: torch.zeros(n, 51) for s in sides}
            self.target_angle = torch.zeros(n)
            self.init_angle = torch.zeros(n)
            self.base_pos_init = torch.zeros(n, 3)
            self.base_rot_init = torch.eye(3).repeat(n, 1, 1)
            # The same orientations as quaternions (wxyz), written with them: info and observations
            # report quaternions every step, and a matrix -> quaternion conversion costs ~150 us on CPU.
            self.base_quat_init = torch.tensor([1.0, 0.0, 0.0, 0.0]).repeat(n, 1)
            self.base_pos_goal = torch.zeros(n, 3)  # where the base should be now (reward eq. 8)
            self.target_base_pos = torch.zeros(n, 3)
            self.target_base_rot = torch.eye(3).repeat(n, 1, 1)
            self.target_base_quat = torch.tensor([1.0, 0.0, 0.0, 0.0]).repeat(n, 1)
            # The base pose when the current synthesis stage began (the ``profile`` schedule's start).
            self.synthesis_start_pos = torch.zeros(n, 3)
            self.synthesis_start_rot = torch.eye(3).repeat(n, 1, 1)
            self.synthesis_wrist_pos = {s: torch.zeros(n, 3) for s in sides}  # ... and each wrist's (world)
            self.synthesis_wrist_rot = {s: torch.eye(3).repeat(n, 1, 1) for s in sides}
            self.stage = torch.zeros(n, dtype=torch.long)
            self.stage_steps = torch.zeros(n, dtype=torch.long)  # control steps since the stage began
            self.control = torch.zeros(n, dtype=torch.long)  # CONTROL_* of src.envs.step_math
            self.scripted_q = {s: torch.zeros(n, 51) for s in sides}  # targets of scripted stages
            # hand.wrist_action_mode=integrated: the wrist push the actions have summed up (action units)
            self.wrist_push = {s: torch.zeros(n, 3) for s in sides}
            # The most the part has opened and the base has risen in this episode (the step math's maxima).
            self.max_opening = torch.zeros(n)
            self.max_lift = torch.zeros(n)
            self.mass_top = torch.zeros(n) if mass_top is None else torch.as_tensor(mass_top, dtype=torch.float32)
            self.mass_bottom = (
                torch.zeros(n) if mass_bottom is None else torch.as_tensor(mass_bottom, dtype=torch.float32)
            )
        # ``buffers`` (one per dtype; every tensor above is a view of one) is the step math's input.
        self.layout, self.buffers = pack_in_place(self.as_dict())

    def __setattr__(self, name: str, value) -> None:
        tensor = self.layout is not None and isinstance(getattr(self, name, None), torch.Tensor)
        if tensor and value is not getattr(self, name):  # `x += 1` sets the same tensor back: fine
            raise AttributeError(
                f"episode.{name} is written in place (the step math reads a view of it): write into it "
                f"(episode.{name}[idx] = value or episode.{name}.copy_(value)) instead of assigning a new tensor"
            )
        super().__setattr__(name, value)

    def check_packed(self) -> None:
        """Raise if a tensor here was replaced rather than written into: the step math would not see it."""
        replaced = self.layout.replaced(self.as_dict(), self.buffers)
        if replaced:
            raise RuntimeError(
                f"episode tensors {replaced} were replaced by new tensors, which the step math does not "
                "read: write rows in place instead (x[idx] = value, x.copy_(value))"
            )

    def assign_reference(
        self, env_idx: torch.Tensor, bank: ReferenceBank, ref: torch.Tensor, kin: dict[str, HandKinematics]
    ) -> None:
        """Give envs ``env_idx`` the goals of references ``ref`` (both (b,) long, on ``device``)."""
        self.reference_index[env_idx] = ref
        for side in self.sides:
            g = self.goals[side]
            finger_q, wrist_pos_p, wrist_rot_p = (
                bank.finger_q[side][ref],
                bank.wrist_pos_p[side][ref],
                bank.wrist_rot_p[side][ref],
            )
            q_goal = torch.cat((torch.zeros(len(ref), 6, device=self.device), finger_q), -1)
            g["finger_q"][env_idx] = finger_q
            g["wrist_pos_p"][env_idx] = wrist_pos_p
            g["wrist_rot_p"][env_idx] = wrist_rot_p
            g["keypoints_p"][env_idx] = wrist_pos_p[:, None, :] + mat_vec(
                wrist_rot_p.unsqueeze(1), kin[side].keypoints_palm(q_goal)
            )
            g["contacts"][env_idx] = bank.contacts[side][ref]
            g["contact_parts"][env_idx] = bank.contact_parts[side][ref]
            g["active"][env_idx] = bank.active[side][ref]
            g["part"][env_idx] = bank.part[side][ref]

    def set_base_start(self, env_idx: torch.Tensor, base_pos_w: torch.Tensor, base_rot_w: torch.Tensor) -> None:
        self.base_pos_init[env_idx] = base_pos_w
        self.base_rot_init[env_idx] = base_rot_w
        self.base_quat_init[env_idx] = matrix_to_quat(base_rot_w)
        self.base_pos_goal[env_idx] = base_pos_w

    def set_targets(
        self,
        env_idx: torch.Tensor,
        target_angle: torch.Tensor | None = None,
        target_base_pos: torch.Tensor | None = None,
        target_base_rot: torch.Tensor | None = None,
    ) -> None:
        """Rewrite the targets of envs ``env_idx`` (any of them; the rest stay)."""
        if target_angle is not None:
            self.target_angle[env_idx] = target_angle
        if target_base_pos is not None:
            self.target_base_pos[env_idx] = target_base_pos
        if target_base_rot is not None:
            self.target_base_rot[env_idx] = target_base_rot
            self.target_base_quat[env_idx] = matrix_to_quat(target_base_rot)

    def set_stage(self, env_idx: torch.Tensor, stage: int, control: int) -> None:
        """Enter ``stage`` (driven by ``control``) in envs ``env_idx``; its clock starts at 0."""
        self.stage[env_idx] = stage
        self.stage_steps[env_idx] = 0
        self.control[env_idx] = control

    def as_dict(self) -> dict:
        """What the step math and action math read (the same tensors, not copies)."""
        return dict(
            goals=self.goals,
            reference_index=self.reference_index,
            root_pos=self.root_pos,
            root_rot=self.root_rot,
            target_angle=self.target_angle,
            init_angle=self.init_angle,
            base_pos_init=self.base_pos_init,
            base_rot_init=self.base_rot_init,
            base_quat_init=self.base_quat_init,
            base_pos_goal=self.base_pos_goal,
            target_base_pos=self.target_base_pos,
            target_base_rot=self.target_base_rot,
            target_base_quat=self.target_base_quat,
            synthesis_start_pos=self.synthesis_start_pos,
            synthesis_start_rot=self.synthesis_start_rot,
            synthesis_wrist_pos=self.synthesis_wrist_pos,
            synthesis_wrist_rot=self.synthesis_wrist_rot,
            stage=self.stage,
            stage_steps=self.stage_steps,
            control=self.control,
            mass_top=self.mass_top,
            mass_bottom=self.mass_bottom,
            hold_q=self.hold_q,
            scripted_q=self.scripted_q,
            max_opening=self.max_opening,
            max_lift=self.max_lift,
        )


def target_base_pose(
    base_pos_w: torch.Tensor, base_rot_w: torch.Tensor, offset: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """A target base pose relative to the initial one: offset (b, 6) = world position offset (m) and a
    world-frame rotation vector (rad) applied to the initial orientation -> (b, 3), (b, 3, 3)."""
    return base_pos_w + offset[:, :3], mat_mul(rotvec_to_matrix(offset[:, 3:]), base_rot_w)


def pose_from_vector(pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(b, 7) x, y, z, qw, qx, qy, qz -> position (b, 3), rotation (b, 3, 3)."""
    return pose[:, :3], quat_to_matrix(pose[:, 3:] / pose[:, 3:].norm(dim=-1, keepdim=True))


def approach_pose(wrist_pos_w: torch.Tensor, centre_w: torch.Tensor, offset: float) -> torch.Tensor:
    """Start ``offset`` m back from the reference wrist along object centre -> wrist, that direction's z halved
    (SPEC §8; the official ``pose_gen``). (b, 3), (b, 3) -> (b, 3)."""
    away = wrist_pos_w - centre_w
    away[:, 2] *= 0.5
    return wrist_pos_w + offset * away / away.norm(dim=-1, keepdim=True).clamp_min(1e-6)
