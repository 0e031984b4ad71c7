"""Evaluation metrics as the paper defines them (§III, SupMat VI); values in m and rad.

Every metric is computed from a trial's motion (:class:`src.eval.motion.Motion`) alone, so a trial
the evaluation simulated and a motion file from elsewhere are scored by the same code. Where the
official code computes something else, docs/evaluation.md says so.

A motion's quantities (:func:`trial_quantities`) feed each protocol's per-trial metrics; which
function and which keys a protocol uses is its entry in :mod:`src.eval.protocols` (metrics.json
leaves the other protocols' keys out):

- grasp (:func:`grasp_metrics`): ``suc_g`` (lifted > 0.1 m and never dropped after), ``pe`` (final
  position error), ``ae`` (geodesic angle between final and target orientation), ``track_g``
  (final PE < 0.05 m and AE < 0.2 rad: reached the target pose).
- articulate (:func:`articulation_metrics`): ``suc_a`` (opened > 0.3 rad and still opened at the
  end, no slip), ``aae`` (final |ω̄ − ω|), ``sd`` (mean over steps of the base displacement),
  ``track_a`` (final |ω̄ − ω| < 0.1 rad); and over its trials (:func:`articulation_summary`)
  ``angle_slope``, the final angle's slope on the target angle.
- dynamic (:func:`dynamic_metrics`): ``suc_t`` (final PE < 0.05 m, AE < 0.2 rad and AAE < 0.5 rad),
  ``pe``, ``ae``, ``aae``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: The per-trial metrics a protocol averages (the paper's and the stricter tracking rates), with
#: the name the console summary prints.
METRIC_NAMES = {
    "suc_g": "Suc.G",
    "pe": "PE",
    "ae": "AE",
    "suc_a": "Suc.A",
    "aae": "AAE",
    "sd": "SD",
    "suc_t": "Suc.T",
    "track_g": "track.G",
    "track_a": "track.A",
}
#: Aggregates over trials that are not means of a per-trial metric (a protocol's ``summary``).
SUMMARY_NAMES = {"angle_slope": "slope"}
#: Every metric a metrics.json may hold.
METRIC_KEYS = (*METRIC_NAMES, *SUMMARY_NAMES)
#: The success and tracking rates: 0 for a trial whose simulation broke, whatever its motion shows.
RATE_KEYS = ("suc_g", "suc_a", "suc_t", "track_g", "track_a")

LIFT_THRESHOLD = 0.1  # m: Suc.G's lift height
OPEN_THRESHOLD = 0.3  # rad: Suc.A's opening
MAX_ANGLE = 2.0  # rad: an angle beyond this at the end is a part that broke away (official exclusion)
SLIP_DISTANCE = 0.4  # m: a base displaced this far has slipped or fallen (official exclusion)
PE_THRESHOLD = 0.05  # m: Suc.T and the grasp tracking rate
AE_THRESHOLD = 0.2  # rad
AAE_THRESHOLD_T = 0.5  # rad: Suc.T's articulation tolerance
AAE_THRESHOLD_TRACK = 0.1  # rad: the articulation tracking rate


def geodesic_angle(quat_a: np.ndarray, quat_b: np.ndarray) -> np.ndarray:
    """Angle (rad, in [0, π]) of the rotation between orientations: (..., 4) wxyz, (..., 4) -> (...).

    2·acos|⟨a, b⟩| of the unit quaternions (q and −q are the same orientation).
    """
    a = np.asarray(quat_a, dtype=np.float64)
    b = np.asarray(quat_b, dtype=np.float64)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    dot = np.clip(np.abs((a * b).sum(-1)), 0.0, 1.0)
    return 2.0 * np.arccos(dot)


def lifted_and_held(lift_height: np.ndarray, threshold: float = LIFT_THRESHOLD) -> bool:
    """Suc.G of one trial: (T,) base height above its start -> lifted above ``threshold`` at some
    step and never below it again from then to the end."""
    above = np.asarray(lift_height) > threshold
    if not above.any():
        return False
    first = int(np.argmax(above))
    return bool(above[first:].all())


def opened_without_slip(opening: np.ndarray, angle: np.ndarray, base_displacement: np.ndarray) -> bool:
    """Suc.A of one trial: (T,) opening (angle − initial angle), angle, base displacement ->
    opened > 0.3 rad at the end (the part did not slip back out of the hand), the angle at the end
    ≤ 2 rad, and the base never displaced ≥ 0.4 m."""
    return bool(opening[-1] > OPEN_THRESHOLD and angle[-1] <= MAX_ANGLE and np.max(base_displacement) < SLIP_DISTANCE)


@dataclass(frozen=True)
class TrialQuantities:
    """What a trial's metrics are made of, from its motion: per step (T,) and final errors."""

    lift: np.ndarray  # (T,) m, base height above its start
    opening: np.ndarray  # (T,) rad, angle − initial angle
    angle: np.ndarray  # (T,) rad
    displacement: np.ndarray  # (T,) m, base distance from its start
    pe: float  # m, final position error to the target base pose
    ae: float  # rad, final orientation error (geodesic)
    aae: float  # rad, final |ω̄ − ω|

    def raw(self) -> dict[str, float]:
        """The per-trial CSV's raw columns."""
        return {
            "final_pe": self.pe,
            "final_ae": self.ae,
            "final_aae": self.aae,
            "final_angle": float(self.angle[-1]),
            "mean_displacement": float(self.displacement.mean()),
            "max_lift": float(self.lift.max()),
            "max_opening": float(self.opening.max()),
        }


