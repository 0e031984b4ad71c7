"""The paper's result tables from evaluation outputs: ``python -m src.tables <run or sweep dirs ...>``.

Collects every ``metrics.json`` under the given dirs and lays them out as the paper's Table I
(grasp and articulation per method), Table II (dynamic grasping and articulation), Table IV
(references from motion capture against references from image-based estimates) and Table V
(ablations), our numbers beside the published ones (SPEC §10). Each paper row states the setting
its numbers were made in (:data:`PAPER_TABLES`): the method, the ablation config, the curriculum
phases trained, the reference split, the object base at evaluation, the protocol with its
actions and where the references' poses came from. A file joins a paper row only when every one of those matches the file's own record;
any other file goes to the "other settings" table under the paper table nearest to it, one row
per setting, named by what differs from the paper's row (``ArtiGrasp — phase 1 only, train
split, fixed base``). Several files of one row (seeds) are averaged. Writes ``tables.md``,
``tables.csv`` and ``tables.tex`` into ``--out`` and prints the Markdown.

Adding a paper table is one more :class:`PaperTable` in :data:`PAPER_TABLES`. Adding a setting
field (e.g. where a table's references come from) is one more field of :class:`Setting`, with the
value of the existing rows as its default, and its reader and wording in :data:`FIELDS`.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from src.fileio import atomic_write_text

#: A protocol's metrics (metrics.json keys), in the paper's column order.
PROTOCOL_COLUMNS = {
    "grasp": ("suc_g", "pe", "ae"),
    "articulate": ("suc_a", "aae", "sd"),
    "dynamic": ("suc_t", "pe", "ae", "aae"),
}
HEADERS = {"suc_g": "Suc.G", "pe": "PE", "ae": "AE", "suc_a": "Suc.A", "aae": "AAE", "sd": "SD", "suc_t": "Suc.T"}
METHOD_NAMES = {"pd_ik": "PD+IK", "dgrasp": "D-Grasp", "artigrasp": "ArtiGrasp", "scripted": "Scripted"}
#: The curriculum phases trained to their end, in order (metrics.json's ``curriculum_completed``).
FULL_CURRICULUM = ("phase1", "phase2")
GRASP_AND_ARTICULATE = ("grasp", "articulate")


@dataclass(frozen=True)
class Setting:
    """What a paper row's numbers were made with. A metrics.json joins the row when its protocol is
    one of ``protocols`` and every other field equals the file's own (read by :data:`FIELDS`)."""

    method: str
    ablation: str | None  # the ablation config composed (conf/ablation/<name>.yaml); None: none was
    curriculum: tuple[str, ...]  # the phases that trained the policies to their end; (): no training
    split: str  # the reference split the trials were drawn from
    base: str  # the object's base during the trials: free | fixed
    actions: str  # deterministic (the policy's mean action) | stochastic | none (no policy: zero residuals)
    protocols: tuple[str, ...]
    # Where the references' poses came from (metrics.json's reference_source): mocap (clean: motion
    # capture, or the synthesized references standing in for it) | mocap* (the motion-capture twins
    # of image-based references: the same frames) | image (image-based estimates) | noise:<preset>
    # (clean ones perturbed with an estimator's error statistics, references.noise).
    references: str = "mocap"
    # The articulation targets: task (the paper's: every object asked the protocol's angles) |
    # per-object (angles outside an object's articulation_range moved inside it, objects.per_object_range).
    targets: str = "task"


@dataclass(frozen=True)
class PaperRow:
    name: str
    numbers: dict[str, float]
    setting: Setting
    # False: a row of ours the paper does not have (the scripted controller's upper bound): no
    # "paper" line, only ours where files of its setting exist.
    published: bool = True


@dataclass(frozen=True)
class PaperTable:
    title: str
    rows: tuple[PaperRow, ...]
    source: str = "the paper's published numbers (ARCTIC objects and references, RaiSim, both hands)"

    @property
    def protocols(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(p for row in self.rows for p in row.setting.protocols))

    @property
    def metric_columns(self) -> tuple[str, ...]:
        return tuple(c for p in self.protocols for c in PROTOCOL_COLUMNS[p])

    def __post_init__(self):
        columns = [c for p in self.protocols for c in PROTOCOL_COLUMNS[p]]
        if len(columns) != len(set(columns)):  # e.g. grasp and dynamic both have PE: one column cannot hold both
            raise ValueError(f"{self.title}: its protocols {self.protocols} share metric names {columns}")


