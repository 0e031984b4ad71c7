"""The configuration reference page is generated from conf/ and committed up to date."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def load_script():
    spec = importlib.util.spec_from_file_location("config_reference", REPO / "scripts" / "config_reference.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def test_the_committed_configuration_reference_equals_a_fresh_generation():
    script = load_script()
    assert script.PAGE.read_text() == script.render(), "run: python scripts/config_reference.py"


def test_the_reference_shows_every_option_file_with_its_comments():
    script = load_script()
    page = script.render()
    for path in sorted((REPO / "conf").rglob("*.yaml")):
        rel = path.relative_to(REPO).as_posix()
        assert f"`{rel}`" in page, f"{rel} is missing from the reference"
    # the comments are kept: a line of conf/scale/smoke.yaml's and of conf/config.yaml's
    assert "each protocol on one trial" in page and "PPO iterations per phase" in page


def test_leading_comment_drops_the_package_line():
    script = load_script()
    assert script.leading_comment("# @package _global_\n# Says what.\n# More.\nkey: 1\n# not this\n") == "Says what. More."
