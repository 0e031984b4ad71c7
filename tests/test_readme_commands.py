"""Every command README.md shows composes (Hydra entry points) or parses (the others), so the
README cannot drift from the code."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from src.cli import check_group_options, parse_overrides
from tests.conftest import compose_cfg

REPO = Path(__file__).resolve().parents[1]
#: entry point module -> its Hydra config
HYDRA_APPS = {
    "src.train": "config",
    "src.evaluate": "evaluate",
    "src.bench": "bench",
    "src.generate": "generate",
    "src.prepare": "prepare",
}


def readme_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    lines = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if "python -m src." in line:
                lines.append(line)
    return lines


def concrete(arg: str, tmp_path: Path) -> str:
    """Placeholders (<run dir>, <run>, /path/to/...) -> a real path for composing."""
    return re.sub(r"<[^>]+>|/path/to/[\w/]+", str(tmp_path), arg)


@pytest.mark.parametrize("command", readme_commands())
def test_readme_command_composes(command, tmp_path):
    words = shlex.split(concrete(command, tmp_path))
    module = words[words.index("-m", words.index("python") if "python" in words else 0) + 1]
    args = words[words.index(module) + 1 :]
    if module in HYDRA_APPS:
        multirun = "-m" in args
        overrides = [a for a in args if a not in ("-m", "--cfg", "job")]
        if multirun:  # the first job of the sweep
            overrides = [re.sub(r"=([^,\[\]]+),.*$", r"=\1", o) for o in overrides]
        check_group_options(parse_overrides(overrides))  # every group=option names a file in conf/
        cfg = compose_cfg(overrides, config_name=HYDRA_APPS[module])  # every key exists
        assert cfg is not None
    elif module == "src.tables":
        from src.tables import main

        dirs = [tmp_path / a for a in args]  # the run folders it reads, empty here
        for d in dirs:
            d.mkdir()
        with pytest.raises(FileNotFoundError, match="evaluate first"):  # parses; says what to run first
            main([*map(str, dirs), "--out", str(tmp_path / "tables")])
    else:
        pytest.fail(f"README shows `{command}`: add its module to this test")


def test_the_readme_shows_the_commands_a_user_starts_with():
    commands = readme_commands()
    assert any("task=grasp" in c for c in commands) and any("task=dynamic" in c for c in commands)
    assert any(c.startswith("python -m src.evaluate") for c in commands)
