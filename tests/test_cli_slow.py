"""The entry points as a user runs them (subprocesses, Hydra run dirs kept in tmp)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from src.eval.protocols import PROTOCOLS

REPO = Path(__file__).resolve().parents[1]


def run(*args, cwd=REPO):
    proc = subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


@pytest.mark.slow
def test_train_then_evaluate_cli_writes_metrics(tmp_path):
    run_dir = tmp_path / "run"
    out = run(
        "src.train",
        "experiment=smoke",
        "task.episode_length=30",
        "eval.after_train=true",
        "eval.target_angles=[0.5,1.0]",
        "eval.max_references=1",
        f"hydra.run.dir={run_dir}",
    )
    assert "[eval]" in out
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert set(PROTOCOLS["articulate"].metric_keys) <= set(metrics) and metrics["n_trials"] == 2
    assert 0.0 <= metrics["suc_a"] <= 1.0 and metrics["aae"] >= 0.0
    assert "suc_g" not in metrics  # not defined by the articulation protocol
    assert (run_dir / ".hydra" / "config.yaml").is_file() and (run_dir / "git.json").is_file()

    eval_dir = tmp_path / "eval"
    run(
        "src.evaluate",
        f"checkpoint={run_dir}/phase1",
        "experiment=smoke",
        "task.episode_length=30",
        "eval.target_angles=[0.75]",
        "eval.max_references=1",
        "eval.stochastic=true",
        f"hydra.run.dir={eval_dir}",
    )
    again = json.loads((eval_dir / "metrics.json").read_text())
    assert again["n_trials"] == 1 and len((eval_dir / "trials.csv").read_text().splitlines()) == 2
    assert metrics["actions"] == "deterministic" and again["actions"] == "stochastic"


@pytest.mark.slow
def test_bench_prints_json(tmp_path):
    out = run(
        "src.bench",
        "bench.steps=30",
        "bench.repeats=1",
        "bench.rollout_steps=10",
        "bench.train_iterations=1",
        f"hydra.run.dir={tmp_path}",
    )
    result = json.loads((tmp_path / "bench.json").read_text())
    assert {"env_steps_per_s", "raw_steps_per_s", "overhead_ratio", "num_envs", "backend"} <= set(result)
    assert result["raw_steps_per_s"] >= result["env_steps_per_s"] > 0
    # Inference and training add work to every env step, so they cannot be faster than raw PhysX.
    assert result["raw_steps_per_s"] > result["inference_steps_per_s"] > 0
    assert result["raw_steps_per_s"] > result["train_steps_per_s"] > 0
    assert 0.0 < result["train_update_share"] < 1.0
    assert '"overhead_ratio"' in out
    rows = (tmp_path / "bench.csv").read_text().splitlines()
    assert len(rows) == 2 and "train_steps_per_s" in rows[0]


def test_bench_rejects_an_unknown_measure(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "src.bench", "bench.measure=[env,physics]", f"hydra.run.dir={tmp_path}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode != 0 and "bench.measure" in proc.stderr and "physics" in proc.stderr


@pytest.mark.slow
def test_phase2_without_init_from_fails_with_the_fix(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "src.train", "curriculum=phase2", f"hydra.run.dir={tmp_path}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode != 0
    assert "train.init_from" in proc.stderr + proc.stdout


@pytest.mark.slow
def test_bench_compare_runs_both_trees_and_prints_their_ratio():
    """scripts/bench_compare.py builds the base commit in a temporary worktree, benchmarks both trees
    and prints the ratio of each figure; the worktree is gone afterwards."""
    before = subprocess.run(["git", "worktree", "list"], cwd=REPO, capture_output=True, text=True).stdout
    proc = subprocess.run(
        [
            sys.executable,
            "scripts/bench_compare.py",
            "--base",
            "HEAD",
            "--rounds",
            "1",
            "--",
            "bench.measure=[env]",
            "bench.steps=20",
            "bench.repeats=1",
            "sim.compile=false",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert [r["tree"] for r in rows] == ["base", "this"] and all(r["env_steps_per_s"] > 0 for r in rows)
    assert re.search(r"^env_steps_per_s\s+[\d.]+\s+[\d.]+\s+[\d.]+$", proc.stdout, re.MULTILINE)
    after = subprocess.run(["git", "worktree", "list"], cwd=REPO, capture_output=True, text=True).stdout
    assert after == before
