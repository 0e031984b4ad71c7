"""Training logs: a console line per iteration, TensorBoard or W&B scalars, and a CSV in the run dir."""

from __future__ import annotations

import csv
import os
from pathlib import Path


class RunLogger:
    """``log(iteration, stats)`` with stats a flat dict of floats ("right/episode/success", ...)."""

    def __init__(self, run_dir: Path, backend: str = "tensorboard", prefix: str = "", total: int | None = None,
                 log_interval: int = 1, wandb_cfg: dict | None = None):
        self.run_dir = Path(run_dir)
        self.prefix = prefix
        self.total = total
        self.log_interval = max(1, int(log_interval))
        self.writer = None
        self._wandb = None
        if backend == "tensorboard":
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(log_dir=str(self.run_dir / "tensorboard" / prefix))
        elif backend == "wandb":
            import wandb

            cfg = wandb_cfg or {}
            os.environ.setdefault("WANDB_MODE", str(cfg.get("mode", "offline")))
            self._wandb = wandb.init(project=cfg.get("project", "artigrasp"), dir=str(self.run_dir),
                                     name=f"{self.run_dir.name}-{prefix}", reinit=True)
        elif backend != "none":
            raise ValueError(f"logger.name={backend!r} is unknown; choose none, tensorboard or wandb")
        self.csv_path = self.run_dir / f"progress_{prefix or 'train'}.csv"
        self._csv_keys: list[str] | None = None

    def log(self, iteration: int, stats: dict) -> None:
        step = int(stats.get("total_steps", iteration))
        if self.writer is not None:
            for k, v in stats.items():
                self.writer.add_scalar(k, v, step)
        if self._wandb is not None:
            self._wandb.log({k: v for k, v in stats.items()}, step=step)
        self._append_csv(iteration, stats)
        if iteration % self.log_interval == 0 or iteration == self.total:
            print(self.format_line(iteration, stats), flush=True)

    def format_line(self, iteration: int, stats: dict) -> str:
        total = f"/{self.total}" if self.total else ""
        parts = [f"[{self.prefix}] it {iteration}{total}",
                 f"{stats.get('perf/env_steps_per_s', 0):.0f} steps/s",
                 f"collect {stats.get('time/collect_s', 0):.1f}s learn {stats.get('time/learn_s', 0):.2f}s"]
        sides = sorted({k.split("/")[0] for k in stats if k.startswith(("right/", "left/"))})
        for s in sides:
            line = f"{s}: r {stats.get(f'{s}/reward', float('nan')):+.3f}"
            if f"{s}/episode/success" in stats:
                line += (f" succ {stats[f'{s}/episode/success']:.2f}"
                         f" open {stats.get(f'{s}/episode/max_opening', float('nan')):.2f}rad"
                         f" aerr {stats.get(f'{s}/episode/angle_error', float('nan')):.2f}")
            line += f" std {stats.get(f'{s}/policy/std', float('nan')):.2f}"
            parts.append(line)
        return " | ".join(parts)

    def _append_csv(self, iteration: int, stats: dict) -> None:
        row = {"iteration": iteration, **stats}
        if self._csv_keys is None and self.csv_path.exists():
            with self.csv_path.open(newline="") as f:
                self._csv_keys = next(csv.reader(f), None)
        if self._csv_keys is None or not set(row) <= set(self._csv_keys):
            # Episode statistics first appear when the first episode ends: widen the header once.
            old_rows = []
            if self.csv_path.exists():
                with self.csv_path.open(newline="") as f:
                    old_rows = list(csv.DictReader(f))
            self._csv_keys = list(dict.fromkeys([*(self._csv_keys or []), *row]))
            with self.csv_path.open("w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=self._csv_keys)
                w.writeheader()
                w.writerows(old_rows)
        with self.csv_path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self._csv_keys).writerow(row)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        if self._wandb is not None:
            self._wandb.finish()
