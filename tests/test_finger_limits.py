"""Finger limits: anatomical, wide enough for MANO-like poses, and containing every committed reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from src.assets.finger_limits import FINGER_LIMITS_DEG, clipping_summary, finger_limits_rad, outside_counts
from src.assets.hand import FINGERS, SIDES, joint_names, open_hand_geometry
from src.assets.mano_convention import axis_angle_to_euler_xyz, mirror_joint_angles_to_left
from src.references.schema import load_references

REPO = Path(__file__).resolve().parents[1]

# Functional flexion of everyday grasps, degrees (Bain et al. 2015): MCP 19-71, PIP 23-87, DIP 10-64.
FUNCTIONAL_FLEXION = ((19.0, 71.0), (23.0, 87.0), (10.0, 64.0))
# How far each finger's flexion plane is turned from MANO's canonical one (the fingers fan out).
FAN_DEG = {"index": 10.0, "middle": 0.0, "pinky": -20.0, "ring": -10.0}


def synthetic_mano_sample(frames: int = 2000, seed: int = 0) -> np.ndarray:
    """(frames, 45) right-hand joint angles of MANO-like grasps.

    Long fingers flex within the functional ranges about an axis turned by the finger's fan angle,
    so a pure anatomical flexion shows on MANO's x and y axes too (as fitted MANO poses do), with a
    little abduction (MCP, sd 8 deg) and roll (sd 5 deg); the thumb flexes toward the palm (x, 0-70
    deg at the CMC, 0-45 at the MCP, 0-60 at the IP) with some abduction and rotation (sd 10 deg).
    """
    rng = np.random.default_rng(seed)
    rad = np.radians
    aa = np.zeros((frames, 15, 3))
    for i, f in enumerate(FINGERS):
        for k in range(3):
            if f == "thumb":
                hi = (70.0, 45.0, 60.0)[k]
                euler = np.stack([rng.uniform(0, hi, frames), rng.normal(0, 10, frames), rng.normal(0, 10, frames)], 1)
                rot = Rotation.from_euler("XYZ", rad(euler))
            else:
                lo, hi = FUNCTIONAL_FLEXION[k]
                flex = rng.uniform(lo, hi, frames)
                abd = rng.normal(0, 8 if k == 0 else 2, frames)
                roll = rng.normal(0, 5, frames)
                fan = Rotation.from_euler("Y", rad(FAN_DEG[f]))
                local = Rotation.from_euler("XYZ", rad(np.stack([roll, abd, flex], 1)))
                rot = fan * local * fan.inv()
            aa[:, 3 * i + k] = rot.as_rotvec()
    return axis_angle_to_euler_xyz(aa).reshape(frames, 45)


def test_outside_counts_and_summary():
    lower, upper = -np.ones(45), np.ones(45)
    q = np.zeros((4, 45))
    q[0, 2], q[1, 2], q[2, 7] = 1.5, -1.2, 1.0  # 1.0 is on the limit: inside
    count, worst = outside_counts(q, lower, upper)
    assert count[2] == 2 and count.sum() == 2 and worst[2] == pytest.approx(0.5)
    line = clipping_summary("right", q, lower, upper, joint_names("right")[6:])
    assert line.startswith("right: 4 frames, 0.50 of 45 finger DoF outside the limits per frame, 1 joints ever outside")
    assert "index1_z 2 (50 %, up to 0.50 rad)" in line


@pytest.mark.parametrize("side", SIDES)
def test_every_committed_reference_pose_is_inside_the_limits(side):
    geom = open_hand_geometry(side)
    files = sorted((REPO / "assets" / "references").rglob("*.json"))
    assert files
    poses = [h.finger_q for f in files for r in load_references(f) for s, h in r.hands.items() if s == side]
    assert poses
    # Reference files store 6 decimals: a pose on a limit may round 1e-7 past it.
    tol = 1e-6
    count, worst = outside_counts(
        np.array(poses), np.asarray(geom.joint_lower[6:]) - tol, np.asarray(geom.joint_upper[6:]) + tol
    )
    assert count.sum() == 0, {k: w for k, w in zip(joint_names(side)[6:], worst) if w > 0}


@pytest.mark.parametrize("side", SIDES)
def test_mano_like_grasps_are_not_clipped(side):
    q = synthetic_mano_sample()
    if side == "left":
        q = mirror_joint_angles_to_left(q)
    geom = open_hand_geometry(side)
    count, _ = outside_counts(q, geom.joint_lower[6:], geom.joint_upper[6:])
    assert count.sum() / len(q) < 0.05, clipping_summary(
        side, q, geom.joint_lower[6:], geom.joint_upper[6:], joint_names(side)[6:]
    )


def test_limits_are_anatomical_not_just_wide():
    limits = finger_limits_rad()
    for f in ("index", "middle", "ring", "pinky"):
        (mcp, pip, dip) = limits[f]
        # Flexion stops near the published maxima (MCP 90, PIP 100, DIP 90 degrees, plus the tolerance) ...
        assert np.degrees([mcp[2][1], pip[2][1], dip[2][1]]) == pytest.approx([100.0, 110.0, 100.0])
        # ... a PIP does not hyperextend past the tolerance, and no off-axis DoF turns more than 30 degrees.
        assert np.degrees(pip[2][0]) == pytest.approx(-10.0)
        assert max(abs(v) for j in (pip, dip) for axis in j[:2] for v in axis) <= np.radians(30.0) + 1e-12
    assert set(FINGER_LIMITS_DEG) == set(FINGERS)
