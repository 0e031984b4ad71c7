"""Procedural articulated objects: files, URDF semantics, physics, generator, registry.

Physics runs on SAPIEN's CPU PhysX with no render system: CI has no Vulkan
device, and SAPIEN builds a render component for every visual it parses, so
the visual records are dropped before building.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from src.assets import registry
from src.assets.registry import PROCEDURAL_OBJECTS, object_asset

sapien = pytest.importorskip("sapien")

DT = 0.0025
ASSET_ROOT = registry.PROCEDURAL_ROOT


# ----------------------------------------------------------------------------- helpers


def make_scene():
    px = sapien.physx.PhysxCpuSystem()
    scene = sapien.Scene([px])
    scene.set_timestep(DT)
    scene.add_ground(0.0, render=False)
    return scene


def load(scene, asset, fix_root: bool):
    loader = scene.create_urdf_loader()
    loader.fix_root_link = fix_root
    ab = loader.load_file_as_articulation_builder(str(asset.urdf_path))
    for lb in ab.link_builders:
        lb.visual_records.clear()
    ab.initial_pose = sapien.Pose([0.0, 0.0, asset.rest_z], list(asset.rest_quat_wxyz))
    art = ab.build()
    art.set_qpos(np.zeros(art.dof, dtype=np.float32))
    return art


def link(art, name):
    return next(lk for lk in art.links if lk.name == name)


def far_edge(asset) -> np.ndarray:
    """Point of the part farthest from the hinge, in the top link's frame."""
    (x0, _, _), (_, y1, _) = asset.meta["top_aabb"]
    return np.array([x0, y1, 0.0])


def lip_underside(asset) -> np.ndarray:
    """Where a fingertip pushes: under the lip, 1 cm in from the free edge, mid-width."""
    e = asset.meta["grasp_edge"]
    return np.array([e["x"] + 0.01, e["y_outer"] - e["thickness"], 0.5 * sum(e["z_range"])])


def hull_halfspaces(asset, part):
    """(normals, offsets) with n·p <= d for each collision hull of ``part``."""
    import trimesh

    out = []
    for f in sorted(asset.root.glob(f"{part}_hull_*.obj")):
        h = trimesh.load(f, force="mesh", process=False).convex_hull
        n = h.face_normals
        out.append((n, np.einsum("ij,ij->i", n, h.vertices[h.faces[:, 0]])))
    return out


def overlap_depth(a, b) -> float:
    """max s with n·p <= d - s for both convex sets: negative iff they are disjoint."""
    from scipy.optimize import linprog

    (na, da), (nb, db) = a, b
    normals = np.vstack([na, nb])
    a_ub = np.hstack([normals, np.ones((len(normals), 1))])
    res = linprog(
        [0, 0, 0, -1],
        A_ub=a_ub,
        b_ub=np.concatenate([da, db]),
        bounds=[(None, None)] * 3 + [(-1.0, 1.0)],
        method="highs",
    )
    assert res.status == 0, res.message
    return float(res.x[3])


def to_world(pose, p) -> np.ndarray:
    m = pose.to_transformation_matrix()
    return m[:3, :3] @ p + m[:3, 3]


def up_world(asset) -> np.ndarray:
    q = asset.rest_quat_wxyz
    r = sapien.Pose([0, 0, 0], list(q)).to_transformation_matrix()[:3, :3]
    return r @ np.asarray(asset.meta["up_canonical"], dtype=float)


@pytest.fixture(scope="module", params=PROCEDURAL_OBJECTS)
def asset(request):
    return object_asset(request.param)


# ----------------------------------------------------------------------------- structure


def test_registry_lists_every_spec():
    from src.assets.objects import SPECS

    assert tuple(SPECS) == PROCEDURAL_OBJECTS
    for name in PROCEDURAL_OBJECTS:
        a = object_asset(name)
        assert a.urdf_path.is_file() and a.meta["name"] == name


def test_asset_set_is_small():
    total = sum(p.stat().st_size for p in ASSET_ROOT.rglob("*") if p.is_file())
    assert total < 2_000_000, f"procedural set is {total} bytes"


