"""The CPU env workers' forkserver (src.worker_server): started for the runs that use workers, before
the entry point's own imports, preloaded with what every worker imports."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import compose_cfg

from src import worker_server

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "overrides, wanted",
    [
        (["experiment=quickstart"], True),  # two workers on the CPU backend
        ([], False),  # one in-process env
        (["experiment=quickstart", "sim.start_method=spawn"], False),
        (["sim=gpu", "sim.num_envs=4"], False),  # sub-scenes of one GPU scene, no processes
    ],
)
def test_wanted_only_for_cpu_workers_from_the_forkserver(overrides, wanted):
    assert worker_server.wanted(compose_cfg(overrides)) is (wanted and worker_server.available())


def test_wanted_is_false_without_a_sim_section():
    assert worker_server.wanted(compose_cfg(config_name="prepare")) is False


@pytest.mark.skipif(not worker_server.available(), reason="no forkserver on this platform")
def test_the_entry_points_preflight_starts_the_server_preloaded_before_the_heavy_imports():
    # A fresh interpreter: src.train must not import torch at module level, and the command line's
    # preflight (compose, then checks) must have started the server with the workers' modules.
    script = textwrap.dedent(
        """
        import sys
        from multiprocessing import forkserver
        import src.train
        assert "torch" not in sys.modules, "src.train imports torch at module level"
        from src.cli import preflight
        preflight("config", "train", ["experiment=quickstart"], multirun=False)
        server = forkserver._forkserver
        assert server._forkserver_pid is not None, "no forkserver started"
        print(",".join(server._preload_modules))
        """
    )
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    preloaded = out.stdout.strip().splitlines()[-1].split(",")
    assert preloaded == list(worker_server.PRELOAD + worker_server.PRELOAD_COMPILE)


def test_a_failing_compiler_probe_does_not_stop_the_server_import():
    # The server forks every worker: a probe that raises (a broken compiler) must leave it usable,
    # with the step math to fall back to eager in the workers (src/envs/compiled.py).
    script = textwrap.dedent(
        """
        from torch._inductor import cpu_vec_isa
        def broken():
            raise RuntimeError("no compiler")
        cpu_vec_isa.pick_vec_isa = broken
        import src.worker_warmup
        print("imported")
        """
    )
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("imported")
