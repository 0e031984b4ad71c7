"""The benchmark reads nothing from an env after closing it (ManiSkill's close() drops the scene).

On a CUDA machine the old code read ``env.gpu_sim_enabled`` after ``env.close()`` and crashed after
its first row; on CPU ``torch.cuda.is_available()`` hid it. Here the env raises on any attribute
read after close, and CUDA is reported present, so the pattern fails on any machine.
"""

from __future__ import annotations

import pytest
import torch

import src.bench as bench
from src.envs.factory import make_batched_env
from tests.conftest import compose_cfg


class ClosedEnvGuard:
    """Wraps an env; after ``close()`` every attribute read raises, as ManiSkill's envs do."""

    def __init__(self, env):
        self._env, self._closed, self.reads_after_close = env, False, []

    def __getattr__(self, name):
        if self._closed:
            self.reads_after_close.append(name)
            raise AttributeError(f"env.{name} read after close()")
        return getattr(self._env, name)

    def close(self):
        self._env.close()
        self._closed = True


@pytest.fixture
def guarded(monkeypatch):
    made = []

    def make(*args, **kwargs):
        made.append(ClosedEnvGuard(make_batched_env(*args, **kwargs)))
        return made[-1]

    monkeypatch.setattr(bench, "make_batched_env", make)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "reset_peak_memory_stats", lambda *a, **k: None)
    return made


def test_benchmark_row_reads_the_env_only_while_it_is_open(guarded):
    cfg = compose_cfg(["bench.measure=[env,physx]", "bench.steps=3", "bench.repeats=1"], config_name="bench")
    row = bench.run_benchmark(cfg)
    assert guarded and guarded[0]._closed and guarded[0].reads_after_close == []
    assert row["device"] == "cpu" and row["build_s"] > 0 and row["first_reset_s"] > 0
    assert row["env_steps_per_s"] > 0 and row["physx_steps_per_s"] > 0
