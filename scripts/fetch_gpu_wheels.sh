#!/usr/bin/env bash
# Fetch the wheels that the GPU machine lacks, for an offline `pip install --no-index --no-deps` there.
#
# Run HERE, from the repo root, with network:   bash scripts/fetch_gpu_wheels.sh
#   -p / --python VER   target CPython (default 3.12, the GPU image's; 3.11 for a local check)
#   -d / --dest DIR     where the wheels go (default .whl, ignored by git; emptied of *.whl first)
#   --no-size-check     skip the 64 MiB check (for a local check into /tmp)
#   --physx-lib FILE    also carry SAPIEN's PhysX GPU library (libPhysXGpu_64.so or linux-so.zip, e.g. from
#                       ~/.sapien/physx/<version>/ after `python -m src.prepare physx_gpu=true`): zipped into
#                       .physx/ (ignored by git), where scripts/gpu_check.sh installs it from; counted in the 64 MiB
# Env: PYTHON (the interpreter whose pip downloads; default python3), WHL_CACHE (raw downloads),
#      EXTRA_PKGS (more name==version specs to fetch).
#
# The GPU image already has torch, numpy, scipy, pyyaml, matplotlib, tensorboard, lxml, networkx,
# requests, opencv-python-headless, imageio, huggingface-hub, h5py, pytest, ... (see docs/gpu.md);
# only what is missing from it is fetched, each with --no-deps, so the list below must be complete.
# mani-skill is rewritten without its bundled robot meshes / textures (scripts/slim_wheel.py): the full
# wheel is ~100 MB and the working tree plus carried wheels must stay under 64 MiB per device call.
set -euo pipefail

PYVER=3.12
DEST=.whl
SIZE_CHECK=1
PHYSX_LIB=
while [[ $# -gt 0 ]]; do
  case "$1" in
    -p|--python) PYVER="$2"; shift 2 ;;
    -d|--dest) DEST="$2"; shift 2 ;;
    --no-size-check) SIZE_CHECK=0; shift ;;
    --physx-lib) PHYSX_LIB="$2"; shift 2 ;;
    -h|--help) awk 'NR > 1 && /^#/ {sub(/^# ?/, ""); print; next} NR > 1 {exit}' "$0"; exit 0 ;;
    *) echo "fetch_gpu_wheels: unknown argument $1" >&2; exit 2 ;;
  esac
done

PYTHON=${PYTHON:-python3}
TAG=cp${PYVER/./}
CACHE=${WHL_CACHE:-${HOME}/.cache/artigrasp-gpu-wheels}/${TAG}
LIMIT=$((64 * 1024 * 1024))

cd "$(git rev-parse --show-toplevel)"

# What runs on the GPU machine (`pytest -m gpu`, `src.bench`, `src.train logger=none`) imports these
# and the image does not have them. Versions are the CPU venv's known-good set.
PKGS=(
  # pinned in pyproject.toml
  sapien==3.0.3
  mani-skill==3.0.1            # slimmed below
  rsl-rl-lib==5.5.1
  hydra-core==1.3.2
  # hydra
  omegaconf==2.3.1
  antlr4-python3-runtime==4.9.3   # sdist only on the index: built into a py3-none-any wheel here
  # rl / env
  tensordict==0.15.7
  pyvers==0.2.3                # tensordict
  gymnasium==1.4.0
  farama-notifications==0.0.6  # gymnasium
  trimesh==5.2.5
  manifold3d==3.5.5            # trimesh's boolean backend; < 4 as in pyproject (4.0 changes a test mesh)
  # imported by mani-skill / sapien at import time
  transforms3d==0.4.2
  dacite==1.9.3
  pytorch-kinematics==0.7.6
  arm-pytorch-utilities==0.5.0
  pytorch-seed==0.2.0
  ipython==9.19.1              # mani_skill.utils.visualization imports IPython.display
  traitlets==5.16.1            # ipython
  defusedxml==0.7.1
)
# EXTRA_PKGS="name==ver ..." adds more (e.g. coacd==1.0.14, 2.5 MiB, to rebuild hulls there).
read -r -a extra <<< "${EXTRA_PKGS:-}"
PKGS+=("${extra[@]}")
# Not fetched: coacd (only to regenerate convex hulls; imported lazily, hulls are committed),
# wandb (logger=wandb only; rsl-rl imports it in a try), GitPython (rsl_rl.utils.logger, not used
# by our runner), mplib, tyro (ManiSkill examples/motion planning only).

PLATFORMS=()
for p in manylinux_2_34 manylinux_2_31 manylinux_2_28 manylinux_2_27 manylinux_2_24 manylinux_2_17 manylinux2014 manylinux1; do
  PLATFORMS+=(--platform "${p}_x86_64")
done

mkdir -p "$CACHE"
echo "fetch_gpu_wheels: CPython $PYVER ($TAG) x86_64 -> $DEST (raw downloads in $CACHE)"

SDIST_ONLY=(antlr4-python3-runtime==4.9.3)
BINARY=()
for spec in "${PKGS[@]}"; do
  [[ " ${SDIST_ONLY[*]} " == *" $spec "* ]] || BINARY+=("$spec")
done

"$PYTHON" -m pip download -q --no-deps --only-binary=:all: \
  --python-version "$PYVER" --implementation cp --abi "$TAG" "${PLATFORMS[@]}" \
  -d "$CACHE" "${BINARY[@]}"
