"""Table IV in src.tables: runs on image-based references and on their mocap twins stand beside the
paper's two rows; runs on noise-perturbed references sit under it, named by the noise."""

from __future__ import annotations

from pathlib import Path

from src.tables import build_tables, collect, to_markdown
from tests.test_tables import ours_in_paper_rows, put

TABLE_IV = "Table IV: references from motion capture and from images"


def test_both_sources_land_in_table_iv_and_nowhere_else(tmp_path):
    for source, suc_g in (("mocap*", 0.7), ("image", 0.4)):
        put(tmp_path, source, "grasp", reference_source=source, suc_g=suc_g)
        put(tmp_path, source, "articulate", reference_source=source)
    put(tmp_path, "clean", "grasp", reference_source="mocap")  # the whole test split: Table I's
    tables = build_tables(collect([tmp_path]))
    ours = ours_in_paper_rows(tables)
    assert [(r["model"], r["suc_g"]) for r in ours[TABLE_IV]] == [
        ("ArtiGrasp, mocap*", 0.7),
        ("ArtiGrasp, image-based", 0.4),
    ]
    assert [r["model"] for r in ours["Table I: grasping and articulation"]] == ["ArtiGrasp"]
    assert not any(t.other_rows for t in tables.values())
    text = to_markdown(tables)
    # The paper's numbers are not known here: its rows show dashes, and the note says so.
    assert "| ArtiGrasp, image-based | paper | – | – | – | – | – | – |  |  |" in text
    assert "mocap twins of image-based references" in text and "src/tables.py TABLE_IV" in text


def test_a_run_on_perturbed_references_sits_under_table_iv_named_by_its_noise(tmp_path):
    put(tmp_path, "noisy", "grasp", reference_source="noise:arcticnet_sf")
    put(tmp_path, "noisy_train", "grasp", reference_source="noise:arcticnet_sf", reference_split="train")
    tables = build_tables(collect([tmp_path]))
    assert not any(ours_in_paper_rows(tables).values())
    assert [r["run"] for r in tables[TABLE_IV].other_rows] == [
        "ArtiGrasp, image-based — mocap references + arcticnet_sf noise",
        "ArtiGrasp, image-based — train split, mocap references + arcticnet_sf noise",
    ]
    assert not tables["Table I: grasping and articulation"].other_rows


def test_the_pages_table_is_laid_out_from_its_committed_metrics(tmp_path):
    """docs/data/table4/table.md is what src.tables makes of docs/data/table4/metrics/ (made by
    scripts/table4_synthetic.py --docs from synthetic predictions), and both sources are in it."""
    import importlib.util

    repo = Path(__file__).resolve().parents[1]
    data = repo / "docs" / "data" / "table4"
    spec = importlib.util.spec_from_file_location("table4_synthetic", repo / "scripts" / "table4_synthetic.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    tables = build_tables(collect([data / "metrics"]))
    text = to_markdown({TABLE_IV: tables[TABLE_IV]}).replace(f"### {TABLE_IV}\n\n", "")
    assert text == (data / "table.md").read_text(), "rerun python scripts/table4_synthetic.py --docs"
    assert [r["model"] for r in ours_in_paper_rows(tables)[TABLE_IV]] == ["ArtiGrasp, mocap*", "ArtiGrasp, image-based"]
    assert script.TITLE == TABLE_IV