# The published numbers (m, rad), each with the setting it was made in.
TABLE_I = PaperTable(
    "Table I: grasping and articulation",
    (
        PaperRow(
            "PD+IK",
            dict(suc_g=0.13, pe=1.20, ae=1.50, suc_a=0.28, aae=0.80, sd=0.39),
            Setting(
                method="pd_ik",
                ablation=None,
                curriculum=(),
                split="test",
                base="free",
                actions="none",
                protocols=GRASP_AND_ARTICULATE,
            ),
        ),
        PaperRow(
            "D-Grasp",
            dict(suc_g=0.72, pe=0.12, ae=0.62, suc_a=0.22, aae=0.93, sd=0.49),
            Setting(
                method="dgrasp",
                ablation=None,
                curriculum=("phase2",),
                split="test",
                base="free",
                actions="deterministic",
                protocols=GRASP_AND_ARTICULATE,
            ),
        ),
        PaperRow(
            "ArtiGrasp",
            dict(suc_g=0.71, pe=0.13, ae=0.69, suc_a=0.55, aae=0.57, sd=0.01),
            Setting(
                method="artigrasp",
                ablation=None,
                curriculum=FULL_CURRICULUM,
                split="test",
                base="free",
                actions="deterministic",
                protocols=GRASP_AND_ARTICULATE,
            ),
        ),
        PaperRow(
            "Scripted",
            {},
            Setting(
                method="scripted",
                ablation=None,
                curriculum=(),
                split="test",
                base="free",
                actions="none",
                protocols=GRASP_AND_ARTICULATE,
            ),
            published=False,
        ),
    ),
)
TABLE_II = PaperTable(
    "Table II: dynamic grasping and articulation",
    (
        PaperRow(
            "D-Grasp",
            dict(suc_t=0.11, pe=0.05, ae=0.15, aae=0.66),
            Setting(
                method="dgrasp",
                ablation=None,
                curriculum=("phase2",),
                split="test",
                base="free",
                actions="deterministic",
                protocols=("dynamic",),
            ),
        ),
        PaperRow(
            "ArtiGrasp",
            dict(suc_t=0.50, pe=0.03, ae=0.10, aae=0.41),
            Setting(
                method="artigrasp",
                ablation=None,
                curriculum=FULL_CURRICULUM,
                split="test",
                base="free",
                actions="deterministic",
                protocols=("dynamic",),
            ),
        ),
        PaperRow(
            "Scripted",
            {},
            Setting(
                method="scripted",
                ablation=None,
                curriculum=(),
                split="test",
                base="free",
                actions="none",
                protocols=("dynamic",),
            ),
            published=False,
        ),
    ),
)
TABLE_V = PaperTable(
    "Table V: ablations",
    (
        PaperRow(
            "ArtiGrasp (full)",
            dict(suc_g=0.71, pe=0.13, ae=0.69, suc_a=0.55, aae=0.57, sd=0.01),
            Setting(
                method="artigrasp",
                ablation="none",
                curriculum=FULL_CURRICULUM,
                split="test",
                base="free",
                actions="deterministic",
                protocols=GRASP_AND_ARTICULATE,
            ),
        ),
        PaperRow(
            "w/o curriculum",
            dict(suc_g=0.74, pe=0.13, ae=0.65, suc_a=0.36, aae=0.77, sd=0.02),
            Setting(
                method="artigrasp",
                ablation="no_curriculum",
                curriculum=("phase2",),
                split="test",
                base="free",
                actions="deterministic",
                protocols=GRASP_AND_ARTICULATE,
            ),
        ),
        PaperRow(
            "w/o cooperation",
            dict(suc_g=0.21, pe=0.32, ae=1.43, suc_a=0.48, aae=0.65, sd=0.02),
            Setting(
                method="artigrasp",
                ablation="no_cooperation",
                curriculum=("phase1",),
                split="test",
                base="free",
                actions="deterministic",
                protocols=GRASP_AND_ARTICULATE,
            ),
        ),
        PaperRow(
            "w/o art. features",
            dict(suc_g=0.67, pe=0.15, ae=0.73, suc_a=0.48, aae=0.67, sd=0.01),
            Setting(
                method="artigrasp",
                ablation="no_art_features",
                curriculum=FULL_CURRICULUM,
                split="test",
                base="free",
                actions="deterministic",
                protocols=GRASP_AND_ARTICULATE,
            ),
        ),
    ),
)
# Table IV: the same frames of the validation subject (s05), references from both sources; the
# asterisk marks motion capture. Its numbers are not in SPEC.md and could not be read here: None
# prints as "–" until they are filled in from the paper.
TABLE_IV_SETTING = dict(
    method="artigrasp",
    ablation=None,
    curriculum=FULL_CURRICULUM,
    split="test",
    base="free",
    actions="deterministic",
    protocols=GRASP_AND_ARTICULATE,
)
TABLE_IV = PaperTable(
    "Table IV: references from motion capture and from images",
    (
        PaperRow(
            "ArtiGrasp, mocap*",
            dict.fromkeys(PROTOCOL_COLUMNS["grasp"] + PROTOCOL_COLUMNS["articulate"]),
            Setting(**TABLE_IV_SETTING, references="mocap*"),
        ),
        PaperRow(
            "ArtiGrasp, image-based",
            dict.fromkeys(PROTOCOL_COLUMNS["grasp"] + PROTOCOL_COLUMNS["articulate"]),
            Setting(**TABLE_IV_SETTING, references="image"),
        ),
    ),
    source="the paper's Table IV (ARCTIC's validation subject, RaiSim, both hands); its numbers are not in "
    "SPEC.md and show as – until filled in (src/tables.py TABLE_IV)",
)
PAPER_TABLES = (TABLE_I, TABLE_II, TABLE_IV, TABLE_V)


