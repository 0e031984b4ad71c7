"""The glTF export of motion files round-trips: a glTF reader (pygltflib, not the exporter's code)
finds every link, one key per step, and link poses equal to the motion's (computed here from the
motion's own arrays with the project's kinematics, not the simulator) within 1e-5. The local
server serves the viewer page and the motion files, and nothing else."""

from __future__ import annotations

import json
import threading
import urllib.error
import urllib.request
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from src.eval.motion import load_motion
from src.mdp.rotations import euler_xyz_to_matrix

REPO = Path(__file__).resolve().parents[1]
SHORT = [
    "task.sequence.grasp_steps=3",
    "task.sequence.lift_steps=3",
    "task.sequence.relocate_steps=3",
    "task.sequence.release_steps=2",
    "task.sequence.transit_steps=3",
    "task.sequence.articulate_steps=4",
]
FINGERS = ("index", "middle", "pinky", "ring", "thumb")  # the order of q[6:51] (src.mdp.kinematics)
TOL = 1e-5


def read_glb(path: Path):
    pygltflib = pytest.importorskip("pygltflib", reason="pip install -e '.[test]' (pygltflib reads the files)")
    gltf = pygltflib.GLTF2().load_binary(str(path))
    blob = gltf.binary_blob()

    def accessor(index: int) -> np.ndarray:
        acc = gltf.accessors[index]
        view = gltf.bufferViews[acc.bufferView]
        dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[acc.componentType]
        width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        return np.frombuffer(blob, dtype, acc.count * width, start).reshape(acc.count, width).astype(np.float64)

    return gltf, accessor


class Poses:
    """Each node's translation, rotation (x, y, z, w) and scale at a step, as a reader plays them."""

    def __init__(self, path: Path):
        self.gltf, self.accessor = read_glb(path)
        self.nodes = {n.name: i for i, n in enumerate(self.gltf.nodes)}
        animation = self.gltf.animations[0]
        self.channels = {(c.target.node, c.target.path): animation.samplers[c.sampler] for c in animation.channels}

    def track(self, name: str, path: str) -> np.ndarray | None:
        sampler = self.channels.get((self.nodes[name], path))
        return None if sampler is None else self.accessor(sampler.output)

    def at(self, name: str, path: str, step: int) -> np.ndarray:
        values = self.track(name, path)
        if values is not None:
            return values[step]
        node = self.gltf.nodes[self.nodes[name]]
        default = {"translation": [0, 0, 0], "rotation": [0, 0, 0, 1], "scale": [1, 1, 1]}[path]
        return np.asarray(getattr(node, path) or default, dtype=np.float64)


def matrix_xyzw(q) -> np.ndarray:
    return Rotation.from_quat(q).as_matrix()


def matrix_wxyz(q) -> np.ndarray:
    w, x, y, z = q
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def assert_pose(poses: Poses, name: str, step: int, position, rotation: np.ndarray):
    got_p, got_q = poses.at(name, "translation", step), poses.at(name, "rotation", step)
    assert np.abs(got_p - position).max() < TOL, (name, step, got_p, position)
    assert np.abs(matrix_xyzw(got_q) - rotation).max() < TOL, (name, step)


def visual_links(urdf: Path) -> list[str]:
    return [link.get("name") for link in ET.parse(urdf).getroot().findall("link") if link.find("visual") is not None]


