"""Articulation references checked by the simulator, and cooperative ones made with it.

An articulation reference (the fingertip lift of ``src.references.synthesize``) is kept if a
scripted lift opens the part: with the base free on the table and the hand placed at the
reference, the wrist target moves ``OPEN_TRAVEL`` along the part's opening direction (its
canonical +y: up for a lid, outward for a door) and the part must open past ``MIN_OPENING``.

A cooperative reference (issue: the paper's cooperation) adds a second hand that holds the base
(``part="bottom"``): a palm pressed on the base's side face, fingers closed by PD as for grasps.
It is kept if, under the same scripted lift of the opening hand, the part opens past
``MIN_OPENING`` while the base stays put (moves less than ``MAX_BASE_MOTION``) and no hand
penetrates the object by more than a few millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sapien
import torch

from src.mdp.rotations import quat_to_matrix
from src.references.approaches import Approach, mirror, press, world_box
from src.references.grasp_synthesis import MAX_PENETRATION, close_hands, relative_pose, smoothstep, wrist_offset_targets
from src.references.schema import HandReference, Reference
from src.references.sim import HandObjectSim

OPEN_TRAVEL = 0.12  # m, the scripted wrist motion along the opening direction
OPEN_SECONDS = 1.0
HOLD_SECONDS = 0.3
MIN_OPENING = 0.3  # rad
MAX_BASE_MOTION = 0.02  # m, base displacement during a cooperative opening
HOLDER_SQUEEZE = 0.01  # m: a holding hand presses lightly (400 N/m × 1 cm = 4 N), it does not carry


@dataclass
class OpeningResult:
    kept: bool
    reason: str
    max_angle: float
    base_motion: float
    penetration: float
    holder: dict | None = None  # finger_q, wrist_pos_b, wrist_quat_b, contacts of the holding hand


def opener_approach(asset, side: str, hand: HandReference) -> Approach:
    """The articulation reference's hand as an approach that does not close (its fingers are set)."""
    rest = sapien.Pose(p=[0.0, 0.0, asset.rest_z], q=list(asset.rest_quat_wxyz))
    rot_p = quat_to_matrix(torch.tensor(hand.wrist_quat_p, dtype=torch.float64)).numpy()
    rest_rot = rest.to_transformation_matrix()[:3, :3]
    pos_w = rest_rot @ np.asarray(hand.wrist_pos_p, dtype=np.float64) + np.asarray(rest.p, dtype=np.float64)
    q = np.asarray(hand.finger_q, dtype=np.float64)
    return Approach("opener", side, pos_w, rest_rot @ rot_p, q.copy(), q.copy(), np.zeros(3))


def holder_approaches(asset, side: str) -> list[Approach]:
    """Palm-on-side-face holds of the base for ``side``, a light press, at three places along it."""
    lo, hi = world_box(asset, "bottom_aabb")
    out = []
    for i, along in enumerate((-0.03, 0.0, 0.03)):
        a = press(asset, along, f"a{i}")
        a.squeeze_w = a.squeeze_w / np.linalg.norm(a.squeeze_w) * HOLDER_SQUEEZE
        out.append(a if side == "right" else mirror(a, (lo[1] + hi[1]) / 2))
    return out


def opening_direction_w(asset) -> np.ndarray:
    """The part's opening direction (canonical +y) in the world at the rest pose."""
    rest = sapien.Pose(q=list(asset.rest_quat_wxyz)).to_transformation_matrix()[:3, :3]
    return rest @ np.array([0.0, 1.0, 0.0])


