"""Batched forward kinematics of the MANO-topology hand in torch.

The hand's joint frames are pure translations of each other with x→y→z revolutes, so the pose of
every keypoint follows from the 51 joint angles and the constant offsets of the hand geometry.
Computing keypoints this way needs no per-link queries to the simulator (the same code runs on
CPU and GPU), and it is how goal keypoints are made from a reference's joint angles.
"""

from __future__ import annotations

import numpy as np
import torch

from src.mdp.rotations import euler_xyz_to_matrix

NUM_KEYPOINTS = 21


class HandKinematics:
    """Forward kinematics for one hand geometry (see ``src.assets.hand.HandGeometry``)."""

    def __init__(self, geometry, device: torch.device | str = "cpu"):
        self.side = geometry.side
        self.finger_offsets = torch.tensor(np.array(geometry.finger_joint_offsets), dtype=torch.float32, device=device)  # (15, 3)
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
        finger_q = q[:, 6:51].reshape(n, 5, 3, 3)  # finger, joint, (x, y, z)
        rots = euler_xyz_to_matrix(finger_q)  # (N, 5, 3, 3, 3)
        offsets = self.finger_offsets.reshape(5, 3, 3)
        points = [q.new_zeros(n, 3)]
        for f in range(5):
            pos = q.new_zeros(n, 3)
            rot = torch.eye(3, dtype=q.dtype, device=q.device).expand(n, 3, 3)
            for k in range(3):
                pos = pos + (rot @ offsets[f, k].unsqueeze(-1)).squeeze(-1)
                points.append(pos)
                rot = rot @ rots[:, f, k]
            points.append(pos + (rot @ self.tip_offsets[f].unsqueeze(-1)).squeeze(-1))
        return torch.stack(points, dim=1)

    def clip(self, q: torch.Tensor) -> torch.Tensor:
        return torch.maximum(torch.minimum(q, self.upper), self.lower)
