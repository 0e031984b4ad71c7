"""Reading the simulator once per control step, and the batched states the features and rewards use.

Two halves, so the math can be compiled (``sim.compile``) and runs the same on both backends:

- :class:`CpuSimReader` and :func:`read_sim_batched` are the simulator boundary: joint states in
  canonical MANO order, the object's root pose and twist, its hinge angle, per-link contact
  impulses, as :class:`SimReadout`'s flat form (one row per env). On CPU the reader calls SAPIEN
  directly (one ManiSkill struct access costs more than the PhysX call behind it) and builds the
  row in NumPy; on GPU it takes ManiSkill's batched tensors.
- :func:`state_from_readout` is a pure function of batched tensors: forward kinematics of the
  hands, wrist twist, the object part's frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from src.assets.hand import NUM_DOF
from src.envs.compiled import register_tree_node
from src.mdp.features import HandGoal, HandState, ObjectState
from src.mdp.kinematics import HandKinematics
from src.mdp.rotations import axis_rotation, mat_mul, mat_vec, quat_to_matrix

HINGE_AXIS_C = (0.0, 0.0, -1.0)  # every object's hinge in its canonical frame (ARCTIC convention)
CONTACT_LINKS_PER_HAND = 16


@register_tree_node
@dataclass
class SimReadout:
    """Everything read from the simulator in one control step, batched over N envs.

    The readers hand it over as one (N, K) tensor, each env's row these fields in order (hands in
    the env's ``sides`` order, each hand's q then qd): one input for the compiled step math, and on
    CPU one array to build (:meth:`unflatten`, :meth:`flatten`).
    """

    base_pos_w: torch.Tensor  # (N, 3)
    base_quat_w: torch.Tensor  # (N, 4) wxyz
    base_linvel_w: torch.Tensor  # (N, 3), zeros with a fixed base
    base_angvel_w: torch.Tensor  # (N, 3)
    angle: torch.Tensor  # (N,) hinge angle
    angle_vel: torch.Tensor  # (N,)
    q: dict[str, torch.Tensor]  # side -> (N, 51) joint angles, canonical order
    qd: dict[str, torch.Tensor]  # side -> (N, 51)
    impulses: torch.Tensor  # (N, 16·H, 2 parts (top, bottom), 3) N·s over the last substep

    @staticmethod
    def width(num_hands: int) -> int:
        """K, the row length of the flat form for ``num_hands`` hands."""
        return _HANDS_START + num_hands * (2 * NUM_DOF + CONTACT_LINKS_PER_HAND * 2 * 3)

    @classmethod
    def unflatten(cls, flat: torch.Tensor, sides: Sequence[str]) -> SimReadout:
        """The fields as views of ``flat`` (N, K)."""
        n, h = flat.shape[0], len(sides)
        q, qd, at = {}, {}, _HANDS_START
        for side in sides:
            q[side], qd[side] = flat[:, at : at + NUM_DOF], flat[:, at + NUM_DOF : at + 2 * NUM_DOF]
            at += 2 * NUM_DOF
        return cls(
            flat[:, 0:3],
            flat[:, 3:7],
            flat[:, 7:10],
            flat[:, 10:13],
            flat[:, 13],
            flat[:, 14],
            q,
            qd,
            flat[:, at:].reshape(n, CONTACT_LINKS_PER_HAND * h, 2, 3),
        )

    def flatten(self) -> torch.Tensor:
        """The (N, K) form: ``unflatten``'s inverse."""
        n = self.angle.shape[0]
        hands = [t for side in self.q for t in (self.q[side], self.qd[side])]
        parts = [self.base_pos_w, self.base_quat_w, self.base_linvel_w, self.base_angvel_w]
        parts += [self.angle[:, None], self.angle_vel[:, None], *hands, self.impulses.reshape(n, -1)]
        return torch.cat(parts, 1)


#: Where the hands' columns start in SimReadout's flat form (after the object's 15).
_HANDS_START = 15


