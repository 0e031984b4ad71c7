"""ARCTIC object import from a synthetic template (two boxes in mm): URDF, meta, registry, SAPIEN, errors."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from src.assets import arctic
from src.assets.registry import object_asset, validate_meta
from tests.test_arctic_fixtures import BASE_MM, LID_MM, write_arctic_object


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    root = tmp_path_factory.mktemp("arctic")
    for name in ("box", "espressomachine", "ketchup"):
        write_arctic_object(root / "in", name)
        arctic.import_object(name, root / "in", root / "out")
    return root


def test_urdf_joint_axis_limits_and_scale(imported):
    expected_hi = {"box": math.pi, "espressomachine": 1.5, "ketchup": 2.5}
    for name, hi in expected_hi.items():
        tree = ET.parse(imported / "out" / name / f"{name}.urdf").getroot()
        (joint,) = tree.iter("joint")
        assert joint.get("name") == "rotation" and joint.get("type") == "revolute"
        assert joint.find("parent").get("link") == "bottom" and joint.find("child").get("link") == "top"
        assert [float(v) for v in joint.find("axis").get("xyz").split()] == [0, 0, -1]
        assert [float(v) for v in joint.find("origin").get("xyz").split()] == [0, 0, 0]
        lim = joint.find("limit")
        assert float(lim.get("lower")) == 0.0 and float(lim.get("upper")) == pytest.approx(hi, abs=1e-8)
    asset = object_asset("box", "arctic", root=imported / "out")
    np.testing.assert_allclose(asset.meta["bottom_aabb"], np.array(BASE_MM) / 1000, atol=1e-9)
    np.testing.assert_allclose(asset.meta["top_aabb"], np.array(LID_MM) / 1000, atol=1e-9)
    visual = trimesh.load(asset.root / "top.obj", force="mesh")
    np.testing.assert_allclose(visual.bounds, np.array(LID_MM) / 1000, atol=1e-6)
    assert (asset.mass_top, asset.mass_bottom) == (0.127, 0.964)
    assert asset.hinge_axis == (0.0, 0.0, -1.0) and asset.part_kind == "lid"


def test_meta_rest_pose_stands_the_base_on_its_largest_face(imported):
    asset = object_asset("box", "arctic", root=imported / "out")
    validate_meta(asset.meta)
    # Largest faces of the base are its +-y faces; the one away from the lid (-y) goes down.
    np.testing.assert_allclose(asset.meta["up_canonical"], [0, 1, 0], atol=1e-9)
    assert asset.rest_z == pytest.approx(0.201)
    assert "grasp_edge" in asset.meta and asset.meta["grasp_edge"]["x"] == pytest.approx(-0.276)


def test_object_loads_and_stands_in_sapien(imported):
    sapien = pytest.importorskip("sapien")
    asset = object_asset("box", "arctic", root=imported / "out")
    scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
    scene.set_timestep(0.0025)
    scene.add_ground(0.0, render=False)
    loader = scene.create_urdf_loader()
    builder = loader.load_file_as_articulation_builder(str(asset.urdf_path))
    for lb in builder.link_builders:
        lb.visual_records.clear()
    builder.initial_pose = sapien.Pose([0, 0, asset.rest_z + 0.002], list(asset.rest_quat_wxyz))
    art = builder.build()
    assert art.dof == 1
    lo, hi = art.get_qlimits()[0]
    assert (lo, hi) == pytest.approx((0.0, math.pi), abs=1e-5)
    for _ in range(200):
        scene.step()
    base = next(lk for lk in art.links if lk.name == "bottom").entity_pose
    assert base.p[2] == pytest.approx(asset.rest_z, abs=0.005)
    assert abs(abs(float(np.dot(base.q, asset.rest_quat_wxyz))) - 1.0) < 1e-3  # it did not tip over


def test_mass_and_limit_overrides(tmp_path):
    write_arctic_object(tmp_path / "in", "box")
    arctic.import_object(
        "box",
        tmp_path / "in",
        tmp_path / "out",
        masses={"box": {"top": 0.2}},
        limits={"box": [0.0, 2.0]},
        rest_quats={"box": [1.0, 0.0, 0.0, 0.0]},
    )
    a = object_asset("box", "arctic", root=tmp_path / "out")
    assert (a.mass_top, a.mass_bottom, a.limits) == (0.2, 0.964, (0.0, 2.0))
    # A configured orientation (identity: canonical z up) keeps the computed height: the lowest z is -0.17.
    assert a.rest_quat_wxyz == (1.0, 0.0, 0.0, 0.0) and a.rest_z == pytest.approx(0.17)
    with pytest.raises(ValueError, match="lower < upper"):
        arctic.object_settings("box", limits={"box": [1.0, 0.5]})


def test_rest_rotation_puts_the_largest_face_down():
    base = trimesh.creation.box(extents=(0.3, 0.1, 0.2))  # largest face: the 0.3 x 0.2 one (normal +-y)
    r = np.eye(4)
    r[:3, :3] = Rotation.random(random_state=3).as_matrix()
    base.apply_transform(r)
    lid = base.copy()
    lid.apply_translation(r[:3, :3] @ [0.0, 0.2, 0.0])
    rot = arctic.rest_rotation(base, lid)
    down = rot @ r[:3, :3] @ np.array([0.0, -1.0, 0.0])  # the face away from the lid
    np.testing.assert_allclose(down, [0, 0, -1], atol=1e-9)


def test_broken_meshes_are_made_watertight():
    box = trimesh.creation.box(extents=(0.1, 0.05, 0.08))
    holed = trimesh.Trimesh(box.vertices, box.faces[:-1], process=False)
    assert arctic.watertight(holed).is_watertight
    # A seam of unshared vertices fill_holes cannot close: rebuilt from its voxels.
    v = np.vstack([box.vertices, box.vertices[box.faces[:2]].reshape(-1, 3) + 1e-4])
    f = box.faces.copy()
    f[:2] = len(box.vertices) + np.arange(6).reshape(2, 3)
    fixed = arctic.watertight(trimesh.Trimesh(v, f, process=False), resolution=12)
    assert fixed.is_watertight and fixed.volume == pytest.approx(box.volume, rel=0.3)


def test_missing_or_malformed_template_names_the_file(tmp_path):
    with pytest.raises(arctic.ArcticInputError, match=r"object_vtemplates/box.*not found"):
        arctic.check_template(tmp_path, "box")
    d = write_arctic_object(tmp_path, "box")
    (d / "top.obj").unlink()
    with pytest.raises(arctic.ArcticInputError, match=r"box/top\.obj not found"):
        arctic.check_template(tmp_path, "box")
    d = write_arctic_object(tmp_path, "laptop")
    (d / "parts.json").write_text("[0, 1]")
    with pytest.raises(arctic.ArcticInputError, match=r"parts\.json.*labels"):
        arctic.load_part_meshes(tmp_path, "laptop")
    assert not (tmp_path / "out").exists()


def _write_object_sequence(root, subject, seq, rotvec, frames=30, moving=False):
    o = np.zeros((frames, 7), np.float32)
    o[:, 1:4] = rotvec
    o[:, 4:7] = [10.0, -150.0, 1170.0]  # mm, on a 1 m table
    if moving:  # picked up at once: no rest in its first frames
        o[:, 6] += np.arange(frames) * 5.0
    d = root / "raw_seqs" / subject
    d.mkdir(parents=True, exist_ok=True)
    np.save(d / f"{seq}.object.npy", o)


def test_rest_pose_comes_from_how_the_sequences_stand_the_object(tmp_path):
    # The base (250 x 200 x 340 mm) stands upright in every sequence: canonical z up, on its
    # smallest face, where the largest-face rule would lay it on its 250 x 340 side (+y up).
    write_arctic_object(tmp_path / "in", "box")
    tilt = Rotation.from_euler("xy", [1.5, -1.0], degrees=True).as_rotvec()  # mocap is never exact
    _write_object_sequence(tmp_path / "in", "s01", "box_use_01", [0.0, 0.0, 0.0])
    _write_object_sequence(tmp_path / "in", "s02", "box_grab_01", tilt)
    _write_object_sequence(tmp_path / "in", "s03", "box_use_02", [math.pi / 2, 0, 0], moving=True)  # not at rest
    _write_object_sequence(tmp_path / "in", "s01", "laptop_use_01", [math.pi / 2, 0, 0])  # another object
    arctic.import_object("box", tmp_path / "in", tmp_path / "seq", seqs_dir=tmp_path / "in" / "raw_seqs")
    a = object_asset("box", "arctic", root=tmp_path / "seq")
    validate_meta(a.meta)
    # Snapped onto the hull face the sequences put down: flat on the table, canonical z up.
    np.testing.assert_allclose(a.meta["up_canonical"], [0, 0, 1], atol=1e-9)
    assert a.rest_z == pytest.approx(0.17)
    assert a.meta["rest_pose"]["method"].startswith("sequences") and "2 of 2 sequences" in a.meta["rest_pose"]["method"]
    # Without sequences, the largest flat face goes down as before; a configured orientation wins over both.
    arctic.import_object("box", tmp_path / "in", tmp_path / "flat")
    flat = object_asset("box", "arctic", root=tmp_path / "flat")
    np.testing.assert_allclose(flat.meta["up_canonical"], [0, 1, 0], atol=1e-9)
    arctic.import_object(
        "box",
        tmp_path / "in",
        tmp_path / "conf",
        seqs_dir=tmp_path / "in" / "raw_seqs",
        rest_quats={"box": [0.5, 0.5, 0.5, 0.5]},
    )
    assert object_asset("box", "arctic", root=tmp_path / "conf").meta["rest_pose"]["method"] == "configured"


def test_unreadable_object_sequence_names_the_file(tmp_path):
    write_arctic_object(tmp_path / "in", "box")
    d = tmp_path / "in" / "raw_seqs" / "s01"
    d.mkdir(parents=True)
    np.save(d / "box_use_01.object.npy", np.zeros((30, 6), np.float32))
    with pytest.raises(ValueError, match=r"box_use_01\.object\.npy.*\(T, 7\)"):
        arctic.import_object("box", tmp_path / "in", tmp_path / "out", seqs_dir=tmp_path / "in" / "raw_seqs")
