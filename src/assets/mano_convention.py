"""Frame and joint-angle conventions shared by the open hand and MANO importers.

Canonical right-hand frame (MANO's rest frame): fingers point toward -x, the
palm faces -y, flexion is a positive rotation about +z, the index finger is on
the +z side. The left hand is the reflection x -> -x of the right one.

Each finger joint of the hand is a chain of three axis-aligned revolute joints
applied in the order x, y, z, so a joint's rotation is R = Rx(a) @ Ry(b) @ Rz(c)
(intrinsic x-y-z Euler angles). A MANO joint rotation is an axis-angle vector
expressed in the same axis-aligned rest frame, so converting it to those three
angles is all a MANO pose needs to drive the hand.

Joint order: MANO's 15 finger joints are index1..3, middle1..3, pinky1..3,
ring1..3, thumb1..3 -- exactly the order of :data:`FINGERS` -- so no
reordering happens here. D-Grasp orders its hand joints differently; map
anything imported from it by joint name, never by position. SAPIEN reports the
articulation's joints in yet another (breadth-first) order, see
:func:`sapien_joint_names`.

The hand's names and orders live here too (``src.assets.hand`` re-exports
them), so a MANO importer can build the same names without the generator.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

SIDES = ("right", "left")
FINGERS = ("index", "middle", "pinky", "ring", "thumb")  # MANO order
NUM_DOF = 51  # 6 wrist + 15 finger joints x 3 axes
TIP_KEYPOINT_INDICES = (4, 8, 12, 16, 20)
_AXES = "xyz"

NUM_FINGER_JOINTS = 15
NUM_FINGER_DOF = 3 * NUM_FINGER_JOINTS  # 45

# Reflecting x keeps the angle of a rotation about x and flips the sign of
# rotations about y and z.
MIRROR_SIGNS = np.array([1.0, -1.0, -1.0])
MIRROR_SIGNS.setflags(write=False)

__all__ = [
    "SIDES",
    "FINGERS",
    "NUM_DOF",
    "TIP_KEYPOINT_INDICES",
    "check_side",
    "wrist_joint_names",
    "joint_names",
    "sapien_joint_names",
    "sapien_to_canonical_index",
    "canonical_to_sapien_index",
    "contact_link_names",
    "keypoint_names",
    "NUM_FINGER_JOINTS",
    "NUM_FINGER_DOF",
    "MIRROR_SIGNS",
    "axis_angle_to_euler_xyz",
    "euler_xyz_to_axis_angle",
    "euler_xyz_to_matrix",
    "matrix_to_euler_xyz",
    "mano_pose_to_joint_angles",
    "mirror_joint_angles_to_left",
    "mirror_joint_angles_to_right",
]


# --- names and orders ---------------------------------------------------------
def check_side(side) -> str:
    if not isinstance(side, str) or side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    return side


def wrist_joint_names(side: str) -> list[str]:
    check_side(side)
    return [f"{side}_wrist_t{a}" for a in _AXES] + [f"{side}_wrist_r{a}" for a in _AXES]


def joint_names(side: str) -> list[str]:
    """The canonical 51-joint order: wrist, then finger by finger (URDF depth-first)."""
    names = wrist_joint_names(side)
    for finger in FINGERS:
        for k in (1, 2, 3):
            names += [f"{side}_{finger}{k}_{a}" for a in _AXES]
    return names


def sapien_joint_names(side: str) -> list[str]:
    """The 51 active joints in the order SAPIEN 3 reports them.

    SAPIEN sorts articulation links breadth-first (by depth, ties in URDF
    order), not depth-first, so ``get_active_joints()`` and ``get_qpos()``
    interleave the fingers: index1_x, middle1_x, ..., thumb1_x, index1_y, ...
    Every finger chain has the same depth profile, hence this closed form (the
    hand tests check it against SAPIEN). The canonical order of
    :func:`joint_names` stays the one for MANO poses, limits and forward
    kinematics; convert with the two index helpers below.
    """
    names = wrist_joint_names(side)
    for k in (1, 2, 3):
        for a in _AXES:
            names += [f"{side}_{finger}{k}_{a}" for finger in FINGERS]
    return names


def sapien_to_canonical_index(side: str) -> np.ndarray:
    """Indices ``idx`` with ``q_canonical = q_sapien[..., idx]``."""
    pos = {n: i for i, n in enumerate(sapien_joint_names(side))}
    return np.array([pos[n] for n in joint_names(side)])


def canonical_to_sapien_index(side: str) -> np.ndarray:
    """Indices ``idx`` with ``q_sapien = q_canonical[..., idx]``."""
    pos = {n: i for i, n in enumerate(joint_names(side))}
    return np.array([pos[n] for n in sapien_joint_names(side)])


def contact_link_names(side: str) -> list[str]:
    """Links that carry collision shapes: palm, then phalanges in MANO order."""
    check_side(side)
    return [f"{side}_palm"] + [f"{side}_{f}{k}" for f in FINGERS for k in (1, 2, 3)]


def keypoint_names(side: str) -> list[str]:
    """The 21 keypoint links (palm = wrist); tips sit at TIP_KEYPOINT_INDICES."""
    check_side(side)
    names = [f"{side}_palm"]
    for f in FINGERS:
        names += [f"{side}_{f}1", f"{side}_{f}2", f"{side}_{f}3", f"{side}_{f}_tip"]
    return names


# --- rotations ------------------------------------------------------------------
def _as_vec3(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {a.shape}")
    return a


def _as_mat3(m: np.ndarray, name: str) -> np.ndarray:
    m = np.asarray(m, dtype=np.float64)
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got {m.shape}")
    return m


def _euler_from_rotation(rot: Rotation) -> np.ndarray:
    # At gimbal lock (|b| = pi/2) scipy still returns a valid decomposition but
    # warns; hand poses reach it only transiently, so the warning is noise.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return rot.as_euler("XYZ")  # uppercase = intrinsic = Rx @ Ry @ Rz


def axis_angle_to_euler_xyz(aa: np.ndarray) -> np.ndarray:
    """Axis-angle (..., 3) -> intrinsic x-y-z Euler angles (..., 3)."""
    aa = _as_vec3(aa, "aa")
    flat = aa.reshape(-1, 3)
    if flat.shape[0] == 0:
        return np.zeros(aa.shape)
    return _euler_from_rotation(Rotation.from_rotvec(flat)).reshape(aa.shape)


def euler_xyz_to_axis_angle(euler: np.ndarray) -> np.ndarray:
    """Intrinsic x-y-z Euler angles (..., 3) -> axis-angle (..., 3), angle in [0, pi]."""
    euler = _as_vec3(euler, "euler")
    flat = euler.reshape(-1, 3)
    if flat.shape[0] == 0:
        return np.zeros(euler.shape)
    return Rotation.from_euler("XYZ", flat).as_rotvec().reshape(euler.shape)


def euler_xyz_to_matrix(euler: np.ndarray) -> np.ndarray:
    """Intrinsic x-y-z Euler angles (..., 3) -> rotation matrices (..., 3, 3)."""
    euler = _as_vec3(euler, "euler")
    flat = euler.reshape(-1, 3)
    if flat.shape[0] == 0:
        return np.zeros(euler.shape + (3,))
    return Rotation.from_euler("XYZ", flat).as_matrix().reshape(euler.shape + (3,))


def matrix_to_euler_xyz(mat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> intrinsic x-y-z Euler angles (..., 3)."""
    mat = _as_mat3(mat, "mat")
    flat = mat.reshape(-1, 3, 3)
    if flat.shape[0] == 0:
        return np.zeros(mat.shape[:-1])
    return _euler_from_rotation(Rotation.from_matrix(flat)).reshape(mat.shape[:-1])


