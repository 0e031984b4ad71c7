#!/usr/bin/env bash
# One-shot GPU check, run ON the GPU machine from the repo root (no network there), in one device
# call of 10 minutes: it stops starting steps at GPU_CHECK_DEADLINE (570 s) and clips each step's
# timeout to what is left. A failing first step stops the PhysX steps within 30 s.
#
#   setup    install the carried wheels (.whl/, from scripts/fetch_gpu_wheels.sh) into /tmp/site
#   first    fail fast: libcuda.so (symlinked from libcuda.so.1 when only that exists), the PhysX GPU
#            library (carried in .physx/ or GPU_PHYSX_LIB and installed, already there, or absent:
#            it says which), enable_gpu(), a 4-env env: build, reset, 2 steps, contacts
#   versions package versions, nvidia-smi
#   then, when the first step passed (GPU PhysX works): pytest -s -m gpu, and src.bench rows of one
#            hand / fixed base / the box, and of two hands / free base / 8 objects, at 1024 and 4096 envs;
#   else (no PhysX GPU library, or the first step failed): what needs only CUDA: the learners and PPO
#            update on CUDA with CPU envs (sim=cpu sim.device=cuda), and the step math on CUDA, eager
#            and compiled, at 1024 and 4096 rows of synthetic state (scripts/step_math_bench.py).
#
# At most 7 files come back in ${OUT:-gpu_results}/, each rewritten as the check goes, so a kill keeps
# what was measured:
#   summary.txt     one line per step: ok, FAIL(rc), TIMEOUT, SKIP, NO-TIME; then the total and exit
#   measures.jsonl  one JSON line per measure, appended as each finishes (first step, benchmarks, step math)
#   report.txt      tables from measures.jsonl and bench.csv; PhysX overflow and fatal lines per log
#   physx.txt       every PhysX overflow warning and fatal CUDA/PhysX error (file:line: [kind] text), or "none"
#   bench.csv       one row per finished benchmark run
#   logs.tgz        every finished step's log and gpu_check.log, refreshed after each step
#   current.log     the running step's output (removed when it ends; left by a kill)
#
#   bash scripts/gpu_check.sh            run it
#   bash scripts/gpu_check.sh --dry-run  print the plan: each step, its command and its time budget; run nothing
#
# Exit status: 0 the first step and the PhysX steps passed; 1 a step failed or timed out, or PhysX
# printed a fatal error; 2 no CUDA device; 3 the wheels did not install; 4 no PhysX GPU library (the
# CUDA-only figures were measured). PhysX overflow warnings (dropped contacts) show in summary.txt
# and report.txt but do not fail the check: raise the buffer they name (sim.gpu_memory.*).
#
# Knobs (environment):
#   GPU_CHECK_PATH     auto (default: PhysX steps if the first step passed, else the CUDA-only ones),
#                      physx, cuda, or both
#   GPU_BENCH_ENVS     env counts of the benchmark rows (default "1024 4096")
#   GPU_BENCH_EXTRA    more src.bench overrides, e.g. "bench.steps=100 sim.gpu_memory.max_rigid_patch_count=2097152"
#   GPU_PHYSX_LIB      a libPhysXGpu_64.so or linux-so.zip to install (default: the first in .physx/)
#   GPU_CHECK_DEVICE   the CUDA-only steps' device (default cuda; cpu tests this script on a CPU)
#   GPU_LEARNER_WORKERS CPU env processes of the learners step (default 8)
#   GPU_STEP_MATH_ENVS, GPU_STEP_MATH_MODES  rows and modes of the step math (default "1024 4096", "eager compiled")
#   GPU_TIMEOUT_<STEP>  seconds of a step (SETUP, FIRST, VERSIONS, PYTEST, BENCH_1H_<K>, BENCH_2H_<K>,
#                      LEARNERS, STEP_MATH); GPU_CHECK_DEADLINE (570)
#   GPU_WHL_DIR (.whl), GPU_SITE (/tmp/site), PYTHON (python3)
#   GPU_CHECK_FORCE=1  run the later steps even without a CUDA device (to test this script itself)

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
PATH_CHOICE=${GPU_CHECK_PATH:-auto}
case "$PATH_CHOICE" in auto|physx|cuda|both) ;; *) echo "gpu_check: GPU_CHECK_PATH=$PATH_CHOICE: choose auto, physx, cuda or both" >&2; exit 2 ;; esac
read -r -a BENCH_ENVS <<< "${GPU_BENCH_ENVS:-1024 4096}"
read -r -a BENCH_EXTRA <<< "${GPU_BENCH_EXTRA:-}"   # split on spaces, no globbing of [..]
read -r -a STEP_MATH_ENVS <<< "${GPU_STEP_MATH_ENVS:-1024 4096}"
read -r -a STEP_MATH_MODES <<< "${GPU_STEP_MATH_MODES:-eager compiled}"
DEVICE=${GPU_CHECK_DEVICE:-cuda}
WORKERS=${GPU_LEARNER_WORKERS:-8}
DEADLINE=${GPU_CHECK_DEADLINE:-570}
WORK=/tmp/gpu_check            # Hydra run dirs, the logs, the libcuda.so link: not under $OUT
LOGS=$WORK/logs
export WHL=${GPU_WHL_DIR:-.whl} SITE=${GPU_SITE:-/tmp/site} PY=${PYTHON:-python3}
# Each benchmark row: env (our env vs PhysX of the same trajectory), physx (PhysX alone), train
# (1 warm-up + 2 PPO iterations of 25 steps per env); the scene build is always timed.
BENCH_COMMON=(sim=gpu "bench.measure=[env,physx,train]" bench.steps=50 bench.repeats=1 bench.rollout_steps=25
              bench.train_iterations=2)
