"""Image-based references from prediction files in ARCTIC's format (extract_predicts.py), made here
from a synthetic sequence plus known noise: the importer recovers the poses, every image-based
reference has its motion-capture twin, and a malformed file gets one line naming the file and key."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from src.assets.arctic import load_part_meshes
from src.assets.mano_convention import mano_pose_to_joint_angles
from src.assets.mano_hand import load_mano, mano_paths
from src.references import arctic as ra
from src.references import predictions as rp
from src.references.schema import load_references
from tests.test_arctic_fixtures import write_arctic_object, write_mano_dir, write_sequence

IOI_OFFSET = 2
FRAMES = np.arange(3, 100)  # the frames with images (the first three have none)
NOISE = dict(pose=0.02, trans=0.0005, angle=0.003)  # rad, m, rad: per-frame Gaussian, seeded


def world2cam(view: int) -> np.ndarray:
    """An allocentric camera looking at the synthetic table from the side, a little above it."""
    w2c = np.eye(4)
    w2c[:3, :3] = Rotation.from_euler("xyz", [-100.0, 5.0 * view, 20.0 + 30.0 * view], degrees=True).as_matrix()
    w2c[:3, 3] = [0.05 * view, 0.3, 1.6]
    return w2c


def noisy(seq: ra.ArcticSequence, seed: int = 0) -> ra.ArcticSequence:
    """``seq`` as an estimator might have seen it: the known noise on every frame."""
    rng = np.random.default_rng(seed)
    hands = {
        s: {
            **h,
            "pose": h["pose"] + rng.normal(0, NOISE["pose"], h["pose"].shape),
            "trans": h["trans"] + rng.normal(0, NOISE["trans"], h["trans"].shape),
        }
        for s, h in seq.hands.items()
    }
    return ra.ArcticSequence(
        seq.subject,
        seq.name,
        seq.object,
        seq.angle + rng.normal(0, NOISE["angle"], seq.num_frames),
        seq.base_rotvec,
        seq.base_pos,
        hands,
    )


def write_misc(arctic: Path, subjects=("s01", "s02", "s05")) -> None:
    misc = {s: {"ioi_offset": IOI_OFFSET, "world2cam": [world2cam(v).tolist() for v in range(1, 9)]} for s in subjects}
    (arctic / "meta" / "misc.json").write_text(json.dumps(misc))


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("pred")
    mano = write_mano_dir(root / "mano")
    models = {s: load_mano(p, s) for s, p in mano_paths(mano).items()}
    arctic = root / "arctic"
    write_arctic_object(arctic, "box")
    write_misc(arctic)
    paths = write_sequence(arctic, models, "s05")
    mocap = ra.load_sequence("s05", "box_use_01", "box", *paths)
    estimate = noisy(mocap)
    folder = rp.write_predictions(
        root / "logs" / "3558f1342" / "eval", estimate, models, world2cam(1), 1, IOI_OFFSET, frames=FRAMES, pad_rows=4
    )
    surfaces = ra.PartSurfaces(load_part_meshes(arctic, "box"))
    misc = rp.read_misc(arctic)
    pred = rp.load_predictions(folder)
    found = rp.references_from_predictions(
        pred, mocap, misc, arctic / "raw_seqs", surfaces, models, ra.ExtractionSettings()
    )
    return dict(
        root=root,
        mano=mano,
        models=models,
        arctic=arctic,
        mocap=mocap,
        estimate=estimate,
        folder=folder,
        pred=pred,
        misc=misc,
        found=found,
    )


def test_the_importer_recovers_the_estimated_poses_in_the_world(setup):
    pred, estimate, models = setup["pred"], setup["estimate"], setup["models"]
    frames = pred.frames(IOI_OFFSET)
    np.testing.assert_array_equal(frames, FRAMES)  # image number - ioi_offset; the padded rows are cut
    w2c = rp.world_to_camera(setup["misc"], setup["arctic"] / "raw_seqs", "s05", "box_use_01", 1, frames)
    [world] = rp.to_world_sequences(pred, frames, w2c, models)
    np.testing.assert_array_equal(world.frames, FRAMES)
    # float16 files, as ARCTIC writes them: about 0.5 mm at a metre, 1e-3 rad.
    np.testing.assert_allclose(world.base_pos, estimate.base_pos[FRAMES], atol=1e-3)
    np.testing.assert_allclose(world.angle, estimate.angle[FRAMES], atol=2e-3)
    rel = Rotation.from_rotvec(world.base_rotvec).inv() * Rotation.from_rotvec(estimate.base_rotvec[FRAMES])
    assert rel.magnitude().max() < 2e-3
    for side in models:
        got, want = world.hands[side], estimate.hands[side]
        np.testing.assert_allclose(got["trans"], want["trans"][FRAMES], atol=1e-3)
        np.testing.assert_allclose(got["pose"], want["pose"][FRAMES], atol=2e-3)
        rel = Rotation.from_rotvec(got["rot"]).inv() * Rotation.from_rotvec(want["rot"][FRAMES])
        assert rel.magnitude().max() < 2e-3


def test_the_egocentric_camera_moves_with_each_frame(setup, tmp_path):
    models, estimate = setup["models"], setup["estimate"]
    n = estimate.num_frames
    turn = Rotation.from_euler("z", np.linspace(0, 40, n)[:, None], degrees=True).as_matrix() @ world2cam(2)[:3, :3]
    shift = np.stack([np.linspace(0, 0.2, n), np.full(n, 0.3), np.full(n, 1.4)], 1)
    seqs = tmp_path / "raw_seqs"
    (seqs / "s05").mkdir(parents=True)
    np.save(
        seqs / "s05" / "box_use_01.egocam.dist.npy",
        np.array({"R_k_cam_np": turn, "T_k_cam_np": shift[:, :, None], "intrinsics": np.eye(3)}, dtype=object),
    )
    w2c = np.tile(np.eye(4), (n, 1, 1))
    w2c[:, :3, :3], w2c[:, :3, 3] = turn, shift
    folder = rp.write_predictions(
        tmp_path / "eval", estimate, models, w2c[FRAMES], 0, IOI_OFFSET, frames=FRAMES, dtype="float32"
    )
    pred = rp.load_predictions(folder)
    frames = pred.frames(IOI_OFFSET)
    [world] = rp.to_world_sequences(pred, frames, rp.world_to_camera({}, seqs, "s05", "box_use_01", 0, frames), models)
    np.testing.assert_allclose(world.base_pos, estimate.base_pos[FRAMES], atol=1e-6)
    np.testing.assert_allclose(world.hands["left"]["trans"], estimate.hands["left"]["trans"][FRAMES], atol=1e-6)
    with pytest.raises(rp.CameraError, match=r"s01/box_use_01\.egocam\.dist\.npy not found"):
        rp.world_to_camera({}, seqs, "s01", "box_use_01", 0, frames)
    with pytest.raises(rp.CameraError, match="no camera 9"):
        rp.world_to_camera(setup["misc"], seqs, "s05", "box_use_01", 9, frames)


def test_the_image_based_references_come_from_the_same_heuristics(setup):
    found, estimate, models = setup["found"], setup["estimate"], setup["models"]
    assert sorted(r.kind for r in found.image) == ["articulate", "grasp"]
    for ref in found.image:
        p = ref.provenance
        assert p["pose_source"] == "image" and p["image_based"] is True and p["view"] == 1
        assert p["subject"] == "s05" and p["sequence"] == "box_use_01" and FRAMES[0] <= p["frame"] < 100
        for side in ref.active_sides:  # the estimated fingers at that frame, as extraction converts them
            q = mano_pose_to_joint_angles(estimate.hands[side]["pose"][p["frame"]], models[side].hands_mean)
            np.testing.assert_allclose(ref.hands[side].finger_q, q, atol=3e-3)


def test_every_image_based_reference_has_its_mocap_twin(setup):
    found, mocap, models = setup["found"], setup["mocap"], setup["models"]
    assert len(found.image) == len(found.mocap)
    for image, twin in zip(found.image, found.mocap):
        pi, pt = image.provenance, twin.provenance
        assert (twin.object, twin.kind, twin.part, twin.active_sides) == (
            image.object,
            image.kind,
            image.part,
            image.active_sides,
        )
        assert (pt["subject"], pt["sequence"], pt["frame"], pt["segment"]) == (
            pi["subject"],
            pi["sequence"],
            pi["frame"],
            pi["segment"],
        )
        assert pt["pose_source"] == "mocap" and pt["image_based"] is False
        assert pi["twin"] == twin.name and pt["twin"] == image.name and image.name != twin.name
        # The twin's poses are the motion capture's at that frame: the clean fingers.
        for side in twin.active_sides:
            q = mano_pose_to_joint_angles(mocap.hands[side]["pose"][pt["frame"]], models[side].hands_mean)
            np.testing.assert_allclose(twin.hands[side].finger_q, q, atol=1e-9)
    errors = rp.pose_errors(list(zip(found.image, found.mocap)))
    assert errors["hands"] == sum(len(r.active_sides) for r in found.image)
    assert 0.3 * NOISE["pose"] < np.mean(errors["finger_joint_std"]) < 3 * NOISE["pose"]
    assert errors["wrist_pos_std"] < 0.005


def _broken(setup, tmp_path) -> Path:
    folder = tmp_path / setup["folder"].name
    shutil.copytree(setup["folder"], folder)
    return folder


def test_a_malformed_file_gets_one_line_naming_the_file_and_key(setup, tmp_path):
    folder = _broken(setup, tmp_path)
    torch.save(torch.zeros(len(FRAMES), 4, dtype=torch.float16), folder / "preds" / "pred.object.rot.pt")
    with pytest.raises(rp.PredictionFormatError) as e:
        rp.load_predictions(folder)
    message = str(e.value)
    assert "\n" not in message
    assert message.startswith(str(folder / "preds" / "pred.object.rot.pt"))
    assert "key pred.object.rot has shape (97, 4), expected (T, 3)" in message

    (folder / "preds" / "pred.object.rot.pt").unlink()
    with pytest.raises(rp.PredictionFormatError, match=r"pred\.object\.rot\.pt: key pred\.object\.rot not found"):
        rp.load_predictions(folder)
    (folder / "preds" / "pred.mano.beta.l.pt").write_bytes(b"not a torch file")
    with pytest.raises(
        rp.PredictionFormatError, match=r"pred\.mano\.beta\.l\.pt: key pred\.mano\.beta\.l cannot be read"
    ):
        rp.load_predictions(folder)
    torch.save(["./images/s05/box_use_01/3/00005.jpg"], folder / "meta_info" / "meta_info.imgname.pt")
    with pytest.raises(
        rp.PredictionFormatError,
        match=r"meta_info\.imgname\.pt: key meta_info\.imgname has "
        r"'\./images/s05/box_use_01/3/00005\.jpg'",
    ):
        rp.load_predictions(folder)


def test_rows_short_of_the_images_and_non_finite_values_are_named(setup, tmp_path):
    folder = _broken(setup, tmp_path)
    torch.save(torch.zeros(10, 3), folder / "preds" / "pred.mano.cam_t.r.pt")
    with pytest.raises(
        rp.PredictionFormatError,
        match=r"pred\.mano\.cam_t\.r\.pt: key pred\.mano\.cam_t\.r has 10 rows "
        r"for 97 images",
    ):
        rp.load_predictions(folder)
    torch.save(torch.full((len(FRAMES), 3), float("nan")), folder / "preds" / "pred.mano.cam_t.r.pt")
    with pytest.raises(
        rp.PredictionFormatError, match=r"pred\.mano\.cam_t\.r\.pt: key pred\.mano\.cam_t\.r contains NaN"
    ):
        rp.load_predictions(folder)
    with pytest.raises(rp.PredictionFormatError, match="no <subject>_<sequence>_<view>/preds/ folder"):
        rp.find_prediction_folders(folder / "preds")  # a folder, but none of ARCTIC's under it
    with pytest.raises(rp.PredictionFormatError, match="no such folder"):
        rp.find_prediction_folders(tmp_path / "nowhere")


def test_prepare_writes_both_sources_holds_the_subject_out_and_measures_the_errors(setup, tmp_path):
    from src.prepare import run
    from tests.conftest import compose_cfg

    arctic, models = tmp_path / "arctic", setup["models"]
    shutil.copytree(setup["arctic"], arctic)
    for subject in ("s01", "s02"):  # the training subjects
        write_sequence(arctic, models, subject)
    out = tmp_path / "out"
    log = io.StringIO()
    with contextlib.redirect_stdout(log):
        run(
            compose_cfg(
                [
                    f"out={out}",
                    "objects.names=[box]",
                    f"arctic.root={arctic}",
                    f"mano.root={setup['mano']}",
                    f"arctic.predictions={setup['root'] / 'logs' / '3558f1342'}",
                ],
                config_name="prepare",
            )
        )
    image = load_references(out / "arctic/predictions/image/test/box.json")
    mocap = load_references(out / "arctic/predictions/mocap/test/box.json")
    assert [r.name for r in image] == [r.name for r in setup["found"].image]
    assert [r.provenance["twin"] for r in image] == [r.name for r in mocap]
    train = load_references(out / "arctic/references/train/box.json")
    test = load_references(out / "arctic/references/test/box.json")
    assert "s05" not in {r.provenance["subject"] for r in train}  # the predictions' subject is held out
    assert "s05" in {r.provenance["subject"] for r in test}
    errors = json.loads((out / "arctic/predictions/errors.json").read_text())
    assert len(errors["finger_joint_std"]) == 15 and errors["hands"] == 3
    assert "held out of train" in log.getvalue() and "image-based references, 2 mocap twins" in log.getvalue()
    # The measured errors are a noise preset.
    from src.references.noise import resolve_preset

    assert resolve_preset(out / "arctic/predictions/errors.json").wrist_pos_std == errors["wrist_pos_std"]
    # Predictions need MANO to pose them; nothing is written without.
    with pytest.raises(ValueError, match="arctic.predictions needs arctic.root .* and mano.root"):
        run(
            compose_cfg(
                [
                    f"out={tmp_path / 'none'}",
                    "objects.names=[box]",
                    f"arctic.root={arctic}",
                    f"arctic.predictions={setup['root'] / 'logs'}",
                ],
                config_name="prepare",
            )
        )
    assert not (tmp_path / "none").exists()
