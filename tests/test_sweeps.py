"""The table sweeps: every file composes at every scale (and with the launchers where installed),
and at smoke scale each runs end to end, training then evaluating into the place src.tables reads."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from src.cli import compose
from src.tables import build_tables, collect

REPO = Path(__file__).resolve().parents[1]
SWEEPS = REPO / "sweeps"
#: sweep file -> (entry point config, its jobs' protocols)
FILES = {
    "table1": ("train", ["grasp", "articulate"]),
    "table2": ("train", ["dynamic"]),
    "table5_ablations": ("train", ["grasp", "articulate"]),
    "seeds": ("train", None),
    "table1_pd_ik": ("evaluate", None),
    "table1_scripted": ("evaluate", None),
    "table2_scripted": ("evaluate", None),
}


@pytest.mark.parametrize("scale", ["smoke", "cpu", "paper"])
@pytest.mark.parametrize("name", sorted(FILES))
def test_every_sweep_composes_at_every_scale(name, scale):
    cfg = compose(name, [f"scale={scale}"], str(SWEEPS))
    assert cfg.scale_name == scale and cfg.eval.after_train
    assert list(cfg.eval.get("protocols") or []) == list(FILES[name][1] or [])
    if name.startswith("table"):
        assert cfg.task.name == "dynamic"  # the unified policy, scored by each protocol
    if scale == "paper":
        assert cfg.sim.backend == "physx_cuda" and list(cfg.task.hands) == ["right", "left"]
    if scale == "smoke":
        assert cfg.train.iterations == 2 and cfg.eval.max_references == 1


def test_the_table_rows_pick_the_methods_curriculum():
    dgrasp = compose("table1", ["model=dgrasp"], str(SWEEPS))
    artigrasp = compose("table1", ["model=artigrasp"], str(SWEEPS))
    assert (dgrasp.method.name, dgrasp.curriculum.name, dgrasp.method.features.articulation) == (
        "dgrasp",
        "none",
        False,
    )
    assert (artigrasp.method.name, artigrasp.curriculum.name) == ("artigrasp", "full")
    assert compose("table5_ablations", ["ablation=no_cooperation"], str(SWEEPS)).curriculum.name == "phase1"


@pytest.mark.parametrize("launcher,plugin", [("local", "hydra_joblib_launcher"), ("slurm", "hydra_submitit_launcher")])
def test_the_launcher_configs_compose(launcher, plugin):
    if importlib.util.find_spec("hydra_plugins") is None or importlib.util.find_spec(f"hydra_plugins.{plugin}") is None:
        pytest.skip(f"{plugin} is not installed (pip install -e '.[sweeps]')")
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(SWEEPS), version_base="1.3"):
        cfg = hydra_compose(
            "table1",
            [f"hydra.searchpath=[file://{REPO / 'conf'}]", f"hydra/launcher={launcher}"],
            return_hydra_config=True,
        )
    target = cfg.hydra.launcher._target_
    assert (
        ("JoblibLauncher" in target and cfg.hydra.launcher.n_jobs == 2)
        if launcher == "local"
        else ("SlurmLauncher" in target and cfg.hydra.launcher.gpus_per_node == 1)
    )


def test_a_bad_protocol_list_is_one_clear_error():
    from src.config_check import ConfigError, check_config

    cfg = compose("table1", ["scale=smoke", "eval.protocols=[grasp,lift]"], str(SWEEPS))
    with pytest.raises(ConfigError, match="eval.protocols"):
        check_config(cfg, "train")


def run_sweep(app: str, name: str, out: Path, *extra: str) -> None:
    main = __import__(f"src.{app}", fromlist=["main"]).main
    main(
        [
            "-m",
            "--config-dir",
            str(SWEEPS),
            "--config-name",
            name,
            "scale=smoke",
            "seed=0",
            *extra,
            f"hydra.sweep.dir={out / name}",
        ]
    )


@pytest.mark.slow
def test_every_sweep_runs_at_smoke_scale_into_the_tables(tmp_path):
    joblib = (
        importlib.util.find_spec("hydra_plugins") is not None
        and importlib.util.find_spec("hydra_plugins.hydra_joblib_launcher") is not None
    )
    run_sweep("train", "table1", tmp_path)
    run_sweep("evaluate", "table1_pd_ik", tmp_path)
    run_sweep("evaluate", "table1_scripted", tmp_path)
    run_sweep("evaluate", "table2_scripted", tmp_path)
    run_sweep("train", "table2", tmp_path, *(["hydra/launcher=local"] if joblib else []))  # two jobs at once
    run_sweep("train", "table5_ablations", tmp_path)
    run_sweep("train", "seeds", tmp_path)
    for job in ("model=artigrasp,scale=smoke,seed=0", "model=dgrasp,scale=smoke,seed=0"):
        for protocol in ("grasp", "articulate"):
            doc = json.loads((tmp_path / "table1" / job / f"eval_{protocol}" / "metrics.json").read_text())
            assert doc["protocol"] == protocol and doc["n_trials"] == 1
    assert (tmp_path / "seeds" / "scale=smoke,seed=0" / "metrics.json").is_file()
    sweeps = ("table1", "table1_pd_ik", "table1_scripted", "table2", "table2_scripted", "table5_ablations")
    tables = build_tables(collect([tmp_path / d for d in sweeps]))
    # The jobs score the references they trained on (the train split): never the paper's setting,
    # so every row is under "other settings", named by that and by anything else that differs.
    assert not [r for t in tables.values() for r in t.rows if r["source"] == "ours"]
    other = {title.split(":")[0]: {r["run"]: r for r in t.other_rows} for title, t in tables.items()}
    assert list(other["Table I"]) == [
        "PD+IK — train split",
        "D-Grasp — train split",
        "ArtiGrasp — train split",
        "Scripted — train split",
    ]
    for row in other["Table I"].values():
        assert row["suc_g"] is not None and row["suc_a"] is not None  # both protocols ran for every row
    assert list(other["Table II"]) == ["D-Grasp — train split", "ArtiGrasp — train split", "Scripted — train split"]
    assert all(r["suc_t"] is not None for r in other["Table II"].values())
    # w/o cooperation ends in phase 1, so its articulation trials keep that phase's fixed base.
    assert list(other["Table V"]) == [
        "ArtiGrasp (full) — train split",
        "w/o curriculum — train split",
        "w/o cooperation — train split",
        "w/o cooperation — train split, fixed base",
        "w/o art. features — train split",
    ]
