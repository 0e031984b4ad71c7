"""Approach poses for grasp candidates, from an object's geometry (its meta.json boxes).

Everything is in the world frame with the object at its rest pose (front = +x, up = +z for lids
and doors alike). A pose is given by where the fingers point (``f``) and where the palm faces
(``n``); for the right hand x_h = −f, y_h = −n, z_h = f × n (MANO: fingers −x, palm −y), and the
left hand is the mirror image: approaches are made for the right hand and reflected through the
base's middle plane y = c (``mirror``), so a two-hand grasp is symmetric.

Families (right hand):

* ``cradle``: palm up under the base, entering through the front or the right-hand side face,
  fingers flexed up against the bottom. The hands pass through the table (as in the
  environment), which is how one hand can lift objects far wider than its span: the object
  rests on the fingertips and the thumb's base.
* ``cup``: a small upright base (a bottle) stands in the palm and the fingers curl up around its
  far side: a cradle is too narrow a support for something that tall.
* ``press`` (two hands): palms on the two side faces, fingers pointing down and hooking under
  the bottom edge or lying flat on the faces, wrists pressed inward. Two hands also cradle an
  object side by side. With a light press it is also how a hand holds the
  base while the other opens the part (``src.references.articulation_check``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien
from scipy.spatial.transform import Rotation

from src.assets.mano_convention import MIRROR_SIGNS
from src.assets.registry import ObjectAsset

# Finger flexion targets (rad) of MCP, PIP, DIP for a closed hand.
CLOSE_FLEXION = (1.3, 1.5, 1.0)

# Thumb poses, {joint axis + number: angle} (right hand): swung back behind the palm plane, out of
# the object's way, or opposing the fingers.
THUMB = {
    "back": {"x1": -0.6, "z1": -0.8},
    "oppose": {"x1": 1.0, "z1": 0.5, "z2": 0.6, "z3": 0.6},
}
PALM_SIDE_CLEARANCE = 0.021  # m: the palm's heel reaches 19 mm out of the palm side
# A cradle's wrist is this far below the bottom face: the thumb's base (2.5 cm out of the palm
# side) passes 1 mm under it.
CRADLE_DROP = 0.026
CRADLE_FLEXION = (0.6, 0.2, 0.0)
PALM_CENTRE = 0.0475  # m from the wrist along the fingers
FRONT_DEPTHS = (0.0, 0.02, 0.05, 0.08)  # m, wrist past the face; the fingertips reach 19 cm further
SIDE_DEPTHS = (0.0, 0.02, 0.05)
LATERALS = (-0.015, 0.0, 0.015)  # m, fingers' middle from the face's middle
WIDE = 0.15  # m: objects at least this long horizontally also get two-hand grasps
PRESS_DEPTH = 0.03  # m: how far the wrist targets of a two-hand press go into the base
FLAT_PRESS_DEPTH = 0.05  # m: a flat press carries by friction alone, so it presses harder (20 N)
FLAT_FLEXION = (0.3, 0.2, 0.1)
PAIR_MIN_OFFSET = 0.05  # m: two hands side by side keep their fingers' middles this far from the centre
NARROW = 0.09  # m: a base this small (x and y) stands in one palm (``cup``)


@dataclass
class Approach:
    name: str
    side: str
    wrist_pos_w: np.ndarray  # (3,)
    wrist_rot_w: np.ndarray  # (3, 3), columns = hand axes in the world
    open_q: np.ndarray  # (45,) finger angles while approaching
    close_q: np.ndarray  # (45,) finger targets of the closed hand
    squeeze_w: np.ndarray  # (3,) wrist target offset (world) while closing and holding

    @property
    def root_pose(self) -> sapien.Pose:
        x, y, z, w = Rotation.from_matrix(self.wrist_rot_w).as_quat()
        return sapien.Pose(p=self.wrist_pos_w.astype(np.float32), q=[w, x, y, z])


def world_box(asset: ObjectAsset, key: str) -> tuple[np.ndarray, np.ndarray]:
    """The meta.json box ``key`` (canonical frame) as a world AABB at the rest pose: lo, hi (3,)."""
    lo, hi = np.asarray(asset.meta[key], dtype=np.float64).reshape(2, 3)
    w, x, y, z = asset.rest_quat_wxyz
    rot = Rotation.from_quat([x, y, z, w]).as_matrix()
    corners = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1]) for c in (lo[2], hi[2])])
    world = corners @ rot.T + np.array([0.0, 0.0, asset.rest_z])
    return world.min(0), world.max(0)


def hand_pose(thumb: str, flexion=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(45,) right-hand finger angles: the four fingers flexed by ``flexion``, the thumb in ``THUMB[thumb]``."""
    q = np.zeros((5, 3, 3))
    q[:4, :, 2] = flexion
    for key, value in THUMB[thumb].items():
        q[4, int(key[1]) - 1, "xyz".index(key[0])] = value
    return q.reshape(45)


def mirror_fingers(q45: np.ndarray) -> np.ndarray:
    return (np.asarray(q45).reshape(15, 3) * MIRROR_SIGNS).reshape(45)


