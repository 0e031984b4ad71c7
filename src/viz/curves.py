"""Training curves from a run's progress CSVs (``<run dir>/progress_<phase>.csv``).

    python -m src.viz.curves <run dir> [--out curves.png]

One figure, one row of panels: the reward terms (per step, mean over the iteration's rollout),
the episode success rate, and the articulation angle (maximum opening and final angle error) per
iteration, for every hand and phase (phases follow each other along the iteration axis).
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

PANELS = ("reward terms", "success", "opening angle")


def read_progress(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of one progress CSV as float arrays (empty cells: NaN)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path}: no iterations logged yet")
    return {k: np.array([float(r[k]) if r.get(k) not in (None, "") else np.nan for r in rows]) for k in rows[0]}


def progress_files(run_dir: str | Path) -> list[Path]:
    """The run's progress CSVs in phase order (phase1, phase2)."""
    files = sorted(Path(run_dir).glob("progress_*.csv"))
    if not files:
        raise FileNotFoundError(f"{run_dir}: no progress_<phase>.csv; pass a training run dir (outputs/<task>/...)")
    return files


def finite(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points where y is logged: episode columns are empty on iterations where no episode ended."""
    keep = np.isfinite(y)
    return x[keep], y[keep]


def sides_of(columns: Sequence[str]) -> list[str]:
    return [s for s in ("right", "left") if f"{s}/reward" in columns]


def plot_curves(run_dir: str | Path, out: str | Path, dpi: int = 80) -> Path:
    """Save the three panels of :data:`PANELS` for every phase and hand of a run as one PNG."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2), dpi=dpi)
    offset = 0
    for path in progress_files(run_dir):
        phase = path.stem.removeprefix("progress_")
        data = read_progress(path)
        it = data["iteration"] + offset
        for side in sides_of(data):
            tag = f"{phase} {side}"
            terms = [k for k in data if k.startswith(f"{side}/reward/")]
            for k in terms:
                axes[0].plot(*finite(it, data[k]), lw=1, label=f"{tag}: {k.split('/')[-1]}")
            if f"{side}/episode/success" in data:
                axes[1].plot(*finite(it, data[f"{side}/episode/success"]), lw=1.2, marker=".", label=tag)
            if f"{side}/episode/max_opening" in data:
                axes[2].plot(
                    *finite(it, data[f"{side}/episode/max_opening"]), lw=1.2, marker=".", label=f"{tag}: max opening"
                )
            if f"{side}/episode/angle_error" in data:
                axes[2].plot(
                    *finite(it, data[f"{side}/episode/angle_error"]), lw=1.2, ls="--", label=f"{tag}: final angle error"
                )
        offset = float(np.nanmax(it))
    for ax, name, unit in zip(axes, PANELS, ("reward per step", "fraction of episodes", "rad")):
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("PPO iteration", fontsize=9)
        ax.set_ylabel(unit, fontsize=9)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=5, ncol=2, loc="lower left")
    for ax in axes[1:]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp.png")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    tmp.replace(out)
    return out


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m src.viz.curves", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", help="a training run dir (holds progress_<phase>.csv)")
    parser.add_argument("--out", default=None, help="the PNG to write (default: <run dir>/curves.png)")
    args = parser.parse_args(argv)
    out = plot_curves(args.run_dir, args.out or Path(args.run_dir) / "curves.png")
    print(f"[curves] {out}")


if __name__ == "__main__":
    main()
