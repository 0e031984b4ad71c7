"""Grasp references made and checked by the simulator (``src.references.sim``).

A candidate is an approach pose from the object's geometry (``src.references.approaches``) for one
hand or both. A trial, for one candidate, in the object's own scene with a free base:

1. place the hand(s) at the approach pose, fingers open, and let the object settle;
2. close the fingers by PD: every finger's target moves toward the closed pose and stops, a
   squeeze (``SQUEEZE_RAD``) past the touch, when its middle or distal link touches the object;
   the wrist target moves by the approach's squeeze offset (two-hand grasps press the base);
3. lift the wrist targets 0.2 m (world up) and hold them for 1 s;
4. record the grasp as it carries the object: finger angles, wrist pose in the base frame, the
   links touching either part.

The grasp is kept only if the base rose with the hand, moved little relative to the palm, no
hand penetrated the object (or the other hand) by more than a few millimetres at any control
step, and at least two links carry it. The recorded finger angles are where the fingers are,
not their PD targets: the squeeze is not part of a reference (in the environment the policy's
residuals supply the force).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sapien

from src.references.approaches import Approach, mirror, one_hand_approaches, two_hand_approaches, world_box
from src.references.schema import HandReference, Reference
from src.references.sim import HandObjectSim

CLOSE_SECONDS = 0.5  # the finger targets travel from open to closed in this time
# When a finger first touches, its target stops there plus this much (rad) on its most-travelled
# joint, the others in proportion: the PD offset that squeezes (50 N·m/rad × 0.1 rad = 5 N·m).
SQUEEZE_RAD = 0.1
SETTLE_SECONDS = 0.3
LIFT_HEIGHT = 0.2  # m
LIFT_SECONDS = 0.5
HOLD_SECONDS = 1.0
# Acceptance.
MAX_PENETRATION = 0.004  # m, deepest PhysX contact separation below zero, hand–object or hand–hand
MAX_SLIP = 0.03  # m, displacement of the base's centre in the palm frame, lift start to end of hold
MAX_SLIP_ANGLE = 0.25  # rad, base rotation in the palm frame over the same time
MIN_RISE_FRACTION = 0.6  # of the wrist's own rise: the base went up with the hand
MIN_CONTACT_LINKS = 2  # a grasp touches with at least this many links (a flat palm is no grasp)

# Per finger, the contact indices of its middle and distal links: the "target links" whose touch
# stops the finger (a proximal link touching first, as a thumb base often does, must not).
TARGET_LINKS = {i: (2 + 3 * i, 3 + 3 * i) for i in range(5)}


@dataclass
class TrialResult:
    kept: bool
    reason: str
    finger_q: dict = field(default_factory=dict)  # side -> (45,) recorded finger angles
    wrist_pos_b: dict = field(default_factory=dict)  # side -> (3,) wrist position in the base frame
    wrist_quat_b: dict = field(default_factory=dict)  # side -> (4,) wxyz
    contacts: dict = field(default_factory=dict)  # side -> (16,) 0/1 links touching either part
    parts: dict = field(default_factory=dict)  # side -> sorted part names touched
    metrics: dict = field(default_factory=dict)


def wrist_offset_targets(hand, offset_w: np.ndarray) -> np.ndarray:
    """Wrist joint targets (6,) that move the wrist by ``offset_w`` (world) without turning it."""
    root_rot = hand.art.get_root_pose().to_transformation_matrix()[:3, :3]
    return np.concatenate([root_rot.T @ offset_w, np.zeros(3)])


def smoothstep(t: float) -> float:
    t = min(max(t, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def relative_pose(a: sapien.Pose, b: sapien.Pose) -> sapien.Pose:
    """b in the frame of a."""
    return a.inv() * b


def rotation_angle(pose: sapien.Pose) -> float:
    w = min(1.0, abs(float(pose.q[0])))
    return 2.0 * float(np.arccos(w))


def close_hands(sim: HandObjectSim, approaches: dict[str, Approach]) -> float:
    """Steps 1–2 above; returns the deepest penetration seen (m)."""
    steps = int(round(CLOSE_SECONDS * sim.settings.control_freq))
    deepest = 0.0
    progress = {side: np.zeros(5) for side in approaches}  # per finger, fraction of the way closed
    touched = {side: np.zeros(5, dtype=bool) for side in approaches}
    for side, a in approaches.items():
        sim.hands[side].set_state(a.root_pose, np.concatenate([np.zeros(6), a.open_q]))
    # One substep shows whether the placed hand overlaps the object before depenetration throws it.
    sim.scene.step()
    deepest = max(deepest, sim.contacts().penetration, sim.step(5).penetration)
    for k in range(steps + 10):
        summary = sim.contacts()
        for side, a in approaches.items():
            touch = summary.touching[side]
            fingers = a.open_q.copy()
            for f, links in TARGET_LINKS.items():
                sl = slice(9 * f, 9 * f + 9)
                travel = a.close_q[sl] - a.open_q[sl]
                if not touched[side][f] and touch[list(links)].any():
                    touched[side][f] = True
                    length = float(np.abs(travel).max())
                    if length > 0:
                        progress[side][f] += SQUEEZE_RAD / length
                elif not touched[side][f]:
                    progress[side][f] = min(1.0, progress[side][f] + 1.0 / steps)
                fingers[sl] = a.open_q[sl] + progress[side][f] * travel
            wrist = wrist_offset_targets(sim.hands[side], a.squeeze_w * smoothstep(k / steps))
            sim.hands[side].set_targets(np.concatenate([wrist, fingers]))
        deepest = max(deepest, sim.step(1).penetration)
    return deepest


def lift_and_hold(sim: HandObjectSim, sides, height: float = LIFT_HEIGHT):
    """Step 3: raise every wrist target by ``height`` (world z) and hold; deepest penetration, last contacts."""
    hands = [sim.hands[s] for s in sides]
    targets0 = [np.array([j.get_drive_target()[0] for j in h.joints]) for h in hands]
    lift_steps = int(round(LIFT_SECONDS * sim.settings.control_freq))
    hold_steps = int(round(HOLD_SECONDS * sim.settings.control_freq))
    deepest = 0.0
    for k in range(1, lift_steps + hold_steps + 1):
        s = smoothstep(k / lift_steps)
        for h, t0 in zip(hands, targets0):
            t = t0.copy()
            t[:6] += wrist_offset_targets(h, np.array([0.0, 0.0, height * s]))
            h.set_targets(t)
        summary = sim.step(1)
        deepest = max(deepest, summary.penetration)
    return deepest, summary


def run_trial(sim: HandObjectSim, approaches: dict[str, Approach]) -> TrialResult:
    """One candidate grasp, from placement to the acceptance decision."""
    for side in sim.hands:
        if side not in approaches:
            sim.park_hand(side)
    sim.reset_object()
    deepest = close_hands(sim, approaches)
    summary = sim.step(int(round(SETTLE_SECONDS * sim.settings.control_freq)))
    deepest = max(deepest, summary.penetration)
    side0 = next(iter(approaches))
    base0, palm0 = sim.base_pose(), sim.hands[side0].palm_pose()
    lift_deepest, summary = lift_and_hold(sim, tuple(approaches))
    deepest = max(deepest, lift_deepest)
    # The grasp is recorded as it carries the object at the end of the hold: the links that bear
    # the load are its contacts, and the pose is where the load left the fingers.
    base1, palm1 = sim.base_pose(), sim.hands[side0].palm_pose()
    result = TrialResult(kept=False, reason="")
    for side in approaches:
        hand = sim.hands[side]
        wrist_b = relative_pose(base1, hand.palm_pose())
        result.finger_q[side] = hand.recorded_fingers()
        result.wrist_pos_b[side] = np.asarray(wrist_b.p, dtype=np.float64)
        q = np.asarray(wrist_b.q, dtype=np.float64)
        result.wrist_quat_b[side] = q if q[0] >= 0 else -q  # one sign per rotation: stable files
        result.contacts[side] = summary.touching[side].astype(np.float64)
        result.parts[side] = sorted(summary.parts[side])
    slip = relative_pose(relative_pose(palm0, base0), relative_pose(palm1, base1))
    # The base's centre, not its origin (the hinge, which on a tall object sits far from the
    # hand and would turn a small tilt into a large displacement), must stay with the palm.
    centre_b = np.asarray(sim.asset.meta["bottom_aabb"], dtype=np.float64).reshape(2, 3).mean(0)
    centre_h0 = relative_pose(palm0, base0).to_transformation_matrix() @ np.append(centre_b, 1.0)
    centre_h1 = relative_pose(palm1, base1).to_transformation_matrix() @ np.append(centre_b, 1.0)
    hand_rise = float(palm1.p[2] - palm0.p[2])
    rise = float(base1.p[2] - base0.p[2])
    m = dict(
        rise=rise,
        hand_rise=hand_rise,
        slip=float(np.linalg.norm(centre_h1[:3] - centre_h0[:3])),
        slip_angle=rotation_angle(slip),
        penetration=deepest,
        links=int(sum(c.sum() for c in result.contacts.values())),
        angle=sim.angle(),
    )
    result.metrics = m
    few = [s for s, c in result.contacts.items() if c.sum() < MIN_CONTACT_LINKS]
    if deepest > MAX_PENETRATION:
        result.reason = f"penetration {deepest * 1000:.1f} mm > {MAX_PENETRATION * 1000:.0f} mm"
    elif rise < MIN_RISE_FRACTION * hand_rise or hand_rise < 0.5 * LIFT_HEIGHT:
        result.reason = f"object dropped (rose {rise:.3f} m, hand {hand_rise:.3f} m)"
    elif m["slip"] > MAX_SLIP or m["slip_angle"] > MAX_SLIP_ANGLE:
        result.reason = f"object slipped ({m['slip'] * 1000:.0f} mm, {m['slip_angle']:.2f} rad)"
    elif few:
        result.reason = f"{few[0]} hand carries it with fewer than {MIN_CONTACT_LINKS} links"
    else:
        result.kept, result.reason = True, "kept"
    return result


def candidates(asset) -> list[tuple[str, dict[str, Approach]]]:
    """(hands label, {side: approach}) for every grasp candidate of an object, in a fixed order."""
    lo, hi = world_box(asset, "bottom_aabb")
    y_centre = (lo[1] + hi[1]) / 2
    rights = one_hand_approaches(asset)
    out = [("right", {"right": a}) for a in rights]
    out += [("left", {"left": mirror(a, y_centre)}) for a in rights]
    out += [("both", {"right": r, "left": left}) for r, left in two_hand_approaches(asset)]
    return out


def grasp_reference(asset, label: str, approaches: dict[str, Approach], result: TrialResult) -> Reference:
    hands = {
        side: HandReference(
            active=True,
            finger_q=result.finger_q[side].tolist(),
            wrist_pos_p=result.wrist_pos_b[side].tolist(),
            wrist_quat_p=result.wrist_quat_b[side].tolist(),
            contacts=result.contacts[side].tolist(),
        )
        for side in approaches
    }
    approach = next(iter(approaches.values())).name
    m = result.metrics
    return Reference(
        object=asset.name,
        kind="grasp",
        part="bottom",
        object_pos=[0.0, 0.0, asset.rest_z],
        object_quat=list(asset.rest_quat_wxyz),
        object_angle=0.0,
        hands=hands,
        name=f"{asset.name}_grasp_{label}_{approach}",
        provenance={
            "source": "simulated",
            "method": "grasp_lift_hold",
            "approach": approach,
            "rise": m["rise"],
            "slip": m["slip"],
            "slip_angle": m["slip_angle"],
            "penetration": m["penetration"],
        },
    )


def grasp_references(sim: HandObjectSim) -> tuple[list[Reference], list[dict]]:
    """Every kept grasp of ``sim``'s object, and per hand set the numbers tried and kept."""
    refs, counts = [], {}
    for label, approaches in candidates(sim.asset):
        result = run_trial(sim, approaches)
        row = counts.setdefault(label, {"kind": "grasp", "hands": label, "tried": 0, "kept": 0})
        row["tried"] += 1
        if result.kept:
            row["kept"] += 1
            refs.append(grasp_reference(sim.asset, label, approaches, result))
    return refs, list(counts.values())
