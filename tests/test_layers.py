"""The package layers (docs/architecture.md): every import in src/ points down, none back up.

Function-local imports count as much as top-level ones: an entry point imported from inside a
function is still a dependency (and, under ``python -m src.train``, a second copy of the module
beside ``__main__``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: Top to bottom. A module may import from its own layer's modules and from any layer below; in an
#: ``independent`` layer its members may not import each other either.
LAYERS: list[tuple[str, tuple[str, ...], bool]] = [
    (
        "entry points",
        ("src.train", "src.evaluate", "src.bench", "src.generate", "src.prepare", "src.tables", "src.viz.figures"),
        True,
    ),
    ("pictures", ("src.viz",), False),
    ("command line", ("src.cli",), False),
    ("config checks", ("src.config_check",), False),
    ("evaluation", ("src.eval",), False),
    ("tasks and learning", ("src.envs", "src.rl"), True),
    ("reference data", ("src.references",), False),
    ("typed config", ("src.config",), False),
    ("assets and math", ("src.assets", "src.mdp"), True),
    ("utilities", ("src.fileio", "src.progress", "src.run_config", "src.worker_server", "src.worker_warmup"), False),
]


def module_name(path: Path, root: Path) -> str:
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def owner(module: str) -> tuple[int, str] | None:
    """(layer index, member) of a module: the longest member that is it or a package above it."""
    best = None
    for index, (_, members, _) in enumerate(LAYERS):
        for member in members:
            if (module == member or module.startswith(member + ".")) and (best is None or len(member) > len(best[1])):
                best = (index, member)
    return best


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every ``src.*`` import in a file, function-local ones included."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "src"]
        elif (
            isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and node.module.split(".")[0] == "src"
        ):
            # ``from src.eval import metrics`` imports the module src.eval.metrics
            found += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return found


def back_edges(files, root: Path = SRC) -> list[str]:
    """One line per import that points up a layer (or across an independent one), naming file and line."""
    bad = []
    for path in files:
        where = path.relative_to(root.parent)
        here = module_name(path, root)
        if here == "src":  # the namespace's own (empty) __init__
            continue
        mine = owner(here)
        if mine is None:
            bad.append(f"{here}: in no layer; add it to tests/test_layers.py LAYERS (and docs/architecture.md)")
            continue
        for line, target in imports(path):
            theirs = owner(target) or owner(target.rsplit(".", 1)[0])
            if theirs is None or theirs[1] == mine[1]:
                continue
            name, _, independent = LAYERS[theirs[0]]
            if theirs[0] < mine[0]:
                bad.append(f"{where}:{line} imports {target} ({name}), a layer above {LAYERS[mine[0]][0]}")
            elif theirs[0] == mine[0] and independent:
                bad.append(f"{where}:{line} imports {target}: {name} do not import each other")
    return bad


def test_every_import_points_down_the_layers():
    files = sorted(SRC.rglob("*.py"))
    assert len(files) > 50
    assert back_edges(files) == []


def test_no_module_imports_an_entry_point():
    entry_points = LAYERS[0][1]
    hits = [
        f"{path.relative_to(SRC.parent)}:{line} imports {target}"
        for path in sorted(SRC.rglob("*.py"))
        for line, target in imports(path)
        if any(target == e or target.startswith(e + ".") for e in entry_points)
    ]
    assert hits == []


@pytest.mark.parametrize(
    "source,fragment",
    [
        ("from src.train import agent_train_cfg\n", "imports src.train.agent_train_cfg (entry points), a layer above"),
        ("def f():\n    from src.evaluate import main\n", "imports src.evaluate.main (entry points)"),
        ("import src.bench\n", "imports src.bench (entry points)"),
        ("from src.eval import report\n", "imports src.eval.report (evaluation), a layer above"),
    ],
)
def test_a_new_back_edge_fails(source, fragment, tmp_path):
    # A module written into the tasks layer (src/envs/) with an import that points up.
    fake = tmp_path / "src" / "envs" / "sneaky.py"
    fake.parent.mkdir(parents=True)
    fake.write_text(source)
    bad = back_edges([fake], tmp_path / "src")
    assert len(bad) == 1 and fragment in bad[0], bad


def test_independent_siblings_and_unknown_modules_fail(tmp_path):
    rl = tmp_path / "src" / "rl" / "sneaky.py"
    rl.parent.mkdir(parents=True)
    rl.write_text("from src.envs.factory import make_env\n")
    stray = tmp_path / "src" / "newpkg" / "thing.py"
    stray.parent.mkdir(parents=True)
    stray.write_text("")
    bad = back_edges([rl, stray], tmp_path / "src")
    assert "tasks and learning do not import each other" in bad[0]
    assert "src.newpkg.thing: in no layer" in bad[1]
