"""The docs site builds (mkdocs --strict) and every page works in a real browser: headless Chromium
loads it from a local server without console errors or failed loads, and its images and tables
render with a non-zero size. A screenshot of each page is saved (the folder is printed)."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import load_script

REPO = Path(__file__).resolve().parents[1]


def load_checker():
    return load_script("browser_check")


def build_site(out: Path) -> Path:
    if importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("material") is None:
        pytest.skip("mkdocs-material is not installed (pip install -e '.[docs]')")
    if shutil.which("npm") is None:  # the 3D viewer's script is bundled at build time (web/viewer/mkdocs_hook.py)
        pytest.skip("npm is not installed: the docs bundle the 3D viewer from the npm registry (apt-get install npm)")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, f"mkdocs build --strict failed:\n{done.stdout}\n{done.stderr}"
    return out


@pytest.mark.slow
def test_the_site_builds_strict_and_every_page_renders_in_chromium(tmp_path):
    site = build_site(tmp_path / "site")
    checker = load_checker()
    if checker.chromium_binary() is None:
        pytest.skip("no chromium on PATH (Debian: apt-get install chromium; .ci/run installs it)")
    if importlib.util.find_spec("websockets") is None:
        pytest.skip("the websockets package is not installed (pip install -e '.[docs]')")
    shots = tmp_path / "site_screenshots"
    reports = checker.check_site(site, shots)
    print(f"\n[browser] screenshots of {len(reports)} pages in {shots}")
    pages = {r["page"] for r in reports}
    for page in (
        "(home)",
        "reproduce/table1/",
        "reproduce/table2/",
        "reproduce/table5/",
        "concepts/hand/",
        "reference/configuration/",
        "differences/",
        "sweeps/",
    ):
        assert page in pages, f"{page} is not in the built site"
    problems = {r["page"]: r["problems"] for r in reports if r["problems"]}
    assert not problems, problems
    by_page = {r["page"]: r for r in reports}
    assert len(by_page["(home)"]["images"]) >= 1  # the home page's picture
    for table in ("table1", "table2", "table5"):  # ours beside the paper's numbers
        assert any(t["rows"] >= 3 for t in by_page[f"reproduce/{table}/"]["tables"])
    for concept in ("hand", "objects", "references", "features", "rewards", "curriculum", "tasks"):
        assert by_page[f"concepts/{concept}/"]["images"], f"the {concept} page has no figure"
    for r in reports:
        assert Path(r["screenshot"]).stat().st_size > 10_000  # a drawn page, not a blank one


def test_a_broken_image_and_a_console_error_are_reported():
    checker = load_checker()
    report = {
        "errors": ["console: boom"],
        "text": 10,
        "tables": [{"rows": 1, "drawn": [0, 0]}],
        "images": [{"src": "img/x.png", "complete": True, "natural": [0, 0], "drawn": [10, 10]}],
    }
    problems = checker.problems_of(report)
    assert "console: boom" in problems
    assert any("img/x.png did not render" in p for p in problems)
    assert any("table 0" in p for p in problems)


def test_the_site_lists_every_page_home_first(tmp_path):
    for page in ("index.html", "a/index.html", "a/b/index.html"):
        (tmp_path / page).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / page).write_text("<html></html>")
    assert load_checker().site_pages(tmp_path) == ["", "a/", "a/b/"]


@pytest.mark.skipif(shutil.which("chromium") is not None, reason="chromium is installed here")
def test_without_chromium_the_checker_says_what_to_install(tmp_path):
    with pytest.raises(FileNotFoundError, match="apt-get install chromium"):
        load_checker().check_site(tmp_path)
