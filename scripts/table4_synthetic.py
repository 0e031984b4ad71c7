"""Table IV end to end on synthetic ARCTIC-format inputs: ``python scripts/table4_synthetic.py``.

No licensed data: the tests' synthetic ARCTIC box and MANO stand-in (tests/test_arctic_fixtures.py)
give the motion-capture sequences of subjects s01 and s02 (training) and s05 (validation), and
s05's sequence with known noise, written as ARCTIC's prediction files of camera 1
(src.references.predictions.write_predictions), stands in for ArcticNet's predictions. Then the
documented commands run (docs/reproduce/table4.md): prepare with ``arctic.predictions``, the
Table I ArtiGrasp job at ``scale`` on the ARCTIC box with the MANO hand, its evaluation on the
image-based references and on their mocap twins, and ``src.tables``. With ``--docs`` the
metrics.json files, the laid-out Table IV and the run's timings go to ``docs/data/table4/``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from src.fileio import atomic_write_text  # noqa: E402

TITLE = "Table IV: references from motion capture and from images"
IOI_OFFSET = 2
NOISE = dict(pose=0.02, trans=0.0005, angle=0.003)  # rad, m, rad per frame: the "estimator's" errors


def world2cam(view: int) -> np.ndarray:
    w2c = np.eye(4)
    w2c[:3, :3] = Rotation.from_euler("xyz", [-100.0, 5.0 * view, 20.0 + 30.0 * view], degrees=True).as_matrix()
    w2c[:3, 3] = [0.05 * view, 0.3, 1.6]
    return w2c


def write_left_articulation(arctic: Path, models, subject: str) -> None:
    """``box_use_02``: box_use_01 with the left hand opening the lid (the right one's grip mirrored
    across the lid's middle plane) while the right hand waits, so phase 1 has left-hand references."""
    from tests.test_arctic_fixtures import ART_FRAMES, write_sequence

    mano_path, obj_path = write_sequence(arctic, models, subject, seq="box_use_02")
    hands = np.load(mano_path, allow_pickle=True).item()
    obj = np.load(obj_path)
    frames = np.arange(*ART_FRAMES)
    r_part = (Rotation.from_rotvec(obj[frames, 1:4]) * Rotation.from_rotvec(obj[frames, :1] * [0, 0, -1.0])).as_matrix()
    p_part = obj[frames, 4:7] / 1000
    mirror = r_part @ np.diag([1.0, 1.0, -1.0]) @ np.transpose(r_part, (0, 2, 1))  # world, about the lid's middle
    right, left = hands["right"], hands["left"]
    j0_r, j0_l = models["right"].joints()[0], models["left"].joints()[0]
    root_r = right["trans"][frames] + j0_r
    rot_r = Rotation.from_rotvec(right["rot"][frames]).as_matrix()
    # A left hand is a right one with x negated in its own frame: mirror @ R @ diag(-1, 1, 1) is a rotation.
    left["rot"][frames] = Rotation.from_matrix(mirror @ rot_r @ np.diag([-1.0, 1.0, 1.0])).as_rotvec()
    left["trans"][frames] = np.einsum("tij,tj->ti", mirror, root_r - p_part) + p_part - j0_l
    right["rot"][frames], right["trans"][frames] = right["rot"][0], right["trans"][0]  # away, as before the opening
    np.save(mano_path, np.array(hands, dtype=object), allow_pickle=True)


def write_inputs(root: Path) -> dict[str, Path]:
    """Synthetic ARCTIC data (box, s01/s02/s05, misc.json), MANO stand-ins and s05's predictions."""
    from src.assets.mano_hand import load_mano, mano_paths
    from src.references.arctic import ArcticSequence, load_sequence
    from src.references.predictions import write_predictions
    from tests.test_arctic_fixtures import write_arctic_object, write_mano_dir, write_sequence

    mano = write_mano_dir(root / "mano_v1_2" / "models")
    models = {s: load_mano(p, s) for s, p in mano_paths(mano).items()}
    arctic = root / "arctic"
    write_arctic_object(arctic, "box")
    for subject in ("s01", "s02"):
        write_sequence(arctic, models, subject)
        write_left_articulation(arctic, models, subject)
    seq = load_sequence("s05", "box_use_01", "box", *write_sequence(arctic, models, "s05"))
    misc = {
        s: {"ioi_offset": IOI_OFFSET, "world2cam": [world2cam(v).tolist() for v in range(1, 9)]}
        for s in ("s01", "s02", "s05")
    }
    (arctic / "meta" / "misc.json").write_text(json.dumps(misc))
    rng = np.random.default_rng(0)
    hands = {
        s: {
            **h,
            "pose": h["pose"] + rng.normal(0, NOISE["pose"], h["pose"].shape),
            "trans": h["trans"] + rng.normal(0, NOISE["trans"], h["trans"].shape),
        }
        for s, h in seq.hands.items()
    }
    estimate = ArcticSequence(
        seq.subject,
        seq.name,
        seq.object,
        seq.angle + rng.normal(0, NOISE["angle"], seq.num_frames),
        seq.base_rotvec,
        seq.base_pos,
        hands,
    )
    predictions = root / "logs" / "3558f1342" / "eval"
    write_predictions(predictions, estimate, models, world2cam(1), 1, IOI_OFFSET, frames=np.arange(3, seq.num_frames))
    return {"arctic": arctic, "mano": mano.parent, "predictions": predictions.parent}


def commands(work: Path, inputs: dict[str, Path], scale: str) -> list[list[str]]:
    """The docs page's commands, with this run's folders."""
    data, job = work / "data", work / "train" / "job"
    refs = f"{data}/arctic/predictions/image,{data}/arctic/predictions/mocap"
    smoke_eval = ["eval.max_references=1", "eval.target_angles=[1.0]", "eval.grasp_poses=1", "eval.synthesis_steps=10"]
    return [
        [
            "-m",
            "src.prepare",
            f"out={data}",
            "objects.names=[box]",
            f"arctic.root={inputs['arctic']}",
            f"mano.root={inputs['mano']}",
            f"arctic.predictions={inputs['predictions']}",
        ],
        [
            "-m",
            "src.train",
            "--config-dir",
            "sweeps",
            "--config-name",
            "table1",
            "model=artigrasp",
            f"scale={scale}",
            "seed=0",
            "hand=mano",
            "objects=arctic",
            "objects.names=[box]",
            "task.hands=[right,left]",
            "hydra.mode=RUN",
            f"hydra.run.dir={job}",
        ],
        [
            "-m",
            "src.evaluate",
            "-m",
            f"checkpoint={job}",
            "protocol=grasp,articulate",
            f"objects.reference_dir={refs}",
            "objects.reference_split=test",
            *(smoke_eval if scale == "smoke" else []),
            f"hydra.sweep.dir={work / 'table4'}",
            "hydra.sweep.subdir=${hydra.job.num}",
        ],
        ["-m", "src.tables", str(work / "table4"), "--out", str(work / "tables")],
    ]


def relative(value, roots: dict[str, str]):
    """The committed docs data's paths made relative: reproduce_table.py's own function."""
    spec = importlib.util.spec_from_file_location("reproduce_table", Path(__file__).with_name("reproduce_table.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.relative(value, roots)
    if isinstance(value, list):
        return [relative(v, roots) for v in value]
    if isinstance(value, dict):
        return {k: relative(v, roots) for k, v in value.items()}
    return value


def keep_for_docs(work: Path, runs: list[dict], out: Path) -> str:
    from src.tables import build_tables, collect, to_markdown

    metrics = out / "metrics"
    shutil.rmtree(metrics, ignore_errors=True)
    roots = {str(work.resolve()): "<work>", str(REPO): "."}
    files = sorted((work / "table4").rglob("metrics.json"))
    for path in files:
        target = metrics / path.relative_to(work / "table4")
        atomic_write_text(target, json.dumps(relative(json.loads(path.read_text()), roots), indent=1) + "\n")
    text = to_markdown({TITLE: build_tables(collect([metrics]))[TITLE]})
    atomic_write_text(out / "table.md", text.replace(f"### {TITLE}\n\n", ""))
    seconds = sum(r["seconds"] for r in runs)
    lines = [
        f"Made by `python scripts/table4_synthetic.py --docs` on {time.strftime('%Y-%m-%d')} "
        f"({platform.machine()}, {os.cpu_count()} CPU cores, no GPU): {len(files)} metrics files in "
        f"{seconds:.0f} s of wall time.",
        "",
        "| command | wall time |",
        "|---|---|",
    ]
    lines += [f"| `{r['command']}` | {r['seconds']:.0f} s |" for r in runs]
    atomic_write_text(out / "run.md", "\n".join(lines) + "\n")
    return text


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python scripts/table4_synthetic.py", description=__doc__.split("\n\n")[0])
    # Outside the repository: prepare refuses to write MANO/ARCTIC-format data into it, even synthetic.
    parser.add_argument(
        "--work",
        default=str(Path(tempfile.gettempdir()) / "artigrasp_table4_synthetic"),
        help="where the synthetic inputs, the data and the runs go (emptied first)",
    )
    parser.add_argument("--scale", default="smoke", choices=("smoke", "cpu"))
    parser.add_argument("--docs", action="store_true", help="keep the results in docs/data/table4/")
    return parser.parse_args(argv)


def main(argv=None) -> None:
    args = parse_args(argv)
    work = Path(args.work).resolve()
    shutil.rmtree(work, ignore_errors=True)
    inputs = write_inputs(work / "inputs")
    env = {**os.environ, "ARTIGRASP_DATA": str(work / "data"), "PYTHONUNBUFFERED": "1"}
    runs = []
    for command in commands(work, inputs, args.scale):
        shown = " ".join(["python", *command]).replace(str(work), "<work>")
        print(f"[table4] {shown}", flush=True)
        t0 = time.time()
        subprocess.run([sys.executable, *command], cwd=REPO, check=True, env=env)
        runs.append({"command": shown, "seconds": round(time.time() - t0, 1)})
    if args.docs:
        keep_for_docs(work, runs, REPO / "docs" / "data" / "table4")
        print(f"[table4] kept in {REPO / 'docs' / 'data' / 'table4'}")


if __name__ == "__main__":
    main()
