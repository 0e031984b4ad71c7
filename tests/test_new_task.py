"""docs/architecture.md's worked example, done as a reader would: a new reward term and a new task
(ArtiGrasp-Lift-v1) are the page's edits and nothing else, and the page's command trains and
evaluates the task at smoke scale.

The edits are made in a copy of the repository (src/ and conf/; the assets are linked): a titled
code block is a file (a new one is written, an existing Python file gets the block appended, an
existing YAML file gets it merged in), a bash block's lines are run there in page order.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "docs" / "architecture.md"
SECTION = "## Adding a term and a task"
#: everything the example may touch: the term's function, the task's config (with the term's weight)
#: and env module, the registry
EXPECTED_EDITS = {"src/mdp/rewards.py", "src/envs/lift.py", "conf/task/lift.yaml", "src/eval/protocols.py"}


def example_steps() -> list[tuple[str, str, str]]:
    """(kind, path or "", text) of the worked example's code blocks in page order; kind is the
    block's language (python, yaml: a file; bash: commands)."""
    text = PAGE.read_text()
    start = text.index(SECTION)
    end = text.find("\n## ", start + len(SECTION))
    section = text[start : end if end > 0 else None]
    blocks = re.findall(r'```(\w+)(?: title="([^"]+)")?\n(.*?)```', section, flags=re.S)
    return [(kind, path, body) for kind, path, body in blocks]


def example_commands() -> set[str]:
    """The bash lines of the example (tests/test_docs_commands.py leaves them to this test)."""
    return {
        line.strip()
        for kind, _, body in example_steps()
        if kind == "bash"
        for line in body.splitlines()
        if line.strip()
    }


def apply_block(root: Path, kind: str, path: str, body: str) -> None:
    target = root / path
    if not target.exists():
        target.write_text(body)
    elif kind == "python":
        target.write_text(target.read_text().rstrip("\n") + "\n\n\n" + body)
    elif kind == "yaml":
        merged = OmegaConf.merge(OmegaConf.load(target), OmegaConf.create(body))
        target.write_text(OmegaConf.to_yaml(merged))
    else:
        raise AssertionError(f"{PAGE.name}: a {kind} block titled {path}: say how this test applies it")


def test_the_example_is_the_term_the_task_and_one_registry_line():
    steps = example_steps()
    files = {path for kind, path, _ in steps if path}
    assert files == EXPECTED_EDITS
    registry = [body for _, path, body in steps if path == "src/eval/protocols.py"]
    assert len(registry) == 1 and len(registry[0].strip().splitlines()) == 1
    commands = example_commands()
    assert any(c.startswith("python -m src.train task=lift") for c in commands)  # the task
    assert any("base_height" in c and "task=grasp" in c for c in commands)  # the term in an existing task


@pytest.mark.slow
def test_the_worked_example_trains_and_evaluates_a_new_task(tmp_path):
    root = tmp_path / "repo"
    root.mkdir()
    for name in ("src", "conf"):
        shutil.copytree(REPO / name, root / name, ignore=shutil.ignore_patterns("__pycache__"))
    (root / "assets").symlink_to(REPO / "assets")
    before = {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    env = {**os.environ, "PYTHONPATH": str(root)}
    for kind, path, body in example_steps():
        if kind != "bash":
            apply_block(root, kind, path, body)
            continue
        for line in filter(None, (raw.strip() for raw in body.splitlines())):
            words = shlex.split(line)
            if words[0] == "python":
                words[0] = sys.executable
            proc = subprocess.run(words, cwd=root, env=env, capture_output=True, text=True, timeout=600)
            assert proc.returncode == 0, f"{line}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"

    after = {p.relative_to(root).as_posix(): p.read_bytes() for p in (root / "src").rglob("*.py")}
    after.update({p.relative_to(root).as_posix(): p.read_bytes() for p in (root / "conf").rglob("*.yaml")})
    changed = {p for p, data in after.items() if before.get(p) != data}
    assert changed == EXPECTED_EDITS
    added = set(after["src/eval/protocols.py"].decode().splitlines()) - set(
        before["src/eval/protocols.py"].decode().splitlines()
    )
    assert len([line for line in added if line.strip()]) == 1  # one registry line

    runs = sorted((root / "outputs" / "lift").glob("*/*/metrics.json"))
    assert len(runs) == 1, list((root / "outputs").rglob("*"))
    run = runs[0].parent
    metrics = json.loads(runs[0].read_text())
    assert metrics["protocol"] == "lift" and metrics["n_trials"] >= 1
    assert {"suc_g", "pe", "ae", "track_g"} <= set(metrics) and "suc_a" not in metrics  # scored as grasp
    assert (run / "phase2" / "checkpoints" / "model_000002" / "DONE").is_file()
    # The new term, weighted and logged: in the new task, and in an existing one that names it.
    for task in ("lift", "grasp"):
        logs = sorted((root / "outputs" / task / "none").glob("*/progress_phase2.csv"))
        assert len(logs) == 1 and "right/reward/base_height" in logs[0].read_text().splitlines()[0].split(",")