@dataclass
class EnvState:
    hands: dict[str, HandState]
    obj: dict[str, ObjectState]  # per hand: the object seen from the part that hand acts on
    angle: torch.Tensor  # (N,)
    angle_vel: torch.Tensor  # (N,)
    base_pos_w: torch.Tensor  # (N, 3)
    base_rot_w: torch.Tensor  # (N, 3, 3)
    base_linvel_w: torch.Tensor  # (N, 3)
    base_angvel_w: torch.Tensor  # (N, 3)
    finite_check: torch.Tensor  # (N,) sum of everything read; NaN/inf marks a broken simulation


class CpuSimReader:
    """The simulator read for the CPU backend (one env): SAPIEN's own calls, no ManiSkill structs."""

    def __init__(self, env):
        self.obj = env.obj._objs[0]
        self.fix_base = env.fix_base
        self.hands = [
            (env.hand_agents[side].robot._objs[0], np.asarray(env.to_canonical[side].cpu())) for side in env.sides
        ]
        self.contacts = env.contacts
        self.zeros = np.zeros(3, dtype=np.float32)
        self.no_contacts = np.zeros(int(np.prod(env.contacts.shape)), dtype=np.float32)  # read_array()'s size

    def read(self, contacts: bool = True) -> torch.Tensor:
        """:class:`SimReadout`'s flat form (1, K), from one array built by one concatenation; zero
        impulses unless ``contacts`` (PhysX's are stale until the first substep after a reset).

        A fresh array each step: the tensor wraps it without a copy and outlives the step (the env
        keeps the last readout)."""
        pose = self.obj.get_root_pose()
        linvel = self.zeros if self.fix_base else self.obj.get_root_linear_velocity()
        angvel = self.zeros if self.fix_base else self.obj.get_root_angular_velocity()
        parts = [pose.p, pose.q, linvel, angvel, self.obj.get_qpos()[:1], self.obj.get_qvel()[:1]]
        for art, idx in self.hands:
            parts += [art.get_qpos()[idx], art.get_qvel()[idx]]
        parts.append(self.contacts.read_array() if contacts else self.no_contacts)
        return torch.from_numpy(np.concatenate(parts, dtype=np.float32)[None])


def read_sim_batched(env) -> torch.Tensor:
    """The simulator read for the GPU backend, ManiSkill's batched views of all sub-scenes, in
    :class:`SimReadout`'s flat form (N, K)."""
    dev, n = env.device, env.num_envs
    pose = env.obj.pose
    zeros = torch.zeros(n, 3, device=dev)
    linvel = zeros if env.fix_base else env.obj.root_linear_velocity
    angvel = zeros if env.fix_base else env.obj.root_angular_velocity
    q, qd = {}, {}
    for side in env.sides:
        robot = env.hand_agents[side].robot
        q[side] = robot.get_qpos()[:, env.to_canonical[side]]
        qd[side] = robot.get_qvel()[:, env.to_canonical[side]]
    impulses = env.contacts.read() * env._contacts_valid[:, None, None, None]  # none before the first step
    return SimReadout(pose.p, pose.q, linvel, angvel, env.obj.qpos[:, 0], env.obj.qvel[:, 0], q, qd, impulses).flatten()


def euler_rates_to_angvel(euler: torch.Tensor, rates: torch.Tensor) -> torch.Tensor:
    """Angular velocity (parent frame) of intrinsic x→y→z joints: (N, 3) angles, (N, 3) rates -> (N, 3).

    ω = ė_x·x̂ + ė_y·Rx ŷ + ė_z·Rx Ry ẑ, written out: Rx ŷ = (0, cos a, sin a) and
    Rx Ry ẑ = (sin b, −sin a cos b, cos a cos b).
    """
    a, b = euler[:, 0], euler[:, 1]
    ca, sa, cb, sb = torch.cos(a), torch.sin(a), torch.cos(b), torch.sin(b)
    rx, ry, rz = rates.unbind(-1)
    return torch.stack((rx + rz * sb, ry * ca - rz * sa * cb, ry * sa + rz * ca * cb), -1)


#: Part indices of the per-env, per-hand ``part`` tensors: the frame a hand's goals live in.
PART_TOP, PART_BASE = 0, 1


