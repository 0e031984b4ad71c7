"""scripts/gpu_check.sh on a machine without a GPU: the dry run's plan and budget, and its early exits."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "scripts" / "gpu_check.sh"
#: The check must fit one device call of 10 minutes with room for the machine's own start-up.
BUDGET_LIMIT_S = 570


def run_check(tmp_path, *args, **env):
    full_env = {**os.environ, "OUT": str(tmp_path / "out"), "PYTHON": sys.executable, **env}
    return subprocess.run(["bash", str(SCRIPT), *args], cwd=REPO, env=full_env, capture_output=True, text=True,
                          timeout=240)


def test_dry_run_lists_every_step_with_a_budget_that_fits(tmp_path):
    proc = run_check(tmp_path, "--dry-run")
    assert proc.returncode == 0, proc.stderr
    steps = dict(re.findall(r"^step (\S+)\s+budget\s+(\d+)s", proc.stdout, re.M))
    assert list(steps)[:3] == ["install", "versions", "pytest"]
    assert {"bench-256", "bench-1024", "bench-4096", "report"} <= set(steps) and list(steps)[-1] == "report"
    total = sum(int(v) for v in steps.values())
    assert f"total budget {total}s" in proc.stdout and total <= BUDGET_LIMIT_S
    # Each env count is its own benchmark process with its own env count, all into one CSV.
    for k in (256, 1024, 4096):
        assert re.search(rf"-m src\.bench .*sim\.num_envs={k} bench\.csv=\S+/out/bench\.csv", proc.stdout)
    assert re.search(r"scripts/gpu_report\.py \S+/out$", proc.stdout, re.M)
    assert not (tmp_path / "out").exists()  # nothing was run or written


def test_dry_run_budget_follows_the_knobs(tmp_path):
    proc = run_check(tmp_path, "--dry-run", GPU_BENCH_ENVS="64", GPU_TIMEOUT_BENCH_64="30", GPU_CHECK_TRAIN="1")
    assert proc.returncode == 0
    steps = dict(re.findall(r"^step (\S+)\s+budget\s+(\d+)s", proc.stdout, re.M))
    assert steps["bench-64"] == "30" and "bench-4096" not in steps and steps["train"] == "60"


def test_no_wheels_stops_at_the_install_with_exit_3(tmp_path):
    proc = run_check(tmp_path, GPU_WHL_DIR=str(tmp_path / "none"))
    assert proc.returncode == 3
    summary = (tmp_path / "out" / "summary.txt").read_text()
    assert "install" in summary and "FAIL(3)" in summary
    assert "no wheels" in (tmp_path / "out" / "gpu_check.log").read_text()


def tiny_wheel(folder: Path) -> Path:
    folder.mkdir()
    path = folder / "gpucheckdemo-0.1-py3-none-any.whl"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("gpucheckdemo/__init__.py", "")
        z.writestr("gpucheckdemo-0.1.dist-info/METADATA", "Metadata-Version: 2.1\nName: gpucheckdemo\nVersion: 0.1\n")
        z.writestr("gpucheckdemo-0.1.dist-info/WHEEL", "Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\nTag: py3-none-any\n")
        z.writestr("gpucheckdemo-0.1.dist-info/RECORD", "")
    return path


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the no-CUDA exit; this machine has CUDA")
def test_without_cuda_it_installs_prints_versions_and_exits_2(tmp_path):
    tiny_wheel(tmp_path / "whl")
    proc = run_check(tmp_path, GPU_WHL_DIR=str(tmp_path / "whl"), GPU_SITE=str(tmp_path / "site"))
    assert proc.returncode == 2, (proc.stdout + proc.stderr)[-2000:]
    out = tmp_path / "out"
    assert (tmp_path / "site" / "gpucheckdemo" / "__init__.py").exists()
    assert "torch.cuda" in (out / "versions.log").read_text()
    summary = (out / "summary.txt").read_text()
    assert re.search(r"install\s+ok", summary) and "no CUDA device" in summary


@pytest.mark.slow
def test_the_dry_runs_benchmark_command_runs_here_on_the_cpu_backend(tmp_path):
    """The benchmark overrides the check passes, with sim=cpu and one env, give a complete row."""
    from src.bench import run_benchmark
    from tests.conftest import compose_cfg

    proc = run_check(tmp_path, "--dry-run", GPU_BENCH_ENVS="256")
    line = next(ln for ln in proc.stdout.splitlines() if "-m src.bench" in ln)
    overrides = line.split("-m src.bench", 1)[1].split()
    cpu = ["sim=cpu" if o == "sim=gpu" else "sim.num_envs=1" if o.startswith("sim.num_envs=") else o
           for o in overrides if not o.startswith(("hydra.", "bench.csv="))]
    row = run_benchmark(compose_cfg(cpu, config_name="bench"))
    for key in ("build_s", "first_reset_s", "env_steps_per_s", "raw_steps_per_s", "physx_steps_per_s",
                "train_steps_per_s"):
        assert row[key] > 0, key


PHYSX_WARNINGS = [
    "[2026-12-16 14:00:01.123] [SAPIEN] [warning] Contact buffer overflow detected, please increase its size in the scene desc!",
    "[SAPIEN] [warning] Patch buffer overflow detected, please increase its size in the scene desc!",
    "PxGpuDynamicsMemoryConfig::foundLostPairsCapacity to 33554432, otherwise, the simulation will miss interactions",
]


def test_report_counts_overflow_warnings_per_env_count(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "bench.csv").write_text("num_envs,build_s,env_steps_per_s,gpu_mem_used_mib\n256,3.5,51234.5,2100\n4096,41.25,210000,9000\n")
    (out / "bench_256.log").write_text("building\n{}\n")
    (out / "bench_4096.log").write_text("building\n" + "\n".join(PHYSX_WARNINGS) + "\n{}\n")
    (out / "pytest.log").write_text("6 passed in 80s\n")
    proc = subprocess.run([sys.executable, str(REPO / "scripts" / "gpu_report.py"), str(out)], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    rows = (out / "report.txt").read_text().splitlines()
    assert rows[1].startswith("256 | 3.5 | - | 5.123e+04") and rows[1].endswith("| 0")
    assert rows[2].startswith("4096 | 41.25") and rows[2].endswith("| 3")
    overflow = (out / "overflow.txt").read_text().splitlines()
    assert len(overflow) == 3 and overflow[0].startswith("bench_4096.log:2: ")
    assert "PhysX overflow warnings: 3" in proc.stdout


@pytest.mark.slow
@pytest.mark.skipif(torch.cuda.is_available(), reason="forces the GPU steps onto the CPU backend; this machine has CUDA")
def test_forced_run_on_the_cpu_backend_writes_every_result_into_out(tmp_path):
    """GPU_CHECK_FORCE=1 and a CPU benchmark: the real run's steps, logs, CSV and report, end to end."""
    tiny_wheel(tmp_path / "whl")
    proc = run_check(tmp_path, GPU_WHL_DIR=str(tmp_path / "whl"), GPU_SITE=str(tmp_path / "site"), GPU_CHECK_FORCE="1",
                     GPU_BENCH_ENVS="1", GPU_BENCH_EXTRA="sim.backend=physx_cpu sim.device=cpu bench.steps=5")
    out = tmp_path / "out"
    summary = (out / "summary.txt").read_text()
    assert proc.returncode == 1, summary  # pytest -m gpu skipped every test: that counts as a failure
    assert re.search(r"pytest\s+SKIPPED", summary) and re.search(r"bench-1\s+ok", summary), summary
    assert re.search(r"report\s+ok", summary) and "overflow" not in summary.split("report")[-1].split("\n")[0]
    assert (out / "overflow.txt").read_text() == "none\n"
    assert (out / "report.txt").read_text().splitlines()[1].startswith("1 | ")
    assert {p.name for p in out.iterdir()} >= {"gpu_check.log", "summary.txt", "install.log", "versions.log",
                                               "pytest.log", "bench_1.log", "bench.csv", "report.txt", "overflow.txt"}


def test_the_commands_in_docs_gpu_compose():
    """Every ``python -m src.train|src.bench`` line in docs/gpu.md is a valid Hydra command line."""
    from tests.conftest import compose_cfg

    text = (REPO / "docs" / "gpu.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
    commands = [ln.split("#")[0].split() for b in blocks for ln in b.splitlines() if ln.startswith("python -m src.")]
    assert len(commands) >= 3
    for words in commands:
        entry, overrides = words[2], words[3:]
        cfg = compose_cfg(overrides, config_name={"src.train": "config", "src.bench": "bench"}[entry])
        assert str(cfg.sim.backend) == "physx_cuda"


def test_docs_show_the_dry_run_as_it_prints():
    """docs/gpu.md quotes `bash scripts/gpu_check.sh --dry-run` verbatim (default knobs, OUT unset)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("GPU_") and k != "OUT"}
    proc = subprocess.run(["bash", str(SCRIPT), "--dry-run"], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and proc.stdout in (REPO / "docs" / "gpu.md").read_text()
