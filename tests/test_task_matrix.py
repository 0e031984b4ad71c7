"""Every task x curriculum composes and trains (smoke scale, both hands, in-process)."""

from __future__ import annotations

import pytest

from src.rl.checkpoints import latest_checkpoint, load_hand_state
from src.rl.curriculum import phases_from_config
from src.train import run_phase
from tests.conftest import compose_cfg

TASKS = ("grasp", "articulate", "dynamic")
SMOKE = [
    "experiment=smoke",
    "task.hands=[right,left]",
    "task.episode_length=8",
    "agent.num_steps_per_env=8",
    "train.iterations=1",
]


def train_all_phases(overrides, run_dir):
    cfg = compose_cfg([*SMOKE, *overrides])
    phases = phases_from_config(cfg)
    return [run_phase(cfg, phases, i, run_dir) for i in range(len(phases))], phases


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_every_curriculum_of_a_task_trains(task, tmp_path):
    finals, phases = train_all_phases([f"task={task}", "curriculum=phase1"], tmp_path / "phase1_run")
    assert [p.fix_base for p in phases] == [True]
    for side in ("right", "left"):  # phase 1: each hand its own env and learner
        assert load_hand_state(finals[0], side)["iter"] == 1
    for curriculum in ("phase2", "full", "none"):
        extra = [f"train.init_from={tmp_path / 'phase1_run'}"] if curriculum == "phase2" else []
        finals, phases = train_all_phases([f"task={task}", f"curriculum={curriculum}", *extra], tmp_path / curriculum)
        assert phases[-1].shared_env and not phases[-1].fix_base
        assert latest_checkpoint(tmp_path / curriculum / phases[-1].name) == finals[-1]
        assert {s for s in ("right", "left") if load_hand_state(finals[-1], s)} == {"right", "left"}