def hinge(urdf: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The object's revolute joint: origin position, origin rotation, axis (in the base frame)."""
    joint = next(j for j in ET.parse(urdf).getroot().findall("joint") if j.get("type") == "revolute")
    origin = joint.find("origin")
    xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    rpy = Rotation.from_euler("xyz", [float(v) for v in origin.get("rpy", "0 0 0").split()]).as_matrix()
    return xyz, rpy, np.array([float(v) for v in joint.find("axis").get("xyz").split()])


def hand_link_poses(root_pose, q: np.ndarray, side: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World poses of the palm and the 15 finger segments from the root pose and the 51 angles:
    the wrist's translation and xyz rotation, then each finger joint at its keypoint (the hand's
    joint frames are translations of each other, src.mdp.kinematics)."""
    from src.assets.hand import open_hand_geometry
    from src.mdp.kinematics import HandKinematics

    kin = HandKinematics(open_hand_geometry(side))  # the shipped hand (conf/hand/open.yaml)
    qt = torch.tensor(q[None], dtype=torch.float64)
    root_r, root_p = matrix_wxyz(root_pose[3:7]), np.asarray(root_pose[:3])
    wrist_p, wrist_r = (t[0].numpy() for t in kin.wrist_pose_root(qt.float()))
    palm_r = root_r @ wrist_r
    palm_p = root_r @ wrist_p + root_p
    keypoints = kin.keypoints_palm(qt.float())[0].numpy() @ palm_r.T + palm_p
    joint_r = euler_xyz_to_matrix(qt[0, 6:51].reshape(5, 3, 3)).numpy()
    out = {f"{side}_palm": (palm_p, palm_r)}
    for f, finger in enumerate(FINGERS):
        r = palm_r
        for k in range(3):
            r = r @ joint_r[f, k]
            out[f"{side}_{finger}{k + 1}"] = (keypoints[1 + 4 * f + k], r)
    return out


@pytest.fixture(scope="module")
def chain_run(tmp_path_factory):
    """A two-object chain with both hands (short stages): src.generate writes chain.glb itself."""
    from src.generate import main

    out = tmp_path_factory.mktemp("viewer") / "run"
    main(
        [
            "generate.objects=[box,laptop]",
            "task.hands=[right,left]",
            *SHORT,
            "generate.keyframes=0",
            "generate.video=false",
            f"hydra.run.dir={out}",
        ]
    )
    return out


def test_a_chain_exports_every_link_with_a_key_per_step_and_the_motions_poses(chain_run):
    motion = load_motion(chain_run / "chain.npz")
    summary = json.loads((chain_run / "sequence.json").read_text())
    assert summary["viewer"] == str(chain_run / "chain.glb")
    poses = Poses(chain_run / "chain.glb")
    segments = motion.metadata["segments"]
    steps = motion.num_steps
    assert steps == 2 * 19

    # every link with a visual, of both hands and both objects, and both targets of each object
    urdfs = {side: REPO / "assets" / "hands" / f"open_{side}.urdf" for side in ("right", "left")}
    hand_links = [name for side in ("right", "left") for name in visual_links(urdfs[side])]
    assert len(hand_links) == 2 * 16
    objects = [f"{o}/{part}" for o in ("box", "laptop") for part in ("bottom", "top")]
    targets = [f"{o}/target_{kind}" for o in ("box", "laptop") for kind in ("base", "angle")]
    assert set(hand_links + objects + targets + ["world", "table"]) == set(poses.nodes)
    world = poses.gltf.nodes[poses.nodes["world"]]
    assert sorted(world.children) == sorted(i for n, i in poses.nodes.items() if n != "world")
    assert all(poses.gltf.nodes[poses.nodes[n]].mesh is not None for n in hand_links + objects + targets)

    # one animation track per link, a key at each of the motion's steps (100 Hz, from 0)
    for name in hand_links + objects:
        for path in ("translation", "rotation"):
            sampler = poses.channels[(poses.nodes[name], path)]
            times = poses.accessor(sampler.input)[:, 0]
            assert times.shape == (steps,)
            assert np.abs(times - (motion.time - motion.time[0])).max() < 1e-6
            assert poses.track(name, path).shape[0] == steps
    assert np.allclose(np.diff(motion.time), 0.01)
    extras = poses.gltf.scenes[0].extras["artigrasp"]
    assert extras["dt"] == pytest.approx(0.01) and extras["steps"] == steps
    assert [s["stage_steps"] for s in extras["segments"]] == [s["stage_steps"] for s in summary["segments"]]

    sampled = [0, 5, 18, 19, 26, 37]
    for step in sampled:
        seg = next(s for s in segments if s["start_step"] <= step < s["start_step"] + s["steps"])
        name = seg["object"]
        # each object shown in its own segment only
        for other in ("box", "laptop"):
            for part in ("bottom", "top", "target_base", "target_angle"):
                want = 1.0 if other == name else 0.0
                assert np.allclose(poses.at(f"{other}/{part}", "scale", step), want), (other, part, step)
        # the object's base is the motion's base pose, its part the base turned about the hinge by the angle
        base = motion.object_base_pose[step]
        base_r = matrix_wxyz(base[3:7])
        assert_pose(poses, f"{name}/bottom", step, base[:3], base_r)
        urdf = REPO / "assets" / "objects" / "procedural" / name / f"{name}.urdf"
        xyz, rpy, axis = hinge(urdf)
        top_r = base_r @ rpy @ Rotation.from_rotvec(axis * motion.object_angle[step]).as_matrix()
        assert_pose(poses, f"{name}/top", step, base_r @ xyz + base[:3], top_r)
        # the targets: the goal base pose, and the part at the target angle on it
        target, angle = np.asarray(seg["target_base_pose"]), seg["target_angle"]
        target_r = matrix_wxyz(target[3:7])
        assert_pose(poses, f"{name}/target_base", step, target[:3], target_r)
        assert_pose(
            poses,
            f"{name}/target_angle",
            step,
            target_r @ xyz + target[:3],
            target_r @ rpy @ Rotation.from_rotvec(axis * angle).as_matrix(),
        )
        # the hands' links from the root pose and the joint angles
        for side in ("right", "left"):
            links = hand_link_poses(np.asarray(seg["hand_root_pose"][side]), motion.hand_qpos[side][step], side)
            assert len(links) == 16
            for link, (p, r) in links.items():
                assert_pose(poses, link, step, p, r)


def test_a_saved_evaluation_trial_gets_its_glb_with_the_hands_found_by_reset(tmp_path):
    """eval.save_motions=true writes <trial>.glb beside <trial>.npz; its motion has no stored root
    poses, so the export recovers them by resetting with the trial's reference."""
    from src.evaluate import main

    out = tmp_path / "eval"
    main(
        [
            "method=pd_ik",
            "protocol=articulate",
            "task.hands=[right]",
            "objects.names=[box]",
            "eval.max_references=1",
            "eval.target_angles=[1.0]",
            "task.episode_length=12",
            "eval.save_motions=true",
            f"hydra.run.dir={out}",
        ]
    )
    npz = sorted((out / "motions").glob("*.npz"))
    assert len(npz) == 1 and npz[0].with_suffix(".glb").is_file()
    motion = load_motion(npz[0])
    assert "hand_root_pose" not in motion.metadata
    poses = Poses(npz[0].with_suffix(".glb"))
    assert poses.track("right_palm", "translation").shape == (motion.num_steps, 3)
    for step in (0, motion.num_steps - 1):
        base = motion.object_base_pose[step]
        assert_pose(poses, "box/bottom", step, base[:3], matrix_wxyz(base[3:7]))
    # one segment: nothing is hidden, and the (fixed) targets are static nodes
    assert poses.track("box/bottom", "scale") is None and poses.track("box/target_angle", "rotation") is None
    # the hand's root pose stays put: recovered from step 0's palm, it puts every link at every step
    # where the joint angles say
    q = motion.hand_qpos["right"]
    wrist_p, wrist_r = q[0, :3], euler_xyz_to_matrix(torch.tensor(q[0, 3:6])).numpy()
    palm_p, palm_r = poses.at("right_palm", "translation", 0), matrix_xyzw(poses.at("right_palm", "rotation", 0))
    root_r = palm_r @ wrist_r.T
    root_q = Rotation.from_matrix(root_r).as_quat()  # x, y, z, w
    root = np.concatenate([palm_p - root_r @ wrist_p, [root_q[3], *root_q[:3]]])
    for step in range(motion.num_steps):
        for link, (p, r) in hand_link_poses(root, q[step], "right").items():
            assert_pose(poses, link, step, p, r)


def test_the_command_line_says_what_is_wrong(tmp_path, capsys):
    from src.viz.export import main, parse_args, run

    with pytest.raises(ValueError, match="motion= is missing"):
        parse_args([])
    with pytest.raises(ValueError, match="is not key=value"):
        parse_args(["chain.npz"])
    with pytest.raises(FileNotFoundError, match=r"motion=.*no such file"):
        run([f"motion={tmp_path / 'missing.npz'}"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no .npz motion files"):
        run([f"motion={tmp_path / 'empty'}"])
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(SystemExit):
        main([f"motion={tmp_path / 'bad.npz'}"])
    assert "not a readable .npz motion file" in capsys.readouterr().err


# --- the local server --------------------------------------------------------------------------------
@pytest.fixture
def served(tmp_path):
    from http.server import ThreadingHTTPServer

    from src.viz.serve import make_handler

    run = tmp_path / "run"
    (run / "motions").mkdir(parents=True)
    (run / "chain.glb").write_bytes(b"glTF chain")
    (run / "sequence.json").write_text('{"segments": []}')
    (run / "motions" / "00000_box_articulate.glb").write_bytes(b"glTF trial")
    (run / "motions" / "00000_box_articulate.npz").write_bytes(b"not served")
    (tmp_path / "secret.glb").write_bytes(b"outside the run dir")
    bundle = tmp_path / "viewer.js"
    bundle.write_text("// the bundle")
    server = ThreadingHTTPServer(("127.0.0.1", 0), make_handler(run, bundle))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


def get(url: str) -> tuple[int, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, b""


def test_the_server_serves_the_pages_and_the_motion_files_only(served):
    status, index = get(served + "/")
    assert status == 200 and b"/view/chain.glb" in index and b"/view/motions/00000_box_articulate.glb" in index
    assert index.index(b"chain.glb") < index.index(b"00000_box")  # the chain first
    status, page = get(served + "/view/chain.glb")
    assert status == 200
    assert b'data-model="/files/chain.glb"' in page and b'data-sequence="/files/sequence.json"' in page
    assert b'<script type="module" src="/viewer.js">' in page
    _, trial = get(served + "/view/motions/00000_box_articulate.glb")
    assert b"data-sequence" not in trial  # sequence.json is the chain's
    assert get(served + "/files/chain.glb") == (200, b"glTF chain")
    assert get(served + "/viewer.js") == (200, b"// the bundle")
    for path in (
        "/files/motions/00000_box_articulate.npz",
        "/files/../secret.glb",
        "/files/%2e%2e/secret.glb",
        "/view/sequence.json",
        "/nothing",
    ):
        assert get(served + path)[0] == 404, path


def test_the_server_says_what_to_run_first(tmp_path):
    from src.viz.serve import make_server

    with pytest.raises(FileNotFoundError, match="no such file"):
        make_server(tmp_path / "missing")
    (tmp_path / "trial.npz").write_bytes(b"")
    with pytest.raises(ValueError, match=r"python -m src.viz.export motion="):
        make_server(tmp_path / "trial.npz")
    with pytest.raises(FileNotFoundError, match=r"no .glb files.*python -m src.viz.export"):
        make_server(tmp_path)


def test_without_npm_the_bundle_build_says_what_to_install(tmp_path, monkeypatch):
    import shutil

    from src.viz import serve

    folder = tmp_path / "viewer"
    (folder / "src").mkdir(parents=True)
    for name in ("package.json", "package-lock.json"):
        (folder / name).write_text("{}")
    (folder / "src" / "viewer.js").write_text("")
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(serve.ViewerBuildError, match="apt-get install npm"):
        serve.viewer_bundle(folder)
    # a built bundle whose sources did not change is used as it is, npm or not
    (folder / "dist").mkdir()
    (folder / "dist" / "viewer.js").write_text("// built")
    (folder / "dist" / "viewer.js.sha256").write_text(serve.sources_digest(folder) + "\n")
    assert serve.viewer_bundle(folder).read_text() == "// built"
    (folder / "src" / "viewer.js").write_text("// changed")
    with pytest.raises(serve.ViewerBuildError):
        serve.viewer_bundle(folder)
