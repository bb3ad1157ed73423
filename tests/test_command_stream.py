"""The 200 Hz stream between 50 Hz commands: linear over one base period, NaN ("not
commanded") never blended, nothing streamed once the 50 Hz task has stopped writing."""

from __future__ import annotations

import numpy as np

from daisy_runtime.core.command_stream import CommandStream, blend_commands
from daisy_runtime.messages import ActuatorCommand


def _cmd(value: float, nan_at: int | None = None) -> ActuatorCommand:
    p = np.full(18, value)
    if nan_at is not None:
        p[nan_at] = np.nan
    return ActuatorCommand(p, np.full(18, 2 * value), np.full(18, -value))


def test_a_segment_goes_linearly_from_where_the_stream_was_to_the_new_command():
    s = CommandStream(0.02)
    s.push(_cmd(0.0), 0.0)
    s.push(_cmd(1.0), 0.02)
    for k, expected in enumerate([0.0, 0.25, 0.5, 0.75, 1.0]):
        c = s.at(0.02 + 0.005 * k)
        np.testing.assert_allclose(c.position_rad, expected)
        np.testing.assert_allclose(c.velocity_rad_s, 2 * expected)
        np.testing.assert_allclose(c.effort_nm, -expected)


def test_not_commanded_entries_take_the_newest_value_unblended():
    a, b = _cmd(0.0, nan_at=3), _cmd(1.0, nan_at=5)
    ends = (a.position_rad, a.velocity_rad_s, a.effort_nm, b.position_rad, b.velocity_rad_s)
    both = blend_commands(*ends, b.effort_nm, np.array([0.025, 0.02]), 0.02, 0.02)  # w 0.25, 0
    assert both.shape == (2, 3, 18)
    out = both[0]
    assert np.isnan(out[0, 5]) and out[0, 3] == 1.0
    rest = np.ones(18, dtype=bool)
    rest[[3, 5]] = False
    np.testing.assert_allclose(out[0, rest], 0.25)
    np.testing.assert_allclose(out[1], 0.5)  # velocity 0 -> 2, effort 0 -> -1: no NaN there
    np.testing.assert_allclose(out[2], -0.25)
    np.testing.assert_array_equal(both[1, 0, rest], a.position_rad[rest])


def test_samples_at_several_times_are_the_segment_s_and_each_alone_s():
    s = CommandStream(0.02)
    s.push(_cmd(0.0, nan_at=2), 0.0)
    s.push(_cmd(1.0), 0.02)  # the segment 0 -> 1 over [0.02, 0.04], held to 0.06
    times = [0.015, 0.025, 0.04, 0.0601, 0.05]  # before the segment, in it, held, past its hold
    together = s.at_times(times)
    assert [c is None for c in together] == [True, False, False, True, False]
    for t, c in zip(times, together, strict=True):
        if c is None:
            assert s.at(t) is None
            continue
        w = min((t - 0.02) / 0.02, 1.0)
        expected = np.full(18, w)
        expected[2] = 1.0  # not commanded at the start: the newest value, unblended
        np.testing.assert_allclose(c.position_rad, expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(c.velocity_rad_s, 2 * np.full(18, w), rtol=0, atol=1e-12)
        np.testing.assert_allclose(c.effort_nm, -np.full(18, w), rtol=0, atol=1e-12)
        alone = s.at(t)
        for x, y in zip(
            (c.position_rad, c.velocity_rad_s, c.effort_nm),
            (alone.position_rad, alone.velocity_rad_s, alone.effort_nm),
            strict=True,
        ):
            np.testing.assert_array_equal(x, y)


def test_nothing_is_streamed_once_the_writer_stops():
    s = CommandStream(0.02)  # held two periods by default
    s.push(_cmd(1.0), 0.0)
    assert s.at(0.04) is not None
    assert s.at(0.0401) is None and s.at(-0.001) is None
