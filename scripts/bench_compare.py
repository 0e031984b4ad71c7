"""The benchmark of this checkout side by side with an older commit's, in one run.

    python scripts/bench_compare.py --base <commit> [--rounds 2] [--quickstart] [-- <bench overrides>]

Builds ``<commit>`` in a temporary git worktree (same interpreter and packages as this checkout),
then runs ``python -m src.bench <overrides>`` in the old tree and in this one, alternating for
``--rounds`` rounds so that a machine's slow spell hits both, and prints one JSON line per run and
a summary: each figure's median per tree and the ratio this / base (steps/s: > 1 is faster;
``overhead_ratio``: < 1 is better). ``--quickstart`` also times ``python -m src.train
experiment=quickstart`` (training and its evaluation) once per tree per round, each in its own
temporary run dir. Ratios are only meaningful from one run on one machine: quote them, not the
absolute figures of different runs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Figures compared: steps/s (higher is better) and the overhead ratio (lower is better).
FIGURES = ("env_steps_per_s", "overhead_ratio", "raw_steps_per_s", "inference_steps_per_s", "train_steps_per_s")


def run_bench(tree: Path, overrides: list[str], workdir: Path) -> dict:
    """One ``python -m src.bench`` in ``tree``: its figures (the JSON lines it printed, merged)."""
    jsonl = workdir / f"bench-{time.monotonic_ns()}.jsonl"
    cmd = [sys.executable, "-m", "src.bench", *overrides, f"bench.jsonl={jsonl}", f"hydra.run.dir={workdir / 'runs'}"]
    proc = subprocess.run(cmd, cwd=tree, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"bench failed in {tree} (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
    merged: dict = {}
    for line in jsonl.read_text().splitlines():
        merged.update(json.loads(line))
    return merged


def time_quickstart(tree: Path, workdir: Path) -> float:
    run_dir = Path(tempfile.mkdtemp(dir=workdir, prefix="quickstart-"))
    cmd = [sys.executable, "-m", "src.train", "experiment=quickstart", "logger=none", f"hydra.run.dir={run_dir}"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=tree, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"quickstart failed in {tree} (exit {proc.returncode}):\n{proc.stderr[-3000:]}")
    return wall


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--base", required=True, help="the commit to compare with (any git revision)")
    p.add_argument("--rounds", type=int, default=2, help="alternating rounds (each runs both trees)")
    p.add_argument("--quickstart", action="store_true", help="also time python -m src.train experiment=quickstart")
    p.add_argument("overrides", nargs="*", help="Hydra overrides for src.bench, after --")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-compare-") as tmp:
        workdir = Path(tmp)
        base_tree = workdir / "base"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base_tree), args.base], cwd=ROOT, check=True)
        results: dict[str, list[dict]] = {"base": [], "this": []}
        try:
            for r in range(args.rounds):
                for name, tree in (("base", base_tree), ("this", ROOT)):
                    row = run_bench(tree, args.overrides, workdir)
                    if args.quickstart:
                        row["quickstart_s"] = time_quickstart(tree, workdir)
                    row = {"tree": name, "round": r, **{k: row[k] for k in (*FIGURES, "quickstart_s") if k in row}}
                    results[name].append(row)
                    print(json.dumps(row), flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base_tree)], cwd=ROOT, check=False)
    print(f"\nmedian of {args.rounds} rounds, base = {args.base}, this = {ROOT.name} (working tree)")
    print(f"{'figure':24s} {'base':>10s} {'this':>10s} {'this/base':>10s}")
    for key in (*FIGURES, "quickstart_s"):
        if all(key in row for rows in results.values() for row in rows):
            base = statistics.median(row[key] for row in results["base"])
            this = statistics.median(row[key] for row in results["this"])
            print(f"{key:24s} {base:10.2f} {this:10.2f} {this / base:10.2f}")


if __name__ == "__main__":
    main()
