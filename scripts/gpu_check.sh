#!/usr/bin/env bash
# One-shot GPU check, run ON the GPU machine from the repo root (no network there):
#   install the carried wheels (.whl/, from scripts/fetch_gpu_wheels.sh), print versions and
#   nvidia-smi, run the GPU tests and the GPU benchmark (optionally a short training run), and
#   write the results to ${OUT:-gpu_results}/ — flat, at most 7 files:
#     gpu_check.log  everything this script printed        summary.txt  one line per step
#     pytest.log     pytest -m gpu                          bench.log    src.bench output
#     bench.csv      one row per sim.num_envs               bench.json   the same rows as JSON
#     train.log      only with GPU_CHECK_TRAIN=1
# Each step has its own timeout and a failing step does not stop the next; the exit status is 0
# when all ran and passed, 1 when one failed or timed out, 2 when there is no CUDA device (GPU
# steps skipped), 3 when the wheels did not install.
#
# Knobs (environment):
#   GPU_BENCH_SCALING   sim.num_envs list for the benchmark (default 256,1024,4096)
#   GPU_BENCH_EXTRA     more src.bench overrides, e.g. "bench.steps=100 bench.repeats=1"
#   GPU_CHECK_TRAIN=1   also run the smoke training on the GPU
#   GPU_TIMEOUT_PYTEST / GPU_TIMEOUT_BENCH / GPU_TIMEOUT_TRAIN   per-step seconds (120 / 240 / 60)
#   GPU_WHL_DIR (.whl), GPU_SITE (/tmp/site), PYTHON (python3)
#   GPU_CHECK_FORCE=1   run the GPU steps even without a CUDA device (to test this script itself)
# The whole script stays under 8 minutes with the default timeouts.

OUT=${OUT:-gpu_results}
mkdir -p "$OUT" && OUT=$(cd "$OUT" && pwd) || exit 3
GPU_BENCH_SCALING=${GPU_BENCH_SCALING:-256,1024,4096}
WORK=/tmp/gpu_check            # Hydra run dirs (many small files) live here, not under $OUT
read -r -a BENCH_EXTRA <<< "${GPU_BENCH_EXTRA:-}"   # split on spaces, no globbing of [..]
# The benchmark's overrides, in one place (bench.json is copied from the run dir afterwards).
BENCH_OVERRIDES=(sim=gpu "bench.scaling=[${GPU_BENCH_SCALING}]" "bench.csv=${OUT}/bench.csv"
                 "hydra.run.dir=${WORK}/bench_run" "${BENCH_EXTRA[@]}")
TRAIN_OVERRIDES=(experiment=smoke sim=gpu logger=none "hydra.run.dir=${WORK}/train_run")
T_PYTEST=${GPU_TIMEOUT_PYTEST:-120}
T_BENCH=${GPU_TIMEOUT_BENCH:-240}
T_TRAIN=${GPU_TIMEOUT_TRAIN:-60}
WHL=${GPU_WHL_DIR:-.whl}
SITE=${GPU_SITE:-/tmp/site}
PY=${PYTHON:-python3}

set -u -o pipefail
cd "$(dirname "$0")/.." || exit 3
mkdir -p "$WORK" || exit 3
rm -f "$OUT"/{gpu_check.log,summary.txt,pytest.log,bench.log,bench.csv,bench.json,train.log}
exec > >(tee -a "$OUT/gpu_check.log") 2>&1
TEE_PID=$!

export PYTHONUNBUFFERED=1 HYDRA_FULL_ERROR=1 PYTHONDONTWRITEBYTECODE=1
T0=$SECONDS
SUMMARY=()
FAILED=0
note() { SUMMARY+=("$(printf '%-8s %-8s %5ss  %s' "$1" "$2" "$3" "$4")"); }
banner() { echo; echo "=== $* ($(date -u +%H:%M:%S), +$((SECONDS - T0))s)"; }

finish() {
  banner "summary"
  { printf '%s\n' "${SUMMARY[@]}"; echo "total $((SECONDS - T0))s, exit $1"; } | tee "$OUT/summary.txt"
  exec >&- 2>&-
  wait "$TEE_PID" 2>/dev/null   # let tee write the end of gpu_check.log before we return
  exit "$1"
}