def test_urdf_structure(asset):
    scene = make_scene()
    art = load(scene, asset, fix_root=True)
    assert sorted(lk.name for lk in art.links) == ["bottom", "top"]
    assert art.get_root().name == "bottom"
    (joint,) = art.active_joints
    assert joint.name == "rotation"
    assert joint.type.startswith("revolute")  # SAPIEN reports limited ones as revolute_unwrapped
    assert joint.parent_link.name == "bottom" and joint.child_link.name == "top"
    np.testing.assert_allclose(np.asarray(joint.limit).ravel(), asset.limits, atol=1e-6)
    # URDF <dynamics damping> becomes a zero-stiffness drive in SAPIEN.
    assert joint.damping == pytest.approx(asset.meta["damping"], abs=1e-7)
    # (URDF <dynamics friction> is parsed but not applied by SAPIEN 3.0.3, so
    # joint.friction stays at PhysX's default coefficient; not checked here.)
    assert joint.stiffness == 0.0
    assert link(art, "top").mass == pytest.approx(asset.mass_top, rel=1e-5)
    assert link(art, "bottom").mass == pytest.approx(asset.mass_bottom, rel=1e-5)
    # SAPIEN joints turn about their frame's x axis; express it in the parent.
    pin = joint.pose_in_parent.to_transformation_matrix()
    np.testing.assert_allclose(pin[:3, :3] @ [1, 0, 0], [0, 0, -1], atol=1e-6)
    np.testing.assert_allclose(pin[:3, 3], [0, 0, 0], atol=1e-9)
    assert asset.hinge_axis == (0.0, 0.0, -1.0)


def test_meta_geometry(asset):
    m = asset.meta
    top, bot = np.asarray(m["top_aabb"]), np.asarray(m["bottom_aabb"])
    # Part starts at the hinge and extends toward -x; base stays clear of it.
    assert top[1, 0] == pytest.approx(0.0, abs=1e-9) and top[0, 0] < -0.03
    assert top[0, 1] >= bot[1, 1] + 0.0009, "no ~1 mm gap between part and base"
    assert bot[1, 0] <= -0.0009
    ext = np.asarray(m["extent_closed"])
    np.testing.assert_allclose(ext[0], np.minimum(top[0], bot[0]))
    np.testing.assert_allclose(ext[1], np.maximum(top[1], bot[1]))
    # The rest pose puts the lowest bottom vertex on the table.
    r = sapien.Pose([0, 0, 0], list(asset.rest_quat_wxyz)).to_transformation_matrix()[:3, :3]
    corners = np.array([[x, y, z] for x in bot[:, 0] for y in bot[:, 1] for z in bot[:, 2]])
    assert (corners @ r.T)[:, 2].min() + asset.rest_z == pytest.approx(0.0, abs=1e-6)
    hinge_w = r @ [0, 0, 1]
    if asset.part_kind == "lid":
        assert abs(hinge_w[2]) < 1e-6, "lid hinge must be horizontal"
        np.testing.assert_allclose(up_world(asset), [0, 0, 1], atol=1e-6)
    else:
        assert abs(abs(hinge_w[2]) - 1) < 1e-6, "door hinge must be vertical"


def test_lip_overhangs_base(asset):
    m = asset.meta
    top, bot = np.asarray(m["top_aabb"]), np.asarray(m["bottom_aabb"])
    overhang = bot[0, 0] - top[0, 0]
    assert overhang >= 0.02, f"{asset.name}: lip overhangs the base front by only {overhang * 1e3:.1f} mm"
    assert overhang == pytest.approx(0.025, abs=1e-6)
    e = m["grasp_edge"]
    assert e["x"] == pytest.approx(top[0, 0], abs=1e-9)
    assert e["y_outer"] == pytest.approx(top[1, 1], abs=1e-9), "palm face of the lip is the part's outer face"
    z0, z1 = e["z_range"]
    assert top[0, 2] - 1e-9 <= z0 < z1 <= top[1, 2] + 1e-9
    assert z1 - z0 >= 0.02, "lip narrower than a finger"
    assert e["thickness"] >= 0.008 - 1e-9
    assert e["y_outer"] - e["thickness"] >= top[0, 1] - 1e-9


