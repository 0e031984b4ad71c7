"""The protocol registry: the paper's protocols, and a newly registered one reaching every reader
(trials, metrics, motion files, the preflight check, the base rule) with no other edit."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from src.config_check import ConfigError, check_config
from src.eval.motion import Motion, load_motion, save_motion
from src.eval.protocols import PROTOCOLS, Protocol, aggregate, get_protocol, register_protocol, trial_metrics
from tests.conftest import compose_cfg


@pytest.fixture
def lift():
    """A protocol "lift" scored as grasp, registered for one test."""
    protocol = register_protocol(dataclasses.replace(PROTOCOLS["grasp"], name="lift"))
    yield protocol
    del PROTOCOLS["lift"]


def lifted_motion(protocol: str) -> Motion:
    steps = 4
    pos = np.array([[0.0, 0.0, 0.1], [0.0, 0.0, 0.15], [0.0, 0.0, 0.25], [0.0, 0.0, 0.3]])
    return Motion(
        hand_qpos={"right": np.zeros((steps, 51))},
        active={"right": True, "left": False},
        object_base_pose=np.concatenate((pos, np.tile([1.0, 0, 0, 0], (steps, 1))), 1),
        object_angle=np.zeros(steps),
        time=np.arange(steps) * 0.01,
        metadata={
            "protocol": protocol,
            "object": "box",
            "initial_base_pose": [0, 0, 0.1, 1, 0, 0, 0],
            "target_base_pose": [0, 0, 0.3, 1, 0, 0, 0],
            "target_angle": 0.0,
        },
    )


def test_the_papers_protocols_and_their_rules():
    assert list(PROTOCOLS)[:3] == ["grasp", "articulate", "dynamic"]
    assert PROTOCOLS["grasp"].metric_keys == ("suc_g", "pe", "ae", "track_g")
    assert PROTOCOLS["articulate"].metric_keys == ("suc_a", "aae", "sd", "track_a")
    assert PROTOCOLS["dynamic"].metric_keys == ("suc_t", "pe", "ae", "aae")
    # Grasp and dynamic trials lift the base; articulation keeps the trained phase's setting.
    assert not PROTOCOLS["grasp"].fix_base(trained=True) and not PROTOCOLS["dynamic"].fix_base(trained=True)
    assert PROTOCOLS["articulate"].fix_base(trained=False) is False
    assert PROTOCOLS["articulate"].fix_base(trained=None) is True  # unknown phase: phase 1's fixed base
    cfg = compose_cfg(["task=grasp"], config_name="evaluate")
    assert PROTOCOLS["grasp"].episode(cfg) == {"episode_length": 300 + 300}
    assert PROTOCOLS["articulate"].episode(cfg) == {}


def test_bad_registrations_fail_when_registered():
    with pytest.raises(ValueError, match="'grasp' is registered twice"):
        register_protocol(PROTOCOLS["grasp"])
    with pytest.raises(ValueError, match=r"metric keys \['height'\] are not metrics"):
        register_protocol(dataclasses.replace(PROTOCOLS["grasp"], name="x", metric_keys=("suc_g", "height")))
    with pytest.raises(ValueError, match="base='floating'; choose one of"):
        register_protocol(
            Protocol("x", PROTOCOLS["grasp"].trials, PROTOCOLS["grasp"].metrics, ("pe",), base="floating")
        )
    assert "x" not in PROTOCOLS
    with pytest.raises(ValueError, match=r"protocol='lift': choose one of \['grasp', 'articulate', 'dynamic'"):
        get_protocol("lift")


def test_a_registered_protocol_reaches_metrics_and_motion_files(lift, tmp_path):
    from src.tables import collect

    row = trial_metrics(lifted_motion("lift"))
    assert row["suc_g"] == 1.0 and row["pe"] == pytest.approx(0.0) and "suc_a" not in row
    assert aggregate([row], "lift") == {k: row[k] for k in lift.metric_keys}
    path = save_motion(tmp_path / "lift.npz", lifted_motion("lift"))  # the file check accepts it
    assert load_motion(path).metadata["protocol"] == "lift"
    # The paper's tables have no column for it: its metrics.json is left out of them, not an error.
    (tmp_path / "metrics.json").write_text(json.dumps({"protocol": "lift", "method": "artigrasp", "suc_g": 1.0}))
    assert collect([tmp_path]) == []


def test_an_unregistered_protocol_is_refused_before_anything_runs():
    from src.eval.motion import MotionFormatError

    with pytest.raises(MotionFormatError, match="metadata 'protocol' is 'lift'; expected one of"):
        save_motion("/nonexistent/lift.npz", lifted_motion("lift"))
    # Training that would evaluate an unregistered protocol fails in the preflight, not after training.
    cfg = compose_cfg(["experiment=smoke", "eval.after_train=true", "eval.protocols=[grasp,lift]"])
    with pytest.raises(
        ConfigError,
        match="eval.protocols: protocol 'lift' is not registered; choose from grasp, "
        "articulate, dynamic, register it in src/eval/protocols.py",
    ):
        check_config(cfg, "train")
    # The task's own protocol, when eval.protocols is not given: a new task with no registry entry.
    own = compose_cfg(["experiment=smoke", "task=grasp", "eval.after_train=true"])
    own.task.name = "lift"
    with pytest.raises(
        ConfigError,
        match=r"task=lift \(eval.after_train runs its protocol\): protocol 'lift' is not "
        "registered",
    ):
        check_config(own, "train")
    evaluate_cfg = compose_cfg(["method=pd_ik", "protocol=lift"], config_name="evaluate")
    with pytest.raises(ConfigError, match="protocol=lift is unknown; choose one of grasp, articulate, dynamic"):
        check_config(evaluate_cfg, "evaluate")


def test_the_preflight_checks_a_registered_protocols_task_config(lift):
    # Registered, but another task's run cannot evaluate it: conf/task/lift.yaml does not exist.
    cfg = compose_cfg(["experiment=smoke", "eval.after_train=true", "eval.protocols=[lift]"])
    with pytest.raises(
        ConfigError, match=r"protocol 'lift' runs on the task config .*conf/task/lift.yaml, which does not exist"
    ):
        check_config(cfg, "train")
    check_config(
        compose_cfg(["experiment=smoke", "eval.after_train=true", "eval.protocols=[grasp,articulate]"]), "train"
    )


def test_the_base_rule_of_a_registered_protocol_decides_the_evaluations_base(lift):
    from src.eval.evaluation import default_fix_base

    cfg = compose_cfg(["method=pd_ik"], config_name="evaluate")
    assert default_fix_base(cfg, None, "lift") is False
    fixed = register_protocol(dataclasses.replace(lift, name="lift_fixed", base="fixed"))
    try:
        assert default_fix_base(cfg, None, fixed.name) is True
    finally:
        del PROTOCOLS["lift_fixed"]
