#!/usr/bin/env bash
# One-shot GPU check, run ON the GPU machine from the repo root (no network there), sized to about
# 9 minutes of GPU time in all: install the carried wheels (.whl/, from scripts/fetch_gpu_wheels.sh),
# print versions and nvidia-smi, run the GPU tests, then benchmark each env count in its own
# process (scene build, env steps/s, raw PhysX steps/s, PPO training steps/s, GPU memory), grep
# PhysX's output for buffer overflows, and write everything, flat, into ${OUT:-gpu_results}/:
#   gpu_check.log  everything printed        summary.txt  one line per step, then the total
#   install.log    pip install of the wheels  versions.log  versions, nvidia-smi
#   report.txt     one row per env count     overflow.txt PhysX overflow warnings (file:line), or "none"
#   report.log     scripts/gpu_report.py's output (report.txt and the overflow lines)
#   pytest.log     pytest -m gpu             bench_<K>.log  src.bench at K envs
#   bench.csv      one row per env count, appended as each finishes (a timeout keeps the rows done)
#   train.log      only with GPU_CHECK_TRAIN=1
#
#   bash scripts/gpu_check.sh            run it
#   bash scripts/gpu_check.sh --dry-run  print each step, its command and its time budget; run nothing
#
# Each step runs under its own timeout and a failing step does not stop the next. Exit status: 0 all
# passed, 1 a step failed or timed out, 2 no CUDA device (GPU steps skipped), 3 the wheels did not
# install. PhysX only warns when a GPU contact or patch buffer overflows (and drops contacts), so
# the overflow grep is reported in summary.txt and report.txt but does not fail the check.
#
# Knobs (environment):
#   GPU_BENCH_ENVS      env counts, one benchmark process each (default "256 1024 4096")
#   GPU_BENCH_EXTRA     more src.bench overrides, e.g. "bench.steps=100"
#   GPU_CHECK_TRAIN=1   also run the smoke training (budget GPU_TIMEOUT_TRAIN, default 60 s)
#   GPU_TIMEOUT_INSTALL / _VERSIONS / _PYTEST / _TRAIN   per-step seconds (75 / 25 / 150 / 60)
#   GPU_TIMEOUT_BENCH_<K>   seconds for the benchmark at K envs (256: 60, 1024: 75, 4096: 150, others 90)
#   GPU_WHL_DIR (.whl), GPU_SITE (/tmp/site), PYTHON (python3)
#   GPU_CHECK_FORCE=1   run the GPU steps even without a CUDA device (to test this script itself)

DRY=0
for arg in "$@"; do
  case "$arg" in
    --dry-run|-n) DRY=1 ;;
    -h|--help) awk 'NR > 1 && /^#/ {sub(/^# ?/, ""); print; next} NR > 1 {exit}' "$0"; exit 0 ;;
    *) echo "gpu_check: unknown argument $arg (use --dry-run or --help)" >&2; exit 2 ;;
  esac
done

set -u -o pipefail
cd "$(dirname "$0")/.." || exit 3
OUT=${OUT:-gpu_results}
GPU_BENCH_ENVS=${GPU_BENCH_ENVS:-256 1024 4096}
read -r -a BENCH_ENVS <<< "$GPU_BENCH_ENVS"
read -r -a BENCH_EXTRA <<< "${GPU_BENCH_EXTRA:-}"   # split on spaces, no globbing of [..]
WORK=/tmp/gpu_check            # Hydra run dirs (many small files) live here, not under $OUT
T_INSTALL=${GPU_TIMEOUT_INSTALL:-75}
T_VERSIONS=${GPU_TIMEOUT_VERSIONS:-25}
T_PYTEST=${GPU_TIMEOUT_PYTEST:-150}
T_TRAIN=${GPU_TIMEOUT_TRAIN:-60}
export WHL=${GPU_WHL_DIR:-.whl} SITE=${GPU_SITE:-/tmp/site} PY=${PYTHON:-python3}
# Per env count: env (our env vs PhysX of the same trajectory), physx (PhysX alone) and train
# (1 warm-up + 2 PPO iterations of 25 steps per env); the scene build is always timed.
BENCH_COMMON=(sim=gpu "bench.measure=[env,physx,train]" bench.steps=50 bench.repeats=1 bench.rollout_steps=25
              bench.train_iterations=2)
