"""Residual actions → PD targets (src.mdp.control), on hand-computed tensors."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from src.assets.hand import joint_names, open_hand_geometry
from src.mdp.control import ActionScales, residual_to_targets, wrist_target_root
from src.mdp.rotations import axis_rotation, quat_to_matrix

PAPER_SCALES = ActionScales(wrist_translation=0.001, wrist_rotation=0.01, fingers=0.015)  # SPEC §6

WIDE = 100.0


def rz(angle: float, n: int = 1) -> torch.Tensor:
    return axis_rotation(2, torch.full((n,), angle, dtype=torch.float64))


def t(*rows) -> torch.Tensor:
    return torch.tensor(rows, dtype=torch.float64)


def wide_limits(n: int = 51):
    return torch.full((n,), -WIDE, dtype=torch.float64), torch.full((n,), WIDE, dtype=torch.float64)


# --- scales ----------------------------------------------------------------------------------
def test_the_shipped_hand_config_has_the_paper_scales():
    from tests.conftest import compose_cfg

    s = ActionScales(**compose_cfg(["hand=open"]).hand.action_scales)
    assert s == PAPER_SCALES
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.fingers = 1.0  # type: ignore[misc]


def test_residual_to_targets_scales_each_block():
    lower, upper = wide_limits()
    q = torch.zeros(2, 51, dtype=torch.float64)
    q[:, 0:3] = 7.0  # the current wrist position is NOT the base of the translation residual
    q[:, 3:6] = t([0.1, 0.2, 0.3], [0.0, 0.0, 0.0])
    q[:, 6:] = 0.5
    wrist_target = t([0.1, 0.2, 0.3], [-0.1, 0.0, 0.0])
    action = torch.ones(2, 51, dtype=torch.float64)
    action[1] = -2.0
    out = residual_to_targets(action, q, wrist_target, lower, upper, PAPER_SCALES)
    assert out.shape == (2, 51)
    torch.testing.assert_close(out[0, 0:3], t(0.101, 0.201, 0.301))
    torch.testing.assert_close(out[1, 0:3], t(-0.102, -0.002, -0.002))
    torch.testing.assert_close(out[0, 3:6], t(0.11, 0.21, 0.31))
    torch.testing.assert_close(out[1, 3:6], t(-0.02, -0.02, -0.02))
    torch.testing.assert_close(out[0, 6:], torch.full((45,), 0.515, dtype=torch.float64))
    torch.testing.assert_close(out[1, 6:], torch.full((45,), 0.47, dtype=torch.float64))


def test_zero_action_holds_fingers_and_wrist_rotation_and_tracks_the_reference_wrist():
    lower, upper = wide_limits()
    g = torch.Generator().manual_seed(0)
    q = torch.randn(3, 51, generator=g, dtype=torch.float64)
    wrist_target = torch.randn(3, 3, generator=g, dtype=torch.float64)
    out = residual_to_targets(torch.zeros(3, 51, dtype=torch.float64), q, wrist_target, lower, upper, PAPER_SCALES)
    torch.testing.assert_close(out[:, 0:3], wrist_target)
    torch.testing.assert_close(out[:, 3:], q[:, 3:])


def test_custom_scales_are_used():
    lower, upper = wide_limits()
    scales = ActionScales(wrist_translation=1.0, wrist_rotation=2.0, fingers=3.0)
    out = residual_to_targets(
        torch.ones(1, 51, dtype=torch.float64),
        torch.zeros(1, 51, dtype=torch.float64),
        torch.zeros(1, 3, dtype=torch.float64),
        lower,
        upper,
        scales,
    )
    torch.testing.assert_close(out[0, :3], t(1.0, 1.0, 1.0))
    torch.testing.assert_close(out[0, 3:6], t(2.0, 2.0, 2.0))
    torch.testing.assert_close(out[0, 6:], torch.full((45,), 3.0, dtype=torch.float64))


def test_raw_actions_are_not_clipped_before_scaling():
    lower, upper = wide_limits()
    action = torch.zeros(1, 51, dtype=torch.float64)
    action[0, 0], action[0, 4], action[0, 10] = 50.0, -30.0, 40.0
    out = residual_to_targets(
        action,
        torch.zeros(1, 51, dtype=torch.float64),
        torch.zeros(1, 3, dtype=torch.float64),
        lower,
        upper,
        PAPER_SCALES,
    )
    assert out[0, 0].item() == pytest.approx(0.05)  # not 0.001
    assert out[0, 4].item() == pytest.approx(-0.3)  # not -0.01
    assert out[0, 10].item() == pytest.approx(0.6)  # not 0.015


def test_targets_are_clipped_to_the_hand_limits():
    geometry = open_hand_geometry("right")
    lower = torch.as_tensor(geometry.joint_lower.copy(), dtype=torch.float32)
    upper = torch.as_tensor(geometry.joint_upper.copy(), dtype=torch.float32)
    q = torch.zeros(3, 51)
    action = torch.zeros(3, 51)
    action[0] = 1e4
    action[1] = -1e4
    i = joint_names("right").index("right_index1_z")  # limits (-0.3, 1.6)
    action[2, i] = 50.0  # 0.75 rad: inside the limits, so kept even though |action| > 1
    out = residual_to_targets(action, q, torch.zeros(3, 3), lower, upper, PAPER_SCALES)
    torch.testing.assert_close(out[0], upper)
    torch.testing.assert_close(out[1], lower)
    assert out[2, i].item() == pytest.approx(0.75)
    assert ((out >= lower) & (out <= upper)).all()


def test_clipping_applies_to_the_wrist_translation_target_too():
    lower, upper = wide_limits()
    lower[0:3], upper[0:3] = -1.0, 1.0
    out = residual_to_targets(
        torch.zeros(1, 51, dtype=torch.float64),
        torch.zeros(1, 51, dtype=torch.float64),
        t([3.0, -3.0, 0.5]),
        lower,
        upper,
        PAPER_SCALES,
    )
    torch.testing.assert_close(out[0, :3], t(1.0, -1.0, 0.5))


def test_per_env_limits_broadcast():
    lower = torch.full((2, 51), -1.0)
    upper = torch.full((2, 51), 1.0)
    upper[1] = 0.5
    out = residual_to_targets(
        torch.full((2, 51), 1e3), torch.zeros(2, 51), torch.zeros(2, 3), lower, upper, PAPER_SCALES
    )
    torch.testing.assert_close(out, upper)


# --- wrist guidance -------------------------------------------------------------------------
def test_wrist_target_root_identity_frames():
    out = wrist_target_root(
        t([0.1, 0.2, 0.3]),
        torch.zeros(1, 3, dtype=torch.float64),
        rz(0.0),
        torch.zeros(1, 3, dtype=torch.float64),
        rz(0.0),
    )
    torch.testing.assert_close(out, t([0.1, 0.2, 0.3]))


def test_wrist_target_root_rotated_part_shifted_root():
    # Part at (1, 0, 0), turned 90° about z: the part-frame wrist (0.1, 0, 0) lies at (1, 0.1, 0) in the world.
    wrist_p = t([0.1, 0.0, 0.0])
    part_pos, part_rot = t([1.0, 0.0, 0.0]), rz(math.pi / 2)
    root_pos = t([0.0, 0.0, 0.5])
    out = wrist_target_root(wrist_p, part_pos, part_rot, root_pos, rz(0.0))
    torch.testing.assert_close(out, t([1.0, 0.1, -0.5]))


def test_wrist_target_root_rotated_root():
    # Same world point (1, 0.1, 0); root at (1, 0, 0) turned 90° about z: world +y is root +x.
    out = wrist_target_root(
        t([0.1, 0.0, 0.0]), t([1.0, 0.0, 0.0]), rz(math.pi / 2), t([1.0, 0.0, 0.0]), rz(math.pi / 2)
    )
    torch.testing.assert_close(out, t([0.1, 0.0, 0.0]))
    # Root turned −90° instead: world +y is root −x.
    out = wrist_target_root(
        t([0.1, 0.0, 0.0]), t([1.0, 0.0, 0.0]), rz(math.pi / 2), t([1.0, 0.0, 0.0]), rz(-math.pi / 2)
    )
    torch.testing.assert_close(out, t([-0.1, 0.0, 0.0]))


def test_wrist_target_root_follows_a_moving_part():
    """Opening the lid by θ about the hinge swings the target wrist with it."""
    wrist_p = t([0.2, 0.0, 0.05])
    root_pos, root_rot = t([0.0, -0.5, 0.0]), rz(0.0)
    for theta in (0.0, 0.5, 1.2):
        out = wrist_target_root(wrist_p, torch.zeros(1, 3, dtype=torch.float64), rz(theta), root_pos, root_rot)
        expected = t([0.2 * math.cos(theta), 0.2 * math.sin(theta) + 0.5, 0.05])
        torch.testing.assert_close(out, expected)


def test_wrist_target_root_matches_homogeneous_transforms():
    g = torch.Generator().manual_seed(1)
    n = 16
    wrist_p = torch.randn(n, 3, generator=g, dtype=torch.float64)
    part_pos, root_pos = (
        torch.randn(n, 3, generator=g, dtype=torch.float64),
        torch.randn(n, 3, generator=g, dtype=torch.float64),
    )
    part_rot = quat_to_matrix(torch.randn(n, 4, generator=g, dtype=torch.float64))
    root_rot = quat_to_matrix(torch.randn(n, 4, generator=g, dtype=torch.float64))

    def homogeneous(pos, rot):
        m = torch.eye(4, dtype=torch.float64).repeat(n, 1, 1)
        m[:, :3, :3], m[:, :3, 3] = rot, pos
        return m

    p = torch.cat((wrist_p, torch.ones(n, 1, dtype=torch.float64)), -1)[..., None]
    expected = (torch.linalg.inv(homogeneous(root_pos, root_rot)) @ homogeneous(part_pos, part_rot) @ p)[:, :3, 0]
    out = wrist_target_root(wrist_p, part_pos, part_rot, root_pos, root_rot)
    assert out.shape == (n, 3)
    torch.testing.assert_close(out, expected, atol=1e-12, rtol=0)
