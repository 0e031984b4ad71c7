"""The GPU check's report: ``python scripts/gpu_report.py OUT [LOG_DIR]`` (run by scripts/gpu_check.sh after each step).

Reads ``OUT/measures.jsonl`` (one JSON line per measure, written as each finished), ``OUT/bench.csv``
(one row per finished benchmark run) and the step logs (``LOG_DIR``, default ``OUT``; ``*.log`` but ``gpu_check.log``, which repeats them),
and writes:

- ``OUT/physx.txt``: every PhysX buffer-overflow warning and every fatal CUDA/PhysX error as
  ``file:line: [overflow|fatal] text``, or ``none``. PhysX only warns when a GPU buffer of
  ``sim.gpu_memory`` is too small, and then drops contacts or pairs; a fatal line means the GPU
  simulation broke (a kernel failed to launch, an illegal memory access, memory ran out).
- ``OUT/report.txt``: the first step's result; one row per benchmark run (from ``bench.csv``, or,
  for a run killed before its row was written, merged from its JSON lines and marked partial);
  the step-math rows; and the overflow and fatal counts per log.
"""

from __future__ import annotations

import csv
import json
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from src.config.schema import BENCH_IDENTITY as RUN_KEYS
from src.fileio import atomic_write_text

#: PhysX 5's GPU warnings: "Contact buffer overflow detected, please increase its size in the scene
#: desc!", the same for the patch buffer and the collision stack, "... needs to increase
#: PxGpuDynamicsMemoryConfig::foundLostPairsCapacity ..., otherwise, the simulation will miss
#: interactions", "PxgPinnedHostLinearMemoryAllocator: overflowing initial allocation size".
OVERFLOW = re.compile(r"overflow|increase its size|PxGpuDynamicsMemoryConfig|miss interactions", re.I)
#: The GPU simulation broke: "PhysX Internal CUDA error. Simulation can not continue!", "fail to
#: launch kernel", CUDA's own errors, running out of device memory, a crashed process.
FATAL = re.compile(
    r"PhysX Internal CUDA error|fail(ed)? to launch kernel|CUDA error|cudaError|CUDA_ERROR|"
    r"illegal memory access|out of memory|Segmentation fault|core dumped",
    re.I,
)
BENCH_COLUMNS = [
    ("num_envs", "envs"),
    ("hands", "hands"),
    ("fix_base", "fixed"),
    ("object", "objects"),
    ("backend", "backend"),
    ("learner_device", "learners"),
    ("build_s", "build s"),
    ("first_reset_s", "reset s"),
    ("env_steps_per_s", "env/s"),
    ("raw_steps_per_s", "raw/s"),
    ("physx_steps_per_s", "physx/s"),
    ("inference_steps_per_s", "infer/s"),
    ("train_steps_per_s", "train/s"),
    ("train_update_share", "update"),
    ("gpu_mem_used_mib", "GPU MiB"),
    ("gpu_mem_torch_peak_mib", "torch MiB"),
]
STEP_COLUMNS = [
    ("mode", "mode"),
    ("num_envs", "envs"),
    ("hands", "hands"),
    ("step_math_us", "step math us"),
    ("action_math_us", "action math us"),
    ("rows_per_s", "rows/s"),
    ("compile_s", "compile s"),
    ("max_obs_diff", "max obs diff"),
]


def problem_lines(log: Path) -> list[str]:
    """``name:line: [kind] text`` of each overflow warning and fatal error in one log."""
    found = []
    with log.open(errors="replace") as f:
        for i, line in enumerate(f, 1):
            kind = "fatal" if FATAL.search(line) else "overflow" if OVERFLOW.search(line) else None
            if kind:
                found.append(f"{log.name}:{i}: [{kind}] {line.rstrip()}")
    return found


def cell(value) -> str:
    if value is None or value == "":
        return "-"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, list):
        return "+".join(map(str, value)) if len(value) > 1 else str(value[0])
    if isinstance(value, str) and value.startswith("["):
        try:
            return cell(json.loads(value))
        except ValueError:
            return value
    if isinstance(value, str) and "+" in value:
        return f"{value.count('+') + 1} objects"
    try:
        return f"{float(value):.4g}"
    except (TypeError, ValueError):
        return str(value)


