"""The user's commands, run for the docs' pictures: entry points as processes, never as imports.

:mod:`src.viz.figures` and :mod:`src.viz.export` make their examples from what a reader's own
``python -m src.evaluate`` or ``python -m src.generate`` writes, so they run those commands from the
repository root rather than import the entry points (tests/test_layers.py).
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def run_command(module: str, *args: str) -> None:
    """``python -m <module> <args>`` from the repository root, as the docs show it."""
    subprocess.run([sys.executable, "-m", module, *args], cwd=REPO, check=True)


def pd_ik_motion(protocol: str, work: Path, extra: Sequence[str] = ()) -> Path:
    """One PD+IK trial of ``protocol`` on the box (right hand) saved as a motion file."""
    out = work / f"pd_ik_{protocol}"
    run_command(
        "src.evaluate",
        "method=pd_ik",
        f"protocol={protocol}",
        "task.hands=[right]",
        "objects.names=[box]",
        "eval.max_references=1",
        "eval.target_angles=[1.0]",
        "eval.grasp_poses=1",
        "eval.save_motions=true",
        *extra,
        f"hydra.run.dir={out}",
    )
    return sorted((out / "motions").glob("*.npz"))[0]


def box_sequence(work: Path) -> Path:
    """The dynamic task's composed sequence on the box (right hand) as ``python -m src.generate`` writes
    it: its run dir (``chain.npz``, ``chain.glb``, ``sequence.json``)."""
    run = work / "sequence"
    run_command(
        "src.generate",
        "generate.objects=[box]",
        "task.hands=[right]",
        "generate.keyframes=0",
        "generate.video=false",
        f"hydra.run.dir={run}",
    )
    return run
