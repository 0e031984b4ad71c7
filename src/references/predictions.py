"""Image-based references from ARCTIC's own hand–object regressor (paper Table IV).

ARCTIC's baseline (ArcticNet) writes its predictions on a split with::

    python scripts_method/extract_predicts.py --setup p1 --method arctic_sf \\
        --load_ckpt logs/3558f1342/checkpoints/last.ckpt --run_on val --extraction_mode eval_pose

(``vis_pose`` writes the same keys plus the camera intrinsics). The layout read here is that of
zc-alexfan/arctic at commit a1ef95a (``src/extraction/interface.py``: ``save_results``,
``std_interface``; ``src/extraction/keys/eval_pose.py`` and ``vis_pose.py``), with
``scripts_method/extract_predicts.py`` at 52310db: one folder per sequence and camera,
``logs/<exp>/eval/<subject>_<sequence>_<view>/``, holding one ``torch.save`` file per key:

==========================================  ===========================================================
``preds/pred.mano.pose.{r,l}.pt``           (T, 16, 3, 3) rotation matrices: the root (camera frame),
                                            then the 15 finger joints relative to MANO's hands_mean
                                            (ARCTIC's MANO layers have flat_hand_mean off); (T, 48)
                                            axis-angle is accepted too
``preds/pred.mano.beta.{r,l}.pt``           (T, 10) MANO shape
``preds/pred.mano.cam_t.{r,l}.pt``          (T, 3) m, added to the MANO output posed without a
                                            translation: the root joint is at J0(beta) + cam_t
``preds/pred.object.rot.pt``                (T, 3) axis-angle, the object's canonical frame -> camera
``preds/pred.object.radian.pt``             (T,) or (T, 1) articulation angle, rad
``preds/pred.object.cam_t.pt``              (T, 3) m, the canonical origin in the camera frame
``meta_info/meta_info.imgname.pt``          T image paths ``.../<subject>/<sequence>/<view>/<image>.jpg``
``meta_info/meta_info.intrinsics.pt``       (T, 3, 3), optional (``vis_pose`` only)
==========================================  ===========================================================

Floats are stored as float16 (ARCTIC halves them to save space: about 0.5 mm at 1 m). Prediction
files may hold more rows than images (the LSTM pads to whole windows); they are cut to the images,
as ARCTIC's own evaluation does. The image of ``<image>.jpg`` is raw-sequence frame ``int(<image>)
- ioi_offset`` (``meta/misc.json``, per subject).

Into the world frame of the motion-capture sequences: camera ``view`` 1–8 (allocentric) has the
fixed ``world2cam[view - 1]`` of ``meta/misc.json``; view 0 (egocentric) moves, its per-frame
world -> camera transform is ``R_k_cam_np``/``T_k_cam_np`` of ``raw_seqs/<subject>/<sequence>.egocam.dist.npy``
(both in metres). The intrinsics are not needed: both hands and the object are estimated in one
camera frame, and a reference keeps only their relation and gravity's direction, which the
extrinsics give. The world-frame estimate is an :class:`ArcticSequence` and goes through the
motion-capture code unchanged (``src.references.arctic``: contacts, frame labels, runs, the best
frame, the part frame, the table height), with ``pose_source: image``.

Each image-based reference has its motion-capture twin (:func:`twin_reference`): the reference at
the same raw frame of the same sequence, with the same kind, part and hands, built from
``raw_seqs`` by the same code — the paper's protocol of comparing both sources on the same frames.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from src.assets.mano_hand import ManoModel
from src.references.arctic import (
    ArcticSequence,
    ExtractionSettings,
    PartSurfaces,
    analyse_sequence,
    build_reference,
    extract_sequence,
)
from src.references.schema import Reference

SIDES = {"r": "right", "l": "left"}
LAYOUT = (
    "ARCTIC's prediction folders <subject>_<sequence>_<view>/ as scripts_method/extract_predicts.py "
    "--extraction_mode eval_pose (or vis_pose) writes them: preds/pred.mano.{pose,beta,cam_t}.{r,l}.pt, "
    "preds/pred.object.{rot,radian,cam_t}.pt, meta_info/meta_info.imgname.pt (docs/arctic_mano.md)"
)
FOLDER = re.compile(r"^(s\d+)_(.+)_(\d+)$")


class PredictionFormatError(ValueError):
    """A prediction file is missing or malformed; the one-line message names the file and the key."""


@dataclass
class ImagePredictions:
    """One camera's predictions on one sequence, in its camera frame (m, rad)."""

    subject: str
    sequence: str
    view: int
    folder: Path
    images: list[str]  # (T,) image names
    hand_rotmats: dict[str, np.ndarray]  # side -> (T, 16, 3, 3)
    hand_betas: dict[str, np.ndarray]  # side -> (T, 10)
    hand_cam_t: dict[str, np.ndarray]  # side -> (T, 3)
    object_rotvec: np.ndarray  # (T, 3)
    object_angle: np.ndarray  # (T,)
    object_cam_t: np.ndarray  # (T, 3)
    intrinsics: np.ndarray | None = None  # (T, 3, 3)

    @property
    def object(self) -> str:
        return self.sequence.split("_")[0]

    def frames(self, ioi_offset: int) -> np.ndarray:
        """The raw-sequence frame of each row."""
        return np.array([int(Path(name).stem) for name in self.images]) - int(ioi_offset)