def read_curriculum(doc: dict) -> tuple[str, ...] | None:
    """The phases that trained the evaluated policies to their end, then the checkpoint's own phase
    if it stopped before its end; None where the file does not record them (written before
    ``curriculum_completed`` was)."""
    completed = doc.get("curriculum_completed")
    if completed is None:
        return None
    phase = doc.get("phase")
    return tuple(completed) + ((f"{phase} unfinished",) if phase and phase not in completed else ())


def describe_curriculum(phases: tuple[str, ...] | None) -> str:
    if phases is None:
        return "phases trained not recorded"
    if not phases:
        return "no training"
    named = [p.replace("phase", "phase ", 1).replace(" unfinished", " (unfinished)") for p in phases]
    return " → ".join(named) + (" only" if len(named) == 1 else "")


@dataclass(frozen=True)
class Field:
    read: Callable[[dict], object]  # the value a (normalised) metrics.json records
    describe: Callable[[object], str]  # the value in words, as "other settings" names it


ACTIONS = {"deterministic": "mean actions", "stochastic": "sampled actions", "none": "no policy"}


def describe_references(source: str) -> str:
    if source == "mocap":
        return "mocap references"
    if source == "mocap*":
        return "mocap twins of image-based references"
    if source == "image":
        return "image-based references"
    if source.startswith("noise:"):
        return f"mocap references + {source.split(':', 1)[1]} noise"
    return f"references {source}"


def estimated(source: str) -> bool:
    """Poses from an estimator, real (image) or simulated (noise:<preset>)."""
    return source not in ("mocap", "mocap*")


#: How each :class:`Setting` field is read from a metrics.json and named; in the order the
#: "other settings" rows name them.
FIELDS: dict[str, Field] = {
    "method": Field(lambda d: d.get("method"), lambda v: f"method {METHOD_NAMES.get(v, v)}"),
    "ablation": Field(lambda d: d.get("ablation"), lambda v: "no ablation config" if v is None else f"ablation={v}"),
    "curriculum": Field(read_curriculum, describe_curriculum),
    "split": Field(lambda d: d.get("reference_split"), lambda v: f"{v} split" if v else "split not recorded"),
    "base": Field(lambda d: d.get("base"), lambda v: f"{v} base" if v else "base not recorded"),
    "actions": Field(lambda d: d.get("actions"), lambda v: ACTIONS.get(v, f"actions {v}")),
    # Files written before reference_source was recorded scored clean references.
    "references": Field(lambda d: d.get("reference_source") or "mocap", describe_references),
    # Files written before articulation_targets was recorded asked every object the task's angles.
    "targets": Field(
        lambda d: d.get("articulation_targets") or "task",
        lambda v: "the task's target angles" if v == "task" else "per-object articulation ranges",
    ),
}
_compared = [f.name for f in dataclasses.fields(Setting) if f.name != "protocols"]
if sorted(FIELDS) != sorted(_compared):  # a new Setting field needs its reader and wording
    raise RuntimeError(f"src.tables: FIELDS {sorted(FIELDS)} and Setting's fields {sorted(_compared)} differ")


