"""Does a policy track the target? Learning curves of several runs and target-vs-final-angle scatters.

    python -m src.viz.tracking --curves <train run> [...] --scatter <articulate eval run> [...] --out tracking.png

``--curves``: training run dirs; their ``progress_<phase>.csv`` give the training episodes' final
angle error and success (running means over 50 logged iterations) against the transitions seen,
so runs of different rollout sizes line up. ``--scatter``: evaluation run dirs of the articulation
protocol; their ``trials.csv`` gives each trial's final angle against its target (a tracking policy
lies on the diagonal, one that opens by a fixed amount on a horizontal line). ``--labels`` names
the dirs, curves first (default: the dirs' names).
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

from src.viz.curves import finite, progress_files, read_progress

#: iterations in each running mean of the curves
WINDOW = 50


def running_mean(x: np.ndarray, y: np.ndarray, window: int = WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """(x, mean of the last ``window`` logged y) at each logged point from the window-th on."""
    x, y = finite(x, y)
    if len(y) == 0:
        return x, y
    k = min(window, len(y))
    return x[k - 1 :], np.convolve(y, np.ones(k) / k, mode="valid")


def episode_curves(run_dir: str | Path, side: str = "right") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per metric (``angle_error``, ``success``): (transitions, running mean over training episodes),
    the run's phases one after the other."""
    out: dict[str, tuple[list, list]] = {"angle_error": ([], []), "success": ([], [])}
    offset = 0.0  # each phase counts its transitions from 0: put it after the phases before it
    for path in progress_files(run_dir):
        cols = read_progress(path)
        for metric in out:
            key = f"{side}/episode/{metric}"
            if key in cols:
                out[metric][0].extend(cols["total_steps"] + offset)
                out[metric][1].extend(cols[key])
        offset += float(np.nanmax(cols["total_steps"]))
    return {m: running_mean(np.asarray(x), np.asarray(y)) for m, (x, y) in out.items()}


def trial_angles(eval_dir: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(target angles, final angles) of an articulation evaluation's trials."""
    path = Path(eval_dir) / "trials.csv"
    if not path.is_file():
        raise FileNotFoundError(
            f"{eval_dir}: no trials.csv; pass an evaluation run dir (python -m src.evaluate protocol=articulate ...)"
        )
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or "final_angle" not in rows[0]:
        raise ValueError(f"{path}: no final_angle column; evaluate with protocol=articulate")
    return np.array([float(r["target_angle"]) for r in rows]), np.array([float(r["final_angle"]) for r in rows])


def plot_tracking(
    curves: Sequence[str | Path],
    scatters: Sequence[str | Path],
    out: str | Path,
    labels: Sequence[str] | None = None,
    side: str = "right",
) -> Path:
    dirs = [*curves, *scatters]
    if not dirs:
        raise ValueError("give training run dirs (--curves) and/or articulation evaluation dirs (--scatter)")
    labels = list(labels) if labels else [Path(d).name for d in dirs]
    if len(labels) != len(dirs):
        raise ValueError(f"--labels: {len(labels)} labels for {len(dirs)} dirs")
    panels = (2 if curves else 0) + (1 if scatters else 0)
    fig, axes = plt.subplots(1, panels, figsize=(4.6 * panels, 3.8), squeeze=False)
    axes = list(axes[0])
    if curves:
        for run, label in zip(curves, labels):
            c = episode_curves(run, side)
            axes[0].plot(*c["angle_error"], label=label)
            axes[1].plot(*c["success"], label=label)
        axes[0].set(xlabel="transitions", ylabel="final |ω̄ − ω| (rad)", title="training episodes: angle error")
        axes[1].set(
            xlabel="transitions", ylabel="opened > 0.3 rad", title="training episodes: success", ylim=(-0.05, 1.05)
        )
        axes[0].legend(fontsize=7)
    if scatters:
        ax = axes[-1]
        for run, label in zip(scatters, labels[len(curves) :]):
            ax.scatter(*trial_angles(run), s=12, label=label)
        ax.plot([0.4, 1.6], [0.4, 1.6], "k--", lw=0.8, label="final = target")
        ax.set(xlabel="target angle ω̄ (rad)", ylabel="final angle (rad)", title="evaluation: tracking")
        ax.legend(fontsize=7)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--curves", nargs="*", default=[], help="training run dirs")
    parser.add_argument("--scatter", nargs="*", default=[], help="articulation evaluation run dirs")
    parser.add_argument("--labels", nargs="*", default=None, help="one label per dir, curves first")
    parser.add_argument("--hand", default="right", help="whose episodes the curves show")
    parser.add_argument("--out", required=True, help="the PNG to write")
    args = parser.parse_args(argv)
    print(f"[tracking] {plot_tracking(args.curves, args.scatter, args.out, args.labels, args.hand)}")


if __name__ == "__main__":
    main()