def find_prediction_folders(root) -> list[Path]:
    """Every ``<subject>_<sequence>_<view>/`` with a ``preds/`` folder under ``root`` (``logs/<exp>``,
    its ``eval/``, or one such folder), sorted."""
    root = Path(root).expanduser()
    if not root.is_dir():
        raise PredictionFormatError(f"arctic.predictions={root}: no such folder; expected {LAYOUT}")
    found = sorted(p.parent for p in root.rglob("preds") if p.is_dir() and FOLDER.match(p.parent.name))
    if (root / "preds").is_dir() and FOLDER.match(root.name):
        found = [root]
    if not found:
        raise PredictionFormatError(
            f"arctic.predictions={root}: no <subject>_<sequence>_<view>/preds/ folder under it; expected {LAYOUT}"
        )
    return found


def _load(path: Path, key: str):
    import torch

    if not path.is_file():
        raise PredictionFormatError(f"{path}: key {key} not found; expected {LAYOUT}")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # a truncated or foreign file: torch's message is long; the first line says why
        reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise PredictionFormatError(f"{path}: key {key} cannot be read by torch.load ({reason})") from None


def _array(value, path: Path, key: str, shapes: list[tuple], n: int | None) -> np.ndarray:
    """``value`` as float64 with one of ``shapes`` (None: the frame count); rows cut to ``n``."""
    try:
        a = np.asarray(value.float().numpy() if hasattr(value, "float") else value, dtype=np.float64)
    except (TypeError, ValueError, RuntimeError):
        raise PredictionFormatError(f"{path}: key {key} is not a numeric array") from None
    want = " or ".join("(" + ", ".join("T" if d is None else str(d) for d in s) + ")" for s in shapes)
    if n is not None and a.ndim >= 1 and len(a) > n:
        a = a[:n]  # whole windows padded past the last image
    for shape in shapes:
        if a.ndim == len(shape) and all(d is None or d == m for d, m in zip(shape, a.shape)):
            break
    else:
        raise PredictionFormatError(f"{path}: key {key} has shape {tuple(a.shape)}, expected {want}")
    if n is not None and len(a) != n:
        raise PredictionFormatError(f"{path}: key {key} has {len(a)} rows for {n} images (meta_info.imgname)")
    if not np.all(np.isfinite(a)):
        raise PredictionFormatError(f"{path}: key {key} contains NaN or inf")
    return a


