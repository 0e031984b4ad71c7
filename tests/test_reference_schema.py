"""The versioned reference file format (src.references.schema): round trip and error messages."""

from __future__ import annotations

import copy
import json
from dataclasses import asdict
from pathlib import Path

import pytest

from src.references.schema import (
    NUM_CONTACT_LINKS,
    NUM_FINGER_DOF,
    SCHEMA_NAME,
    SCHEMA_VERSION,
    HandReference,
    Reference,
    ReferenceFormatError,
    load_references,
    reference_from_dict,
    save_references,
)

REPO = Path(__file__).resolve().parents[1]
COMMITTED = sorted((REPO / "assets" / "references").rglob("*.json"))


def hand(active: bool = True, seed: int = 0) -> HandReference:
    return HandReference(
        active=active,
        finger_q=[round(0.01 * ((i * 7 + seed) % 23) - 0.1, 6) for i in range(NUM_FINGER_DOF)],
        wrist_pos_p=[0.123456, -0.05, 0.2],
        wrist_quat_p=[0.6, 0.0, 0.8, 0.0],
        contacts=[float(i % 3 == 0) for i in range(NUM_CONTACT_LINKS)],
    )


def reference(**kw) -> Reference:
    d = dict(
        object="box",
        kind="articulate",
        part="top",
        object_pos=[0.0, 0.1, 0.101],
        object_quat=[0.0, 0.0, 0.6, 0.8],
        object_angle=0.25,
        hands={"right": hand(True), "left": hand(False, seed=3)},
        name="box_articulate_right",
        provenance={"source": "test", "frame": 12, "nested": {"a": [1, 2]}},
    )
    d.update(kw)
    return Reference(**d)


def write_file(path: Path, refs: list[dict] | None = None, **top) -> Path:
    data = {"schema": SCHEMA_NAME, "version": SCHEMA_VERSION, "object": "box"}
    data["references"] = refs if refs is not None else [ref_dict()]
    data.update(top)
    path.write_text(json.dumps(data))
    return path


def ref_dict() -> dict:
    return copy.deepcopy(asdict(reference()))


def load_error(tmp_path: Path, mutate) -> str:
    d = ref_dict()
    mutate(d)
    path = write_file(tmp_path / "refs.json", [ref_dict(), d])
    with pytest.raises(ReferenceFormatError) as info:
        load_references(path)
    return str(info.value)


# --- round trip -------------------------------------------------------------------------------
def test_save_load_round_trip(tmp_path):
    refs = [
        reference(),
        reference(
            kind="grasp",
            part="bottom",
            name="box_grasp_both",
            hands={"right": hand(True, 1), "left": hand(True, 2)},
            object_angle=0.0,
        ),
    ]
    path = save_references(tmp_path / "out" / "box.json", refs)  # parent is created
    assert path == tmp_path / "out" / "box.json"
    loaded = load_references(path)
    assert loaded == refs
    assert loaded[0].active_sides == ("right",)
    assert loaded[1].active_sides == ("right", "left")
    assert isinstance(loaded[0].hands["left"], HandReference)


def test_saved_file_layout(tmp_path):
    path = save_references(tmp_path / "box.json", [reference()])
    data = json.loads(path.read_text())
    assert data["schema"] == SCHEMA_NAME and data["version"] == SCHEMA_VERSION
    assert data["object"] == "box"
    assert len(data["references"]) == 1
    assert set(data["references"][0]["hands"]) == {"right", "left"}
    assert path.read_text().endswith("\n")


def test_mixed_objects_are_labelled_mixed(tmp_path):
    path = save_references(tmp_path / "m.json", [reference(), reference(object="laptop")])
    assert json.loads(path.read_text())["object"] == "mixed"
    assert [r.object for r in load_references(path)] == ["box", "laptop"]


def test_floats_are_rounded_to_six_decimals(tmp_path):
    ref = reference(object_angle=0.1234567891)
    ref.hands["right"].wrist_pos_p = [0.1111114, 0.0, 1e-9]
    loaded = load_references(save_references(tmp_path / "r.json", [ref]))[0]
    assert loaded.object_angle == 0.123457
    assert loaded.hands["right"].wrist_pos_p == [0.111111, 0.0, 0.0]


def test_save_is_atomic_and_leaves_no_temp_files(tmp_path):
    path = tmp_path / "box.json"
    save_references(path, [reference()])
    save_references(path, [reference(name="second")])  # overwrite in place
    assert sorted(p.name for p in tmp_path.iterdir()) == ["box.json"]
    assert [r.name for r in load_references(path)] == ["second"]


