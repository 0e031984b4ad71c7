"""Elapsed time and ETA: the numbers, the terminal bar versus plain log lines, and the start notice."""

from __future__ import annotations

import io
import math

from src.progress import Progress, cpu_scale_hint, format_duration, format_estimate, start_notice
from tests.conftest import compose_cfg


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_durations_read_as_clock_times():
    assert [format_duration(s) for s in (0, 7.4, 65, 3723)] == ["0:00", "0:07", "1:05", "1:02:03"]
    assert format_duration(math.inf) == "?"
    assert [format_estimate(s) for s in (30, 2400, 4 * 3600)] == ["about 30 s", "about 40 min", "about 4.0 h"]


def test_eta_leaves_out_the_first_unit_and_counts_from_a_resume_point():
    clock = Clock()
    p = Progress(total=100, start=40, clock=clock, stream=io.StringIO())
    assert p.eta() == math.inf
    clock.t += 10.0  # first unit: warm-up, slow
    p.update(41)
    assert p.eta() == 59 * 10.0
    clock.t += 2.0
    p.update(42)
    clock.t += 2.0
    p.update(43)
    assert p.seconds_per_unit() == 2.0 and p.eta() == 57 * 2.0
    assert p.summary() == "0:14 elapsed, ETA 1:54"
    p.update(100)
    assert p.eta() == 0.0


def test_a_bar_on_a_terminal_plain_lines_elsewhere(capsys):
    tty, log = Tty(), io.StringIO()
    for stream in (tty, log):
        clock = Clock()
        p = Progress(total=4, clock=clock, stream=stream, label="[eval]")
        for i in range(1, 5):
            clock.t += 1.0
            p.update(i)
            p.write(f"[eval] {i}/4 | {p.summary()}")
        p.close()
    assert "\r" in tty.getvalue() and "[eval] [##############################] 4/4" in tty.getvalue()
    assert tty.getvalue().endswith("\r\033[K")  # the bar is cleared at the end
    assert log.getvalue() == ""  # nothing but the caller's own lines where the output is a log
    assert capsys.readouterr().out.splitlines()[-1] == "[eval] 4/4 | 0:04 elapsed, ETA 0:00"


class Writes(io.StringIO):
    """A stream that records each write call, as an unbuffered pipe sees them."""

    def __init__(self):
        super().__init__()
        self.calls = []

    def write(self, text):
        self.calls.append(text)
        return super().write(text)


def test_a_log_line_ends_in_the_same_write_as_its_text():
    # Another process sharing the stream (a torchrun rank) can only land between whole lines.
    out = Writes()
    p = Progress(total=2, stream=io.StringIO())
    p.write("[phase1] it 1/2 | 0:01 elapsed, ETA 0:01", stream=out)
    p.write("[phase1] it 2/2 | 0:02 elapsed, ETA 0:00", stream=out)
    assert out.calls == ["[phase1] it 1/2 | 0:01 elapsed, ETA 0:01\n", "[phase1] it 2/2 | 0:02 elapsed, ETA 0:00\n"]


def test_paper_settings_on_cpu_name_the_cpu_scale_preset():
    hint = cpu_scale_hint(compose_cfg(["task=articulate", "curriculum=phase1"]))
    assert hint and "experiment=learn_box" in hint and "300 transitions per update" in hint
    assert cpu_scale_hint(compose_cfg(["experiment=learn_box"])) is None  # the preset itself
    assert cpu_scale_hint(compose_cfg(["sim=gpu"])) is None
    line = start_notice("phase1", 999, 2.6, hint=hint)
    assert line.startswith("[phase1] 999 iterations at 2.60 s each: about 43 min on this machine; the paper's")
    assert "learn_box" not in start_notice("phase1", 10, 2.6, hint=hint)  # a short run needs no advice
