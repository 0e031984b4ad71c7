"""Kill and resume: the progress CSV has each iteration exactly once; a failed sweep job is recorded
and the sweep goes on."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from src.rl.checkpoints import list_checkpoints
from src.rl.logger import RunLogger

REPO = Path(__file__).resolve().parents[1]


def iterations(csv_path: Path) -> list[int]:
    with csv_path.open(newline="") as f:
        return [int(r["iteration"]) for r in csv.DictReader(f)]


def stats(it: int, episode: bool = False) -> dict:
    row = {"total_steps": 10 * it, "right/reward": -1.0 / it}
    if episode:
        row["right/episode/success"] = 0.5
    return row


def log_rows(run_dir: Path, its, start: int = 0, **kw) -> RunLogger:
    log = RunLogger(run_dir, "none", prefix="phase1", total=10, start_iteration=start, **kw)
    for it in its:
        log.log(it, stats(it, episode=it >= 3))
    log.close()
    return log


def test_resume_drops_the_rows_after_the_checkpoint(tmp_path):
    log_rows(tmp_path, range(1, 7))  # killed after iteration 6, last checkpoint at 4
    log_rows(tmp_path, range(5, 11), start=4)
    csv_path = tmp_path / "progress_phase1.csv"
    assert iterations(csv_path) == list(range(1, 11))
    rows = list(csv.DictReader(csv_path.open()))
    assert rows[0]["right/episode/success"] == "" and rows[5]["right/episode/success"] == "0.5"  # widened header kept


def test_a_row_cut_by_a_kill_is_dropped_and_does_not_swallow_the_next(tmp_path):
    log_rows(tmp_path, range(1, 5))
    csv_path = tmp_path / "progress_phase1.csv"
    with csv_path.open("a") as f:
        f.write("5,50,-0.2")  # a kill in the middle of appending iteration 5
    log_rows(tmp_path, range(5, 7), start=4)
    assert iterations(csv_path) == [1, 2, 3, 4, 5, 6]
    assert not list(tmp_path.glob("*.tmp"))  # the rewrites were atomic (temp file renamed into place)


def test_duplicates_from_older_runs_are_repaired_and_a_fresh_start_clears_the_file(tmp_path):
    log_rows(tmp_path, range(1, 5))
    csv_path = tmp_path / "progress_phase1.csv"
    lines = csv_path.read_text().splitlines()
    csv_path.write_text("\n".join([*lines, *lines[3:]]) + "\n")  # iterations 3 and 4 twice
    log_rows(tmp_path, [5], start=4)
    assert iterations(csv_path) == [1, 2, 3, 4, 5]
    log_rows(tmp_path, [1], start=0)  # no checkpoint: the run starts over
    assert iterations(csv_path) == [1]


def test_the_logger_line_shows_elapsed_and_eta(tmp_path, capsys):
    log_rows(tmp_path, [1, 2], log_interval=1)
    out = capsys.readouterr().out
    assert "[phase1] it 2/10 |" in out and " elapsed, ETA " in out


def _train(run_dir: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "src.train",
        "experiment=smoke",
        "train.iterations=12",
        "train.save_interval=4",
        f"hydra.run.dir={run_dir}",
        *extra,
    ]


@pytest.mark.slow
@pytest.mark.parametrize("kill_after", [5, 8])  # between two checkpoints, and at one
def test_kill_9_then_resume_leaves_one_row_per_iteration(tmp_path, kill_after):
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(_train(run_dir), cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        for line in proc.stdout:
            if f"it {kill_after}/12" in line:
                os.kill(proc.pid, signal.SIGKILL)
                break
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    csv_path = run_dir / "progress_phase1.csv"
    killed_rows = iterations(csv_path)
    saved = [it for it, _ in list_checkpoints(run_dir / "phase1")]
    assert killed_rows[-1] >= kill_after and saved and saved[-1] <= killed_rows[-1]
    if kill_after % 4:
        assert killed_rows[-1] > saved[-1]  # rows past the last checkpoint: the case being tested

    resumed = subprocess.run(_train(run_dir), cwd=REPO, capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stdout[-2000:] + resumed.stderr[-2000:]
    assert f"resuming from {run_dir}/phase1/checkpoints/model_{saved[-1]:06d} (iteration {saved[-1]})" in resumed.stdout
    assert killed_rows[-1] - saved[-1] <= 4  # lost at most one save interval
    assert iterations(csv_path) == list(range(1, 13))


@pytest.mark.slow
def test_a_failed_sweep_job_is_recorded_and_the_sweep_goes_on(tmp_path):
    sweep = tmp_path / "sweep"
    # job #0 cannot run (no env count), job #1 can: #1 must still run.
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "src.train",
            "-m",
            "experiment=smoke",
            "train.iterations=1",
            "sim.num_envs=-3,1",
            f"hydra.sweep.dir={sweep}",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 1, proc.stderr
    failed = sweep / "experiment=smoke,sim.num_envs=-3,train.iterations=1"
    done = sweep / "experiment=smoke,sim.num_envs=1,train.iterations=1"
    error = (failed / "error.txt").read_text()
    assert error.startswith("sim.num_envs=-3 must be an integer >= 1") and "Traceback" in error  # the file has it all
    assert [it for it, _ in list_checkpoints(done / "phase1")] == [1] and not (done / "error.txt").exists()
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("[multirun] 1 job(s) failed: #0 (") and str(failed / "error.txt") in last
    assert "Traceback" not in proc.stderr