def read_measures(path: Path) -> list[dict]:
    if not path.exists():
        return []
    lines = []
    for text in path.read_text(errors="replace").splitlines():
        try:
            lines.append(json.loads(text))
        except ValueError:
            continue  # a line cut off by a kill
    return lines


def run_key(row: dict) -> tuple:
    hands = row.get("hands")
    if isinstance(hands, str):
        try:
            hands = json.loads(hands)
        except ValueError:
            pass
    return tuple(str(hands) if k == "hands" else str(row.get(k)).lower() for k in RUN_KEYS)


def bench_runs(out: Path, measures: list[dict]) -> list[tuple[dict, str]]:
    """(row, note) per benchmark run: bench.csv's rows, then runs only their JSON lines know of."""
    rows = list(csv.DictReader((out / "bench.csv").open())) if (out / "bench.csv").exists() else []
    runs = [(row, "") for row in rows]
    finished = {run_key(r) for r in rows}
    partial: dict[tuple, dict] = {}
    for line in measures:
        if line.get("measure") in ("first", "step_math"):
            continue
        key = run_key(line)
        if key not in finished:
            partial.setdefault(key, {}).update(line)
    runs += [(row, f"partial: stopped after {row['measure']}") for row in partial.values()]
    return runs


def table(columns, rows: list[tuple[dict, str]]) -> list[str]:
    lines = [" | ".join(h for _, h in columns)]
    lines += [" | ".join(cell(row.get(k)) for k, _ in columns) + (f" | {note}" if note else "") for row, note in rows]
    return lines


def report(out: Path, log_dir: Path | None = None) -> tuple[str, list[str]]:
    """(report text, problem lines) for the check's output folder."""
    # gpu_check.log repeats every step's output: the step logs alone, each line counted once.
    logs = sorted(p for p in (log_dir or out).glob("*.log") if p.name != "gpu_check.log")
    problems = {log.name: problem_lines(log) for log in logs}
    measures = read_measures(out / "measures.jsonl")
    lines = []
    first = [m for m in measures if m.get("measure") == "first"]
    if first:
        f = first[-1]
        lines.append("first step: " + ("ok" if f.get("ok") else f"FAILED at {f.get('failed')}: {f.get('error')}"))
        times = {k[:-2]: v for k, v in f.items() if k.endswith("_s")}
        if times:
            lines.append("  seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in times.items()))
    else:
        lines.append("first step: no result line")
    lines += ["", "benchmark runs:"]
    runs = bench_runs(out, measures)
    lines += table(BENCH_COLUMNS, runs) if runs else ["(no benchmark run reported a measure)"]
    steps = [(m, "") for m in measures if m.get("measure") == "step_math"]
    if steps:
        lines += ["", f"step math on {steps[0][0].get('device')} (synthetic state):"] + table(STEP_COLUMNS, steps)
    lines += ["", "PhysX messages per log (overflow warnings, fatal errors):"]
    for name, found in problems.items():
        fatal = sum(": [fatal] " in p for p in found)
        lines.append(f"  {name}: {len(found) - fatal} overflow, {fatal} fatal")
    return "\n".join(lines) + "\n", [p for found in problems.values() for p in found]


def main(argv: list[str]) -> int:
    if len(argv) not in (1, 2) or not Path(argv[0]).is_dir():
        print(
            "usage: python scripts/gpu_report.py OUT_DIR [LOG_DIR] (the GPU check's output and log folders)",
            file=sys.stderr,
        )
        return 2
    out = Path(argv[0])
    text, found = report(out, Path(argv[1]) if len(argv) == 2 else None)
    atomic_write_text(out / "report.txt", text)
    atomic_write_text(out / "physx.txt", "\n".join(found) + "\n" if found else "none\n")
    print(text, end="")
    fatal = sum(": [fatal] " in p for p in found)
    print(f"PhysX messages: {len(found) - fatal} overflow, {fatal} fatal" + ("" if not found else " (physx.txt):"))
    for line in found[:20]:
        print("  " + line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
