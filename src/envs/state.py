"""Reading the simulator once per control step into the batched states the features and rewards use."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

from src.mdp.features import HandGoal, HandState, ObjectState
from src.mdp.rotations import axis_rotation, quat_to_matrix

HINGE_AXIS_C = (0.0, 0.0, -1.0)  # every object's hinge in its canonical frame (ARCTIC convention)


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
    goal_errors: dict = field(default_factory=dict)  # side -> (rotation, keypoint) errors, filled lazily


def euler_rates_to_angvel(euler: torch.Tensor, rates: torch.Tensor) -> torch.Tensor:
    """Angular velocity (parent frame) of intrinsic x→y→z joints: (N, 3) angles, (N, 3) rates -> (N, 3)."""
    n = euler.shape[0]
    ex = torch.tensor([1.0, 0.0, 0.0], device=euler.device).expand(n, 3)
    ey = torch.tensor([0.0, 1.0, 0.0], device=euler.device).expand(n, 3)
    ez = torch.tensor([0.0, 0.0, 1.0], device=euler.device).expand(n, 3)
    rx = axis_rotation(0, euler[:, 0])
    rxy = rx @ axis_rotation(1, euler[:, 1])
    return (ex * rates[:, :1] + (rx @ ey.unsqueeze(-1)).squeeze(-1) * rates[:, 1:2]
            + (rxy @ ez.unsqueeze(-1)).squeeze(-1) * rates[:, 2:3])


def gather_state(env) -> EnvState:
    """One read of hands, object and contacts. ``env`` is a :class:`HandObjectEnv`."""
    dev = env.device
    n = env.num_envs
    base_pose = env.obj.pose
    base_pos, base_rot = base_pose.p.to(dev), quat_to_matrix(base_pose.q.to(dev))
    angle = env.obj.qpos[:, 0].to(dev)
    angle_vel = env.obj.qvel[:, 0].to(dev)
    if env.fix_base:
        base_linvel = torch.zeros(n, 3, device=dev)
        base_angvel = torch.zeros(n, 3, device=dev)
    else:
        base_linvel = env.obj.root_linear_velocity.to(dev)
        base_angvel = env.obj.root_angular_velocity.to(dev)
    axis_c = torch.tensor(HINGE_AXIS_C, device=dev)
    axis_w = (base_rot @ axis_c).reshape(n, 3)
    # The hinge passes through the object origin, so the top's origin is the base's and its
    # orientation is the base's turned by the angle about (0, 0, -1).
    top_rot = base_rot @ axis_rotation(2, -angle)
    top_angvel = base_angvel + axis_w * angle_vel[:, None]

    if getattr(env, "_contacts_valid", False):
        impulses = env.contacts.read().to(dev)  # (N, L_all, 2 parts, 3)
    else:
        impulses = torch.zeros(n, 16 * len(env.sides), 2, 3, device=dev)
    hands, objs = {}, {}
    finite = angle + angle_vel + base_pos.sum(-1)
    for i, side in enumerate(env.sides):
        robot = env.hand_agents[side].robot
        to_canonical = env.to_canonical[side]
        q, qd = robot.get_qpos().to(dev)[:, to_canonical], robot.get_qvel().to(dev)[:, to_canonical]
        root_pos, root_rot = env.root_pos[side], env.root_rot[side]
        kin = env.kin[side]
        wrist_pos_r, wrist_rot_r = kin.wrist_pose_root(q)
        wrist_pos_w = root_pos + (root_rot @ wrist_pos_r.unsqueeze(-1)).squeeze(-1)
        wrist_rot_w = root_rot @ wrist_rot_r
        linvel_w = (root_rot @ qd[:, 0:3].unsqueeze(-1)).squeeze(-1)
        angvel_w = (root_rot @ euler_rates_to_angvel(q[:, 3:6], qd[:, 3:6]).unsqueeze(-1)).squeeze(-1)
        keypoints_w = wrist_pos_w[:, None, :] + kin.keypoints_palm(q) @ wrist_rot_w.transpose(-1, -2)
        hand_imp = impulses[:, 16 * i: 16 * (i + 1)]
        on_top = env.part_name == "top"
        impulse = (hand_imp[:, :, 0] if on_top else hand_imp.sum(2)).norm(dim=-1)
        hands[side] = HandState(q, qd, wrist_pos_w, wrist_rot_w, linvel_w, angvel_w, keypoints_w, impulse)
        objs[side] = ObjectState(
            part_pos_w=base_pos,
            part_rot_w=top_rot if on_top else base_rot,
            part_linvel_w=base_linvel,
            part_angvel_w=top_angvel if on_top else base_angvel,
            base_pos_w=base_pos,
            base_linvel_w=base_linvel,
            base_angvel_w=base_angvel,
            angle=angle,
            angle_vel=angle_vel,
            axis_dir_w=axis_w,
            axis_point_w=base_pos,
            mass_part=env.mass_top if on_top else env.mass_bottom,
            mass_base=env.mass_bottom,
        )
        finite = finite + q.sum(-1) + qd.sum(-1) + impulse.sum(-1)
    return EnvState(hands, objs, angle, angle_vel, base_pos, base_rot, base_linvel, base_angvel, finite)


def hand_goal(env, side: str) -> HandGoal:
    g = env.goals[side]
    return HandGoal(g["finger_q"], g["wrist_rot_p"], g["keypoints_p"], g["contacts"], env.target_angle)
