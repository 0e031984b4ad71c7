"""Per-object articulation ranges (meta.json ``articulation_range``, ``objects.per_object_range``):
the rule that keeps a task's target angles inside an object's range, read from the shipped meta
files and applied by the evaluation protocols; bad meta files fail on load, by file and key."""

from __future__ import annotations

import json
import shutil
from types import SimpleNamespace

import numpy as np
import pytest

from src.assets.articulation_range import clip_angle, clip_range, map_draw, object_ranges
from src.assets.registry import PROCEDURAL_OBJECTS, PROCEDURAL_ROOT, object_asset
from src.config.schema import DynamicTask
from src.eval.protocols import get_protocol
from src.eval.trials import articulation_trials, dynamic_trials
from tests.conftest import compose_cfg

PAPER_ANGLES = [0.5, 0.75, 1.0, 1.25, 1.5]


def refs(*specs):
    return [SimpleNamespace(object=o, kind=k, name=f"{o}_{k}_{i}") for i, (o, k) in enumerate(specs)]


def test_the_rule_keeps_angles_inside_and_moves_others_to_the_nearest_end():
    # Hand-computed: the range [0.5, 0.75] keeps 0.6, moves 1.0 down to 0.75 and 0.3 up to 0.5.
    assert [clip_angle(a, (0.5, 0.75)) for a in (0.3, 0.5, 0.6, 1.0, 1.5)] == [0.5, 0.5, 0.6, 0.75, 0.75]
    assert clip_angle(1.4, None) == 1.4  # no range: the task's angle as it is
    # A drawn range is the intersection where they overlap, else the object's nearest end.
    assert clip_range([0.5, 1.5], (0.5, 0.75)) == (0.5, 0.75)
    assert clip_range([0.5, 1.5], (0.9, 1.2)) == (0.9, 1.2)
    assert clip_range([1.3, 1.5], (0.5, 0.75)) == (0.75, 0.75)
    # A draw from U(0.5, 1.5) moved onto U(0.5, 0.75): the midpoint 1.0 goes to 0.625, the ends to the ends.
    assert map_draw(1.0, (0.5, 1.5), 0.5, 0.75) == pytest.approx(0.625)
    assert map_draw(1.5, (0.5, 1.5), 0.5, 0.75) == pytest.approx(0.75)
    assert map_draw(1.0, (1.0, 1.0), 0.9, 1.2) == pytest.approx(0.9)  # a one-value task range: the lower end


def test_the_articulation_protocol_clips_each_objects_angles_and_keeps_the_trial_count():
    bank = refs(("box", "articulate"), ("laptop", "grasp"), ("laptop", "articulate"))
    trials = articulation_trials(bank, PAPER_ANGLES, object_ranges={"box": None, "laptop": (0.6, 0.8)})
    angles = {o: [t["target_angle"] for t in trials if t["object"] == o] for o in ("box", "laptop")}
    assert angles["box"] == PAPER_ANGLES
    assert angles["laptop"] == [0.6, 0.75, 0.8, 0.8, 0.8]
    assert articulation_trials(bank, PAPER_ANGLES) == articulation_trials(bank, PAPER_ANGLES, object_ranges={})


def test_the_dynamic_protocol_draws_inside_the_range_and_keeps_its_other_draws():
    bank = refs(("box", "grasp"), ("box", "articulate"), ("box", "articulate"), ("box", "grasp"))
    sequence = DynamicTask().sequence
    sequence.target_angle_range = [0.5, 1.5]
    plain = dynamic_trials(bank, sequence, seed=0)
    ranged = dynamic_trials(bank, sequence, seed=0, object_ranges={"box": (0.5, 0.75)})
    assert len(ranged) == len(plain) == 4
    for p, r in zip(plain, ranged):
        assert r["target_base_offset"] == p["target_base_offset"]  # the same seed stream
        assert r["target_angle"] == pytest.approx(0.5 + (p["target_angle"] - 0.5) * 0.25)
        assert 0.5 <= r["target_angle"] <= 0.75


def test_every_shipped_object_has_a_range_inside_its_limits_and_the_option_turns_them_off():
    ranges = object_ranges(PROCEDURAL_OBJECTS)
    for name, r in ranges.items():
        assert r is not None, name
        lo, hi = object_asset(name).limits
        assert lo <= r[0] < r[1] <= hi, name
    assert object_ranges(PROCEDURAL_OBJECTS, per_object=False) == dict.fromkeys(PROCEDURAL_OBJECTS)


