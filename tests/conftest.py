"""Shared fixtures: Hydra configs composed in-process, small envs on the CPU backend."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

import src.config.store  # noqa: F401  (registers the schemas the configs compose from)

CONF_DIR = str(Path(__file__).resolve().parents[1] / "conf")

warnings.filterwarnings("ignore", message="Failed to find system libvulkan")


def load_script(name: str):
    """A module from scripts/ (not a package), e.g. ``load_script("config_reference")``."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def compose_cfg(overrides=(), config_name="config"):
    with initialize_config_dir(config_dir=CONF_DIR, version_base="1.3"):
        return compose(config_name=config_name, overrides=list(overrides), return_hydra_config=False)


@pytest.fixture
def smoke_cfg():
    return compose_cfg(["experiment=smoke"])


def reference_kind_counts(*paths):
    """Counter of (kind, part, hand set) over the references of reference files: what a rebuild on
    another software stack must reproduce (contact-rich trials flip marginal candidates, so the
    exact bytes only repeat on one stack)."""
    import json
    from collections import Counter

    out = Counter()
    for path in paths:
        for r in json.loads(Path(path).read_text())["references"]:
            out[(r["kind"], r.get("part"), tuple(sorted(r["hands"])))] += 1
    return out


def assert_same_reference_kinds(made, committed):
    assert set(made) == set(committed), (made, committed)
    assert all(abs(made[k] - committed[k]) <= max(1, committed[k] // 5) for k in committed), (made, committed)
