"""``references.noise=<preset>``: clean references perturbed with an estimator's error statistics,
so the Table IV study runs without image predictions (the procedural objects too)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from src.assets.hand import open_hand_geometry
from src.envs.references import ReferenceBank, pose_source
from src.references.noise import PRESETS, NoisePreset, noisy_reference_dir, perturb, resolve_preset
from src.references.schema import HandReference, Reference, load_references
from tests.conftest import compose_cfg

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "assets" / "references" / "procedural"


def mid_range_reference(name: str = "ref") -> Reference:
    geom = open_hand_geometry("right")
    q = (np.asarray(geom.joint_lower[6:]) + np.asarray(geom.joint_upper[6:])) / 2
    hand = HandReference(True, q.tolist(), [0.1, 0.0, 0.05], [1.0, 0.0, 0.0, 0.0], [1.0] + [0.0] * 15)
    return Reference(
        "box",
        "grasp",
        "bottom",
        [0, 0, 0],
        [1, 0, 0, 0],
        0.0,
        {"right": hand},
        name=name,
        provenance={"source": "arctic", "pose_source": "mocap", "frame": 7},
    )


def test_a_perturbed_reference_says_what_it_was_drawn_from_and_is_reproducible():
    preset = PRESETS["arcticnet_sf"]
    ref = mid_range_reference()
    a, b, other = perturb(ref, preset, seed=0), perturb(ref, preset, seed=0), perturb(ref, preset, seed=1)
    assert a.hands["right"].finger_q == b.hands["right"].finger_q != other.hands["right"].finger_q
    assert a.name == "ref_noise_arcticnet_sf" and pose_source(a) == "noise:arcticnet_sf"
    assert a.provenance["twin"] == "ref" and a.provenance["frame"] == 7 and a.provenance["noise"]["seed"] == 0
    assert a.hands["right"].contacts == ref.hands["right"].contacts  # the targets of the recorded pose
    a.validate("perturbed")  # unit quaternion, finite, the right lengths
    geom = open_hand_geometry("right")
    wild = perturb(ref, NoisePreset("wild", "test", (5.0,) * 15, 0.0, 0.0))
    assert np.all(np.asarray(wild.hands["right"].finger_q) <= np.asarray(geom.joint_upper[6:]) + 1e-12)
    assert np.all(np.asarray(wild.hands["right"].finger_q) >= np.asarray(geom.joint_lower[6:]) - 1e-12)


def test_the_draws_have_the_presets_spread():
    preset = NoisePreset("test", "test", tuple(np.linspace(0.01, 0.05, 15)), 0.02, 0.1)
    ref = mid_range_reference()
    draws = [perturb(mid_range_reference(f"r{i}"), preset) for i in range(800)]
    dq = np.array([d.hands["right"].finger_q for d in draws]) - np.asarray(ref.hands["right"].finger_q)
    np.testing.assert_allclose(dq.reshape(-1, 15, 3).std(axis=(0, 2)), preset.finger_joint_std, rtol=0.1)
    dp = np.array([d.hands["right"].wrist_pos_p for d in draws]) - np.asarray(ref.hands["right"].wrist_pos_p)
    np.testing.assert_allclose(dp.std(axis=0), [0.02] * 3, rtol=0.1)
    rotvec = Rotation.from_quat([np.roll(d.hands["right"].wrist_quat_p, -1) for d in draws]).as_rotvec()
    np.testing.assert_allclose(rotvec.std(axis=0), [0.1] * 3, rtol=0.1)


def test_a_preset_is_a_name_or_a_measured_file_and_bad_ones_are_named(tmp_path):
    assert resolve_preset("arcticnet_sf") is PRESETS["arcticnet_sf"]
    assert "assumed" in PRESETS["arcticnet_sf"].source  # the table says its numbers are not measured
    measured = tmp_path / "errors.json"
    measured.write_text(json.dumps({"finger_joint_std": [0.1] * 15, "wrist_pos_std": 0.03, "wrist_rot_std": 0.2}))
    preset = resolve_preset(measured)
    assert preset.name == "errors" and preset.wrist_pos_std == 0.03 and preset.source == str(measured)
    with pytest.raises(ValueError, match=r"references.noise='nope' is unknown: choose a preset \['arcticnet_sf'\]"):
        resolve_preset("nope")
    measured.write_text(json.dumps({"finger_joint_std": [0.1] * 14, "wrist_pos_std": 0.03, "wrist_rot_std": 0.2}))
    with pytest.raises(ValueError, match="finger_joint_std needs 15 values"):
        resolve_preset(measured)


def test_the_config_key_gives_the_env_a_perturbed_copy_of_its_references(tmp_path, monkeypatch):
    from src.envs.factory import gym_kwargs

    monkeypatch.setenv("ARTIGRASP_DATA", str(tmp_path))
    clean = gym_kwargs(compose_cfg(["objects.names=[box]"]), ["right"], True)
    assert (
        "reference_dir" not in clean and clean["cfg"].objects.reference_dir is None
    )  # the shipped references, untouched
    cfg = compose_cfg(["objects.names=[box]", "objects.reference_split=test", "references.noise=arcticnet_sf"])
    noisy = Path(gym_kwargs(cfg, ["right"], True)["reference_dir"])
    assert noisy.parent == tmp_path / "cache" / "references_noise" and noisy.name.startswith("arcticnet_sf-")
    refs, originals = load_references(noisy / "test" / "box.json"), load_references(SHIPPED / "test" / "box.json")
    assert [r.provenance["twin"] for r in refs] == [r.name for r in originals]
    assert all(a.hands[s].finger_q != b.hands[s].finger_q for a, b in zip(refs, originals) for s in a.active_sides)
    assert Path(gym_kwargs(cfg, ["right"], True)["reference_dir"]) == noisy  # cached, the same draw
    other = compose_cfg(
        [
            "objects.names=[box]",
            "objects.reference_split=test",
            "references.noise=arcticnet_sf",
            "references.noise_seed=1",
        ]
    )
    assert Path(gym_kwargs(other, ["right"], True)["reference_dir"]) != noisy
    bank = ReferenceBank(["box"], noisy, ["grasp", "articulate"], ["right", "left"], split="test")
    assert bank.reference_source == "noise:arcticnet_sf"
    assert ReferenceBank(["box"], SHIPPED, ["grasp"], ["right", "left"], split="test").reference_source == "mocap"
    with pytest.raises(ValueError, match="references.noise='typo' is unknown"):
        gym_kwargs(compose_cfg(["objects.names=[box]", "references.noise=typo"]), ["right"], True)
    with pytest.raises(FileNotFoundError, match=r"references.noise=arcticnet_sf: reference file .*nowhere"):
        noisy_reference_dir({"box": tmp_path / "nowhere" / "box.json"}, "test", "arcticnet_sf")


@pytest.mark.slow  # an evaluation process (~20-60 s on a busy CPU)
def test_an_evaluation_records_its_reference_source(tmp_path):
    out = tmp_path / "eval"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "src.evaluate",
            "method=pd_ik",
            "protocol=articulate",
            "objects.names=[box]",
            "objects.reference_split=test",
            "references.noise=arcticnet_sf",
            "eval.max_references=1",
            "eval.target_angles=[1.0]",
            "task.episode_length=5",
            "sim.num_envs=1",
            f"hydra.run.dir={out}",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "ARTIGRASP_DATA": str(tmp_path / "data")},
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["reference_source"] == "noise:arcticnet_sf"
    assert all("references_noise" in f for f in metrics["reference_files"])
