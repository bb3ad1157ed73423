"""The 200 Hz stream's timing: intervals between commands sent, their jitter about the feedback
period, and the latency from the feedback message a 50 Hz command used to the first command
sent after it."""

from __future__ import annotations

import pytest

from daisy_runtime.drivers.stream_timing import StreamTiming


def test_intervals_jitter_and_the_latency_of_the_message_each_command_used():
    timing = StreamTiming(0.005)
    for t in (0.000, 0.005, 0.010, 0.0165):
        timing.arrived(t)
    timing.read(0.000)  # the tick read the message that arrived at 0
    timing.commanded()
    timing.read(0.005)  # a later read without a new command: the pending one stays
    timing.sent(0.005)  # first command after the write: 5 ms after its message arrived
    timing.sent(0.010)
    timing.read(0.010)
    timing.commanded()
    timing.sent(0.0165)  # 1.5 ms late: the next message's arrival
    got = timing.summary()
    assert got["period_ms"] == pytest.approx(5.0)
    assert got["interval_ms"]["n"] == 2
    assert got["interval_ms"]["max"] == pytest.approx(6.5)
    assert got["jitter_ms"]["max"] == pytest.approx(1.5)
    assert got["feedback_jitter_ms"]["n"] == 3 and got["feedback_jitter_ms"][
        "max"
    ] == pytest.approx(1.5)
    assert got["latency_ms"]["n"] == 2  # one per 50 Hz command, not one per command sent
    assert got["latency_ms"]["max"] == pytest.approx(6.5)
    assert got["latency_ms"]["p50"] == pytest.approx(5.75)


def test_nothing_sent_reports_no_figures():
    got = StreamTiming(0.005).summary()
    assert got["interval_ms"] == {"p50": None, "p99": None, "max": None, "n": 0}
    assert got["latency_ms"]["n"] == 0