def test_part_clears_base_over_joint_range(asset):
    # Checked on the collision hulls (what PhysX sees), densely over [lo, hi]:
    # the 1 mm gap is the narrowest clearance and it is kept near q = 0.
    bottoms, tops = hull_halfspaces(asset, "bottom"), hull_halfspaces(asset, "top")
    lo, hi = asset.limits
    worst = -np.inf
    for q in np.linspace(lo, hi, 64):
        # Joint axis (0, 0, -1): the part's points map by R_z(-q), so do its normals.
        c, s = np.cos(q), np.sin(q)
        rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        for n, d in tops:
            for b in bottoms:
                worst = max(worst, overlap_depth((n @ rot.T, d), b))
    assert worst < -1e-4, f"{asset.name}: part meets the base (depth {worst:.2e})"


# ----------------------------------------------------------------------------- physics


def test_opening_moves_far_edge_up(asset):
    scene = make_scene()
    art = load(scene, asset, fix_root=True)
    top, bottom = link(art, "top"), link(art, "bottom")
    edge = far_edge(asset)
    q = min(1.0, asset.limits[1])
    art.set_qpos(np.array([0.0], dtype=np.float32))
    w0 = to_world(top.entity_pose, edge)
    art.set_qpos(np.array([q], dtype=np.float32))
    w1 = to_world(top.entity_pose, edge)
    inv = bottom.entity_pose.inv()
    c0, c1 = to_world(inv, w0), to_world(inv, w1)
    assert c1[1] - c0[1] > 0.02, "opening must move the part toward +y (canonical)"
    # Closed form: R_z(-q) applied to the edge.
    expected = np.array([edge[0] * np.cos(q) + edge[1] * np.sin(q), -edge[0] * np.sin(q) + edge[1] * np.cos(q), 0])
    np.testing.assert_allclose(c1, expected, atol=1e-5)
    if asset.part_kind == "lid":
        assert w1[2] - w0[2] > 0.02, "opening a lid must lift its far edge"


def push_force(asset, arm: float) -> float:
    """Enough to beat gravity on a closed lid (COM at arm/2) plus the joint damping at ~2 rad/s,
    without slamming the part into its upper limit."""
    return 0.75 * asset.mass_top * 9.81 + 2.0 * float(asset.meta.get("damping", 0.0)) / arm


def test_push_opens_with_fixed_base(asset):
    scene = make_scene()
    art = load(scene, asset, fix_root=True)
    top, bottom = link(art, "top"), link(art, "bottom")
    p_bot0 = bottom.entity_pose
    edge = far_edge(asset)
    force = push_force(asset, abs(edge[0]))
    q0 = float(art.qpos[0])
    for _ in range(int(0.5 / DT)):
        m = top.entity_pose.to_transformation_matrix()
        # Push along the part's own normal (+y of the top frame) at the edge.
        top.add_force_at_point(m[:3, 1] * force, m[:3, :3] @ edge + m[:3, 3])
        scene.step()
        pb = bottom.entity_pose
        assert np.linalg.norm(pb.p - p_bot0.p) < 1e-3
    q1 = float(art.qpos[0])
    assert q1 - q0 > 0.2, f"{asset.name}: pushed part opened only {q1 - q0:.3f} rad"
    assert q1 <= asset.limits[1] + 0.05
    ang = np.abs(
        (bottom.entity_pose.q * np.sign(bottom.entity_pose.q[0])) - np.asarray(p_bot0.q) * np.sign(p_bot0.q[0])
    ).max()
    assert ang < 1e-3


