"""Every config option composes; impossible combinations fail with an error naming the fix."""

from __future__ import annotations

from pathlib import Path

import pytest
from omegaconf import OmegaConf

from src.config.env import env_config
from src.envs.factory import gym_kwargs
from src.rl.curriculum import phases_from_config
from tests.conftest import CONF_DIR, compose_cfg

GROUPS = [
    "task",
    "curriculum",
    "method",
    "ablation",
    "hand",
    "objects",
    "sim",
    "agent",
    "reward",
    "logger",
    "experiment",
]


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (Path(CONF_DIR) / group).glob("*.yaml"))


@pytest.mark.parametrize("group,option", [(g, o) for g in GROUPS for o in options(g)])
def test_every_group_option_composes(group, option):
    overrides = [f"{group}={option}"]
    if option in ("phase2",):
        overrides.append("train.init_from=/some/phase1/run")
    cfg = compose_cfg(overrides)
    OmegaConf.resolve(cfg)
    assert cfg.task.name and cfg.curriculum.phases
    assert phases_from_config(cfg)
    kwargs = gym_kwargs(cfg, list(cfg.task.hands), fix_base=True)
    assert kwargs["hands"] == tuple(cfg.task.hands) and kwargs["cfg"].task.name == cfg.task.name


def test_evaluate_config_composes():
    cfg = compose_cfg(["checkpoint=/x"], config_name="evaluate")
    assert cfg.checkpoint == "/x" and cfg.eval.fix_base is None  # null: the checkpoint's phase decides


def test_ablations_change_what_they_claim():
    assert compose_cfg(["ablation=no_art_features"]).method.features.articulation is False
    assert compose_cfg(["ablation=no_curriculum"]).curriculum.name == "none"
    assert [p.fix_base for p in phases_from_config(compose_cfg(["ablation=no_cooperation"]))] == [True]
    full = phases_from_config(compose_cfg(["curriculum=full"]))
    assert [(p.name, p.fix_base, p.shared_env, p.init_from_previous) for p in full] == [
        ("phase1", True, False, False),
        ("phase2", False, True, True),
    ]


def test_phase2_without_phase1_checkpoint_names_the_fix():
    with pytest.raises(ValueError, match="train.init_from"):
        phases_from_config(compose_cfg(["curriculum=phase2"]))


def test_unknown_object_names_the_field():
    from src.config_check import check_config

    cfg = compose_cfg(["objects.names=[box,teapot]"])
    with pytest.raises(ValueError, match=r"objects.names.*teapot"):
        check_config(cfg, "train")


def test_unknown_reward_term_names_it():
    from src.mdp.terms import RewardTerms

    with pytest.raises(ValueError, match="keypoint_posiiton"):
        RewardTerms({"keypoint_posiiton": 1.0})


def test_paper_hyperparameters():
    cfg = compose_cfg([])
    alg = cfg.agent.algorithm
    assert (
        alg.gamma,
        alg.lam,
        alg.learning_rate,
        alg.clip_param,
        alg.value_loss_coef,
        alg.entropy_coef,
        alg.max_grad_norm,
    ) == (0.996, 0.95, 5e-4, 0.2, 0.5, 0.0, 0.5)
    assert list(cfg.agent.actor.hidden_dims) == [128, 128]
    assert cfg.agent.num_steps_per_env == 300
    paper = {
        "keypoint_position": 3.0,
        "pose_error": 0.2,
        "contact_fraction": 1.5,
        "contact_impulse": 1.5,
        "wrist_velocity": 0.5,
        "object_velocity": 0.2,
        "angle_error": 1.5,
        "base_displacement": 0.2,
    }
    for task in options("task"):  # every task's reward is the paper's; terms outside it are off
        weights = dict(compose_cfg([f"task={task}"]).task.reward_weights)
        assert {t: w for t, w in weights.items() if w} == paper, task


def test_evaluation_takes_env_and_policy_settings_from_the_training_run(tmp_path):
    from src.eval.sources import with_run_config

    train_cfg = compose_cfg(["experiment=learn_box"])
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(train_cfg, tmp_path / ".hydra" / "config.yaml")
    ckpt = tmp_path / "phase1" / "checkpoints" / "model_000100"
    ckpt.mkdir(parents=True)
    eval_cfg = compose_cfg([f"checkpoint={ckpt}", "eval.target_angles=[0.5]"], config_name="evaluate")
    merged = with_run_config(eval_cfg, ckpt)
    assert merged.hand.residual_base == "reference" and merged.agent.num_steps_per_env == 100
    assert list(merged.task.hands) == ["right"] and list(merged.objects.names) == ["box"]
    assert list(merged.eval.target_angles) == [0.5]  # evaluation settings stay the command line's


@pytest.mark.parametrize("task", options("task"))
def test_every_term_a_task_weights_is_a_registered_function(task):
    from src.mdp.terms import RewardTerms

    weights = env_config(task, compose_cfg([f"task={task}"])).task.reward_weights
    RewardTerms({t: w for t, w in weights.items() if w is not None})  # constructs: every name is known


