"""What an evaluation scores: run/phase/checkpoint dirs, the run's config and the command line's."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from src.eval.methods import POLICY_FREE_METHODS
from src.eval.sources import find_checkpoint, phase_fix_base, training_config, with_run_config
from tests.conftest import compose_cfg

REPO = Path(__file__).resolve().parents[1]


def fake_run(root: Path, iterations=4, done=None) -> Path:
    """A run dir in the trainer's layout: .hydra/config.yaml and <phase>/checkpoints/model_<it>/."""
    cfg = compose_cfg(["curriculum=full", f"train.iterations={iterations}"])
    (root / ".hydra").mkdir(parents=True)
    OmegaConf.save(cfg, root / ".hydra" / "config.yaml")
    for phase, its in (done or {"phase1": [2, 4], "phase2": [2]}).items():
        for it in its:
            ckpt = root / phase / "checkpoints" / f"model_{it:06d}"
            ckpt.mkdir(parents=True)
            (ckpt / "right.pt").write_bytes(b"")
            (ckpt / "DONE").write_text("{}")
    return root


def test_a_run_dir_resolves_to_its_last_complete_phase_and_checkpoint(tmp_path):
    run = fake_run(tmp_path / "run")
    # phase2 has not reached train.iterations=4 yet: its checkpoint 2 is not the run's result.
    (run / "phase2" / "checkpoints" / "model_000003").mkdir()  # a save killed before DONE
    source = find_checkpoint(run)
    assert source.checkpoint == run / "phase1" / "checkpoints" / "model_000004" and source.phase == "phase1"
    assert source.run_dir == run.resolve()
    final = run / "phase2" / "checkpoints" / "model_000004"
    final.mkdir()
    (final / "DONE").write_text("{}")
    source = find_checkpoint(run)
    assert (source.checkpoint, source.phase) == (final, "phase2")
    assert phase_fix_base(training_config(source.checkpoint), source.phase) is False  # phase 2: free base
    assert phase_fix_base(training_config(run), "phase1") is True
    # A phase dir: its last complete checkpoint; a checkpoint dir: itself.
    assert find_checkpoint(run / "phase1").checkpoint == run / "phase1" / "checkpoints" / "model_000004"
    ckpt = run / "phase1" / "checkpoints" / "model_000002"
    assert find_checkpoint(ckpt).checkpoint == ckpt and find_checkpoint(ckpt).phase == "phase1"


def test_a_dir_without_checkpoints_says_what_was_expected(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"<phase>/checkpoints/model_<iteration>/DONE"):
        find_checkpoint(tmp_path)
    with pytest.raises(FileNotFoundError, match="no such directory"):
        find_checkpoint(tmp_path / "missing")


def test_command_line_overrides_win_over_the_run_config(tmp_path):
    train_cfg = compose_cfg(["experiment=learn_box"])
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(train_cfg, tmp_path / ".hydra" / "config.yaml")
    overrides = ["objects.reference_dir=/data/references/test", "task.hands=[left]", "eval.target_angles=[0.5]"]
    eval_cfg = compose_cfg(overrides, config_name="evaluate")
    merged = with_run_config(eval_cfg, tmp_path, overrides)
    assert merged.objects.reference_dir == "/data/references/test" and list(merged.task.hands) == ["left"]
    # Everything else the env and policy need is the run's.
    assert merged.hand.residual_base == "reference" and merged.agent.num_steps_per_env == 100
    assert list(merged.objects.names) == ["box"]
    assert list(merged.eval.target_angles) == [0.5]
    # Without overrides, the run's settings.
    plain = with_run_config(compose_cfg(overrides, config_name="evaluate"), tmp_path)
    assert plain.objects.reference_dir is None and list(plain.task.hands) == ["right"]


@pytest.mark.slow
def test_the_reference_dir_override_is_the_one_scored(tmp_path):
    """A smoke run trained on the shipped references, evaluated from its run dir on another folder."""
    from src.rl.curriculum import phases_from_config
    from src.train import run_phase

    run = tmp_path / "run"
    run.mkdir()
    cfg = compose_cfg(["experiment=smoke", "task.episode_length=10", "train.iterations=1"])
    run_phase(cfg, phases_from_config(cfg), 0, run)
    (run / ".hydra").mkdir()
    OmegaConf.save(cfg, run / ".hydra" / "config.yaml")

    shipped = json.loads((REPO / "assets" / "references" / "procedural" / "train" / "box.json").read_text())
    right = next(r for r in shipped["references"] if r["name"].startswith("box_articulate_right"))
    shipped["references"] = [{**right, "name": f"held_out_{i}"} for i in range(2)]
    refs = tmp_path / "held_out"
    refs.mkdir()
    (refs / "box.json").write_text(json.dumps(shipped))

    out = tmp_path / "eval"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "src.evaluate",
            f"checkpoint={run}",
            f"objects.reference_dir={refs}",
            "eval.target_angles=[0.5]",
            f"hydra.run.dir={out}",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert f"references {refs}" in proc.stdout  # the header says what is scored
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["reference_dir"] == [str(refs)] and metrics["n_references"] == 2 and metrics["n_trials"] == 2
    assert metrics["base"] == "fixed" and metrics["phase"] == "phase1" and metrics["episode_steps"] == 10
    names = [row["reference"] for row in csv.DictReader((out / "trials.csv").open())]
    assert names == ["held_out_0", "held_out_1"]