def scripted_opening(sim: HandObjectSim, openers: dict[str, Approach], holder: Approach | None = None) -> OpeningResult:
    """Place the hand(s), close the holder, then move the openers' wrists along the opening direction."""
    hands = dict(openers)
    if holder is not None:
        hands[holder.side] = holder
    for side in sim.hands:
        if side not in hands:
            sim.park_hand(side)
    sim.reset_object()
    deepest = close_hands(sim, hands)
    summary = sim.step(10)
    deepest = max(deepest, summary.penetration)
    base0 = sim.base_pose()
    record = None
    if holder is not None:
        h = sim.hands[holder.side]
        wrist_b = relative_pose(base0, h.palm_pose())
        quat = np.asarray(wrist_b.q, dtype=np.float64)
        record = dict(
            finger_q=h.recorded_fingers(),
            wrist_pos_b=np.asarray(wrist_b.p, dtype=np.float64),
            wrist_quat_b=quat if quat[0] >= 0 else -quat,
            contacts=summary.touching[holder.side].astype(np.float64),
        )
    lifting = [sim.hands[s] for s in openers]
    targets0 = [np.array([j.get_drive_target()[0] for j in hand.joints]) for hand in lifting]
    direction = opening_direction_w(sim.asset)
    steps = int(round(OPEN_SECONDS * sim.settings.control_freq))
    hold = int(round(HOLD_SECONDS * sim.settings.control_freq))
    max_angle = base_motion = 0.0
    for k in range(1, steps + hold + 1):
        for hand, t0 in zip(lifting, targets0):
            t = t0.copy()
            t[:6] += wrist_offset_targets(hand, direction * OPEN_TRAVEL * smoothstep(k / steps))
            hand.set_targets(t)
        deepest = max(deepest, sim.step(1).penetration)
        max_angle = max(max_angle, sim.angle())
        base_motion = max(base_motion, float(np.linalg.norm(np.asarray(sim.base_pose().p) - np.asarray(base0.p))))
    if deepest > MAX_PENETRATION:
        reason = f"penetration {deepest * 1000:.1f} mm > {MAX_PENETRATION * 1000:.0f} mm"
    elif max_angle < MIN_OPENING:
        reason = f"part opened only {max_angle:.2f} rad"
    elif holder is not None and base_motion > MAX_BASE_MOTION:
        reason = f"base moved {base_motion * 1000:.0f} mm"
    elif holder is not None and record["contacts"].sum() < 1:
        reason = "holding hand does not touch the base"
    else:
        reason = "kept"
    return OpeningResult(reason == "kept", reason, max_angle, base_motion, deepest, record)


def verified_articulations(sim: HandObjectSim, refs: list[Reference]) -> tuple[list[Reference], list[dict]]:
    """The articulation references whose scripted lift opens the part; rates per hand set."""
    kept, counts = [], {}
    for ref in refs:
        label = "both" if len(ref.active_sides) == 2 else ref.active_sides[0]
        openers = {s: opener_approach(sim.asset, s, ref.hands[s]) for s in ref.active_sides}
        result = scripted_opening(sim, openers)
        row = counts.setdefault(label, {"kind": "articulate", "hands": label, "tried": 0, "kept": 0})
        row["tried"] += 1
        if result.kept:
            row["kept"] += 1
            ref.provenance = {**ref.provenance, "verified": "scripted_lift", "max_angle": result.max_angle}
            kept.append(ref)
    return kept, list(counts.values())


def cooperative_references(sim: HandObjectSim, refs: list[Reference]) -> tuple[list[Reference], list[dict]]:
    """One hand opens (the middle one-hand fingertip lift of each side), the other holds the base."""
    kept, counts = [], {}
    asset = sim.asset
    middles = [r for r in refs if len(r.active_sides) == 1 and r.name.endswith("_z1")]
    for ref in middles:
        opener_side = ref.active_sides[0]
        holder_side = "left" if opener_side == "right" else "right"
        opener = opener_approach(asset, opener_side, ref.hands[opener_side])
        label = f"{opener_side}_opens"
        for holder in holder_approaches(asset, holder_side):
            result = scripted_opening(sim, {opener_side: opener}, holder)
            row = counts.setdefault(label, {"kind": "cooperative", "hands": label, "tried": 0, "kept": 0})
            row["tried"] += 1
            if not result.kept:
                continue
            row["kept"] += 1
            h = result.holder
            holding = HandReference(
                active=True,
                finger_q=h["finger_q"].tolist(),
                wrist_pos_p=h["wrist_pos_b"].tolist(),
                wrist_quat_p=h["wrist_quat_b"].tolist(),
                contacts=h["contacts"].tolist(),
                part="bottom",
            )
            kept.append(
                Reference(
                    object=asset.name,
                    kind="articulate",
                    part="top",
                    object_pos=list(ref.object_pos),
                    object_quat=list(ref.object_quat),
                    object_angle=0.0,
                    hands={opener_side: ref.hands[opener_side], holder_side: holding},
                    name=f"{asset.name}_articulate_coop_{opener_side}_opens_{holder.name}",
                    provenance={
                        "source": "simulated",
                        "method": "cooperative_hold",
                        "max_angle": result.max_angle,
                        "base_motion": result.base_motion,
                        "penetration": result.penetration,
                    },
                )
            )
    return kept, list(counts.values())
