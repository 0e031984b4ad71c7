"""Elapsed time and ETA of long work (training iterations, evaluation trials, data preparation).

One :class:`Progress` per loop: ``update(done)`` after each unit of work. Where the stream is a
terminal it redraws a one-line bar in place; elsewhere (logs, CI) it draws nothing and callers put
:meth:`Progress.summary` into the lines they print anyway, so a log file reads as plain lines.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import TextIO


def format_duration(seconds: float) -> str:
    """``0:07``, ``12:05``, ``1:02:03`` (h:mm:ss); ``?`` for an unknown (inf/NaN) duration."""
    if seconds is None or not math.isfinite(seconds) or seconds < 0:
        return "?"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def format_estimate(seconds: float) -> str:
    """A duration in words for a start-of-run estimate: ``about 40 min``, ``about 3.2 h``."""
    if not math.isfinite(seconds):
        return "an unknown time"
    if seconds < 90:
        return f"about {seconds:.0f} s"
    if seconds < 5400:
        return f"about {seconds / 60:.0f} min"
    return f"about {seconds / 3600:.1f} h"


class Progress:
    """Counts ``done`` of ``total`` units from ``start`` (a resumed run starts part-way).

    The rate leaves out the first unit once a second one is done: the first carries one-off costs
    (allocations, caches, compilation) that would otherwise inflate the ETA of the whole run.
    """

    def __init__(
        self,
        total: int,
        start: int = 0,
        label: str = "",
        stream: TextIO | None = None,
        clock: Callable[[], float] = time.monotonic,
        bar: bool | None = None,
    ):
        self.total = int(total)
        self.start = int(start)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.bar = _isatty(self.stream) if bar is None else bool(bar)
        self.t0 = clock()
        self.done = self.start
        self._first: tuple[int, float] | None = None  # (done, time) after the first unit
        self._bar_shown = False

    @property
    def elapsed(self) -> float:
        return self.clock() - self.t0

    def seconds_per_unit(self) -> float:
        """Measured wall seconds per unit (inf before the first unit is done)."""
        now = self.clock()
        if self._first is not None and self.done > self._first[0]:
            return (now - self._first[1]) / (self.done - self._first[0])
        if self.done > self.start:
            return (now - self.t0) / (self.done - self.start)
        return math.inf

    def eta(self) -> float:
        """Seconds left at the measured rate (0 when done, inf before any measurement)."""
        left = self.total - self.done
        return 0.0 if left <= 0 else left * self.seconds_per_unit()

    def update(self, done: int) -> None:
        self.done = int(done)
        if self._first is None and self.done > self.start:
            self._first = (self.done, self.clock())
        if self.bar:
            self._draw()

    def summary(self) -> str:
        """``0:42 elapsed, ETA 37:10`` (plain text for log lines)."""
        return f"{format_duration(self.elapsed)} elapsed, ETA {format_duration(self.eta())}"

    def write(self, line: str, stream: TextIO | None = None) -> None:
        """Print a log line above the bar (the bar is cleared first and redrawn after)."""
        self.clear()
        out = stream or sys.stdout
        # The text and its newline in one write: print() writes them apart, and unbuffered (CI's
        # PYTHONUNBUFFERED=1) another process sharing the stream, a torchrun rank, can land between.
        out.write(line + "\n")
        out.flush()
        if self.bar and self.done > self.start:
            self._draw()

    def clear(self) -> None:
        if self._bar_shown:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self._bar_shown = False

    def close(self) -> None:
        self.clear()

    def _draw(self, width: int = 30) -> None:
        frac = min(1.0, self.done / self.total) if self.total > 0 else 1.0
        filled = int(round(frac * width))
        label = f"{self.label} " if self.label else ""
        self.stream.write(
            f"\r\033[K{label}[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} {self.summary()}"
        )
        self.stream.flush()
        self._bar_shown = True


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # closed or not a real file
        return False


#: Transitions per PPO update below which the paper's PPO settings did not learn in our CPU runs
#: (docs/results.md; the paper used 1400 envs x 300 steps = 420k).
SMALL_BATCH_TRANSITIONS = 10_000
#: Expected durations from which a start-of-run notice names the CPU-scale preset.
LONG_RUN_S = 300.0


def cpu_scale_hint(cfg) -> str | None:
    """Advice for paper-scale settings on the CPU backend, or None where it does not apply.

    "Paper-scale" here means the paper's PPO schedule (adaptive KL) with batches far below the
    paper's: that is what barely learns at one env per hand (conf/experiment/learn_box.yaml).
    """
    backend = str(cfg.sim.backend)
    if backend not in ("physx_cpu", "cpu"):
        return None
    transitions = int(cfg.sim.num_envs) * int(cfg.agent.num_steps_per_env)
    if str(cfg.agent.algorithm.schedule) != "adaptive" or transitions >= SMALL_BATCH_TRANSITIONS:
        return None
    return (
        f"the paper's PPO settings barely learn at {transitions} transitions per update "
        f"(the paper: 420k on a GPU); for a CPU-scale run use experiment=learn_box (~10 min)"
    )


def start_notice(
    label: str, remaining: int, seconds_per_unit: float, unit: str = "iterations", hint: str | None = None
) -> str:
    """The line printed once the first unit is measured: expected duration, and ``hint`` if the
    run is long (at least :data:`LONG_RUN_S`)."""
    expected = remaining * seconds_per_unit
    line = f"[{label}] {remaining} {unit} at {seconds_per_unit:.2f} s each: {format_estimate(expected)} on this machine"
    if hint and expected >= LONG_RUN_S:
        line += f"; {hint}"
    return line
