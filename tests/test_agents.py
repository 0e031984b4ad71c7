"""Hand agent classes: uids that name the same (side, URDF, gains) in every process."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

from src.envs.agents import OPEN_HAND_URDF, make_hand_agent, shipped_gains

REPO = Path(__file__).resolve().parents[1]
PRINT_UID = (
    "from src.envs.agents import OPEN_HAND_URDF, make_hand_agent; "
    "print(make_hand_agent('right', str(OPEN_HAND_URDF['right'])).uid)"
)


def uid_in_fresh_process(seed: str) -> str:
    # PYTHONHASHSEED differs on purpose: a uid built on hash() would differ between the two.
    out = subprocess.run(
        [sys.executable, "-c", PRINT_UID],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
        env={"PYTHONHASHSEED": seed, "PATH": "/usr/bin:/bin"},
        timeout=120,
    )
    return out.stdout.strip().splitlines()[-1]


def test_uid_is_the_same_in_two_processes():
    first, second = uid_in_fresh_process("1"), uid_in_fresh_process("2")
    assert first == second == make_hand_agent("right", str(OPEN_HAND_URDF["right"])).uid
    assert first.startswith("artigrasp_hand_right_")


def test_uid_changes_with_gains_and_side():
    urdf = str(OPEN_HAND_URDF["right"])
    base = make_hand_agent("right", urdf).uid
    assert make_hand_agent("right", urdf, shipped_gains()).uid == base  # None means the shipped gains
    assert make_hand_agent("right", urdf, replace(shipped_gains(), finger_p=shipped_gains().finger_p + 10)).uid != base
    assert make_hand_agent("left", str(OPEN_HAND_URDF["left"])).uid.startswith("artigrasp_hand_left_")