def test_a_weight_for_an_unknown_term_is_an_error_naming_it():
    from src.config_check import ConfigError, check_config

    with pytest.raises(ConfigError, match=r"task.reward_weights has unknown terms \['grip_strength'\]"):
        check_config(compose_cfg(["task=grasp", "+task.reward_weights.grip_strength=1.0"]), "train")
    check_config(
        compose_cfg(["task=grasp", "+task.reward_weights.grip_strength=null"]), "train"
    )  # off: nothing to find


def test_a_run_saved_with_a_term_list_is_read_in_todays_keys(tmp_path):
    """Runs trained before the weights map (task.reward_terms + reward.weights) still evaluate."""
    from src.eval.sources import with_run_config

    old = OmegaConf.to_container(compose_cfg(["experiment=learn_box"]), resolve=True)
    old["task"].pop("reward_weights")
    old["task"]["reward_terms"] = ["keypoint_position", "angle_error"]
    old["reward"]["weights"] = {"keypoint_position": 3.0, "angle_error": 1.5, "pose_error": 0.2}
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(OmegaConf.create(old), tmp_path / ".hydra" / "config.yaml")
    merged = with_run_config(compose_cfg(["checkpoint=/x"], config_name="evaluate"), tmp_path)
    weights = {t: w for t, w in merged.task.reward_weights.items() if w is not None}
    assert weights == {"keypoint_position": 3.0, "angle_error": 1.5}  # the run's terms, no others
    assert "weights" not in merged.reward


def _diff(a, b, prefix=""):
    """Dotted keys whose values differ between two plain containers."""
    keys = set(a) | set(b)
    out = []
    for k in sorted(keys):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _diff(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append(f"{prefix}{k}")
    return out


def test_ablation_none_is_the_full_method_and_each_ablation_differs_beyond_its_name():
    def job(ablation):
        cfg = compose_cfg([f"ablation={ablation}"])
        return OmegaConf.to_container(cfg, resolve=True)

    full = job("none")
    assert full["curriculum"]["name"] == "full" and full["ablation_name"] == "none"
    assert [p["name"] for p in full["curriculum"]["phases"]] == ["phase1", "phase2"]
    for ablation in ("no_curriculum", "no_cooperation", "no_art_features"):
        changed = [k for k in _diff(full, job(ablation)) if k != "ablation_name"]
        assert changed, f"ablation={ablation} composes to the full method"
    assert job("no_art_features")["curriculum"]["name"] == "full"  # the full method, minus I_art


def test_the_default_run_is_phase1_and_an_explicit_curriculum_wins_over_an_ablation_preset():
    assert compose_cfg([]).curriculum.name == "phase1"
    assert compose_cfg(["ablation=none", "curriculum=phase1"]).curriculum.name == "phase1"


@pytest.mark.parametrize("task", options("task"))
def test_gym_make_and_the_shipped_config_build_the_env_from_the_same_defaults(task):
    """An env made without Hydra gets the schema's defaults, which are what the shipped files
    compose to: they differ only in the objects (the files name the paper's eight, gym.make one)."""
    import dataclasses

    shipped, plain = env_config(task, compose_cfg([f"task={task}"])), env_config(task)
    assert plain.objects.names == ["box"] and len(shipped.objects.names) == 8
    assert dataclasses.replace(shipped, objects=plain.objects) == plain


def test_keywords_set_single_options_a_mapping_merges_and_bad_values_name_the_key():
    from src.config.checks import ConfigError
    from src.config.schema import InitPose

    cfg = env_config(
        "articulate",
        keywords={
            "init": {"pregrasp_offset": 0.5},
            "residual_base": "reference",
            "objects": ("laptop",),
            "gains": {"finger_p": 80.0},
        },
    )
    assert cfg.task.init.pregrasp_offset == 0.5 and cfg.task.init.finger_scale == InitPose().finger_scale
    assert cfg.hand.residual_base == "reference" and cfg.objects.names == ["laptop"]
    assert cfg.hand.gains.finger_p == 80.0 and cfg.hand.gains.wrist_translation_p == 400.0
    keywords = {"grasp_steps": 5, "render_mode": "rgb_array"}
    assert env_config("grasp", keywords=keywords).task.grasp_steps == 5 and keywords == {"render_mode": "rgb_array"}
    for keywords, message in (
        ({"episode_length": "ten"}, "task.episode_length=ten must be an integer >= 1"),
        ({"init": {"noise_xy": -1.0}}, "task.init.noise_xy=-1 must be a number >= 0"),
        ({"residual_base": "target"}, "hand.residual_base=target is unknown; choose one of current"),
        ({"init": {"noise": 1.0}}, "task.init.noise is not an option of task.init"),
    ):
        with pytest.raises(ConfigError, match=message):
            env_config("grasp", keywords=keywords)
