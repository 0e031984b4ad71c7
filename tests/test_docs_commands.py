"""Every command the docs pages and sweeps/README.md show works as written: Hydra entry points
compose (sweep files through --config-dir, launchers included where their plugins are installed),
the other modules and scripts parse their arguments or run their check. README.md has its own test
(tests/test_readme_commands.py)."""

from __future__ import annotations

import importlib
import importlib.util
import re
import shlex
import subprocess
from pathlib import Path

import pytest

from src.cli import check_group_options, compose, parse_overrides
from tests.test_new_task import example_commands
from tests.test_readme_commands import HYDRA_APPS, concrete

REPO = Path(__file__).resolve().parents[1]
PAGES = sorted(p for p in (REPO / "docs").rglob("*.md") if "data" not in p.parts) + [REPO / "sweeps" / "README.md"]
#: commands a page shows to demonstrate the error they give
SHOWN_AS_ERRORS = {"python -m src.train task=foo"}
#: commands of docs/architecture.md's worked example: they need its files, and tests/test_new_task.py runs them
NEED_THE_WORKED_EXAMPLE = example_commands()
#: modules that build assets when run: importable with a main() is what is checked
BUILDERS = ("src.assets.hand", "src.assets.objects", "src.references.synthesize", "src.assets.mano_hand")


def page_commands() -> list[tuple[str, str]]:
    """(page, command) for every `python -m src.*` and `python scripts/*` line of a bash block."""
    found = []
    for page in PAGES:
        for block in re.findall(r"```bash\n(.*?)```", page.read_text(), flags=re.S):
            for line in block.replace("\\\n", " ").splitlines():
                line = line.split("  #")[0].strip()
                if line.startswith(("python -m src.", "python scripts/")):
                    found.append((page.relative_to(REPO).as_posix(), line))
    return found


def first_job(overrides: list[str]) -> list[str]:
    """The first job of a sweep: the first value of every comma list outside brackets."""
    return [re.sub(r"=([^,\[\]]+),.*$", r"=\1", o) for o in overrides]


def compose_command(module: str, args: list[str]):
    config_dir = args[args.index("--config-dir") + 1] if "--config-dir" in args else None
    config_name = args[args.index("--config-name") + 1] if "--config-name" in args else HYDRA_APPS[module]
    skip = {"-m", "--cfg", "job", "--config-dir", "--config-name", config_dir, config_name}
    overrides = first_job([a for a in args if a not in skip])
    launcher = next((o.split("=", 1)[1] for o in overrides if o.startswith("hydra/launcher=")), None)
    if launcher:
        plugin = {"local": "hydra_plugins.hydra_joblib_launcher", "slurm": "hydra_plugins.hydra_submitit_launcher"}[
            launcher
        ]
        if importlib.util.find_spec(plugin.split(".")[0]) is None or importlib.util.find_spec(plugin) is None:
            pytest.skip(f"{plugin} is not installed (pip install -e '.[sweeps]')")
    check_group_options(parse_overrides(overrides))
    cfg = compose(config_name, overrides, str(REPO / config_dir) if config_dir else None)
    assert cfg is not None
    return cfg