def _as_pose45(pose: np.ndarray, name: str) -> np.ndarray:
    pose = np.asarray(pose, dtype=np.float64)
    if pose.ndim == 0 or pose.shape[-1] != NUM_FINGER_DOF:
        raise ValueError(f"{name} must have shape (..., {NUM_FINGER_DOF}), got {pose.shape}")
    return pose


def mano_pose_to_joint_angles(
    pose45: np.ndarray, mean45: np.ndarray | None = None
) -> np.ndarray:
    """MANO finger pose (15 axis-angles, flattened) -> 45 hand joint targets.

    ``mean45`` is MANO's ``hands_mean``; pass it when the pose was stored
    relative to the mean (MANO's ``flat_hand_mean=False`` convention), since
    the rotation that actually drives the joints is pose + mean. The result is
    ordered (index1_x, index1_y, index1_z, index2_x, ...), matching the 45
    finger joints of ``src.assets.hand.joint_names``.
    """
    pose45 = _as_pose45(pose45, "pose45")
    if mean45 is not None:
        pose45 = pose45 + _as_pose45(mean45, "mean45")
    aa = pose45.reshape(pose45.shape[:-1] + (NUM_FINGER_JOINTS, 3))
    return axis_angle_to_euler_xyz(aa).reshape(pose45.shape)


def _mirror(q45: np.ndarray) -> np.ndarray:
    q45 = _as_pose45(q45, "q45")
    per_joint = q45.reshape(q45.shape[:-1] + (NUM_FINGER_JOINTS, 3))
    return (per_joint * MIRROR_SIGNS).reshape(q45.shape)


def mirror_joint_angles_to_left(q45_right: np.ndarray) -> np.ndarray:
    """Right-hand finger joint angles -> the mirrored left-hand pose (x kept, y/z negated).

    The same sign flip also mirrors axis-angle vectors: for the reflection
    M = diag(-1, 1, 1), M R(n, t) M = R(-M n, t) and -M n = (n_x, -n_y, -n_z).
    """
    return _mirror(q45_right)


def mirror_joint_angles_to_right(q45_left: np.ndarray) -> np.ndarray:
    """Inverse of :func:`mirror_joint_angles_to_left` (the reflection is an involution)."""
    return _mirror(q45_left)
