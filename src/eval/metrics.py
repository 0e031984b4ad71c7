"""Evaluation metrics as the paper defines them (§III, SupMat VI); values in m and rad.

Every metric is computed from a trial's motion (:class:`src.eval.motion.Motion`) alone, so a trial
the evaluation simulated and a motion file from elsewhere are scored by the same code. Where the
official code computes something else, docs/evaluation.md says so.

Per trial (:func:`trial_metrics`), then averaged over trials (:func:`aggregate`). Each protocol
defines its own keys; metrics.json leaves the others out:

- grasp: ``suc_g`` (lifted > 0.1 m and never dropped after), ``pe`` (final position error),
  ``ae`` (geodesic angle between final and target orientation), ``track_g`` (final PE < 0.05 m and
  AE < 0.2 rad: reached the target pose).
- articulate: ``suc_a`` (opened > 0.3 rad and still opened at the end, no slip), ``aae`` (final
  |ω̄ − ω|), ``sd`` (mean over steps of the base displacement), ``track_a`` (final |ω̄ − ω| < 0.1 rad).
- dynamic: ``suc_t`` (final PE < 0.05 m, AE < 0.2 rad and AAE < 0.5 rad), ``pe``, ``ae``, ``aae``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: Every metric a metrics.json may hold (the paper's and the stricter tracking rates).
METRIC_KEYS = ("suc_g", "pe", "ae", "suc_a", "aae", "sd", "suc_t", "track_g", "track_a")
#: The keys each protocol defines (paper Table I: grasp and articulate columns; Table II: dynamic).
PROTOCOL_KEYS = {
    "grasp": ("suc_g", "pe", "ae", "track_g"),
    "articulate": ("suc_a", "aae", "sd", "track_a"),
    "dynamic": ("suc_t", "pe", "ae", "aae"),
}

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
    return bool(opening[-1] > OPEN_THRESHOLD and angle[-1] <= MAX_ANGLE
                and np.max(base_displacement) < SLIP_DISTANCE)


def trial_metrics(motion) -> dict[str, float]:
    """Per-trial metrics of one :class:`~src.eval.motion.Motion` under its ``metadata["protocol"]``.

    Also returns the raw per-trial quantities the metrics are made of (``final_pe``, ``final_ae``,
    ``final_aae``, ``mean_displacement``, ``max_lift``, ``max_opening``) for the per-trial CSV.
    """
    meta = motion.metadata
    protocol = meta["protocol"]
    pose = np.asarray(motion.object_base_pose, dtype=np.float64)
    init = np.asarray(meta["initial_base_pose"], dtype=np.float64)
    target = np.asarray(meta["target_base_pose"], dtype=np.float64)
    angle = np.asarray(motion.object_angle, dtype=np.float64)
    displacement = np.linalg.norm(pose[:, :3] - init[:3], axis=-1)
    lift = pose[:, 2] - init[2]
    opening = angle - motion.initial_angle
    pe = float(np.linalg.norm(target[:3] - pose[-1, :3]))
    ae = float(geodesic_angle(pose[-1, 3:], target[3:]))
    aae = float(abs(float(meta["target_angle"]) - angle[-1]))
    raw = {"final_pe": pe, "final_ae": ae, "final_aae": aae, "final_angle": float(angle[-1]), "mean_displacement": float(displacement.mean()),
           "max_lift": float(lift.max()), "max_opening": float(opening.max())}
    if protocol == "grasp":
        per = {"suc_g": float(lifted_and_held(lift)), "pe": pe, "ae": ae,
               "track_g": float(pe < PE_THRESHOLD and ae < AE_THRESHOLD)}
    elif protocol == "articulate":
        per = {"suc_a": float(opened_without_slip(opening, angle, displacement)), "aae": aae,
               "sd": float(displacement.mean()), "track_a": float(aae < AAE_THRESHOLD_TRACK)}
    elif protocol == "dynamic":
        per = {"suc_t": float(pe < PE_THRESHOLD and ae < AE_THRESHOLD and aae < AAE_THRESHOLD_T),
               "pe": pe, "ae": ae, "aae": aae}
    else:
        raise ValueError(f"protocol={protocol!r}: choose one of {sorted(PROTOCOL_KEYS)}")
    return {**per, **raw}


def mean(values: Sequence[float]) -> float | None:
    values = [float(v) for v in values]
    return sum(values) / len(values) if values else None


def aggregate(per_trial: Sequence[dict], protocol: str) -> dict[str, float | None]:
    """Means over trials of the protocol's keys (:data:`PROTOCOL_KEYS`); None for no trials."""
    if protocol not in PROTOCOL_KEYS:
        raise ValueError(f"protocol={protocol!r}: choose one of {sorted(PROTOCOL_KEYS)}")
    return {k: mean([t[k] for t in per_trial]) for k in PROTOCOL_KEYS[protocol]}


def angle_slope(target_angles: Sequence[float], final_angles: Sequence[float]) -> float | None:
    """Least-squares slope of the final angle on the target angle over trials: 1 tracks the target,
    0 opens by the same amount whatever is asked. None with fewer than two distinct targets."""
    x, y = np.asarray(target_angles, dtype=np.float64), np.asarray(final_angles, dtype=np.float64)
    if x.size < 2 or np.ptp(x) == 0:
        return None
    dx = x - x.mean()
    return float((dx * (y - y.mean())).sum() / (dx * dx).sum())


def tracking_summary(per_trial: Sequence[dict], protocol: str) -> dict[str, float | None]:
    """Aggregates that are not means: the articulation protocol's ``angle_slope`` (others: none)."""
    if protocol != "articulate":
        return {}
    return {"angle_slope": angle_slope([t["target_angle"] for t in per_trial], [t["final_angle"] for t in per_trial])}


def is_finite_metrics(metrics: dict) -> bool:
    return all(v is None or (isinstance(v, (int, float)) and math.isfinite(v))
               for k, v in metrics.items() if k in METRIC_KEYS)