@pytest.mark.parametrize("page,command", page_commands(), ids=[f"{p}: {c}" for p, c in page_commands()])
def test_a_documented_command_works_as_written(page, command, tmp_path, monkeypatch):
    monkeypatch.chdir(REPO)  # the pages' commands run from the repository root
    words = shlex.split(concrete(command, tmp_path))
    if words[1] == "-m":
        module, args = words[2], words[3:]
    else:
        module, args = words[1], words[2:]
    if command in NEED_THE_WORKED_EXAMPLE:
        return
    if module in HYDRA_APPS and module not in BUILDERS:
        if command in SHOWN_AS_ERRORS:
            with pytest.raises(Exception, match="unknown"):
                compose_command(module, args)
            return
        cfg = compose_command(module, args)
        if "--config-dir" in args:  # a sweep file: its scale and its jobs' evaluation
            assert cfg.scale_name in ("smoke", "cpu", "paper") and cfg.eval.after_train
    elif module == "src.tables":
        from src.tables import main

        outs = [args[args.index("--out") + 1]] if "--out" in args else []
        dirs = [a for a in args if a != "--out" and a not in outs]
        missing = [tmp_path / "empty" / f"dir{i}" for i in range(len(dirs))]  # the folders it reads, empty
        for d in missing:
            d.mkdir(parents=True)
        with pytest.raises(FileNotFoundError, match="evaluate first"):  # parses; says what to run first
            main([*map(str, missing), "--out", str(tmp_path / "tables")])
    elif module == "src.viz.curves":
        from src.viz.curves import main

        with pytest.raises(FileNotFoundError, match="progress_<phase>.csv"):
            main([str(tmp_path), *args[1:]])
    elif module == "src.viz.tracking":
        from src.viz.tracking import main

        with pytest.raises(FileNotFoundError, match="progress_<phase>.csv|trials.csv"):
            main(["--curves", str(tmp_path), "--scatter", str(tmp_path), "--out", str(tmp_path / "t.png")])
    elif module == "src.viz.figures":
        from src.viz.figures import main

        main(["--out", str(tmp_path), "--only"])  # parses; draws nothing
    elif module == "src.viz.export":
        from src.viz.export import parse_args

        parsed = parse_args(args)  # parses; its overrides compose (exporting needs a motion file)
        compose("generate", parsed["overrides"])
    elif module == "src.viz.serve":
        from src.viz.serve import parse_args

        assert parse_args(args).target
    elif module in BUILDERS:
        assert callable(getattr(importlib.import_module(module), "main", None))
    elif module == "scripts/reproduce_table.py":
        spec = importlib.util.spec_from_file_location("reproduce_table", REPO / module)
        script = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(script)
        table = args[0]
        assert table in script.TABLES and args[1:] == ["--scale", "smoke"]
        for sweep in script.sweep_commands(table, "smoke", tmp_path, []):  # each composes
            compose_command(sweep[2], sweep[3:-1])
        assert (REPO / "docs" / "data" / table / "table.md").is_file()
    elif module == "scripts/table4_synthetic.py":
        spec = importlib.util.spec_from_file_location("table4_synthetic", REPO / module)
        script = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(script)
        assert script.parse_args(args).docs
        work = tmp_path / "work"
        for command in script.commands(work, {"arctic": work, "mano": work, "predictions": work}, "smoke"):
            if command[1] in HYDRA_APPS:  # each composes as the page's own commands do
                compose_command(command[1], [a for a in command[2:] if not a.startswith("hydra.")])
        assert (REPO / "docs" / "data" / "table4" / "table.md").is_file()
    elif module == "scripts/physics_settings.py":
        from tests.conftest import load_script

        script = load_script("physics_settings")
        parsed = script.parse_args(args)
        for iterations, substeps in script.settings_grid(parsed.iterations, parsed.substeps):
            physx, articulate, grasp, acceptance = script.commands(parsed, iterations, substeps, tmp_path)
            assert physx[1:3] == [str(REPO / module), "--time-physx"]
            compose("bench", script.sim_overrides(iterations, substeps))  # the scene physx times
            for command in (articulate, grasp):  # each composes as the page's own commands do
                compose_command(command[2], [a for a in command[3:] if not a.startswith("hydra.")])
            importlib.import_module(acceptance[2]).parse_args(acceptance[3:])
    elif module == "src.references.acceptance":
        from src.references.acceptance import parse_args

        parse_args(args)
    elif module == "scripts/worker_scaling.py":
        spec = importlib.util.spec_from_file_location("worker_scaling", REPO / module)
        script = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(script)
        parsed = script.parse_args(args)  # parses; its overrides compose as the benchmark's do
        assert compose("bench", parsed.overrides) is not None
    elif module == "scripts/bench_compare.py":
        from tests.conftest import load_script

        parsed = load_script("bench_compare").parse_args(args)
        shallow = subprocess.run(
            ["git", "rev-parse", "--is-shallow-repository"], cwd=REPO, capture_output=True, text=True
        )
        if shallow.stdout.strip() != "true":  # a shallow clone lacks old commits; the page says to fetch them
            subprocess.run(["git", "rev-parse", "--verify", f"{parsed.base}^{{commit}}"], cwd=REPO, check=True)
        assert compose("bench", parsed.overrides) is not None  # the overrides both trees' benchmarks get
    elif module == "scripts/config_reference.py":
        spec = importlib.util.spec_from_file_location("config_reference", REPO / module)
        script = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(script)
        script.main(["--check"])
    else:
        pytest.fail(f"{page} shows `{command}`: add its module to this test")


def test_every_new_page_is_covered():
    pages = {p for p, _ in page_commands()}
    for page in (
        "docs/reproduce/table1.md",
        "docs/reproduce/table2.md",
        "docs/reproduce/table4.md",
        "docs/reproduce/table5.md",
        "docs/pictures.md",
        "sweeps/README.md",
        "docs/concepts/tasks.md",
    ):
        assert page in pages, f"{page} shows no command"
