"""The Hydra entry points' shell: bad input gets one line, a failed sweep job does not stop the sweep.

``@hydra_app("config", "train")`` replaces ``@hydra.main(...)`` on an entry point's main. Before
Hydra creates a run dir it

1. parses the overrides one by one and checks every ``group=option`` against the files in
   ``conf/<group>/`` ("task=foo is unknown; choose one of articulate"),
2. composes the config (single runs: the config; sweeps: every job's) and turns Hydra's errors
   into one line naming the override,
3. runs :func:`src.config_check.check_config` (single runs; a sweep checks each job as it starts).

An exception in the run prints ``error: <message>`` on stderr and exits 1; with
``HYDRA_FULL_ERROR=1`` the traceback is shown as well. In a multirun (``-m``) a failing job writes
``error.txt`` (message and traceback) into its job dir and the sweep goes on; at the end the
failed jobs are listed and the exit code is 1.
"""

from __future__ import annotations

import difflib
import gc
import os
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

import src.config.store  # noqa: F401  (registers the schemas the configs compose from)

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
FULL_ERROR = "HYDRA_FULL_ERROR"
ERROR_FILE = "error.txt"
#: Exception types whose message is meant for the user as it stands; others are reported with
#: their type and where they were raised (they are more likely bugs than bad input).
USER_ERRORS = (ValueError, OSError, NotImplementedError)


class UsageError(ValueError):
    """A bad command line (override syntax, unknown group option or key)."""


def full_error() -> bool:
    return os.environ.get(FULL_ERROR, "") not in ("", "0")


def error_line(exc: BaseException) -> str:
    """One line for an exception: its message, or for unexpected types also the type and place."""
    msg = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, USER_ERRORS):
        return msg
    tb = traceback.extract_tb(exc.__traceback__)
    where = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
    return f"{type(exc).__name__}: {msg}{where}"


def report(exc: BaseException, prefix: str = "error") -> None:
    print(f"{prefix}: {error_line(exc)}  [{FULL_ERROR}=1 shows the traceback]", file=sys.stderr, flush=True)


# --- the command line ----------------------------------------------------------------------------
def group_options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def _suggest(value: str, options: list[str]) -> str:
    close = difflib.get_close_matches(value, options, n=1)
    return f" (did you mean {close[0]}?)" if close else ""


def parse_overrides(overrides: list[str]) -> list:
    """Hydra's Override objects; a bad one raises UsageError naming it."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import OverrideParseException

    parser = OverridesParser.create()
    parsed = []
    for text in overrides:
        try:
            parsed += parser.parse_overrides([text])
        except OverrideParseException as e:
            reason = str(e).splitlines()[0]
            raise UsageError(
                f"cannot parse the override {text!r} ({reason}); write key=value, e.g. train.iterations=100, "
                "and quote values with spaces or brackets"
            ) from None
    return parsed


def check_group_options(parsed: list) -> None:
    """Every ``group=option`` (each value of a sweep, too) names a file in ``conf/<group>/``."""
    for o in parsed:
        group = o.key_or_group
        if o.is_delete() or group.startswith("hydra") or not (CONF_DIR / group).is_dir():
            continue
        values = list(o.sweep_string_iterator()) if o.is_sweep_override() else [o.get_value_element_as_str()]
        options = group_options(group)
        for value in values:
            if value != "null" and value not in options:
                raise UsageError(
                    f"{group}={value} is unknown{_suggest(value, options)}; choose one of "
                    f"{', '.join(options)} (the files in conf/{group}/)"
                )


def composition_error(exc: Exception, overrides: list[str]) -> UsageError:
    """Hydra's composition errors (multi-line, with search paths) as one line with the fix."""
    import re

    from src.config.checks import schema_error

    typed = schema_error(exc)  # a value of the wrong type for its schema field
    if typed is not None:
        return UsageError(str(typed))
    text = str(exc)
    m = re.search(r"Could not override '([^']+)'", text)
    if m:
        key = m.group(1)
        return UsageError(
            f"{key} is not a config key{_suggest_key(key)}; check the spelling "
            f"(`--cfg job` prints the config), or write +{key}=... to add a new key"
        )
    m = re.search(r"Could not append to config. An item is already at '([^']+)'", text)
    if m:
        return UsageError(f"+{m.group(1)}: the key exists already; drop the + to change it")
    m = re.search(r"Could not (?:load|find) '([^']+)'", text) or re.search(
        r"In '[^']+': Could not find '([^']+)'", text
    )
    if m:
        group, _, value = m.group(1).rpartition("/")
        if group:
            options = group_options(group)
            return UsageError(
                f"{group}={value} is unknown{_suggest(value, options)}; choose one of {', '.join(options)}"
            )
    return UsageError(" ".join(text.split()) + f" (overrides: {' '.join(overrides)})")


