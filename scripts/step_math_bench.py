"""The per-step math on a device at N rows of synthetic state, eager and compiled: what needs only CUDA.

    python scripts/step_math_bench.py --device cuda --envs 1024 4096 --modes eager compiled \
        [--task articulate] [--hands right left] [--free-base] [--jsonl FILE]

The GPU check (scripts/gpu_check.sh) runs it where GPU PhysX cannot (no PhysX GPU library on the
machine): everything an env step computes besides PhysX — state from the readout, features, reward
terms, success inputs (``StepMath``) and residuals to PD targets (``ActionMath``) — at the sizes of a
GPU run. The state is real: a one-env CPU env of the task (its kinematics, references, reward terms,
fault checks) is reset and stepped with random residuals, then its readout and episode tensors are
repeated to N rows, the joint angles and the object's position jittered per row, and moved to the
device. ``compiled`` is ``torch.compile(fullgraph=True, dynamic=False)``, as ``sim.compile=true``
builds it; its first call (the compile) is timed apart, and its features are compared with eager's.

One JSON line per (mode, N), flushed, on stdout and appended to ``--jsonl``: ``step_math_us`` and
``action_math_us`` per call (device-synchronised), ``rows_per_s`` (N / step-math time),
``compile_s``, ``max_obs_diff`` (compiled vs eager features).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gymnasium as gym
import torch

import src.envs  # noqa: F401
from src.envs.state import SimReadout
from src.mdp.kinematics import HandKinematics

TASK_IDS = {"articulate": "ArtiGrasp-Articulate-v1", "grasp": "ArtiGrasp-Grasp-v1", "dynamic": "ArtiGrasp-Dynamic-v1"}


def moved(obj, device):
    """A copy of ``obj`` (tensor, dict, HandKinematics / StepMath / ActionMath) with every tensor on ``device``."""
    if isinstance(obj, torch.Tensor):
        return obj.to(device)
    if isinstance(obj, dict):
        return {k: moved(v, device) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(moved(v, device) for v in obj)
    if hasattr(obj, "__dict__") and type(obj).__module__.startswith("src."):
        changed = {k: m for k, v in vars(obj).items() if (m := moved(v, device)) is not v}
        if not changed:
            return obj  # nothing on a device (e.g. the frozen ActionScales)
        out = copy.copy(obj)
        for key, value in changed.items():
            object.__setattr__(out, key, value)
        return out
    return obj


def rows(tree, n: int, gen: torch.Generator, jitter: float = 0.0):
    """Every (1, ...) tensor of ``tree`` repeated to (n, ...), plus ``jitter`` · N(0, 1) on floats."""
    if isinstance(tree, dict):
        return {k: rows(v, n, gen, jitter) for k, v in tree.items()}
    if not isinstance(tree, torch.Tensor):
        return tree
    out = tree.repeat(n, *[1] * (tree.dim() - 1))
    if jitter and out.is_floating_point():
        out = out + jitter * torch.randn(out.shape, generator=gen)
    return out


def synthetic_state(r: SimReadout, episode: dict, n: int, device, seed: int = 0):
    """(readout, episode) of a one-env readout and episode as ``n`` jittered rows on ``device``."""
    gen = torch.Generator().manual_seed(seed)
    readout = SimReadout(
        base_pos_w=rows(r.base_pos_w, n, gen, 0.01),
        base_quat_w=rows(r.base_quat_w, n, gen),
        base_linvel_w=rows(r.base_linvel_w, n, gen, 0.01),
        base_angvel_w=rows(r.base_angvel_w, n, gen, 0.01),
        angle=rows(r.angle, n, gen, 0.05),
        angle_vel=rows(r.angle_vel, n, gen, 0.01),
        q={s: rows(q, n, gen, 0.02) for s, q in r.q.items()},
        qd={s: rows(q, n, gen, 0.05) for s, q in r.qd.items()},
        impulses=rows(r.impulses, n, gen),
    )
    readout = SimReadout(**moved(vars(readout), device))
    return readout, moved(rows(episode, n, gen), device)


def device_math(env, device):
    """The env's StepMath and ActionMath with their kinematics and constants on ``device``."""
    kin = {s: HandKinematics(env._hand_geometry(s), device) for s in env.sides}
    step_math, action_math = moved(env.step_math, device), moved(env.action_math, device)
    step_math.kin = action_math.kin = kin
    return step_math, action_math