def load_predictions(folder) -> ImagePredictions:
    """Read and check one prediction folder; errors name the file and the key."""
    folder = Path(folder)
    m = FOLDER.match(folder.name)
    if m is None:
        raise PredictionFormatError(f"{folder}: the folder name is not <subject>_<sequence>_<view>; expected {LAYOUT}")
    subject, sequence, view = m.group(1), m.group(2), int(m.group(3))
    key = "meta_info.imgname"
    path = folder / "meta_info" / f"{key}.pt"
    images = _load(path, key)
    if isinstance(images, np.ndarray):
        images = images.tolist()
    if not isinstance(images, (list, tuple)) or not images or not all(isinstance(s, str) for s in images):
        raise PredictionFormatError(f"{path}: key {key} must be a non-empty list of image paths")
    for name in images:
        parts = Path(name).parts[-4:]
        if (
            len(parts) < 4
            or parts[0] != subject
            or parts[1] != sequence
            or parts[2] != str(view)
            or not Path(name).stem.isdigit()
        ):
            raise PredictionFormatError(
                f"{path}: key {key} has {name!r}, not an image "
                f".../{subject}/{sequence}/{view}/<number>.jpg of this folder"
            )
    n = len(images)
    frames = [int(Path(s).stem) for s in images]
    if len(set(frames)) != n:
        raise PredictionFormatError(f"{path}: key {key} names an image twice")

    def read(key: str, shapes: list[tuple]) -> np.ndarray:
        sub = "meta_info" if key.startswith("meta_info.") else "preds"
        p = folder / sub / f"{key}.pt"
        return _array(_load(p, key), p, key, shapes, n)

    rotmats, betas, cam_t = {}, {}, {}
    for short, side in SIDES.items():
        pose = read(f"pred.mano.pose.{short}", [(None, 16, 3, 3), (None, 48)])
        if pose.ndim == 2:
            pose = Rotation.from_rotvec(pose.reshape(-1, 3)).as_matrix().reshape(n, 16, 3, 3)
        else:  # float16 matrices are a little off orthonormal: the nearest rotation
            pose = Rotation.from_matrix(pose.reshape(-1, 3, 3)).as_matrix().reshape(n, 16, 3, 3)
        rotmats[side] = pose
        betas[side] = read(f"pred.mano.beta.{short}", [(None, 10)])
        cam_t[side] = read(f"pred.mano.cam_t.{short}", [(None, 3)])
    intrinsics = None
    if (folder / "meta_info" / "meta_info.intrinsics.pt").is_file():
        intrinsics = read("meta_info.intrinsics", [(None, 3, 3)])
    order = np.argsort(frames)  # std_interface sorts by image name; keep frame order whatever wrote them
    pick = lambda a: a[order]  # noqa: E731
    return ImagePredictions(
        subject,
        sequence,
        view,
        folder,
        [images[i] for i in order],
        {s: pick(v) for s, v in rotmats.items()},
        {s: pick(v) for s, v in betas.items()},
        {s: pick(v) for s, v in cam_t.items()},
        pick(read("pred.object.rot", [(None, 3)])),
        pick(read("pred.object.radian", [(None,), (None, 1)]).reshape(n)),
        pick(read("pred.object.cam_t", [(None, 3)])),
        None if intrinsics is None else pick(intrinsics),
    )


# --- cameras ---------------------------------------------------------------------------------------
class CameraError(ValueError):
    """The camera of a prediction folder cannot be placed in the world (misc.json or egocam file)."""


def read_misc(arctic_root) -> dict:
    path = Path(arctic_root) / "meta" / "misc.json"
    if not path.is_file():
        raise CameraError(
            f"{path} not found: image-based references need ARCTIC's camera parameters "
            "(meta/misc.json: world2cam, ioi_offset per subject)"
        )
    return json.loads(path.read_text())


def ioi_offset(misc: dict, subject: str) -> int:
    try:
        return int(misc[subject]["ioi_offset"])
    except (KeyError, TypeError, ValueError):
        raise CameraError(f"meta/misc.json: {subject}.ioi_offset is missing (the image -> frame offset)") from None