def state_from_readout(
    r: SimReadout,
    kin: dict[str, HandKinematics],
    root_pos_w: dict[str, torch.Tensor],
    root_rot_w: dict[str, torch.Tensor],
    part: dict[str, torch.Tensor],
    contact_parts: dict[str, torch.Tensor],
    mass_top: torch.Tensor,
    mass_bottom: torch.Tensor,
) -> EnvState:
    """Hands and object from one readout; per side ``kin``, ``root_*``, and per env and side:

    ``part[side]`` (N,) long, :data:`PART_TOP` or :data:`PART_BASE`: the part whose frame the hand's
    goals and object features use; ``contact_parts[side]`` (N, 2) 0/1 over (top, bottom): whose
    contacts count as the hand's contact impulse (the top only for articulation, both for a grasp,
    the bottom only for a hand holding the base).
    """
    base_rot = quat_to_matrix(r.base_quat_w)
    axis_w = base_rot[:, :, 2] * HINGE_AXIS_C[2]  # base_rot @ (0, 0, -1)
    # The hinge passes through the object origin, so the top's origin is the base's and its
    # orientation is the base's turned by the angle about (0, 0, -1).
    top_rot = mat_mul(base_rot, axis_rotation(2, -r.angle))
    top_angvel = r.base_angvel_w + axis_w * r.angle_vel[:, None]
    hands, objs = {}, {}
    finite = r.angle + r.angle_vel + r.base_pos_w.sum(-1)
    for i, (side, q) in enumerate(r.q.items()):
        on_top = part[side] == PART_TOP
        objs[side] = ObjectState(
            part_pos_w=r.base_pos_w,
            part_rot_w=torch.where(on_top[:, None, None], top_rot, base_rot),
            part_linvel_w=r.base_linvel_w,
            part_angvel_w=torch.where(on_top[:, None], top_angvel, r.base_angvel_w),
            base_pos_w=r.base_pos_w,
            base_linvel_w=r.base_linvel_w,
            base_angvel_w=r.base_angvel_w,
            angle=r.angle,
            angle_vel=r.angle_vel,
            axis_dir_w=axis_w,
            axis_point_w=r.base_pos_w,
            mass_part=torch.where(on_top, mass_top, mass_bottom),
            mass_base=mass_bottom,
        )
        qd = r.qd[side]
        root_pos, root_rot = root_pos_w[side], root_rot_w[side]
        wrist_pos_r, wrist_rot_r = kin[side].wrist_pose_root(q)
        wrist_pos_w = root_pos + mat_vec(root_rot, wrist_pos_r)
        wrist_rot_w = mat_mul(root_rot, wrist_rot_r)
        # One product for both wrist velocities: [v, ω] rotated from the root frame to the world.
        twist_r = torch.stack((qd[:, 0:3], euler_rates_to_angvel(q[:, 3:6], qd[:, 3:6])), 1)  # (N, 2, 3)
        twist_w = mat_vec(root_rot.unsqueeze(1), twist_r)
        keypoints_w = wrist_pos_w[:, None, :] + mat_vec(wrist_rot_w.unsqueeze(1), kin[side].keypoints_palm(q))
        hand_imp = r.impulses[:, CONTACT_LINKS_PER_HAND * i : CONTACT_LINKS_PER_HAND * (i + 1)]  # (N, 16, 2, 3)
        impulse = (hand_imp * contact_parts[side][:, None, :, None]).sum(2).norm(dim=-1)
        hands[side] = HandState(q, qd, wrist_pos_w, wrist_rot_w, twist_w[:, 0], twist_w[:, 1], keypoints_w, impulse)
        finite = finite + q.sum(-1) + qd.sum(-1) + impulse.sum(-1)
    return EnvState(hands, objs, r.angle, r.angle_vel, r.base_pos_w, base_rot, r.base_linvel_w, r.base_angvel_w, finite)


def hand_goal(goals: dict[str, torch.Tensor], target_angle: torch.Tensor) -> HandGoal:
    return HandGoal(goals["finger_q"], goals["wrist_rot_p"], goals["keypoints_p"], goals["contacts"], target_angle)
