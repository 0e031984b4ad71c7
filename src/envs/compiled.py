"""The step math through ``torch.compile`` where that works, eager where it cannot (``sim.compile``).

On a CPU env the per-step math is a few hundred tensor ops on 1×3 and 3×3 tensors, each costing
more in dispatch than in arithmetic; compiled, it is one fused C++ kernel. Compiling needs a C++
compiler (inductor's CPU backend) and costs seconds, so:

- no compiler found: eager, with one log line saying why;
- the first compiled call compiles (about 30 s on a 2-core machine, a few seconds once inductor's on-disk
  cache holds the kernel); an error of the compiler stack then or later (a missing header, an
  unsupported op on some backend, a recompile that fails) falls back to eager for the env's life,
  with one warning naming the error;
- the cache lives under ``~/.cache/artigrasp/torchinductor`` (``TORCHINDUCTOR_CACHE_DIR`` wins),
  so it survives a reboot, unlike inductor's default under ``/tmp``.

The results are the same up to float rounding (fused kernels reorder sums): ``tests/test_step_math.py``.
"""

from __future__ import annotations

import logging
import os
import shutil
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import torch

log = logging.getLogger(__name__)

#: Where inductor keeps compiled kernels between runs unless TORCHINDUCTOR_CACHE_DIR says otherwise.
CACHE_DIR = Path.home() / ".cache" / "artigrasp" / "torchinductor"


def cpp_compiler() -> str | None:
    """The C++ compiler inductor would use on CPU (``CXX`` or the usual names), or None."""
    for name in (os.environ.get("CXX"), "g++", "c++", "clang++"):
        if name and shutil.which(name):
            return name
    return None


class CompiledOrEager:
    """``fn`` eager for its first ``after`` calls, then compiled (static shapes, one graph), or
    ``fn`` itself for good if compiling fails.

    ``after`` (``sim.compile_after_steps``) keeps short-lived envs — a test, a smoke run, a
    one-trial evaluation — from paying seconds of compiling for a few dozen steps.
    """

    def __init__(self, fn: Callable, gpu: bool, name: str = "step math", after: int = 0):
        self.eager = fn
        self.name = name
        self.fallback_reason: str | None = None
        self.calls_left = int(after)  # eager calls before the first compiled one
        self._fn: Callable = fn
        if not gpu and cpp_compiler() is None:
            self.fallback_reason = "no C++ compiler found (set CXX or install g++)"
            log.info("sim.compile: %s runs eager: %s", name, self.fallback_reason)
            return
        os.environ.setdefault("TORCHINDUCTOR_CACHE_DIR", str(CACHE_DIR))
        # torch's own lowering code calls a helper it deprecated; not ours to fix, and not news to a user.
        warnings.filterwarnings("ignore", message=r".*torch\._prims_common\.check.*", category=FutureWarning)
        # On CPU the kernels are cheap and the Python wrapper around them is not (a hundred buffer
        # views per call): a C++ wrapper halves the call. Static shapes: num_envs is fixed for the
        # env's life, partial resets only write into tensors.
        options = {} if gpu else {"cpp_wrapper": True}
        self._fn = torch.compile(fn, dynamic=False, fullgraph=True, options=options)
        self._compiled_once = False

    def _first_compiled_call(self, *args):
        # A pause of seconds in the middle of a run deserves a line (the cache makes later runs quick).
        log.info(
            "sim.compile: compiling the %s (about 30 s the first time, seconds from the cache in %s)",
            self.name,
            os.environ["TORCHINDUCTOR_CACHE_DIR"],
        )
        t0 = time.perf_counter()
        out = self._fn(*args)
        self._compiled_once = True
        log.info("sim.compile: %s compiled in %.1f s", self.name, time.perf_counter() - t0)
        return out

    @property
    def compiled(self) -> bool:
        """Whether calls go (or will go, after ``calls_left``) through the compiled function."""
        return self.fallback_reason is None

    def __call__(self, *args):
        if self.fallback_reason is not None:
            return self.eager(*args)
        if self.calls_left > 0:
            self.calls_left -= 1
            return self.eager(*args)
        try:
            if not self._compiled_once:
                return self._first_compiled_call(*args)
            return self._fn(*args)
        except Exception as exc:  # the compiler stack's errors are of many types; none may stop a run
            first_line = (str(exc).strip().splitlines() or [""])[0]
            self.fallback_reason = f"{type(exc).__name__}: {first_line}"
            log.warning("sim.compile: compiling the %s failed (%s); running it eager", self.name, self.fallback_reason)
            return self.eager(*args)  # a fault of the math itself raises here, as it would have eager
