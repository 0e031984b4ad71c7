"""`python -m src.prepare` on synthetic ARCTIC / MANO inputs: what it writes, the env on it, failures."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from src.prepare import run
from tests.conftest import assert_same_reference_kinds, compose_cfg, reference_kind_counts
from tests.test_arctic_fixtures import (
    write_arctic_object,
    write_mano_dir,
    write_mano_pkl,
    write_sequence,
)

REPO = Path(__file__).resolve().parents[1]


def _inputs(root: Path):
    from src.assets.mano_hand import load_mano, mano_paths

    mano = write_mano_dir(root / "mano_v1_2" / "models")
    models = {s: load_mano(p, s) for s, p in mano_paths(mano).items()}
    arctic = root / "arctic" / "data" / "arctic_data" / "data"  # where ARCTIC's scripts unpack it
    write_arctic_object(arctic, "box")
    for subject in ("s01", "s02"):
        write_sequence(arctic, models, subject)
    write_sequence(arctic, models, "s01", seq="laptop_use_01")  # not requested: ignored
    return arctic, root / "mano_v1_2"


def _cfg(out, arctic=None, mano=None, *extra):
    overrides = [f"out={out}", "objects.names=[box]"] + list(extra)
    overrides += [f"arctic.root={arctic}"] if arctic else []
    overrides += [f"mano.root={mano}"] if mano else []
    return compose_cfg(overrides, config_name="prepare")


def _listing(d: Path) -> list[str]:
    return sorted(str(p.relative_to(d)) for p in d.rglob("*")) if d.exists() else []


@pytest.fixture(scope="module")
def prepared(tmp_path_factory):
    root = tmp_path_factory.mktemp("prep")
    arctic, mano = _inputs(root)
    log = io.StringIO()
    with contextlib.redirect_stdout(log):
        run(_cfg(root / "out", arctic, mano))
    (root / "prepare.log").write_text(log.getvalue())
    return root, arctic, mano, root / "out"


def test_writes_objects_references_and_hands(prepared):
    *_, out = prepared
    files = _listing(out)
    for f in [
        "arctic/objects/box/box.urdf",
        "arctic/objects/box/meta.json",
        "arctic/objects/box/top.obj",
        "arctic/objects/box/bottom_hull_0.obj",
        "arctic/references/train/box.json",
        "arctic/references/test/box.json",
        "mano/mano_right.urdf",
        "mano/mano_left.geometry.json",
        "mano/mano_right/right_palm.obj",
        "mano/mano_left/left_thumb3.obj",
    ]:
        assert f in files
    assert not any(".prepare-staging" in f for f in files)
    assert not any("laptop" in f for f in files)
    from src.references.schema import load_references

    train, test = (load_references(out / f"arctic/references/{s}/box.json") for s in ("train", "test"))
    assert sorted(r.kind for r in train) == sorted(r.kind for r in test) == ["articulate", "grasp"]
    assert {r.provenance["subject"] for r in train + test} == {"s01", "s02"}


def test_registry_and_configs_find_the_data(prepared, monkeypatch):
    *_, out = prepared
    monkeypatch.setenv("ARTIGRASP_DATA", str(out))
    from src.assets.registry import object_asset
    from src.config.env import env_config

    assert object_asset("box", "arctic").urdf_path == out / "arctic/objects/box/box.urdf"
    env_cfg = env_config("articulate", compose_cfg(["hand=mano", "objects=arctic", "objects.names=[box]"]))
    assert env_cfg.hand.urdf.format(side="left") == str(out / "mano/mano_left.urdf")
    assert env_cfg.hand.geometry.format(side="right") == str(out / "mano/mano_right.geometry.json")
    # One convention: <objects.reference_dir>/<objects.reference_split>/<object>.json, as prepare writes it.
    cfg = compose_cfg(["objects=arctic", "objects.names=[box]"])
    assert env_cfg.objects.source == "arctic" and env_cfg.objects.reference_dir == str(out / "arctic/references")
    assert cfg.objects.reference_split == "train"
    for split in ("train", "test"):
        assert (Path(cfg.objects.reference_dir) / split / "box.json").is_file()


def test_prints_the_rest_pose_source_and_finger_clipping(prepared):
    root, *_ = prepared
    log = (root / "prepare.log").read_text()
    # The synthetic sequences stand the box on its lid-away side: the sequences say so.
    assert "box: " in log and "(rest pose: sequences: as it stands in the first frames of 2 of 2 sequences" in log
    # Per hand, frames outside the finger limits before clipping (the synthetic poses: none), then the references.
    for side in ("right", "left"):
        assert f"[limits] before clipping, all frames: {side}: 200 frames, 0.00 of 45 finger DoF outside" in log
    assert "[limits] after clipping, references: 0 of " in log


def test_env_resets_and_steps_on_the_mano_hand_and_arctic_object(prepared, monkeypatch):
    import gymnasium as gym
    import torch

    import src.envs  # noqa: F401

    *_, out = prepared
    monkeypatch.setenv("ARTIGRASP_DATA", str(out))
    env = gym.make(
        "ArtiGrasp-Articulate-v1",
        hands=("right",),
        objects=("box",),
        object_source="arctic",
        reference_dir=str(out / "arctic/references"),
        reference_split="train",
        urdf=str(out / "mano/mano_{side}.urdf"),
        geometry=str(out / "mano/mano_{side}.geometry.json"),
        num_envs=1,
        sim_backend="physx_cpu",
    ).unwrapped
    try:
        obs, _ = env.reset(seed=0)
        assert obs["extra"]["right"].shape == (1, 276)
        for _ in range(3):
            obs, reward, *_ = env.step({"right": torch.zeros(1, 51)})
        assert torch.isfinite(obs["extra"]["right"]).all() and torch.isfinite(reward).all()
    finally:
        env.close()


def _expect_untouched(out: Path, cfg, exc, match):
    before = _listing(out)
    with pytest.raises(exc, match=match):
        run(cfg)
    assert _listing(out) == before


def test_bad_input_names_the_file_and_writes_nothing(tmp_path):
    from src.assets.arctic import ArcticInputError
    from src.assets.mano_hand import ManoModelError, load_mano, mano_paths
    from src.references.arctic import SequenceFormatError

    out = tmp_path / "out"
    # No ARCTIC layout at all, then an absent template folder.
    _expect_untouched(out, _cfg(out, tmp_path / "empty"), ArcticInputError, r"empty/meta/object_vtemplates not found")
    (tmp_path / "empty/meta/object_vtemplates").mkdir(parents=True)
    _expect_untouched(out, _cfg(out, tmp_path / "empty"), ArcticInputError, r"object_vtemplates/box not found")
    # A pkl without J_regressor.
    bad_mano = tmp_path / "bad_mano"
    write_mano_pkl(bad_mano / "MANO_RIGHT.pkl", drop=("J_regressor",))
    write_mano_pkl(bad_mano / "MANO_LEFT.pkl", "left")
    _expect_untouched(out, _cfg(out, None, bad_mano), ManoModelError, r"MANO_RIGHT\.pkl.*J_regressor")
    # An object array of the wrong shape, with earlier output present.
    (out / "keep").mkdir(parents=True)
    (out / "keep" / "old.txt").write_text("x")
    mano = write_mano_dir(tmp_path / "mano")
    models = {s: load_mano(p, s) for s, p in mano_paths(mano).items()}
    arctic = tmp_path / "arctic"
    write_arctic_object(arctic, "box")
    write_sequence(arctic, models, object_shape=(100, 6))
    _expect_untouched(out, _cfg(out, arctic, mano), SequenceFormatError, r"box_use_01\.object\.npy.*\(T, 7\)")
    # A failure half-way through building (the second object's mesh is garbage): nothing is committed.
    write_sequence(arctic, models)
    d = write_arctic_object(arctic, "laptop")
    (d / "top.obj").write_text("v 1 2\nf 1 2 3\n")
    _expect_untouched(out, _cfg(out, arctic, mano, "objects.names=[box,laptop]"), ArcticInputError, r"laptop/top\.obj")
    assert _listing(out) == ["keep", "keep/old.txt"]


def test_each_part_is_optional_and_out_must_be_outside_the_repo(tmp_path, capsys):
    arctic, mano = _inputs(tmp_path)
    run(_cfg(tmp_path / "a", arctic))
    text = capsys.readouterr().out
    assert "[references] skipped" in text and "[mano] skipped" in text
    assert (tmp_path / "a/arctic/objects/box/box.urdf").is_file() and not (tmp_path / "a/arctic/references").exists()
    run(_cfg(tmp_path / "m", None, mano))
    assert "[arctic] skipped" in capsys.readouterr().out
    assert _listing(tmp_path / "m/mano")[:2] == ["mano_left", "mano_left.geometry.json"]
    with pytest.raises(ValueError, match="mano.root"):
        run(compose_cfg(["hand=mano"], config_name="prepare"))
    with pytest.raises(ValueError, match="inside the repository"):
        run(_cfg(REPO / "assets" / "x", None, mano))
    assert not (REPO / "assets" / "x").exists()
    with pytest.warns(UserWarning, match="phone"):
        write_arctic_object(arctic, "phone")
        run(_cfg(tmp_path / "p", arctic, None, "objects.names=[phone]"))
    assert (tmp_path / "p/arctic/objects/phone/meta.json").is_file()


def test_image_based_estimates_go_through_the_same_path(prepared):
    root, arctic, mano, _ = prepared
    from src.references.schema import load_references

    out = root / "img"
    # ARCTIC's own checkout layout (data/arctic_data/data) is found from the checkout's root.
    run(_cfg(out, root / "arctic", mano, "arctic.image_based=true", f"arctic.seqs_dir={arctic / 'raw_seqs'}"))
    refs = load_references(out / "arctic/references_image_based/train/box.json")
    assert refs and all(r.provenance["image_based"] is True for r in refs)
    assert not (out / "arctic/references").exists()


@pytest.mark.slow  # the references are made in the simulator (~30 s for one object)
def test_shipped_defaults_rebuild(tmp_path, capsys):
    run(
        compose_cfg(
            ["shipped.enabled=true", f"shipped.root={tmp_path}", "objects.names=[laptop]"], config_name="prepare"
        )
    )
    laptop = sorted(os.listdir(tmp_path / "objects/procedural/laptop"))
    assert {"laptop.urdf", "meta.json", "top.obj", "bottom_hull_0.obj"} <= set(laptop)
    hands = _listing(REPO / "assets" / "hands")
    assert _listing(tmp_path) == [
        "hands",
        *[f"hands/{f}" for f in hands],
        "objects",
        "objects/procedural",
        "objects/procedural/laptop",
        *[f"objects/procedural/laptop/{f}" for f in laptop],
        "references",
        "references/procedural",
        "references/procedural/test",
        "references/procedural/test/laptop.json",
        "references/procedural/train",
        "references/procedural/train/laptop.json",
    ]
    # the simulator's references come out as committed (in kind and number: tests/conftest.py)
    rels = [f"references/procedural/{split}/laptop.json" for split in ("train", "test")]
    assert_same_reference_kinds(
        reference_kind_counts(*[tmp_path / r for r in rels]),
        reference_kind_counts(*[REPO / "assets" / r for r in rels]),
    )
    for f in hands:
        if (REPO / "assets" / "hands" / f).is_file():  # the visual meshes too, byte for byte
            assert (tmp_path / "hands" / f).read_bytes() == (REPO / "assets" / "hands" / f).read_bytes(), f
    assert (tmp_path / "hands/open_right.urdf").read_text() == (REPO / "assets/hands/open_right.urdf").read_text()
    assert "[shipped]" in capsys.readouterr().out


def test_cli(tmp_path):
    mano = write_mano_dir(tmp_path / "models")
    out = tmp_path / "data"
    proc = subprocess.run(
        [sys.executable, "-m", "src.prepare", "hand=mano", f"mano.root={mano}", f"out={out}"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "[mano] right" in proc.stdout and "[arctic] skipped" in proc.stdout
    assert (out / "mano/mano_right.urdf").is_file()
    assert not (REPO / ".hydra").exists()
    np.testing.assert_equal(sorted(os.listdir(out)), ["mano"])


def test_the_docs_commands_compose(tmp_path, monkeypatch):
    """Every `python -m src.{prepare,train,evaluate}` line of docs/arctic_mano.md is a valid config."""
    import re

    monkeypatch.setenv("ARTIGRASP_DATA", str(tmp_path))
    text = (REPO / "docs" / "arctic_mano.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", text, re.S)
    lines = [
        ln.strip().replace("<run dir>", str(tmp_path / "run")).replace("$ARTIGRASP_DATA", str(tmp_path))
        for b in blocks
        for ln in b.replace("\\\n", " ").splitlines()
    ]
    commands = [ln.split()[2:] for ln in lines if re.match(r"python -m src\.(prepare|train|evaluate)\b", ln)]
    names = {"src.prepare": "prepare", "src.train": "config", "src.evaluate": "evaluate"}
    assert sorted({c[0] for c in commands}) == sorted(names)
    for module, *args in commands:
        cfg = compose_cfg(args, config_name=names[module])
        if module == "src.evaluate":
            assert cfg.objects.reference_split == "test"
            assert cfg.objects.reference_dir == f"{tmp_path}/arctic/references"
