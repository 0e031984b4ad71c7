"""The GPU check's first step: GPU PhysX end to end on 4 envs in seconds, or the exact failure.

    python scripts/gpu_first.py [--jsonl FILE] [--envs 4]

Checked in order, each printed as it passes: torch's CUDA device; the CUDA driver library
(``libcuda.so``, or only ``libcuda.so.1``); SAPIEN's PhysX GPU library (present in
``~/.sapien/physx/<version>/`` or absent); ``enable_gpu()``; then an ArtiGrasp-Articulate env of two
objects on ``physx_cuda``: build, reset, two steps with random residuals, the batched contact query
(its shape and that it is finite), finite observations and rewards. It ends with one JSON line
``{"measure": "first", "ok": ..., "failed": <stage or null>, "error": <one line or null>, <seconds
per stage>}``, also appended to ``--jsonl``; a failure's traceback is printed above it.

Exit status, which scripts/gpu_check.sh follows: 0 all passed; 10 no CUDA device or driver library;
11 the PhysX GPU library is absent; 12 ``enable_gpu()`` failed; 13 the env failed to build, reset,
step or read contacts.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import sys
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

EXIT = {"cuda": 10, "driver": 10, "library": 11, "enable_gpu": 12, "build": 13, "reset": 13, "step": 13, "contacts": 13}


def driver_library() -> str:
    """The name under which the CUDA driver library loads: libcuda.so (what SAPIEN opens) or libcuda.so.1."""
    for name in ("libcuda.so", "libcuda.so.1"):
        try:
            ctypes.CDLL(name, ctypes.RTLD_GLOBAL)
            return name
        except OSError:
            continue
    raise OSError("neither libcuda.so nor libcuda.so.1 loads: no NVIDIA driver library on the loader path")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--jsonl", help="also append the result line to this file")
    p.add_argument("--envs", type=int, default=4)
    args = p.parse_args(argv)
    line = {"measure": "first", "ok": False, "failed": None, "error": None, "num_envs": args.envs}
    stage = "cuda"
    t_stage = time.perf_counter()

    def passed(name: str, what: str) -> None:
        nonlocal stage, t_stage
        line[f"{name}_s"] = round(time.perf_counter() - t_stage, 3)
        print(f"first: {name:10s} ok  {what}  ({line[f'{name}_s']:.2f} s)", flush=True)
        t_stage = time.perf_counter()

    env = None
    try:
        import torch

        if not torch.cuda.is_available():
            raise RuntimeError(f"torch {torch.__version__} (CUDA {torch.version.cuda}) finds no CUDA device")
        line["device"] = torch.cuda.get_device_name()
        passed("cuda", f"{line['device']}, torch {torch.__version__}, CUDA {torch.version.cuda}")
        stage = "driver"
        name = driver_library()
        line["driver_library"] = name
        passed(
            "driver",
            name
            + (
                ""
                if name == "libcuda.so"
                else " only (SAPIEN opens libcuda.so: src.envs.physx_gpu falls back, gpu_check.sh symlinks it)"
            ),
        )
        stage = "library"
        from src.envs import physx_gpu

        lib = physx_gpu.library()
        line["physx_gpu_library"] = str(lib.path)
        if not lib.present:
            raise FileNotFoundError(physx_gpu.missing_message(lib, "and none was carried (.physx/ or GPU_PHYSX_LIB)"))
        passed("library", f"{lib.path} ({lib.path.stat().st_size / 2**20:.1f} MiB)")
        stage = "enable_gpu"
        physx_gpu.enable_gpu(lib)
        passed("enable_gpu", "sapien.physx.is_gpu_enabled()")
        stage = "build"
        import gymnasium as gym

        import src.envs  # noqa: F401

        env = gym.make(
            "ArtiGrasp-Articulate-v1",
            num_envs=args.envs,
            sim_backend="physx_cuda",
            hands=("right",),
            objects=("box", "laptop"),
        ).unwrapped
        passed("build", f"{env.num_envs} sub-scenes on {env.device}")
        stage = "reset"
        obs, _ = env.reset(seed=0)
        passed("reset", f"features {tuple(obs['extra']['right'].shape)} on {obs['extra']['right'].device}")
        stage = "step"
        gen = torch.Generator().manual_seed(0)
        for _ in range(2):
            obs, reward, _, _, info = env.step({"right": torch.randn(env.num_envs, 51, generator=gen).to(env.device)})
        finite = bool(torch.isfinite(obs["extra"]["right"]).all() and torch.isfinite(reward).all())
        if not finite:
            raise RuntimeError("observations or rewards are not finite after two steps")
        passed("step", f"2 steps, reward {reward.mean().item():.3f} (mean)")
        stage = "contacts"
        impulses = env.contacts.read()
        expected = (env.num_envs, 16, 2, 3)
        if tuple(impulses.shape) != expected or not bool(torch.isfinite(impulses).all()):
            raise RuntimeError(
                f"the contact query gave {tuple(impulses.shape)} (expected {expected}), finite: "
                f"{bool(torch.isfinite(impulses).all())}"
            )
        line["links_touching"] = int((impulses.norm(dim=-1) > 0).any(-1).sum())
        passed("contacts", f"{expected} impulses, {line['links_touching']} hand links touching")
        line["ok"] = True
    except BaseException as e:  # report anything, including a KeyboardInterrupt from the timeout
        traceback.print_exc()
        line["failed"] = stage
        line["error"] = f"{type(e).__name__}: {' '.join(str(e).split())}"
        print(f"first: {stage:10s} FAILED  {line['error']}", flush=True)
    if env is not None:
        try:
            env.close()
        except Exception as e:  # the result above stands; say what closing did
            print(f"first: closing the env raised {type(e).__name__}: {e}", flush=True)
    text = json.dumps(line)
    print(text, flush=True)
    if args.jsonl:
        with open(args.jsonl, "a") as f:
            f.write(text + "\n")
    return 0 if line["ok"] else EXIT[line["failed"]]


if __name__ == "__main__":
    sys.exit(main())
