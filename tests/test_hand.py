"""The generated open hand: names, limits, masses, committed files, and SAPIEN 3 loading.

SAPIEN is used on the CPU PhysX system without a render system, because the
default ``sapien.Scene()`` needs a Vulkan device that CI machines lack.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from src.assets import hand
from src.assets.hand import (
    FINGERS,
    NUM_DOF,
    SIDES,
    TIP_KEYPOINT_INDICES,
    build_open_hand_urdf,
    canonical_to_sapien_index,
    contact_link_names,
    joint_names,
    keypoint_names,
    open_hand_geometry,
    sapien_joint_names,
    sapien_to_canonical_index,
    write_open_hands,
)
from src.assets.mano_convention import euler_xyz_to_matrix

REPO = Path(__file__).resolve().parents[1]
URDF = {side: REPO / "assets" / "hands" / f"open_{side}.urdf" for side in SIDES}


def _tree(side: str) -> ET.Element:
    return ET.fromstring(build_open_hand_urdf(side))


def _limits(root: ET.Element) -> dict[str, tuple[float, float]]:
    return {
        j.get("name"): (float(j.find("limit").get("lower")), float(j.find("limit").get("upper")))
        for j in root.iter("joint")
        if j.get("type") != "fixed"
    }


# --- names and structure ------------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_joint_names_and_order(side):
    names = joint_names(side)
    assert len(names) == NUM_DOF == 51 == len(set(names))
    wrist = [f"{side}_wrist_{t}{a}" for t in "tr" for a in "xyz"]
    assert names[:6] == wrist
    assert names[6:9] == [f"{side}_index1_x", f"{side}_index1_y", f"{side}_index1_z"]
    assert names[15:18] == [f"{side}_middle1_x", f"{side}_middle1_y", f"{side}_middle1_z"]
    assert names[-1] == f"{side}_thumb3_z"
    fingers = [n.split("_")[1][:-1] for n in names[6:]]
    assert fingers == [f for f in FINGERS for _ in range(9)]
    # The URDF lists its movable joints in the same (depth-first) order.
    urdf_order = [j.get("name") for j in _tree(side).iter("joint") if j.get("type") != "fixed"]
    assert urdf_order == names


@pytest.mark.parametrize("side", SIDES)
def test_links_contacts_and_keypoints(side):
    root = _tree(side)
    links = [link.get("name") for link in root.iter("link")]
    assert len(links) == 57 <= 64  # PhysX articulation limit
    assert len(set(links)) == len(links)
    contacts, keypoints = contact_link_names(side), keypoint_names(side)
    assert len(contacts) == 16 and len(keypoints) == 21
    assert set(contacts) <= set(links) and set(keypoints) <= set(links)
    assert [keypoints[i] for i in TIP_KEYPOINT_INDICES] == [f"{side}_{f}_tip" for f in FINGERS]
    with_collision = {link.get("name") for link in root.iter("link") if link.find("collision") is not None}
    assert with_collision == set(contacts)
    for j in root.iter("joint"):  # every joint frame is axis-aligned with the hand frame
        assert j.find("origin").get("rpy") == "0 0 0"
        if j.get("type") != "fixed":
            assert j.find("axis").get("xyz") in ("1 0 0", "0 1 0", "0 0 1")
        assert j.find("dynamics") is None  # gains and damping live in the config


@pytest.mark.parametrize("side", SIDES)
def test_mass_and_inertia(side):
    root = _tree(side)
    masses = [float(link.find("inertial/mass").get("value")) for link in root.iter("link")]
    assert 0.33 <= sum(masses) <= 0.37
    geometry = open_hand_geometry(side)
    assert sum(geometry.link_masses.values()) == pytest.approx(sum(masses), rel=1e-6)
    assert geometry.link_masses[f"{side}_palm"] == pytest.approx(0.262)
    phalanges = [geometry.link_masses[n] for n in contact_link_names(side)[1:]]
    assert sum(phalanges) == pytest.approx(0.0875)
    for link in root.iter("link"):
        a = {k: float(v) for k, v in link.find("inertial/inertia").attrib.items()}
        tensor = np.array(
            [[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]], [a["ixz"], a["iyz"], a["izz"]]]
        )
        assert np.all(np.linalg.eigvalsh(tensor) > 0), link.get("name")


def test_limits_ordered_and_mirrored():
    right, left = _limits(_tree("right")), _limits(_tree("left"))
    for side, limits in (("right", right), ("left", left)):
        assert all(lo < hi for lo, hi in limits.values())
        geometry = open_hand_geometry(side)
        np.testing.assert_allclose(geometry.joint_lower, [limits[n][0] for n in joint_names(side)])
        np.testing.assert_allclose(geometry.joint_upper, [limits[n][1] for n in joint_names(side)])
    # The anatomical table (src.assets.finger_limits) plus its 10-degree tolerance.
    assert right["right_index1_z"] == pytest.approx(np.radians((-55.0, 100.0)), abs=1e-8)
    assert right["right_index2_z"] == pytest.approx(np.radians((-10.0, 110.0)), abs=1e-8)
    assert right["right_pinky1_y"] == pytest.approx(np.radians((-40.0, 30.0)), abs=1e-8)
    assert right["right_thumb1_x"] == pytest.approx(np.radians((-30.0, 95.0)), abs=1e-8)
    for name_r, (lo, hi) in right.items():
        name_l = "left" + name_r[len("right") :]
        expected = (lo, hi) if name_r.endswith("x") or "_wrist_t" in name_r else (-hi, -lo)
        assert left[name_l] == pytest.approx(expected), name_l


def test_geometry_is_the_mirror_image():
    right, left = open_hand_geometry("right"), open_hand_geometry("left")
    flip = np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(left.finger_joint_offsets, right.finger_joint_offsets * flip)
    np.testing.assert_allclose(left.tip_offsets, right.tip_offsets * flip)
    assert right.finger_joint_offsets.shape == (15, 3) and right.tip_offsets.shape == (5, 3)
    with pytest.raises(ValueError):  # frozen arrays: nobody edits the shared geometry by accident
        right.tip_offsets[0, 0] = 1.0


def test_scaling_with_hand_length():
    base, small = open_hand_geometry("right"), open_hand_geometry("right", 0.17)
    ratio = 0.17 / 0.19
    np.testing.assert_allclose(small.finger_joint_offsets, base.finger_joint_offsets * ratio)
    assert sum(small.link_masses.values()) < sum(base.link_masses.values())
    assert build_open_hand_urdf("right", 0.17) != build_open_hand_urdf("right")


# --- committed files ---------------------------------------------------------
@pytest.mark.parametrize("side", SIDES)
def test_committed_urdf_is_reproducible(side):
    assert build_open_hand_urdf(side) == URDF[side].read_text()


def test_write_open_hands_and_cli(tmp_path):
    paths = write_open_hands(tmp_path / "a")
    assert [p.name for p in paths] == ["open_right.urdf", "open_left.urdf", "open_right", "open_left"]
    hand.main(["--out", str(tmp_path / "b")])
    committed = sorted(p.relative_to(URDF["right"].parent) for p in URDF["right"].parent.rglob("*") if p.is_file())
    for out in (tmp_path / "a", tmp_path / "b"):
        written = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
        assert written == committed
        for rel in committed:  # the visual meshes are byte-reproducible too
            assert (out / rel).read_bytes() == (URDF["right"].parent / rel).read_bytes(), rel


@pytest.mark.parametrize("side", SIDES)
def test_every_collision_shape_has_a_skin_coloured_visual_twin(side):
    import trimesh

    root = URDF[side].parent
    for link in _tree(side).iter("link"):
        collisions, visuals = link.findall("collision"), {v.get("name"): v for v in link.findall("visual")}
        assert len(visuals) == len(collisions), link.get("name")
        for col in collisions:
            vis = visuals[col.get("name")]
            assert vis.find("origin").attrib == col.find("origin").attrib
            mesh_file = root / vis.find("geometry/mesh").get("filename")
            text = mesh_file.read_text()
            assert "mtllib materials.mtl\nusemtl skin" in text
            assert "newmtl skin" in (mesh_file.parent / "materials.mtl").read_text()
            v = trimesh.load(mesh_file, force="mesh").vertices
            shape = col.find("geometry")[0]
            if shape.tag == "box":
                np.testing.assert_allclose(np.ptp(v, axis=0), [float(x) for x in shape.get("size").split()], atol=1e-6)
            else:  # a capsule along its local z, centred
                r, length = float(shape.get("radius")), float(shape.get("length"))
                assert np.linalg.norm(v[:, :2], axis=1).max() == pytest.approx(r, abs=2e-6)
                assert (v[:, 2].min(), v[:, 2].max()) == pytest.approx((-length / 2 - r, length / 2 + r), abs=2e-6)


# --- bad input ------------------------------------------------------------------
def test_bad_side_and_length_are_rejected():
    with pytest.raises(ValueError, match="'middle'"):
        open_hand_geometry("middle")
    with pytest.raises(ValueError, match="right"):
        joint_names("Right")
    with pytest.raises(ValueError, match="-0.19"):
        open_hand_geometry("right", hand_length=-0.19)
    with pytest.raises(ValueError, match="1.9"):
        build_open_hand_urdf("left", hand_length=1.9)  # a unit slip, not a hand
    with pytest.raises(ValueError, match="nan"):
        open_hand_geometry("right", float("nan"))


# --- SAPIEN ------------------------------------------------------------------
@pytest.fixture(scope="module")
def articulations():
    sapien = pytest.importorskip("sapien")
    scenes, arts = [], {}
    for side in SIDES:
        scene = sapien.Scene([sapien.physx.PhysxCpuSystem()])
        loader = scene.create_urdf_loader()
        loader.fix_root_link = True
        builder = loader.load_file_as_articulation_builder(str(URDF[side]))
        for link in builder.link_builders:  # a physics-only scene has no render system for the visuals
            link.visual_records.clear()
        arts[side] = builder.build()
        scenes.append(scene)  # the articulation lives only as long as its scene
    yield arts
    scenes.clear()


def _set_canonical(art, side, q):
    art.set_qpos(np.asarray(q, dtype=np.float32)[canonical_to_sapien_index(side)])
    return {link.name: link.entity_pose for link in art.links}


@pytest.mark.parametrize("side", SIDES)
def test_sapien_joint_order(articulations, side):
    art = articulations[side]
    reported = [j.name for j in art.get_active_joints()]
    # SAPIEN reports breadth-first, not the canonical depth-first order.
    assert reported == sapien_joint_names(side)
    assert sorted(reported) == sorted(joint_names(side))
    np.testing.assert_array_equal(np.array(joint_names(side))[canonical_to_sapien_index(side)], reported)
    np.testing.assert_array_equal(np.array(reported)[sapien_to_canonical_index(side)], joint_names(side))
    assert len(art.links) == 57
    assert sum(link.mass for link in art.links) == pytest.approx(0.3536, abs=1e-3)
    lower = art.get_qlimits()[:, 0][sapien_to_canonical_index(side)]
    np.testing.assert_allclose(lower, open_hand_geometry(side).joint_lower, atol=1e-6)


@pytest.mark.parametrize("side", SIDES)
def test_sapien_rest_pose(articulations, side):
    poses = _set_canonical(articulations[side], side, np.zeros(NUM_DOF))
    palm = poses[f"{side}_palm"].p
    np.testing.assert_allclose(palm, 0.0, atol=1e-6)
    middle_tip = poses[f"{side}_middle_tip"].p - palm
    assert np.linalg.norm(middle_tip) == pytest.approx(0.19, rel=0.1)
    sign = -1.0 if side == "right" else 1.0  # fingers point -x (right) / +x (left)
    for f in FINGERS[:4]:
        tip = poses[f"{side}_{f}_tip"].p - poses[f"{side}_{f}1"].p
        assert sign * tip[0] > 0.05 and abs(tip[1]) < 1e-6
    assert poses[f"{side}_index1"].p[2] > poses[f"{side}_pinky1"].p[2]  # index on +z
    thumb = poses[f"{side}_thumb_tip"].p - poses[f"{side}_thumb1"].p
    assert sign * thumb[0] > 0 and thumb[1] < 0 and thumb[2] > 0


@pytest.mark.parametrize("side, angle", [("right", 1.0), ("left", -1.0)])
def test_sapien_flexion_curls_toward_palm(articulations, side, angle):
    art = articulations[side]
    rest = _set_canonical(art, side, np.zeros(NUM_DOF))[f"{side}_index_tip"].p
    q = np.zeros(NUM_DOF)
    q[joint_names(side).index(f"{side}_index1_z")] = angle
    bent = _set_canonical(art, side, q)[f"{side}_index_tip"].p
    assert bent[1] < rest[1] - 0.03  # palm faces -y
    assert abs(bent[0]) < abs(rest[0])


def _forward_kinematics(geometry, q):
    """Keypoint positions from HandGeometry alone (what the torch FK will do)."""
    rot = euler_xyz_to_matrix(q[3:6])
    pos, out = q[:3].copy(), [q[:3].copy()]
    for i, _ in enumerate(FINGERS):
        p, r = pos, rot
        for k in range(3):
            j = 3 * i + k
            p = p + r @ geometry.finger_joint_offsets[j]
            r = r @ euler_xyz_to_matrix(q[6 + 3 * j : 9 + 3 * j])
            out.append(p)
        out.append(p + r @ geometry.tip_offsets[i])
    return np.array(out)


@pytest.mark.parametrize("side", SIDES)
def test_geometry_matches_simulator(articulations, side):
    geometry = open_hand_geometry(side)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = rng.uniform(geometry.joint_lower, geometry.joint_upper)
        q[:3] = rng.uniform(-0.3, 0.3, 3)
        poses = _set_canonical(articulations[side], side, q)
        simulated = np.array([poses[n].p for n in keypoint_names(side)])
        np.testing.assert_allclose(_forward_kinematics(geometry, q), simulated, atol=2e-5)