def world_to_camera(misc: dict, seqs_dir, subject: str, sequence: str, view: int, frames: np.ndarray) -> np.ndarray:
    """(T, 4, 4) world -> camera transforms (m) of ``view`` at raw frames ``frames``."""
    if view == 0:
        path = Path(seqs_dir) / subject / f"{sequence}.egocam.dist.npy"
        if not path.is_file():
            raise CameraError(f"{path} not found: the egocentric camera (view 0) moves; its pose is in this file")
        data = np.load(path, allow_pickle=True)
        data = data.item() if data.dtype == object and data.shape == () else data
        try:
            r, t = np.asarray(data["R_k_cam_np"], np.float64), np.asarray(data["T_k_cam_np"], np.float64)
        except (KeyError, TypeError, IndexError):
            raise CameraError(f"{path}: keys R_k_cam_np (T, 3, 3) and T_k_cam_np (T, 3, 1) expected") from None
        if frames.max() >= len(r) or frames.min() < 0:
            raise CameraError(f"{path}: holds {len(r)} frames, the predictions reach frame {int(frames.max())}")
        out = np.tile(np.eye(4), (len(frames), 1, 1))
        out[:, :3, :3], out[:, :3, 3] = r[frames], t[frames].reshape(-1, 3)
        return out
    try:
        w2c = np.asarray(misc[subject]["world2cam"][view - 1], np.float64)
    except (KeyError, IndexError, TypeError):
        raise CameraError(
            f"meta/misc.json: {subject}.world2cam has no camera {view} (views 1-8 are allocentric)"
        ) from None
    if w2c.shape != (4, 4):
        raise CameraError(f"meta/misc.json: {subject}.world2cam[{view - 1}] has shape {w2c.shape}, expected (4, 4)")
    return np.tile(w2c, (len(frames), 1, 1))


# --- camera frame <-> world --------------------------------------------------------------------------
def _runs_of_consecutive(frames: np.ndarray) -> list[slice]:
    cuts = np.flatnonzero(np.diff(frames) != 1) + 1
    bounds = [0, *cuts.tolist(), len(frames)]
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]


def to_world_sequences(
    pred: ImagePredictions, frames: np.ndarray, world2cam: np.ndarray, models: dict[str, ManoModel]
) -> list[ArcticSequence]:
    """The predictions as world-frame sequences in the raw-sequence layout, one per run of
    consecutive frames (the heuristics need neighbouring frames for speeds)."""
    rc, tc = world2cam[:, :3, :3], world2cam[:, :3, 3]
    rc_t = np.transpose(rc, (0, 2, 1))
    to_w = lambda p: np.einsum("tij,tj->ti", rc_t, p - tc)  # noqa: E731 (camera point -> world)
    hands = {}
    for side, model in models.items():
        rot_cam = pred.hand_rotmats[side]
        betas = pred.hand_betas[side]
        shape = betas.mean(axis=0)  # the raw layout has one shape per sequence
        root_cam = np.array([model.joints(b)[0] for b in betas]) + pred.hand_cam_t[side]
        hands[side] = {
            "rot": Rotation.from_matrix(rc_t @ rot_cam[:, 0]).as_rotvec(),
            "pose": Rotation.from_matrix(rot_cam[:, 1:].reshape(-1, 3, 3)).as_rotvec().reshape(-1, 45),
            "trans": to_w(root_cam) - model.joints(shape)[0],
            "shape": shape,
        }
    base_rot = Rotation.from_matrix(rc_t @ Rotation.from_rotvec(pred.object_rotvec).as_matrix()).as_rotvec()
    base_pos = to_w(pred.object_cam_t)
    out = []
    for piece in _runs_of_consecutive(frames):
        out.append(
            ArcticSequence(
                pred.subject,
                pred.sequence,
                pred.object,
                pred.object_angle[piece],
                base_rot[piece],
                base_pos[piece],
                {
                    s: {**{k: v[piece] for k, v in h.items() if k != "shape"}, "shape": h["shape"]}
                    for s, h in hands.items()
                },
                frames=frames[piece],
            )
        )
    return out


