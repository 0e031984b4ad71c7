"""Evaluation metrics (paper §III, SupMat VI) on per-trial results; values in m and rad."""

from __future__ import annotations

import math
from collections.abc import Sequence

#: Keys every metrics.json has; a protocol that does not measure one writes null.
METRIC_KEYS = ("suc_g", "pe", "ae", "suc_a", "aae", "sd", "suc_t")


def mean(values: Sequence[float]) -> float | None:
    values = [float(v) for v in values]
    return sum(values) / len(values) if values else None


def articulation_metrics(trials: Sequence[dict]) -> dict:
    """trials: dicts with ``success`` (bool), ``final_angle_error`` (rad), ``mean_base_displacement`` (m).

    Suc.A: fraction of trials opened > 0.3 rad at the end without the base slipping; AAE: mean
    |ω̄ − ω| at the end; SD: mean over trials of the per-step mean base displacement.
    """
    return {
        "suc_a": mean([1.0 if t["success"] else 0.0 for t in trials]),
        "aae": mean([t["final_angle_error"] for t in trials]),
        "sd": mean([t["mean_base_displacement"] for t in trials]),
    }


def empty_metrics() -> dict:
    return {k: None for k in METRIC_KEYS}


def is_finite_metrics(metrics: dict) -> bool:
    return all(v is None or (isinstance(v, (int, float)) and math.isfinite(v)) for k, v in metrics.items() if k in METRIC_KEYS)
