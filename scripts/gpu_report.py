"""The GPU check's report: ``python scripts/gpu_report.py OUT`` (run by scripts/gpu_check.sh).

Reads ``OUT/bench.csv`` (one row per env count) and the logs in ``OUT``, and writes
``OUT/overflow.txt`` (every PhysX buffer-overflow warning as ``file:line: text``, or ``none``) and
``OUT/report.txt`` (one line per env count: scene build, steps/s, GPU memory, overflow warnings in
that count's own log). PhysX only warns when a GPU buffer of ``GPUMemoryConfig`` is too small, and
then drops contacts or pairs, so these lines are the sign that the buffers need raising.
"""

from __future__ import annotations

import csv
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from src.fileio import atomic_write_text

#: PhysX 5's GPU warnings: "Contact buffer overflow detected, please increase its size in the scene
#: desc!", the same for the patch buffer and the collision stack, and "... needs to increase
#: PxGpuDynamicsMemoryConfig::foundLostPairsCapacity ..., otherwise, the simulation will miss interactions".
OVERFLOW = re.compile(r"overflow|increase its size|PxGpuDynamicsMemoryConfig|miss interactions|out of memory", re.I)
LOGS = ("pytest.log", "bench_*.log", "train.log")
COLUMNS = [("num_envs", "envs"), ("build_s", "build s"), ("first_reset_s", "reset s"), ("env_steps_per_s", "env/s"),
           ("raw_steps_per_s", "raw/s"), ("physx_steps_per_s", "physx/s"), ("train_steps_per_s", "train/s"),
           ("gpu_mem_used_mib", "GPU MiB"), ("gpu_mem_torch_peak_mib", "torch MiB")]


def overflow_lines(log: Path) -> list[str]:
    """``name:line: text`` of each overflow warning in one log."""
    with log.open(errors="replace") as f:
        return [f"{log.name}:{i}: {line.rstrip()}" for i, line in enumerate(f, 1) if OVERFLOW.search(line)]


def cell(value: str | None) -> str:
    if not value:
        return "-"
    try:
        return f"{float(value):.4g}"
    except ValueError:
        return value


def report(out: Path) -> tuple[str, list[str]]:
    """(report table, overflow lines) for the check's output folder."""
    logs = sorted({p for pattern in LOGS for p in out.glob(pattern)})
    found = [line for log in logs for line in overflow_lines(log)]
    rows = list(csv.DictReader((out / "bench.csv").open())) if (out / "bench.csv").exists() else []
    lines = [" | ".join(h for _, h in COLUMNS) + " | overflow warnings"]
    for row in rows:
        log = out / f"bench_{row.get('num_envs')}.log"
        n = len(overflow_lines(log)) if log.exists() else "?"
        lines.append(" | ".join(cell(row.get(k)) for k, _ in COLUMNS) + f" | {n}")
    if not rows:
        lines.append("(no benchmark row finished)")
    return "\n".join(lines) + "\n", found


def main(argv: list[str]) -> int:
    if len(argv) != 1 or not Path(argv[0]).is_dir():
        print("usage: python scripts/gpu_report.py OUT_DIR (the GPU check's output folder)", file=sys.stderr)
        return 2
    out = Path(argv[0])
    table, found = report(out)
    atomic_write_text(out / "report.txt", table)
    atomic_write_text(out / "overflow.txt", "\n".join(found) + "\n" if found else "none\n")
    print(table, end="")
    print(f"PhysX overflow warnings: {len(found)}" + ("" if not found else " (overflow.txt):"))
    for line in found[:20]:
        print("  " + line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
