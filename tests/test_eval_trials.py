"""Trial lists of the three protocols (SPEC §10): counts, sampling ranges, seeding. The ranges are
the config's defaults (src/config/schema.py), which are the SPEC's."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from src.config.schema import DynamicTask, EvalSettings, GraspTask, TargetBase
from src.eval.trials import articulation_trials, dynamic_trials, grasp_trials

ANGLES, POSES = EvalSettings().target_angles, EvalSettings().grasp_poses
GRASP_TARGETS, SEQUENCE = GraspTask().target_base, DynamicTask().sequence


def refs(*specs):
    """specs: (object, kind) -> references as the env's bank lists them."""
    return [SimpleNamespace(object=o, kind=k, name=f"{o}_{k}_{i}") for i, (o, k) in enumerate(specs)]


BANK = refs(
    ("box", "grasp"),
    ("box", "articulate"),
    ("box", "grasp"),
    ("box", "articulate"),
    ("box", "articulate"),
    ("laptop", "grasp"),
    ("laptop", "articulate"),
)


def test_articulation_five_angles_per_articulation_reference():
    trials = articulation_trials(BANK, ANGLES)
    assert len(trials) == 4 * 5
    assert sorted({t["target_angle"] for t in trials}) == [0.5, 0.75, 1.0, 1.25, 1.5]
    assert {t["reference_index"] for t in trials} == {1, 3, 4, 6}  # indices into the bank's list
    assert all(t["target_base_offset"] == [0.0] * 6 for t in trials)
    assert len(articulation_trials(BANK, ANGLES, max_per_object=1)) == 2 * 5


def test_grasp_thirty_poses_per_grasp_reference_in_range_and_seeded():
    trials = grasp_trials(BANK, POSES, GRASP_TARGETS, seed=3)
    assert len(trials) == 3 * 30
    assert {t["reference_index"] for t in trials} == {0, 2, 5}
    offsets = np.array([t["target_base_offset"] for t in trials])
    assert offsets.shape == (90, 6)
    assert (np.abs(offsets[:, :2]) <= 0.15).all() and (offsets[:, 2] >= 0.15).all() and (offsets[:, 2] <= 0.45).all()
    assert (np.abs(offsets[:, 3:]) <= 0.3).all()
    # The draws cover their ranges (not a constant), differ per pose, and repeat with the seed.
    assert offsets[:, 0].max() - offsets[:, 0].min() > 0.2 and offsets[:, 2].max() - offsets[:, 2].min() > 0.2
    assert len({tuple(o) for o in offsets}) == 90
    assert grasp_trials(BANK, POSES, GRASP_TARGETS, seed=3) == trials
    assert grasp_trials(BANK, POSES, GRASP_TARGETS, seed=4) != trials
    assert all(t["target_angle"] == 0.0 for t in trials)


def test_dynamic_every_grasp_articulation_pair_per_object():
    trials = dynamic_trials(BANK, SEQUENCE, seed=0)
    assert len(trials) == 2 * 3 + 1 * 1  # box: 2 grasps x 3 articulations, laptop 1 x 1
    pairs = {(t["reference_index"], t["articulation_reference_index"]) for t in trials}
    assert pairs == {(0, 1), (0, 3), (0, 4), (2, 1), (2, 3), (2, 4), (5, 6)}
    offsets = np.array([t["target_base_offset"] for t in trials])
    assert ((offsets[:, :2] >= -0.1) & (offsets[:, :2] <= -0.05)).all()
    assert (offsets[:, 2:5] == 0).all() and (np.abs(offsets[:, 5]) <= 0.4).all()  # back on the table, yaw only
    assert all(0.5 <= t["target_angle"] <= 0.6 for t in trials)
    assert dynamic_trials(BANK, SEQUENCE, seed=0) == trials


def test_the_protocols_draw_from_the_configs_ranges():
    """A task config's ranges are what its protocol draws (editing them changes evaluation too)."""
    narrow = TargetBase(position_range=[[0.01, 0.02], [-0.02, -0.01], [0.3, 0.31]], rotation_noise=0.05)
    offsets = np.array([t["target_base_offset"] for t in grasp_trials(BANK, 4, narrow, seed=0)])
    assert ((offsets[:, 0] >= 0.01) & (offsets[:, 0] <= 0.02)).all() and (offsets[:, 2] >= 0.3).all()
    assert (np.abs(offsets[:, 3:]) <= 0.05).all()
    sequence = DynamicTask().sequence
    sequence.target_angle_range, sequence.target_base.yaw_range = [1.0, 1.1], 0.0
    sequence.target_base.position_range = [[0.2, 0.3], [0.2, 0.3], [0.05, 0.1]]
    trials = dynamic_trials(BANK, sequence, seed=0)
    assert all(1.0 <= t["target_angle"] <= 1.1 and t["target_base_offset"][5] == 0.0 for t in trials)
    assert all(0.05 <= t["target_base_offset"][2] <= 0.1 for t in trials)
    assert [t["target_angle"] for t in articulation_trials(BANK, [0.3], max_per_object=1)] == [0.3, 0.3]


@pytest.mark.parametrize(
    "make",
    [
        lambda r: articulation_trials(r, ANGLES),
        lambda r: grasp_trials(r, POSES, GRASP_TARGETS),
        lambda r: dynamic_trials(r, SEQUENCE),
    ],
)
def test_no_trials_without_references_of_the_kind(make):
    assert make(refs(("box", "other"))) == []
