"""The trial runner and the evaluation against a small env implementing the task-env contract,
and the articulation protocol on the real ArtiGrasp-Articulate-v1 env (smoke scale)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest
import torch

from src.config.schema import EvalSettings, GraspTask
from src.eval.protocols import PROTOCOLS
from src.eval.runner import run_trials, zero_policy
from src.eval.trials import articulation_trials, grasp_trials
from tests.conftest import compose_cfg

STEPS = 30


def rotvec_to_quat(rotvec: torch.Tensor) -> torch.Tensor:
    angle = rotvec.norm(dim=-1, keepdim=True)
    axis = rotvec / angle.clamp_min(1e-12)
    return torch.cat((torch.cos(angle / 2), torch.sin(angle / 2) * axis), -1)


class FakeContractEnv:
    """K sub-scenes obeying the task-env contract with made-up dynamics.

    The part (articulate) or the base (grasp) moves a fifth of the way to its target each step and
    the base turns to its target orientation at step 5. Reference 1 of each kind fails on purpose:
    its lid slips shut after step 10, its grasped object drops after step 10.
    """

    def __init__(self, num_envs=3, kind="articulate", sides=("right",), obj="box"):
        self.num_envs, self.kind, self.sides, self.device = num_envs, kind, tuple(sides), torch.device("cpu")
        self.bank = SimpleNamespace(
            references=[
                SimpleNamespace(object=obj, kind=kind, name=f"{obj}_{kind}_{i}", active_sides=("right",))
                for i in range(2)
            ]
        )
        self.reference_dir = "/fake/references"
        self.resets, self.closed = [], False

    def _per_env(self, options, key, default):
        value = options.get(key, default)
        value = torch.as_tensor(value, dtype=torch.float32)
        return (
            value.expand(self.num_envs, *value.shape[1:])
            if value.ndim and value.shape[0] == self.num_envs
            else value.expand(self.num_envs, *value.shape)
        )

    def reset(self, seed=None, options=None):
        options = dict(options or {})
        self.resets.append({"seed": seed, **options})
        k = self.num_envs
        self.ref = self._per_env(options, "reference_index", 0).long().clone()
        self.target_angle = self._per_env(options, "target_angle", 0.5).clone()
        offset = self._per_env(options, "target_base_offset", torch.zeros(6)).reshape(k, 6)
        self.pos0 = torch.tensor([[0.0, 0.0, 0.1]]).repeat(k, 1)
        self.quat0 = torch.tensor([[1.0, 0.0, 0.0, 0.0]]).repeat(k, 1)
        self.target_pos, self.target_quat = self.pos0 + offset[:, :3], rotvec_to_quat(offset[:, 3:])
        self.pos, self.quat, self.angle, self.t = self.pos0.clone(), self.quat0.clone(), torch.zeros(k), 0
        return self._obs(), self._info()

    def step(self, actions):
        assert set(actions) == set(self.sides) and all(a.shape == (self.num_envs, 51) for a in actions.values())
        self.t += 1
        failing = (self.ref == 1) & (self.t > 10)
        if self.kind == "articulate":
            self.angle = torch.where(
                failing, torch.zeros_like(self.angle), self.angle + 0.2 * (self.target_angle - self.angle)
            )
        else:
            self.pos = torch.where(failing[:, None], self.pos0, self.pos + 0.2 * (self.target_pos - self.pos))
            if self.t >= 5:
                self.quat = self.target_quat.clone()
        return self._obs(), torch.zeros(self.num_envs), None, None, self._info()

    def _obs(self):
        return {"extra": {s: torch.zeros(self.num_envs, 8) for s in self.sides}}

    def _info(self):
        k = self.num_envs
        return {
            "success": torch.zeros(k, dtype=torch.bool),
            "fail": torch.zeros(k, dtype=torch.bool),
            "angle": self.angle.clone(),
            "target_angle": self.target_angle.clone(),
            "base_pos": self.pos.clone(),
            "base_quat": self.quat.clone(),
            "base_pos_init": self.pos0.clone(),
            "base_quat_init": self.quat0.clone(),
            "target_base_pos": self.target_pos.clone(),
            "target_base_quat": self.target_quat.clone(),
            "hand_qpos": {s: torch.full((k, 51), float(self.t)) for s in self.sides},
        }

    def close(self):
        self.closed = True


def score_all(results):
    from src.eval.report import score_motion

    return [score_motion(i, m, f) for i, (m, f) in enumerate(results)]


def test_articulation_trials_batched_and_padded_on_the_fake_env():
    env = FakeContractEnv(num_envs=3)
    trials = articulation_trials(
        env.bank.references, EvalSettings().target_angles
    )  # 2 references x 5 angles = 10 trials
    results = run_trials(env, trials, zero_policy(3), STEPS, "articulate", seed=7, progress=False)
    assert len(results) == 10
    batches = env.resets
    assert len(batches) == 4 and [b["seed"] for b in batches] == [7, 10, 13, 16]
    assert batches[-1]["target_angle"].tolist() == [1.5, 1.5, 1.5]  # trial 9, padded with copies of itself
    assert all(b["noise"] is False for b in batches)
    for (motion, _), trial in zip(results, trials):
        assert motion.num_steps == STEPS + 1  # the reset state, then one row per step
        assert motion.metadata["target_angle"] == pytest.approx(trial["target_angle"])
        assert motion.metadata["reference"] == trial["reference"]
    rows = score_all(results)
    assert [r["suc_a"] for r in rows] == [1.0] * 5 + [0.0] * 5  # reference 1's lid slips shut
    assert all(r["track_a"] == 1.0 for r in rows[:5]) and all(r["aae"] < 0.01 for r in rows[:5])


def test_grasp_targets_reach_the_env_and_the_metrics_on_the_fake_env():
    env = FakeContractEnv(num_envs=4, kind="grasp")
    trials = grasp_trials(env.bank.references, 3, GraspTask().target_base, seed=1)
    results = run_trials(env, trials, zero_policy(4), STEPS, "grasp", seed=0, progress=False)
    sent = torch.cat([r["target_base_offset"] for r in env.resets])[:6]
    torch.testing.assert_close(sent, torch.tensor([t["target_base_offset"] for t in trials]))
    for (motion, _), trial in zip(results, trials):
        target = torch.tensor(motion.metadata["target_base_pose"][:3])
        torch.testing.assert_close(
            target, torch.tensor([0.0, 0.0, 0.1]) + torch.tensor(trial["target_base_offset"][:3])
        )
    rows = score_all(results)
    assert [r["suc_g"] for r in rows] == [1.0] * 3 + [0.0] * 3  # reference 1 drops the object
    assert all(r["pe"] < 0.01 and r["ae"] < 1e-5 and r["track_g"] == 1.0 for r in rows[:3])


def test_evaluate_writes_metrics_trials_and_motions_that_score_the_same(tmp_path, monkeypatch):
    import src.eval.evaluation as evaluate

    built = []

    def fake_env(cfg, hands, fix_base, seed=None, objects=(), **kwargs):
        built.append({"objects": objects, "fix_base": fix_base, **kwargs})
        return FakeContractEnv(num_envs=int(cfg.sim.num_envs), obj=objects[0])

    monkeypatch.setattr(evaluate, "make_batched_env", fake_env)
    cfg = compose_cfg(
        [
            "method=pd_ik",
            "objects.names=[box,laptop]",
            "sim.num_envs=4",
            "eval.save_motions=true",
            f"task.episode_length={STEPS}",
        ],
        config_name="evaluate",
    )
    evaluate.evaluate(cfg, None, tmp_path / "eval", "articulate", fix_base=False)
    assert [b["objects"] for b in built] == [("box",), ("laptop",)]
    assert all(b["fix_base"] is False for b in built)  # free base
    from src.envs.factory import gym_kwargs

    assert gym_kwargs(cfg, ["right"], False)["cfg"].method.residual_base == "reference"  # PD+IK: the env's own
    written = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert written["n_trials"] == 20 and written["method"] == "pd_ik" and written["base"] == "free"
    assert written["suc_a"] == pytest.approx(0.5) and set(written["per_object"]) == {"box", "laptop"}
    assert {k for k in ("suc_g", "pe", "ae", "suc_t", "track_g") if k in written} == set()
    assert set(PROTOCOLS["articulate"].metric_keys) <= set(written)
    assert len((tmp_path / "eval" / "trials.csv").read_text().splitlines()) == 21
    assert len(list((tmp_path / "eval" / "motions").glob("*.npz"))) == 20
    # The saved motions alone give the same numbers.
    rescored = evaluate.score(str(tmp_path / "eval" / "motions"), tmp_path / "rescored")
    for key in PROTOCOLS["articulate"].metric_keys:
        assert rescored[key] == pytest.approx(written[key])
    assert rescored["method"] == "pd_ik"


def test_articulation_protocol_on_the_real_env(tmp_path):
    """PD+IK on the procedural box: trials, metrics.json and valid motion files from the real env."""
    from src.eval.evaluation import evaluate
    from src.eval.motion import load_motion

    cfg = compose_cfg(
        [
            "method=pd_ik",
            "task.hands=[right]",
            "objects.names=[box]",
            "task.episode_length=10",
            "eval.target_angles=[0.5,1.0]",
            "eval.save_motions=true",
            "eval.max_references=1",
        ],
        config_name="evaluate",
    )
    doc = evaluate(cfg, None, tmp_path, "articulate", fix_base=True)
    assert doc["n_trials"] == 2 and doc["sd"] == 0.0  # fixed base
    assert 0.0 <= doc["suc_a"] <= 1.0 and doc["aae"] > 0.0
    motions = [load_motion(p) for p in sorted((tmp_path / "motions").glob("*.npz"))]
    assert [m.metadata["target_angle"] for m in motions] == [0.5, 1.0]
    assert all(m.num_steps == 11 and m.active == {"right": True, "left": False} for m in motions)
    assert "assets/references/procedural" in doc["reference_dir"][0]
    assert doc["reference_files"][0].endswith("train/box.json")


def test_grasp_protocol_on_the_real_env(tmp_path):
    """PD+IK on the grasp env with a grasp reference: targets reach the env and the metrics agree."""
    import numpy as np

    from src.envs.references import default_reference_dir, reference_file
    from src.eval.evaluation import evaluate
    from src.eval.motion import load_motion

    shipped = json.loads(reference_file(default_reference_dir(), "train", "box").read_text())
    right = next(r for r in shipped["references"] if r["name"].startswith("box_articulate_right"))
    shipped["references"] = [{**right, "kind": "grasp", "part": "bottom", "name": "box_grasp_right"}]
    (tmp_path / "refs").mkdir()
    (tmp_path / "refs" / "box.json").write_text(json.dumps(shipped))
    cfg = compose_cfg(
        [
            "method=pd_ik",
            "task=grasp",
            "task.hands=[right]",
            "objects.names=[box]",
            f"objects.reference_dir={tmp_path / 'refs'}",
            "task.grasp_steps=5",
            "eval.synthesis_steps=5",
            "eval.grasp_poses=2",
            "eval.save_motions=true",
        ],
        config_name="evaluate",
    )
    doc = evaluate(cfg, None, tmp_path / "out", "grasp", fix_base=False)
    assert doc["n_trials"] == 2 and doc["episode_steps"] == 10 and set(PROTOCOLS["grasp"].metric_keys) <= set(doc)
    for path in sorted((tmp_path / "out" / "motions").glob("*.npz")):
        motion = load_motion(path)
        initial, target = np.array(motion.metadata["initial_base_pose"]), np.array(motion.metadata["target_base_pose"])
        # The target base pose is the initial one moved by the trial's offset.
        np.testing.assert_allclose(target[:3] - initial[:3], motion.metadata["target_base_offset"][:3], atol=1e-5)
        assert motion.num_steps == 11


@pytest.mark.slow
def test_worker_processes_score_the_same_trials_as_one_env(tmp_path):
    """sim.num_envs=2 on the CPU backend: two worker processes, each given its own trials."""
    import csv

    from src.eval.evaluation import evaluate

    rows = {}
    for num_envs in (1, 2):
        cfg = compose_cfg(
            [
                "method=pd_ik",
                "task.hands=[right]",
                "objects.names=[box]",
                "task.episode_length=10",
                "eval.target_angles=[0.5,1.0,1.5]",
                "eval.max_references=1",
                f"sim.num_envs={num_envs}",
            ],
            config_name="evaluate",
        )
        evaluate(cfg, None, tmp_path / str(num_envs), "articulate", fix_base=False)
        rows[num_envs] = list(csv.DictReader((tmp_path / str(num_envs) / "trials.csv").open()))
    assert [r["target_angle"] for r in rows[2]] == ["0.5", "1.0", "1.5"]
    # Not bit-equal: PhysX carries solver state (contact warm starts) over a reset, so an episode run
    # after another in the same scene ends a fraction of a milliradian away from one run first.
    for one, two in zip(rows[1], rows[2]):
        assert float(two["aae"]) == pytest.approx(float(one["aae"]), abs=5e-3)
        assert float(two["sd"]) == pytest.approx(float(one["sd"]), abs=1e-3)


def test_dynamic_protocol_on_the_real_env(tmp_path):
    """PD+IK through the composed sequence: one trial per grasp x articulation pair; nothing moves
    the box, so PE, AE and AAE are the trial's own target offsets."""
    import math

    from src.envs.references import default_reference_dir, reference_file
    from src.eval.evaluation import evaluate

    shipped = json.loads(reference_file(default_reference_dir(), "train", "box").read_text())
    right = next(r for r in shipped["references"] if r["name"].startswith("box_articulate_right"))
    shipped["references"] = [{**right, "kind": "grasp", "part": "bottom", "name": "box_grasp_right"}, right]
    (tmp_path / "refs").mkdir()
    (tmp_path / "refs" / "box.json").write_text(json.dumps(shipped))
    stages = [f"task.sequence.{s}_steps=2" for s in ("grasp", "lift", "relocate", "release", "transit", "articulate")]
    cfg = compose_cfg(
        [
            "method=pd_ik",
            "task=dynamic",
            "task.hands=[right]",
            "objects.names=[box]",
            f"objects.reference_dir={tmp_path / 'refs'}",
            *stages,
        ],
        config_name="evaluate",
    )
    doc = evaluate(cfg, None, tmp_path / "out", "dynamic", fix_base=False)
    assert doc["n_trials"] == 1 and doc["episode_steps"] == 12 and set(PROTOCOLS["dynamic"].metric_keys) <= set(doc)
    import csv

    (row,) = csv.DictReader((tmp_path / "out" / "trials.csv").open())
    offset = [float(row[f"target_{k}"]) for k in ("dx", "dy", "dz", "rx", "ry", "rz")]
    assert doc["pe"] == pytest.approx(math.hypot(offset[0], offset[1]), abs=1e-3)
    assert doc["ae"] == pytest.approx(abs(offset[5]), abs=1e-3)
    assert doc["aae"] == pytest.approx(float(row["target_angle"]), abs=1e-3) and doc["suc_t"] == 0.0