def setting_of(doc: dict) -> dict:
    """A metrics.json's own setting: field -> value, as :data:`FIELDS` reads it."""
    return {name: field.read(doc) for name, field in FIELDS.items()}


def row_setting(row: PaperRow) -> dict:
    return {name: getattr(row.setting, name) for name in FIELDS}


def matches(doc: dict, row: PaperRow) -> bool:
    return doc["protocol"] in row.setting.protocols and setting_of(doc) == row_setting(row)


#: Field values a setting leaves unsaid, being what every table but Table IV assumes.
UNSAID = {"ablation": None, "references": "mocap", "targets": "task"}


def describe_setting(setting: dict, skip=("method",)) -> str:
    """A setting in words (``phase 1 → phase 2, test split, free base, mean actions``)."""
    return ", ".join(
        FIELDS[name].describe(value)
        for name, value in setting.items()
        if name not in skip and not (name in UNSAID and value == UNSAID[name])
    )


def normalise(doc: dict) -> dict:
    """Older metrics.json wrote ``protocol: articulate_fixed_base``: split it into protocol and base."""
    doc = dict(doc)
    protocol = str(doc.get("protocol", ""))
    for base in ("fixed", "free"):
        if protocol.endswith(f"_{base}_base"):
            doc["protocol"], doc["base"] = protocol[: -len(f"_{base}_base")], base
    return doc


def collect(dirs: Sequence[str | Path]) -> list[dict]:
    """Every metrics.json under ``dirs`` (a dir or a metrics.json itself), with ``_path``; one per
    evaluation (protocol, setting, seed, checkpoint, objects, references), the newest file winning."""
    found: dict[tuple, dict] = {}
    for d in dirs:
        d = Path(d)
        if not d.exists():
            raise FileNotFoundError(f"{d}: no such file or directory")
        files = [d] if d.is_file() else sorted(d.rglob("metrics.json"))
        for path in sorted(files, key=lambda p: p.stat().st_mtime):
            doc = normalise(json.loads(path.read_text()))
            if doc.get("protocol") not in PROTOCOL_COLUMNS:  # the paper's tables have columns for these
                continue
            key = (
                doc["protocol"],
                tuple(setting_of(doc).items()),
                doc.get("seed"),
                doc.get("checkpoint"),
                tuple(doc.get("objects") or ()),
                tuple(doc.get("reference_dir") or ()),
            )
            found[key] = {**doc, "_path": str(path)}
    return list(found.values())


def nearest_row(doc: dict, tables: Sequence[PaperTable]) -> tuple[PaperTable, PaperRow] | None:
    """The paper row a file is closest to among those of its protocol: same method first, then same
    ablation (or at least an ablation where it has one), then the fewest other differing fields
    (ties: the earlier table and row)."""
    own = setting_of(doc)

    def distance(pair):
        theirs = row_setting(pair[1])
        # An ablation the paper lacks sits with the paper's ablations, not with its methods; references
        # from an estimator (simulated noise too) sit with the image-based row.
        return (
            own["method"] != theirs["method"],
            own["ablation"] != theirs["ablation"],
            (own["ablation"] is None) != (theirs["ablation"] is None),
            estimated(own["references"]) != estimated(theirs["references"]),
            sum(own[f] != theirs[f] for f in FIELDS if f not in ("method", "ablation")),
        )

    candidates = [(t, r) for t in tables for r in t.rows if doc["protocol"] in r.setting.protocols]
    return min(candidates, key=distance) if candidates else None


def other_label(setting: dict, table: PaperTable, row: PaperRow) -> tuple[str, list[str]]:
    """The name and the differing fields of an "other settings" row: against the paper's row of the
    same method, else against what every row of the table shares."""
    theirs = row_setting(row)
    if setting["method"] == theirs["method"]:
        name = (
            row.name
            if setting["ablation"] == theirs["ablation"]
            else METHOD_NAMES.get(setting["method"], str(setting["method"]))
        )
        return name, [FIELDS[f].describe(v) for f, v in setting.items() if f != "method" and v != theirs[f]]
    published = [r for r in table.rows if r.published]  # what the paper's own rows share
    shared = {f: row_setting(published[0])[f] for f in FIELDS if len({repr(row_setting(r)[f]) for r in published}) == 1}
    differing = [FIELDS[f].describe(v) for f, v in setting.items() if f in shared and f != "method" and v != shared[f]]
    return METHOD_NAMES.get(setting["method"], str(setting["method"])), ["not in the paper's table", *differing]


