"""Write the configuration reference from conf/: ``python scripts/config_reference.py``.

The page (docs/reference/configuration.md) lists every entry point's config and every option of
every config group, each with the comment block its YAML file opens with and the file itself
(comments included), so the reference says what the files say and cannot drift from them:
tests/test_docs_reference.py fails when the committed page differs from a fresh generation.
``--check`` exits 1 if it differs instead of writing.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"
PAGE = REPO / "docs" / "reference" / "configuration.md"
#: the entry points' configs, in the order a user meets them
ENTRY_POINTS = {"config.yaml": "python -m src.train", "evaluate.yaml": "python -m src.evaluate",
                "generate.yaml": "python -m src.generate", "bench.yaml": "python -m src.bench",
                "prepare.yaml": "python -m src.prepare"}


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


def render() -> str:
    parts = ["# Configuration reference\n",
             "Generated from `conf/` by `python scripts/config_reference.py` (do not edit: a test checks that this "
             "page equals a fresh generation). Every entry point composes its config from the files below; pick "
             "a group's option with `group=option` and set any key with `key=value` "
             "([configuration guide](../configuration.md)).\n",
             "| group | options |", "|---|---|"]
    for group in groups():
        options = ", ".join(f"[`{p.stem}`](#{group.name}-{p.stem.replace('_', '-')})" for p in sorted(group.glob("*.yaml")))
        parts.append(f"| `{group.name}` | {options} |")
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
    sys.path.insert(0, str(REPO))
    from src.fileio import atomic_write_text

    atomic_write_text(PAGE, text)
    print(f"[config reference] {len(groups())} groups -> {PAGE}")


if __name__ == "__main__":
    main()
