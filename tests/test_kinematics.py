"""Torch forward kinematics of the open hand (src.mdp.kinematics), against the geometry and SAPIEN 3.

SAPIEN runs on the CPU PhysX system without a render system (the URDF has no visuals).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from src.assets.hand import (
    FINGERS,
    NUM_DOF,
    SIDES,
    TIP_KEYPOINT_INDICES,
    canonical_to_sapien_index,
    joint_names,
    keypoint_names,
    open_hand_geometry,
    sapien_to_canonical_index,
)
from src.mdp.kinematics import NUM_KEYPOINTS, HandKinematics
from src.mdp.rotations import axis_rotation, euler_xyz_to_matrix, quat_to_matrix

REPO = Path(__file__).resolve().parents[1]
URDF = {side: REPO / "assets" / "hands" / f"open_{side}.urdf" for side in SIDES}


@pytest.fixture(scope="module", params=SIDES)
def side(request):
    return request.param


@pytest.fixture(scope="module")
def kin(side):
    return HandKinematics(open_hand_geometry(side))


def _random_q(geometry, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.uniform(geometry.joint_lower, geometry.joint_upper, size=(n, NUM_DOF))
    q[:, :3] = rng.uniform(-0.3, 0.3, size=(n, 3))  # keep the wrist near the root
    return q


# --- geometry-only checks ---------------------------------------------------------
def test_attributes_follow_the_geometry(side, kin):
    geometry = open_hand_geometry(side)
    assert kin.side == side
    assert kin.finger_offsets.shape == (15, 3) and kin.tip_offsets.shape == (5, 3)
    assert kin.lower.dtype == torch.float32
    np.testing.assert_allclose(kin.lower.numpy(), geometry.joint_lower, atol=1e-6)
    np.testing.assert_allclose(kin.upper.numpy(), geometry.joint_upper, atol=1e-6)


def test_zero_pose_keypoints_are_cumulative_offsets(side, kin):
    geometry = open_hand_geometry(side)
    kp = kin.keypoints_palm(torch.zeros(2, NUM_DOF))
    assert kp.shape == (2, NUM_KEYPOINTS, 3)
    expected = [np.zeros(3)]
    for f in range(5):
        pos = np.zeros(3)
        for k in range(3):
            pos = pos + geometry.finger_joint_offsets[3 * f + k]
            expected.append(pos)
        expected.append(pos + geometry.tip_offsets[f])
    expected = np.array(expected)
    np.testing.assert_allclose(kp[0].numpy(), expected, atol=1e-7)
    np.testing.assert_allclose(kp[1].numpy(), expected, atol=1e-7)
    # Wrist at the palm origin, tips at TIP_KEYPOINT_INDICES.
    np.testing.assert_allclose(kp[0, 0].numpy(), 0.0)
    for f, i in enumerate(TIP_KEYPOINT_INDICES):
        np.testing.assert_allclose(
            kp[0, i].numpy(),
            geometry.finger_joint_offsets[3 * f : 3 * f + 3].sum(0) + geometry.tip_offsets[f],
            atol=1e-7,
        )


def test_zero_pose_middle_finger_is_about_hand_length(side, kin):
    kp = kin.keypoints_palm(torch.zeros(1, NUM_DOF))[0]
    assert kp[TIP_KEYPOINT_INDICES[1]].norm().item() == pytest.approx(0.19, rel=0.1)


def test_keypoints_ignore_the_wrist_joints(side, kin):
    """keypoints_palm is in the palm frame, so the six wrist joints cannot move it."""
    geometry = open_hand_geometry(side)
    q = torch.as_tensor(_random_q(geometry, 4, seed=1), dtype=torch.float32)
    q2 = q.clone()
    q2[:, :6] = torch.as_tensor(_random_q(geometry, 4, seed=2)[:, :6], dtype=torch.float32)
    torch.testing.assert_close(kin.keypoints_palm(q), kin.keypoints_palm(q2))


def test_flexing_one_joint_hand_computed(side, kin):
    """Bending index2 by c about z rotates only the distal keypoints about the index2 joint."""
    geometry = open_hand_geometry(side)
    names = joint_names(side)
    c = 0.7 if side == "right" else -0.7
    q = torch.zeros(1, NUM_DOF, dtype=torch.float64)
    q[0, names.index(f"{side}_index2_z")] = c
    kp = kin.keypoints_palm(q.float()).double()[0]
    rest = kin.keypoints_palm(torch.zeros(1, NUM_DOF))[0].double()
    # index keypoints are 1..4: index1, index2, index3, tip
    torch.testing.assert_close(kp[:3], rest[:3], atol=1e-7, rtol=0)
    rz = axis_rotation(2, torch.tensor(c, dtype=torch.float64))
    pivot = rest[2]
    for i in (3, 4):
        torch.testing.assert_close(kp[i], pivot + rz @ (rest[i] - pivot), atol=1e-6, rtol=0)
    torch.testing.assert_close(kp[5:], rest[5:], atol=1e-7, rtol=0)
    # Flexion brings the finger toward the palm side (-y).
    assert kp[4, 1] < rest[4, 1] - 0.01
    np.testing.assert_allclose(
        np.linalg.norm(geometry.finger_joint_offsets[2]), (kp[3] - kp[2]).norm().item(), atol=1e-6
    )


def test_bone_lengths_are_pose_invariant(side, kin):
    geometry = open_hand_geometry(side)
    q = torch.as_tensor(_random_q(geometry, 16, seed=3), dtype=torch.float32)
    kp = kin.keypoints_palm(q)
    rest = kin.keypoints_palm(torch.zeros(1, NUM_DOF))
    for f in range(5):
        base = 1 + 4 * f
        for a, b in ((base, base + 1), (base + 1, base + 2), (base + 2, base + 3)):
            torch.testing.assert_close(
                (kp[:, b] - kp[:, a]).norm(dim=-1), (rest[:, b] - rest[:, a]).norm(dim=-1).expand(16), atol=1e-6, rtol=0
            )


def test_wrist_pose_root_hand_computed(side, kin):
    q = torch.zeros(3, NUM_DOF)
    q[:, :6] = torch.tensor(
        [[0.1, -0.2, 0.3, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.5], [0.0, 0.0, 0.0, 0.2, -0.4, 0.6]]
    )
    pos, rot = kin.wrist_pose_root(q)
    assert pos.shape == (3, 3) and rot.shape == (3, 3, 3)
    torch.testing.assert_close(pos, q[:, :3])
    torch.testing.assert_close(rot[0], torch.eye(3))
    torch.testing.assert_close(rot[1], axis_rotation(2, torch.tensor(0.5)))
    torch.testing.assert_close(rot[2], euler_xyz_to_matrix(q[2, 3:6]))


def test_clip_to_limits(side, kin):
    geometry = open_hand_geometry(side)
    q = torch.full((2, NUM_DOF), 10.0)
    q[1] = -10.0
    out = kin.clip(q)
    np.testing.assert_allclose(out[0].numpy(), geometry.joint_upper, atol=1e-6)
    np.testing.assert_allclose(out[1].numpy(), geometry.joint_lower, atol=1e-6)
    inside = torch.as_tensor(_random_q(geometry, 4, seed=4), dtype=torch.float32)
    torch.testing.assert_close(kin.clip(inside), inside)


# --- SAPIEN ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def articulations():
    sapien = pytest.importorskip("sapien")
    scenes, arts = [], {}
    for s in SIDES:
        px = sapien.physx.PhysxCpuSystem()
        scene = sapien.Scene([px])
        loader = scene.create_urdf_loader()
        loader.fix_root_link = True
        builder = loader.load_file_as_articulation_builder(str(URDF[s]))
        for link in builder.link_builders:  # a physics-only scene has no render system for the visuals
            link.visual_records.clear()
        arts[s] = builder.build()
        scenes.append(scene)  # the articulation lives only as long as its scene
    yield arts
    scenes.clear()


def _pose_matrix(pose) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(torch.as_tensor(np.asarray(pose.q, dtype=np.float64))).numpy()
    m[:3, 3] = pose.p
    return m


def _sapien_links(art, side, q_canonical):
    art.set_qpos(np.asarray(q_canonical, dtype=np.float32)[canonical_to_sapien_index(side)])
    # The joint order round-trips through SAPIEN's own (breadth-first) order.
    np.testing.assert_allclose(np.asarray(art.get_qpos())[sapien_to_canonical_index(side)], q_canonical, atol=1e-6)
    return {link.name: _pose_matrix(link.entity_pose) for link in art.links}


def test_sapien_active_joint_order_is_the_index_helpers(articulations, side):
    reported = [j.name for j in articulations[side].get_active_joints()]
    np.testing.assert_array_equal(np.array(reported)[sapien_to_canonical_index(side)], joint_names(side))
    np.testing.assert_array_equal(np.array(joint_names(side))[canonical_to_sapien_index(side)], reported)


def test_keypoints_match_sapien(articulations, side, kin):
    geometry = open_hand_geometry(side)
    qs = _random_q(geometry, 6, seed=5)
    ours = kin.keypoints_palm(torch.as_tensor(qs, dtype=torch.float32)).numpy()
    names = keypoint_names(side)
    for n, q in enumerate(qs):
        links = _sapien_links(articulations[side], side, q)
        palm_inv = np.linalg.inv(links[f"{side}_palm"])
        sim = np.array([(palm_inv @ links[name])[:3, 3] for name in names])
        np.testing.assert_allclose(ours[n], sim, atol=1e-4, err_msg=f"{side} pose {n}")


def test_keypoints_match_sapien_at_the_limits(articulations, side, kin):
    """All joints at their lower, then upper limits (large, far-from-zero angles)."""
    geometry = open_hand_geometry(side)
    names = keypoint_names(side)
    for q in (geometry.joint_lower.copy(), geometry.joint_upper.copy()):
        q[:3] = 0.1
        ours = kin.keypoints_palm(torch.as_tensor(q[None], dtype=torch.float32))[0].numpy()
        links = _sapien_links(articulations[side], side, q)
        palm_inv = np.linalg.inv(links[f"{side}_palm"])
        sim = np.array([(palm_inv @ links[name])[:3, 3] for name in names])
        np.testing.assert_allclose(ours, sim, atol=1e-4)


def test_wrist_pose_root_matches_sapien(articulations, side, kin):
    geometry = open_hand_geometry(side)
    qs = _random_q(geometry, 6, seed=6)
    pos, rot = kin.wrist_pose_root(torch.as_tensor(qs, dtype=torch.float32))
    for n, q in enumerate(qs):
        links = _sapien_links(articulations[side], side, q)
        rel = np.linalg.inv(links[f"{side}_root"]) @ links[f"{side}_palm"]
        np.testing.assert_allclose(pos[n].numpy(), rel[:3, 3], atol=1e-4)
        np.testing.assert_allclose(rot[n].numpy(), rel[:3, :3], atol=1e-4)


def test_world_keypoints_from_wrist_and_palm_keypoints_match_sapien(articulations, side, kin):
    """root ∘ wrist_pose_root ∘ keypoints_palm gives the world keypoints the simulator reports."""
    geometry = open_hand_geometry(side)
    qs = _random_q(geometry, 3, seed=7)
    qt = torch.as_tensor(qs, dtype=torch.float32)
    pos, rot = kin.wrist_pose_root(qt)
    kp_root = (kin.keypoints_palm(qt) @ rot.transpose(-1, -2) + pos[:, None, :]).numpy()
    names = keypoint_names(side)
    for n, q in enumerate(qs):
        links = _sapien_links(articulations[side], side, q)
        root_inv = np.linalg.inv(links[f"{side}_root"])
        sim = np.array([(root_inv @ links[name])[:3, 3] for name in names])
        np.testing.assert_allclose(kp_root[n], sim, atol=1e-4)


def test_fingers_constant_matches_keypoint_layout():
    assert len(FINGERS) * 4 + 1 == NUM_KEYPOINTS
