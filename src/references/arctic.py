"""Hand pose references from ARCTIC sequences, with the paper's heuristics (SPEC §4).

Per sequence (``raw_seqs/<subject>/<seq>.mano.npy`` + ``<seq>.object.npy``):

1. Pose both MANO hands for every frame (``src.assets.mano_hand.pose_mano``: the subject's shape,
   the stored pose plus hands_mean, linear blend skinning without pose correctives) and the two
   object parts (the top turned by the angle about (0, 0, -1), then the base pose, mm -> m).
2. Contacts: a hand link touches a part when one of its vertices (vertices belong to the link of
   their largest skinning weight, as in the MANO hand's hulls) lies within ``contact_threshold``
   of the part's surface (sampled every ``surface_spacing``).
3. A touching frame is *grasp* when the base moves faster than ``speed_threshold`` and otherwise
   *articulation* when a hand touches the top and the angle changes faster than
   ``angle_speed_threshold`` (both smoothed over ``smooth_frames``); frames with no touch are dropped.
4. Runs of one kind (gaps up to ``max_gap`` frames bridged, runs under ``min_frames`` dropped) are
   interaction subsequences; each gives one reference at its frame with the most hand-part contacts
   (ties: the one nearest the run's middle). Its hands are those touching the part acted on.

A reference stores the finger angles (MANO axis-angle + mean -> intrinsic x-y-z Euler, clipped to
the hand's limits), the wrist (the MANO root joint, J0(shape) + trans, and the global rotation)
in the frame of the part acted on (top for articulation, base for grasp), the contact flags, and
the object pose with the world shifted so the table (the lowest point the object reaches in the
sequence) is at z = 0. Every reference records where its poses came from (``pose_source``:
``mocap``, or ``image`` for image-based estimates, which go through the same code: those in the
raw-sequence layout with ``image_based`` set, ARCTIC's own prediction files through
``src.references.predictions``) and the raw-sequence frame it was taken at (``frame``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from src.assets.hand import open_hand_geometry
from src.assets.mano_convention import mano_pose_to_joint_angles
from src.assets.mano_hand import NUM_JOINTS, ManoModel, pose_mano
from src.references.schema import HandReference, Reference

MM = 0.001
PARTS = ("top", "bottom")
SEQ_LAYOUT = (
    "ARCTIC raw_seqs/<subject>/<seq>.mano.npy (a pickled dict: 'right'/'left' -> rot (T,3), pose (T,45), "
    "trans (T,3), shape (10,)) next to <seq>.object.npy (float array (T,7): angle, axis-angle (3), "
    "translation in mm (3))"
)


class SequenceFormatError(ValueError):
    """An ARCTIC sequence file is missing or malformed; the message names the file and the layout."""


@dataclass
class ExtractionSettings:
    fps: float = 30.0
    contact_threshold: float = 0.005  # m
    speed_threshold: float = 0.05  # m/s, base speed above which a touch is a grasp
    angle_speed_threshold: float = 0.1  # rad/s
    smooth_frames: int = 5
    min_frames: int = 5
    max_gap: int = 2
    surface_spacing: float = 0.002  # m
    image_based: bool = False

    @property
    def pose_source(self) -> str:
        return "image" if self.image_based else "mocap"


@dataclass
class ArcticSequence:
    subject: str
    name: str
    object: str
    angle: np.ndarray  # (T,)
    base_rotvec: np.ndarray  # (T, 3)
    base_pos: np.ndarray  # (T, 3) m
    hands: dict  # side -> {"rot", "pose", "trans", "shape"}
    # The raw sequence's frame of each row (T,): a piece of a sequence (image-based estimates cover
    # the frames that have images) keeps the frame numbers of the whole. None: rows 0 .. T-1.
    frames: np.ndarray | None = None

    @property
    def num_frames(self) -> int:
        return len(self.angle)

    def frame(self, t: int) -> int:
        """The raw sequence's frame number of row ``t``."""
        return int(t if self.frames is None else self.frames[t])

    def row(self, frame: int) -> int:
        """The row holding raw frame ``frame``."""
        rows = np.arange(self.num_frames) if self.frames is None else np.asarray(self.frames)
        hit = np.flatnonzero(rows == int(frame))
        if not len(hit):
            raise ValueError(
                f"{self.subject}/{self.name}: frame {frame} is not among its frames {int(rows[0])}..{int(rows[-1])}"
            )
        return int(hit[0])