def test_the_config_composes_and_the_protocol_reads_the_objects_range():
    cfg = compose_cfg(["task=articulate"])
    assert cfg.objects.per_object_range is True
    name = next(n for n in PROCEDURAL_OBJECTS if object_asset(n).articulation_range[1] < 1.5)
    lo, hi = object_asset(name).articulation_range
    bank = refs((name, "articulate"))
    angles = [t["target_angle"] for t in get_protocol("articulate").trials(cfg, bank, 0)]
    assert angles == [clip_angle(a, (lo, hi)) for a in cfg.eval.target_angles] and max(angles) == hi
    paper = compose_cfg(["task=articulate", "objects.per_object_range=false"])
    assert [t["target_angle"] for t in get_protocol("articulate").trials(paper, bank, 0)] == list(
        paper.eval.target_angles
    )


def _broken_box(tmp_path, value):
    shutil.copytree(PROCEDURAL_ROOT / "box", tmp_path / "box")
    path = tmp_path / "box" / "meta.json"
    meta = json.loads(path.read_text())
    if value is None:
        meta.pop("articulation_range", None)
    else:
        meta["articulation_range"] = value
    path.write_text(json.dumps(meta))
    return path


@pytest.mark.parametrize(
    "value, words",
    [
        ([1.2, 0.8], "lower < upper"),
        ([0.5, 4.0], "outside the joint's 'limits'"),
        ([-0.1, 1.0], "outside the joint's 'limits'"),
        ([0.5], "[lower, upper]"),
        (["a", 1.0], "[lower, upper]"),
    ],
)
def test_a_bad_range_names_the_file_and_the_key(tmp_path, value, words):
    path = _broken_box(tmp_path, value)
    with pytest.raises(ValueError) as err:
        object_asset("box", root=tmp_path)
    message = str(err.value)
    assert str(path) in message and "articulation_range" in message and words in message


def test_an_object_without_a_range_takes_the_tasks(tmp_path):
    _broken_box(tmp_path, None)
    assert object_asset("box", root=tmp_path).articulation_range is None


def _drawn_targets(name: str, steps: int, **kw) -> list[float]:
    import gymnasium as gym
    import torch

    import src.envs  # noqa: F401

    env = gym.make(
        "ArtiGrasp-Articulate-v1",
        hands=("right",),
        objects=(name,),
        num_envs=1,
        sim_backend="physx_cpu",
        retarget_steps=1,
        **kw,
    ).unwrapped
    try:
        env.reset(seed=0)
        targets = []
        for _ in range(steps):
            _, _, _, _, info = env.step({"right": torch.zeros(1, 51)})
            targets.append(float(info["target_angle"][0]))
        return targets
    finally:
        env.close()


def test_training_draws_each_objects_targets_inside_its_range():
    name = next(n for n in PROCEDURAL_OBJECTS if object_asset(n).articulation_range[1] < 1.5)
    lo, hi = clip_range([0.5, 1.5], object_asset(name).articulation_range)
    ranged = _drawn_targets(name, 12)
    paper = _drawn_targets(name, 12, per_object_range=False)
    assert all(lo - 1e-6 <= t <= hi + 1e-6 for t in ranged) and len(set(ranged)) > 6
    # The same variates: each ranged draw is the paper's draw moved onto the object's range.
    np.testing.assert_allclose(ranged, [lo + (t - 0.5) * (hi - lo) for t in paper], atol=1e-5)
    assert max(paper) > hi


def test_the_composed_sequence_draws_its_articulation_target_inside_the_objects_range():
    import gymnasium as gym

    import src.envs  # noqa: F401

    lo, hi = clip_range(DynamicTask().sequence.target_angle_range, object_asset("notebook").articulation_range)
    assert lo == hi == 0.9  # the notebook's range starts above the sequence's U(0.5, 0.6): its lower end
    finals = {}
    for per_object in (True, False):
        env = gym.make(
            "ArtiGrasp-Dynamic-v1",
            hands=("right",),
            objects=("notebook",),
            num_envs=1,
            sim_backend="physx_cpu",
            per_object_range=per_object,
            cfg={"task": {"sequence": {"compose": True}}},
        ).unwrapped
        try:
            env.reset(seed=0)
            finals[per_object] = float(env.final_target_angle[0])
        finally:
            env.close()
    assert finals[True] == pytest.approx(0.9) and 0.5 <= finals[False] <= 0.6