def combine(docs: Sequence[dict], protocols: Sequence[str]) -> dict:
    """Means over files (seeds) of each protocol's metrics, with the trials and seeds behind them
    (per protocol present: ``G 60 / A 10``)."""
    out, trials, seeds = {}, [], []
    for protocol in protocols:
        mine = [d for d in docs if d["protocol"] == protocol]
        for col in PROTOCOL_COLUMNS[protocol]:
            values = [d[col] for d in mine if d.get(col) is not None]
            out[col] = sum(values) / len(values) if values else None
        if mine:
            trials.append(f"{protocol[0].upper()} {sum(int(d.get('n_trials', 0)) for d in mine)}")
            seeds.append(f"{protocol[0].upper()} {len({d['seed'] for d in mine if d.get('seed') is not None})}")
    out["trials"], out["seeds"] = " / ".join(trials), " / ".join(seeds)
    return out


@dataclass
class TableLayout:
    """One paper table as laid out: its rows (ours, then the paper's, per paper row) and the
    "other settings" rows under it; each of our rows keeps the files behind it in ``paths``."""

    table: PaperTable
    rows: list[dict]
    other_rows: list[dict]

    @property
    def columns(self) -> list[str]:
        return ["model", "source", *self.table.metric_columns, "trials", "seeds"]

    @property
    def other_columns(self) -> list[str]:
        return ["run", *self.table.metric_columns, "trials", "seeds"]

    def setting_note(self) -> str:
        return "; ".join(
            f"{r.name} — {describe_setting(row_setting(r))}" + ("" if r.published else " (ours only, not in the paper)")
            for r in self.table.rows
        )


def build_tables(entries: Sequence[dict], tables: Sequence[PaperTable] = PAPER_TABLES) -> dict[str, TableLayout]:
    """Table title -> its layout. A file goes into every paper row whose setting it matches, else
    into the "other settings" of the paper table nearest to it."""
    in_row: dict[tuple[str, str], list[dict]] = {}
    others: dict[str, dict[tuple, dict]] = {t.title: {} for t in tables}
    for doc in entries:
        placed = [(t, r) for t in tables for r in t.rows if matches(doc, r)]
        for table, row in placed:
            in_row.setdefault((table.title, row.name), []).append(doc)
        if placed:
            continue
        nearest = nearest_row(doc, tables)
        if nearest is None:
            continue
        table, row = nearest
        setting = setting_of(doc)
        group = others[table.title].setdefault(tuple(setting.items()), {"setting": setting, "near": row, "docs": []})
        group["docs"].append(doc)
    layouts = {}
    for table in tables:
        rows = []
        for paper in table.rows:
            described = describe_setting(row_setting(paper))
            mine = in_row.get((table.title, paper.name), [])
            if mine:
                rows.append(
                    {
                        "model": paper.name,
                        "source": "ours",
                        "setting": described,
                        **combine(mine, table.protocols),
                        "paths": sorted(d["_path"] for d in mine),
                    }
                )
            if paper.published:
                rows.append(
                    {
                        "model": paper.name,
                        "source": "paper",
                        "setting": described,
                        **paper.numbers,
                        "trials": "",
                        "seeds": "",
                    }
                )
        order = {r.name: i for i, r in enumerate(table.rows)}
        other_rows = []
        for group in others[table.title].values():
            name, differing = other_label(group["setting"], table, group["near"])
            row = {
                "run": f"{name} — {', '.join(differing)}" if differing else name,
                "model": name,
                "source": "ours",
                "setting": describe_setting(group["setting"]),
                **combine(group["docs"], table.protocols),
                "paths": sorted(d["_path"] for d in group["docs"]),
            }
            other_rows.append((order[group["near"].name], row))
        # Under the paper row each is nearest to, in the paper's order.
        other_rows = [row for _, row in sorted(other_rows, key=lambda pair: (pair[0], pair[1]["run"]))]
        layouts[table.title] = TableLayout(table, rows, other_rows)
    return layouts


def cell(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.2f}"
    return str(value)


def header(col: str) -> str:
    return HEADERS.get(col, col)


