"""Batched forward kinematics of the MANO-topology hand in torch.

The hand's joint frames are pure translations of each other with x→y→z revolutes, so the pose of
every keypoint follows from the 51 joint angles and the constant offsets of the hand geometry.
Computing keypoints this way needs no per-link queries to the simulator (the same code runs on
CPU and GPU), and it is how goal keypoints are made from a reference's joint angles.
"""

from __future__ import annotations

import numpy as np
import torch

from src.mdp.rotations import euler_xyz_to_matrix, mat_mul, mat_vec

NUM_KEYPOINTS = 21


class HandKinematics:
    """Forward kinematics for one hand geometry (see ``src.assets.hand.HandGeometry``)."""

    def __init__(self, geometry, device: torch.device | str = "cpu"):
        self.side = geometry.side
        self.finger_offsets = torch.tensor(
            np.array(geometry.finger_joint_offsets), dtype=torch.float32, device=device
        )  # (15, 3)
        self.tip_offsets = torch.tensor(np.array(geometry.tip_offsets), dtype=torch.float32, device=device)  # (5, 3)
        self.lower = torch.tensor(np.array(geometry.joint_lower), dtype=torch.float32, device=device)  # (51,)
        self.upper = torch.tensor(np.array(geometry.joint_upper), dtype=torch.float32, device=device)

    def wrist_pose_root(self, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Palm (wrist) frame in the hand's root frame: q (N, 51) -> pos (N, 3), rot (N, 3, 3)."""
        return q[:, 0:3], euler_xyz_to_matrix(q[:, 3:6])

    def keypoints_palm(self, q: torch.Tensor) -> torch.Tensor:
        """21 keypoints in the palm frame: q (N, 51) -> (N, 21, 3).

        Order: wrist, then per finger (index, middle, pinky, ring, thumb) joints 1, 2, 3 and the tip.
        """
        n = q.shape[0]
        rots = euler_xyz_to_matrix(q[:, 6:51].reshape(n, 5, 3, 3))  # (N, finger, joint, 3, 3)
        offsets = self.finger_offsets.reshape(5, 3, 3)
        # The five fingers are independent chains from the palm: walk them in parallel.
        pos = q.new_zeros(n, 5, 3)
        rot = torch.eye(3, dtype=q.dtype, device=q.device).expand(n, 5, 3, 3)
        joints = []
        for k in range(3):
            pos = pos + mat_vec(rot, offsets[:, k])
            joints.append(pos)
            rot = mat_mul(rot, rots[:, :, k])
        tips = pos + mat_vec(rot, self.tip_offsets)
        per_finger = torch.stack((*joints, tips), dim=2)  # (N, 5, 4, 3): joints 1-3, tip
        return torch.cat((q.new_zeros(n, 1, 3), per_finger.reshape(n, 20, 3)), dim=1)

    def clip(self, q: torch.Tensor) -> torch.Tensor:
        return torch.maximum(torch.minimum(q, self.upper), self.lower)
