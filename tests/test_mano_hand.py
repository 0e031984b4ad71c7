"""The MANO hand built from a synthetic MANO pickle: loading, structure, FK vs J_regressor, SAPIEN, errors."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest
import torch

from src.assets.hand import (
    FINGERS,
    NUM_DOF,
    SIDES,
    canonical_to_sapien_index,
    joint_names,
    keypoint_names,
    load_hand_geometry,
    open_hand_geometry,
    save_hand_geometry,
)
from src.assets.mano_hand import (
    TIP_VERTICES,
    ManoModelError,
    load_mano,
    mano_paths,
    pose_mano,
    write_mano_hands,
)
from src.mdp.kinematics import HandKinematics
from tests.test_arctic_fixtures import (
    stick_joints,
    write_chumpy_pkl,
    write_mano_dir,
    write_mano_pkl,
)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("mano")
    src = write_mano_dir(root / "models", sparse=True)
    write_mano_hands(src, root / "out", log=lambda m: None)
    models = {s: load_mano(p, s) for s, p in mano_paths(src).items()}
    return root / "out", models


def _expected_keypoints(model) -> np.ndarray:
    """The 21 keypoints (palm frame) straight from the pickle: J_regressor joints and tip vertices."""
    J = model.J_regressor @ model.v_template
    pts = [np.zeros(3)]
    for i, f in enumerate(FINGERS):
        pts += [J[1 + 3 * i + k] - J[0] for k in range(3)] + [model.v_template[TIP_VERTICES[f]] - J[0]]
    return np.array(pts)


def test_dense_and_sparse_regressors_load_the_same(tmp_path):
    a = load_mano(write_mano_pkl(tmp_path / "a" / "MANO_RIGHT.pkl"))
    b = load_mano(write_mano_pkl(tmp_path / "b" / "MANO_RIGHT.pkl", sparse=True))
    assert a.side == "right" and a.J_regressor.shape == (16, 778)
    np.testing.assert_allclose(a.joints(), b.joints())
    np.testing.assert_allclose(a.joints(), stick_joints()[0], atol=1e-12)


@pytest.mark.parametrize("side", SIDES)
def test_same_joints_order_and_limits_as_the_open_hand(built, side):
    out, _ = built
    root = ET.parse(out / f"mano_{side}.urdf").getroot()
    active = [j.get("name") for j in root.iter("joint") if j.get("type") != "fixed"]
    assert active == joint_names(side) and len(active) == NUM_DOF
    for j in root.iter("joint"):
        assert j.find("origin").get("rpy") == "0 0 0"  # pure translations between joint frames
    geom = load_hand_geometry(out / f"mano_{side}.geometry.json")
    ref = open_hand_geometry(side)
    np.testing.assert_array_equal(geom.joint_lower, ref.joint_lower)
    np.testing.assert_array_equal(geom.joint_upper, ref.joint_upper)
    assert (
        0.2
        < sum(geom.link_masses[f"{side}_{n}"] for n in ["palm"] + [f"{f}{k}" for f in FINGERS for k in (1, 2, 3)])
        <= 0.35 + 1e-9
    )


@pytest.mark.parametrize("side", SIDES)
def test_zero_pose_fk_is_the_regressed_joints(built, side):
    out, models = built
    kin = HandKinematics(load_hand_geometry(out / f"mano_{side}.geometry.json"))
    ours = kin.keypoints_palm(torch.zeros(1, 51))[0].double().numpy()
    np.testing.assert_allclose(ours, _expected_keypoints(models[side]), atol=1e-6)


@pytest.mark.parametrize("side", SIDES)
def test_every_hull_is_also_the_skin_coloured_visual(built, side):
    out, _ = built
    root = ET.parse(out / f"mano_{side}.urdf").getroot()
    hull_links = [lk for lk in root.iter("link") if lk.find("collision") is not None]
    assert len(hull_links) == 16
    for link in hull_links:
        (vis,), (col,) = link.findall("visual"), link.findall("collision")
        mesh = vis.find("geometry/mesh").get("filename")
        assert mesh == col.find("geometry/mesh").get("filename")
        assert "usemtl skin" in (out / mesh).read_text()
        assert "newmtl skin" in (out / mesh).parent.joinpath("materials.mtl").read_text()


@pytest.mark.parametrize("side", SIDES)
def test_sapien_links_sit_on_the_regressed_joints(built, side):
    sapien = pytest.importorskip("sapien")
    out, models = built
    scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
    loader = scene.create_urdf_loader()
    loader.fix_root_link = True
    builder = loader.load_file_as_articulation_builder(str(out / f"mano_{side}.urdf"))
    for link in builder.link_builders:  # a physics-only scene has no render system for the visuals
        link.visual_records.clear()
    art = builder.build()
    assert art.dof == NUM_DOF
    q = np.zeros(NUM_DOF)
    art.set_qpos(q[canonical_to_sapien_index(side)].astype(np.float32))
    poses = {lk.name: lk.entity_pose for lk in art.links}
    palm = poses[f"{side}_palm"]
    sim = np.array([(palm.inv() * poses[n]).p for n in keypoint_names(side)])
    np.testing.assert_allclose(sim, _expected_keypoints(models[side]), atol=1e-5)
    # A flexed pose: SAPIEN and the torch FK of the saved geometry still agree.
    geom = load_hand_geometry(out / f"mano_{side}.geometry.json")
    q = np.random.default_rng(0).uniform(geom.joint_lower, geom.joint_upper) * 0.5
    q[:6] = 0.0
    art.set_qpos(q[canonical_to_sapien_index(side)].astype(np.float32))
    poses = {lk.name: lk.entity_pose for lk in art.links}
    sim = np.array([(poses[f"{side}_palm"].inv() * poses[n]).p for n in keypoint_names(side)])
    ours = HandKinematics(geom).keypoints_palm(torch.as_tensor(q[None], dtype=torch.float32))[0].numpy()
    np.testing.assert_allclose(sim, ours, atol=1e-4)


def test_left_hand_is_the_mirror_of_the_right(built):
    _, models = built
    right, left = (load_hand_geometry(built[0] / f"mano_{s}.geometry.json") for s in SIDES)
    np.testing.assert_allclose(left.finger_joint_offsets, right.finger_joint_offsets * [-1, 1, 1], atol=1e-12)
    np.testing.assert_allclose(
        models["left"].hands_mean.reshape(15, 3), models["right"].hands_mean.reshape(15, 3) * [1, -1, -1]
    )


def test_pose_mano_rest_and_root(built):
    _, models = built
    m = models["right"]
    trans = np.array([[0.1, -0.2, 0.3]])
    joints, verts = pose_mano(m, np.zeros((1, 3)), np.zeros((1, 45)), trans)
    np.testing.assert_allclose(verts[0], m.v_template + trans, atol=1e-12)
    # The global rotation turns the hand about its root joint, which stays at J0 + trans.
    rot = np.array([[0.3, -1.0, 0.5]])
    joints, _ = pose_mano(m, rot, np.zeros((1, 45)), trans, vertices=False)
    np.testing.assert_allclose(joints[0, 0], m.joints()[0] + trans[0], atol=1e-12)


def test_geometry_file_round_trip_and_errors(tmp_path):
    geom = open_hand_geometry("left", 0.2)
    path = save_hand_geometry(geom, tmp_path / "g.json")
    back = load_hand_geometry(path)
    assert back.side == "left" and back.hand_length == pytest.approx(0.2)
    np.testing.assert_allclose(back.finger_joint_offsets, geom.finger_joint_offsets)
    assert back.link_masses == pytest.approx(geom.link_masses)
    import json

    data = json.loads(path.read_text())
    del data["tip_offsets"]
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"g\.json.*tip_offsets"):
        load_hand_geometry(path)
    with pytest.raises(FileNotFoundError, match="nothere.json"):
        load_hand_geometry(tmp_path / "nothere.json")


def test_pickle_errors_name_the_file_and_key(tmp_path):
    bad = write_mano_pkl(tmp_path / "x" / "MANO_RIGHT.pkl", drop=("J_regressor",))
    with pytest.raises(ManoModelError, match=r"MANO_RIGHT\.pkl.*'J_regressor'"):
        load_mano(bad)
    with pytest.raises(ManoModelError, match="chumpy"):
        load_mano(write_chumpy_pkl(tmp_path / "MANO_LEFT.pkl"))
    with pytest.raises(ManoModelError, match="MANO_LEFT.pkl") as err:
        mano_paths(tmp_path / "x")
    x = tmp_path / "x"
    searched = [x, x / "models", x / "mano_v1_2" / "models", x / "mano"]  # every folder searched is named
    assert f"among {', '.join(map(str, searched))}; found only {x / 'MANO_RIGHT.pkl'}" in str(err.value)
    (tmp_path / "y").mkdir()
    (tmp_path / "y" / "MANO_RIGHT.pkl").write_bytes(b"not a pickle")
    with pytest.raises(ManoModelError, match="cannot be read"):
        load_mano(tmp_path / "y" / "MANO_RIGHT.pkl")
