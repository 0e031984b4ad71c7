"""Whether the math is being traced into a graph rather than run op by op.

A traced graph (``src.envs.compiled``, or ``torch.compile``) holds one path through the code, so a
function with a data-dependent shortcut (``matrix_to_rotvec``'s near-π branch) computes both sides
and selects per element while tracing; run eagerly, it takes the cheap side.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

_tracing = False


def graph_mode() -> bool:
    """True while :func:`tracing` (our own trace) or ``torch.compile`` traces the current call."""
    return _tracing or torch.compiler.is_compiling()


@contextmanager
def tracing() -> Iterator[None]:
    global _tracing
    before, _tracing = _tracing, True
    try:
        yield
    finally:
        _tracing = before
