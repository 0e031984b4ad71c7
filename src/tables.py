"""The paper's result tables from evaluation outputs: ``python -m src.tables <run or sweep dirs ...>``.

Collects every ``metrics.json`` under the given dirs and lays them out as the paper's Table I
(grasp and articulation per method), Table II (dynamic grasping and articulation) and Table V
(ablations), with the published numbers (SPEC §10) beside ours and the trials and seeds behind
each row. Rows are identified by the metrics' ``method``, ``ablation`` and ``protocol`` fields;
several files of one row (seeds) are averaged. Writes ``tables.md``, ``tables.csv`` and
``tables.tex`` into ``--out`` and prints the Markdown.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path

from src.eval.protocols import PROTOCOLS
from src.fileio import atomic_write_text

#: Published numbers (paper Tables I, II, V; ARCTIC references, RaiSim), m and rad.
PAPER_TABLE1 = {
    "pd_ik": dict(suc_g=0.13, pe=1.20, ae=1.50, suc_a=0.28, aae=0.80, sd=0.39),
    "dgrasp": dict(suc_g=0.72, pe=0.12, ae=0.62, suc_a=0.22, aae=0.93, sd=0.49),
    "artigrasp": dict(suc_g=0.71, pe=0.13, ae=0.69, suc_a=0.55, aae=0.57, sd=0.01),
}
PAPER_TABLE2 = {
    "dgrasp": dict(suc_t=0.11, pe=0.05, ae=0.15, aae=0.66),
    "artigrasp": dict(suc_t=0.50, pe=0.03, ae=0.10, aae=0.41),
}
PAPER_TABLE5 = {
    "none": PAPER_TABLE1["artigrasp"],
    "no_curriculum": dict(suc_g=0.74, pe=0.13, ae=0.65, suc_a=0.36, aae=0.77, sd=0.02),
    "no_cooperation": dict(suc_g=0.21, pe=0.32, ae=1.43, suc_a=0.48, aae=0.65, sd=0.02),
    "no_art_features": dict(suc_g=0.67, pe=0.15, ae=0.73, suc_a=0.48, aae=0.67, sd=0.01),
}
METHOD_NAMES = {"pd_ik": "PD+IK", "dgrasp": "D-Grasp", "artigrasp": "ArtiGrasp"}
ABLATION_NAMES = {"none": "ArtiGrasp (full)", "no_curriculum": "w/o curriculum", "no_cooperation": "w/o cooperation",
                  "no_art_features": "w/o art. features"}
GRASP_COLS = ("suc_g", "pe", "ae")
ARTICULATE_COLS = ("suc_a", "aae", "sd")
DYNAMIC_COLS = ("suc_t", "pe", "ae", "aae")
HEADERS = {"suc_g": "Suc.G", "pe": "PE", "ae": "AE", "suc_a": "Suc.A", "aae": "AAE", "sd": "SD", "suc_t": "Suc.T"}


def normalise(doc: dict) -> dict:
    """Older metrics.json wrote ``protocol: articulate_fixed_base``: split it into protocol and base."""
    doc = dict(doc)
    protocol = str(doc.get("protocol", ""))
    for base in ("fixed", "free"):
        if protocol.endswith(f"_{base}_base"):
            doc["protocol"], doc["base"] = protocol[: -len(f"_{base}_base")], base
    doc.setdefault("ablation", "none")
    return doc


def collect(dirs: Sequence[str | Path]) -> list[dict]:
    """Every metrics.json under ``dirs`` (a dir or a metrics.json itself), with ``_path``; one per
    (protocol, base, method, ablation, seed, checkpoint, objects), the newest file winning."""
    found: dict[tuple, dict] = {}
    for d in dirs:
        d = Path(d)
        if not d.exists():
            raise FileNotFoundError(f"{d}: no such file or directory")
        files = [d] if d.is_file() else sorted(d.rglob("metrics.json"))
        for path in sorted(files, key=lambda p: p.stat().st_mtime):
            doc = normalise(json.loads(path.read_text()))
            if doc.get("protocol") not in PROTOCOLS:
                continue
            key = (doc["protocol"], doc.get("base"), doc.get("method"), doc["ablation"], doc.get("seed"),
                   doc.get("checkpoint"), tuple(doc.get("objects") or ()))
            found[key] = {**doc, "_path": str(path)}
    return list(found.values())


def combine(docs: Sequence[dict], cols: Sequence[str]) -> dict:
    """Means over files (seeds) of ``cols``, with the trials and seeds behind them."""
    out = {}
    for col in cols:
        values = [d[col] for d in docs if d.get(col) is not None]
        out[col] = sum(values) / len(values) if values else None
    out["trials"] = sum(int(d.get("n_trials", 0)) for d in docs)
    out["seeds"] = len({d["seed"] for d in docs if d.get("seed") is not None})
    out["base"] = "/".join(sorted({str(d.get("base")) for d in docs if d.get("base")}))
    return out


def articulation_docs(docs: Sequence[dict]) -> list[dict]:
    """Articulation results of one row: free base (the paper's setting) where there are any."""
    art = [d for d in docs if d["protocol"] == "articulate"]
    free = [d for d in art if d.get("base") == "free"]
    return free or art


def table_rows(entries: Sequence[dict], key: str, keys: Sequence[str], paper: dict, names: dict,
               protocols: dict[str, Sequence[str]]) -> list[dict]:
    """One "ours" row per value of ``entries[key]`` (in ``keys`` order, then any others) and one
    "paper" row per published value; ``protocols`` maps protocol -> its columns."""
    rows = []
    present = list(dict.fromkeys(str(e.get(key)) for e in entries))
    for value in [k for k in keys if k in present or k in paper] + [k for k in present if k not in keys]:
        mine = [e for e in entries if str(e.get(key)) == value]
        row = {"model": names.get(value, value), "source": "ours"}
        trials, seeds = [], []
        for protocol, cols in protocols.items():
            docs = articulation_docs(mine) if protocol == "articulate" else [e for e in mine if e["protocol"] == protocol]
            part = combine(docs, cols)
            row.update({c: part[c] for c in cols})
            trials.append(f"{protocol[0].upper()} {part['trials']}")
            seeds.append(f"{protocol[0].upper()} {part['seeds'] if docs else 0}")
            if protocol == "articulate":
                row["art. base"] = part["base"]
        row["trials"], row["seeds"] = " / ".join(trials), " / ".join(seeds)
        if mine:
            rows.append(row)
        if value in paper:
            rows.append({"model": names.get(value, value), "source": "paper", **paper[value],
                         "trials": "", "seeds": "", **({"art. base": "free"} if "articulate" in protocols else {})})
    return rows


def build_tables(entries: Sequence[dict]) -> dict[str, tuple[list[str], list[dict]]]:
    """Table name -> (columns, rows)."""
    full = [e for e in entries if e.get("ablation", "none") == "none"]
    t1_cols = ["model", "source", *GRASP_COLS, *ARTICULATE_COLS, "art. base", "trials", "seeds"]
    t2_cols = ["model", "source", *DYNAMIC_COLS, "trials", "seeds"]
    both = {"grasp": GRASP_COLS, "articulate": ARTICULATE_COLS}
    ablations = [e for e in entries if e.get("method") == "artigrasp"]
    return {
        "Table I: grasping and articulation": (
            t1_cols, table_rows([e for e in full if e["protocol"] != "dynamic"], "method", list(PAPER_TABLE1),
                                PAPER_TABLE1, METHOD_NAMES, both)),
        "Table II: dynamic grasping and articulation": (
            t2_cols, table_rows([e for e in full if e["protocol"] == "dynamic"], "method", list(PAPER_TABLE2),
                                PAPER_TABLE2, METHOD_NAMES, {"dynamic": DYNAMIC_COLS})),
        "Table V: ablations": (
            t1_cols, table_rows([e for e in ablations if e["protocol"] != "dynamic"], "ablation", list(PAPER_TABLE5),
                                PAPER_TABLE5, ABLATION_NAMES, both)),
    }


def cell(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.2f}"
    return str(value)


def header(col: str) -> str:
    return HEADERS.get(col, col)


def to_markdown(tables: dict) -> str:
    parts = []
    for title, (cols, rows) in tables.items():
        parts.append(f"### {title}\n")
        parts.append("| " + " | ".join(header(c) for c in cols) + " |")
        parts.append("|" + "---|" * len(cols))
        parts += ["| " + " | ".join(cell(r.get(c)) for c in cols) + " |" for r in rows]
        if not rows:
            parts.append("| " + " | ".join(["(no results)"] + [""] * (len(cols) - 1)) + " |")
        parts.append("")
    return "\n".join(parts)


def to_csv(tables: dict) -> str:
    cols = ["table", "model", "source", "suc_g", "pe", "ae", "suc_a", "aae", "sd", "suc_t", "art. base", "trials", "seeds"]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    writer.writeheader()
    for title, (_, rows) in tables.items():
        for r in rows:
            writer.writerow({"table": title.split(":")[0], **{k: ("" if v is None else v) for k, v in r.items()}})
    return buf.getvalue()


def _tex(text: str) -> str:
    return str(text).replace("_", r"\_").replace("&", r"\&").replace("%", r"\%")


def to_latex(tables: dict) -> str:
    parts = [r"% tables from python -m src.tables; \toprule etc. need \usepackage{booktabs}", ""]
    for title, (cols, rows) in tables.items():
        parts += [f"% {title}", r"\begin{tabular}{" + "l" * 2 + "r" * (len(cols) - 2) + "}", r"\toprule",
                  " & ".join(_tex(header(c)) for c in cols) + r" \\", r"\midrule"]
        parts += [" & ".join(_tex(cell(r.get(c))) for c in cols) + r" \\" for r in rows]
        parts += [r"\bottomrule", r"\end{tabular}", ""]
    return "\n".join(parts)


def write_tables(dirs: Sequence[str | Path], out: str | Path) -> dict:
    entries = collect(dirs)
    if not entries:
        raise FileNotFoundError(f"no metrics.json with a protocol under {[str(d) for d in dirs]}; "
                                "evaluate first: python -m src.evaluate checkpoint=<run dir>")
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
    print(f"[tables] {sum(len(r) for _, r in tables.values())} rows -> {args.out}/tables.{{md,csv,tex}}")


if __name__ == "__main__":
    main()
