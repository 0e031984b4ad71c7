"""Finger joint limits of both hands (open and MANO), from published range-of-motion data.

One table for every hand builder: ``src.assets.hand`` writes it into the open hand's URDF, and
``src.assets.mano_hand`` reuses the open hand's joints and limits, so a MANO / ARCTIC pose is
limited the same way on either hand.

Axes (right hand, MANO's rest frame, ``src.assets.mano_convention``): a long finger points along
-x with the palm toward -y, so flexion is +z, radial deviation (toward the thumb) is +y and the
finger's axial roll is x. The thumb leaves the palm along (-0.78, -0.27, 0.57): flexion toward the
palm (with palmar abduction / opposition at the CMC) is +x, its in-plane (radial) abduction is z
and its axial rotation y. The left hand mirrors y and z (``src.assets.hand._mirror_limit``).

Sources of the anatomical ranges (active range of motion of healthy adults, degrees):

- American Academy of Orthopaedic Surgeons, *Joint Motion: Method of Measuring and Recording*
  (1965), as tabulated in C. C. Norkin and D. J. White, *Measurement of Joint Motion: A Guide to
  Goniometry*, 5th ed., F. A. Davis (2016), ch. 7 (the hand): finger MCP flexion 90 / extension
  45 / abduction 20, PIP flexion 100 / extension 0, DIP flexion 90 / extension 10; thumb CMC
  flexion 15 / extension 20 / abduction 70, thumb MCP flexion 50 / extension 0, thumb IP flexion
  80 / extension 20.
- R. Hume, H. Gellman, H. McKellop, R. Brumfield, "Functional range of motion of the joints of the
  hand", J. Hand Surg. Am. 15(2):240-243 (1990), and G. I. Bain et al., "The functional range of
  motion of the finger joints", J. Hand Surg. Eur. 40(4):406-411 (2015): everyday grasps use well
  inside those ranges (functional MCP 19-71, PIP 23-87, DIP 10-64 degrees), so the anatomical
  ranges bound what a grasp reference can ask for.

Two allowances widen the table, because the limits bound MANO joint angles, not bones:

- ``TOLERANCE_DEG`` on every side: the AAOS values are population means (standard deviations of
  5-10 degrees), and fitted MANO poses carry fitting noise.
- Off-axis degrees of freedom (a finger's roll, the PIP / DIP side bend, the thumb's axial
  rotation) are close to zero anatomically, but MANO's rest-frame axes are not the anatomical
  axes (the ring and little fingers leave the palm fanned out, the thumb obliquely), so a pure
  anatomical flexion shows up partly on them. ``OFF_AXIS_DEG`` bounds that share.
"""

from __future__ import annotations

import math

import numpy as np

TOLERANCE_DEG = 10.0
OFF_AXIS_DEG = 20.0  # before the tolerance

# (lower, upper) degrees per joint k = 1..3 as (x, y, z), right hand, before the tolerance.
_OFF = (-OFF_AXIS_DEG, OFF_AXIS_DEG)
_LONG_FINGER_DEG = (
    # MCP: roll allowance; abduction 20 each way (AAOS); extension 45, flexion 90 (AAOS)
    (_OFF, (-20.0, 20.0), (-45.0, 90.0)),
    # PIP: a hinge: flexion 100, no extension (AAOS)
    (_OFF, _OFF, (0.0, 100.0)),
    # DIP: flexion 90, extension 10 (AAOS)
    (_OFF, _OFF, (-10.0, 90.0)),
)
FINGER_LIMITS_DEG = {
    "index": _LONG_FINGER_DEG,
    "middle": _LONG_FINGER_DEG,
    # The little finger abducts (away from the ring finger, -y) further than the others: 30
    # degrees in Norkin & White's norms against 20.
    "pinky": ((_OFF, (-30.0, 20.0), (-45.0, 90.0)),) + _LONG_FINGER_DEG[1:],
    "ring": _LONG_FINGER_DEG,
    "thumb": (
        # CMC, x: extension 20 / flexion 15 + palmar abduction 70 (AAOS), both toward the palm.
        # y: axial rotation (the metacarpal pronates in opposition), an allowance. z: radial
        # abduction in the palm plane; MANO's oblique thumb frame also puts part of the flexion here.
        ((-20.0, 85.0), (-35.0, 35.0), (-35.0, 45.0)),
        # MCP, x: flexion 50, extension 0 (AAOS; 10-20 of hyperextension is common, hence -20).
        # y, z: off-axis allowances, z wider for the same oblique-frame reason.
        ((-20.0, 50.0), (-25.0, 25.0), (-25.0, 45.0)),
        # IP, x: extension 20, flexion 80 (AAOS). y, z: as at the MCP.
        ((-20.0, 80.0), (-20.0, 20.0), (-20.0, 45.0)),
    ),
}


def finger_limits_rad(tolerance_deg: float = TOLERANCE_DEG) -> dict[str, tuple]:
    """{finger: (((lo, hi) x, (lo, hi) y, (lo, hi) z) per joint 1..3)} in radians, right hand."""
    out = {}
    for finger, joints in FINGER_LIMITS_DEG.items():
        out[finger] = tuple(
            tuple((math.radians(lo - tolerance_deg), math.radians(hi + tolerance_deg)) for lo, hi in axes)
            for axes in joints)
    return out


def outside_counts(q45: np.ndarray, lower45: np.ndarray, upper45: np.ndarray, eps: float = 1e-9):
    """Per finger DoF: frames outside [lower, upper] (45,) and the largest excess in rad (45,).

    ``q45`` is (T, 45) finger joint angles in ``joint_names(side)[6:]`` order.
    """
    q = np.asarray(q45, dtype=np.float64).reshape(-1, 45)
    below = np.clip(np.asarray(lower45) - q, 0.0, None)
    above = np.clip(q - np.asarray(upper45), 0.0, None)
    excess = np.maximum(below, above)
    count = (excess > eps).sum(axis=0)
    worst = excess.max(axis=0) if len(q) else np.zeros(45)
    return count, worst


def clipping_summary(side: str, q45: np.ndarray, lower45, upper45, names45, top: int = 8) -> str:
    """One line: frames, mean DoF outside per frame, and the worst joints (frames outside, max excess)."""
    q = np.asarray(q45, dtype=np.float64).reshape(-1, 45)
    count, worst = outside_counts(q, lower45, upper45)
    frames = len(q)
    if frames == 0:
        return f"{side}: no frames"
    per_frame = count.sum() / frames
    head = (f"{side}: {frames} frames, {per_frame:.2f} of 45 finger DoF outside the limits per frame, "
            f"{int((count > 0).sum())} joints ever outside")
    order = [i for i in np.argsort(-count, kind="stable") if count[i] > 0][:top]
    if not order:
        return head
    worst_s = ", ".join(f"{names45[i].removeprefix(side + '_')} {int(count[i])} ({100 * count[i] / frames:.0f} %, "
                        f"up to {worst[i]:.2f} rad)" for i in order)
    return f"{head}: {worst_s}"
