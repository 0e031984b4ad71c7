"""Simulated references (src.references.{sim,approaches,grasp_synthesis,articulation_check}) and
the committed files they produced under assets/references/procedural/{train,test}/."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import sapien
import torch

from src.assets.registry import PROCEDURAL_OBJECTS, object_asset
from src.mdp.rotations import quat_to_matrix
from src.references.approaches import WIDE, Approach, base_size, two_hand_approaches
from src.references.articulation_check import MAX_BASE_MOTION, MIN_OPENING, opener_approach, scripted_opening
from src.references.grasp_synthesis import run_trial
from src.references.schema import load_references
from src.references.sim import HandObjectSim, SimSettings
from src.references.splits import procedural_stratum, split_references

ROOT = Path(__file__).resolve().parents[1] / "assets" / "references" / "procedural"
SPLITS = ("train", "test")


def committed(name: str) -> dict[str, list]:
    return {split: load_references(ROOT / split / f"{name}.json") for split in SPLITS}


def grasps_by_hands(refs) -> dict[str, int]:
    counts = {"right": 0, "left": 0, "both": 0}
    for r in refs:
        if r.kind == "grasp":
            counts["both" if len(r.active_sides) == 2 else r.active_sides[0]] += 1
    return counts


# --- acceptance: a grasp that cannot hold the object is rejected ---------------------------------
@pytest.fixture(scope="module")
def box_press():
    """The box and a two-hand press (palms squeezing the side faces) that the committed references kept."""
    asset = object_asset("box")
    kept = [
        r.provenance["approach"]
        for files in committed("box").values()
        for r in files
        if r.kind == "grasp" and len(r.active_sides) == 2 and r.provenance["approach"].startswith("press_")
    ]
    right, left = next((r, left) for r, left in two_hand_approaches(asset) if r.name == sorted(kept)[0])
    return asset, {"right": right, "left": left}


def test_a_press_grasp_is_kept_and_the_same_grasp_without_friction_drops_the_box(box_press):
    asset, approaches = box_press
    kept = run_trial(HandObjectSim(asset, ("right", "left")), approaches)
    assert kept.kept, kept.reason
    assert kept.metrics["rise"] > 0.1 and kept.metrics["slip"] < 0.03
    slippery = run_trial(HandObjectSim(asset, ("right", "left"), settings=SimSettings(friction=0.02)), approaches)
    assert not slippery.kept
    assert "dropped" in slippery.reason or "slipped" in slippery.reason
    assert slippery.metrics["rise"] < kept.metrics["rise"] - 0.05


def test_a_grasp_with_open_fingers_and_no_press_is_rejected(box_press):
    asset, approaches = box_press
    limp = {s: dataclasses.replace(a, close_q=a.open_q.copy(), squeeze_w=np.zeros(3)) for s, a in approaches.items()}
    result = run_trial(HandObjectSim(asset, ("right", "left")), limp)
    assert not result.kept
    assert result.metrics["rise"] < 0.05  # the hands rose 0.2 m without it


def test_a_hand_placed_inside_the_object_is_rejected_for_penetration(box_press):
    asset, approaches = box_press
    inside = {
        s: dataclasses.replace(a, wrist_pos_w=a.wrist_pos_w + np.array([0.0, 0.03 if s == "right" else -0.03, 0.0]))
        for s, a in approaches.items()
    }
    result = run_trial(HandObjectSim(asset, ("right", "left")), inside)
    assert not result.kept and "penetration" in result.reason


# --- committed files --------------------------------------------------------------------------
@pytest.mark.parametrize("name", PROCEDURAL_OBJECTS)
def test_committed_files_hold_grasps_for_every_side_in_both_splits(name):
    files = committed(name)
    assert all(files[s] for s in SPLITS)
    total = grasps_by_hands(files["train"] + files["test"])
    wide = max(base_size(object_asset(name))[:2]) >= WIDE
    for hands in ("right", "left") + (("both",) if wide else ()):
        assert total[hands] >= 3, f"{name}: only {total[hands]} {hands} grasps"
    for split in SPLITS:
        kinds = {r.kind for r in files[split]}
        assert kinds == {"grasp", "articulate"}, f"{name} {split}: {kinds}"
    names = [r.name for s in SPLITS for r in files[s]]
    assert len(names) == len(set(names)), "a reference is in both splits or twice in one"


@pytest.mark.parametrize("name", PROCEDURAL_OBJECTS)
def test_committed_grasps_act_on_the_base_and_cooperative_ones_hold_it(name):
    refs = [r for files in committed(name).values() for r in files]
    for r in refs:
        if r.kind == "grasp":
            assert r.part == "bottom" and all(sum(h.contacts) >= 2 for h in r.hands.values())
    cooperative = [
        r for r in refs if any(r.hand_part(s) == "bottom" for s in r.active_sides) and r.kind == "articulate"
    ]
    assert {next(s for s in r.active_sides if r.hand_part(s) == "top") for r in cooperative} == {"right", "left"}
    for r in cooperative:
        holder = next(s for s in r.active_sides if r.hand_part(s) == "bottom")
        assert r.part == "top" and sum(r.hands[holder].contacts) >= 1


def test_the_split_is_deterministic_and_keeps_every_hand_set_in_train():
    refs = [r for files in committed("box").values() for r in files]
    train, test = split_references(refs, strata=procedural_stratum)
    again = split_references(list(reversed(refs)), strata=procedural_stratum)
    assert [r.name for r in train] == [r.name for r in again[0]]
    assert {procedural_stratum(r) for r in train} == {procedural_stratum(r) for r in refs}
    assert {r.name for r in train} == {r.name for r in committed("box")["train"]}


# --- cooperation: the holding hand keeps the base still while the part opens --------------------
def _approach_from_reference(asset, side: str, hand, squeeze_w) -> Approach:
    """A committed hand pose in the world at the rest pose, fingers already where the reference says."""
    rest = sapien.Pose(p=[0.0, 0.0, asset.rest_z], q=list(asset.rest_quat_wxyz)).to_transformation_matrix()
    rot = rest[:3, :3] @ quat_to_matrix(torch.tensor(hand.wrist_quat_p, dtype=torch.float64)).numpy()
    pos = rest[:3, :3] @ np.asarray(hand.wrist_pos_p) + rest[:3, 3]
    q = np.asarray(hand.finger_q, dtype=np.float64)
    return Approach("committed", side, pos, rot, q, q.copy(), np.asarray(squeeze_w, dtype=np.float64))


def test_a_cooperative_reference_holds_the_base_still_while_the_part_opens():
    asset = object_asset("box")
    refs = [r for files in committed("box").values() for r in files]
    ref = next(r for r in refs if r.kind == "articulate" and any(r.hand_part(s) == "bottom" for s in r.active_sides))
    opener_side = next(s for s in ref.active_sides if ref.hand_part(s) == "top")
    holder_side = next(s for s in ref.active_sides if ref.hand_part(s) == "bottom")
    press_in = np.array([0.0, 0.01 if holder_side == "right" else -0.01, 0.0])
    holder = _approach_from_reference(asset, holder_side, ref.hands[holder_side], press_in)
    opener = opener_approach(asset, opener_side, ref.hands[opener_side])
    result = scripted_opening(HandObjectSim(asset, ("right", "left")), {opener_side: opener}, holder)
    assert result.max_angle > MIN_OPENING
    assert result.base_motion < MAX_BASE_MOTION
    assert result.kept, result.reason


# --- regeneration -----------------------------------------------------------------------------
def test_an_unknown_object_is_an_error_naming_the_choices(capsys):
    from src.references.synthesize import main

    with pytest.raises(SystemExit):
        main(["--only", "teapot"])
    err = capsys.readouterr().err
    assert "--only" in err and "'teapot'" in err and "ketchup" in err


@pytest.mark.slow
def test_regenerating_one_object_is_deterministic_and_matches_the_committed_files_in_kind(tmp_path, capsys):
    """A rerun is byte-identical on one software stack; against the committed files (made on
    another stack) the same kinds and hand sets are kept, in about the same numbers: contact-rich
    trials are chaotic, so a last-digit difference in a dependency can flip a marginal candidate."""
    from src.references.synthesize import main
    from tests.conftest import assert_same_reference_kinds, reference_kind_counts

    main(["--only", "ketchup", "--out", str(tmp_path / "a")])  # the command docs/references.md shows
    out = capsys.readouterr().out
    assert "[references] ketchup          grasp        right        kept" in out
    main(["--only", "ketchup", "--out", str(tmp_path / "b")])
    for split in SPLITS:
        assert (tmp_path / "a" / split / "ketchup.json").read_bytes() == (
            tmp_path / "b" / split / "ketchup.json"
        ).read_bytes()

    assert_same_reference_kinds(
        reference_kind_counts(*[tmp_path / "a" / split / "ketchup.json" for split in SPLITS]),
        reference_kind_counts(*[ROOT / split / "ketchup.json" for split in SPLITS]),
    )


def test_only_the_split_layout_is_committed():
    assert sorted(p.name for p in ROOT.glob("*.json")) == []  # the flat <object>.json files are gone
    for split in SPLITS:
        assert sorted(p.stem for p in (ROOT / split).glob("*.json")) == sorted(PROCEDURAL_OBJECTS)
