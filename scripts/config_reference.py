"""Write the configuration reference from the schemas and conf/: ``python scripts/config_reference.py``.

The page (docs/reference/configuration.md) lists every option of every schema (src/config/schema.py:
key, default, what it accepts and the comment written beside it), then every entry point's config
and every option file of every group, each with the comment block it opens with and the file itself
(comments included): the files hold only what differs from the schema. The reference says what the
code and files say and cannot drift from them: tests/test_docs_reference.py fails when the
committed page differs from a fresh generation. ``--check`` exits 1 if it differs instead of writing.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import io
import sys
import tokenize
import types
import typing
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"
PAGE = REPO / "docs" / "reference" / "configuration.md"
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
#: the entry points' configs, in the order a user meets them
ENTRY_POINTS = {
    "config.yaml": "python -m src.train",
    "evaluate.yaml": "python -m src.evaluate",
    "generate.yaml": "python -m src.generate",
    "bench.yaml": "python -m src.bench",
    "prepare.yaml": "python -m src.prepare",
}


def leading_comment(text: str) -> str:
    """The comment lines a YAML file opens with, as prose (``# @package`` lines left out)."""
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        body = line[1:].strip()
        if not body.startswith("@package"):
            lines.append(body)
    return " ".join(line for line in lines if line).strip()


def fence(text: str) -> str:
    return "```yaml\n" + text.rstrip("\n") + "\n```\n"


def section(path: Path, heading: str) -> str:
    text = path.read_text()
    about = leading_comment(text)
    rel = path.relative_to(REPO).as_posix()
    return f"{heading}\n\n`{rel}`" + (f": {about}" if about else "") + "\n\n" + fence(text) + "\n"


def groups() -> list[Path]:
    return sorted(p for p in CONF.iterdir() if p.is_dir() and any(p.glob("*.yaml")))


# --- the schemas ---------------------------------------------------------------------------------
def _comments(source: str, first_line: int = 1) -> tuple[dict[int, str], dict[int, str]]:
    """(trailing comments, whole-line comments) of ``source`` by line number (from ``first_line``)."""
    trailing, whole = {}, {}
    lines = source.splitlines()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            row = tok.start[0]
            text = tok.string.lstrip("#").strip()
            target = whole if not lines[row - 1][: tok.start[1]].strip() else trailing
            target[row + first_line - 1] = text
    return trailing, whole


def _field_docs(cls) -> dict[str, str]:
    """name -> the comment beside a dataclass field (or the comment lines just above it)."""
    lines, start = inspect.getsourcelines(cls)
    source = "".join(lines)
    trailing, whole = _comments(source, start)
    docs = {}
    for node in ast.parse(source).body[0].body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            first, last = node.lineno + start - 1, node.end_lineno + start - 1
            text = " ".join(trailing[r] for r in range(first, last + 1) if r in trailing)
            above, r = [], first - 1
            while r in whole:
                above.insert(0, whole[r])
                r -= 1
            docs[node.target.id] = " ".join(above + ([text] if text else []))
    return docs


def _dict_docs(module, value: dict) -> dict[str, str]:
    """key -> the comment beside it, for a module-level dict literal equal to ``value``."""
    source = inspect.getsource(module)
    trailing, _ = _comments(source)
    for node in ast.parse(source).body:
        target = getattr(node, "value", None)
        if isinstance(target, ast.Dict) and ast.literal_eval(target) == value:
            return {ast.literal_eval(k): trailing.get(k.lineno, "") for k in target.keys}
    return {}


def _optional(tp) -> bool:
    return typing.get_origin(tp) in (typing.Union, types.UnionType) and type(None) in typing.get_args(tp)


def _type_name(tp) -> str:
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if _optional(tp) and len(args) == 1:
        return f"{_type_name(args[0])} or null"
    if typing.get_origin(tp) in (list, dict):
        return f"{typing.get_origin(tp).__name__}[{', '.join(_type_name(a) for a in typing.get_args(tp))}]"
    return getattr(tp, "__name__", str(tp)).replace("NoneType", "null")


def _shown(value) -> str:
    from omegaconf import MISSING

    if value is None:
        return "null"
    if value == MISSING:
        return "(required)"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_shown(v)}" for k, v in value.items()) + "}"
    return str(value)


def _schema_of(tp):
    """The dataclass a field holds (directly, optionally, or as list entries), else None."""
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if _optional(tp) and len(args) == 1:
        tp = args[0]
    if typing.get_origin(tp) is list and dataclasses.is_dataclass(typing.get_args(tp)[0]):
        return typing.get_args(tp)[0]
    return tp if isinstance(tp, type) and dataclasses.is_dataclass(tp) else None


ABSENT = "—"


