"""metrics.json says whether the per-object articulation ranges moved a protocol's target angles."""

from __future__ import annotations

from omegaconf import OmegaConf

from src.eval.evaluation import articulation_targets


def test_targets_are_per_object_only_where_a_range_moves_an_angle():
    cfg = OmegaConf.create({"eval": {"target_angles": [0.5, 1.0, 1.5]}})
    inside = {"box": (0.5, 1.5), "imported": None}
    assert articulation_targets("articulate", cfg, inside) == "task"  # nothing moved: the paper's protocol
    assert articulation_targets("articulate", cfg, {**inside, "microwave": (0.5, 0.75)}) == "per-object"
    assert articulation_targets("dynamic", cfg, {"microwave": (0.5, 0.75)}) == "per-object"
    assert articulation_targets("grasp", cfg, {"microwave": (0.5, 0.75)}) == "task"  # no articulation targets
