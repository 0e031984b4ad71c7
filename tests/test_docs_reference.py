"""The configuration reference page is generated from conf/ and committed up to date."""

from __future__ import annotations

from pathlib import Path

from tests.conftest import load_script

REPO = Path(__file__).resolve().parents[1]


def test_the_committed_configuration_reference_equals_a_fresh_generation():
    script = load_script("config_reference")
    assert script.PAGE.read_text() == script.render(), "run: python scripts/config_reference.py"


def test_the_reference_shows_every_option_file_with_its_comments():
    script = load_script("config_reference")
    page = script.render()
    for path in sorted((REPO / "conf").rglob("*.yaml")):
        rel = path.relative_to(REPO).as_posix()
        assert f"`{rel}`" in page, f"{rel} is missing from the reference"
    # the comments are kept: a line of conf/scale/smoke.yaml's and of conf/config.yaml's
    assert "each protocol on one trial" in page and "PPO iterations per phase" in page


def test_leading_comment_drops_the_package_line():
    script = load_script("config_reference")
    assert (
        script.leading_comment("# @package _global_\n# Says what.\n# More.\nkey: 1\n# not this\n") == "Says what. More."
    )


def test_the_reproduce_pages_tables_are_laid_out_from_their_committed_metrics(tmp_path):
    """docs/data/<table>/table.md is what src.tables makes of docs/data/<table>/metrics/ (the page
    shows the committed results, not numbers typed in)."""
    script = load_script("reproduce_table")
    for table in script.TABLES:
        data = REPO / "docs" / "data" / table
        fresh = tmp_path / table
        (fresh / "metrics").parent.mkdir(parents=True)
        (fresh / "metrics").symlink_to(data / "metrics")
        script.write_table(table, fresh)
        assert (fresh / "table.md").read_text() == (data / "table.md").read_text(), (
            f"rerun scripts/reproduce_table.py {table}"
        )
        assert "| paper |" in (data / "table.md").read_text()
        # Every committed result is on the page: beside a paper row (its setting) or under "other settings".
        from src.tables import build_tables, collect

        layout = build_tables(collect([data / "metrics"]))[script.TABLES[table][0]]
        shown = {p for row in [*layout.rows, *layout.other_rows] for p in row.get("paths", [])}
        assert shown == {str(p) for p in (data / "metrics").rglob("metrics.json")}, table
        page = (REPO / "docs" / "reproduce" / f"{table}.md").read_text()
        assert f'--8<-- "docs/data/{table}/table.md"' in page and f'--8<-- "docs/data/{table}/run.md"' in page