def test_push_lip_from_below_opens(asset):
    scene = make_scene()
    art = load(scene, asset, fix_root=True)
    top, bottom = link(art, "top"), link(art, "bottom")
    p_bot0 = bottom.entity_pose
    point = lip_underside(asset)
    force = push_force(asset, abs(point[0]))
    # Canonical +y of the fixed base: straight up for lids, toward opening for the door.
    up = p_bot0.to_transformation_matrix()[:3, 1]
    q0 = float(art.qpos[0])
    for _ in range(int(0.5 / DT)):
        m = top.entity_pose.to_transformation_matrix()
        top.add_force_at_point(up * force, m[:3, :3] @ point + m[:3, 3])
        scene.step()
    assert np.linalg.norm(bottom.entity_pose.p - p_bot0.p) < 1e-3
    q1 = float(art.qpos[0])
    assert q1 - q0 > 0.2, f"{asset.name}: lip pushed from below opened only {q1 - q0:.3f} rad"
    assert q1 <= asset.limits[1] + 0.05


def test_free_base_rests_upright(asset):
    scene = make_scene()
    art = load(scene, asset, fix_root=False)
    bottom = link(art, "bottom")
    p0 = bottom.entity_pose
    up0 = p0.to_transformation_matrix()[:3, :3] @ asset.meta["up_canonical"]
    for _ in range(int(1.0 / DT)):
        scene.step()
    p1 = bottom.entity_pose
    up1 = p1.to_transformation_matrix()[:3, :3] @ asset.meta["up_canonical"]
    tilt = np.degrees(np.arccos(np.clip(np.dot(up0, up1), -1, 1)))
    assert tilt < 2.0, f"{asset.name} tipped by {tilt:.2f} deg"
    assert p0.p[2] - p1.p[2] < 5e-3, f"{asset.name} sank {1e3 * (p0.p[2] - p1.p[2]):.1f} mm"
    assert p1.p[2] - p0.p[2] < 5e-3, f"{asset.name} jumped (started in penetration?)"
    assert np.linalg.norm(p1.p[:2] - p0.p[:2]) < 5e-3, f"{asset.name} slid"
    assert abs(float(art.qpos[0])) < 0.05, "closed part should stay closed at rest"


# ----------------------------------------------------------------------------- generator


@pytest.mark.parametrize("name", ["box", "ketchup"])
def test_build_reproduces_committed_files(name, tmp_path):
    # "box" goes through the committed CoACD cache; "ketchup"'s cap is a
    # union of two boxes that are their own hulls.
    from src.assets.objects import build_object

    urdf = build_object(name, tmp_path)
    committed = ASSET_ROOT / name
    assert urdf == tmp_path / name / f"{name}.urdf"
    assert urdf.read_text() == (committed / f"{name}.urdf").read_text()
    assert json.loads((urdf.parent / "meta.json").read_text()) == json.loads((committed / "meta.json").read_text())
    fresh = sorted(p.name for p in urdf.parent.iterdir())
    assert fresh == sorted(p.name for p in committed.iterdir())
    for f in fresh:
        assert (urdf.parent / f).read_bytes() == (committed / f).read_bytes(), f


def test_hull_files_match_urdf(asset):
    text = asset.urdf_path.read_text()
    for part in ("bottom", "top"):
        hulls = sorted(asset.root.glob(f"{part}_hull_*.obj"))
        assert len(hulls) == asset.meta["hull_counts"][part] >= 1
        for h in hulls:
            assert f'filename="{h.name}"' in text


def test_coacd_is_deterministic():
    from src.assets.convex import decompose, is_convex, run_coacd
    from src.assets.objects import SPECS, shape_mesh

    mesh = shape_mesh(SPECS["box"].bottom)
    assert not is_convex(mesh)
    runs = [run_coacd(mesh, threshold=0.05, max_hulls=16, seed=0) for _ in range(2)]
    assert len(runs[0]) == len(runs[1]) > 1
    v0 = sorted(h.volume for h in runs[0])
    v1 = sorted(h.volume for h in runs[1])
    np.testing.assert_allclose(v0, v1, atol=1e-9, rtol=1e-6)
    # And the committed cache holds exactly what a fresh run gives.
    cached = decompose(mesh, cache_dir=ASSET_ROOT / "_hull_cache")
    np.testing.assert_allclose(sorted(h.volume for h in cached), v0, atol=1e-9, rtol=1e-6)