bench_budget() {
  local var="GPU_TIMEOUT_BENCH_$1" default=90
  case "$1" in 256) default=60 ;; 1024) default=75 ;; 4096) default=150 ;; esac
  echo "${!var:-$default}"
}

if [[ $DRY == 0 ]]; then
  mkdir -p "$OUT" "$WORK" && OUT=$(cd "$OUT" && pwd) || exit 3
  rm -f "$OUT"/{gpu_check.log,summary.txt,report.txt,overflow.txt,install.log,versions.log,report.log,pytest.log,bench.csv,train.log} \
        "$OUT"/bench_*.log
  exec > >(tee -a "$OUT/gpu_check.log") 2>&1
  TEE_PID=$!
fi

export PYTHONUNBUFFERED=1 HYDRA_FULL_ERROR=1 PYTHONDONTWRITEBYTECODE=1
T0=$SECONDS
SUMMARY=()
FAILED=0
BUDGET=0
note() { SUMMARY+=("$(printf '%-12s %-10s %5ss  %s' "$1" "$2" "$3" "$4")"); }
banner() { echo; echo "=== $* ($(date -u +%H:%M:%S), +$((SECONDS - T0))s)"; }

finish() {
  if [[ $DRY == 1 ]]; then
    echo "total budget ${BUDGET}s ($((BUDGET / 60)) min $((BUDGET % 60)) s); nothing was run (--dry-run)"
    exit 0
  fi
  banner "summary"
  { printf '%s\n' "${SUMMARY[@]}"; echo "total $((SECONDS - T0))s of a ${BUDGET}s budget, exit $1"; } | tee "$OUT/summary.txt"
  exec >&- 2>&-
  wait "$TEE_PID" 2>/dev/null   # let tee write the end of gpu_check.log before we return
  exit "$1"
}

# step NAME TIMEOUT LOG CMD...: runs CMD under timeout, tees into $OUT/LOG, records the outcome.
# With --dry-run it prints what it would run and adds TIMEOUT to the budget.
STEP_RC=0
step() {
  local name=$1 limit=$2 log=$3; shift 3
  BUDGET=$((BUDGET + limit))
  if [[ $DRY == 1 ]]; then
    printf 'step %-12s budget %4ss  -> %s\n    %s\n' "$name" "$limit" "\$OUT/$log" "$*"
    STEP_RC=0; return 0
  fi
  banner "$name (timeout ${limit}s): $*"
  local t=$SECONDS rc status=ok
  if declare -F "$1" >/dev/null; then   # a function of this script: run it in a child bash
    timeout -k 5 "$limit" bash -c "$(declare -f "$1"); $*" 2>&1 | tee "$OUT/$log"
  else
    timeout -k 5 "$limit" "$@" 2>&1 | tee "$OUT/$log"
  fi
  rc=${PIPESTATUS[0]}
  STEP_RC=$rc
  if [[ $rc == 124 || $rc == 137 ]]; then status=TIMEOUT; FAILED=1
  elif [[ $name == pytest && $rc == 5 ]]; then status="FAIL(5)"; FAILED=1; log="$log (no test collected)"
  elif [[ $rc != 0 ]]; then status="FAIL($rc)"; FAILED=1
  elif [[ $name == pytest ]] && tail -1 "$OUT/$log" | grep -q skipped && ! tail -1 "$OUT/$log" | grep -q passed; then
    status=SKIPPED; FAILED=1; log="$log (every test skipped)"   # on a GPU machine that checks nothing
  fi
  note "$name" "$status" $((SECONDS - t)) "$log"
  echo "--- $name: $status in $((SECONDS - t))s"
}

