"""The "open hand": a MANO-topology 51-DoF hand generated from published
anthropometry, so the project runs without the (licence-restricted) MANO data.

Layout follows ``src.assets.mano_convention``: right hand in MANO's canonical
frame (fingers -x, palm -y, flexion +z), left hand its x-reflection. Each MANO
joint is three axis-aligned revolute joints (x, y, z) linked by massless-ish
dummy links; the wrist is three prismatic plus three revolute joints on a
fixed root, so the policy drives the wrist in world coordinates.

Bone lengths: Buryanov & Kotiuk (2010), "Proportions of hand segments",
Int. J. Morphol. 28(3). Everything scales linearly with ``hand_length``
(wrist joint to middle fingertip); masses scale with its cube.

Every collision shape has a visual twin: a mesh of the same box or capsule, at the same
origin, in ``open_<side>/`` beside the URDF, coloured skin by its ``materials.mtl``. Mesh visuals
and not URDF primitives, because SAPIEN 3's URDF loader creates a render material for every
primitive visual (and for every ``<material>``), which fails on a machine without a rendering
device; a mesh's material is read only when a renderer loads it, so the CPU test suite still
loads the hand. Neighbouring phalanges are not
parent and child in the articulation (dummy links sit between them), so their
capsules touch under flexion; environments should disable hand
self-collision through collision groups.

Regenerate the committed files with ``python -m src.assets.hand``.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from src.assets.finger_limits import finger_limits_rad
from src.assets.hand_geometry import (  # noqa: F401  (re-exported API)
    GEOMETRY_SCHEMA, GEOMETRY_VERSION, HandGeometry, load_hand_geometry, save_hand_geometry)

# Names and orders are shared with the MANO importer, so they live there.
from src.assets.mano_convention import (  # noqa: F401  (re-exported API)
    FINGERS,
    NUM_DOF,
    SIDES,
    TIP_KEYPOINT_INDICES,
    canonical_to_sapien_index,
    check_side,
    contact_link_names,
    joint_names,
    keypoint_names,
    sapien_joint_names,
    sapien_to_canonical_index,
    wrist_joint_names,
)


DEFAULT_HAND_LENGTH = 0.19
HAND_LENGTH_RANGE = (0.12, 0.26)  # m; roughly a small child's to a very large adult hand
_AXES = "xyz"
_UNIT = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}

# --- anthropometry of the right hand at hand_length = 0.19 m ---------------
# Per finger: joint1 position relative to the wrist joint (mm); segment lengths
# (mm) joint1->joint2, joint2->joint3, joint3->end of bone, soft tip beyond it
# (the thumb's first segment is the CMC->MCP stretch inside the palm); capsule
# radii (m) of the three phalanges.
_ANTHRO = {
    "index": ((-88.0, -3.0, 25.0), (39.78, 22.38, 15.82, 3.84), (0.009, 0.0075, 0.0075)),
    "middle": ((-95.0, 0.0, 4.0), (44.63, 26.33, 17.40, 3.95), (0.009, 0.0075, 0.0075)),
    "pinky": ((-75.0, -6.0, -35.0), (32.57, 18.11, 15.96, 3.73), (0.009, 0.0075, 0.0065)),
    "ring": ((-88.0, -3.0, -16.0), (41.37, 25.65, 17.30, 3.95), (0.009, 0.0075, 0.0075)),
    "thumb": ((-27.0, -15.0, 26.0), (30.0, 31.57, 21.67, 5.67), (0.01, 0.01, 0.01)),
}
_THUMB_DIR = (-0.78, -0.27, 0.57)  # the other fingers run along -x
_MIN_CYLINDER = 0.002
_PALM_BOX_M = (0.0878, 0.027, 0.07)
_HEEL_RADIUS_M = 0.015
_HEEL_CYLINDER_M = 0.03
_HEEL_CENTER_MM = (-20.0, -4.0, 2.0)  # near the wrist, a little toward the palm side
_PALM_MASS = 0.262
_PHALANGES_MASS = 0.0875
_DUMMY_MASS = 1e-4
_DUMMY_INERTIA = 1e-8

_WRIST_TRANSLATION_LIMIT = 1.0
_WRIST_ROTATION_LIMIT = 3.14
_EFFORT = {"prismatic": 100.0, "revolute": 1000.0}
_VELOCITY = 100.0

# Right-hand finger limits (rad) per joint k = 1..3, as ((x), (y), (z)): anatomical ranges of
# motion with their sources in src.assets.finger_limits (the one table both hands use).
_FINGER_LIMITS = finger_limits_rad()


# --- validation ---------------------------------------------------------------
def check_hand_length(hand_length) -> float:
    lo, hi = HAND_LENGTH_RANGE
    try:
        value = float(hand_length)
    except (TypeError, ValueError):
        raise ValueError(f"hand_length must be a number in metres, got {hand_length!r}") from None
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ValueError(
            f"hand_length must be in [{lo}, {hi}] m (wrist to middle fingertip), "
            f"got {hand_length!r}"
        )
    return value


# --- geometry -------------------------------------------------------------------
@dataclass
class _Capsule:
    center: np.ndarray
    direction: np.ndarray
    radius: float
    cylinder: float

    @property
    def volume(self) -> float:
        return math.pi * self.radius**2 * self.cylinder + 4.0 / 3.0 * math.pi * self.radius**3


@dataclass
class _Link:
    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # 3x3 about com, link axes
    box: tuple[np.ndarray, np.ndarray] | None = None  # (center, size)
    capsules: tuple[_Capsule, ...] = ()


@dataclass
class _Joint:
    name: str
    kind: str  # "prismatic" | "revolute" | "fixed"
    parent: str
    child: str
    origin: np.ndarray
    axis: str | None = None
    limit: tuple[float, float] | None = None


def _mirror_limit(axis: str, lim: tuple[float, float], side: str) -> tuple[float, float]:
    if side == "right" or axis == "x":
        return lim
    return (-lim[1], -lim[0])


def _dummy(name: str) -> _Link:
    return _Link(name, _DUMMY_MASS, np.zeros(3), np.eye(3) * _DUMMY_INERTIA)


def _box_inertia(mass: float, size: np.ndarray) -> np.ndarray:
    x, y, z = size
    return np.diag([y * y + z * z, x * x + z * z, x * x + y * y]) * (mass / 12.0)


def _capsule_inertia(mass: float, cap: _Capsule) -> np.ndarray:
    # Cylinder of the capsule's full length: simple, slightly overestimates I_perp.
    h = cap.cylinder + 2.0 * cap.radius
    i_axis = 0.5 * mass * cap.radius**2
    i_perp = mass * (3.0 * cap.radius**2 + h * h) / 12.0
    d = cap.direction
    return i_perp * (np.eye(3) - np.outer(d, d)) + i_axis * np.outer(d, d)


def _build(side: str, hand_length: float) -> tuple[list[_Link], list[_Joint]]:
    """Links and joints in URDF depth-first order (see sapien_joint_names for SAPIEN's)."""
    check_side(side)
    s = check_hand_length(hand_length) / DEFAULT_HAND_LENGTH
    mirror = np.array([-1.0, 1.0, 1.0]) if side == "left" else np.ones(3)
    links: list[_Link] = [_dummy(f"{side}_root")]
    joints: list[_Joint] = []

    parent = f"{side}_root"
    for name in wrist_joint_names(side):
        kind = "prismatic" if name[-2] == "t" else "revolute"
        child = f"{name}_link" if not name.endswith("_rz") else f"{side}_palm"
        bound = _WRIST_TRANSLATION_LIMIT if kind == "prismatic" else _WRIST_ROTATION_LIMIT
        joints.append(_Joint(name, kind, parent, child, np.zeros(3), name[-1], (-bound, bound)))
        if child != f"{side}_palm":
            links.append(_dummy(child))
        parent = child

    # Phalanx capsules first: their masses share one budget by volume.
    segments: dict[str, list[tuple[np.ndarray, float, _Capsule]]] = {}
    for f in FINGERS:
        d = np.array(_THUMB_DIR if f == "thumb" else (-1.0, 0.0, 0.0))
        d = d / np.linalg.norm(d) * mirror
        _, (b1, b2, b3, tip), radii = _ANTHRO[f]
        seg_lengths = [b1 * s / 1000, b2 * s / 1000, (b3 + tip) * s / 1000]
        segments[f] = []
        for length, r in zip(seg_lengths, radii):
            r *= s
            cap = _Capsule(d * length / 2, d, r, max(length - 2 * r, _MIN_CYLINDER * s))
            segments[f].append((d, length, cap))
    total_volume = sum(c.volume for segs in segments.values() for _, _, c in segs)
    phalanx_mass = _PHALANGES_MASS * s**3 / total_volume

    palm_size = np.array(_PALM_BOX_M) * s
    palm_center = np.array(_ANTHRO["middle"][0]) * s / 1000 / 2 * mirror
    palm_mass = _PALM_MASS * s**3
    heel_center = np.array(_HEEL_CENTER_MM) * s / 1000 * mirror
    heel = _Capsule(heel_center, np.array([0.0, 0.0, 1.0]), _HEEL_RADIUS_M * s, _HEEL_CYLINDER_M * s)
    palm_inertia = _box_inertia(palm_mass, palm_size)  # the heel is folded into the box's mass
    box = (palm_center, palm_size)
    links.append(_Link(f"{side}_palm", palm_mass, palm_center, palm_inertia, box, (heel,)))

    for f in FINGERS:
        parent = f"{side}_palm"
        origin = np.array(_ANTHRO[f][0]) * s / 1000 * mirror
        for k, (d, length, cap) in enumerate(segments[f], start=1):
            for axis, lim in zip(_AXES, _FINGER_LIMITS[f][k - 1]):
                name = f"{side}_{f}{k}_{axis}"
                child = f"{name}_link" if axis != "z" else f"{side}_{f}{k}"
                lim = _mirror_limit(axis, lim, side)
                joints.append(_Joint(name, "revolute", parent, child, origin, axis, lim))
                if axis != "z":
                    links.append(_dummy(child))
                parent, origin = child, np.zeros(3)
            mass = phalanx_mass * cap.volume
            inertia = _capsule_inertia(mass, cap)
            links.append(_Link(parent, mass, cap.center, inertia, capsules=(cap,)))
            origin = d * length
        tip = f"{side}_{f}_tip"
        joints.append(_Joint(f"{tip}_joint", "fixed", parent, tip, origin))
        links.append(_dummy(tip))
    return links, joints


def open_hand_geometry(side: str, hand_length: float = DEFAULT_HAND_LENGTH) -> HandGeometry:
    check_side(side)
    hand_length = check_hand_length(hand_length)
    links, joints = _build(side, hand_length)
    by_name = {j.name: j for j in joints}
    names = joint_names(side)
    lower = np.array([by_name[n].limit[0] for n in names])
    upper = np.array([by_name[n].limit[1] for n in names])
    offsets = np.array([by_name[f"{side}_{f}{k}_x"].origin for f in FINGERS for k in (1, 2, 3)])
    tips = np.array([by_name[f"{side}_{f}_tip_joint"].origin for f in FINGERS])
    for a in (lower, upper, offsets, tips):
        a.setflags(write=False)
    masses = {link.name: float(link.mass) for link in links}
    return HandGeometry(side, hand_length, lower, upper, offsets, tips, masses)


# --- URDF text ----------------------------------------------------------------
def _num(v: float) -> str:
    # 9 significant digits: far below simulation tolerances, yet stable across
    # platforms so the committed files regenerate byte-for-byte.
    v = float(v)
    if abs(v) < 1e-15:
        return "0"
    return format(v, ".9g")


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _capsule_rpy(d: np.ndarray) -> tuple[float, float, float]:
    # URDF capsules lie along their local z; R = Rz(yaw) Ry(pitch) maps z onto d.
    # A capsule is symmetric, so the sign of d is free: pick d_x >= 0 to keep the
    # axis-aligned fingers at the familiar (0, pi/2, 0).
    if d[0] < 0 or (d[0] == 0 and d[1] < 0):
        d = -d
    return 0.0, math.acos(max(-1.0, min(1.0, d[2]))), math.atan2(d[1], d[0])


def _shapes(link: _Link) -> list[tuple[str, str, np.ndarray, tuple, str]]:
    """(shape name, URDF geometry, origin xyz, origin rpy, kind) of each collision shape."""
    out, k = [], 0
    if link.box is not None:
        center, size = link.box
        out.append((f"{link.name}_box", f'<box size="{_vec(size)}"/>', center, (0.0, 0.0, 0.0), "box"))
        k += 1
    for cap in link.capsules:
        geometry = f'<capsule radius="{_num(cap.radius)}" length="{_num(cap.cylinder)}"/>'
        out.append((f"{link.name}_capsule{k}", geometry, cap.center, _capsule_rpy(cap.direction), "capsule"))
        k += 1
    return out


def _link_xml(link: _Link, mesh_dir: str | None = None) -> list[str]:
    inertia = link.inertia
    out = [
        f'  <link name="{link.name}">',
        "    <inertial>",
        f'      <origin xyz="{_vec(link.com)}" rpy="0 0 0"/>',
        f'      <mass value="{_num(link.mass)}"/>',
        f'      <inertia ixx="{_num(inertia[0, 0])}" ixy="{_num(inertia[0, 1])}" '
        f'ixz="{_num(inertia[0, 2])}" iyy="{_num(inertia[1, 1])}" '
        f'iyz="{_num(inertia[1, 2])}" izz="{_num(inertia[2, 2])}"/>',
        "    </inertial>",
    ]
    shapes = _shapes(link)
    if mesh_dir is not None:
        for name, _, xyz, rpy, _ in shapes:
            out += _shape_element("visual", name, xyz, rpy, f'<mesh filename="{mesh_dir}/{name}.obj"/>')
    for name, geometry, xyz, rpy, _ in shapes:
        out += _shape_element("collision", name, xyz, rpy, geometry)
    out.append("  </link>")
    return out


def _shape_element(tag: str, name: str, xyz, rpy, geometry: str) -> list[str]:
    return [f'    <{tag} name="{name}">', f'      <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>',
            f"      <geometry>{geometry}</geometry>", f"    </{tag}>"]


def _shape_mesh(link: _Link, kind: str, index: int):
    """The visual twin of a collision shape, in the shape's own frame (capsules along z)."""
    import trimesh

    if kind == "box":
        return trimesh.creation.box(extents=link.box[1])
    cap = link.capsules[index - (link.box is not None)]
    return trimesh.creation.capsule(height=cap.cylinder, radius=cap.radius, count=[12, 6])


def open_hand_visual_meshes(side: str, hand_length: float = DEFAULT_HAND_LENGTH) -> dict:
    """{file name in ``open_<side>/``: (trimesh, smooth normals)} for every collision shape."""
    links, _ = _build(side, check_hand_length(hand_length))
    out = {}
    for link in links:
        for k, (name, _, _, _, kind) in enumerate(_shapes(link)):
            out[f"{name}.obj"] = (_shape_mesh(link, kind, k), kind == "capsule")
    return out


def _joint_xml(joint: _Joint) -> list[str]:
    out = [
        f'  <joint name="{joint.name}" type="{joint.kind}">',
        f'    <parent link="{joint.parent}"/>',
        f'    <child link="{joint.child}"/>',
        f'    <origin xyz="{_vec(joint.origin)}" rpy="0 0 0"/>',
    ]
    if joint.kind != "fixed":
        lo, hi = joint.limit
        out += [
            f'    <axis xyz="{_vec(_UNIT[joint.axis])}"/>',
            f'    <limit lower="{_num(lo)}" upper="{_num(hi)}" '
            f'effort="{_num(_EFFORT[joint.kind])}" velocity="{_num(_VELOCITY)}"/>',
        ]
    out.append("  </joint>")
    return out


def build_open_hand_urdf(side: str, hand_length: float = DEFAULT_HAND_LENGTH) -> str:
    check_side(side)
    hand_length = check_hand_length(hand_length)
    links, joints = _build(side, hand_length)
    child_joint = {j.child: j for j in joints}
    lines = [
        '<?xml version="1.0"?>',
        "<!-- Generated by src/assets/hand.py (python -m src.assets.hand); do not edit. -->",
        f"<!-- open hand, {side}, hand_length={_num(hand_length)} m, {NUM_DOF} DoF -->",
        f'<robot name="open_{side}">',
    ]
    # Each joint right before its child link keeps the file in depth-first order.
    for link in links:
        if link.name in child_joint:
            lines += _joint_xml(child_joint[link.name])
        lines += _link_xml(link, visual_dir(side))
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def visual_dir(side: str) -> str:
    """The visual meshes' folder, relative to the URDF."""
    return f"open_{check_side(side)}"


def write_open_hands(
    out_dir="assets/hands", hand_length: float = DEFAULT_HAND_LENGTH
) -> list[Path]:
    """``open_<side>.urdf`` and its visual meshes ``open_<side>/``; returns the URDFs, then the folders."""
    from src.assets.objects import write_mtl, write_obj

    texts = {side: build_open_hand_urdf(side, hand_length) for side in SIDES}  # validate first
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"open_{side}.urdf" for side in SIDES]
    folders = [out / visual_dir(side) for side in SIDES]
    for side, path, folder in zip(SIDES, paths, folders):
        folder.mkdir(exist_ok=True)
        meshes = open_hand_visual_meshes(side, hand_length)
        for stale in folder.glob("*.obj"):
            if stale.name not in meshes:
                stale.unlink()
        for name, (mesh, smooth) in meshes.items():
            write_obj(folder / name, mesh, flat_normals=not smooth, material="skin", smooth_normals=smooth)
        write_mtl(folder, ("skin",))
        path.write_text(texts[side])
    return paths + folders


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m src.assets.hand", description="Regenerate the open-hand URDFs."
    )
    parser.add_argument("--hand-length", type=float, default=DEFAULT_HAND_LENGTH,
                        help="wrist joint to middle fingertip, metres (default 0.19)")
    parser.add_argument("--out", default="assets/hands", help="output directory")
    args = parser.parse_args(argv)
    try:
        paths = write_open_hands(args.out, args.hand_length)
    except ValueError as e:
        parser.error(str(e))
    for p in paths:
        print(p)


if __name__ == "__main__":
    main()