def hand_rotation(f: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Right hand: fingers along ``f``, palm facing ``n`` (both unit, orthogonal) -> (3, 3)."""
    f, n = np.asarray(f, float), np.asarray(n, float)
    return np.stack([-f, -n, np.cross(f, n)], axis=1)


def _approach(
    name, pos, rot, thumb_open="back", thumb_close="oppose", squeeze=(0.0, 0.0, 0.0), flexion=CLOSE_FLEXION
) -> Approach:
    return Approach(
        name,
        "right",
        np.asarray(pos, float),
        rot,
        hand_pose(thumb_open),
        hand_pose(thumb_close, flexion),
        np.asarray(squeeze, float),
    )


def cradle(asset: ObjectAsset, face: str, lateral: float, depth: float, tag: str, cup: bool = False) -> Approach:
    """Palm up under the base, the wrist ``depth`` past ``face`` ("front": +x, "side": −y).

    The wrist is low enough that the thumb's base (2.5 cm out of the palm side) passes 1 mm under
    the bottom face; the fingers flex up until their pads touch it, and the object rests on the
    fingertips and the thumb's base: two supports either side of its centre of mass.
    """
    lo, hi = world_box(asset, "bottom_aabb")
    centre = (lo + hi) / 2
    f = np.array([-1.0, 0.0, 0.0]) if face == "front" else np.array([0.0, 1.0, 0.0])
    rot = hand_rotation(f, np.array([0.0, 0.0, 1.0]))
    pos = centre.copy()
    pos[2] = lo[2] - CRADLE_DROP
    along = 0 if face == "front" else 1
    entry = hi[0] if face == "front" else lo[1]
    pos[along] = entry + f[along] * depth
    # The fingers' middle (between index and pinky) is 5.5 mm to the pinky side of the wrist.
    pos += rot[:, 2] * (lateral + 0.0055)
    if cup:  # a small base stands in the palm, the fingers curl up around its far side
        return _approach(f"cup_{face}_{tag}", pos, rot, "back", "back", flexion=CLOSE_FLEXION)
    return _approach(f"cradle_{face}_{tag}", pos, rot, "back", "back", flexion=CRADLE_FLEXION)


def press(asset: ObjectAsset, along: float, tag: str, flat: bool = False) -> Approach:
    """Right hand of a two-hand press: palm on the −y face, fingers down, thumb toward the front.

    ``flat``: the fingers only flex a little, so palm and fingers lie on the face and the grip is
    friction over a large area (tall objects); otherwise they hook under the bottom edge.
    """
    lo, hi = world_box(asset, "bottom_aabb")
    f, n = np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
    rot = hand_rotation(f, n)
    centre = (lo + hi) / 2
    if flat:
        palm = np.array([centre[0] + along - 0.02, lo[1] - PALM_SIDE_CLEARANCE, hi[2] - PALM_CENTRE - 0.03])
        return _approach(
            f"press_flat_{tag}",
            palm - f * PALM_CENTRE,
            rot,
            "back",
            "back",
            squeeze=(0.0, FLAT_PRESS_DEPTH, 0.0),
            flexion=FLAT_FLEXION,
        )
    palm = np.array([centre[0] + along - 0.02, lo[1] - PALM_SIDE_CLEARANCE, max(centre[2], lo[2] + 0.04)])
    return _approach(f"press_{tag}", palm - f * PALM_CENTRE, rot, squeeze=(0.0, PRESS_DEPTH, 0.0))


def mirror(a: Approach, y_centre: float) -> Approach:
    """The left-hand mirror image of a right-hand approach through the plane y = ``y_centre``."""
    m = np.diag([1.0, -1.0, 1.0])
    pos = a.wrist_pos_w * np.array([1.0, -1.0, 1.0]) + np.array([0.0, 2.0 * y_centre, 0.0])
    rot = m @ a.wrist_rot_w @ np.diag([-1.0, 1.0, 1.0])
    return Approach(
        a.name,
        "left",
        pos,
        rot,
        mirror_fingers(a.open_q),
        mirror_fingers(a.close_q),
        a.squeeze_w * np.array([1.0, -1.0, 1.0]),
    )


def base_size(asset: ObjectAsset) -> np.ndarray:
    lo, hi = world_box(asset, "bottom_aabb")
    return hi - lo


def one_hand_approaches(asset: ObjectAsset) -> list[Approach]:
    """Right-hand candidates, in a fixed order: cradles from the front at three depths and three
    places across, and from the side at two depths."""
    out = [
        cradle(asset, "front", lateral, depth, f"d{round(depth * 100)}l{i}")
        for depth in FRONT_DEPTHS
        for i, lateral in enumerate(LATERALS)
    ]
    out += [cradle(asset, "side", 0.0, depth, f"d{round(depth * 100)}") for depth in SIDE_DEPTHS]
    size = base_size(asset)
    if max(size[0], size[1]) <= NARROW:
        # Palm centre under the base's centre: the fingers' bases are then past its far side.
        out += [
            cradle(asset, "front", lateral, size[0] / 2 - PALM_CENTRE + shift, f"s{j}l{i}", cup=True)
            for j, shift in enumerate((-0.01, 0.0, 0.01))
            for i, lateral in enumerate(LATERALS)
        ]
    return out


def two_hand_approaches(asset: ObjectAsset) -> list[tuple[Approach, Approach]]:
    """(right, left) candidates for objects at least ``WIDE`` long; empty for smaller ones."""
    size = base_size(asset)
    if max(size[0], size[1]) < WIDE:
        return []
    lo, hi = world_box(asset, "bottom_aabb")
    c = (lo[1] + hi[1]) / 2
    rights = [press(asset, along, f"a{i}") for i, along in enumerate((-0.04, -0.02, 0.0, 0.02, 0.04))]
    rights += [press(asset, along, f"a{i}", flat=True) for i, along in enumerate((-0.015, 0.0, 0.015, 0.03, 0.045))]
    # Two cradles side by side from the front: the object rests on both hands.
    rights += [
        cradle(asset, "front", -max(fraction * size[1], PAIR_MIN_OFFSET), 0.02, f"pair{i}")
        for i, fraction in enumerate((0.15, 0.25))
    ]
    return [(r, mirror(r, c)) for r in rights]
