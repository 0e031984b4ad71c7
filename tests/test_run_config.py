"""A run's saved config keeps the data paths the run used (ARTIGRASP_DATA resolved, nothing else changed)."""

from __future__ import annotations

from omegaconf import OmegaConf

from src.run_config import freeze_environment_values
from tests.conftest import compose_cfg


def test_saved_config_records_the_resolved_data_paths(tmp_path, monkeypatch):
    monkeypatch.setenv("ARTIGRASP_DATA", str(tmp_path / "data"))
    cfg = compose_cfg(["objects=arctic", "hand=mano"])
    saved = tmp_path / ".hydra" / "config.yaml"
    saved.parent.mkdir()
    OmegaConf.save(cfg, saved)  # as Hydra does: interpolations kept
    assert "${oc.env:ARTIGRASP_DATA" in saved.read_text()
    frozen = freeze_environment_values(saved, cfg)
    assert set(frozen) >= {"objects.reference_dir", "hand.urdf", "hand.geometry"}
    text = saved.read_text()
    assert "${oc.env:" not in text
    # Another environment reads the same paths back.
    monkeypatch.setenv("ARTIGRASP_DATA", "/elsewhere")
    back = OmegaConf.load(saved)
    assert back.objects.reference_dir == f"{tmp_path}/data/arctic/references"
    assert back.hand.urdf == f"{tmp_path}/data/mano/mano_{{side}}.urdf"
    # Other interpolations stay as Hydra wrote them; the rest of the config is unchanged.
    raw = OmegaConf.to_container(OmegaConf.load(saved), resolve=False)
    before = OmegaConf.to_container(cfg, resolve=False)
    for key in ("task", "agent", "reward", "train", "sim"):
        assert raw[key] == before[key], key


def test_config_without_environment_lookups_is_left_alone(tmp_path):
    saved = tmp_path / "config.yaml"
    saved.write_text("a: 1\nb: ${a}\n")
    assert freeze_environment_values(saved, OmegaConf.load(saved)) == []
    assert saved.read_text() == "a: 1\nb: ${a}\n"
    assert freeze_environment_values(tmp_path / "missing.yaml", OmegaConf.create({})) == []
