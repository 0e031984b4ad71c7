"""Training logs: a console line per iteration, TensorBoard or W&B scalars, and a CSV in the run dir.

The CSV (``progress_<phase>.csv``) gets one row per iteration, appended as soon as the iteration
ends, while checkpoints come every ``train.save_interval``. A run killed between two checkpoints
therefore has rows past its last checkpoint; resuming from that checkpoint
(``start_iteration``) first drops them, so every iteration has exactly one row. Whole-file rewrites
(that trim, and the one that widens the header) are atomic: a kill during one leaves the old file.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from src.fileio import atomic_write_text
from src.progress import Progress, start_notice

#: Runs expected to take at least this long say so after their first iteration.
NOTICE_FROM_S = 30.0


def read_progress_csv(path: Path) -> tuple[list[str], list[dict]]:
    """(header, rows) of a progress CSV; rows cut short by a kill mid-append are left out."""
    if not path.exists():
        return [], []
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None) or []
        rows = [dict(zip(header, r)) for r in reader if len(r) == len(header)]
    return header, rows


def resumed_rows(rows: list[dict], start_iteration: int) -> list[dict]:
    """The rows a run resumed after ``start_iteration`` keeps: iterations 1..start, one each (the
    last written wins, which also repairs files from before rows were trimmed on resume)."""
    by_iteration: dict[int, dict] = {}
    for row in rows:
        try:
            it = int(row["iteration"])
        except (KeyError, ValueError):
            continue
        if 1 <= it <= start_iteration:
            by_iteration[it] = row
    return [by_iteration[it] for it in sorted(by_iteration)]


def csv_text(header: list[str], rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=header, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


#: Episode metrics shown on the console line when the task logs them: (info key, label, unit).
CONSOLE_METRICS = (
    ("max_opening", "open", "rad"),
    ("angle_error", "aerr", ""),
    ("max_lift", "lift", "m"),
    ("both_hands", "both", ""),
)


class RunLogger:
    """``log(iteration, stats)`` with stats a flat dict of floats ("right/episode/success", ...).

    ``start_iteration``: the iteration the run starts after (a resumed checkpoint's, else 0);
    ``total``: the iteration it ends at. ``hint``: advice added to the start-of-run estimate when
    the run is long (see :func:`src.progress.start_notice`).
    """

    def __init__(
        self,
        run_dir: Path,
        backend: str = "tensorboard",
        prefix: str = "",
        total: int | None = None,
        log_interval: int = 1,
        wandb_cfg: dict | None = None,
        start_iteration: int = 0,
        hint: str | None = None,
    ):
        self.run_dir = Path(run_dir)
        self.prefix = prefix
        self.total = total
        self.log_interval = max(1, int(log_interval))
        self.start_iteration = int(start_iteration)
        self.hint = hint
        self.csv_path = self.run_dir / f"progress_{prefix or 'train'}.csv"
        self._csv_keys: list[str] | None = None
        purge_step = self._trim_csv()
        self.progress = Progress(total or 0, start=self.start_iteration, label=f"[{prefix}]" if prefix else "")
        self._noticed = False
        self.writer = None
        self._wandb = None
        if backend == "tensorboard":
            from torch.utils.tensorboard import SummaryWriter

            # purge_step: TensorBoard hides this run dir's earlier events from that step on, the
            # ones a killed run logged past the checkpoint this run resumes from.
            self.writer = SummaryWriter(log_dir=str(self.run_dir / "tensorboard" / prefix), purge_step=purge_step)
        elif backend == "wandb":
            from dataclasses import asdict

            import wandb

            from src.config.schema import LoggerConfig

            cfg = {**asdict(LoggerConfig(name="wandb")), **(wandb_cfg or {})}  # the schema's project and mode
            os.environ.setdefault("WANDB_MODE", str(cfg["mode"]))
            self._wandb = wandb.init(
                project=cfg["project"], dir=str(self.run_dir), name=f"{self.run_dir.name}-{prefix}", reinit=True
            )
        elif backend != "none":
            raise ValueError(f"logger.name={backend!r} is unknown; choose none, tensorboard or wandb")

    def _trim_csv(self) -> int | None:
        """Keep the rows up to ``start_iteration``; returns the TensorBoard step to purge from
        when rows were dropped (None: nothing to purge)."""
        header, rows = read_progress_csv(self.csv_path)
        if not header:
            return None
        kept = resumed_rows(rows, self.start_iteration)
        # Rewritten even when no whole row goes: a line cut by a kill must not stay in front of
        # the next append.
        if kept:
            atomic_write_text(self.csv_path, csv_text(header, kept))
            self._csv_keys = header
        else:
            self.csv_path.unlink()
        if len(kept) == len(rows) and all(a is b for a, b in zip(kept, rows)):
            return None
        last_steps = kept[-1].get("total_steps") if kept else "0"
        try:
            return int(float(last_steps)) + 1
        except (TypeError, ValueError):
            return 0

    def log(self, iteration: int, stats: dict) -> None:
        step = int(stats.get("total_steps", iteration))
        if self.writer is not None:
            for k, v in stats.items():
                self.writer.add_scalar(k, v, step)
        if self._wandb is not None:
            self._wandb.log({k: v for k, v in stats.items()}, step=step)
        self._append_csv(iteration, stats)
        self.progress.update(iteration)
        if iteration % self.log_interval == 0 or iteration == self.total:
            self.progress.write(self.format_line(iteration, stats))
        if not self._noticed and self.total:
            self._noticed = True
            left = self.total - iteration
            if left * self.progress.seconds_per_unit() >= NOTICE_FROM_S:
                self.progress.write(
                    start_notice(self.prefix or "train", left, self.progress.seconds_per_unit(), hint=self.hint)
                )

    def format_line(self, iteration: int, stats: dict) -> str:
        total = f"/{self.total}" if self.total else ""
        parts = [
            f"[{self.prefix}] it {iteration}{total}",
            f"{stats.get('perf/env_steps_per_s', 0):.0f} steps/s",
            f"collect {stats.get('time/collect_s', 0):.1f}s learn {stats.get('time/learn_s', 0):.2f}s",
        ]
        sides = sorted({k.split("/")[0] for k in stats if k.startswith(("right/", "left/"))})
        for s in sides:
            line = f"{s}: r {stats.get(f'{s}/reward', float('nan')):+.3f}"
            if f"{s}/episode/success" in stats:
                line += f" succ {stats[f'{s}/episode/success']:.2f}"
                # Whichever of the task's episode metrics it logs (src/envs/*.py episode_metrics).
                for key, label, unit in CONSOLE_METRICS:
                    if f"{s}/episode/{key}" in stats:
                        line += f" {label} {stats[f'{s}/episode/{key}']:.2f}{unit}"
            line += f" std {stats.get(f'{s}/policy/std', float('nan')):.2f}"
            parts.append(line)
        if self.total:
            parts.append(self.progress.summary())
        return " | ".join(parts)

    def _append_csv(self, iteration: int, stats: dict) -> None:
        row = {"iteration": iteration, **stats}
        if self._csv_keys is None and self.csv_path.exists():
            self._csv_keys = read_progress_csv(self.csv_path)[0] or None
        if self._csv_keys is None or not set(row) <= set(self._csv_keys):
            # Episode statistics first appear when the first episode ends: widen the header once,
            # rewriting the file atomically (a kill mid-rewrite must not lose the rows so far).
            old_rows = read_progress_csv(self.csv_path)[1]
            self._csv_keys = list(dict.fromkeys([*(self._csv_keys or []), *row]))
            atomic_write_text(self.csv_path, csv_text(self._csv_keys, old_rows + [row]))
            return
        # One short append per iteration; a kill mid-write leaves a cut last line, which
        # read_progress_csv skips and the resume drops (its iteration has no checkpoint yet).
        with self.csv_path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self._csv_keys, lineterminator="\n").writerow(row)

    def close(self) -> None:
        self.progress.close()
        if self.writer is not None:
            self.writer.close()
        if self._wandb is not None:
            self._wandb.finish()
