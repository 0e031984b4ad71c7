"""scripts/gpu_check.sh and its helpers on a machine without a GPU: the plan, the early exits, what
comes back in $OUT, the report, and the per-measure lines that a timeout keeps."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import torch

from tests.conftest import compose_cfg, load_script

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "scripts" / "gpu_check.sh"
#: The check must fit one device call of 10 minutes with room for the machine's own start-up.
BUDGET_LIMIT_S = 570
#: Files a device call brings back from $OUT.
MAX_FILES = 8


def run_check(tmp_path, *args, **env):
    full_env = {k: v for k, v in os.environ.items() if not k.startswith("GPU_")}
    full_env.update({"OUT": str(tmp_path / "out"), "PYTHON": sys.executable, **env})
    return subprocess.run(
        ["bash", str(SCRIPT), *args], cwd=REPO, env=full_env, capture_output=True, text=True, timeout=900
    )


def plan(stdout: str) -> dict[str, int]:
    return {name: int(b) for name, b in re.findall(r"^step (\S+)\s+budget\s+(\d+)s", stdout, re.M)}


def test_dry_run_starts_with_the_fail_fast_step_and_fits_the_call(tmp_path):
    proc = run_check(tmp_path, "--dry-run")
    assert proc.returncode == 0, proc.stderr
    steps = plan(proc.stdout)
    assert list(steps)[:2] == ["first", "versions"] and steps["first"] <= 30
    assert proc.stdout.index("setup install") < proc.stdout.index("step first")  # only the wheels before it
    physx = ["pytest", "bench-1h-1024", "bench-1h-4096", "bench-2h-1024", "bench-2h-4096"]
    cuda = ["learners", "step-math"]
    assert list(steps)[2:] == physx + cuda
    setup = int(re.search(r"^setup install\s+budget\s+(\d+)s", proc.stdout, re.M).group(1))
    common = setup + steps["first"] + steps["versions"]
    totals = re.search(r"total budget: PhysX path (\d+)s, CUDA-only path (\d+)s", proc.stdout)
    assert int(totals.group(1)) == common + sum(steps[s] for s in physx) <= BUDGET_LIMIT_S
    assert int(totals.group(2)) == common + sum(steps[s] for s in cuda) <= BUDGET_LIMIT_S
    files = re.search(r"^files in \$OUT \(at most (\d+)\): (.*)$", proc.stdout, re.M)
    assert int(files.group(1)) == len(files.group(2).split()) <= MAX_FILES
    assert re.search(r"-m pytest -q -s .*-m gpu tests/test_gpu.py", proc.stdout)  # -s: PhysX's warnings reach the log
    # Each row its own process, all into one CSV and one JSON-lines file.
    for label, k in (("1h", 1024), ("1h", 4096), ("2h", 1024), ("2h", 4096)):
        line = next(ln for ln in proc.stdout.splitlines() if ln.startswith(f"step bench-{label}-{k} "))
        assert (
            f"sim.num_envs={k} " in line and "bench.csv=" in line and re.search(r"bench\.jsonl=\S+/out/measures", line)
        )
        which = (
            "bench.hands=[right,left] bench.fix_base=false bench.object=null"
            if label == "2h"
            else "bench.hands=[right] bench.fix_base=true bench.object=box"
        )
        assert which in line
    assert "sim=cpu sim.num_envs=8 sim.device=cuda" in proc.stdout  # the learners on CUDA, CPU envs
    assert re.search(r"step_math_bench\.py --device cuda --envs 1024 4096 --modes eager compiled", proc.stdout)
    assert not (tmp_path / "out").exists()  # nothing was run or written


def test_dry_run_budget_follows_the_knobs(tmp_path):
    proc = run_check(tmp_path, "--dry-run", GPU_BENCH_ENVS="64", GPU_TIMEOUT_BENCH_2H_64="30", GPU_TIMEOUT_FIRST="20")
    assert proc.returncode == 0
    steps = plan(proc.stdout)
    assert steps["bench-2h-64"] == 30 and steps["bench-1h-64"] == 90 and "bench-1h-4096" not in steps
    assert steps["first"] == 20
    assert run_check(tmp_path, "--dry-run", GPU_CHECK_PATH="sideways").returncode == 2


def test_no_wheels_stops_at_the_setup_with_exit_3(tmp_path):
    proc = run_check(tmp_path, GPU_WHL_DIR=str(tmp_path / "none"))
    assert proc.returncode == 3
    out = tmp_path / "out"
    summary = (out / "summary.txt").read_text()
    assert re.search(r"setup\s+FAIL\(3\).*no wheels", summary) and "exit 3" in summary
    assert len(list(out.iterdir())) <= MAX_FILES
    assert "no wheels" in tarred_log(out, "setup.log")


def tarred_log(out: Path, name: str) -> str:
    import tarfile

    with tarfile.open(out / "logs.tgz") as tar:
        return tar.extractfile(f"logs/{name}").read().decode()


def tiny_wheel(folder: Path) -> Path:
    folder.mkdir()
    path = folder / "gpucheckdemo-0.1-py3-none-any.whl"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("gpucheckdemo/__init__.py", "")
        z.writestr("gpucheckdemo-0.1.dist-info/METADATA", "Metadata-Version: 2.1\nName: gpucheckdemo\nVersion: 0.1\n")
        z.writestr(
            "gpucheckdemo-0.1.dist-info/WHEEL",
            "Wheel-Version: 1.0\nGenerator: test\nRoot-Is-Purelib: true\nTag: py3-none-any\n",
        )
        z.writestr("gpucheckdemo-0.1.dist-info/RECORD", "")
    return path


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the no-CUDA exit; this machine has CUDA")
def test_without_cuda_the_first_step_stops_the_check_with_exit_2(tmp_path):
    tiny_wheel(tmp_path / "whl")
    proc = run_check(
        tmp_path, GPU_WHL_DIR=str(tmp_path / "whl"), GPU_SITE=str(tmp_path / "site"), GPU_TIMEOUT_VERSIONS="60"
    )
    assert proc.returncode == 2, (proc.stdout + proc.stderr)[-2000:]
    out = tmp_path / "out"
    assert (tmp_path / "site" / "gpucheckdemo" / "__init__.py").exists()
    summary = (out / "summary.txt").read_text()
    assert re.search(r"setup\s+ok", summary) and re.search(r"first\s+FAIL\(10\)", summary)
    assert "pytest" not in summary and "bench" not in summary  # stopped: nothing ran after the first step
    assert "torch.cuda" in tarred_log(out, "versions.log")
    assert len(list(out.iterdir())) <= MAX_FILES


# ------------------------------------------------------------------ the first step itself
def test_first_step_without_the_physx_gpu_library_says_so_with_exit_11(tmp_path, monkeypatch, capsys):
    first = load_script("gpu_first")
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "get_device_name", lambda *a: "Fake GPU")
    monkeypatch.setattr(first, "driver_library", lambda: "libcuda.so")
    assert first.main(["--jsonl", str(tmp_path / "m.jsonl")]) == 11
    line = json.loads((tmp_path / "m.jsonl").read_text())
    assert line["measure"] == "first" and not line["ok"] and line["failed"] == "library"
    assert "python -m src.prepare physx_gpu=true" in line["error"] and "none was carried" in line["error"]
    assert "first: cuda       ok" in capsys.readouterr().out


def test_first_step_reports_where_the_env_failed_with_exit_13(tmp_path, monkeypatch):
    """GPU PhysX 'enabled' by a stand-in: the env build on physx_cuda then fails on this CPU machine."""
    first = load_script("gpu_first")
    from src.envs import physx_gpu

    monkeypatch.setenv("HOME", str(tmp_path))
    lib = physx_gpu.library()
    lib.folder.mkdir(parents=True)
    lib.path.write_bytes(b"\x7fELF")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "get_device_name", lambda *a: "Fake GPU")
    monkeypatch.setattr(first, "driver_library", lambda: "libcuda.so")
    monkeypatch.setattr(physx_gpu, "enable_gpu", lambda lib=None: None)
    monkeypatch.setattr(physx_gpu, "prepare_gpu_backend", lambda *a, **k: None)
    assert first.main(["--jsonl", str(tmp_path / "m.jsonl")]) == 13
    line = json.loads((tmp_path / "m.jsonl").read_text())
    assert line["failed"] == "build" and line["error"] and line["library_s"] >= 0


# ------------------------------------------------------------------ the measures a timeout keeps
def test_benchmark_emits_each_measure_as_it_finishes(monkeypatch):
    """A run that dies in `train` has already printed its build, reset and env figures."""
    import src.bench as bench

    def broken(*a, **k):
        raise RuntimeError("killed in train")

    monkeypatch.setattr(bench, "measure_train", broken)
    cfg = compose_cfg(
        [
            "bench.measure=[env,train]",
            "bench.steps=2",
            "bench.repeats=1",
            "bench.rollout_steps=2",
            "bench.train_iterations=1",
        ],
        config_name="bench",
    )
    lines = []
    with pytest.raises(RuntimeError, match="killed in train"):
        bench.run_benchmark(cfg, emit=lines.append)
    assert [ln["measure"] for ln in lines] == ["build", "first_reset", "env"]
    assert lines[0]["build_s"] > 0 and lines[2]["env_steps_per_s"] > 0
    assert all(ln["num_envs"] == 1 and ln["hands"] == ["right"] and ln["backend"] == "physx_cpu" for ln in lines)


def test_step_math_bench_emits_a_line_per_mode_and_size(tmp_path):
    step_math = load_script("step_math_bench")
    jsonl = tmp_path / "m.jsonl"
    assert (
        step_math.main(
            [
                "--device",
                "cpu",
                "--envs",
                "3",
                "5",
                "--modes",
                "eager",
                "--calls",
                "1",
                "--hands",
                "right",
                "left",
                "--free-base",
                "--jsonl",
                str(jsonl),
            ]
        )
        == 0
    )
    lines = [json.loads(t) for t in jsonl.read_text().splitlines()]
    assert [(ln["mode"], ln["num_envs"]) for ln in lines] == [("eager", 3), ("eager", 5)]
    assert all(
        ln["step_math_us"] > 0
        and ln["action_math_us"] > 0
        and ln["hands"] == ["right", "left"]
        and ln["fix_base"] is False
        for ln in lines
    )


# ------------------------------------------------------------------ the report
PHYSX_LINES = [
    "[2026-12-16 14:00:01.123] [SAPIEN] [warning] Contact buffer overflow detected, please increase its size in the scene desc!",
    "[SAPIEN] [warning] Patch buffer overflow detected, please increase its size in the scene desc!",
    "PxGpuDynamicsMemoryConfig::foundLostPairsCapacity to 33554432, otherwise, the simulation will miss interactions",
    "PhysX Internal CUDA error. Simulation can not continue! Error code 700!",
    "[SAPIEN] [error] fail to launch kernel",
]


def test_report_lists_overflow_and_fatal_lines_and_falls_back_to_the_json_lines(tmp_path):
    out, logs = tmp_path / "out", tmp_path / "logs"
    out.mkdir()
    logs.mkdir()
    (out / "bench.csv").write_text(
        "task,object,hands,fix_base,backend,compile,num_envs,workers,device,learner_device,"
        'build_s,env_steps_per_s\narticulate,box,"[""right""]",True,physx_cuda,False,1024,1,'
        "H100,cuda,3.5,51234.5\n"
    )
    run = {
        "task": "articulate",
        "object": "box+laptop",
        "hands": ["right", "left"],
        "fix_base": False,
        "backend": "physx_cuda",
        "compile": False,
        "num_envs": 4096,
        "workers": 1,
        "device": "H100",
        "learner_device": "cuda",
    }
    measures = [
        {"measure": "first", "ok": True, "failed": None, "error": None, "build_s": 2.0},
        {"measure": "build", **run, "build_s": 41.25},
        {"measure": "first_reset", **run, "first_reset_s": 2.5},
        {
            "measure": "build",
            **{**run, "num_envs": 1024, "hands": ["right"], "fix_base": True, "object": "box"},
            "build_s": 3.5,
        },  # the finished run's lines: its CSV row stands for them
        {
            "measure": "step_math",
            "mode": "compiled",
            "num_envs": 4096,
            "hands": ["right", "left"],
            "device": "H100",
            "step_math_us": 210.0,
            "action_math_us": 40.0,
            "rows_per_s": 19500000,
            "compile_s": 31.0,
            "max_obs_diff": 1e-6,
        },
    ]
    (out / "measures.jsonl").write_text("".join(json.dumps(m) + "\n" for m in measures) + '{"measure": "env", "tas')
    (logs / "bench-2h-4096.log").write_text("building\n" + "\n".join(PHYSX_LINES) + "\n")
    (logs / "pytest.log").write_text("6 passed in 80s\n")
    (logs / "gpu_check.log").write_text("\n".join(PHYSX_LINES) + "\n")  # repeats the steps' output: not counted
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "gpu_report.py"), str(out), str(logs)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    report = (out / "report.txt").read_text()
    assert report.startswith("first step: ok")
    rows = [ln for ln in report.splitlines() if re.match(r"^\d+ \| ", ln)]
    assert rows[0].startswith("1024 | right | True | box | physx_cuda | cuda | 3.5 | - | 5.123e+04")
    assert rows[1].startswith("4096 | right+left | False | 2 objects | physx_cuda | cuda | 41.25 | 2.5")
    assert rows[1].endswith("partial: stopped after first_reset")
    assert len(rows) == 2 and "\ncompiled | 4096 | right+left | 210 | 40 | 1.95e+07 | 31 | 1e-06\n" in report
    assert "bench-2h-4096.log: 3 overflow, 2 fatal" in report and "pytest.log: 0 overflow, 0 fatal" in report
    physx = (out / "physx.txt").read_text().splitlines()
    assert len(physx) == 5 and physx[0].startswith("bench-2h-4096.log:2: [overflow] ")
    assert physx[3].startswith("bench-2h-4096.log:5: [fatal] PhysX Internal CUDA error")
    assert "[fatal] [SAPIEN] [error] fail to launch kernel" in physx[4]
    assert "PhysX messages: 3 overflow, 2 fatal" in proc.stdout


# ------------------------------------------------------------------ end to end on the CPU
@pytest.mark.slow
@pytest.mark.skipif(torch.cuda.is_available(), reason="forces the GPU steps onto the CPU; this machine has CUDA")
def test_forced_run_on_the_cpu_runs_both_paths_and_returns_at_most_8_files(tmp_path):
    """GPU_CHECK_FORCE=1, both paths, every step pointed at the CPU: the real run's files, end to end."""
    tiny_wheel(tmp_path / "whl")
    proc = run_check(
        tmp_path,
        GPU_WHL_DIR=str(tmp_path / "whl"),
        GPU_SITE=str(tmp_path / "site"),
        GPU_CHECK_FORCE="1",
        GPU_CHECK_PATH="both",
        GPU_BENCH_ENVS="1",
        GPU_CHECK_DEVICE="cpu",
        GPU_LEARNER_WORKERS="1",
        GPU_STEP_MATH_ENVS="4",
        GPU_STEP_MATH_MODES="eager",
        GPU_CHECK_DEADLINE="1200",
        GPU_TIMEOUT_VERSIONS="120",
        GPU_TIMEOUT_PYTEST="300",
        GPU_TIMEOUT_BENCH_1H_1="200",
        GPU_TIMEOUT_BENCH_2H_1="300",
        GPU_TIMEOUT_LEARNERS="200",
        GPU_TIMEOUT_STEP_MATH="200",
        GPU_BENCH_EXTRA="sim.backend=physx_cpu sim.device=cpu bench.steps=3 bench.rollout_steps=3",
    )
    out = tmp_path / "out"
    summary = (out / "summary.txt").read_text()
    assert proc.returncode == 1, summary  # the first step failed (no CUDA), pytest skipped every test
    for name in ("bench-1h-1", "bench-2h-1", "learners", "step-math"):
        assert re.search(rf"^{name}\s+ok", summary, re.M), summary
    assert re.search(r"^pytest\s+SKIPPED", summary, re.M) and re.search(r"^first\s+FAIL\(10\)", summary, re.M)
    files = {p.name for p in out.iterdir()}
    assert len(files) <= MAX_FILES and "current.log" not in files
    assert files >= {"summary.txt", "measures.jsonl", "report.txt", "physx.txt", "bench.csv", "logs.tgz"}
    measures = [json.loads(t) for t in (out / "measures.jsonl").read_text().splitlines()]
    assert {m["measure"] for m in measures} >= {
        "build",
        "first_reset",
        "env",
        "physx",
        "train",
        "inference",
        "step_math",
    }
    report = (out / "report.txt").read_text()
    assert re.search(r"^1 \| right\+left \| False \| 8 objects \| physx_cpu \| cpu", report, re.M), report
    assert (out / "physx.txt").read_text() == "none\n"
    import tarfile

    with tarfile.open(out / "logs.tgz") as tar:
        logs = {Path(m.name).name for m in tar.getmembers()}
    assert logs >= {
        "setup.log",
        "first.log",
        "versions.log",
        "pytest.log",
        "bench-1h-1.log",
        "bench-2h-1.log",
        "learners.log",
        "step-math.log",
        "gpu_check.log",
    }