def find_sequences(seqs_dir, objects) -> list[tuple[str, str, str, Path, Path]]:
    """(subject, sequence, object, mano path, object path) for the requested objects, sorted."""
    seqs_dir = Path(seqs_dir).expanduser()
    if not seqs_dir.is_dir():
        raise SequenceFormatError(
            f"sequence folder {seqs_dir} not found; expected {SEQ_LAYOUT} "
            "(or pass arctic.references=false to import the objects only)"
        )
    found = []
    for mano in sorted(seqs_dir.glob("*/*.mano.npy")):
        seq = mano.name[: -len(".mano.npy")]
        obj = seq.split("_")[0]
        if obj not in objects:
            continue
        obj_path = mano.with_name(f"{seq}.object.npy")
        if not obj_path.is_file():
            raise SequenceFormatError(f"{obj_path} not found (needed next to {mano.name}); expected {SEQ_LAYOUT}")
        found.append((mano.parent.name, seq, obj, mano, obj_path))
    return found


def _array(value, shape, path: Path, what: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SequenceFormatError(f"{path}: {what} is not numeric; expected {SEQ_LAYOUT}") from None
    if a.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, a.shape)):
        want = "(" + ", ".join("T" if n is None else str(n) for n in shape) + ")"
        raise SequenceFormatError(f"{path}: {what} has shape {a.shape}, expected {want}; layout: {SEQ_LAYOUT}")
    if not np.all(np.isfinite(a)):
        raise SequenceFormatError(f"{path}: {what} contains NaN or inf")
    return a


def load_sequence(subject: str, name: str, obj: str, mano_path, object_path) -> ArcticSequence:
    mano_path, object_path = Path(mano_path), Path(object_path)
    try:
        raw = np.load(object_path, allow_pickle=False)
    except Exception as e:
        raise SequenceFormatError(
            f"{object_path}: cannot be read as a .npy array ({e}); expected {SEQ_LAYOUT}"
        ) from None
    o = _array(raw, (None, 7), object_path, "the array")
    try:
        data = np.load(mano_path, allow_pickle=True)
        data = data.item() if data.dtype == object and data.shape == () else data
    except Exception as e:
        raise SequenceFormatError(f"{mano_path}: cannot be read ({e}); expected {SEQ_LAYOUT}") from None
    if not isinstance(data, dict):
        raise SequenceFormatError(f"{mano_path}: expected a pickled dict with 'right' and 'left'; layout: {SEQ_LAYOUT}")
    hands = {}
    for side in ("right", "left"):
        h = data.get(side)
        if not isinstance(h, dict):
            raise SequenceFormatError(f"{mano_path}: missing key {side!r}; expected {SEQ_LAYOUT}")
        for key in ("rot", "pose", "trans"):
            if key not in h:
                raise SequenceFormatError(f"{mano_path}: {side}.{key} is missing; expected {SEQ_LAYOUT}")
        hands[side] = {
            "rot": _array(h["rot"], (len(o), 3), mano_path, f"{side}.rot"),
            "pose": _array(h["pose"], (len(o), 45), mano_path, f"{side}.pose"),
            "trans": _array(h["trans"], (len(o), 3), mano_path, f"{side}.trans"),
            "shape": np.asarray(h.get("shape", np.zeros(10)), dtype=np.float64).reshape(-1),
        }
    return ArcticSequence(subject, name, obj, o[:, 0], o[:, 1:4], o[:, 4:7] * MM, hands)


class PartSurfaces:
    """Surface samples of the two parts (canonical frame, m) for nearest-distance queries."""

    def __init__(self, meshes: dict[str, trimesh.Trimesh], spacing: float = 0.002, seed: int = 0):
        self.trees, self.low_points = {}, {}
        for part in PARTS:
            m = meshes[part]
            count = int(np.clip(m.area / spacing**2, 2000, 200_000))
            pts, _ = trimesh.sample.sample_surface(m, count, seed=seed)
            self.trees[part] = cKDTree(np.vstack([pts, m.vertices]))
            self.low_points[part] = np.asarray(m.convex_hull.vertices)


