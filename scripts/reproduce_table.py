"""Run a table's sweep and keep its results for the docs: ``python scripts/reproduce_table.py table1 --scale smoke``.

Runs the table's sweep command(s) (sweeps/README.md) into ``--sweep-dir``, times them, then
copies every metrics.json into ``docs/data/<table>/metrics/`` (paths made relative), writes the
table as laid out by ``src.tables`` (ours beside the paper's) into ``docs/data/<table>/table.md``
and what was run, how long it took and on what into ``docs/data/<table>/run.json``. The
"Reproduce Table N" pages include both. Extra arguments go to every sweep command.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from src.fileio import atomic_write_text  # noqa: E402
from src.tables import build_tables, collect, to_markdown  # noqa: E402

#: table -> (the src.tables title, the sweep commands: entry point and sweep file)
TABLES = {
    "table1": (
        "Table I: grasping and articulation",
        [("src.train", "table1"), ("src.evaluate", "table1_pd_ik"), ("src.evaluate", "table1_scripted")],
    ),
    "table2": (
        "Table II: dynamic grasping and articulation",
        [("src.train", "table2"), ("src.evaluate", "table2_scripted")],
    ),
    "table5": ("Table V: ablations", [("src.train", "table5_ablations")]),
}


def sweep_commands(table: str, scale: str, sweep_dir: Path, extra: list[str]) -> list[list[str]]:
    commands = []
    for module, name in TABLES[table][1]:
        commands.append(
            [
                sys.executable,
                "-m",
                module,
                "-m",
                "--config-dir",
                "sweeps",
                "--config-name",
                name,
                f"scale={scale}",
                *extra,
                f"hydra.sweep.dir={sweep_dir / name}",
            ]
        )
    return commands


def relative(value, roots: dict[str, str]):
    """Strings with the sweep dir or the repository root in them, made relative."""
    if isinstance(value, str):
        for root, name in roots.items():
            value = value.replace(root, name)
        return value
    if isinstance(value, list):
        return [relative(v, roots) for v in value]
    if isinstance(value, dict):
        return {k: relative(v, roots) for k, v in value.items()}
    return value


def keep_results(table: str, sweep_dir: Path, out: Path) -> int:
    """Copy the sweep's metrics.json files into ``out/metrics`` (same layout), paths relative."""
    metrics = out / "metrics"
    shutil.rmtree(metrics, ignore_errors=True)
    roots = {str(sweep_dir.resolve()): "<sweep>", str(REPO): "."}
    files = sorted(sweep_dir.rglob("metrics.json"))
    for path in files:
        target = metrics / path.relative_to(sweep_dir)
        atomic_write_text(target, json.dumps(relative(json.loads(path.read_text()), roots), indent=1) + "\n")
    return len(files)


def write_table(table: str, out: Path) -> str:
    title = TABLES[table][0]
    tables = build_tables(collect([out / "metrics"]))
    text = to_markdown({title: tables[title]})
    atomic_write_text(out / "table.md", text.replace(f"### {title}\n\n", ""))
    return text


def run_summary(info: dict) -> str:
    """The page's "how it was made" lines from run.json."""
    lines = [
        f"Made at scale `{info['scale']}` on {info['date']} ({info['machine']}): "
        f"{info['metrics_files']} metrics files in {info['seconds']:.0f} s of wall time.",
        "",
        "| command | wall time |",
        "|---|---|",
    ]
    lines += [f"| `{r['command']}` | {r['seconds']:.0f} s |" for r in info["runs"]]
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python scripts/reproduce_table.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("table", choices=sorted(TABLES))
    parser.add_argument("--scale", default="smoke", choices=("smoke", "cpu", "paper"))
    parser.add_argument(
        "--sweep-dir", default=None, help="where the sweep runs (default multirun/<table>/<scale>/docs)"
    )
    parser.add_argument("--out", default=None, help="default docs/data/<table>")
    parser.add_argument("extra", nargs="*", help="more overrides for every sweep command (e.g. seed=0)")
    args = parser.parse_args(argv)
    sweep_dir = Path(args.sweep_dir or REPO / "multirun" / args.table / args.scale / "docs").resolve()
    out = Path(args.out or REPO / "docs" / "data" / args.table)
    shutil.rmtree(sweep_dir, ignore_errors=True)
    runs = []
    for command in sweep_commands(args.table, args.scale, sweep_dir, list(args.extra)):
        shown = " ".join(["python", *command[1:-1]])  # without the interpreter's path and the sweep dir
        print(f"[reproduce] {shown}", flush=True)
        t0 = time.time()
        subprocess.run(command, cwd=REPO, check=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        runs.append({"command": shown, "seconds": round(time.time() - t0, 1)})
    n = keep_results(args.table, sweep_dir, out)
    if n == 0:
        raise SystemExit(f"[reproduce] no metrics.json under {sweep_dir}: the sweep's jobs failed (see their logs)")
    info = {
        "table": args.table,
        "scale": args.scale,
        "runs": runs,
        "metrics_files": n,
        "seconds": round(sum(r["seconds"] for r in runs), 1),
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores ({platform.system()}), no GPU"
        if args.scale != "paper"
        else f"{platform.machine()}, {os.cpu_count()} CPU cores",
    }
    atomic_write_text(out / "run.json", json.dumps(info, indent=1) + "\n")
    atomic_write_text(out / "run.md", run_summary(info))
    print(write_table(args.table, out))
    print(f"[reproduce] {n} metrics files, {info['seconds']} s -> {out}")


if __name__ == "__main__":
    main()
