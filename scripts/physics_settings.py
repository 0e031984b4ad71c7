"""Cheaper physics where it changes nothing a user sees: solver iterations and substeps, measured.

    python scripts/physics_settings.py [--iterations 20 12 8 4] [--substeps 4 2] [--out physics_settings.jsonl]

For each setting (``sim.solver_position_iterations`` x ``sim.substeps``, CPU backend) it measures

- ``physx``: raw PhysX control steps/s, the substeps alone in src.bench's ``physx`` scene (right
  hand holding still at the box), by wall time and by CPU time (the one to compare on a shared
  machine);
- ``articulate``: the scripted controller's reach (``python -m src.evaluate method=scripted
  protocol=articulate``, test split, right hand): final angle per object and target angle, Suc.A,
  AAE, track.A;
- ``grasp``: the scripted grasp and motion synthesis (``protocol=grasp``, test split): Suc.G, PE,
  Suc.G per object;
- ``acceptance``: the shipped references' acceptance checks rerun under the setting
  (``python -m src.references.acceptance``, the objects of ``--objects``): passed / checked.

One JSON line per setting on stdout (flushed) and appended to ``--out``. The first setting is the
baseline (the first of each list: the shipped defaults); each later line says whether it matches
it (``match``, with the reasons when not): every object's final angle per target within
``--angle-tolerance`` rad, Suc.G not lower, and no fewer acceptance checks passing. The cheapest
matching setting is printed at the end.

To keep the default grid (3 x 2 settings) near 20 minutes on a 2-core machine the protocols are
cut down: four objects (``--objects``: box and laptop, which the scripted lift tracks over the whole
range, microwave and espresso machine, which it loses; ``all`` for the 8), target angles
``--target-angles`` (0.5, 1.0, 1.5 rad), ``--grasp-poses`` target poses for at most
``--grasp-references`` grasp references per object, the acceptance checks of the test split only.
Each measure is a subprocess, so one setting never leaks into the next.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))  # run as a file, this script would import another checkout's src
from src.assets.registry import PROCEDURAL_OBJECTS  # noqa: E402

MEASURES = ("physx", "articulate", "grasp", "acceptance")
#: two that track the target over the whole range and two that lose the part (docs/references.md)
DEFAULT_OBJECTS = ("box", "laptop", "microwave", "espressomachine")


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, nargs="+", default=[20, 8, 4], help="solver position iterations")
    parser.add_argument("--substeps", type=int, nargs="+", default=[4, 2], help="PhysX steps per 100 Hz control step")
    parser.add_argument("--measure", nargs="+", choices=MEASURES, default=list(MEASURES))
    parser.add_argument(
        "--objects",
        nargs="+",
        choices=[*PROCEDURAL_OBJECTS, "all"],
        default=list(DEFAULT_OBJECTS),
        help="objects of every measure but physx; all: the 8",
    )
    parser.add_argument("--target-angles", type=float, nargs="+", default=[0.5, 1.0, 1.5])
    parser.add_argument("--grasp-poses", type=int, default=1, help="target poses per grasp reference")
    parser.add_argument("--grasp-references", type=int, default=1, help="grasp references per object (at most)")
    parser.add_argument("--acceptance-split", nargs="+", choices=("train", "test"), default=["test"])
    parser.add_argument("--physx-steps", type=int, default=200, help="control steps timed per setting")
    parser.add_argument("--angle-tolerance", type=float, default=0.02, help="rad, per object and target angle")
    parser.add_argument("--out", default="physics_settings.jsonl", help="each setting's JSON line is appended here")
    parser.add_argument("--work", default=None, help="folder for the runs' outputs (default: a temporary one)")
    args = parser.parse_args(argv)
    if "all" in args.objects:
        args.objects = list(PROCEDURAL_OBJECTS)
    for name in ("iterations", "substeps"):
        bad = [v for v in getattr(args, name) if v < 1]
        if bad:
            parser.error(f"--{name} values must be >= 1, got {bad}")
    if args.grasp_poses < 1 or args.grasp_references < 1 or args.physx_steps < 1:
        parser.error("--grasp-poses, --grasp-references and --physx-steps must be >= 1")
    return args


def settings_grid(iterations: list[int], substeps: list[int]) -> list[tuple[int, int]]:
    """(iterations, substeps) pairs, the baseline (first of each list) first."""
    return [(it, sub) for sub in substeps for it in iterations]


def sim_overrides(iterations: int, substeps: int) -> list[str]:
    return [f"sim.solver_position_iterations={iterations}", f"sim.substeps={substeps}"]


def run(cmd: list[str], log: Path) -> None:
    with open(log, "w") as f:
        done = subprocess.run(cmd, cwd=REPO, stdout=f, stderr=subprocess.STDOUT)
    if done.returncode != 0:
        tail = log.read_text()[-2000:]
        raise RuntimeError(f"{' '.join(cmd)} failed (exit {done.returncode}); log {log}:\n{tail}")


def physx_command(args, iterations: int, substeps: int) -> list[str]:
    return [
        sys.executable,
        str(Path(__file__).resolve()),
        "--time-physx",
        str(iterations),
        str(substeps),
        str(args.physx_steps),
    ]


def time_physx(iterations: int, substeps: int, steps: int) -> dict:
    """Raw PhysX control steps/s of the benchmark's scene (src.bench's ``physx`` measure: right hand
    holding still at the box, fixed base), by wall time and by this process's CPU time. On a
    shared machine the CPU-time figure is the one to compare: PhysX runs on this one thread
    (``cpu_workers=0``), so other jobs stretch the wall time but not the CPU time."""
    from src.cli import compose
    from src.envs.factory import configure_torch, make_batched_env

    cfg = compose("bench", sim_overrides(iterations, substeps))
    configure_torch(cfg)
    env = make_batched_env(cfg, ["right"], fix_base=True, seed=int(cfg.seed), objects=("box",), num_envs=1)
    try:
        env.reset(seed=int(cfg.seed))
        scene, per_control = env.scene, int(env._sim_steps_per_control)
        if per_control != substeps:
            raise RuntimeError(f"sim.substeps={substeps} built an env with {per_control} substeps per control step")
        for _ in range(per_control):  # warm-up
            scene.step()
        wall0, cpu0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            for _ in range(per_control):
                scene.step()
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    finally:
        env.close()
    return {"physx_steps_per_s": round(steps / wall, 1), "physx_cpu_steps_per_s": round(steps / cpu, 1)}


def evaluate_command(args, protocol: str, iterations: int, substeps: int, work: Path) -> list[str]:
    cmd = [sys.executable, "-m", "src.evaluate", "method=scripted", f"protocol={protocol}", "task.hands=[right]"]
    cmd += ["objects.reference_split=test", *sim_overrides(iterations, substeps)]
    if protocol == "articulate":
        cmd.append(f"eval.target_angles=[{','.join(str(a) for a in args.target_angles)}]")
    else:
        cmd += [f"eval.grasp_poses={args.grasp_poses}", f"eval.max_references={args.grasp_references}"]
    if args.objects:
        cmd.append(f"objects.names=[{','.join(args.objects)}]")
    return cmd + [f"hydra.run.dir={work / protocol}"]


def acceptance_command(args, iterations: int, substeps: int) -> list[str]:
    cmd = [sys.executable, "-m", "src.references.acceptance", "--json"]
    cmd += [f"--solver-position-iterations={iterations}", f"--substeps={substeps}"]
    for split in args.acceptance_split:
        cmd += ["--split", split]
    for name in args.objects or ():
        cmd += ["--only", name]
    return cmd


def commands(args, iterations: int, substeps: int, work: Path) -> list[list[str]]:
    """Every command one setting runs (each measure's), in order."""
    return [
        physx_command(args, iterations, substeps),
        evaluate_command(args, "articulate", iterations, substeps, work),
        evaluate_command(args, "grasp", iterations, substeps, work),
        acceptance_command(args, iterations, substeps),
    ]


def measure_physx(args, iterations: int, substeps: int, work: Path) -> dict:
    log = work / "physx.log"
    run(physx_command(args, iterations, substeps), log)
    return json.loads(log.read_text().strip().splitlines()[-1])


def evaluate(args, protocol: str, iterations: int, substeps: int, work: Path) -> tuple[dict, list]:
    out = work / protocol
    run(evaluate_command(args, protocol, iterations, substeps, work), work / f"{protocol}.log")
    with open(out / "trials.csv") as f:
        rows = list(csv.DictReader(f))
    return json.loads((out / "metrics.json").read_text()), rows


def measure_articulate(args, iterations: int, substeps: int, work: Path) -> dict:
    doc, rows = evaluate(args, "articulate", iterations, substeps, work)
    final = {}
    for r in rows:
        final.setdefault(r["object"], []).append(round(float(r["final_angle"]), 3))
    return {
        "suc_a": doc["suc_a"],
        "aae": round(doc["aae"], 4),
        "track_a": doc["track_a"],
        "articulate_trials": doc["n_trials"],
        "final_angle": final,  # object -> final angle per target angle, in --target-angles order
    }


def measure_grasp(args, iterations: int, substeps: int, work: Path) -> dict:
    doc, _ = evaluate(args, "grasp", iterations, substeps, work)
    return {
        "suc_g": doc["suc_g"],
        "pe": round(doc["pe"], 4),
        "grasp_trials": doc["n_trials"],
        "suc_g_per_object": {o: m["suc_g"] for o, m in doc["per_object"].items()},
    }


def measure_acceptance(args, iterations: int, substeps: int, work: Path) -> dict:
    log = work / "acceptance.log"
    run(acceptance_command(args, iterations, substeps), log)
    doc = json.loads(log.read_text().strip().splitlines()[-1])
    return {
        "acceptance_passed": doc["passed"],
        "acceptance_checked": doc["checked"],
        "acceptance_failed": doc["failed"],
    }


MEASURE_FUNCTIONS = {
    "physx": measure_physx,
    "articulate": measure_articulate,
    "grasp": measure_grasp,
    "acceptance": measure_acceptance,
}


def compare(baseline: dict, row: dict, tolerance: float) -> list[str]:
    """Why ``row`` does not match ``baseline`` (empty: it matches)."""
    why = []
    for obj, angles in baseline.get("final_angle", {}).items():
        theirs = row.get("final_angle", {}).get(obj)
        if theirs is None:
            why.append(f"{obj}: no articulation result")
            continue
        worst = max(abs(a - b) for a, b in zip(angles, theirs))
        if worst > tolerance:
            why.append(f"{obj} final angle off by {worst:.3f} rad")
    if "suc_g" in baseline and row.get("suc_g", -1.0) < baseline["suc_g"]:
        why.append(f"Suc.G {row.get('suc_g')} < {baseline['suc_g']}")
    if "acceptance_passed" in baseline and row.get("acceptance_passed", -1) < baseline["acceptance_passed"]:
        why.append(
            f"acceptance {row.get('acceptance_passed')}/{row.get('acceptance_checked')} < {baseline['acceptance_passed']}"
        )
    return why


def main(argv=None) -> list[dict]:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--time-physx"]:  # the child process of one setting's physx measure
        iterations, substeps, steps = (int(v) for v in argv[1:4])
        print(json.dumps(time_physx(iterations, substeps, steps)), flush=True)
        return []
    args = parse_args(argv)
    work_root = Path(args.work or tempfile.mkdtemp(prefix="physics_settings_"))
    out = Path(args.out)
    rows, baseline = [], None
    for iterations, substeps in settings_grid(args.iterations, args.substeps):
        work = work_root / f"it{iterations}_sub{substeps}"
        work.mkdir(parents=True, exist_ok=True)
        row = {"solver_position_iterations": iterations, "substeps": substeps, "backend": "physx_cpu"}
        t0 = time.perf_counter()
        for measure in args.measure:
            row.update(MEASURE_FUNCTIONS[measure](args, iterations, substeps, work))
        row["wall_s"] = round(time.perf_counter() - t0, 1)
        if baseline is None:
            baseline = row
            row["match"], row["why_not"] = True, []
        else:
            why = compare(baseline, row, args.angle_tolerance)
            row["match"], row["why_not"] = not why, why
        line = json.dumps(row)
        print(line, flush=True)
        with open(out, "a") as f:
            f.write(line + "\n")
        rows.append(row)
    # Cheapest: fewest PhysX iterations per control step (substeps x position iterations).
    matching = [r for r in rows if r["match"]]
    best = min(matching, key=lambda r: (r["substeps"] * r["solver_position_iterations"], r["substeps"]))
    print(
        f"[physics] cheapest matching setting: sim.solver_position_iterations={best['solver_position_iterations']} "
        f"sim.substeps={best['substeps']} (of {len(rows)} settings; runs in {work_root})",
        flush=True,
    )
    return rows


if __name__ == "__main__":
    main()
