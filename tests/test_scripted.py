"""The scripted controller (method=scripted): the shipped references are solvable in the policy's
action space, and the controller reads only the policy's observation."""

from __future__ import annotations

import pytest
import torch

from src.eval.scripted import opening_direction_root, root_from_wrist
from src.mdp.control import opening_frame_w
from src.mdp.features import FEATURE_DIM
from src.mdp.features import FEATURE_SLICES as F
from src.mdp.rotations import axis_rotation, mat_mul, mat_vec, rotvec_to_matrix, vec_mat
from tests.conftest import compose_cfg


def test_the_opening_direction_read_from_the_features_is_the_hinge_tangent_in_the_root_frame():
    """Build Φ's blocks from a known scene and check the controller recovers the root-frame push."""
    gen = torch.Generator().manual_seed(0)
    n = 5
    base_rot = rotvec_to_matrix(torch.randn(n, 3, generator=gen) * 0.4)
    base_pos = torch.randn(n, 3, generator=gen) * 0.1
    angle = torch.rand(n, generator=gen) * 1.2
    axis_w = -base_rot[:, :, 2]  # every hinge: (0, 0, -1) in the object frame
    part_rot = mat_mul(base_rot, axis_rotation(2, -angle))
    ref_rot_p = rotvec_to_matrix(torch.randn(n, 3, generator=gen))  # the reference wrist in the part frame
    wrist_p = torch.randn(n, 3, generator=gen) * 0.1 + torch.tensor([0.15, 0.0, 0.05])
    root_rot = mat_mul(base_rot, ref_rot_p)  # the root frame: the reference wrist on the closed object
    wrist_rot = mat_mul(mat_mul(part_rot, ref_rot_p), rotvec_to_matrix(torch.randn(n, 3, generator=gen) * 0.2))
    wrist_w = base_pos + mat_vec(part_rot, wrist_p)
    foot = base_pos + ((wrist_w - base_pos) * axis_w).sum(-1, keepdim=True) * axis_w
    features = torch.zeros(n, FEATURE_DIM)
    features[:, F["axis_dir_h"]] = vec_mat(axis_w, wrist_rot)
    features[:, F["wrist_to_axis_h"]] = vec_mat(foot - wrist_w, wrist_rot)
    features[:, F["angle"]] = angle[:, None]
    from src.mdp.rotations import matrix_to_rotvec

    rot_err = matrix_to_rotvec(mat_mul(wrist_rot.transpose(-1, -2), mat_mul(part_rot, ref_rot_p)))
    features[:, F["wrist_rotation_error_h"]] = rot_err
    torch.testing.assert_close(
        root_from_wrist(features[:, F["axis_dir_h"]], angle, rot_err),
        mat_mul(wrist_rot.transpose(-1, -2), root_rot),
        atol=1e-5,
        rtol=0,
    )
    want_w = opening_frame_w(wrist_w, base_pos, axis_w)[:, :, 0]  # the tangent: where the wrist moves as it opens
    torch.testing.assert_close(opening_direction_root(features), vec_mat(want_w, root_rot), atol=1e-5, rtol=0)


def test_scripted_articulation_tracks_the_target_on_the_held_out_box_reference(tmp_path):
    from src.eval.evaluation import evaluate

    cfg = compose_cfg(
        [
            "method=scripted",
            "task.hands=[right]",
            "objects.names=[box]",
            "objects.reference_split=test",
            "eval.target_angles=[0.5,1.25]",
            "eval.max_references=1",
        ],
        config_name="evaluate",
    )
    doc = evaluate(cfg, None, tmp_path, "articulate", fix_base=True)
    assert doc["n_trials"] == 2 and doc["method"] == "scripted"
    assert doc["track_a"] == 1.0 and doc["aae"] < 0.1  # both targets within 0.1 rad
    assert 0.8 < doc["angle_slope"] < 1.2


def test_scripted_grasp_lifts_and_carries_the_box_to_its_target_pose(tmp_path):
    from src.eval.evaluation import evaluate

    cfg = compose_cfg(
        [
            "method=scripted",
            "task=grasp",
            "task.hands=[right]",
            "objects.names=[box]",
            "objects.reference_split=test",
            "eval.grasp_poses=1",
            "eval.max_references=1",
        ],
        config_name="evaluate",
    )
    doc = evaluate(cfg, None, tmp_path, "grasp", fix_base=False)
    assert doc["n_trials"] == 1 and doc["episode_steps"] == 600  # the protocol's 300 + 300 steps
    assert doc["suc_g"] == 1.0 and doc["pe"] < 0.05


def test_scripted_needs_the_articulation_features():
    from tensordict import TensorDict

    from src.eval.scripted import ScriptedGains, scripted_policy
    from src.mdp.control import ActionScales

    policy = scripted_policy(ScriptedGains(0.0, 0.1, 0.0, 0.01, 0.0), ActionScales(0.005, 0.01, 0.015))
    with pytest.raises(ValueError, match="method.features.articulation=true"):
        policy("right", TensorDict({"policy": torch.zeros(2, FEATURE_DIM - 9)}, batch_size=[2]))