def sync(device) -> None:
    if torch.device(device).type == "cuda":
        torch.cuda.synchronize()


def timed(fn, calls: int, device) -> float:
    """Microseconds per call of ``fn()`` after three warm-up calls, synchronised."""
    for _ in range(3):
        fn()
    sync(device)
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    sync(device)
    return (time.perf_counter() - t0) / calls * 1e6


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--device", default="cuda")
    p.add_argument("--envs", type=int, nargs="+", default=[1024, 4096])
    p.add_argument("--modes", nargs="+", choices=["eager", "compiled"], default=["eager", "compiled"])
    p.add_argument("--task", choices=sorted(TASK_IDS), default="articulate")
    p.add_argument("--hands", nargs="+", default=["right"])
    p.add_argument("--free-base", action="store_true", help="a free object base (phase 2), not a fixed one")
    p.add_argument("--calls", type=int, default=50, help="timed calls per (mode, N)")
    p.add_argument("--jsonl", help="also append each JSON line to this file")
    args = p.parse_args(argv)
    if torch.device(args.device).type == "cuda" and not torch.cuda.is_available():
        print(f"step_math_bench: --device {args.device} but torch finds no CUDA device", file=sys.stderr)
        return 2
    torch.manual_seed(0)
    env = gym.make(
        TASK_IDS[args.task], num_envs=1, sim_backend="physx_cpu", hands=tuple(args.hands), fix_base=not args.free_base
    ).unwrapped
    env.reset(seed=0)
    gen = torch.Generator().manual_seed(0)
    for _ in range(10):  # contacts, velocities and a moved object: not the reset pose
        env.step({s: torch.randn(1, 51, generator=gen) for s in env.sides})
    step_math, action_math = device_math(env, args.device)
    state, sides = (SimReadout.unflatten(env._cpu_reader.read(), env.sides), env.episode.as_dict()), env.sides
    name = torch.cuda.get_device_name() if torch.device(args.device).type == "cuda" else "cpu"
    identity = dict(task=args.task, hands=list(args.hands), fix_base=not args.free_base, device=name)
    env.close()
    eager_obs = {}
    for mode in args.modes:
        for n in args.envs:
            readout, episode = synthetic_state(*state, n, args.device)
            fn, compile_s = step_math, None
            if mode == "compiled":
                fn = torch.compile(step_math, dynamic=False, fullgraph=True)
                t0 = time.perf_counter()
                fn(readout, episode)
                sync(args.device)
                compile_s = round(time.perf_counter() - t0, 2)
            out = fn(readout, episode)
            actions = {s: torch.randn(n, 51, generator=gen).to(args.device) for s in sides}
            line = {
                "measure": "step_math",
                "mode": mode,
                "num_envs": n,
                **identity,
                # timed() calls the lambdas at once, in this iteration: the loop variables they read are this one's
                "step_math_us": round(timed(lambda: fn(readout, episode), args.calls, args.device), 1),  # noqa: B023
                "action_math_us": round(
                    timed(
                        lambda: action_math(actions, readout.q, out, episode),  # noqa: B023
                        args.calls,
                        args.device,
                    ),
                    1,
                ),
                "compile_s": compile_s,
            }
            line["rows_per_s"] = round(n / (line["step_math_us"] * 1e-6))
            obs = torch.cat([out["obs"][s] for s in sides], -1)
            if mode == "eager":
                eager_obs[n] = obs
            elif n in eager_obs:
                line["max_obs_diff"] = float((obs - eager_obs[n]).abs().max())
            text = json.dumps(line)
            print(text, flush=True)
            if args.jsonl:
                with open(args.jsonl, "a") as f:
                    f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
