"""Synthetic ARCTIC / MANO inputs in the real formats (no licensed data), shared by the ARCTIC tests.

* ``write_mano_pkl``: a stick hand of 778 vertices with MANO's keys; J_regressor averages 8
  vertices placed symmetrically around each joint (so J_regressor · v_template is exactly the
  planted joints), weights are one-hot by the bone a vertex was placed on.
* ``write_arctic_object``: the "box" template, two boxes in mm (base and lid, ARCTIC's hinge).
* ``write_sequence``: 100 frames at 30 fps: no contact (0-24), the right hand on the lid while it
  opens (25-54), no contact (55-59), both hands on the base, static (60-69), then lifting it (70-99).
"""

from __future__ import annotations

import pickle
import sys
import types
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from src.assets.mano_convention import FINGERS, MIRROR_SIGNS
from src.assets.mano_hand import MANO_PARENTS, TIP_VERTICES

J0 = np.array([0.0957, 0.0064, 0.0062])
_BASES = {
    "index": (-0.088, -0.003, 0.025),
    "middle": (-0.095, 0.0, 0.004),
    "pinky": (-0.075, -0.006, -0.035),
    "ring": (-0.088, -0.003, -0.016),
    "thumb": (-0.027, -0.015, 0.026),
}
_BONES = {
    "index": (0.040, 0.022, 0.019),
    "middle": (0.045, 0.026, 0.021),
    "pinky": (0.033, 0.018, 0.020),
    "ring": (0.041, 0.026, 0.021),
    "thumb": (0.030, 0.032, 0.027),
}
_THUMB = np.array([-0.78, -0.27, 0.57]) / np.linalg.norm([-0.78, -0.27, 0.57])
ART_FRAMES, GRASP_FRAMES, TOUCH_STATIC = (25, 55), (70, 100), (60, 70)
FINGER_ROLL = 0.05  # rad about each finger joint's x axis: the planted finger pose


def stick_joints() -> tuple[np.ndarray, np.ndarray]:
    """Right-hand joints (16, 3) and fingertips (5, 3) in MANO's frame (fingers toward -x)."""
    J = np.zeros((16, 3))
    J[0] = J0
    tips = []
    for i, f in enumerate(FINGERS):
        d = _THUMB if f == "thumb" else np.array([-1.0, 0.0, 0.0])
        p = J0 + np.array(_BASES[f])
        for k in range(3):
            J[1 + 3 * i + k] = p
            p = p + d * _BONES[f][k]
        tips.append(p)
    return J, np.array(tips)