def test_pd_ik_needs_no_checkpoint_and_a_learned_method_does(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "src.evaluate", f"hydra.run.dir={tmp_path}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode != 0 and "checkpoint=" in proc.stderr and "method=pd_ik" in proc.stderr


def doc_commands(page: str, module: str, placeholders: dict) -> list[list[str]]:
    """The ``python -m <module>`` lines of a docs page's bash blocks, placeholders filled in, as
    argument lists."""
    import re
    import shlex

    text = (REPO / "docs" / page).read_text()
    for key, value in placeholders.items():
        text = text.replace(key, value)
    lines = [
        line.split("#")[0].strip()
        for block in re.findall(r"```bash\n(.*?)```", text, re.S)
        for line in block.splitlines()
    ]
    return [shlex.split(line)[3:] for line in lines if line.startswith(f"python -m {module} ")]


def test_the_evaluation_docs_commands_compose(tmp_path):
    placeholders = {"<run dir>": str(tmp_path / "run"), "<motion file or folder>": str(tmp_path / "motions")}
    commands = doc_commands("evaluation.md", "src.evaluate", placeholders)
    assert len(commands) >= 7
    for args in commands:
        assert not [a for a in args if "<" in a], args
        cfg = compose_cfg(args, config_name="evaluate")
        assert cfg.checkpoint or cfg.score or cfg.method.name in POLICY_FREE_METHODS, args
    trains = doc_commands("evaluation.md", "src.train", placeholders)
    assert trains and all(compose_cfg(args).method.name == "dgrasp" for args in trains)


def test_the_results_page_evaluation_commands_compose(tmp_path):
    placeholders = {"<dir>": str(tmp_path), "<run dir>": str(tmp_path / "run")}
    commands = doc_commands("results.md", "src.evaluate", placeholders)
    assert len(commands) >= 6
    for args in commands:
        assert not [a for a in args if "<" in a], args
        compose_cfg(args, config_name="evaluate")
    from src.tables import main as tables_main

    for args in doc_commands("results.md", "src.tables", placeholders):
        with pytest.raises(FileNotFoundError, match="no metrics.json"):  # nothing evaluated in tmp_path
            tables_main(args)


def test_grasp_trials_add_the_synthesis_steps_to_the_grasp_steps():
    from src.eval.evaluation import with_episode_length

    assert with_episode_length(compose_cfg(["task=grasp"]), "grasp").task.episode_length == 300 + 300  # a run's config
    shorter = compose_cfg(["task=grasp", "task.grasp_steps=10", "eval.synthesis_steps=5"], config_name="evaluate")
    assert with_episode_length(shorter, "grasp").task.episode_length == 15
    assert with_episode_length(shorter, "articulate").task.episode_length == 300  # articulation: the task's
    dynamic = with_episode_length(compose_cfg(["task=dynamic"]), "dynamic").task
    assert dynamic.sequence.compose is True and dynamic.episode_length == 260 + 150 + 300 + 60 + 100 + 400


def test_a_phase_with_overrides_is_evaluated_and_finished_by_its_own_config(tmp_path):
    # learn_track's shape: phase 1 with the hinge stop, then 1 iteration of a stop-free finish.
    finish = "{name:finish,init_from_previous:true,overrides:{train:{iterations:1},objects:{hinge_stop:null}}}"
    cfg = compose_cfg(["train.iterations=4", "objects.hinge_stop=1.6", f"curriculum.phases=[{{name:phase1}},{finish}]"])
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    OmegaConf.save(cfg, run / ".hydra" / "config.yaml")
    for phase, it in (("phase1", 4), ("finish", 1)):
        ckpt = run / phase / "checkpoints" / f"model_{it:06d}"
        ckpt.mkdir(parents=True)
        (ckpt / "DONE").write_text("{}")
    source = find_checkpoint(run)
    assert source.phase == "finish"  # 1 of its own 1 iterations, not of the run's 4
    eval_cfg = compose_cfg([], config_name="evaluate")
    assert with_run_config(eval_cfg, source.checkpoint).objects.hinge_stop is None
    assert with_run_config(eval_cfg, run / "phase1" / "checkpoints" / "model_000004").objects.hinge_stop == 1.6
