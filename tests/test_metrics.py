"""Evaluation metrics on hand-computed cases (SPEC §10; m and rad)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from src.eval.metrics import angle_slope, geodesic_angle, lifted_and_held, opened_without_slip
from src.eval.motion import Motion
from src.eval.protocols import PROTOCOLS, aggregate, trial_metrics
from src.eval.report import metrics_document

IDENTITY = [1.0, 0.0, 0.0, 0.0]


def quat_about(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return [math.cos(angle / 2), *(math.sin(angle / 2) * axis)]


def motion(
    protocol, pos, angle=None, quat=None, target_pos=(0, 0, 0), target_quat=IDENTITY, target_angle=0.0, initial_pos=None
):
    pos = np.asarray(pos, dtype=float)
    steps = len(pos)
    quat = np.tile(IDENTITY, (steps, 1)) if quat is None else np.asarray(quat, dtype=float)
    initial = list(pos[0] if initial_pos is None else initial_pos) + IDENTITY
    return Motion(
        hand_qpos={"right": np.zeros((steps, 51))},
        active={"right": True, "left": False},
        object_base_pose=np.concatenate((pos, quat), 1),
        object_angle=np.zeros(steps) if angle is None else np.asarray(angle, dtype=float),
        time=np.arange(steps) * 0.01,
        metadata={
            "protocol": protocol,
            "object": "box",
            "initial_base_pose": initial,
            "target_base_pose": list(target_pos) + list(target_quat),
            "target_angle": target_angle,
        },
    )


def test_geodesic_angle_of_a_known_rotation():
    # 0.7 rad about an oblique axis; q and -q are the same orientation; the angle is symmetric.
    q = quat_about([1, 2, 3], 0.7)
    assert geodesic_angle(q, IDENTITY) == pytest.approx(0.7)
    assert geodesic_angle(-np.asarray(q), IDENTITY) == pytest.approx(0.7)
    assert geodesic_angle(IDENTITY, q) == pytest.approx(0.7)
    # Two rotations about one axis are the difference of their angles apart.
    assert geodesic_angle(quat_about([0, 0, 1], 0.5), quat_about([0, 0, 1], 0.3)) == pytest.approx(0.2)
    # Past pi the shorter way round: 3.5 rad about z is pi - (3.5 - pi) away.
    assert geodesic_angle(quat_about([0, 0, 1], 3.5), IDENTITY) == pytest.approx(2 * math.pi - 3.5)
    # Batched, unnormalised input.
    batch = geodesic_angle(np.array([[2.0, 0, 0, 0], quat_about([0, 1, 0], 1.0)]), np.array([IDENTITY, IDENTITY]))
    np.testing.assert_allclose(batch, [0.0, 1.0], atol=1e-7)


def test_a_dropped_object_is_not_a_grasp_success():
    lifted_then_dropped = np.array([0.0, 0.05, 0.12, 0.2, 0.2, 0.02, 0.0])
    held = np.array([0.0, 0.05, 0.12, 0.2, 0.25, 0.3, 0.3])
    never_lifted = np.array([0.0, 0.05, 0.09, 0.1])  # exactly 0.1 is not "more than 0.1"
    dipped = np.array([0.0, 0.2, 0.09, 0.2])  # fell below the threshold once, then caught again
    assert not lifted_and_held(lifted_then_dropped)
    assert lifted_and_held(held)
    assert not lifted_and_held(never_lifted)
    assert not lifted_and_held(dipped)


def test_a_lid_that_opens_then_slips_is_not_an_articulation_success():
    still = np.zeros(5)
    opens_then_slips = np.array([0.0, 0.4, 0.8, 0.5, 0.2])
    opens = np.array([0.0, 0.4, 0.8, 0.8, 0.7])
    assert not opened_without_slip(opens_then_slips, opens_then_slips, still)
    assert opened_without_slip(opens, opens, still)
    # The official exclusions: an angle past 2 rad at the end, a base that moved 0.4 m.
    assert not opened_without_slip(opens + 1.5, opens + 1.5, still)
    assert not opened_without_slip(opens, opens, np.array([0.0, 0.1, 0.45, 0.1, 0.1]))
    # The opening counts from the initial angle, not from zero.
    assert not opened_without_slip(opens - 0.6, opens, still)


def test_articulation_trial_metrics_from_a_motion():
    angle = [0.0, 0.3, 0.6, 0.9, 0.95]
    pos = [[0, 0, 0.1], [0.01, 0, 0.1], [0.02, 0, 0.1], [0.03, 0, 0.1], [0.04, 0, 0.1]]
    m = trial_metrics(motion("articulate", pos, angle=angle, target_angle=1.0, target_pos=(0, 0, 0.1)))
    assert m["suc_a"] == 1.0
    assert m["aae"] == pytest.approx(0.05)
    assert m["sd"] == pytest.approx((0 + 0.01 + 0.02 + 0.03 + 0.04) / 5)  # mean over steps of the displacement
    assert m["track_a"] == 1.0  # within 0.1 rad of the target at the end
    off_target = trial_metrics(motion("articulate", pos, angle=[0, 0.3, 0.55, 0.55, 0.55], target_angle=1.5))
    assert off_target["suc_a"] == 1.0 and off_target["track_a"] == 0.0 and off_target["aae"] == pytest.approx(0.95)
    assert set(PROTOCOLS["articulate"].metric_keys) <= set(m) and "suc_g" not in m


def test_grasp_trial_metrics_from_a_motion():
    pos = [[0, 0, 0.0], [0, 0, 0.1], [0.05, 0, 0.2], [0.1, 0.02, 0.3]]
    final_quat = quat_about([0, 0, 1], 0.25)
    quat = [IDENTITY, IDENTITY, IDENTITY, final_quat]
    target = (0.1, 0.0, 0.3)
    m = trial_metrics(motion("grasp", pos, quat=quat, target_pos=target, target_quat=quat_about([0, 0, 1], 0.1)))
    assert m["suc_g"] == 1.0
    assert m["pe"] == pytest.approx(0.02)
    assert m["ae"] == pytest.approx(0.15)  # geodesic to the target, not to the initial orientation
    assert m["track_g"] == 1.0  # PE < 0.05 and AE < 0.2
    far = trial_metrics(motion("grasp", pos, quat=quat, target_pos=(0.1, 0.1, 0.3)))
    assert far["pe"] == pytest.approx(0.08) and far["track_g"] == 0.0


def test_dynamic_success_needs_position_orientation_and_angle():
    pos = [[0, 0, 0], [-0.07, -0.07, 0.0]]
    yaw = quat_about([0, 0, 1], 0.3)
    good = motion(
        "dynamic",
        pos,
        angle=[0, 0.5],
        quat=[IDENTITY, yaw],
        target_pos=(-0.08, -0.07, 0),
        target_quat=quat_about([0, 0, 1], 0.4),
        target_angle=0.55,
    )
    m = trial_metrics(good)
    assert m["suc_t"] == 1.0 and m["pe"] == pytest.approx(0.01) and m["ae"] == pytest.approx(0.1)
    assert m["aae"] == pytest.approx(0.05)
    turned = motion(
        "dynamic",
        pos,
        angle=[0, 0.5],
        quat=[IDENTITY, yaw],
        target_pos=(-0.08, -0.07, 0),
        target_quat=quat_about([0, 0, 1], -0.1),
        target_angle=0.55,
    )
    assert trial_metrics(turned)["suc_t"] == 0.0  # AE 0.4 rad


def test_aggregate_defines_only_its_protocols_keys():
    rows = [
        {"suc_a": 1.0, "aae": 0.2, "sd": 0.0, "track_a": 0.0},
        {"suc_a": 0.0, "aae": 0.4, "sd": 0.02, "track_a": 1.0},
    ]
    out = aggregate(rows, "articulate")
    assert out == pytest.approx({"suc_a": 0.5, "aae": 0.3, "sd": 0.01, "track_a": 0.5})
    with pytest.raises(ValueError, match="protocol"):
        aggregate(rows, "articulation")


def test_angle_slope_separates_tracking_from_opening_by_a_fixed_amount():
    targets = [0.5, 1.0, 1.5]
    assert angle_slope(targets, [0.45, 0.95, 1.45]) == pytest.approx(1.0)  # tracks, 0.05 short
    assert angle_slope(targets, [0.8, 0.8, 0.8]) == pytest.approx(0.0)  # opens the same whatever the target
    assert angle_slope(targets, [0.6, 0.8, 1.0]) == pytest.approx(0.4)  # (0.4 per 1 rad of target)
    assert angle_slope([1.0, 1.0], [0.2, 0.9]) is None  # one target: no slope


def test_the_articulation_metrics_document_holds_the_slope_overall_and_per_object():
    rows = [
        {
            "object": obj,
            "target_angle": t,
            "final_angle": 2 * t if obj == "box" else 0.7,
            "suc_a": 1.0,
            "aae": abs(t - (2 * t if obj == "box" else 0.7)),
            "sd": 0.0,
            "track_a": 0.0,
        }
        for obj in ("box", "laptop")
        for t in (0.5, 1.0)
    ]
    doc = metrics_document(rows, "articulate", {"method": "scripted"})
    assert doc["per_object"]["box"]["angle_slope"] == pytest.approx(2.0)
    assert doc["per_object"]["laptop"]["angle_slope"] == pytest.approx(0.0)
    assert doc["angle_slope"] == pytest.approx(1.0)  # pooled: (1.0 + 0.7 vs 2.0 + 0.7) over 0.5 rad
    assert "angle_slope" not in metrics_document(
        [{**rows[0], "suc_g": 1.0, "pe": 0.0, "ae": 0.0, "track_g": 1.0}], "grasp", {}
    )