def trial_quantities(motion) -> TrialQuantities:
    """The quantities of one :class:`~src.eval.motion.Motion` (its metadata gives start and targets)."""
    meta = motion.metadata
    pose = np.asarray(motion.object_base_pose, dtype=np.float64)
    init = np.asarray(meta["initial_base_pose"], dtype=np.float64)
    target = np.asarray(meta["target_base_pose"], dtype=np.float64)
    angle = np.asarray(motion.object_angle, dtype=np.float64)
    return TrialQuantities(
        lift=pose[:, 2] - init[2],
        opening=angle - motion.initial_angle,
        angle=angle,
        displacement=np.linalg.norm(pose[:, :3] - init[:3], axis=-1),
        pe=float(np.linalg.norm(target[:3] - pose[-1, :3])),
        ae=float(geodesic_angle(pose[-1, 3:], target[3:])),
        aae=float(abs(float(meta["target_angle"]) - angle[-1])),
    )


def grasp_metrics(q: TrialQuantities) -> dict[str, float]:
    return {
        "suc_g": float(lifted_and_held(q.lift)),
        "pe": q.pe,
        "ae": q.ae,
        "track_g": float(q.pe < PE_THRESHOLD and q.ae < AE_THRESHOLD),
    }


def articulation_metrics(q: TrialQuantities) -> dict[str, float]:
    return {
        "suc_a": float(opened_without_slip(q.opening, q.angle, q.displacement)),
        "aae": q.aae,
        "sd": float(q.displacement.mean()),
        "track_a": float(q.aae < AAE_THRESHOLD_TRACK),
    }


def dynamic_metrics(q: TrialQuantities) -> dict[str, float]:
    return {
        "suc_t": float(q.pe < PE_THRESHOLD and q.ae < AE_THRESHOLD and q.aae < AAE_THRESHOLD_T),
        "pe": q.pe,
        "ae": q.ae,
        "aae": q.aae,
    }


def mean(values: Sequence[float]) -> float | None:
    values = [float(v) for v in values]
    return sum(values) / len(values) if values else None


def angle_slope(target_angles: Sequence[float], final_angles: Sequence[float]) -> float | None:
    """Least-squares slope of the final angle on the target angle over trials: 1 tracks the target,
    0 opens by the same amount whatever is asked. None with fewer than two distinct targets."""
    x, y = np.asarray(target_angles, dtype=np.float64), np.asarray(final_angles, dtype=np.float64)
    if x.size < 2 or np.ptp(x) == 0:
        return None
    dx = x - x.mean()
    return float((dx * (y - y.mean())).sum() / (dx * dx).sum())


def articulation_summary(per_trial: Sequence[dict]) -> dict[str, float | None]:
    """The articulation protocol's aggregate that is not a mean: ``angle_slope`` over its trials."""
    return {"angle_slope": angle_slope([t["target_angle"] for t in per_trial], [t["final_angle"] for t in per_trial])}


def is_finite_metrics(metrics: dict) -> bool:
    return all(
        v is None or (isinstance(v, (int, float)) and math.isfinite(v)) for k, v in metrics.items() if k in METRIC_KEYS
    )