def test_save_rejects_invalid_references_before_touching_the_file(tmp_path):
    path = tmp_path / "box.json"
    save_references(path, [reference()])
    before = path.read_text()
    bad = reference(kind="open")
    with pytest.raises(ReferenceFormatError, match=r"references\[1\]\.kind"):
        save_references(path, [reference(), bad])
    assert path.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["box.json"]
    with pytest.raises(ValueError, match="at least one"):
        save_references(tmp_path / "empty.json", [])
    assert not (tmp_path / "empty.json").exists()


def test_failed_write_leaves_no_temp_file(tmp_path):
    path = tmp_path / "box.json"
    save_references(path, [reference()])
    before = path.read_text()
    bad = reference(provenance={"not_json": {1, 2}})  # validate() passes, json.dump raises TypeError
    with pytest.raises(TypeError):
        save_references(path, [bad])
    assert path.read_text() == before  # the destination is untouched (this part holds)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["box.json"]  # ...but a *.tmp is left here


@pytest.mark.parametrize("path", COMMITTED, ids=[p.name for p in COMMITTED])
def test_committed_reference_files_load(path):
    refs = load_references(path)
    assert refs and all(r.active_sides for r in refs)


# --- file-level errors ----------------------------------------------------------------------------
def test_missing_file_names_the_file(tmp_path):
    path = tmp_path / "nope.json"
    with pytest.raises(FileNotFoundError) as info:
        load_references(path)
    assert str(path) in str(info.value)
    assert "src.prepare" in str(info.value)  # says how to regenerate


