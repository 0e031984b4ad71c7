"""Reference extraction from a synthetic ARCTIC sequence, and the train/test split."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from src.assets.arctic import load_part_meshes
from src.assets.mano_hand import load_mano, mano_paths
from src.references import arctic as ra
from src.references.schema import HandReference, Reference
from src.references.splits import n_train, split_references
from tests.test_arctic_fixtures import (
    ART_FRAMES,
    FINGER_ROLL,
    GRASP_FRAMES,
    planted_poses,
    write_arctic_object,
    write_mano_dir,
    write_sequence,
)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("seq")
    models = {s: load_mano(p, s) for s, p in mano_paths(write_mano_dir(root / "mano")).items()}
    write_arctic_object(root / "arctic", "box")
    paths = write_sequence(root / "arctic", models)
    seq = ra.load_sequence("s01", "box_use_01", "box", *paths)
    surfaces = ra.PartSurfaces(load_part_meshes(root / "arctic", "box"))
    refs = ra.extract_sequence(seq, surfaces, models, ra.ExtractionSettings())
    return root, models, refs


def _quat_to_matrix(q):
    w, x, y, z = q
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def test_finds_one_articulation_and_one_grasp_and_nothing_else(setup):
    _, _, refs = setup
    assert sorted(r.kind for r in refs) == ["articulate", "grasp"]
    art = next(r for r in refs if r.kind == "articulate")
    grasp = next(r for r in refs if r.kind == "grasp")
    assert ART_FRAMES[0] <= art.provenance["frame"] < ART_FRAMES[1]
    # Smoothing lets the lift start a frame or two early; the static touch before it is not a grasp.
    assert GRASP_FRAMES[0] - 2 <= grasp.provenance["frame"] < GRASP_FRAMES[1]
    assert grasp.provenance["segment"][0] >= GRASP_FRAMES[0] - 2
    assert art.part == "top" and art.active_sides == ("right",)
    assert grasp.part == "bottom" and grasp.active_sides == ("right", "left")
    assert art.provenance["subject"] == "s01" and art.provenance["sequence"] == "box_use_01"
    assert art.provenance["image_based"] is False


def test_wrist_in_the_part_frame_fingers_and_object_pose(setup):
    _, models, refs = setup
    planted = planted_poses(models)
    by_kind = {r.kind: r for r in refs}
    cases = [("articulate", "right", "art_right"), ("grasp", "right", "grasp_right"), ("grasp", "left", "grasp_left")]
    for kind, side, key in cases:
        hand = by_kind[kind].hands[side]
        pos, rot = planted[key]
        np.testing.assert_allclose(hand.wrist_pos_p, pos, atol=2e-5)
        np.testing.assert_allclose(_quat_to_matrix(hand.wrist_quat_p), rot, atol=1e-5)
        np.testing.assert_allclose(hand.finger_q, np.tile([FINGER_ROLL, 0, 0], 15), atol=1e-5)
        assert sum(hand.contacts) >= 1
    art = by_kind["articulate"]
    frame = art.provenance["frame"]
    assert art.object_angle == pytest.approx(0.6 * (frame - ART_FRAMES[0]) / 29, abs=1e-5)
    # The table (lowest point the object reaches) is z = 0; the base's lowest face is 0.201 m below its origin.
    assert art.object_pos[2] == pytest.approx(0.201, abs=1e-5)
    assert by_kind["grasp"].object_pos[2] > 0.201


def test_wrong_object_array_shape_names_the_file(setup, tmp_path):
    _, models, _ = setup
    mano_path, obj_path = write_sequence(tmp_path, models, object_shape=(100, 6))
    with pytest.raises(ra.SequenceFormatError, match=r"box_use_01\.object\.npy.*\(100, 6\).*\(T, 7\)"):
        ra.load_sequence("s01", "box_use_01", "box", mano_path, obj_path)
    obj_path.unlink()
    with pytest.raises(ra.SequenceFormatError, match=r"box_use_01\.object\.npy not found"):
        ra.find_sequences(tmp_path / "raw_seqs", ["box"])
    with pytest.raises(ra.SequenceFormatError, match="nowhere"):
        ra.find_sequences(tmp_path / "nowhere", ["box"])


def test_runs_bridge_short_gaps_and_drop_short_runs():
    m = np.zeros(30, bool)
    m[2:8] = m[9:12] = True  # one run with a 1-frame gap
    m[20:23] = True  # too short
    assert ra.runs(m, max_gap=2, min_frames=5) == [(2, 12)]
    assert ra.runs(m, max_gap=0, min_frames=3) == [(2, 8), (9, 12), (20, 23)]


def _fake_refs(n_art: int, n_grasp: int, obj: str = "box") -> list[Reference]:
    hand = HandReference(True, [0.0] * 45, [0.0] * 3, [1.0, 0, 0, 0], [0.0] * 16)
    return [
        Reference(
            obj,
            kind,
            "top" if kind == "articulate" else "bottom",
            [0, 0, 0],
            [1, 0, 0, 0],
            0.0,
            {"right": hand},
            name=f"{obj}_{kind}{i}",
            provenance={"subject": f"s{i % 3}", "sequence": f"{obj}_use_{i:02d}", "frame": i},
        )
        for kind, n in (("articulate", n_art), ("grasp", n_grasp))
        for i in range(n)
    ]


def test_split_is_65_35_deterministic_and_stratified():
    refs = _fake_refs(20, 40) + _fake_refs(7, 0, "laptop")
    train, test = split_references(refs, seed=0)
    assert len(train) == 13 + 26 + 5 and len(test) == 7 + 14 + 2
    assert {r.name for r in train}.isdisjoint({r.name for r in test})
    again = split_references(list(reversed(refs)), seed=0)
    assert [r.name for r in again[0]] == [r.name for r in train]
    other = split_references(refs, seed=1)
    assert [r.name for r in other[0]] != [r.name for r in train]
    assert {(r.object, r.kind) for r in test} == {("box", "articulate"), ("box", "grasp"), ("laptop", "articulate")}
    assert n_train(488 + 257) == 484  # the paper's 488 / 257 is 65.5 %
    with pytest.raises(ValueError, match="train_fraction"):
        split_references(refs, train_fraction=0.0)