def _suggest_key(key: str) -> str:
    """A close top-level section ("trian" -> "train") from conf/config.yaml's keys and groups."""
    head = key.split(".")[0]
    known = [p.name for p in CONF_DIR.iterdir() if p.is_dir()] + ["seed", "train", "eval", "bench", "checkpoint"]
    close = difflib.get_close_matches(head, known, n=1)
    return f" (did you mean {close[0]}{key[len(head) :]}?)" if close and close[0] != head else ""


def compose(config_name: str, overrides: list[str], config_dir: str | None = None):
    """The job config (no ``hydra`` node) the entry point will run with; ``config_dir`` is the
    command line's ``--config-dir`` (a sweep file in sweeps/), searched before conf/."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf import open_dict
    from omegaconf.errors import OmegaConfBaseException

    search = [f"hydra.searchpath=[file://{CONF_DIR}]"] if config_dir else []
    try:
        with initialize_config_dir(config_dir=str(Path(config_dir or CONF_DIR).resolve()), version_base="1.3"):
            cfg = hydra_compose(config_name=config_name, overrides=search + list(overrides), return_hydra_config=True)
    except (HydraException, OmegaConfBaseException) as e:
        raise composition_error(e, overrides) from None
    with open_dict(cfg):
        del cfg["hydra"]
    return cfg


def sweep_jobs(parsed: list) -> list[list[str]]:
    """The override lists of a basic sweep's jobs (hydra.* overrides excluded, as Hydra does)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

    task = [o for o in parsed if not o.key_or_group.startswith("hydra")]
    batches = BasicSweeper.split_arguments(task, max_batch_size=None)
    return [list(job) for batch in batches for job in batch]


def preflight(config_name: str, app: str, overrides: list[str], multirun: bool, config_dir: str | None = None):
    """Everything checked before Hydra runs (see the module docstring); returns the composed config
    of a single run (None for a sweep)."""
    from src.config_check import check_config

    parsed = parse_overrides(overrides)
    check_group_options(parsed)
    if multirun:
        uses_other_sweeper = any(o.key_or_group in ("hydra/sweeper", "hydra/launcher") for o in parsed)
        if not uses_other_sweeper:
            hydra_overrides = [o.input_line for o in parsed if o.key_or_group.startswith("hydra")]
            for job in sweep_jobs(parsed):
                compose(config_name, hydra_overrides + job, config_dir)
        return None
    cfg = compose(config_name, overrides, config_dir)
    start_worker_server(cfg)
    check_config(cfg, app)
    return cfg


def start_worker_server(cfg) -> None:
    """Start the CPU env workers' server (:mod:`src.worker_server`) if the run ``cfg`` will use
    one, as early as possible: it imports the workers' modules (about 6 s) while this process
    imports its own and checks the config. A no-op once it runs; a config that then fails its
    checks leaves a server that exits with this process."""
    from src import worker_server

    if worker_server.wanted(cfg):
        worker_server.start(compile=bool(cfg.sim.compile))


# --- the job ------------------------------------------------------------------------------------
class _Command:
    """State of the command being run: whether its config was checked before Hydra started (a
    single run), and the failed jobs of a multirun (job number, overrides, error file)."""

    checked_up_front = False
    failed: list[tuple[int, str, Path]] = []


