"""Paper tables from synthetic metrics.json files."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from src.tables import build_tables, collect, to_latex, to_markdown, write_tables

REPO = Path(__file__).resolve().parents[1]


def put(root: Path, name: str, **doc) -> None:
    path = root / name / "metrics.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"ablation": "none", "n_trials": 10, "objects": ["box"], **doc}))


@pytest.fixture
def sweep(tmp_path):
    root = tmp_path / "sweep"
    for seed, (suc_g, suc_a) in enumerate([(0.6, 0.4), (0.8, 0.6)]):
        put(root, f"art_s{seed}/grasp", method="artigrasp", protocol="grasp", seed=seed, suc_g=suc_g, pe=0.1, ae=0.5,
            track_g=0.1, n_trials=30)
        put(root, f"art_s{seed}/free", method="artigrasp", protocol="articulate", base="free", seed=seed, suc_a=suc_a,
            aae=0.5, sd=0.02, track_a=0.2, n_trials=5)
    put(root, "art_s0/fixed", method="artigrasp", protocol="articulate", base="fixed", seed=0, suc_a=1.0, aae=0.1, sd=0.0)
    put(root, "pd_ik", method="pd_ik", protocol="articulate", base="free", seed=0, suc_a=0.1, aae=0.9, sd=0.3)
    # An older metrics.json: the base in the protocol's name; only a fixed base for D-Grasp.
    put(root, "dgrasp", method="dgrasp", protocol="articulate_fixed_base", seed=0, suc_a=0.2, aae=0.8, sd=0.0)
    put(root, "dyn", method="artigrasp", protocol="dynamic", seed=0, suc_t=0.25, pe=0.04, ae=0.12, aae=0.45, n_trials=12)
    put(root, "abl", method="artigrasp", ablation="no_curriculum", protocol="grasp", seed=0, suc_g=0.5, pe=0.2, ae=0.7)
    (root / "notes").mkdir()
    (root / "notes" / "metrics.json").write_text(json.dumps({"loss": 1.0}))  # not an evaluation: ignored
    return root


def rows_of(tables, prefix):
    return next(rows for title, (_, rows) in tables.items() if title.startswith(prefix))


def test_table1_averages_seeds_prefers_the_free_base_and_puts_the_paper_beside(sweep):
    tables = build_tables(collect([sweep]))
    t1 = rows_of(tables, "Table I")
    ours = {r["model"]: r for r in t1 if r["source"] == "ours"}
    paper = {r["model"]: r for r in t1 if r["source"] == "paper"}
    art = ours["ArtiGrasp"]
    assert art["suc_g"] == pytest.approx(0.7) and art["suc_a"] == pytest.approx(0.5)  # two seeds averaged
    assert art["art. base"] == "free"  # the fixed-base evaluation is left out of the row
    assert art["trials"] == "G 60 / A 10" and art["seeds"] == "G 2 / A 2"
    assert ours["D-Grasp"]["art. base"] == "fixed" and ours["D-Grasp"]["suc_g"] is None
    assert ours["PD+IK"]["sd"] == pytest.approx(0.3)
    assert paper["ArtiGrasp"]["suc_a"] == 0.55 and paper["PD+IK"]["pe"] == 1.20 and paper["D-Grasp"]["sd"] == 0.49
    # Paper row directly after ours, methods in the paper's order.
    assert [(r["model"], r["source"]) for r in t1][:2] == [("PD+IK", "ours"), ("PD+IK", "paper")]


def test_table2_dynamic_and_table5_ablations(sweep):
    tables = build_tables(collect([sweep]))
    t2 = rows_of(tables, "Table II")
    assert [(r["model"], r["source"]) for r in t2] == [("D-Grasp", "paper"), ("ArtiGrasp", "ours"), ("ArtiGrasp", "paper")]
    assert t2[1]["suc_t"] == 0.25 and t2[1]["trials"] == "D 12" and t2[2]["suc_t"] == 0.50
    t5 = {(r["model"], r["source"]): r for r in rows_of(tables, "Table V")}
    assert t5[("w/o curriculum", "ours")]["suc_g"] == 0.5 and t5[("w/o curriculum", "paper")]["suc_a"] == 0.36
    assert t5[("ArtiGrasp (full)", "ours")]["suc_g"] == pytest.approx(0.7)
    assert ("w/o cooperation", "paper") in t5 and ("w/o cooperation", "ours") not in t5


def test_cli_writes_markdown_csv_and_latex(sweep, tmp_path):
    out = tmp_path / "tables"
    proc = subprocess.run([sys.executable, "-m", "src.tables", str(sweep), "--out", str(out)], cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "### Table I" in proc.stdout and "| ArtiGrasp | ours | 0.70 |" in proc.stdout
    rows = list(csv.DictReader((out / "tables.csv").open()))
    assert {r["table"] for r in rows} == {"Table I", "Table II", "Table V"}
    assert (out / "tables.md").read_text() == to_markdown(build_tables(collect([sweep])))
    tex = (out / "tables.tex").read_text()
    assert tex.count(r"\begin{tabular}") == 3 and "w/o art. features" in tex and r"art. base" in tex


def test_no_metrics_is_an_error_that_says_what_to_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="python -m src.evaluate"):
        write_tables([tmp_path], tmp_path / "out")
    assert "Table I" in to_latex(build_tables([]))  # empty tables still render
