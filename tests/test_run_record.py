"""metrics.json records what was run: the ablation config composed (or none) and the curriculum
phases that trained the evaluated policies to their end (recorded by the trainer in each
checkpoint, derived from the run's config for checkpoints written before it did)."""

from __future__ import annotations

import json
from pathlib import Path

from omegaconf import OmegaConf

from src.eval.evaluation import ablation_composed, evaluate_checkpoint
from src.eval.sources import CheckpointSource, curriculum_completed, find_checkpoint
from src.rl.checkpoints import list_checkpoints
from src.rl.curriculum import phases_from_config
from src.train import run_phase
from tests.conftest import compose_cfg


def recorded(phase_dir: Path) -> dict[int, list[str]]:
    return {
        it: json.loads((ckpt / "DONE").read_text()).get("curriculum_completed")
        for it, ckpt in list_checkpoints(phase_dir)
    }


def test_the_trainer_records_the_phases_completed_and_the_evaluation_writes_them(tmp_path):
    cfg = compose_cfg(
        [
            "experiment=smoke",
            "curriculum=full",
            "task.episode_length=10",
            "train.iterations=2",
            "eval.max_references=1",
            "eval.target_angles=[1.0]",
        ]
    )
    phases = phases_from_config(cfg)
    run_phase(cfg, phases, 0, tmp_path)
    final = run_phase(cfg, phases, 1, tmp_path)
    # A phase counts only from its last iteration on; phase 2 carries phase 1's record along.
    assert recorded(tmp_path / "phase1") == {1: [], 2: ["phase1"]}
    assert recorded(tmp_path / "phase2") == {1: ["phase1"], 2: ["phase1", "phase2"]}
    doc = evaluate_checkpoint(cfg, final, tmp_path / "eval" / "metrics.json", fix_base=False, protocol="articulate")
    assert doc["curriculum_completed"] == ["phase1", "phase2"] and doc["phase"] == "phase2"
    assert doc["ablation"] is None  # no ablation config was composed: not "none", the full method's
    assert doc["reference_split"] == "train" and doc["base"] == "free"
    assert json.loads((tmp_path / "eval" / "metrics.json").read_text())["curriculum_completed"] == ["phase1", "phase2"]


def test_a_resumed_phase_keeps_its_record(tmp_path):
    cfg = compose_cfg(["experiment=smoke", "curriculum=full", "task.episode_length=10", "train.iterations=1"])
    phases = phases_from_config(cfg)
    run_phase(cfg, phases, 0, tmp_path)
    cfg.train.iterations = 2  # resumed with a longer target: phase 1 is unfinished again until iteration 2
    run_phase(cfg, phases, 0, tmp_path)
    assert recorded(tmp_path / "phase1") == {1: ["phase1"], 2: ["phase1"]}
    cfg.train.iterations = 1
    run_phase(cfg, phases, 1, tmp_path)
    assert recorded(tmp_path / "phase2") == {1: ["phase1", "phase2"]}


def test_ablation_is_the_config_composed_or_none():
    assert ablation_composed(compose_cfg([])) is None
    assert ablation_composed(compose_cfg(["experiment=quickstart"])) is None
    assert ablation_composed(compose_cfg(["ablation=none"])) == "none"
    assert ablation_composed(compose_cfg(["ablation=no_cooperation"])) == "no_cooperation"


def older_run(root: Path, overrides=(), iterations=4, checkpoints=None) -> Path:
    """A run dir whose checkpoints' DONE holds no curriculum record (written before the trainer kept one)."""
    cfg = compose_cfg(["curriculum=full", f"train.iterations={iterations}", *overrides])
    (root / ".hydra").mkdir(parents=True)
    OmegaConf.save(cfg, root / ".hydra" / "config.yaml")
    for phase, its in (checkpoints or {"phase1": [2, 4], "phase2": [2, 4]}).items():
        for it in its:
            ckpt = root / phase / "checkpoints" / f"model_{it:06d}"
            ckpt.mkdir(parents=True)
            (ckpt / "DONE").write_text(json.dumps({"iteration": it, "hands": ["right"], "phase": phase}))
    return root


def test_older_checkpoints_get_the_phases_from_their_runs_config(tmp_path):
    run = older_run(tmp_path / "run")
    assert curriculum_completed(find_checkpoint(run)) == ["phase1", "phase2"]
    assert curriculum_completed(find_checkpoint(run / "phase2" / "checkpoints" / "model_000002")) == ["phase1"]
    assert curriculum_completed(find_checkpoint(run / "phase1")) == ["phase1"]
    assert curriculum_completed(None) == []  # no checkpoint (PD+IK): nothing trained
    # Phase 2 from another run's policies (train.init_from): this run's config cannot say which phases.
    other = older_run(
        tmp_path / "phase2_only", ["curriculum=phase2", "train.init_from=elsewhere"], checkpoints={"phase2": [4]}
    )
    assert curriculum_completed(find_checkpoint(other)) is None
    # A record in DONE wins over the config.
    done = run / "phase1" / "checkpoints" / "model_000004" / "DONE"
    done.write_text(json.dumps({"iteration": 4, "phase": "phase1", "curriculum_completed": ["phase1"]}))
    assert curriculum_completed(CheckpointSource(done.parent, run, "phase1")) == ["phase1"]