@pytest.mark.slow
def test_the_dry_runs_benchmark_commands_run_here_on_the_cpu_backend(tmp_path):
    """The benchmark overrides of both rows, with sim=cpu and one env, give a complete row."""
    from src.bench import run_benchmark

    proc = run_check(tmp_path, "--dry-run", GPU_BENCH_ENVS="256")
    for name in ("bench-1h-256", "bench-2h-256"):
        line = next(ln for ln in proc.stdout.splitlines() if ln.startswith(f"step {name} "))
        overrides = line.split("-m src.bench", 1)[1].split()
        cpu = [
            "sim=cpu" if o == "sim=gpu" else "sim.num_envs=1" if o.startswith("sim.num_envs=") else o
            for o in overrides
            if not o.startswith(("hydra.", "bench.csv=", "bench.jsonl="))
        ]
        row = run_benchmark(compose_cfg(cpu + ["bench.steps=3"], config_name="bench"))
        for key in (
            "build_s",
            "first_reset_s",
            "env_steps_per_s",
            "raw_steps_per_s",
            "physx_steps_per_s",
            "train_steps_per_s",
        ):
            assert row[key] > 0, (name, key)


def test_the_commands_in_docs_gpu_compose():
    """Every ``python -m src.train|src.bench`` line in docs/gpu.md is a valid Hydra command line."""
    text = (REPO / "docs" / "gpu.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
    commands = [ln.split("#")[0].split() for b in blocks for ln in b.splitlines() if ln.startswith("python -m src.")]
    assert len(commands) >= 3
    for words in commands:
        entry, overrides = words[2], words[3:]
        if entry == "src.prepare":
            cfg = compose_cfg(overrides, config_name="prepare")
            assert cfg.physx_gpu or cfg.physx_gpu_lib
            continue
        cfg = compose_cfg(overrides, config_name={"src.train": "config", "src.bench": "bench"}[entry])
        assert str(cfg.sim.backend) == "physx_cuda"


def test_docs_show_the_dry_run_as_it_prints():
    """docs/gpu.md quotes `bash scripts/gpu_check.sh --dry-run` verbatim (default knobs, OUT unset)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("GPU_") and k != "OUT"}
    proc = subprocess.run(
        ["bash", str(SCRIPT), "--dry-run"], cwd=REPO, env=env, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0 and proc.stdout in (REPO / "docs" / "gpu.md").read_text()
