"""The physics cost options (sim.substeps, sim.solver_position_iterations) reach the simulator,
and the study that chooses them (scripts/physics_settings.py) compares settings as documented."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from src.config.checks import ConfigError
from src.config.env import env_config
from src.envs.hand_object import HandObjectEnv
from tests.conftest import compose_cfg, load_script


def scene_settings(cfg):
    """ManiSkill's SimConfig the env would be built with, without building the env."""
    return HandObjectEnv._default_sim_config.fget(SimpleNamespace(cfg=cfg))


def test_substeps_and_iterations_compose_and_reach_the_scene_config():
    default = scene_settings(env_config("articulate", compose_cfg([])))
    assert (default.sim_freq, default.control_freq) == (400, 100)  # the shipped 4 substeps
    assert default.scene_config.solver_position_iterations == 20
    cfg = env_config("articulate", compose_cfg(["sim.substeps=2", "sim.solver_position_iterations=8"]))
    assert cfg.sim.substeps == 2
    sim = scene_settings(cfg)
    assert sim.sim_freq // sim.control_freq == 2 and sim.control_freq == 100
    assert sim.scene_config.solver_position_iterations == 8


def test_the_gpu_backend_keeps_the_measured_settings():
    cfg = compose_cfg(["sim=gpu"])
    assert cfg.sim.solver_position_iterations == 20 and cfg.sim.substeps == 4


def test_a_bad_substep_count_names_the_key():
    with pytest.raises(ConfigError, match="sim.substeps=0 must be an integer >= 1"):
        env_config("articulate", compose_cfg(["sim.substeps=0"]))


def test_the_reference_checks_use_the_envs_setting():
    from src.references.acceptance import parse_args, settings_for

    settings = settings_for(8, 2)
    assert (settings.sim_freq, settings.control_freq, settings.substeps) == (200, 100, 2)
    assert settings.solver_position_iterations == 8
    args, parsed = parse_args(["--only", "box", "--substeps", "2", "--solver-position-iterations", "8"])
    assert parsed == settings and args.only == ["box"]
    with pytest.raises(SystemExit):
        parse_args(["--substeps", "0"])


def test_a_shipped_articulation_reference_passes_its_check_at_the_shipped_settings():
    from src.references.acceptance import DEFAULT_DIR, check_object, reference_kind
    from src.references.schema import load_references
    from src.references.sim import SimSettings

    refs = [r for r in load_references(f"{DEFAULT_DIR}/test/box.json") if reference_kind(r) == "articulate"][:1]
    (result,) = check_object("box", refs, SimSettings())
    assert result.passed, result.reason


def test_the_study_matches_a_setting_only_when_reach_grasps_and_checks_hold():
    script = load_script("physics_settings")
    assert script.settings_grid([20, 8], [4, 2])[0] == (20, 4)  # the baseline first
    base = {"final_angle": {"box": [0.5, 1.0]}, "suc_g": 0.5, "acceptance_passed": 10}
    assert (
        script.compare(base, {"final_angle": {"box": [0.51, 0.99]}, "suc_g": 0.5, "acceptance_passed": 10}, 0.02) == []
    )
    why = script.compare(base, {"final_angle": {"box": [0.5, 0.9]}, "suc_g": 0.25, "acceptance_passed": 9}, 0.02)
    assert len(why) == 3 and "box final angle off by 0.100" in why[0]
    with pytest.raises(SystemExit):
        script.parse_args(["--iterations", "0"])