for spec in "${SDIST_ONLY[@]}"; do
  name=${spec%%==*}; ver=${spec##*==}
  if ! ls "$CACHE"/"${name//-/_}"-"$ver"-py3-none-any.whl >/dev/null 2>&1; then
    # Pure Python: building it with this interpreter gives a wheel that any CPython 3 installs.
    "$PYTHON" -m pip wheel -q --no-deps -w "$CACHE" "$spec"
  fi
done

# One wheel per package in DEST (two versions of one package stop the whole install there).
# A folder inside the repo must stay ignored, or it would be committed / sent as untracked files.
# .git/info/exclude is local and untracked, so it holds whatever .gitignore says.
ignore_in_repo() {
  local dir=$1 exclude entry
  [[ "$dir" == /* ]] && return 0
  exclude=$(git rev-parse --git-path info/exclude)
  entry="/${dir#./}"; entry="${entry%/}/"
  mkdir -p "$(dirname "$exclude")"
  if ! grep -qxF "$entry" "$exclude" 2>/dev/null; then
    echo "$entry" >> "$exclude"
    echo "fetch_gpu_wheels: added $entry to $exclude"
  fi
  if ! git check-ignore -q "$dir"; then
    echo "fetch_gpu_wheels: ERROR: $dir is not ignored by git" >&2
    exit 1
  fi
}
mkdir -p "$DEST"
ignore_in_repo "$DEST"
rm -f "$DEST"/*.whl

norm() { echo "$1" | tr 'A-Z-.' 'a-z__'; }
for spec in "${PKGS[@]}"; do
  name=$(norm "${spec%%==*}"); ver=${spec##*==}
  shopt -s nocaseglob
  matches=("$CACHE"/"$name"-"$ver"-*.whl)
  shopt -u nocaseglob
  # keep only wheels that this Python can install (cache may hold other tags from earlier runs)
  picked=""
  for w in "${matches[@]}"; do
    [[ -e "$w" ]] || continue
    case "$w" in
      *-py3-none-any.whl|*-py2.py3-none-any.whl|*-"$TAG"-"$TAG"-*.whl|*-"$TAG"-abi3-*.whl|*-cp3*-abi3-*.whl) picked="$w" ;;
    esac
  done
  if [[ -z "$picked" ]]; then
    echo "fetch_gpu_wheels: ERROR: no $TAG wheel for $spec in $CACHE" >&2
    exit 1
  fi
  if [[ "$name" == mani_skill ]]; then
    "$PYTHON" scripts/slim_wheel.py "$picked" "$DEST"
  else
    cp "$picked" "$DEST"/
  fi
done

echo
echo "fetch_gpu_wheels: wheels in $DEST:"
ls -l "$DEST"/*.whl | awk '{printf "  %8.2f MiB  %s\n", $5 / 1048576, $NF}'
whl_bytes=$(cat "$DEST"/*.whl | wc -c)
n=$(ls "$DEST"/*.whl | wc -l)

physx_bytes=0
if [[ -n $PHYSX_LIB ]]; then
  [[ -f $PHYSX_LIB ]] || { echo "fetch_gpu_wheels: ERROR: --physx-lib $PHYSX_LIB does not exist" >&2; exit 1; }
  mkdir -p .physx
  ignore_in_repo .physx
  rm -f .physx/*
  if [[ $PHYSX_LIB == *.zip ]]; then
    cp "$PHYSX_LIB" .physx/linux-so.zip
  else  # deflated: the .so shrinks a lot, and the check's install takes a .zip
    "$PYTHON" -c "import sys, zipfile; zipfile.ZipFile('.physx/linux-so.zip', 'w', zipfile.ZIP_DEFLATED, compresslevel=9).write(sys.argv[1], 'libPhysXGpu_64.so')" "$PHYSX_LIB"
  fi
  physx_bytes=$(wc -c < .physx/linux-so.zip)
  echo "fetch_gpu_wheels: PhysX GPU library $PHYSX_LIB -> .physx/linux-so.zip, $(awk -v b="$physx_bytes" 'BEGIN {printf "%.2f", b / 1048576}') MiB"
elif [[ -d .physx ]] && compgen -G ".physx/*" >/dev/null; then
  physx_bytes=$(cat .physx/* | wc -c)
  echo "fetch_gpu_wheels: .physx/ (the PhysX GPU library, carried too) holds $physx_bytes bytes"
fi

# What travels with the check: tracked + untracked-not-ignored files, plus the wheels and .physx/.
tree_bytes=$(git ls-files -z --cached --others --exclude-standard \
  | xargs -0 -r stat -c %s 2>/dev/null | awk '{s += $1} END {print s + 0}')
total=$((tree_bytes + whl_bytes + physx_bytes))
mib() { awk -v b="$1" 'BEGIN {printf "%.2f", b / 1048576}'; }
echo
echo "fetch_gpu_wheels: $n wheels $(mib "$whl_bytes") MiB + PhysX GPU library $(mib "$physx_bytes") MiB" \
  "+ working tree $(mib "$tree_bytes") MiB = $(mib "$total") MiB (limit 64 MiB, $(mib $((LIMIT - total))) MiB to spare)"
if [[ $SIZE_CHECK == 1 && $total -gt $LIMIT ]]; then
  echo "fetch_gpu_wheels: ERROR: working tree + wheels (+ .physx/) exceed the 64 MiB budget for one copy to the GPU machine." >&2
  [[ $physx_bytes -gt 0 ]] && echo "fetch_gpu_wheels: without .physx/ the check measures what needs only CUDA (docs/gpu.md)." >&2
  exit 1
fi