install_wheels() {
  shopt -s nullglob
  local wheels=("$WHL"/*.whl)
  shopt -u nullglob
  if [[ ${#wheels[@]} -eq 0 ]]; then
    echo "gpu_check: no wheels in $WHL/ (run scripts/fetch_gpu_wheels.sh with network first and carry .whl)"
    return 3
  fi
  echo "${#wheels[@]} wheels"
  "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target "$SITE" "${wheels[@]}" \
    || { echo "gpu_check: pip could not install the wheels into $SITE (wrong Python version for the cp wheels?)"; return 3; }
}

print_versions() {
  uname -a
  (git rev-parse HEAD 2>/dev/null && git status --short 2>/dev/null | head -20) || echo "(no git here)"
  "$PY" - <<'EOF'
import importlib, importlib.metadata as md, platform, sys
print("python", platform.python_version(), sys.executable)
for dist, mod in [("torch", "torch"), ("numpy", "numpy"), ("sapien", "sapien"), ("mani-skill", "mani_skill"),
                  ("rsl-rl-lib", "rsl_rl"), ("gymnasium", "gymnasium"), ("tensordict", "tensordict"),
                  ("hydra-core", "hydra"), ("trimesh", "trimesh")]:
    try:
        print(f"  {dist:14s} {md.version(dist):14s} {getattr(importlib.import_module(mod), '__file__', '')}")
    except Exception as e:  # report, keep going: the steps below show what it breaks
        print(f"  {dist:14s} MISSING/BROKEN: {type(e).__name__}: {e}")
import torch
print("torch.cuda", torch.version.cuda, "available", torch.cuda.is_available(), "devices", torch.cuda.device_count())
if torch.cuda.is_available():
    p = torch.cuda.get_device_properties(0)
    print(f"  {p.name}, {p.total_memory / 2**30:.1f} GiB, {p.multi_processor_count} SMs")
EOF
  command -v nvidia-smi >/dev/null && nvidia-smi || echo "(nvidia-smi not found)"
}

# ------------------------------------------------------------------ the steps
[[ $DRY == 1 ]] && echo "gpu_check --dry-run: the steps, in order, each under its own timeout (seconds)"
step install "$T_INSTALL" install.log install_wheels
if [[ $DRY == 0 && $STEP_RC != 0 ]]; then finish 3; fi
export PYTHONPATH="$SITE:$PWD${PYTHONPATH:+:$PYTHONPATH}"
step versions "$T_VERSIONS" versions.log print_versions

if [[ $DRY == 0 ]] && ! "$PY" -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)" 2>/dev/null; then
  echo "gpu_check: no CUDA device (torch.cuda.is_available() is False): the GPU steps are skipped."
  if [[ ${GPU_CHECK_FORCE:-0} != 1 ]]; then
    note gpu-steps skip 0 "no CUDA device"
    finish 2
  fi
  echo "gpu_check: GPU_CHECK_FORCE=1: running them anyway (expect failures)."
fi
[[ $DRY == 1 ]] && echo "    (here: without a CUDA device the steps below are skipped, exit 2)"

step pytest "$T_PYTEST" pytest.log "$PY" -m pytest -q -p no:cacheprovider -m gpu tests/test_gpu.py

# Each env count in its own process: a crash or timeout at 4096 keeps the rows before it.
for k in "${BENCH_ENVS[@]}"; do
  [[ $DRY == 0 ]] && rm -rf "$WORK/bench_$k"
  step "bench-$k" "$(bench_budget "$k")" "bench_$k.log" "$PY" -m src.bench "${BENCH_COMMON[@]}" "sim.num_envs=$k" \
    "bench.csv=$OUT/bench.csv" "hydra.run.dir=$WORK/bench_$k" "${BENCH_EXTRA[@]}"
done

if [[ ${GPU_CHECK_TRAIN:-0} == 1 ]]; then
  [[ $DRY == 0 ]] && rm -rf "$WORK/train_run"
  step train "$T_TRAIN" train.log "$PY" -m src.train experiment=smoke sim=gpu logger=none "hydra.run.dir=$WORK/train_run"
fi

# The report: one row per env count (bench.csv) and PhysX's overflow warnings from every log.
step report 10 report.log "$PY" scripts/gpu_report.py "$OUT"
if [[ $DRY == 0 ]] && ! grep -qx none "$OUT/overflow.txt" 2>/dev/null; then
  note overflow WARN 0 "$(grep -c . "$OUT/overflow.txt" 2>/dev/null || echo '?') PhysX overflow warnings (overflow.txt)"
fi
finish "$FAILED"