def test_invalid_json_names_the_file(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"schema": "artigrasp.references", "version": 1,')
    with pytest.raises(ReferenceFormatError) as info:
        load_references(path)
    msg = str(info.value)
    assert str(path) in msg and "not valid JSON" in msg


@pytest.mark.parametrize("schema", ["artigrasp.reference", None, 1])
def test_wrong_schema_name(tmp_path, schema):
    path = write_file(tmp_path / "s.json", schema=schema)
    with pytest.raises(ReferenceFormatError) as info:
        load_references(path)
    msg = str(info.value)
    assert str(path) in msg and '"schema"' in msg and SCHEMA_NAME in msg


def test_top_level_not_an_object(tmp_path):
    path = tmp_path / "list.json"
    path.write_text("[1, 2]")
    with pytest.raises(ReferenceFormatError, match="schema") as info:
        load_references(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("version", [2, 0, "1", None])
def test_wrong_schema_version(tmp_path, version):
    path = write_file(tmp_path / "v.json", version=version)
    with pytest.raises(ReferenceFormatError) as info:
        load_references(path)
    msg = str(info.value)
    assert str(path) in msg and "version" in msg and repr(version) in msg


@pytest.mark.parametrize("refs", [[], {"a": 1}, None])
def test_references_must_be_a_non_empty_list(tmp_path, refs):
    path = tmp_path / "r.json"
    path.write_text(json.dumps({"schema": SCHEMA_NAME, "version": SCHEMA_VERSION, "references": refs}))
    with pytest.raises(ReferenceFormatError, match='"references" must be a non-empty list') as info:
        load_references(path)
    assert str(path) in str(info.value)


# --- field-level errors: the message names the file, the reference and the field -----------------
def test_finger_q_of_length_44(tmp_path):
    msg = load_error(tmp_path, lambda d: d["hands"]["right"].__setitem__("finger_q", [0.0] * 44))
    assert "refs.json" in msg
    assert "references[1].hands.right.finger_q" in msg
    assert "(45,)" in msg and "(44,)" in msg


def test_non_unit_wrist_quaternion(tmp_path):
    msg = load_error(tmp_path, lambda d: d["hands"]["left"].__setitem__("wrist_quat_p", [1.0, 0.1, 0.0, 0.0]))
    assert "refs.json" in msg
    assert "references[1].hands.left.wrist_quat_p" in msg and "unit quaternion" in msg


def test_wrist_quaternion_within_tolerance_is_accepted(tmp_path):
    d = ref_dict()
    d["hands"]["right"]["wrist_quat_p"] = [1.0005, 0.0, 0.0, 0.0]
    assert load_references(write_file(tmp_path / "ok.json", [d]))[0].hands["right"].wrist_quat_p[0] == 1.0005


def test_non_unit_object_quaternion(tmp_path):
    msg = load_error(tmp_path, lambda d: d.__setitem__("object_quat", [2.0, 0.0, 0.0, 0.0]))
    assert "references[1].object_quat" in msg


def test_unknown_kind(tmp_path):
    msg = load_error(tmp_path, lambda d: d.__setitem__("kind", "pour"))
    assert "refs.json" in msg and "references[1].kind" in msg and "'pour'" in msg
    assert "articulate" in msg and "grasp" in msg


def test_unknown_part(tmp_path):
    msg = load_error(tmp_path, lambda d: d.__setitem__("part", "lid"))
    assert "references[1].part" in msg and "'lid'" in msg


def test_no_active_hand(tmp_path):
    def deactivate(d):
        d["hands"]["right"]["active"] = False
        d["hands"]["left"]["active"] = False

    msg = load_error(tmp_path, deactivate)
    assert "refs.json" in msg and "references[1]" in msg and "no active hand" in msg
    msg = load_error(tmp_path, lambda d: d.__setitem__("hands", {}))
    assert "no active hand" in msg


def test_unknown_hand_side(tmp_path):
    msg = load_error(tmp_path, lambda d: d["hands"].__setitem__("middle", d["hands"]["right"]))
    assert "references[1].hands" in msg and "middle" in msg


def test_missing_fields_are_named(tmp_path):
    msg = load_error(tmp_path, lambda d: d.pop("part"))
    assert "refs.json" in msg and "references[1]" in msg and "'part'" in msg
    msg = load_error(tmp_path, lambda d: d["hands"]["right"].pop("contacts"))
    assert "references[1].hands.right" in msg and "'contacts'" in msg


def test_wrong_lengths_and_values_of_other_fields(tmp_path):
    msg = load_error(tmp_path, lambda d: d["hands"]["right"].__setitem__("contacts", [0.0] * 15))
    assert "hands.right.contacts" in msg and "(16,)" in msg
    msg = load_error(tmp_path, lambda d: d.__setitem__("object_pos", [0.0, 0.0]))
    assert "references[1].object_pos" in msg
    msg = load_error(tmp_path, lambda d: d["hands"]["right"].__setitem__("wrist_pos_p", [0.0, "a", 0.0]))
    assert "hands.right.wrist_pos_p" in msg
    msg = load_error(tmp_path, lambda d: d.__setitem__("object_angle", "open"))
    assert "references[1]" in msg and "wrong type" in msg


def test_nan_is_rejected(tmp_path):
    d = ref_dict()
    d["hands"]["right"]["finger_q"][3] = float("nan")
    path = tmp_path / "nan.json"
    path.write_text(json.dumps({"schema": SCHEMA_NAME, "version": SCHEMA_VERSION, "references": [d]}))
    with pytest.raises(ReferenceFormatError, match=r"references\[0\]\.hands\.right\.finger_q contains NaN"):
        load_references(path)
    d = ref_dict()
    d["object_angle"] = float("inf")
    path.write_text(json.dumps({"schema": SCHEMA_NAME, "version": SCHEMA_VERSION, "references": [d]}))
    with pytest.raises(ReferenceFormatError, match="object_angle must be a finite number"):
        load_references(path)


def test_reference_from_dict_directly():
    assert reference_from_dict(ref_dict()) == reference()
    with pytest.raises(ReferenceFormatError, match="must be a JSON object"):
        reference_from_dict([1, 2], "x")
    with pytest.raises(ReferenceFormatError, match=r"^here\.kind"):
        reference_from_dict({**ref_dict(), "kind": "x"}, "here")


def test_format_error_is_a_value_error():
    assert issubclass(ReferenceFormatError, ValueError)


# --- per-hand parts (cooperative references) ---------------------------------------------------
def test_a_hand_can_act_on_another_part_and_it_round_trips(tmp_path):
    holder = hand(True, 2)
    holder.part = "bottom"
    ref = reference(hands={"right": hand(True), "left": holder}, name="box_articulate_coop")
    loaded = load_references(save_references(tmp_path / "box.json", [ref]))[0]
    assert loaded.hand_part("right") == "top" and loaded.hand_part("left") == "bottom"
    raw = json.loads((tmp_path / "box.json").read_text())["references"][0]["hands"]
    assert "part" not in raw["right"] and raw["left"]["part"] == "bottom"


def test_an_unknown_hand_part_is_named(tmp_path):
    msg = load_error(tmp_path, lambda d: d["hands"]["right"].__setitem__("part", "lid"))
    assert "hands.right.part" in msg and "'lid'" in msg