def _run_job(task: Callable, cfg, app: str):
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    from src.config_check import check_config
    from src.fileio import atomic_write_text

    hc = HydraConfig.get()
    multirun = hc.mode == RunMode.MULTIRUN
    job_dir = Path(hc.runtime.output_dir)
    keeps_files = multirun or hc.output_subdir is not None  # prepare runs in "." and writes nothing there
    try:
        if multirun or not _Command.checked_up_front:  # what preflight did for a single run
            start_worker_server(cfg)
            check_config(cfg, app)
        result = task(cfg)
    except Exception as exc:
        if keeps_files:
            atomic_write_text(job_dir / ERROR_FILE, error_line(exc) + "\n\n" + "".join(traceback.format_exception(exc)))
        if multirun:
            overrides = " ".join(hc.overrides.task)
            if full_error():
                traceback.print_exception(exc)
            report(exc, prefix=f"[multirun] job #{hc.job.num} ({overrides}) failed")
            _Command.failed.append((int(hc.job.num), overrides, job_dir / ERROR_FILE))
            return None
        if full_error():
            raise
        report(exc)
        sys.exit(1)
    if keeps_files:
        (job_dir / ERROR_FILE).unlink(missing_ok=True)  # from an earlier, failed attempt at this run dir
    return result


def hydra_app(config_name: str, app: str) -> Callable[[Callable], Callable[..., None]]:
    """Decorator for an entry point's ``main(cfg)``; the result is called as ``main()`` (the
    command line) or ``main(argv)`` (a list of arguments, for tests)."""

    def decorate(task: Callable) -> Callable[..., None]:
        import hydra

        def job(cfg):
            return _run_job(task, cfg, app)

        # Hydra names the job (hydra.job.name, the log file) after the task function's module.
        job.__module__, job.__name__, job.__qualname__, job.__doc__ = (
            f"src.{app}",
            task.__name__,
            task.__qualname__,
            task.__doc__,
        )
        hydra_main = hydra.main(config_path=str(CONF_DIR), config_name=config_name, version_base="1.3")(job)

        def main(argv: list[str] | None = None) -> None:
            from hydra._internal.utils import get_args_parser

            saved = sys.argv
            if argv is not None:
                sys.argv = [saved[0] if saved else app, *argv]
            _Command.failed, _Command.checked_up_front = [], False
            try:
                args = get_args_parser().parse_args(sys.argv[1:])
                runs = not (
                    args.help
                    or args.hydra_help
                    or args.cfg
                    or args.info
                    or args.shell_completion
                    or args.experimental_rerun
                )
                if runs or args.cfg or args.info:
                    try:
                        if runs:
                            preflight(
                                args.config_name or config_name,
                                app,
                                list(args.overrides),
                                bool(args.multirun),
                                args.config_dir,
                            )
                            _Command.checked_up_front = not args.multirun
                        else:  # --cfg / --info: Hydra composes; the names are checked first
                            check_group_options(parse_overrides(list(args.overrides)))
                    except Exception as exc:
                        if full_error():
                            raise
                        report(exc)
                        sys.exit(1)
                hydra_main()
            finally:
                sys.argv = saved
            if _Command.failed:
                jobs = "; ".join(f"#{n} ({o}) -> {path}" for n, o, path in _Command.failed)
                print(f"[multirun] {len(_Command.failed)} job(s) failed: {jobs}", file=sys.stderr, flush=True)
                sys.exit(1)
            if argv is None:
                # The command is over. The interpreter's last garbage collections would walk every
                # object torch and ManiSkill made (about 1 s on 2 cores); what the job wrote is
                # closed, so nothing left needs collecting. A call from Python (a test) goes on
                # in its process, and keeps its collections.
                gc.freeze()

        main.__doc__ = task.__doc__
        main.task = task  # the undecorated function, for tests and callers with a composed config
        return main

    return decorate