ONE_HAND=("bench.hands=[right]" bench.fix_base=true bench.object=box)
TWO_HANDS=("bench.hands=[right,left]" bench.fix_base=false bench.object=null)   # null: the 8 objects
budget() {   # budget NAME DEFAULT: GPU_TIMEOUT_<NAME> or DEFAULT
  local var="GPU_TIMEOUT_$1"
  echo "${!var:-$2}"
}
bench_budget() {   # bench_budget 1H|2H K
  local default=90
  case "$1-$2" in 1H-1024) default=60 ;; 1H-4096) default=100 ;; 2H-1024) default=70 ;; 2H-4096) default=100 ;; esac
  budget "BENCH_$1_$2" "$default"
}

if [[ $DRY == 0 ]]; then
  mkdir -p "$OUT" "$LOGS" && OUT=$(cd "$OUT" && pwd) || exit 3
  rm -f "$OUT"/{summary.txt,measures.jsonl,report.txt,physx.txt,bench.csv,logs.tgz,current.log} "$LOGS"/*.log
  exec > >(tee -a "$LOGS/gpu_check.log") 2>&1
  TEE_PID=$!
fi

# Bytecode is written: the wheels install without it (--no-compile), so the first import compiles
# them once into /tmp/site for every later step's process.
export PYTHONUNBUFFERED=1 HYDRA_FULL_ERROR=1
T0=$SECONDS
SUMMARY=()
FAILED=0
PLAN_TOTAL=0
note() { SUMMARY+=("$(printf '%-14s %-10s %5ss  %s' "$1" "$2" "$3" "$4")"); }
banner() { echo; echo "=== $* ($(date -u +%H:%M:%S), +$((SECONDS - T0))s)"; }

write_summary() {   # write_summary [FINAL-LINE]
  { printf '%s\n' "${SUMMARY[@]}"; echo "${1:-(running) $((SECONDS - T0))s of a ${DEADLINE}s deadline}"; } \
    > "$OUT/summary.txt.part" && mv -f "$OUT/summary.txt.part" "$OUT/summary.txt"
}

after_step() {   # the step's log into the tarball, then summary and report: all a kill would keep
  [[ -f $OUT/current.log ]] && mv -f "$OUT/current.log" "$LOGS/$1.log"
  tar -czf "$WORK/logs.tgz" -C "$WORK" logs 2>/dev/null && mv -f "$WORK/logs.tgz" "$OUT/logs.tgz"
  write_summary
  timeout 20 "$PY" scripts/gpu_report.py "$OUT" "$LOGS" >/dev/null 2>&1 || true
}

finish() {
  if [[ $DRY == 1 ]]; then
    echo "budgets: setup + first + versions, then either path, within the ${DEADLINE}s deadline; nothing was run (--dry-run)"
    exit 0
  fi
  banner "summary"
  if [[ -f $OUT/physx.txt ]] && grep -q ': \[fatal\] ' "$OUT/physx.txt"; then
    note physx FATAL 0 "$(grep -c ': \[fatal\] ' "$OUT/physx.txt") fatal CUDA/PhysX errors (physx.txt)"
    [[ $1 == 0 || $1 == 4 ]] && set -- 1
  elif [[ -f $OUT/physx.txt ]] && grep -q ': \[overflow\] ' "$OUT/physx.txt"; then
    note physx WARN 0 "$(grep -c ': \[overflow\] ' "$OUT/physx.txt") PhysX overflow warnings (physx.txt)"
  fi
  after_step summary
  write_summary "total $((SECONDS - T0))s of a ${DEADLINE}s deadline, exit $1"
  cat "$OUT/report.txt" 2>/dev/null
  cat "$OUT/summary.txt"
  tar -czf "$WORK/logs.tgz" -C "$WORK" logs 2>/dev/null && mv -f "$WORK/logs.tgz" "$OUT/logs.tgz"
  exec >&- 2>&-
  wait "$TEE_PID" 2>/dev/null   # let tee write the end of gpu_check.log
  tar -czf "$WORK/logs.tgz" -C "$WORK" logs 2>/dev/null && mv -f "$WORK/logs.tgz" "$OUT/logs.tgz"
  exit "$1"
}

# step NAME BUDGET CMD...: runs CMD (a command, or a function of this script in a child bash) under
# a timeout of BUDGET clipped to the deadline, its output into $OUT/current.log, and records the
# outcome. With --dry-run it prints what it would run.
STEP_RC=0
step() {
  local name=$1 limit=$2; shift 2
  if [[ $DRY == 1 ]]; then
    printf 'step %-14s budget %4ss  %s\n' "$name" "$limit" "$*"
    PLAN_TOTAL=$((PLAN_TOTAL + limit)); STEP_RC=0; return 0
  fi
  local left=$((DEADLINE - (SECONDS - T0)))
  if (( left < 10 )); then
    note "$name" NO-TIME 0 "not started: ${left}s left of the ${DEADLINE}s deadline"; FAILED=1; STEP_RC=124
    write_summary; return 0
  fi
  (( limit > left )) && limit=$left
  banner "$name (timeout ${limit}s): $*"
  local t=$SECONDS rc status=ok
  if declare -F "$1" >/dev/null; then
    timeout -k 5 "$limit" bash -c "$(declare -f); $*" 2>&1 | tee "$OUT/current.log"
  else
    timeout -k 5 "$limit" "$@" 2>&1 | tee "$OUT/current.log"
  fi
  rc=${PIPESTATUS[0]}
  STEP_RC=$rc
  if [[ $rc == 124 || $rc == 137 ]]; then status=TIMEOUT; FAILED=1
  elif [[ $name == pytest && $rc == 5 ]]; then status="FAIL(5)"; FAILED=1; name="$name (no test collected)"
  elif [[ $rc != 0 ]]; then status="FAIL($rc)"
  elif [[ $name == pytest ]] && tail -1 "$OUT/current.log" | grep -q skipped && ! tail -1 "$OUT/current.log" | grep -q passed; then
    status=SKIPPED   # on a GPU machine that checks nothing
  fi
  [[ $status != ok ]] && FAILED=1
  note "$name" "$status" $((SECONDS - t)) "logs.tgz:logs/${name%% *}.log"
  echo "--- $name: $status in $((SECONDS - t))s"
  after_step "${name%% *}"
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

# In this shell, not a child: the LD_LIBRARY_PATH it exports must reach every later step.
check_libcuda() {
  if "$PY" -c "import ctypes; ctypes.CDLL('libcuda.so')" 2>/dev/null; then
    echo "libcuda.so: the loader finds it"; return 0
  fi
  local so1
  so1=$("$PY" -c "
import ctypes
ctypes.CDLL('libcuda.so.1')
print(next(l.split()[-1] for l in open('/proc/self/maps') if 'libcuda.so' in l))" 2>/dev/null)
  if [[ -z $so1 ]]; then
    echo "libcuda.so: MISSING: neither libcuda.so nor libcuda.so.1 loads (no NVIDIA driver library on the loader path)"
    return 10
  fi
  mkdir -p "$WORK/lib" && ln -sf "$so1" "$WORK/lib/libcuda.so"
  export LD_LIBRARY_PATH="$WORK/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  echo "libcuda.so: only libcuda.so.1 ($so1): linked $WORK/lib/libcuda.so to it, on LD_LIBRARY_PATH for every step"
}

carry_physx_library() {
  local carried=${GPU_PHYSX_LIB:-} f
  if [[ -z $carried ]]; then
    for f in .physx/libPhysXGpu_64.so .physx/*.zip; do [[ -f $f ]] && { carried=$f; break; }; done
  fi
  if [[ -z $carried ]]; then
    echo "PhysX GPU library: none carried (.physx/ or GPU_PHYSX_LIB); whether one is installed already, gpu_first says"
    return 0
  fi
  echo "PhysX GPU library: carried ($carried): installing it where SAPIEN loads it"
  timeout 20 "$PY" -m src.prepare "physx_gpu_lib=$carried"
}

first_step() {
  local limit=$1 t=$SECONDS rc
  if [[ $DRY == 1 ]]; then
    printf 'step %-14s budget %4ss  %s\n' first "$limit" \
      "check_libcuda; carry_physx_library; $PY scripts/gpu_first.py --jsonl \$OUT/measures.jsonl"
    printf '    %s\n' "fail fast: libcuda.so (symlinked from libcuda.so.1 if only that exists), the PhysX GPU library" \
      "(carried or absent: it says which), enable_gpu(), a 4-env env: build, reset, 2 steps, contacts." \
      "Exit 10 no CUDA device or driver, 11 no PhysX GPU library, 12 enable_gpu() failed, 13 the env failed"
    PLAN_TOTAL=$((PLAN_TOTAL + limit)); STEP_RC=0; return 0
  fi
  banner "first (timeout ${limit}s): libcuda.so, the PhysX GPU library, enable_gpu(), a 4-env env"
  # A carried file that does not install is reported by gpu_first as an absent library (exit 11).
  { check_libcuda && { carry_physx_library || true; }; } > "$OUT/current.log" 2>&1
  rc=$?
  cat "$OUT/current.log"
  if [[ $rc == 0 ]]; then
    local left=$((limit - (SECONDS - t)))
    (( left < 5 )) && left=5
    timeout -k 5 "$left" "$PY" scripts/gpu_first.py --jsonl "$OUT/measures.jsonl" 2>&1 | tee -a "$OUT/current.log"
    rc=${PIPESTATUS[0]}
  fi
  STEP_RC=$rc
  local status=ok
  case $rc in
    0) ;;
    124|137) status=TIMEOUT; FAILED=1 ;;
    11) status=ABSENT ;;
    *) status="FAIL($rc)"; FAILED=1 ;;
  esac
  local why
  why=$(grep -E '^(first: .*FAILED|libcuda.so: MISSING)' "$OUT/current.log" | tail -1 | cut -c1-400)
  note first "$status" $((SECONDS - t)) "${why:-logs.tgz:logs/first.log}"
  echo "--- first: $status in $((SECONDS - t))s"
  after_step first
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

bench_row() {   # bench_row 1H|2H K: one src.bench process
  local label=$1 k=$2 name="bench-${1,,}-$2"
  local -a which=("${ONE_HAND[@]}")
  [[ $label == 2H ]] && which=("${TWO_HANDS[@]}")
  [[ $DRY == 0 ]] && rm -rf "$WORK/$name"
  step "$name" "$(bench_budget "$label" "$k")" "$PY" -m src.bench "${BENCH_COMMON[@]}" "${which[@]}" "sim.num_envs=$k" \
    "bench.csv=$OUT/bench.csv" "bench.jsonl=$OUT/measures.jsonl" "hydra.run.dir=$WORK/$name" "${BENCH_EXTRA[@]}"
}

physx_steps() {
  [[ $DRY == 1 ]] && echo "then, when the first step passed (GPU PhysX works):"
  step pytest "$(budget PYTEST 150)" "$PY" -m pytest -q -s -p no:cacheprovider -m gpu tests/test_gpu.py
  local k
  for k in "${BENCH_ENVS[@]}"; do bench_row 1H "$k"; done
  for k in "${BENCH_ENVS[@]}"; do bench_row 2H "$k"; done
}

cuda_steps() {
  [[ $DRY == 1 ]] && echo "else (no PhysX GPU library, or the first step failed): what needs only CUDA:"
  [[ $DRY == 0 ]] && rm -rf "$WORK/learners"
  step learners "$(budget LEARNERS 90)" "$PY" -m src.bench sim=cpu "sim.num_envs=$WORKERS" "sim.device=$DEVICE" \
    "bench.measure=[inference,train]" bench.steps=50 bench.rollout_steps=25 bench.train_iterations=2 \
    "bench.csv=$OUT/bench.csv" "bench.jsonl=$OUT/measures.jsonl" "hydra.run.dir=$WORK/learners" "${BENCH_EXTRA[@]}"
  step step-math "$(budget STEP_MATH 150)" "$PY" scripts/step_math_bench.py --device "$DEVICE" \
    --envs "${STEP_MATH_ENVS[@]}" --modes "${STEP_MATH_MODES[@]}" --hands right left --free-base \
    --jsonl "$OUT/measures.jsonl"
}

# ------------------------------------------------------------------ the plan
if [[ $DRY == 1 ]]; then
  echo "gpu_check --dry-run: the steps, in order, each under its own timeout (seconds), within ${DEADLINE}s"
  printf 'setup %-13s budget %4ss  %s\n' install "$(budget SETUP 40)" \
    "pip install --no-index --no-deps --target $SITE $WHL/*.whl (exit 3 if it fails)"
  PLAN_TOTAL=$(budget SETUP 40)
  first_step "$(budget FIRST 30)"
  step versions "$(budget VERSIONS 20)" print_versions
  base=$PLAN_TOTAL
  physx_steps; physx_total=$PLAN_TOTAL
  PLAN_TOTAL=$base
  cuda_steps; cuda_total=$PLAN_TOTAL
  echo "files in \$OUT (at most 7): summary.txt measures.jsonl report.txt physx.txt bench.csv logs.tgz current.log"
  echo "total budget: PhysX path ${physx_total}s, CUDA-only path ${cuda_total}s (deadline ${DEADLINE}s)"
  finish 0
fi

banner "setup: install the wheels"
t=$SECONDS
timeout -k 5 "$(budget SETUP 40)" bash -c "$(declare -f install_wheels); install_wheels" > "$OUT/current.log" 2>&1
rc=$?
[[ $rc == 124 || $rc == 137 ]] && echo "gpu_check: the wheels' install timed out" >> "$OUT/current.log"
cat "$OUT/current.log"
if [[ $rc != 0 ]]; then
  note setup "FAIL($rc)" $((SECONDS - t)) "$(tail -1 "$OUT/current.log" | cut -c1-200)"
  after_step setup
  finish 3
fi
note setup ok $((SECONDS - t)) "logs.tgz:logs/setup.log"
after_step setup
export PYTHONPATH="$SITE:$PWD${PYTHONPATH:+:$PYTHONPATH}"

first_step "$(budget FIRST 30)"
FIRST_RC=$STEP_RC
step versions "$(budget VERSIONS 20)" print_versions
if [[ $FIRST_RC == 10 && ${GPU_CHECK_FORCE:-0} != 1 ]]; then
  echo "gpu_check: no CUDA device or driver library (first step, exit 10): nothing more to check here."
  finish 2
fi
case "$PATH_CHOICE" in
  auto) if [[ $FIRST_RC == 0 ]]; then physx_steps; else cuda_steps; fi ;;
  physx) physx_steps ;;
  cuda) cuda_steps ;;
  both) physx_steps; cuda_steps ;;
esac
if [[ $FIRST_RC == 11 && $FAILED == 0 ]]; then finish 4; fi
finish "$FAILED"
