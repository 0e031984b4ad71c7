"""Rest poses of imported ARCTIC objects: how the object stands on the table.

Preferred source: the user's own sequences. Every ARCTIC sequence starts with the object standing
untouched on the table, so the base's orientation in the first frames says which face it stands
on (:func:`sequence_down_direction`). The face of the bottom hull whose outward normal is closest
to that observed "down" goes on the table, so the simulated object rests flat (motion capture
leaves it a degree or two off).

Without sequences: the largest flat face of the bottom hull (ties within 5 % of the largest area
go to the face farthest from the top part, so lids end up on top).

Either way the yaw then turns the top part's offset from the hinge toward +x, as the procedural
lids are placed, and the height puts the lowest point of either part (closed) on the table, z = 0.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

_FLAT_TIE = 0.05
REST_FRAMES = 10  # first frames of a sequence, 1/3 s at 30 fps: the object has not been touched yet
REST_MOTION_M = 0.005  # base travel within them beyond which the sequence does not start at rest
AGREE_DEG = 20.0  # sequences whose down directions lie this close stand on the same face
SNAP_DEG = 25.0  # farther than this from every hull face: keep the observed direction as is
MM = 0.001


class RestPoseInputError(ValueError):
    """An ARCTIC object sequence could not be read; the message names the file."""


def _hull_faces(bottom: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Outward normals (F, 3) and areas (F,) of the bottom hull's flat faces (coplanar triangles merged)."""
    hull = bottom.convex_hull
    normals, areas = list(hull.facets_normal), list(hull.facets_area)
    in_facet = np.zeros(len(hull.faces), bool)
    for facet in hull.facets:
        in_facet[facet] = True
    normals += list(hull.face_normals[~in_facet])
    areas += list(hull.area_faces[~in_facet])
    return np.asarray(normals), np.asarray(areas)


def _down_to_rotation(n: np.ndarray, top: trimesh.Trimesh) -> np.ndarray:
    """Canonical -> world rotation taking canonical direction ``n`` to -Z, then the +x yaw rule."""
    rot, _ = Rotation.align_vectors([[0.0, 0.0, -1.0]], [n])
    r = rot.as_matrix()
    # Yaw: the top part's offset from the hinge line (canonical z), horizontal, toward +x.
    hinge = r @ np.array([0.0, 0.0, 1.0])
    off = r @ top.centroid
    off = off - (off @ hinge) * hinge
    off[2] = 0.0
    if np.linalg.norm(off) > 1e-6:
        yaw = -math.atan2(off[1], off[0])
        r = Rotation.from_euler("z", yaw).as_matrix() @ r
    return np.round(r, 12) + 0.0


def rest_rotation(bottom: trimesh.Trimesh, top: trimesh.Trimesh, down_canonical=None) -> np.ndarray:
    """Canonical -> world rotation at rest: on the hull face nearest ``down_canonical`` if given, else the largest."""
    normals, areas = _hull_faces(bottom)
    if down_canonical is not None:
        d = np.asarray(down_canonical, dtype=np.float64)
        d = d / np.linalg.norm(d)
        best = int(np.argmax(normals @ d))
        close = normals[best] @ d >= math.cos(math.radians(SNAP_DEG))
        return _down_to_rotation(normals[best] if close else d, top)
    away = top.centroid - bottom.centroid
    cand = np.flatnonzero(areas >= (1 - _FLAT_TIE) * areas.max())
    return _down_to_rotation(normals[cand[np.argmin(normals[cand] @ away)]], top)


def rest_pose(bottom: trimesh.Trimesh, top: trimesh.Trimesh, quat_wxyz=None,
              down_canonical=None) -> tuple[list[float], float, np.ndarray]:
    """(q wxyz, z, R) at rest; ``quat_wxyz`` overrides the rotation (the height is still computed)."""
    if quat_wxyz is not None:
        w, x, y, z = (float(v) for v in quat_wxyz)
        r = Rotation.from_quat([x, y, z, w]).as_matrix()
    else:
        r = rest_rotation(bottom, top, down_canonical)
    x, y, z, w = Rotation.from_matrix(r).as_quat()
    q = [float(v) for v in (w, x, y, z)]
    if q[0] < 0:
        q = [-v for v in q]
    zmin = min(float((m.vertices @ r.T)[:, 2].min()) for m in (bottom, top))
    return [round(v, 9) + 0.0 for v in q], round(-zmin, 9) + 0.0, r


def object_sequence_files(seqs_dir, name: str) -> list[Path]:
    """``<seqs_dir>/<subject>/<name>_*.object.npy``, sorted."""
    return sorted(Path(seqs_dir).expanduser().glob(f"*/{name}_*.object.npy"))


def _first_frames(path: Path) -> np.ndarray:
    try:
        a = np.asarray(np.load(path, allow_pickle=False), dtype=np.float64)
    except Exception as e:
        raise RestPoseInputError(f"{path}: cannot be read as a .npy array ({e}); expected ARCTIC's "
                                 "<seq>.object.npy, float (T, 7): angle, axis-angle (3), translation in mm (3)") from None
    if a.ndim != 2 or a.shape[1] != 7 or len(a) == 0 or not np.all(np.isfinite(a[:REST_FRAMES])):
        raise RestPoseInputError(f"{path}: expected a finite float array of shape (T, 7) (angle, axis-angle, "
                                 f"translation in mm), got shape {a.shape}")
    return a[:REST_FRAMES]


def sequence_down_direction(files) -> tuple[np.ndarray | None, int, int]:
    """The canonical direction that points at the table in the sequences' first frames.

    Returns (unit vector or None, sequences that agree with it, sequences starting at rest). A
    sequence counts when its base stays within ``REST_MOTION_M`` over its first ``REST_FRAMES``
    frames; the answer is the mean direction of the largest group agreeing within ``AGREE_DEG``.
    """
    downs = []
    for path in files:
        o = _first_frames(Path(path))
        pos = o[:, 4:7] * MM
        if np.linalg.norm(pos - pos[0], axis=1).max() > REST_MOTION_M:
            continue
        r = Rotation.from_rotvec(o[:, 1:4]).as_matrix()  # canonical -> world, world z up
        d = np.einsum("tji,j->ti", r, [0.0, 0.0, -1.0]).mean(axis=0)
        downs.append(d / np.linalg.norm(d))
    if not downs:
        return None, 0, 0
    downs = np.asarray(downs)
    agree = downs @ downs.T >= math.cos(math.radians(AGREE_DEG))
    group = agree[int(np.argmax(agree.sum(axis=1)))]
    mean = downs[group].mean(axis=0)
    return mean / np.linalg.norm(mean), int(group.sum()), len(downs)