def test_convex_input_skips_coacd(tmp_path):
    import trimesh

    from src.assets.convex import decompose

    m = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    assert decompose(m, cache_dir=tmp_path) == [m]
    assert not any(tmp_path.iterdir())


def test_cache_roundtrip(tmp_path, monkeypatch):
    from src.assets import convex
    from src.assets.objects import SPECS, shape_mesh

    mesh = shape_mesh(SPECS["box"].bottom)
    first = convex.decompose(mesh, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("*.hulls.json"))) == 1
    monkeypatch.setattr(convex, "run_coacd", lambda *a, **k: pytest.fail("cache miss"))
    again = convex.decompose(mesh, cache_dir=tmp_path)
    assert [h.vertices.tolist() for h in again] == [h.vertices.tolist() for h in first]
    # Different parameters must not hit the same entry.
    monkeypatch.setattr(convex, "run_coacd", lambda *a, **k: [])
    assert convex.decompose(mesh, cache_dir=tmp_path, threshold=0.1) == []


# ----------------------------------------------------------------------------- registry errors


def test_unknown_name():
    with pytest.raises(KeyError) as ei:
        object_asset("teapot")
    assert isinstance(ei.value, ValueError)
    msg = str(ei.value)
    assert "teapot" in msg and all(n in msg for n in PROCEDURAL_OBJECTS)
    with pytest.raises(ValueError, match="source"):
        object_asset("box", source="shapenet")


def test_missing_files(tmp_path):
    with pytest.raises(FileNotFoundError) as ei:
        object_asset("box", root=tmp_path)
    msg = str(ei.value)
    assert str(tmp_path / "box" / "box.urdf") in msg and "python -m src.assets.objects" in msg
    shutil.copytree(ASSET_ROOT / "box", tmp_path / "box")
    (tmp_path / "box" / "meta.json").unlink()
    with pytest.raises(FileNotFoundError, match="meta.json"):
        object_asset("box", root=tmp_path)


@pytest.mark.parametrize(
    "mutate, key",
    [
        (lambda m: m["masses"].pop("top"), "masses.top"),
        (lambda m: m.pop("rest_pose"), "rest_pose.q"),
        (lambda m: m.pop("limits"), "limits"),
        (lambda m: m.__setitem__("limits", [0.0]), "limits"),
        (lambda m: m.__setitem__("part_kind", "flap"), "part_kind"),
    ],
)
def test_malformed_meta(tmp_path, mutate, key):
    shutil.copytree(ASSET_ROOT / "box", tmp_path / "box")
    path = tmp_path / "box" / "meta.json"
    meta = json.loads(path.read_text())
    mutate(meta)
    path.write_text(json.dumps(meta))
    with pytest.raises(ValueError) as ei:
        object_asset("box", root=tmp_path)
    assert str(path) in str(ei.value) and key in str(ei.value)


def test_invalid_json(tmp_path):
    shutil.copytree(ASSET_ROOT / "box", tmp_path / "box")
    path = tmp_path / "box" / "meta.json"
    path.write_text("{not json")
    with pytest.raises(ValueError, match="meta.json"):
        object_asset("box", root=tmp_path)


def test_arctic_lookup(tmp_path, monkeypatch):
    monkeypatch.setenv("ARTIGRASP_DATA", str(tmp_path))
    d = tmp_path / "arctic" / "objects" / "phone"
    with pytest.raises(FileNotFoundError, match="ARTIGRASP_DATA"):
        object_asset("phone", source="arctic")
    shutil.copytree(ASSET_ROOT / "box", d)
    (d / "box.urdf").rename(d / "phone.urdf")
    meta = json.loads((d / "meta.json").read_text())
    meta["name"] = "phone"
    (d / "meta.json").write_text(json.dumps(meta))
    a = object_asset("phone", source="arctic")
    assert a.urdf_path == d / "phone.urdf" and a.mass_top == pytest.approx(0.127)
    with pytest.raises(KeyError):
        object_asset("teapot", source="arctic")
