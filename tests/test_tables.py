"""Paper tables from synthetic metrics.json files: a run stands beside a paper row only in that
row's setting; every other run is in "other settings", named by what differs."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from src.tables import PaperRow, PaperTable, Setting, build_tables, collect, to_latex, to_markdown, write_tables

REPO = Path(__file__).resolve().parents[1]
#: metrics.json fields of a run in the paper's ArtiGrasp setting (Table I, Table II)
PAPER_SETTING = dict(
    method="artigrasp",
    ablation=None,
    curriculum_completed=["phase1", "phase2"],
    phase="phase2",
    reference_split="test",
    base="free",
    actions="deterministic",
)
METRICS = {
    "grasp": dict(suc_g=0.6, pe=0.1, ae=0.5),
    "articulate": dict(suc_a=0.4, aae=0.5, sd=0.02),
    "dynamic": dict(suc_t=0.25, pe=0.04, ae=0.12, aae=0.45),
}


def put(root: Path, name: str, protocol: str, **doc) -> Path:
    path = root / name / f"eval_{protocol}" / "metrics.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        json.dumps(
            {
                **METRICS[protocol],
                "n_trials": 10,
                "objects": ["box"],
                "seed": 0,
                "protocol": protocol,
                **PAPER_SETTING,
                **doc,
            }
        )
    )
    return path


def layout(root: Path):
    return build_tables(collect([root]))


def ours_in_paper_rows(tables) -> dict[str, list[dict]]:
    return {title: [r for r in t.rows if r["source"] == "ours"] for title, t in tables.items()}


def other_runs(tables) -> dict[str, list[str]]:
    return {title: [r["run"] for r in t.other_rows] for title, t in tables.items()}


def test_a_full_method_run_on_the_test_split_with_a_free_base_lands_in_the_paper_row(tmp_path):
    for seed, (suc_g, suc_a) in enumerate([(0.6, 0.4), (0.8, 0.6)]):
        put(tmp_path, f"s{seed}", "grasp", seed=seed, suc_g=suc_g, n_trials=30)
        put(tmp_path, f"s{seed}", "articulate", seed=seed, suc_a=suc_a, n_trials=5)
    tables = layout(tmp_path)
    t1 = tables["Table I: grasping and articulation"]
    ours = [r for r in t1.rows if r["source"] == "ours"]
    assert [r["model"] for r in ours] == ["ArtiGrasp"]
    assert ours[0]["suc_g"] == pytest.approx(0.7) and ours[0]["suc_a"] == pytest.approx(0.5)  # two seeds averaged
    assert ours[0]["trials"] == "G 60 / A 10" and ours[0]["seeds"] == "G 2 / A 2"
    # Ours directly above the paper's row, whose numbers are the published ones.
    names = [(r["model"], r["source"]) for r in t1.rows]
    assert names[names.index(("ArtiGrasp", "ours")) + 1] == ("ArtiGrasp", "paper")
    assert next(r for r in t1.rows if r["source"] == "paper" and r["model"] == "ArtiGrasp")["suc_a"] == 0.55
    assert not any(other_runs(tables).values())
    # Not an ablation run: nothing in Table V's "ArtiGrasp (full)" row.
    assert not ours_in_paper_rows(tables)["Table V: ablations"]


QUICKSTART = dict(curriculum_completed=["phase1"], phase="phase1", reference_split="train", base="fixed")


@pytest.mark.parametrize(
    "protocol, fields, table, run",
    [
        ("articulate", dict(curriculum_completed=["phase1"], phase="phase1"), "Table I", "ArtiGrasp — phase 1 only"),
        (
            "grasp",
            dict(curriculum_completed=["phase1"], phase="phase2"),
            "Table I",
            "ArtiGrasp — phase 1 → phase 2 (unfinished)",
        ),
        ("grasp", dict(curriculum_completed=None), "Table I", "ArtiGrasp — phases trained not recorded"),
        ("grasp", dict(reference_split="train"), "Table I", "ArtiGrasp — train split"),
        ("articulate", dict(base="fixed"), "Table I", "ArtiGrasp — fixed base"),
        ("grasp", dict(actions="stochastic"), "Table I", "ArtiGrasp — sampled actions"),
        (
            "dynamic",
            dict(method="pd_ik", curriculum_completed=[], phase=None, actions="none"),
            "Table II",
            "PD+IK — not in the paper's table, no policy",
        ),
        (
            "dynamic",
            dict(ablation="no_curriculum", curriculum_completed=["phase2"]),
            "Table II",
            "ArtiGrasp — ablation=no_curriculum, phase 2 only",
        ),
        ("grasp", dict(ablation="no_contacts"), "Table V", "ArtiGrasp — ablation=no_contacts"),
        ("articulate", dict(ablation="no_curriculum"), "Table V", "w/o curriculum — phase 1 → phase 2"),
        ("articulate", dict(method="dgrasp", ablation="none"), "Table I", "D-Grasp — ablation=none, phase 1 → phase 2"),
        ("articulate", QUICKSTART, "Table I", "ArtiGrasp — phase 1 only, train split, fixed base"),
        (
            "articulate",
            dict(articulation_targets="per-object"),
            "Table I",
            "ArtiGrasp — per-object articulation ranges",
        ),
    ],
)
def test_each_mismatch_lands_in_other_settings_and_in_no_paper_row(tmp_path, protocol, fields, table, run):
    put(tmp_path, "run", protocol, **fields)
    tables = layout(tmp_path)
    assert not any(ours_in_paper_rows(tables).values())
    found = {title: runs for title, runs in other_runs(tables).items() if runs}
    assert list(found) == [next(t for t in tables if t.startswith(f"{table}:"))] and found.popitem()[1] == [run]


def test_the_quickstarts_metrics_file_is_named_by_its_phase_split_and_base(tmp_path):
    """What make quickstart writes (its metrics.json's fields, the run's numbers aside)."""
    path = tmp_path / "outputs" / "articulate" / "phase1" / "2026-01-01_00-00-00" / "metrics.json"
    path.parent.mkdir(parents=True)
    path.write_text(
        json.dumps(
            {
                "suc_a": 1.0,
                "aae": 0.396,
                "sd": 0.0,
                "n_trials": 10,
                "protocol": "articulate",
                "method": "artigrasp",
                "ablation": None,
                "curriculum_completed": ["phase1"],
                "base": "fixed",
                "actions": "deterministic",
                "objects": ["box"],
                "hands": ["right"],
                "seed": 0,
                "checkpoint": "x/phase1/checkpoints/model_000300",
                "phase": "phase1",
                "reference_split": "train",
            }
        )
    )
    text = to_markdown(layout(tmp_path))
    assert "| ArtiGrasp | ours |" not in text and "| ArtiGrasp (full) | ours |" not in text
    assert "| ArtiGrasp — phase 1 only, train split, fixed base | – | – | – | 1.00 | 0.40 | 0.00 | A 10 | A 1 |" in text


def test_an_ablation_none_run_is_table_v_full_method_not_table_i(tmp_path):
    put(tmp_path, "full", "grasp", ablation="none")
    put(tmp_path, "full", "articulate", ablation="none")
    ours = ours_in_paper_rows(layout(tmp_path))
    assert not ours["Table I: grasping and articulation"]
    assert [r["model"] for r in ours["Table V: ablations"]] == ["ArtiGrasp (full)"]


def test_each_paper_row_takes_only_its_own_setting(tmp_path):
    put(tmp_path, "dgrasp", "grasp", method="dgrasp", curriculum_completed=["phase2"])
    put(tmp_path, "pd_ik", "articulate", method="pd_ik", curriculum_completed=[], phase=None, actions="none")
    put(tmp_path, "dyn", "dynamic")
    put(tmp_path, "no_coop", "grasp", ablation="no_cooperation", curriculum_completed=["phase1"], phase="phase1")
    # D-Grasp after the full curriculum is not the paper's D-Grasp (trained in the phase-2 setting only).
    put(tmp_path, "dgrasp_full", "grasp", method="dgrasp", seed=1)
    tables = layout(tmp_path)
    ours = {title: [r["model"] for r in rows] for title, rows in ours_in_paper_rows(tables).items()}
    assert ours == {
        "Table I: grasping and articulation": ["PD+IK", "D-Grasp"],
        "Table II: dynamic grasping and articulation": ["ArtiGrasp"],
        "Table IV: references from motion capture and from images": [],
        "Table V: ablations": ["w/o cooperation"],
    }
    assert other_runs(tables)["Table I: grasping and articulation"] == ["D-Grasp — phase 1 → phase 2"]
    t2 = [r for r in tables["Table II: dynamic grasping and articulation"].rows if r["source"] == "ours"][0]
    assert t2["suc_t"] == 0.25 and t2["trials"] == "D 10"


def test_one_other_settings_row_per_setting_with_both_protocols(tmp_path):
    for seed in (0, 1):
        put(tmp_path, f"s{seed}", "grasp", seed=seed, reference_split="train", suc_g=0.2 * seed)
        put(tmp_path, f"s{seed}", "articulate", seed=seed, reference_split="train")
    put(tmp_path, "s0_fixed", "articulate", reference_split="train", base="fixed", suc_a=1.0)
    rows = layout(tmp_path)["Table I: grasping and articulation"].other_rows
    assert [r["run"] for r in rows] == ["ArtiGrasp — train split", "ArtiGrasp — train split, fixed base"]
    assert (
        rows[0]["suc_g"] == pytest.approx(0.1)
        and rows[0]["trials"] == "G 20 / A 20"
        and rows[0]["seeds"] == "G 2 / A 2"
    )
    assert rows[1]["suc_a"] == 1.0 and rows[1]["suc_g"] is None and rows[1]["trials"] == "A 10"
    assert rows[1]["setting"] == "phase 1 → phase 2, train split, fixed base, mean actions"


def test_one_checkpoint_scored_on_both_splits_is_two_evaluations(tmp_path):
    put(tmp_path, "test", "grasp", checkpoint="run/phase2/checkpoints/model_000002")
    put(tmp_path, "train", "grasp", checkpoint="run/phase2/checkpoints/model_000002", reference_split="train")
    tables = layout(tmp_path)
    assert [r["model"] for r in ours_in_paper_rows(tables)["Table I: grasping and articulation"]] == ["ArtiGrasp"]
    assert other_runs(tables)["Table I: grasping and articulation"] == ["ArtiGrasp — train split"]


def test_a_paper_table_is_data_its_rows_and_their_settings(tmp_path):
    """Another table (e.g. image-based references) is one more PaperTable: its rows, their settings."""
    table = PaperTable(
        "Table IV: test",
        (
            PaperRow(
                "ArtiGrasp (train refs)",
                dict(suc_g=0.5, pe=0.2, ae=0.7),
                Setting(
                    method="artigrasp",
                    ablation=None,
                    curriculum=("phase1", "phase2"),
                    split="train",
                    base="free",
                    actions="deterministic",
                    protocols=("grasp",),
                ),
            ),
        ),
    )
    put(tmp_path, "run", "grasp", reference_split="train")
    put(tmp_path, "run", "articulate", reference_split="train")  # no row of this table scores articulation
    tables = build_tables(collect([tmp_path]), tables=(table,))
    [laid] = tables.values()
    assert laid.columns == ["model", "source", "suc_g", "pe", "ae", "trials", "seeds"]
    assert [(r["model"], r["source"]) for r in laid.rows] == [
        ("ArtiGrasp (train refs)", "ours"),
        ("ArtiGrasp (train refs)", "paper"),
    ]
    assert laid.other_rows == []
    with pytest.raises(ValueError, match="share metric names"):
        PaperTable(
            "bad",
            (PaperRow("x", {}, Setting("artigrasp", None, (), "test", "free", "deterministic", ("grasp", "dynamic"))),),
        )


def test_older_files_with_the_base_in_the_protocol_name_are_read(tmp_path):
    path = put(tmp_path, "old", "articulate")
    old = {k: v for k, v in json.loads(path.read_text()).items() if k != "base"}
    path.write_text(json.dumps({**old, "protocol": "articulate_fixed_base"}))
    [entry] = collect([tmp_path])
    assert (entry["protocol"], entry["base"]) == ("articulate", "fixed")


def test_cli_writes_markdown_csv_and_latex(tmp_path):
    root = tmp_path / "sweep"
    put(root, "paper", "grasp")
    put(root, "quick", "articulate", **QUICKSTART)
    (root / "notes").mkdir()
    (root / "notes" / "metrics.json").write_text(json.dumps({"loss": 1.0}))  # not an evaluation: ignored
    out = tmp_path / "tables"
    proc = subprocess.run(
        [sys.executable, "-m", "src.tables", str(root), "--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "### Table I" in proc.stdout and "| ArtiGrasp | ours | 0.60 |" in proc.stdout
    assert (
        "#### Table I: other settings" in proc.stdout
        and "1 of our rows in the paper's settings, 1 in other" in proc.stdout
    )
    rows = list(csv.DictReader((out / "tables.csv").open()))
    assert {r["table"] for r in rows} == {"Table I", "Table II", "Table IV", "Table V", "Table I (other settings)"}
    quick = next(r for r in rows if r["table"] == "Table I (other settings)")
    assert quick["model"] == "ArtiGrasp — phase 1 only, train split, fixed base" and quick["suc_a"] == "0.4"
    assert (out / "tables.md").read_text() == to_markdown(build_tables(collect([root])))
    tex = (out / "tables.tex").read_text()
    assert tex.count(r"\begin{tabular}") == 5 and "w/o art. features" in tex and r"phase 1 only, train split" in tex


def test_no_metrics_is_an_error_that_says_what_to_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="python -m src.evaluate"):
        write_tables([tmp_path], tmp_path / "out")
    assert "Table I" in to_latex(build_tables([]))  # the paper's rows alone still render


def test_the_scripted_upper_bound_is_a_row_of_ours_alone_in_tables_i_and_ii(tmp_path):
    scripted = dict(method="scripted", curriculum_completed=[], phase=None, actions="none")
    for protocol in ("grasp", "articulate", "dynamic"):
        put(tmp_path, "scripted_test", protocol, **scripted)
    put(tmp_path, "scripted_train", "grasp", **scripted, reference_split="train")
    tables = layout(tmp_path)
    for title, protocol_key in (
        ("Table I: grasping and articulation", "suc_a"),
        ("Table II: dynamic grasping and articulation", "suc_t"),
    ):
        rows = [r for r in tables[title].rows if r["model"] == "Scripted"]
        # Ours only: the paper has no scripted row, so there is no "paper" line to stand beside.
        assert [r["source"] for r in rows] == ["ours"] and rows[0][protocol_key] is not None
        assert "Scripted — no training, test split, free base, no policy (ours only" in tables[title].setting_note()
    assert other_runs(tables)["Table I: grasping and articulation"] == ["Scripted — train split"]
    # A paper table without scripted files shows no scripted line at all.
    empty = layout(put(tmp_path / "none", "a", "grasp").parent.parent)
    assert not [r for r in empty["Table I: grasping and articulation"].rows if r["model"] == "Scripted"]