# ------------------------------------------------------------------ install
banner "install $WHL/*.whl -> $SITE"
shopt -s nullglob
wheels=("$WHL"/*.whl)
shopt -u nullglob
if [[ ${#wheels[@]} -eq 0 ]]; then
  echo "gpu_check: no wheels in $WHL/ (run scripts/fetch_gpu_wheels.sh here first and carry .whl)"
  note install FAIL 0 "no wheels"; finish 3
fi
t=$SECONDS
if ! "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
     --target "$SITE" "${wheels[@]}"; then
  echo "gpu_check: pip could not install the wheels into $SITE (wrong Python version for the cp wheels?)"
  note install FAIL $((SECONDS - t)) "pip install"; finish 3
fi
note install ok $((SECONDS - t)) "${#wheels[@]} wheels"
export PYTHONPATH="$SITE:$PWD${PYTHONPATH:+:$PYTHONPATH}"

# ------------------------------------------------------------------ versions
banner "versions"
uname -a
(git rev-parse HEAD 2>/dev/null && git status --short 2>/dev/null | head -20) || echo "(no git here)"
"$PY" - <<'EOF'
import importlib, importlib.metadata as md, platform, sys
print("python", platform.python_version(), sys.executable)
for dist, mod in [("torch", "torch"), ("numpy", "numpy"), ("scipy", "scipy"), ("sapien", "sapien"),
                  ("mani-skill", "mani_skill"), ("rsl-rl-lib", "rsl_rl"), ("gymnasium", "gymnasium"),
                  ("tensordict", "tensordict"), ("hydra-core", "hydra"), ("omegaconf", "omegaconf"),
                  ("trimesh", "trimesh"), ("manifold3d", "manifold3d"), ("nvidia-ml-py", "pynvml")]:
    try:
        v = md.version(dist)
        m = importlib.import_module(mod)
        print(f"  {dist:14s} {v:14s} {getattr(m, '__file__', '')}")
    except Exception as e:  # report, keep going: the steps below show what it breaks
        print(f"  {dist:14s} MISSING/BROKEN: {type(e).__name__}: {e}")
try:
    import src.envs  # noqa: F401  (what every step imports first: mani_skill, sapien, our envs)
    print("  import src.envs: ok")
except Exception as e:
    print(f"  import src.envs FAILED: {type(e).__name__}: {e}")
import torch
print("torch.cuda", torch.version.cuda, "available", torch.cuda.is_available(), "devices", torch.cuda.device_count())
if torch.cuda.is_available():
    p = torch.cuda.get_device_properties(0)
    print(f"  {p.name}, {p.total_memory / 2**30:.1f} GiB, {p.multi_processor_count} SMs")
EOF
if command -v nvidia-smi >/dev/null; then
  nvidia-smi || true
else
  echo "(nvidia-smi not found)"
fi
ldconfig -p 2>/dev/null | grep -q libvulkan && echo "libvulkan: found" || echo "libvulkan: not found (fine: render_backend=none)"

if ! "$PY" -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)" 2>/dev/null; then
  echo
  echo "gpu_check: no CUDA device (torch.cuda.is_available() is False): the GPU steps are skipped."
  if [[ ${GPU_CHECK_FORCE:-0} != 1 ]]; then
    note pytest skip 0 "no CUDA device"
    note bench skip 0 "no CUDA device"
    [[ ${GPU_CHECK_TRAIN:-0} == 1 ]] && note train skip 0 "no CUDA device"
    finish 2
  fi
  echo "gpu_check: GPU_CHECK_FORCE=1: running them anyway (expect failures)."
fi

# ------------------------------------------------------------------ steps
# step NAME TIMEOUT LOG CMD...: runs CMD under timeout, tees into $OUT/LOG, records the outcome.
step() {
  local name=$1 limit=$2 log=$3; shift 3
  banner "$name (timeout ${limit}s): $*"
  local t=$SECONDS rc
  timeout -k 5 "$limit" "$@" 2>&1 | tee "$OUT/$log"
  rc=${PIPESTATUS[0]}
  local status=ok
  if [[ $rc == 124 || $rc == 137 ]]; then status=TIMEOUT; FAILED=1
  elif [[ $name == pytest && $rc == 5 ]]; then status="FAIL(5)"; FAILED=1; log="$log (no test collected)"
  elif [[ $rc != 0 ]]; then status="FAIL($rc)"; FAILED=1
  elif [[ $name == pytest ]] && tail -1 "$OUT/$log" | grep -q skipped && ! tail -1 "$OUT/$log" | grep -q passed; then
    status=SKIPPED; FAILED=1; log="$log (every test skipped)"   # on a GPU machine that checks nothing
  fi
  note "$name" "$status" $((SECONDS - t)) "$log"
  echo "--- $name: $status in $((SECONDS - t))s"
}

# 1. GPU tests (tests/test_gpu.py once it exists; else every test marked gpu).
if [[ -f tests/test_gpu.py ]]; then
  step pytest "$T_PYTEST" pytest.log "$PY" -m pytest -q -p no:cacheprovider -m gpu tests/test_gpu.py
else
  echo "gpu_check: tests/test_gpu.py not found; running every test marked gpu"
  step pytest "$T_PYTEST" pytest.log "$PY" -m pytest -q -p no:cacheprovider -m gpu
fi

# 2. Benchmark: one row per sim.num_envs, appended to bench.csv as each finishes (so a timeout
#    keeps the rows done so far); bench.json is written at the end.
rm -rf "$WORK/bench_run"
step bench "$T_BENCH" bench.log "$PY" -m src.bench "${BENCH_OVERRIDES[@]}"
cp "$WORK/bench_run/bench.json" "$OUT/bench.json" 2>/dev/null || echo "(no bench.json: the benchmark did not finish)"

# 3. Optional short training run on the GPU.
if [[ ${GPU_CHECK_TRAIN:-0} == 1 ]]; then
  rm -rf "$WORK/train_run"
  step train "$T_TRAIN" train.log "$PY" -m src.train "${TRAIN_OVERRIDES[@]}"
fi

finish "$FAILED"