def markdown_table(cols: Sequence[str], rows: Sequence[dict]) -> list[str]:
    return [
        "| " + " | ".join(header(c) for c in cols) + " |",
        "|" + "---|" * len(cols),
        *("| " + " | ".join(cell(r.get(c)) for c in cols) + " |" for r in rows),
    ]


def to_markdown(tables: dict[str, TableLayout]) -> str:
    parts = []
    for title, layout in tables.items():
        short = title.split(":")[0]
        parts += [
            f"### {title}",
            "",
            *markdown_table(layout.columns, layout.rows),
            "",
            f"Our row stands beside a paper row only when its runs were made in that row's setting: "
            f"{layout.setting_note()}. Paper rows: {layout.table.source}.",
            "",
        ]
        if layout.other_rows:
            parts += [
                f"#### {short}: other settings",
                "",
                "Our runs in any other setting, one row per setting, named by how it differs from the paper's row:",
                "",
                *markdown_table(layout.other_columns, layout.other_rows),
                "",
            ]
    return "\n".join(parts)


def to_csv(tables: dict[str, TableLayout]) -> str:
    metric_cols = list(dict.fromkeys(c for cols in PROTOCOL_COLUMNS.values() for c in cols))
    cols = ["table", "model", "source", "setting", *metric_cols, "trials", "seeds"]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    writer.writeheader()
    for title, layout in tables.items():
        short = title.split(":")[0]
        for r in layout.rows:
            writer.writerow({"table": short, **{k: ("" if v is None else v) for k, v in r.items()}})
        for r in layout.other_rows:
            writer.writerow(
                {
                    "table": f"{short} (other settings)",
                    **{k: ("" if v is None else v) for k, v in r.items()},
                    "model": r["run"],
                }
            )
    return buf.getvalue()


def _tex(text: str) -> str:
    return str(text).replace("_", r"\_").replace("&", r"\&").replace("%", r"\%").replace("→", r"$\to$")


def latex_table(caption: str, cols: Sequence[str], rows: Sequence[dict], text_cols: int) -> list[str]:
    return [
        f"% {caption}",
        r"\begin{tabular}{" + "l" * text_cols + "r" * (len(cols) - text_cols) + "}",
        r"\toprule",
        " & ".join(_tex(header(c)) for c in cols) + r" \\",
        r"\midrule",
        *(" & ".join(_tex(cell(r.get(c))) for c in cols) + r" \\" for r in rows),
        r"\bottomrule",
        r"\end{tabular}",
        "",
    ]


def to_latex(tables: dict[str, TableLayout]) -> str:
    parts = [r"% tables from python -m src.tables; \toprule etc. need \usepackage{booktabs}", ""]
    for title, layout in tables.items():
        parts += latex_table(f"{title}; {layout.setting_note()}", layout.columns, layout.rows, 2)
        if layout.other_rows:
            parts += latex_table(f"{title.split(':')[0]}: other settings", layout.other_columns, layout.other_rows, 1)
    return "\n".join(parts)


def write_tables(dirs: Sequence[str | Path], out: str | Path) -> dict[str, TableLayout]:
    entries = collect(dirs)
    if not entries:
        raise FileNotFoundError(
            f"no metrics.json with a protocol under {[str(d) for d in dirs]}; "
            "evaluate first: python -m src.evaluate checkpoint=<run dir>"
        )
    tables = build_tables(entries)
    out = Path(out)
    atomic_write_text(out / "tables.md", to_markdown(tables))
    atomic_write_text(out / "tables.csv", to_csv(tables))
    atomic_write_text(out / "tables.tex", to_latex(tables))
    return tables


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m src.tables", description=__doc__.split("\n\n")[0])
    parser.add_argument("dirs", nargs="+", help="run, evaluation or sweep dirs (searched for metrics.json)")
    parser.add_argument("--out", default="outputs/tables", help="where tables.md, tables.csv, tables.tex go")
    args = parser.parse_args(argv)
    tables = write_tables(args.dirs, args.out)
    print(to_markdown(tables))
    ours = sum(r["source"] == "ours" for t in tables.values() for r in t.rows)
    other = sum(len(t.other_rows) for t in tables.values())
    print(
        f"[tables] {ours} of our rows in the paper's settings, {other} in other settings "
        f"-> {args.out}/tables.{{md,csv,tex}}"
    )


if __name__ == "__main__":
    main()