def _rows(cls, instances: list, prefix: str = "") -> list[list[str]]:
    """Table rows (key, type, default per column, accepts, meaning) of schema ``cls``, nested ones
    flattened; ``instances`` hold each column's defaults (None: that column has no such section)."""
    from src.config import schema
    from src.config.checks import accepts, field_specs

    docs, rows = {}, []
    for klass in reversed([k for k in cls.__mro__ if dataclasses.is_dataclass(k)]):  # a subclass's comment wins
        docs.update({n: d for n, d in _field_docs(klass).items() if d or n not in docs})
    for name, (tp, checks) in field_specs(cls).items():
        values = [None if i is None else getattr(i, name) for i in instances]
        key, ok = f"{prefix}{name}", accepts(tp, checks) if checks else ""
        shown = [ABSENT if i is None else _shown(v) for i, v in zip(instances, values)]
        nested = _schema_of(tp)
        if nested is not None:
            if typing.get_origin(tp) is list or any(i is not None and v is None for i, v in zip(instances, values)):
                rows.append(
                    [
                        key,
                        _type_name(tp),
                        *[c if not dataclasses.is_dataclass(v) else "" for c, v in zip(shown, values)],
                        ok,
                        docs[name],
                    ]
                )
            if typing.get_origin(tp) is list:
                rows += _rows(nested, [nested()], f"{key}[].")
            else:
                rows += _rows(nested, [v if dataclasses.is_dataclass(v) else None for v in values], f"{key}.")
            continue
        if (
            all(isinstance(v, dict) and v for v in values)
            and all(v == values[0] for v in values)
            and all(isinstance(x, (int, float, type(None))) for x in values[0].values())
        ):
            entries = _dict_docs(schema, values[0])
            rows.append([key, _type_name(tp), *["" for _ in values], ok, docs[name]])
            rows += [[f"{key}.{k}", "", *[_shown(v[k]) for v in values], "", entries.get(k, "")] for k in values[0]]
            continue
        rows.append([key, _type_name(tp), *shown, ok, docs[name]])
    return rows


def _table(title: str, columns: list[str], instances: list, about: str) -> str:
    head = ["key", "type", *columns, "accepts", "meaning"]
    lines = [title, "", about, "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in _rows(type(instances[0]), instances):
        cells = [f"`{row[0]}`", *[c.replace("|", "\\|") for c in row[1:]]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def schemas() -> str:
    """The schemas' options, defaults included (the part of the reference conf/ does not show)."""
    from src.config.schema import GROUPS, SECTIONS, TASKS

    def about(cls) -> str:
        doc = " ".join((cls.__doc__ or "").split())
        return "" if doc.startswith(cls.__name__ + "(") else doc

    parts = [
        "## Schemas\n",
        "Every group and section starts from its schema (`src/config/schema.py`): its options, "
        "their types, defaults and the values they accept, checked before a run starts (a bad value is one "
        "line naming the key). The files under `conf/` hold only what differs from these defaults; an env "
        "made with `gym.make` and no config gets them as they stand.\n",
    ]
    names = list(TASKS)
    parts.append(
        _table(
            "### `task` {#schema-task}",
            [f"{n} default" for n in names],
            [TASKS[n]() for n in names],
            about(TASKS[names[0]].__mro__[1]),
        )
    )
    for name, cls in {**GROUPS, **SECTIONS}.items():
        parts.append(_table(f"### `{name}` {{#schema-{name}}}", ["default"], [cls()], about(cls)))
    return "\n".join(parts)


def render() -> str:
    parts = [
        "# Configuration reference\n",
        "Generated from `conf/` by `python scripts/config_reference.py` (do not edit: a test checks that this "
        "page equals a fresh generation). Every entry point composes its config from the files below; pick "
        "a group's option with `group=option` and set any key with `key=value` "
        "([configuration guide](../configuration.md)).\n",
        "| group | options |",
        "|---|---|",
    ]
    for group in groups():
        options = ", ".join(
            f"[`{p.stem}`](#{group.name}-{p.stem.replace('_', '-')})" for p in sorted(group.glob("*.yaml"))
        )
        parts.append(f"| `{group.name}` | {options} |")
    parts.append("\n" + schemas())
    parts.append("\n## Entry points\n")
    for name, command in ENTRY_POINTS.items():
        if (CONF / name).is_file():
            parts.append(section(CONF / name, f"### `{command}` ({name})"))
    for group in groups():
        parts.append(f"## Group `{group.name}`\n")
        for path in sorted(group.glob("*.yaml")):
            parts.append(section(path, f"### {group.name}={path.stem} {{#{group.name}-{path.stem.replace('_', '-')}}}"))
    return "\n".join(parts).rstrip("\n") + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python scripts/config_reference.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the committed page is out of date")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        if not PAGE.is_file() or PAGE.read_text() != text:
            print(f"{PAGE} is out of date: run python scripts/config_reference.py", file=sys.stderr)
            raise SystemExit(1)
        print(f"{PAGE} is up to date")
        return
    from src.fileio import atomic_write_text

    atomic_write_text(PAGE, text)
    print(f"[config reference] {len(groups())} groups -> {PAGE}")


if __name__ == "__main__":
    main()
