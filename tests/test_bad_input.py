"""Bad input at every entry point: one error line naming the key or file and the fix, exit code 1,
no traceback (unless HYDRA_FULL_ERROR=1), and no run dir left behind.

The table runs the real entry points in-process (``main(argv)``: the same parsing, composition,
checks and reporting as the command line); a few rows run as subprocesses as a user types them.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.test_arctic_fixtures import write_arctic_object, write_mano_pkl

REPO = Path(__file__).resolve().parents[1]


def _entry(app: str):
    import importlib

    return importlib.import_module(f"src.{app}").main


# --- inputs the rows need (written into tmp) -------------------------------------------------------
def bad_xml(tmp: Path) -> Path:
    (tmp / "hand.urdf").write_text("<robot name='hand'><link name='palm'>")
    return tmp / "hand.urdf"


def jointless_urdf(tmp: Path) -> Path:
    (tmp / "hand.urdf").write_text("<robot name='hand'><link name='palm'/></robot>")
    return tmp / "hand.urdf"


def refs_dir(tmp: Path, text: str | None) -> Path:
    d = tmp / "refs"
    d.mkdir(exist_ok=True)
    if text is not None:
        (d / "box.json").write_text(text)
    return d


def checkpoint_dir(
    tmp: Path, done: str = '{"iteration": 1, "hands": ["right"]}', pt: bytes = b"not a torch file"
) -> Path:
    d = tmp / "run" / "phase1" / "checkpoints" / "model_000001"
    d.mkdir(parents=True)
    (d / "right.pt").write_bytes(pt)
    (d / "DONE").write_text(done)
    return tmp / "run"


def foreign_checkpoint(tmp: Path) -> Path:
    run = checkpoint_dir(tmp)
    torch.save({"weights": [1, 2]}, run / "phase1" / "checkpoints" / "model_000001" / "right.pt")
    return run


def mano_garbage(tmp: Path) -> Path:
    d = tmp / "mano"
    d.mkdir()
    (d / "MANO_RIGHT.pkl").write_bytes(b"\x00garbage")
    (d / "MANO_LEFT.pkl").write_bytes(b"\x00garbage")
    return d


def mano_without_key(tmp: Path) -> Path:
    d = tmp / "mano"
    write_mano_pkl(d / "MANO_RIGHT.pkl", drop=("J_regressor",))
    write_mano_pkl(d / "MANO_LEFT.pkl", "left")
    return d


def arctic_without_top(tmp: Path) -> Path:
    d = write_arctic_object(tmp / "arctic", "box")
    (d / "top.obj").unlink()
    return tmp / "arctic"


def arctic_bad_mesh(tmp: Path) -> Path:
    d = write_arctic_object(tmp / "arctic", "box")
    (d / "top.obj").write_text("v 1 2\nf 1 2 3\n")
    return tmp / "arctic"


TRAIN = ["experiment=smoke"]
# (app, argv built from tmp, expected fragment of the one line)
ROWS = {
    # unknown names
    "unknown task": ("train", lambda t: ["task=foo"], "task=foo is unknown; choose one of articulate, dynamic, grasp"),
    "unknown objects group": (
        "train",
        lambda t: ["objects=shapenet"],
        "objects=shapenet is unknown; choose one of arctic, procedural",
    ),
    "unknown object": (
        "train",
        lambda t: ["objects.names=[box,teapot]"],
        "objects.names has unknown objects ['teapot']",
    ),
    "unknown hand": ("train", lambda t: ["hand=shadow"], "hand=shadow is unknown; choose one of mano, open"),
    "unknown hand side": (
        "train",
        lambda t: ["task.hands=[right,middle]"],
        "has unknown entries ['middle']; choose from right, left",
    ),
    "unknown sim": ("train", lambda t: ["sim=tpu"], "sim=tpu is unknown (did you mean gpu?); choose one of cpu, gpu"),
    "unknown sim backend": (
        "train",
        lambda t: ["sim.backend=physx_tpu"],
        "sim.backend=physx_tpu is unknown; choose physx_cpu (sim=cpu) or physx_cuda (sim=gpu)",
    ),
    "unknown curriculum": (
        "train",
        lambda t: ["curriculum=phase3"],
        "curriculum=phase3 is unknown (did you mean phase2?); choose one of full, none, phase1, phase2",
    ),
    "unknown experiment in a sweep": (
        "train",
        lambda t: ["-m", "experiment=smoke,smok"],
        "experiment=smok is unknown (did you mean smoke?)",
    ),
    "unknown logger": (
        "train",
        lambda t: ["logger.name=mlflow"],
        "logger.name=mlflow is unknown; choose one of none, tensorboard, wandb",
    ),
    "misspelt key": (
        "train",
        lambda t: ["trian.iterations=3"],
        "trian.iterations is not a config key (did you mean train.iterations?)",
    ),
    "unparsable override": ("train", lambda t: ["task.hands=[right"], "cannot parse the override 'task.hands=[right'"),
    # sizes
    "negative sim.num_envs": (
        "train",
        lambda t: [*TRAIN, "sim.num_envs=-3"],
        "sim.num_envs=-3 must be an integer >= 1",
    ),
    "zero sim.num_envs": ("train", lambda t: [*TRAIN, "sim.num_envs=0"], "sim.num_envs=0 must be an integer >= 1"),
    "zero train.iterations": (
        "train",
        lambda t: [*TRAIN, "train.iterations=0"],
        "train.iterations=0 must be an integer >= 1",
    ),
    "text train.iterations": (
        "train",
        lambda t: [*TRAIN, "train.iterations=ten"],
        "train.iterations=ten must be an integer >= 1",
    ),
    "negative task.episode_length": (
        "train",
        lambda t: [*TRAIN, "task.episode_length=-5"],
        "task.episode_length=-5 must be an integer >= 1",
    ),
    "zero agent.num_steps_per_env": (
        "train",
        lambda t: [*TRAIN, "agent.num_steps_per_env=0"],
        "agent.num_steps_per_env=0 must be an integer >= 1",
    ),
    "zero train.save_interval": (
        "train",
        lambda t: [*TRAIN, "train.save_interval=0"],
        "train.save_interval=0 must be an integer >= 1",
    ),
    "more mini-batches than transitions": (
        "train",
        lambda t: [*TRAIN, "agent.algorithm.num_mini_batches=64"],
        "agent.algorithm.num_mini_batches=64 is more than the 20 transitions per update",
    ),
    # files
    "missing hand URDF": (
        "train",
        lambda t: [*TRAIN, f"hand.urdf={t}/nowhere.urdf"],
        "hand.urdf: {t}/nowhere.urdf does not exist",
    ),
    "malformed hand URDF": (
        "train",
        lambda t: [*TRAIN, f"hand.urdf={bad_xml(t)}"],
        "hand.urdf: {t}/hand.urdf is not valid URDF XML",
    ),
    "hand URDF without the joints": (
        "train",
        lambda t: [*TRAIN, f"hand.urdf={jointless_urdf(t)}"],
        "does not have the 51 joints of the right hand",
    ),
    "missing reference file": (
        "train",
        lambda t: [*TRAIN, f"objects.reference_dir={refs_dir(t, None)}"],
        "reference file {t}/refs/train/box.json does not exist",
    ),
    "malformed reference file": (
        "train",
        lambda t: [*TRAIN, f"objects.reference_dir={refs_dir(t, '{oops')}"],
        "{t}/refs/box.json: not valid JSON",
    ),
    "reference file of another format": (
        "train",
        lambda t: [*TRAIN, f"objects.reference_dir={refs_dir(t, '[1, 2]')}"],
        '{t}/refs/box.json: expected a JSON object with "schema"',
    ),
    "missing ARCTIC objects": (
        "train",
        lambda t: [*TRAIN, "objects=arctic", f"objects.reference_dir={t}"],
        "convert the ARCTIC object into",
    ),
    # impossible combinations
    "phase 2 without a phase-1 run": (
        "train",
        lambda t: ["curriculum=phase2"],
        "pass train.init_from=<phase-1 run dir>",
    ),
    "phase 2 from a missing run": (
        "train",
        lambda t: ["curriculum=phase2", f"train.init_from={t}/nowhere"],
        "train.init_from={t}/nowhere: no complete phase-1 checkpoint found there",
    ),
    "phase 2 from a broken checkpoint": (
        "train",
        lambda t: ["curriculum=phase2", f"train.init_from={checkpoint_dir(t)}"],
        "right.pt: cannot be read as a checkpoint",
    ),
    # evaluate
    "evaluate without checkpoint": (
        "evaluate",
        lambda t: [],
        "checkpoint is not set: pass checkpoint=<training run dir",
    ),
    "evaluate a missing checkpoint": ("evaluate", lambda t: [f"checkpoint={t}/nowhere"], "{t}/nowhere does not exist"),
    "evaluate a truncated checkpoint": (
        "evaluate",
        lambda t: [f"checkpoint={checkpoint_dir(t)}/phase1"],
        "right.pt: cannot be read as a checkpoint",
    ),
    "evaluate a foreign checkpoint": (
        "evaluate",
        lambda t: [f"checkpoint={foreign_checkpoint(t)}"],
        "not an rsl-rl policy checkpoint (missing ['actor_state_dict'",
    ),
    "evaluate a checkpoint with a bad DONE": (
        "evaluate",
        lambda t: [f"checkpoint={checkpoint_dir(t, done='{')}"],
        "DONE: not valid JSON",
    ),
    # bench
    "bench: unknown measure": (
        "bench",
        lambda t: ["bench.measure=[env,physics]"],
        "bench.measure has unknown entries ['physics']",
    ),
    "bench: zero steps": ("bench", lambda t: ["bench.steps=0"], "bench.steps=0 must be an integer >= 1"),
    "bench: unknown object": (
        "bench",
        lambda t: ["bench.object=teapot"],
        "objects.names has unknown objects ['teapot']",
    ),
    # prepare (its inputs are read before anything is built)
    "prepare: missing ARCTIC root": (
        "prepare",
        lambda t: [f"out={t}/out", f"arctic.root={t}/arctic"],
        "arctic.root={t}/arctic: {t}/arctic/meta/object_vtemplates not found",
    ),
    "prepare: ARCTIC object without its mesh": (
        "prepare",
        lambda t: [f"out={t}/out", f"arctic.root={arctic_without_top(t)}", "objects.names=[box]"],
        "object_vtemplates/box/top.obj not found",
    ),
    "prepare: malformed ARCTIC mesh": (
        "prepare",
        lambda t: [
            f"out={t}/out",
            f"arctic.root={arctic_bad_mesh(t)}",
            "objects.names=[box]",
            "arctic.references=false",
        ],
        "box/top.obj",
    ),
    "prepare: missing MANO root": (
        "prepare",
        lambda t: [f"out={t}/out", f"mano.root={t}/mano"],
        "mano.root={t}/mano: ",
    ),
    "prepare: MANO file not a pickle": (
        "prepare",
        lambda t: [f"out={t}/out", f"mano.root={mano_garbage(t)}"],
        "MANO_RIGHT.pkl: cannot be read as a pickle",
    ),
    "prepare: MANO file without J_regressor": (
        "prepare",
        lambda t: [f"out={t}/out", f"mano.root={mano_without_key(t)}"],
        "MANO_RIGHT.pkl: missing key 'J_regressor'",
    ),
    "prepare: MANO hand without MANO files": (
        "prepare",
        lambda t: [f"out={t}/out", "hand=mano"],
        "pass mano.root=<dir with MANO_*.pkl>",
    ),
    "prepare: zero hand mass": (
        "prepare",
        lambda t: [f"out={t}/out", "mano.total_mass=0"],
        "mano.total_mass=0 must be a number > 0",
    ),
}
if not torch.cuda.is_available():
    ROWS["sim=gpu without CUDA"] = ("train", lambda t: ["sim=gpu"], "sim.backend=physx_cuda needs a CUDA GPU")


def _stderr_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip()]


@pytest.mark.parametrize("row", list(ROWS), ids=list(ROWS))
def test_bad_input_table(row, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    app, argv_of, fragment = ROWS[row]
    run_dir = tmp_path / "rundir"
    argv = argv_of(tmp_path)
    if app != "prepare":
        argv.append(f"hydra.{'sweep' if '-m' in argv else 'run'}.dir={run_dir}")
    with pytest.raises(SystemExit) as exit_info:
        _entry(app)(argv)
    err = capsys.readouterr().err
    lines = _stderr_lines(err)
    assert exit_info.value.code == 1
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and fragment.format(t=tmp_path) in lines[0], lines[0]
    assert "Traceback" not in err
    assert not run_dir.exists()  # checked before Hydra made a run dir


def test_full_error_shows_the_exception(tmp_path, monkeypatch):
    from src.config_check import ConfigError

    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    with pytest.raises(ConfigError, match="sim.num_envs=-3"):
        _entry("train")([*TRAIN, "sim.num_envs=-3", f"hydra.run.dir={tmp_path}/run"])


def test_a_bug_is_reported_with_its_type_and_place():
    from src.cli import error_line

    try:
        {}["right"]
    except KeyError as e:
        line = error_line(e)
    assert line.startswith("KeyError: 'right' (at test_bad_input.py:")


def test_good_configs_pass_the_checks():
    """The checks reject only what cannot work: every shipped preset and the defaults pass."""
    from src.cli import compose
    from src.config_check import check_config

    for overrides in (
        [],
        ["experiment=smoke"],
        ["experiment=learn_box"],
        ["experiment=quickstart"],
        ["sim.num_envs=2"],
        ["task=grasp"],
        ["task=dynamic"],
        ["curriculum=full"],
        ["ablation=none"],
    ):
        check_config(compose("config", overrides), "train")
    check_config(compose("bench", []), "bench")
    check_config(compose("prepare", []), "prepare")


# --- as a user types them ------------------------------------------------------------------------
# ~9 s each here (imports): one in the fast suite, the others with the slow tests.
SUBPROCESS_ROWS = [
    (["src.train", "task=foo"], "task=foo is unknown; choose one of articulate, dynamic, grasp"),
    pytest.param(
        ["src.train", "experiment=smoke", "sim.num_envs=-3"],
        "sim.num_envs=-3 must be an integer >= 1",
        marks=pytest.mark.slow,
    ),
    pytest.param(
        ["src.evaluate", "checkpoint=/nonexistent/run"],
        "checkpoint=/nonexistent/run: /nonexistent/run does not exist",
        marks=pytest.mark.slow,
    ),
    pytest.param(
        ["src.prepare", "mano.root=/nonexistent/mano"], "mano.root=/nonexistent/mano: ", marks=pytest.mark.slow
    ),
]


@pytest.mark.parametrize("argv,fragment", SUBPROCESS_ROWS)
def test_bad_input_on_the_command_line(argv, fragment, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    extra = [f"out={tmp_path}/out"] if argv[0] == "src.prepare" else [f"hydra.run.dir={tmp_path}/run"]
    proc = subprocess.run(
        [sys.executable, "-m", *argv, *extra], cwd=REPO, env=env, capture_output=True, text=True, timeout=300
    )
    lines = _stderr_lines(proc.stderr)
    assert proc.returncode == 1, proc.stderr
    assert lines == [lines[-1]] and lines[-1].startswith("error: ") and fragment in lines[-1], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "run").exists()