def part_poses(seq: ArcticSequence) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World (R (T,3,3), p (T,3)) of the base and of the top link (base ∘ rotation about (0,0,-1))."""
    rb = Rotation.from_rotvec(seq.base_rotvec).as_matrix()
    hinge = Rotation.from_rotvec(seq.angle[:, None] * np.array([0.0, 0.0, -1.0])).as_matrix()
    return {"bottom": (rb, seq.base_pos), "top": (rb @ hinge, seq.base_pos)}


def hand_contacts(verts_w: np.ndarray, link_of_vertex: np.ndarray, surfaces: PartSurfaces, poses, threshold: float):
    """(T, 16, 2) link-part contact flags (parts in PARTS order) from world vertices (T, V, 3)."""
    n = len(verts_w)
    out = np.zeros((n, NUM_JOINTS, len(PARTS)), dtype=bool)
    for pi, part in enumerate(PARTS):
        r, p = poses[part]
        local = np.einsum("tij,tvi->tvj", r, verts_w - p[:, None])
        d, _ = surfaces.trees[part].query(local.reshape(-1, 3), distance_upper_bound=threshold, workers=-1)
        near = (d < threshold).reshape(n, -1)
        for j in range(NUM_JOINTS):
            out[:, j, pi] = near[:, link_of_vertex == j].any(axis=1)
    return out


def _smooth(x: np.ndarray, k: int) -> np.ndarray:
    if k <= 1 or len(x) < k:
        return x
    pad = np.concatenate([np.repeat(x[:1], k // 2, 0), x, np.repeat(x[-1:], k - 1 - k // 2, 0)])
    kernel = np.ones(k) / k
    if x.ndim == 1:
        return np.convolve(pad, kernel, mode="valid")
    return np.stack([np.convolve(pad[:, i], kernel, mode="valid") for i in range(x.shape[1])], 1)


def runs(mask: np.ndarray, max_gap: int, min_frames: int) -> list[tuple[int, int]]:
    """[start, end) of the True runs after bridging gaps of up to ``max_gap`` frames."""
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return []
    out, start, prev = [], idx[0], idx[0]
    for i in idx[1:]:
        if i - prev > max_gap + 1:
            out.append((int(start), int(prev) + 1))
            start = i
        prev = i
    out.append((int(start), int(prev) + 1))
    return [(s, e) for s, e in out if e - s >= min_frames]


def label_frames(seq: ArcticSequence, contacts: dict, s: ExtractionSettings) -> dict[str, np.ndarray]:
    """Per-frame masks {"grasp", "articulate"} (T,) from contacts and object motion."""
    touch_any = np.any([c.any(axis=(1, 2)) for c in contacts.values()], axis=0)
    touch_top = np.any([c[:, :, 0].any(axis=1) for c in contacts.values()], axis=0)
    dt = 1.0 / s.fps
    if seq.num_frames > 1:
        speed = np.linalg.norm(np.gradient(_smooth(seq.base_pos, s.smooth_frames), dt, axis=0), axis=1)
        omega = np.abs(np.gradient(_smooth(seq.angle, s.smooth_frames), dt))
    else:
        speed = omega = np.zeros(seq.num_frames)
    grasp = touch_any & (speed > s.speed_threshold)
    return {"grasp": grasp, "articulate": touch_top & ~grasp & (omega > s.angle_speed_threshold)}


def _quat_wxyz(r: np.ndarray) -> list[float]:
    x, y, z, w = Rotation.from_matrix(r).as_quat()
    q = np.array([w, x, y, z])
    return (q if q[0] >= 0 else -q).tolist()


@dataclass
class SequenceAnalysis:
    """What the heuristics need of a sequence, computed once: the parts' world poses, per hand the
    joints (T, 16, 3) and link-part contacts (T, 16, 2), the frame labels and the table height."""

    poses: dict
    joints: dict
    contacts: dict
    labels: dict
    table_z: float


def analyse_sequence(
    seq: ArcticSequence, surfaces: PartSurfaces, models: dict[str, ManoModel], s: ExtractionSettings
) -> SequenceAnalysis:
    poses = part_poses(seq)
    contacts, joints = {}, {}
    for side, model in models.items():
        h = seq.hands[side]
        full = h["pose"] + model.hands_mean
        joints[side], verts = pose_mano(model, h["rot"], full, h["trans"], betas=h["shape"])
        contacts[side] = hand_contacts(verts, model.link_index, surfaces, poses, s.contact_threshold)
    labels = label_frames(seq, contacts, s)
    rb, pb = poses["bottom"]
    rt = poses["top"][0]
    lows = np.concatenate(
        [
            np.einsum("tij,vj->tvi", rb, surfaces.low_points["bottom"]),
            np.einsum("tij,vj->tvi", rt, surfaces.low_points["top"]),
        ],
        1,
    )
    table_z = float((lows[..., 2] + pb[:, None, 2]).min())
    return SequenceAnalysis(poses, joints, contacts, labels, table_z)


def _part_columns(kind: str) -> list[int]:
    return [0] if kind == "articulate" else [0, 1]


def build_reference(
    seq: ArcticSequence,
    a: SequenceAnalysis,
    models: dict[str, ManoModel],
    s: ExtractionSettings,
    t: int,
    kind: str,
    segment: tuple[int, int],
    sides=None,
) -> Reference | None:
    """The reference at row ``t``: its hands are ``sides`` (None: those touching the part acted on,
    and None is returned where no hand does)."""
    part_cols = _part_columns(kind)
    part = "top" if kind == "articulate" else "bottom"
    r_p, p_p = a.poses[part][0][t], a.poses[part][1][t]
    rb, pb = a.poses["bottom"]
    hands, clipped = {}, {}
    for side, model in models.items():
        flags = a.contacts[side][t][:, part_cols].any(axis=1)
        if (sides is None and not flags.any()) or (sides is not None and side not in sides):
            continue
        geom = open_hand_geometry(side)
        q = mano_pose_to_joint_angles(seq.hands[side]["pose"][t], model.hands_mean)
        q_clip = np.clip(q, geom.joint_lower[6:], geom.joint_upper[6:])
        clipped[side] = int(np.sum(np.abs(q_clip - q) > 1e-9))
        wrist_w, rot_w = a.joints[side][t, 0], Rotation.from_rotvec(seq.hands[side]["rot"][t]).as_matrix()
        hands[side] = HandReference(
            active=True,
            finger_q=q_clip.tolist(),
            wrist_pos_p=(r_p.T @ (wrist_w - p_p)).tolist(),
            wrist_quat_p=_quat_wxyz(r_p.T @ rot_w),
            contacts=flags.astype(float).tolist(),
        )
    if not hands:
        return None
    frame = seq.frame(t)
    suffix = "" if s.pose_source == "mocap" else f"_{s.pose_source}"
    return Reference(
        object=seq.object,
        kind=kind,
        part=part,
        object_pos=(pb[t] - np.array([0.0, 0.0, a.table_z])).tolist(),
        object_quat=_quat_wxyz(rb[t]),
        object_angle=float(seq.angle[t]),
        hands=hands,
        name=f"{seq.object}_{kind}_{'_'.join(hands)}_{seq.subject}_{seq.name}_{frame:05d}{suffix}",
        provenance={
            "source": "arctic",
            "pose_source": s.pose_source,
            "image_based": bool(s.image_based),
            "subject": seq.subject,
            "sequence": seq.name,
            "frame": frame,
            "segment": [seq.frame(segment[0]), seq.frame(segment[1] - 1) + 1],
            "fps": s.fps,
            "table_z": round(a.table_z, 6),
            "clipped_dof": clipped,
        },
    )


def extract_sequence(
    seq: ArcticSequence, surfaces: PartSurfaces, models: dict[str, ManoModel], s: ExtractionSettings
) -> list[Reference]:
    a = analyse_sequence(seq, surfaces, models, s)
    refs = []
    for kind in ("articulate", "grasp"):
        part_cols = _part_columns(kind)
        for start, end in runs(a.labels[kind], s.max_gap, s.min_frames):
            score = sum(c[start:end][:, :, part_cols].any(axis=2).sum(axis=1) for c in a.contacts.values())
            best = np.flatnonzero(score == score.max()) + start
            t = int(best[np.argmin(np.abs(best - (start + end - 1) / 2))])
            ref = build_reference(seq, a, models, s, t, kind, (start, end))
            if ref is not None:
                refs.append(ref)
    return refs