def write_predictions(
    out_dir,
    seq: ArcticSequence,
    models: dict[str, ManoModel],
    world2cam: np.ndarray,
    view: int,
    ioi_offset: int,
    frames=None,
    image_dir: str = "./data/arctic_data/data/images",
    dtype: str = "float16",
    pad_rows: int = 0,
) -> Path:
    """Write ``seq`` (world frame) at raw ``frames`` as ARCTIC's prediction files of camera ``view``
    (``world2cam`` (4, 4) or (T, 4, 4)): the inverse of :func:`load_predictions` +
    :func:`to_world_sequences`. For tests, and for estimators of other origins brought into ARCTIC's
    format. ``pad_rows`` appends rows past the last image, as ARCTIC's LSTM windows do."""
    import torch

    frames = np.arange(seq.num_frames) if frames is None else np.asarray(frames)
    rows = np.array([seq.row(f) for f in frames])
    w2c = np.broadcast_to(np.asarray(world2cam, np.float64), (len(rows), 4, 4))
    rc, tc = w2c[:, :3, :3], w2c[:, :3, 3]
    to_c = lambda p: np.einsum("tij,tj->ti", rc, p) + tc  # noqa: E731
    folder = Path(out_dir) / f"{seq.subject}_{seq.name}_{view}"
    keys = {}
    for short, side in SIDES.items():
        h, model = seq.hands[side], models[side]
        j0 = model.joints(h["shape"])[0]
        rot = rc @ Rotation.from_rotvec(h["rot"][rows]).as_matrix()
        fingers = Rotation.from_rotvec(h["pose"][rows].reshape(-1, 3)).as_matrix().reshape(len(rows), 15, 3, 3)
        keys[f"pred.mano.pose.{short}"] = np.concatenate([rot[:, None], fingers], 1)
        keys[f"pred.mano.beta.{short}"] = np.tile(h["shape"], (len(rows), 1))
        keys[f"pred.mano.cam_t.{short}"] = to_c(h["trans"][rows] + j0) - j0
    keys["pred.object.rot"] = Rotation.from_matrix(
        rc @ Rotation.from_rotvec(seq.base_rotvec[rows]).as_matrix()
    ).as_rotvec()
    keys["pred.object.radian"] = seq.angle[rows]
    keys["pred.object.cam_t"] = to_c(seq.base_pos[rows])
    for key, value in keys.items():
        value = np.concatenate([value, np.repeat(value[-1:], pad_rows, 0)]) if pad_rows else value
        path = folder / "preds" / f"{key}.pt"
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save(torch.from_numpy(np.ascontiguousarray(value)).to(getattr(torch, dtype)), path)
    (folder / "meta_info").mkdir(parents=True, exist_ok=True)
    images = [f"{image_dir}/{seq.subject}/{seq.name}/{view}/{f + ioi_offset:05d}.jpg" for f in frames]
    torch.save(images, folder / "meta_info" / "meta_info.imgname.pt")
    return folder


# --- references ------------------------------------------------------------------------------------
@dataclass
class PredictionReferences:
    """The image-based references of one prediction folder and their motion-capture twins, in pairs."""

    folder: Path
    image: list[Reference]
    mocap: list[Reference]


def twin_reference(
    image_ref: Reference, mocap: ArcticSequence, analysis, models, settings: ExtractionSettings
) -> Reference:
    """The motion-capture reference at ``image_ref``'s frame, with its kind, part and hands."""
    p = image_ref.provenance
    t = mocap.row(int(p["frame"]))
    segment = (mocap.row(p["segment"][0]), mocap.row(p["segment"][1] - 1) + 1)
    mocap_settings = ExtractionSettings(**{**settings.__dict__, "image_based": False})
    twin = build_reference(
        mocap, analysis, models, mocap_settings, t, image_ref.kind, segment, sides=image_ref.active_sides
    )
    if twin is None:
        raise RuntimeError(f"{image_ref.name}: no mocap twin at frame {p['frame']}")  # sides given: unreachable
    return twin