def stick_hand(seed: int = 0):
    """v_template (778, 3), J_regressor (16, 778), weights (778, 16) of the right stick hand."""
    rng = np.random.default_rng(seed)
    J, tips = stick_joints()
    v = np.zeros((778, 3))
    owner = np.zeros(778, dtype=int)
    reg = np.zeros((16, 778))
    tip_ids = {TIP_VERTICES[f]: tips[i] for i, f in enumerate(FINGERS)}
    free = [i for i in range(778) if i not in tip_ids]
    # 8 vertices per joint at +-2 mm along each axis pair: their mean is the joint.
    cube = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * 0.002
    for j in range(16):
        ids = [free.pop(0) for _ in range(8)]
        v[ids] = J[j] + cube
        owner[ids] = j
        reg[j, ids] = 1.0 / 8
    for i, f in enumerate(FINGERS):
        owner[TIP_VERTICES[f]] = 3 + 3 * i
        v[TIP_VERTICES[f]] = tips[i]
    ends = {
        j: (J[j + 1] if j % 3 else tips[(j - 1) // 3]) if j > 0 else J0 + np.array([-0.09, 0, 0]) for j in range(16)
    }
    per = len(free) // 16
    for j in range(16):
        ids, free = free[:per] if j < 15 else free, free[per:] if j < 15 else []
        t = rng.uniform(0.1, 0.9, len(ids))[:, None]
        if j == 0:  # the palm: a slab between the wrist and the knuckles
            pts = J0 + rng.uniform([-0.09, -0.012, -0.04], [0.0, 0.012, 0.035], (len(ids), 3))
        else:
            pts = J[j] + t * (ends[j] - J[j]) + rng.normal(0, 0.004, (len(ids), 3))
        v[ids], owner[ids] = pts, j
    weights = np.eye(16)[owner]
    return v, reg, weights


def write_mano_pkl(
    path: Path, side: str = "right", sparse: bool = False, drop: tuple = (), seed: int = 0, hands_mean_seed: int = 1
) -> Path:
    v, reg, weights = stick_hand(seed)
    mean = np.random.default_rng(hands_mean_seed).normal(0, 0.1, 45)
    if side == "left":
        v = v * np.array([-1.0, 1.0, 1.0])
        mean = (mean.reshape(15, 3) * MIRROR_SIGNS).reshape(45)
    if sparse:
        import scipy.sparse

        reg = scipy.sparse.csc_matrix(reg)
    faces = np.random.default_rng(2).integers(0, 778, (1538, 3))
    data = {
        "v_template": v,
        "f": faces,
        "J_regressor": reg,
        "weights": weights,
        "hands_mean": mean,
        "kintree_table": np.array([[2**32 - 1, *MANO_PARENTS[1:]], list(range(16))], dtype=np.int64),
        "shapedirs": np.zeros((778, 3, 10)),
        "posedirs": np.zeros((778, 3, 135)),
        "bs_style": "lbs",
    }
    for k in drop:
        data.pop(k)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        pickle.dump(data, f, protocol=2)
    return path


def write_mano_dir(root: Path, **kw) -> Path:
    write_mano_pkl(root / "MANO_RIGHT.pkl", "right", **kw)
    write_mano_pkl(root / "MANO_LEFT.pkl", "left", **kw)
    return root


def write_chumpy_pkl(path: Path) -> Path:
    """A pickle that references chumpy classes, as the original MANO files do."""
    mod = types.ModuleType("chumpy.ch")

    class Ch:
        pass

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    mod.Ch = Ch
    pkg = types.ModuleType("chumpy")
    sys.modules["chumpy"], sys.modules["chumpy.ch"] = pkg, mod
    try:
        path.write_bytes(pickle.dumps({"v_template": Ch()}, protocol=2))
    finally:
        del sys.modules["chumpy"], sys.modules["chumpy.ch"]
    return path


# --- ARCTIC ----------------------------------------------------------------------------------
BASE_MM = ((-251.0, -201.0, -170.0), (-1.0, -1.0, 170.0))
LID_MM = ((-276.0, 0.0, -170.0), (0.0, 10.0, 170.0))


def _box(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.array(lo), np.array(hi)
    return trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2))


def write_arctic_object(root: Path, name: str = "box") -> Path:
    d = root / "meta" / "object_vtemplates" / name
    d.mkdir(parents=True, exist_ok=True)
    bottom, top = _box(*BASE_MM), _box(*LID_MM)
    bottom.export(d / "bottom.obj")
    top.export(d / "top.obj")
    trimesh.util.concatenate([bottom, top]).export(d / "mesh.obj")
    (d / "parts.json").write_text(str([0] * len(bottom.vertices) + [1] * len(top.vertices)))
    return d


def rest_rotation() -> np.ndarray:
    # Lid up (+y -> +Z), hinge along +Y: how the object stands in the synthetic world.
    return np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def _hand_offsets(model, pose_abs):
    """Posed vertices relative to the wrist joint, hand frame (rot 0, trans -J0)."""
    from src.assets.mano_hand import pose_mano

    J = model.joints()
    _, verts = pose_mano(model, np.zeros((1, 3)), pose_abs[None], -J[None, 0])
    return verts[0]


def planted_poses(models) -> dict:
    """Wrist poses in the part frame: right on the lid (articulation), both on the base sides (grasp)."""
    pose_abs = np.tile([FINGER_ROLL, 0.0, 0.0], 15)
    out = {}
    v = _hand_offsets(models["right"], pose_abs)
    out["art_right"] = (np.array([-0.03, 0.010 + 0.002 - v[:, 1].min(), 0.0]), np.eye(3))
    # The thumb sticks out along the hand's z, which these rotations turn into -y (right) / +y (left).
    for side, sign, x, y in (("right", 1.0, -0.03, -0.05), ("left", -1.0, -0.22, -0.15)):
        r = Rotation.from_euler("x", sign * 90, degrees=True).as_matrix()
        vz = (_hand_offsets(models[side], pose_abs) @ r.T)[:, 2]
        z = 0.172 - vz.min() if sign > 0 else -0.172 - vz.max()
        out[f"grasp_{side}"] = (np.array([x, y, z]), r)
    return out


def write_sequence(
    root: Path, models, subject: str = "s01", seq: str = "box_use_01", object_shape: tuple | None = None
) -> tuple[Path, Path]:
    n, fps = 100, 30.0
    t = np.arange(n)
    angle = np.clip((t - ART_FRAMES[0]) / (ART_FRAMES[1] - 1 - ART_FRAMES[0]), 0, 1) * 0.6
    rb = rest_rotation()
    pb = np.tile([0.0, -0.1, 1.201], (n, 1))  # table at z = 1 m
    pb[:, 2] += np.clip(t - GRASP_FRAMES[0], 0, None) * 0.2 / fps
    hinge = Rotation.from_rotvec(angle[:, None] * np.array([0, 0, -1.0])).as_matrix()
    planted = planted_poses(models)
    pose_abs = np.tile([FINGER_ROLL, 0.0, 0.0], 15)
    hands = {}
    for side, model in models.items():
        j0 = model.joints()[0]
        far = np.array([1.0 if side == "right" else -1.0, 1.0, 1.5])
        rot, trans = np.zeros((n, 3)), np.tile(far - j0, (n, 1))
        for i in range(n):
            if side == "right" and ART_FRAMES[0] <= i < ART_FRAMES[1]:
                (wp, wr), r_part = planted["art_right"], rb @ hinge[i]
            elif i >= TOUCH_STATIC[0]:
                (wp, wr), r_part = planted[f"grasp_{side}"], rb
            else:
                continue
            rot[i] = Rotation.from_matrix(r_part @ wr).as_rotvec()
            trans[i] = pb[i] + r_part @ wp - j0
        hands[side] = {
            "rot": rot.astype(np.float32),
            "pose": np.tile(pose_abs - model.hands_mean, (n, 1)).astype(np.float32),
            "trans": trans.astype(np.float32),
            "shape": np.zeros(10, np.float32),
            "fitting_err": np.zeros(n),
        }
    obj = np.concatenate([angle[:, None], np.tile(Rotation.from_matrix(rb).as_rotvec(), (n, 1)), pb * 1000], 1)
    if object_shape is not None:
        obj = np.zeros(object_shape)
    d = root / "raw_seqs" / subject
    d.mkdir(parents=True, exist_ok=True)
    mano_path, obj_path = d / f"{seq}.mano.npy", d / f"{seq}.object.npy"
    np.save(mano_path, np.array(hands, dtype=object), allow_pickle=True)
    np.save(obj_path, obj.astype(np.float32))
    return mano_path, obj_path


def test_stick_hand_regressor_gives_the_planted_joints():
    v, reg, weights = stick_hand()
    J, tips = stick_joints()
    np.testing.assert_allclose(reg @ v, J, atol=1e-12)
    assert weights.shape == (778, 16) and np.all(weights.sum(1) == 1)
    np.testing.assert_allclose(v[[TIP_VERTICES[f] for f in FINGERS]], tips)
