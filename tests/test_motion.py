"""Motion files: save/load, errors that name the file and the key, and scoring them alone."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from src.eval.motion import Motion, MotionFormatError, load_motion, motion_arrays, save_motion

REPO = Path(__file__).resolve().parents[1]


def lid_motion(final_angle=0.9, target_angle=1.0, steps=30, obj="box"):
    """A right hand opening a lid linearly to ``final_angle`` on a fixed base."""
    return Motion(
        hand_qpos={"right": np.full((steps, 51), 0.1)},
        active={"right": True},
        object_base_pose=np.tile([0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0], (steps, 1)),
        object_angle=np.linspace(0.0, final_angle, steps),
        time=np.arange(steps) * 0.01,
        metadata={
            "protocol": "articulate",
            "object": obj,
            "initial_base_pose": [0, 0, 0.1, 1, 0, 0, 0],
            "target_base_pose": [0, 0, 0.1, 1, 0, 0, 0],
            "target_angle": target_angle,
        },
    )


def test_round_trip_and_an_absent_hand(tmp_path):
    path = save_motion(tmp_path / "m.npz", lid_motion())
    loaded = load_motion(path)
    np.testing.assert_allclose(loaded.object_angle, lid_motion().object_angle)
    assert loaded.active == {"right": True, "left": False}
    assert loaded.hand_qpos["left"].shape == (30, 51) and not loaded.hand_qpos["left"].any()
    assert loaded.metadata["target_angle"] == 1.0 and loaded.metadata["format_version"] == 1
    assert not list(tmp_path.glob("*.tmp"))  # written atomically


def write_arrays(path, **changes):
    arrays = motion_arrays(lid_motion())
    for key, value in changes.items():
        if value is None:
            del arrays[key]
        else:
            arrays[key] = value
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    "changes, key",
    [
        ({"object_angle": None}, "object_angle"),
        ({"hand_qpos_left": None}, "hand_qpos_left"),
        ({"object_base_pose": np.zeros((30, 6))}, "object_base_pose"),
        ({"hand_qpos_right": np.zeros((29, 51))}, "hand_qpos_right"),
        ({"object_angle": np.r_[np.zeros(29), np.nan]}, "object_angle"),
        ({"time": np.zeros(30)}, "time"),
        ({"active_left": np.array(0.0)}, "active_left"),
        ({"metadata": np.array(json.dumps({"protocol": "articulate"}))}, "metadata"),
    ],
)
def test_a_bad_motion_file_names_the_file_and_the_key(tmp_path, changes, key):
    path = write_arrays(tmp_path / "bad.npz", **changes)
    with pytest.raises(MotionFormatError) as err:
        load_motion(path)
    assert str(path) in str(err.value) and repr(key) in str(err.value)


def test_score_a_folder_of_motion_files(tmp_path):
    from src.eval.evaluation import score

    folder = tmp_path / "motions"
    save_motion(folder / "a.npz", lid_motion(final_angle=0.95, target_angle=1.0))  # success, tracked
    save_motion(folder / "b.npz", lid_motion(final_angle=0.2, target_angle=0.5))  # never opened 0.3 rad
    doc = score(str(folder), tmp_path / "out")
    assert doc["n_trials"] == 2 and doc["protocol"] == "articulate"
    assert doc["suc_a"] == pytest.approx(0.5) and doc["track_a"] == pytest.approx(0.5)
    assert doc["aae"] == pytest.approx((0.05 + 0.3) / 2)
    assert "suc_g" not in doc and "suc_t" not in doc  # keys of other protocols are absent
    written = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert written["suc_a"] == doc["suc_a"]
    assert len((tmp_path / "out" / "trials.csv").read_text().splitlines()) == 3


def test_score_cli_on_a_motion_file_and_a_bad_one(tmp_path):
    save_motion(tmp_path / "ok" / "a.npz", lid_motion())
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "src.evaluate", f"score={tmp_path / 'ok' / 'a.npz'}", f"hydra.run.dir={out}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads((out / "metrics.json").read_text())["suc_a"] == 1.0
    bad = write_arrays(tmp_path / "bad.npz", object_base_pose=None)
    proc = subprocess.run(
        [sys.executable, "-m", "src.evaluate", f"score={bad}", f"hydra.run.dir={tmp_path / 'o2'}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode != 0 and "bad.npz" in proc.stderr and "'object_base_pose'" in proc.stderr
