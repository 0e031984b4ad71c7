"""The step math as one compiled graph where that works, eager where it cannot (``sim.compile``).

On a CPU env the per-step math is a few hundred tensor ops on 1×3 and 3×3 tensors, each costing
more in dispatch than in arithmetic; compiled, it is one fused C++ kernel. How:

- the function is traced once into a graph of aten ops (``make_fx`` on fake tensors, inside
  :func:`src.mdp.tracing.tracing`), with its inputs and outputs flattened into lists of tensors;
- inductor compiles that graph (``torch._inductor.compile``; on CPU with its C++ wrapper);
- each call flattens the inputs (optree's C++ pytree where installed), checks that their structure
  is the traced one, runs the kernel and rebuilds the outputs.

``torch.compile`` would give the same kernel behind dynamo, whose per-call guards on every input
and constant cost more than the kernel itself here (about 500 µs against 100 µs for this path,
docs/results.md "Where the time goes"). Tracing is sound for this math because it is a pure
function of tensors whose shapes are fixed for the env's life (num_envs does not change; resets
write into the episode's tensors), with no branch on their values (:mod:`src.mdp.tracing`).

Compiling needs a C++ compiler (inductor's CPU backend) and costs seconds, so:

- no compiler found: eager, with one log line saying why;
- the first compiled call traces and compiles (about 20 s on a 2-core machine, a few seconds once
  inductor's on-disk cache holds the kernel); an error then or later (a missing header, an op
  the tracer cannot handle, inputs of another structure) falls back to eager for the env's life,
  with one warning naming the error;
- the cache lives under ``~/.cache/artigrasp/torchinductor`` (``TORCHINDUCTOR_CACHE_DIR`` wins),
  so it survives a reboot, unlike inductor's default under ``/tmp``.

The results are the same up to float rounding (fused kernels reorder sums): ``tests/test_step_math.py``.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import shutil
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import torch

try:  # optree's C++ pytree flattens the step's ~40 inputs in ~20 µs, torch's Python one in ~70
    from torch.utils import _cxx_pytree as pytree
except ImportError:  # pragma: no cover - optree is a dependency; this keeps a bare install working
    from torch.utils import _pytree as pytree  # type: ignore[no-redef]

from src.mdp.tracing import tracing

log = logging.getLogger(__name__)

#: Where inductor keeps compiled kernels between runs unless TORCHINDUCTOR_CACHE_DIR says otherwise.
CACHE_DIR = Path.home() / ".cache" / "artigrasp" / "torchinductor"
# Set on import, before anything asks inductor where its cache is: its first answer (its default
# under /tmp) is written into this variable and kept for the process.
os.environ.setdefault("TORCHINDUCTOR_CACHE_DIR", str(CACHE_DIR))


def cpp_compiler() -> str | None:
    """The C++ compiler inductor would use on CPU (``CXX`` or the usual names), or None."""
    for name in (os.environ.get("CXX"), "g++", "c++", "clang++"):
        if name and shutil.which(name):
            return name
    return None


def register_tree_node(cls: type) -> type:
    """Make dataclass ``cls`` a node of the pytrees the compiled calls flatten (a class decorator)."""
    names = tuple(f.name for f in dataclasses.fields(cls))
    pytree.register_pytree_node(
        cls,
        lambda obj: ([getattr(obj, n) for n in names], None),
        lambda values, _: cls(*values),
        serialized_type_name=f"{cls.__module__}.{cls.__qualname__}",
    )
    return cls


class GraphFunction:
    """``fn`` traced once on ``example_args`` into a graph of tensor ops and compiled by inductor.

    Calling it takes arguments of the same structure (dicts, registered dataclasses, tensors of
    the traced shapes) and returns what ``fn`` would, rebuilt from the kernel's flat outputs.
    Non-tensor leaves of the arguments (Python numbers, None) are constants of the trace, part of
    the structure; every leaf of what ``fn`` returns must be a tensor.
    """

    def __init__(self, fn: Callable, example_args: tuple, gpu: bool):
        from torch import _inductor as inductor
        from torch.fx.experimental.proxy_tensor import make_fx

        # torch's own lowering code calls a helper it deprecated; not ours to fix, and not news to a user.
        warnings.filterwarnings("ignore", message=r".*torch\._prims_common\.check.*", category=FutureWarning)
        leaves, self.in_spec = pytree.tree_flatten(example_args)
        self.tensor_slots = [i for i, x in enumerate(leaves) if isinstance(x, torch.Tensor)]
        self.constants = [None if i in self.tensor_slots else x for i, x in enumerate(leaves)]
        out_spec = []

        def flat_fn(*tensors):
            values = list(self.constants)
            for i, t in zip(self.tensor_slots, tensors):
                values[i] = t
            out = fn(*pytree.tree_unflatten(values, self.in_spec))
            out_leaves, spec = pytree.tree_flatten(out)
            if not all(isinstance(x, torch.Tensor) for x in out_leaves):
                raise TypeError(f"{getattr(fn, '__name__', fn)} returns a leaf that is not a tensor")
            out_spec.append(spec)
            return out_leaves

        tensors = [leaves[i] for i in self.tensor_slots]
        with tracing():
            # Fake tensors: the trace runs no arithmetic; constants fn closes over (the hand's
            # kinematic tables) enter the graph as they are.
            graph = make_fx(flat_fn, tracing_mode="fake", _allow_non_fake_inputs=True)(*tensors)
        self.out_spec = out_spec[-1]
        # On CPU the kernels are cheap and what surrounds them is not: the C++ wrapper halves the
        # call; concatenations written element-wise into one loop (rather than into views of a
        # buffer, one tensor object allocated per view) save another quarter of it.
        options = {"force_pointwise_cat": True}
        if not gpu:
            options["cpp_wrapper"] = True
        self.kernel = inductor.compile(graph, tensors, options=options)

    def __call__(self, *args):
        leaves, spec = pytree.tree_flatten(args)
        if spec != self.in_spec:
            raise TypeError(f"the inputs' structure changed since the trace: {spec} is not {self.in_spec}")
        outs = self.kernel(*[leaves[i] for i in self.tensor_slots])
        return pytree.tree_unflatten(list(outs), self.out_spec)


class CompiledOrEager:
    """``fn`` eager for its first ``after`` calls, then compiled (:class:`GraphFunction`, traced on
    the arguments of that call), or ``fn`` itself for good if compiling fails.

    ``after`` (``sim.compile_after_steps``) keeps short-lived envs — a test, a smoke run, a
    one-trial evaluation — from paying seconds of compiling for a few dozen steps.
    """

    def __init__(self, fn: Callable, gpu: bool, name: str = "step math", after: int = 0):
        self.eager = fn
        self.name = name
        self.gpu = gpu
        self.fallback_reason: str | None = None
        self.calls_left = int(after)  # eager calls before the first compiled one
        self._fn: Callable | None = None
        if not gpu and cpp_compiler() is None:
            self.fallback_reason = "no C++ compiler found (set CXX or install g++)"
            log.info("sim.compile: %s runs eager: %s", name, self.fallback_reason)

    def _compile(self, args: tuple) -> Callable:
        # A pause of seconds in the middle of a run deserves a line (the cache makes later runs quick).
        log.info(
            "sim.compile: compiling the %s (about 20 s the first time, seconds from the cache in %s)",
            self.name,
            os.environ["TORCHINDUCTOR_CACHE_DIR"],
        )
        t0 = time.perf_counter()
        fn = compile_graph(self.eager, args, self.gpu)
        log.info("sim.compile: %s compiled in %.1f s", self.name, time.perf_counter() - t0)
        return fn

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
            if self._fn is None:
                self._fn = self._compile(args)
            return self._fn(*args)
        except Exception as exc:  # the compiler stack's errors are of many types; none may stop a run
            first_line = (str(exc).strip().splitlines() or [""])[0]
            self.fallback_reason = f"{type(exc).__name__}: {first_line}"
            log.warning("sim.compile: compiling the %s failed (%s); running it eager", self.name, self.fallback_reason)
            return self.eager(*args)  # a fault of the math itself raises here, as it would have eager


#: How CompiledOrEager compiles (a seam for tests): ``compile_graph(fn, example_args, gpu)``.
compile_graph = GraphFunction
