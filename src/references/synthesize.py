"""References for the procedural objects, synthesised from their geometry and checked in simulation.

``python -m src.references.synthesize [--only NAME ...]`` regenerates
``assets/references/procedural/{train,test}/<object>.json``: grasps (``grasp_synthesis``),
articulations and cooperative articulations (``articulation_check``), each kept only if the
simulator (``sim``) confirms it, split per object, kind and hand set (``splits``). It prints the
acceptance rate of every kind of reference. The run is deterministic: the same files on a rerun.

Articulation: the "fingertip lift" a person uses on a lid with a lip — the hand in front of the
part's free edge, palm up, fingers slightly flexed with the distal pads just under the lip, so that
lifting the wrist (or curling the fingers) opens the part. In the canonical object frame the part
extends toward −x from the hinge and opens toward +y, so the same rule fits lids and doors.

Placement is solved with the hand's forward kinematics (``src.mdp.kinematics``): the distal pads of
the fingers that fit under the lip are put 1 mm below its underside. Target contacts are those
distal links. The part frame of the top link equals the base frame at angle 0, which is where the
reference is recorded.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from src.assets.hand import open_hand_geometry
from src.assets.registry import PROCEDURAL_OBJECTS, ObjectAsset, object_asset
from src.mdp.kinematics import HandKinematics
from src.mdp.rotations import matrix_to_quat
from src.references.schema import HandReference, Reference, load_references, save_references
from src.references.splits import procedural_stratum, split_references

FINGER_KEYS = ("index", "middle", "pinky", "ring", "thumb")
LIFT_FINGERS = ("index", "middle", "ring", "pinky")
DISTAL_RADIUS = 0.0075
# The reference pose presses the pads 0.5 mm into the lip's underside, so its target links touch.
PAD_PRESS = 0.0005
# The longest fingertip stops this short of the base's front face (m) ...
TIP_BASE_CLEARANCE = 0.003
# ... and a finger counts as under the lip if its tip is this far past the free edge.
TIP_MIN_UNDER = 0.004
# One-hand variants sit this far (at most) either side of the lip's middle.
LIP_OFFSET_MAX = 0.06
# Mild flexion (rad) of MCP, PIP, DIP about the flexion axis for the lifting fingers; thumb relaxed.
LIFT_FLEXION = (0.15, 0.2, 0.1)

# Canonical part frame -> hand frame, palm up, fingers pointing toward +x (toward the hinge).
# Right hand (fingers along -x_h, palm -y_h): x_h = -x_c, y_h = -y_c, z_h = z_c.
# Left hand mirrors x (fingers along +x_h): x_h = x_c, y_h = -y_c, z_h = -z_c.
WRIST_ROT_P = {
    "right": np.diag([-1.0, -1.0, 1.0]),
    "left": np.diag([1.0, -1.0, -1.0]),
}
CONTACT_INDEX = {f"{f}{k}": 1 + 3 * i + (k - 1) for i, f in enumerate(FINGER_KEYS) for k in (1, 2, 3)}


def lip_geometry(asset: ObjectAsset) -> dict:
    """Free edge of the part: x (most negative), outer y, underside y, z range — from meta.json."""
    edge = asset.meta.get("grasp_edge")
    (tx0, ty0, tz0), (tx1, ty1, tz1) = np.asarray(asset.meta["top_aabb"], dtype=float).reshape(2, 3)
    if edge is None:
        return {"x": tx0, "y_under": ty0, "z_range": (tz0, tz1)}
    thickness = float(edge.get("thickness", ty1 - ty0))
    return {"x": float(edge["x"]), "y_under": float(edge["y_outer"]) - thickness, "z_range": tuple(edge["z_range"])}


def finger_pose(side: str) -> np.ndarray:
    """(45,) target finger angles: lifting fingers mildly flexed, thumb straight."""
    q = np.zeros(45)
    sign = 1.0 if side == "right" else -1.0  # flexion is +z for the right hand, -z for its mirror
    for i, finger in enumerate(FINGER_KEYS):
        if finger in LIFT_FINGERS:
            for k, angle in enumerate(LIFT_FLEXION):
                q[9 * i + 3 * k + 2] = sign * angle
    return q


def articulation_hand(asset: ObjectAsset, side: str, z_centre: float, hand_length: float = 0.19) -> HandReference:
    geom = open_hand_geometry(side, hand_length)
    kin = HandKinematics(geom)
    finger_q = finger_pose(side)
    q = torch.zeros(1, 51)
    q[0, 6:] = torch.as_tensor(finger_q, dtype=torch.float32)
    kp_h = kin.keypoints_palm(q)[0].double().numpy()  # (21, 3) in the palm frame
    rot = WRIST_ROT_P[side]
    kp_p = kp_h @ rot.T  # palm frame -> part frame, wrist at the origin for now
    lip = lip_geometry(asset)
    zlo, zhi = lip["z_range"]
    base_front = float(np.asarray(asset.meta["bottom_aabb"], dtype=float).reshape(2, 3)[0, 0])
    tip_index = {"index": 4, "middle": 8, "pinky": 12, "ring": 16}
    hand_mid_z = float(np.mean([kp_p[tip_index[f], 2] for f in LIFT_FINGERS]))
    shift_z = z_centre - hand_mid_z
    # The longest finger reaches just short of the base front; shorter ones end nearer the edge.
    shift_x = base_front - TIP_BASE_CLEARANCE - max(kp_p[tip_index[f], 0] for f in LIFT_FINGERS)
    under = [
        f
        for f in LIFT_FINGERS
        if kp_p[tip_index[f], 0] + shift_x > lip["x"] + TIP_MIN_UNDER
        and zlo + 0.004 < kp_p[tip_index[f], 2] + shift_z < zhi - 0.004
    ]
    if not under:
        under = [min(LIFT_FINGERS, key=lambda f: abs(kp_p[tip_index[f], 2] + shift_z - (zlo + zhi) / 2))]
    # Highest point of each distal capsule: its end sphere (centre r behind the tip) or the joint end.
    tops = []
    for f in under:
        tip, joint3 = kp_p[tip_index[f]], kp_p[tip_index[f] - 1]
        direction = (tip - joint3) / np.linalg.norm(tip - joint3)
        tops.append(max(joint3[1] + DISTAL_RADIUS, tip[1] - DISTAL_RADIUS * direction[1] + DISTAL_RADIUS))
    wrist = np.array([shift_x, lip["y_under"] + PAD_PRESS - max(tops), shift_z])
    # Target contacts: the pads that touch in this pose (within 1 mm of the highest one).
    under = [f for f, top in zip(under, tops) if top >= max(tops) - 0.001]
    contacts = np.zeros(16)
    for f in under:
        contacts[CONTACT_INDEX[f"{f}3"]] = 1.0
    quat = matrix_to_quat(torch.as_tensor(rot, dtype=torch.float64))[None][0].tolist()
    return HandReference(
        active=True,
        finger_q=finger_q.tolist(),
        wrist_pos_p=wrist.tolist(),
        wrist_quat_p=quat,
        contacts=contacts.tolist(),
    )


def lip_positions(asset: ObjectAsset) -> list[float]:
    """Hand centres (z, canonical) along the lip for one-hand variants: middle and both sides of it."""
    lip = lip_geometry(asset)
    zlo, zhi = lip["z_range"]
    centre, width = (zlo + zhi) / 2, zhi - zlo
    offset = min(width / 4, LIP_OFFSET_MAX)
    return [centre - offset, centre, centre + offset]


def articulation_references(asset: ObjectAsset, hand_length: float = 0.19) -> list[Reference]:
    """Fingertip lifts: per side one at each of ``lip_positions``, and two-hand ones on wide parts."""
    lip = lip_geometry(asset)
    zlo, zhi = lip["z_range"]
    centre, width = (zlo + zhi) / 2, zhi - zlo
    base = dict(
        object=asset.name,
        kind="articulate",
        part="top",
        object_pos=[0.0, 0.0, asset.rest_z],
        object_quat=list(asset.rest_quat_wxyz),
        object_angle=0.0,
    )
    provenance = {"source": "synthesized", "method": "fingertip_lift"}
    refs = []
    for side in ("right", "left"):
        for i, z in enumerate(lip_positions(asset)):
            hand = articulation_hand(asset, side, z, hand_length)
            refs.append(
                Reference(
                    **base, hands={side: hand}, name=f"{asset.name}_articulate_{side}_z{i}", provenance=dict(provenance)
                )
            )
    if width >= 0.2:
        for i, fraction in enumerate((0.25, 0.2)):
            hands = {
                "right": articulation_hand(asset, "right", centre + width * fraction, hand_length),
                "left": articulation_hand(asset, "left", centre - width * fraction, hand_length),
            }
            refs.append(
                Reference(**base, hands=hands, name=f"{asset.name}_articulate_both_w{i}", provenance=dict(provenance))
            )
    return refs


def synthesize_object(asset: ObjectAsset, hand_length: float = 0.19) -> tuple[list[Reference], list[dict]]:
    """Every reference of one object, each kept only if the simulator confirms it; and the rates.

    Rates: one row per (kind, hands) with the numbers tried and kept. One scene per object, so an
    object's result depends on nothing else (``--only`` reproduces the full run's files).
    """
    # Imported here: the geometry-only functions above are used without SAPIEN (src.prepare).
    from src.references.articulation_check import cooperative_references, verified_articulations
    from src.references.grasp_synthesis import grasp_references
    from src.references.sim import HandObjectSim

    sim = HandObjectSim(asset, ("right", "left"))
    grasps, grasp_rates = grasp_references(sim)
    articulations, articulation_rates = verified_articulations(sim, articulation_references(asset, hand_length))
    cooperative, cooperative_rates = cooperative_references(sim, articulation_references(asset, hand_length))
    return grasps + articulations + cooperative, grasp_rates + articulation_rates + cooperative_rates


def write_splits(out_dir: Path, name: str, refs: list[Reference]) -> list[Path]:
    """``<out>/{train,test}/<name>.json``, split per object, kind and hand set (``src.references.splits``)."""
    train, test = split_references(refs, strata=procedural_stratum)
    paths = []
    for split, members in (("train", train), ("test", test)):
        if not members:
            raise RuntimeError(f"{name}: no {split} references were kept; the {split} file would be empty")
        paths.append(save_references(Path(out_dir) / split / f"{name}.json", members))
    old = Path(out_dir) / f"{name}.json"  # the flat layout before the train/test split
    old.unlink(missing_ok=True)
    return paths


def format_rates(name: str, rates: list[dict]) -> str:
    lines = []
    for row in rates:
        rate = row["kept"] / row["tried"] if row["tried"] else 0.0
        lines.append(
            f"[references] {name:16s} {row['kind']:12s} {row['hands']:12s} "
            f"kept {row['kept']:2d}/{row['tried']:2d} ({rate:4.0%})"
        )
    return "\n".join(lines)


def synthesize_all(out_dir: Path, objects=PROCEDURAL_OBJECTS, hand_length: float = 0.19) -> list[Path]:
    paths = []
    for name in objects:
        start = time.perf_counter()
        refs, rates = synthesize_object(object_asset(name), hand_length)
        written = write_splits(Path(out_dir), name, refs)
        paths += written
        print(format_rates(name, rates))
        counts = ", ".join(f"{p.parent.name} {len(load_references(p))}" for p in written)
        print(f"[references] {name}: {counts} references ({time.perf_counter() - start:.0f} s)")
    return paths


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out",
        default="assets/references/procedural",
        help="root folder; files go to <out>/train/<object>.json and <out>/test/<object>.json",
    )
    parser.add_argument("--only", action="append", choices=PROCEDURAL_OBJECTS, help="object name (repeatable)")
    args = parser.parse_args(argv)
    synthesize_all(Path(args.out), args.only or PROCEDURAL_OBJECTS)


if __name__ == "__main__":
    main()