def references_from_predictions(
    pred: ImagePredictions,
    mocap: ArcticSequence,
    misc: dict,
    seqs_dir,
    surfaces: PartSurfaces,
    models: dict[str, ManoModel],
    settings: ExtractionSettings,
    mocap_analysis=None,
) -> PredictionReferences:
    """Image-based references of one prediction folder (the motion-capture heuristics on the
    predictions in the world frame) and, pair by pair, their twins from ``mocap``."""
    frames = pred.frames(ioi_offset(misc, pred.subject))
    if frames.min() < 0 or frames.max() >= mocap.num_frames:
        raise PredictionFormatError(
            f"{pred.folder / 'meta_info' / 'meta_info.imgname.pt'}: key meta_info.imgname reaches frames "
            f"{int(frames.min())}..{int(frames.max())} (image - ioi_offset), the sequence has 0..{mocap.num_frames - 1}"
        )
    w2c = world_to_camera(misc, seqs_dir, pred.subject, pred.sequence, pred.view, frames)
    image_settings = ExtractionSettings(**{**settings.__dict__, "image_based": True})
    analysis = mocap_analysis or analyse_sequence(mocap, surfaces, models, settings)
    image, twins = [], []
    for piece in to_world_sequences(pred, frames, w2c, models):
        for ref in extract_sequence(piece, surfaces, models, image_settings):
            twin = twin_reference(ref, mocap, analysis, models, settings)
            ref.name, twin.name = f"{ref.name}_view{pred.view}", f"{twin.name}_view{pred.view}"
            camera = {"view": pred.view, "predictions": pred.folder.name}
            if pred.intrinsics is not None:
                camera["focal_px"] = round(float(np.mean(pred.intrinsics[:, [0, 1], [0, 1]])), 3)
            ref.provenance.update(camera, twin=twin.name)
            twin.provenance.update(camera, twin=ref.name)
            image.append(ref)
            twins.append(twin)
    return PredictionReferences(pred.folder, image, twins)


# --- how far the image-based poses are from their twins ---------------------------------------------------
def pose_errors(pairs: list[tuple[Reference, Reference]]) -> dict:
    """Root-mean-square errors of image-based references against their twins, in the noise
    presets' terms (src.references.noise): per MANO finger joint (15, rad, per axis), the wrist
    position in the part frame (m, per axis) and the wrist rotation (rad, per axis of its rotation
    vector), over every hand of every pair."""
    dq, dp, dr = [], [], []
    for image, mocap in pairs:
        for side in image.active_sides:
            a, b = image.hands[side], mocap.hands[side]
            dq.append(np.subtract(a.finger_q, b.finger_q).reshape(15, 3))
            dp.append(np.subtract(a.wrist_pos_p, b.wrist_pos_p))
            qa, qb = np.roll(a.wrist_quat_p, -1), np.roll(b.wrist_quat_p, -1)  # (w, x, y, z) -> scipy's (x, y, z, w)
            dr.append((Rotation.from_quat(qb).inv() * Rotation.from_quat(qa)).as_rotvec())
    if not dq:
        raise ValueError("pose_errors: no pairs of references with hands")
    dq, dp, dr = np.array(dq), np.array(dp), np.array(dr)
    return {
        "finger_joint_std": np.sqrt((dq**2).mean(axis=(0, 2))).round(6).tolist(),
        "wrist_pos_std": round(float(np.sqrt((dp**2).mean())), 6),
        "wrist_rot_std": round(float(np.sqrt((dr**2).mean())), 6),
        "hands": int(len(dq)),
    }
