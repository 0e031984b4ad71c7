"""Scored trials -> ``metrics.json`` (protocol means), ``trials.csv`` (one row per trial), motion files."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path

from src.eval.metrics import METRIC_KEYS, METRIC_NAMES, RATE_KEYS, SUMMARY_NAMES, is_finite_metrics
from src.eval.motion import Motion, save_motion
from src.eval.protocols import get_protocol, summarise, trial_metrics
from src.fileio import atomic_write_text

#: trials.csv columns before the per-trial metrics
TRIAL_COLUMNS = (
    "trial",
    "object",
    "reference",
    "target_angle",
    "target_dx",
    "target_dy",
    "target_dz",
    "target_rx",
    "target_ry",
    "target_rz",
)


def score_motion(index: int, motion: Motion, flags: dict | None = None, motion_file: str = "") -> dict:
    """One trials.csv row: the trial's identity, its metrics, the env's own flags."""
    meta = motion.metadata
    offset = list(meta.get("target_base_offset", [None] * 6))
    row = {
        "trial": index,
        "object": meta["object"],
        "reference": meta.get("reference") or "",
        "target_angle": float(meta["target_angle"]),
        **dict(zip(TRIAL_COLUMNS[4:], offset)),
    }
    row.update(trial_metrics(motion))
    flags = flags or {}
    if flags.get("nan"):
        # The simulation broke: scored up to its last finite step, but never a success.
        for key in RATE_KEYS:
            if key in row:
                row[key] = 0.0
    row.update({k: flags[k] for k in ("env_success", "nan") if k in flags})
    row["motion_file"] = motion_file
    return row


def save_trial_motion(out_dir: Path, index: int, motion: Motion) -> str:
    meta = motion.metadata
    name = f"{index:05d}_{meta['object']}_{meta['protocol']}.npz"
    save_motion(out_dir / "motions" / name, motion)
    return str(Path("motions") / name)


def csv_text(rows: Sequence[dict]) -> str:
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def metrics_document(rows: Sequence[dict], protocol: str, info: dict) -> dict:
    """metrics.json: the protocol's metrics (other protocols' keys absent), ``n_trials``, the run's
    identity (``info``: method, objects, seed, ...) and the same metrics per object."""
    objects = list(dict.fromkeys(r["object"] for r in rows))
    doc = {
        **summarise(rows, protocol),
        "n_trials": len(rows),
        "protocol": protocol,
        **info,
        "units": "m, rad",
        "per_object": {
            o: {
                **summarise([r for r in rows if r["object"] == o], protocol),
                "n_trials": sum(r["object"] == o for r in rows),
            }
            for o in objects
        },
    }
    doc.setdefault("objects", objects)
    doc["nan_trials"] = sum(bool(r.get("nan")) for r in rows)
    if not is_finite_metrics(doc):
        bad = [k for k in METRIC_KEYS if doc.get(k) is not None and not math.isfinite(doc[k])]
        raise ValueError(f"metrics {bad} are not finite; trials.csv rows hold the per-trial values")
    return doc


def write_results(out_dir: Path, rows: Sequence[dict], protocol: str, info: dict) -> dict:
    """Write metrics.json and trials.csv into ``out_dir`` (atomically); returns the metrics."""
    out_dir = Path(out_dir)
    atomic_write_text(out_dir / "trials.csv", csv_text(rows))
    doc = metrics_document(rows, protocol, info)
    atomic_write_text(out_dir / "metrics.json", json.dumps(doc, indent=2))
    return doc


def summary_line(doc: dict) -> str:
    names = {**METRIC_NAMES, **SUMMARY_NAMES}
    keys = [*get_protocol(doc["protocol"]).metric_keys, *(k for k in SUMMARY_NAMES if k in doc)]
    values = "  ".join(f"{names[k]} " + ("–" if doc[k] is None else f"{doc[k]:.3f}") for k in keys)
    return f"[eval] {doc['protocol']} ({doc.get('method', '?')}, {doc['n_trials']} trials): {values}"
